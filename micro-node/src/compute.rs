//! One closure, computed in-process: the fidelity chosen by the request, or a typed
//! failure. Used by `micro-node run` and by the serving loop.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use protocol::{ClosureFailure, ClosureRequest, ClosureResponse, ClosureValues, Fidelity};

use crate::solid::campaign::{self, Campaign, CampaignError, CampaignResult, Spec};
use crate::solid::solver::{Numerics, SolidError, SolidModel};

/// What a computation can watch and report.
#[derive(Debug, Default)]
pub struct Control {
    /// Set to ask the computation to stop; it then answers `Interrupted`.
    pub cancel: AtomicBool,
    /// Progress 0-1, as f64 bits.
    pub progress: AtomicU64,
    /// Artificial delay before computing (tests use it to hold a request), ms.
    pub test_delay_ms: AtomicU64,
    /// Where FVPM campaigns keep their checkpoints (none: no checkpoints). A campaign
    /// asked again after a crash resumes from its own file there.
    pub checkpoint_dir: Option<PathBuf>,
    /// The knobs of the node's FVPM campaigns that requests do not carry.
    pub campaign: CampaignOptions,
}

impl Control {
    /// Current progress, 0-1.
    pub fn progress(&self) -> f64 {
        f64::from_bits(self.progress.load(Ordering::Relaxed))
    }
    /// Sets the progress, 0-1.
    pub fn set_progress(&self, p: f64) {
        self.progress.store(p.to_bits(), Ordering::Relaxed);
    }
}

/// Computes `req` on node `node_id`.
pub fn compute(req: &ClosureRequest, node_id: &str, ctl: &Control) -> ClosureResponse {
    let t0 = Instant::now();
    ctl.set_progress(0.0);
    if let Err(e) = req.validate() {
        return ClosureResponse::failed(
            req,
            node_id,
            ClosureFailure::InvalidRequest {
                reason: e.to_string(),
            },
            0.0,
        );
    }
    let delay = Duration::from_millis(ctl.test_delay_ms.load(Ordering::Relaxed));
    while t0.elapsed() < delay {
        if ctl.cancel.load(Ordering::Relaxed) {
            return ClosureResponse::failed(
                req,
                node_id,
                ClosureFailure::Interrupted {
                    node_id: node_id.into(),
                },
                t0.elapsed().as_secs_f64(),
            );
        }
        ctl.set_progress(t0.elapsed().as_secs_f64() / delay.as_secs_f64() * 0.99);
        std::thread::sleep(Duration::from_millis(10).min(delay.saturating_sub(t0.elapsed())));
    }
    let out = match req.fidelity {
        Fidelity::Correlation => {
            closure::correlation::evaluate(&req.condition, &req.target, &req.sediment).map_err(
                |e| ClosureFailure::InvalidRequest {
                    reason: e.to_string(),
                },
            )
        }
        Fidelity::Fvpm { .. } => {
            let checkpoint = ctl
                .checkpoint_dir
                .as_ref()
                .map(|d| d.join(checkpoint_name(req, &ctl.campaign)));
            fvpm_campaign(req, &ctl.campaign, checkpoint, ctl, &|_| {})
                .and_then(|r| values(&r, true))
        }
    };
    ctl.set_progress(1.0);
    let wall = t0.elapsed().as_secs_f64();
    let mut resp = match out {
        Ok(v) => ClosureResponse::success(req, node_id, v, wall),
        Err(f) => ClosureResponse::failed(req, node_id, f, wall),
    };
    resp.solver = match req.fidelity {
        Fidelity::Correlation => "correlation thornton-restitution oka-erosion".into(),
        Fidelity::Fvpm { .. } => solver_line(&ctl.campaign, req),
    };
    resp
}

/// The campaign's knobs that the request does not carry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignOptions {
    /// Elastic solid (no yield, no damage, no heating): the check against Hertz.
    pub elastic: bool,
    /// Impact zone radius, sphere radii.
    pub zone_radius: f64,
    /// Settling between impacts, transit times.
    pub settle: f64,
    /// Particles this many times coarser outside the fine box (1 = uniform sample).
    pub coarsening: usize,
    /// The solver's knobs (gradient, separation, dissipation, contact, heating, …).
    pub solver: crate::knobs::SolverArgs,
    /// Largest estimated resident memory of a campaign, bytes (none: no limit).
    pub max_memory: Option<u64>,
}

impl Default for CampaignOptions {
    fn default() -> Self {
        Self {
            elastic: false,
            zone_radius: campaign::ZONE_RADIUS,
            settle: campaign::SETTLE,
            coarsening: 2,
            solver: crate::knobs::SolverArgs::default(),
            max_memory: None,
        }
    }
}

/// A memory size: bytes, or a number with K, M, G or T (powers of 1024; `GiB`, `GB`
/// and `G` alike).
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num
        .parse()
        .map_err(|_| format!("{s:?}: expected a size such as 8G, 512M or 1073741824"))?;
    let mult = match unit
        .trim()
        .to_ascii_uppercase()
        .trim_end_matches('B')
        .trim_end_matches('I')
    {
        "" => 1u64,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("{s:?}: unknown unit {unit:?} (K, M, G or T)")),
    };
    let b = v * mult as f64;
    if !(1.0..1.8e19).contains(&b) {
        return Err(format!("{s:?}: must be at least 1 byte"));
    }
    Ok(b as u64)
}

/// The memory this machine has available now (`MemAvailable` of /proc/meminfo), bytes.
pub fn available_memory() -> Option<u64> {
    let t = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = t.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// How an FVPM campaign with `opts` computes `req`: every knob that the request does not
/// carry, in one line (the response's provenance).
pub fn solver_line(opts: &CampaignOptions, req: &ClosureRequest) -> String {
    let friction = opts
        .solver
        .friction
        .unwrap_or(req.sediment.friction_coefficient);
    format!(
        "fvpm {}{} coarsening={} zone-radius={} settle={}",
        opts.solver.describe(friction),
        if opts.elastic { " elastic" } else { "" },
        opts.coarsening,
        opts.zone_radius,
        opts.settle
    )
}

/// The checkpoint file name of the campaign `req` asks for with the knobs `opts`: a hash
/// of its condition, cards, fidelity and solver line (so that a node restarted with other
/// knobs starts its own file; the campaign checks the file's full identity on resume).
pub fn checkpoint_name(req: &ClosureRequest, opts: &CampaignOptions) -> String {
    let id = format!(
        "{:?} {:?} {:?} {:?} {}",
        req.condition,
        req.target,
        req.sediment,
        req.fidelity,
        solver_line(opts, req)
    );
    // FNV-1a, 64 bits: stable across builds and platforms.
    let h = id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    });
    format!("campaign-{h:016x}.ckpt")
}

/// Runs the FVPM campaign `req` asks for (its fidelity must be `fvpm`), resuming from
/// and writing to `checkpoint` when given, with progress and cancellation through `ctl`.
pub fn fvpm_campaign(
    req: &ClosureRequest,
    opts: &CampaignOptions,
    checkpoint: Option<PathBuf>,
    ctl: &Control,
    on_impact: &dyn Fn(&Campaign),
) -> Result<CampaignResult, ClosureFailure> {
    req.validate().map_err(|e| ClosureFailure::InvalidRequest {
        reason: e.to_string(),
    })?;
    let Fidelity::Fvpm {
        resolution,
        max_impacts,
        tolerance,
        seed,
    } = req.fidelity
    else {
        return Err(ClosureFailure::InvalidRequest {
            reason: "not an fvpm request".into(),
        });
    };
    let spec = Spec {
        zone_radius: opts.zone_radius,
        settle: opts.settle,
        ..Spec::new(
            req.condition,
            resolution as f64,
            max_impacts,
            tolerance,
            seed,
        )
    };
    let mut model = if opts.elastic {
        SolidModel::elastic(&req.target)
    } else {
        SolidModel::of(&req.target)
    };
    opts.solver
        .check()
        .map_err(|e| ClosureFailure::InvalidRequest {
            reason: e.to_string(),
        })?;
    let mut numerics = Numerics {
        coarsening: opts.coarsening,
        ..Numerics::default()
    };
    if let Some(limit) = opts.max_memory {
        // Estimated before anything is allocated.
        let particles =
            crate::solid::solver::sample_particles(&numerics, resolution as f64, opts.zone_radius);
        let needed = crate::solid::solver::campaign_bytes(particles);
        if needed > limit {
            return Err(ClosureFailure::TooLarge {
                needed_bytes: needed,
                limit_bytes: limit,
                particles,
            });
        }
    }
    let contact = opts
        .solver
        .apply(&mut model, &mut numerics, &req.target, &req.sediment);
    Campaign::new(spec, model, numerics, contact, &req.sediment)
        .and_then(|c| {
            campaign::run(
                c,
                checkpoint.as_deref(),
                &|c| {
                    ctl.set_progress(
                        (c.records().len() as f64 / c.spec().max_impacts as f64).min(0.999),
                    );
                    on_impact(c);
                },
                &|| ctl.cancel.load(Ordering::Relaxed),
            )
        })
        .map_err(|e| match e {
            CampaignError::Solid {
                source: SolidError::Cancelled,
                ..
            } => ClosureFailure::Interrupted {
                node_id: req.node_id.clone(),
            },
            CampaignError::Parameters(e) => ClosureFailure::InvalidRequest {
                reason: e.to_string(),
            },
            e => ClosureFailure::SolverFailed {
                reason: e.to_string(),
            },
        })
}

/// The closure values of a campaign. Refused (as a solver failure naming the cause):
/// a campaign with damage whose incubation was not over (no particle failed, so there
/// is no steady-state rate, only a detection limit) when `need_steady` is set, and
/// values outside the protocol's ranges (a mean normal restitution above 1 at grazing
/// incidence, where the discrete surface kicks the sphere up).
pub fn values(r: &CampaignResult, need_steady: bool) -> Result<ClosureValues, ClosureFailure> {
    if need_steady && !r.rate.erosion_begun {
        return Err(ClosureFailure::SolverFailed {
            reason: format!(
                "incubation not over: no particle failed in {} impacts ({:.3e} kg of erodent; largest damage {:.3}); the erosion rate is below {:.3e} kg/kg — raise max_impacts",
                r.impacts,
                r.erodent_mass,
                r.records.last().map_or(0.0, |x| x.max_damage),
                r.rate.erosion_rate
            ),
        });
    }
    if need_steady && !r.rate.steady_state {
        return Err(ClosureFailure::SolverFailed {
            reason: format!(
                "not steady after {} impacts: the rate over the first half of the {} impacts after the incubation ({:.3e} kg/kg) and over the second ({:.3e} kg/kg) differ by more than their errors, or either half removed fewer than {} particles; the erosion rate is below {:.3e} kg/kg — raise max_impacts",
                r.impacts,
                r.impacts - r.rate.incubation_impacts,
                r.rate.half_rates[0],
                r.rate.half_rates[1],
                campaign::MIN_HALF_REMOVALS,
                r.rate.erosion_rate
            ),
        });
    }
    let v = ClosureValues {
        restitution_normal: r.restitution_normal,
        restitution_tangential: r.restitution_tangential,
        erosion_rate: r.rate.erosion_rate,
        restitution_normal_stderr: r.restitution_normal_stderr,
        restitution_tangential_stderr: r.restitution_tangential_stderr,
        erosion_rate_stderr: r.rate.erosion_rate_stderr,
        incubation_mass: r.rate.incubation_mass,
        impacts_simulated: r.impacts,
    };
    v.validate().map_err(|e| ClosureFailure::SolverFailed {
        reason: format!("the campaign's answer is unphysical: {e}"),
    })?;
    Ok(v)
}

/// Fidelities this build computes.
pub fn capabilities() -> protocol::Capabilities {
    protocol::Capabilities {
        fidelities: vec!["correlation".into(), "fvpm".into()],
        protocol_version: protocol::PROTOCOL_VERSION,
    }
}
