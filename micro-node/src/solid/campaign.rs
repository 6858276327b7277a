//! An impact campaign (§II.C.1 of the paper): one sample hit again and again by rigid
//! spheres at one condition, until the steady-state erosion rate is known to the
//! requested tolerance or the impacts run out.
//!
//! * The sample is the block of [`super::impact`], widened by the impact zone: its half
//!   width is ([`Numerics::sample_size`] + zone radius) sphere radii, its depth
//!   [`Numerics::sample_size`] radii, plus the damping layer.
//! * The first impact aims at the zone's centre (so that it is the impact of
//!   `micro-node impact`, compared with Hertz); impact `k` > 0 aims at a point drawn
//!   uniformly over the zone (a disc of `zone_radius` sphere radii) from its own
//!   stream, `Rng::stream(seed, k)`: the points do not
//!   depend on what came before, so a resumed campaign aims where the uninterrupted one
//!   would have. The sphere is launched where its straight path first touches the
//!   surface as it now is ([`super::impact::launch`]), moving downwards and along +x.
//! * After each rebound the waves are let die out ([`Impact::relax`]: `settle` transit
//!   times of the sample's depth at the bulk sound speed, with a uniform damping of one
//!   over that transit time), velocities are zeroed and the temperature is relaxed to
//!   the reference; residual stresses, plastic strain and damage stay.
//! * Per impact: normal and tangential restitution, eroded mass (particles whose damage
//!   reached 1). The steady-state erosion rate is the mean eroded mass per impact after
//!   the incubation over the sphere's mass — the slope of cumulative eroded over
//!   cumulative erodent mass — with the standard error of that mean; the incubation ends
//!   at the change point of the per-impact removals (the split into a before and an
//!   after of constant rates that fits best, [`rate`]). Least squares on the cumulative
//!   curve would give the same slope but understate its error (its residuals are
//!   correlated); the increments are independent.
//! * The campaign stops when the rate's relative standard error is under the tolerance
//!   with at least [`Spec::min_steady`] impacts after the incubation, or at the maximum
//!   impacts. A checkpoint (the whole sample and every impact's record) can be written
//!   after every impact and resumed from after a crash: the resumed campaign is the
//!   uninterrupted one, bit for bit.

use std::path::{Path, PathBuf};
use std::time::Instant;

use protocol::rng::Rng;
use protocol::{ImpactCondition, SedimentCard};
use serde::{Deserialize, Serialize};

use super::impact::{follow, hertz, launch};
use super::solver::{ContactLaw, Impact, Numerics, Sample, SolidError, SolidModel, impact_sample};

/// Default impact-zone radius, sphere radii.
pub const ZONE_RADIUS: f64 = 1.0;
/// Default settling between impacts, transit times of the sample's depth.
pub const SETTLE: f64 = 1.0;

/// What a campaign is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spec {
    /// The impact condition.
    pub condition: ImpactCondition,
    /// Solid particles per sediment diameter.
    pub resolution: f64,
    /// Most impacts, count.
    pub max_impacts: u32,
    /// Relative standard error of the erosion rate at which to stop, dimensionless.
    pub tolerance: f64,
    /// Seed of the impact points.
    pub seed: u64,
    /// Radius of the impact zone, sphere radii.
    pub zone_radius: f64,
    /// Settling time between impacts, transit times of the sample's depth at the bulk
    /// sound speed (0: velocities zeroed at once).
    pub settle: f64,
    /// Fewest impacts after the incubation before the tolerance may stop the campaign.
    pub min_steady: u32,
}

impl Spec {
    /// A campaign at `condition` with the defaults of the sample study (README): zone
    /// radius 1 sphere radius, settling over one transit time, at least 10 impacts after
    /// the incubation.
    pub fn new(
        condition: ImpactCondition,
        resolution: f64,
        max_impacts: u32,
        tolerance: f64,
        seed: u64,
    ) -> Self {
        Self {
            condition,
            resolution,
            max_impacts,
            tolerance,
            seed,
            zone_radius: ZONE_RADIUS,
            settle: SETTLE,
            min_steady: 10,
        }
    }

    fn check(&self) -> Result<(), SolidError> {
        let bad = |what: String| Err(SolidError::Parameters(what));
        if let Err(e) = protocol::validate_resolution("--resolution", self.resolution) {
            return bad(e.to_string());
        }
        if self.max_impacts == 0 {
            return bad("--impacts 0: a campaign needs at least one impact".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad(format!("--tolerance {}: must be > 0", self.tolerance));
        }
        if !(self.zone_radius.is_finite() && (0.0..=4.0).contains(&self.zone_radius)) {
            return bad(format!(
                "zone radius {}: 0 to 4 sphere radii",
                self.zone_radius
            ));
        }
        if !(self.settle.is_finite() && (0.0..=20.0).contains(&self.settle)) {
            return bad(format!("settle {}: 0 to 20 transit times", self.settle));
        }
        Ok(())
    }
}

/// One impact of a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImpactRecord {
    /// Aim point on the surface (x, y), m.
    pub point: [f64; 2],
    /// Rebound normal speed over impact normal speed, dimensionless.
    pub restitution_normal: f64,
    /// Rebound tangential speed over impact tangential speed (0 at normal incidence),
    /// dimensionless.
    pub restitution_tangential: f64,
    /// Mass removed by this impact (and the settling after it), kg.
    pub eroded_mass: f64,
    /// The part of it cut loose as fragments (particles no longer connected to the base),
    /// kg.
    pub detached_mass: f64,
    /// Time in contact, s.
    pub contact_time: f64,
    /// Largest contact force, N.
    pub peak_force: f64,
    /// Deepest sinking of the surface below where it started, after this impact, m.
    pub crater_depth: f64,
    /// Largest damage in the sample after this impact, dimensionless.
    pub max_damage: f64,
    /// Particle-steps of the impact and its settling.
    pub particle_steps: u64,
    /// Wall time of the impact and its settling, s.
    pub wall_time_s: f64,
}

/// The steady-state erosion rate of a campaign so far.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Steady-state erosion rate, kg of target per kg of erodent; before a steady state
    /// (`steady_state` false) the upper bound `erosion_rate_upper_bound`, never a 0 that
    /// could pass for a measured rate.
    pub erosion_rate: f64,
    /// Its standard error, kg/kg (with nothing eroded yet: the rate one removed particle
    /// would have given, a detection limit).
    pub erosion_rate_stderr: f64,
    /// Before a steady state: what the rate is known to be below, kg/kg — with nothing
    /// eroded, the 95 % Poisson bound (three surface particles over the erodent so far);
    /// eroding but not steady, the larger half-window rate plus two standard errors.
    /// None once steady.
    pub erosion_rate_upper_bound: Option<f64>,
    /// Impacts of the incubation.
    pub incubation_impacts: u32,
    /// Erodent mass of the incubation, kg (with nothing eroded yet: all of it so far, a
    /// lower bound).
    pub incubation_mass: f64,
    /// Particles have failed (or cannot: no damage model): the incubation is over.
    pub erosion_begun: bool,
    /// The rate is steady: after the incubation, the first and the second half of the
    /// impacts each removed at least [`MIN_HALF_REMOVALS`] particles' mass and their
    /// rates agree within two combined standard errors (or nothing can erode).
    pub steady_state: bool,
    /// Rates over the first and second half of the impacts after the incubation, kg/kg
    /// (NaN before erosion begins).
    pub half_rates: [f64; 2],
}

/// Fewest particles' worth of eroded mass in each half of the post-incubation impacts
/// before their rates can show a steady state.
pub const MIN_HALF_REMOVALS: f64 = 5.0;

/// The rate from per-impact eroded masses `eroded` (kg) of spheres of `sphere_mass`
/// (kg); `particle_mass` (kg) sets the detection limit while nothing is eroded.
///
/// The incubation ends at the change point b where a rate before and a rate after b
/// fit the removed-particle counts best (Poisson likelihood; b ≤ n − 2, so that at
/// least two impacts give the spread after it; the rate before no larger than after),
/// kept when it fits significantly better than one rate (BIC: 2Δℓ > 2 ln n); the rate is the mean after b over the sphere
/// mass, its standard error the increments' standard deviation over √(n − b). The rate
/// is steady when the two halves after b agree (see [`Rate::steady_state`]).
pub fn rate(eroded: &[f64], sphere_mass: f64, particle_mass: f64) -> Rate {
    let n = eroded.len();
    let total: f64 = eroded.iter().sum();
    if total <= 0.0 || n < 2 {
        let bound = 3.0 * particle_mass.max(total) / (n.max(1) as f64 * sphere_mass);
        return Rate {
            erosion_rate: bound,
            erosion_rate_stderr: particle_mass / (n.max(1) as f64 * sphere_mass),
            erosion_rate_upper_bound: Some(bound),
            incubation_impacts: n as u32,
            incubation_mass: n as f64 * sphere_mass,
            erosion_begun: false,
            steady_state: false,
            half_rates: [f64::NAN; 2],
        };
    }
    // Prefix sums of x and x² give every split's squared deviations in O(1).
    let mut s1 = vec![0.0; n + 1];
    let mut s2 = vec![0.0; n + 1];
    for (i, x) in eroded.iter().enumerate() {
        s1[i + 1] = s1[i] + x;
        s2[i + 1] = s2[i] + x * x;
    }
    let sse = |a: usize, b: usize| {
        let m = (b - a) as f64;
        if m == 0.0 {
            0.0
        } else {
            let s = s1[b] - s1[a];
            (s2[b] - s2[a]) - s * s / m
        }
    };
    // The split whose before and after fit the removals best, kept only where it fits
    // significantly better than one constant rate. Removals come a particle at a time,
    // sparse at first: the fit is the Poisson likelihood of the removed-particle counts
    // c_i = x_i / particle_mass (ℓ = C ln(C/m) − C for C removed over m impacts), and a
    // split must gain 2Δℓ > 2 ln n (the Bayesian information criterion for the change
    // point and the second rate).
    let ell = |a: usize, b: usize| {
        let c = (s1[b] - s1[a]) / particle_mass;
        let m = (b - a) as f64;
        if c > 0.0 { c * (c / m).ln() - c } else { 0.0 }
    };
    let whole = ell(0, n);
    let mut best = (whole, 0usize);
    for b in 1..=n - 2 {
        let before = s1[b] / b as f64;
        let after = (s1[n] - s1[b]) / (n - b) as f64;
        if before > after {
            continue;
        }
        let fit = ell(0, b) + ell(b, n);
        if fit > best.0 + 1e-12 * best.0.abs() {
            best = (fit, b);
        }
    }
    if 2.0 * (best.0 - whole) <= 2.0 * (n as f64).ln() {
        best = (whole, 0);
    }
    let b = best.1;
    // Mean and standard error of the mean of the increments over a..c.
    let stats = |a: usize, c: usize| {
        let m = (c - a) as f64;
        let mean = (s1[c] - s1[a]) / m;
        let var = if m > 1.0 {
            (sse(a, c) / (m - 1.0)).max(0.0)
        } else {
            0.0
        };
        (mean, (var / m).sqrt())
    };
    let (mean, se) = stats(b, n);
    let mid = b + (n - b) / 2;
    let (r1, se1) = stats(b, mid.max(b + 1));
    let (r2, se2) = stats(mid.max(b + 1).min(n - 1), n);
    let enough = |a: usize, c: usize| (s1[c] - s1[a]) / particle_mass >= MIN_HALF_REMOVALS;
    let steady = mid > b
        && enough(b, mid)
        && enough(mid, n)
        && (r1 - r2).abs() <= 2.0 * (se1 * se1 + se2 * se2).sqrt();
    let bound = (r1.max(r2).max(mean) + 2.0 * se) / sphere_mass;
    Rate {
        erosion_rate: if steady { mean / sphere_mass } else { bound },
        erosion_rate_stderr: se / sphere_mass,
        erosion_rate_upper_bound: (!steady).then_some(bound),
        incubation_impacts: b as u32,
        incubation_mass: b as f64 * sphere_mass,
        erosion_begun: true,
        steady_state: steady,
        half_rates: [r1 / sphere_mass, r2 / sphere_mass],
    }
}

/// Mean and standard error of the mean (0 with one value: no spread to measure).
fn mean_stderr(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count() as f64;
    if n == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = v.clone().sum::<f64>() / n;
    if n < 2.0 {
        return (mean, 0.0);
    }
    let var = v.map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// What a campaign gave.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignResult {
    /// Mean normal restitution over the impacts, dimensionless.
    pub restitution_normal: f64,
    /// Its standard error, dimensionless.
    pub restitution_normal_stderr: f64,
    /// Mean tangential restitution (0 at normal incidence), dimensionless.
    pub restitution_tangential: f64,
    /// Its standard error, dimensionless.
    pub restitution_tangential_stderr: f64,
    /// The steady-state erosion rate.
    #[serde(flatten)]
    pub rate: Rate,
    /// The rate's relative standard error reached the tolerance.
    pub converged: bool,
    /// Impacts simulated.
    pub impacts: u32,
    /// Total eroded mass, kg.
    pub eroded_mass: f64,
    /// The part of it cut loose as fragments, kg.
    pub detached_mass: f64,
    /// Total erodent mass, kg.
    pub erodent_mass: f64,
    /// The first impact's contact time, s.
    pub contact_time: f64,
    /// The first impact's peak force, N.
    pub peak_force: f64,
    /// The first impact's crater depth, m.
    pub crater_depth: f64,
    /// Hertz's contact time for the first impact (rigid sphere, elastic half-space), s.
    pub hertz_contact_time: f64,
    /// Hertz's peak force, N.
    pub hertz_peak_force: f64,
    /// Solid particles at the start.
    pub particles: usize,
    /// Particle-steps of the whole campaign.
    pub particle_steps: u64,
    /// Particle-steps per second of wall time (of the impacts simulated in this
    /// process), 1/s.
    pub particle_steps_per_second: f64,
    /// Wall time of the impacts (all of them, resumed ones included), s.
    pub wall_time_s: f64,
    /// Impacts taken from a checkpoint.
    pub resumed_impacts: u32,
    /// Every impact.
    pub records: Vec<ImpactRecord>,
}

/// What can stop a campaign.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The solid stopped (at the impact named).
    #[error("impact {impact}: {source}")]
    Solid {
        /// The impact, counted from 1.
        impact: u32,
        /// Why.
        source: SolidError,
    },
    /// The campaign's parameters are bad.
    #[error("{0}")]
    Parameters(SolidError),
    /// A checkpoint could not be read or written.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// A checkpoint: the campaign's identity, its records and the sample (`&Sample` when
/// written, `Sample` when read).
#[derive(Serialize, Deserialize)]
struct Checkpoint<S> {
    format: u32,
    key: String,
    records: Vec<ImpactRecord>,
    sample: S,
}

/// 4: the file is framed by [`CHECKPOINT_MAGIC`] and a CRC-32 of its body (damage is
/// refused, not resumed); 3: the sample keeps its kernel cloud (removed particles stay as
/// voids); 2: static–kinetic friction and friction heating (an earlier sample ran other
/// physics).
const CHECKPOINT_FORMAT: u32 = 4;

/// The first bytes of a checkpoint file; the body (bincode) follows, then the CRC-32 of
/// the body, little-endian.
const CHECKPOINT_MAGIC: &[u8; 8] = b"EROSCKPT";

/// The first setting where two campaign keys differ, as `theirs` against `ours`.
fn first_difference(theirs: &str, ours: &str) -> String {
    let split = |s: &str| -> Vec<String> {
        s.split([',', '{', '}', '(', ')'])
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty())
            .collect()
    };
    let (a, b) = (split(theirs), split(ours));
    match a.iter().zip(&b).find(|(x, y)| x != y) {
        Some((x, y)) => format!("it has `{x}` where this campaign has `{y}`"),
        None => "its settings are a prefix of this campaign's".into(),
    }
}

/// The checkpoint in `bytes`, or why they are not one: no header, a CRC that does not
/// match the body (any damage after writing), an unreadable body, another format.
fn read_checkpoint(bytes: &[u8]) -> Result<Checkpoint<Sample>, String> {
    let Some(framed) = bytes
        .strip_prefix(CHECKPOINT_MAGIC.as_slice())
        .filter(|b| b.len() >= 4)
    else {
        return Err(
                "not a checkpoint of this version (no EROSCKPT header: an older build's, or another file)".into(),
            );
    };
    let (body, crc) = framed.split_at(framed.len() - 4);
    let stored = u32::from_le_bytes(crc.try_into().expect("four bytes"));
    let got = crc32fast::hash(body);
    if got != stored {
        return Err(format!(
            "damaged: the body's CRC is {got:#010x}, the file says {stored:#010x} (the file changed after it was written); remove it to start afresh"
        ));
    }
    let bytes = body;
    let (ck, used): (Checkpoint<Sample>, usize) =
        bincode::serde::decode_from_slice(bytes, bincode::config::standard())
            .map_err(|e| format!("not a readable checkpoint ({e})"))?;
    if used != bytes.len() || ck.format != CHECKPOINT_FORMAT {
        return Err(format!(
            "not a checkpoint of this version (format {}, {} trailing bytes)",
            ck.format,
            bytes.len() - used
        ));
    }
    Ok(ck)
}

/// Whether `bytes` are a readable campaign checkpoint of this version (the check a resume
/// makes before anything else; the fuzzer's entry point).
pub fn check_checkpoint(bytes: &[u8]) -> Result<(), String> {
    read_checkpoint(bytes).map(|_| ())
}

/// A campaign in progress.
pub struct Campaign {
    spec: Spec,
    model: SolidModel,
    numerics: Numerics,
    contact: ContactLaw,
    sphere_mass: f64,
    sample: Sample,
    records: Vec<ImpactRecord>,
    particles: usize,
    particle_mass: f64,
    resumed: u32,
    key: String,
    hertz: (f64, f64),
    footprint: f64,
}

impl Campaign {
    /// A fresh sample for `spec`.
    pub fn new(
        spec: Spec,
        model: SolidModel,
        numerics: Numerics,
        contact: ContactLaw,
        sediment: &SedimentCard,
    ) -> Result<Self, CampaignError> {
        spec.check().map_err(CampaignError::Parameters)?;
        let d = spec.condition.diameter;
        let r = 0.5 * d;
        let (sample, footprint) =
            impact_sample(&model, &numerics, r, spec.resolution, spec.zone_radius)
                .map_err(CampaignError::Parameters)?;
        let sphere_mass = sediment.density * std::f64::consts::FRAC_PI_6 * d * d * d;
        let vn = spec.condition.speed * spec.condition.angle.to_radians().sin();
        // What decides the impacts (not when to stop: a checkpoint may be resumed with
        // more impacts or another tolerance, and extends the same campaign).
        let decides = Spec {
            max_impacts: 0,
            tolerance: 0.0,
            min_steady: 0,
            ..spec
        };
        let key = format!(
            "{decides:?} {model:?} {numerics:?} {contact:?} sphere {:e} kg",
            sphere_mass
        );
        Ok(Self {
            particles: sample.len(),
            // One surface particle's mass under the zone: the detection limit's unit.
            particle_mass: {
                let top: Vec<f64> = sample
                    .x0
                    .iter()
                    .zip(&sample.mass)
                    .filter(|(x, _)| x[2] > -sample.dx && x[0].hypot(x[1]) <= footprint)
                    .map(|(_, m)| *m)
                    .collect();
                top.iter().sum::<f64>() / top.len().max(1) as f64
            },
            hertz: hertz(contact.e_star, sphere_mass, r, vn),
            spec,
            model,
            numerics,
            contact,
            sphere_mass,
            sample,
            records: Vec::new(),
            resumed: 0,
            key,
            footprint,
        })
    }

    /// Continues from the checkpoint at `path` when it exists and was written for this
    /// very campaign (same condition, models, knobs, seed; the maximum impacts and the
    /// tolerance may differ: a finished campaign can be extended); a checkpoint of another
    /// campaign, or one that cannot be read, is an error naming the file (it is left
    /// alone). Returns whether it resumed.
    pub fn resume(&mut self, path: &Path) -> Result<bool, CampaignError> {
        let bad = |reason: String| CampaignError::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
            Err(e) => return Err(bad(e.to_string())),
        };
        let ck = read_checkpoint(&bytes).map_err(bad)?;
        if ck.key != self.key {
            return Err(bad(format!(
                "written for another campaign ({}); remove it or choose another path",
                first_difference(&ck.key, &self.key)
            )));
        }
        self.sample = ck.sample.restore().map_err(|e| bad(e.to_string()))?;
        self.resumed = ck.records.len() as u32;
        self.records = ck.records;
        Ok(true)
    }

    /// Writes the checkpoint to `path` (through a temporary file and a rename, so a
    /// crash mid-write leaves the previous checkpoint whole).
    pub fn save(&self, path: &Path) -> Result<(), CampaignError> {
        let bad = |reason: String| CampaignError::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        let ck = Checkpoint {
            format: CHECKPOINT_FORMAT,
            key: self.key.clone(),
            records: self.records.clone(),
            sample: &self.sample,
        };
        let body = bincode::serde::encode_to_vec(&ck, bincode::config::standard())
            .map_err(|e| bad(e.to_string()))?;
        let mut bytes = Vec::with_capacity(body.len() + 12);
        bytes.extend_from_slice(CHECKPOINT_MAGIC);
        bytes.extend_from_slice(&body);
        bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        protocol::files::replace_atomically(path, &path.with_extension("tmp"), &bytes)
            .map_err(|e| bad(e.to_string()))
    }

    /// What the campaign was asked to do.
    pub fn spec(&self) -> &Spec {
        &self.spec
    }

    /// The impacts so far.
    pub fn records(&self) -> &[ImpactRecord] {
        &self.records
    }

    /// The sample as it is now.
    pub fn sample(&self) -> &Sample {
        &self.sample
    }

    /// The rate so far.
    pub fn rate(&self) -> Rate {
        if self.model.damage.is_none() {
            // Nothing can be removed: the rate is exactly zero.
            return Rate {
                erosion_rate: 0.0,
                erosion_rate_stderr: 0.0,
                erosion_rate_upper_bound: None,
                incubation_impacts: 0,
                incubation_mass: 0.0,
                erosion_begun: true,
                steady_state: true,
                half_rates: [0.0; 2],
            };
        }
        let eroded: Vec<f64> = self.records.iter().map(|r| r.eroded_mass).collect();
        rate(&eroded, self.sphere_mass, self.particle_mass)
    }

    /// Whether the rate is known to the tolerance (with no damage model: the normal
    /// restitution, after three impacts).
    pub fn converged(&self) -> bool {
        let n = self.records.len() as u32;
        if self.model.damage.is_none() {
            let (e, se) = mean_stderr(self.records.iter().map(|r| r.restitution_normal));
            return n >= 3 && se <= self.spec.tolerance * e.abs();
        }
        let r = self.rate();
        r.steady_state
            && n - r.incubation_impacts >= self.spec.min_steady
            && r.erosion_rate > 0.0
            && r.erosion_rate_stderr <= self.spec.tolerance * r.erosion_rate
    }

    /// Whether the campaign is over: converged, or the impacts are spent.
    pub fn done(&self) -> bool {
        self.records.len() as u32 >= self.spec.max_impacts || self.converged()
    }

    /// One more impact (and the settling after it).
    pub fn impact(&mut self, cancel: &dyn Fn() -> bool) -> Result<&ImpactRecord, CampaignError> {
        let k = self.records.len() as u64;
        let solid = |source| CampaignError::Solid {
            impact: k as u32 + 1,
            source,
        };
        let t0 = Instant::now();
        let c = self.spec.condition;
        let r = 0.5 * c.diameter;
        // The first impact at the zone's centre (the one compared with Hertz), the others
        // uniform over the disc.
        let point = if k == 0 {
            [0.0, 0.0]
        } else {
            let mut rng = Rng::stream(self.spec.seed, k);
            let (rho, phi) = (
                self.spec.zone_radius * r * rng.uniform().sqrt(),
                std::f64::consts::TAU * rng.uniform(),
            );
            [rho * phi.cos(), rho * phi.sin()]
        };
        let (sa, ca) = c.angle.to_radians().sin_cos();
        let (vn, vt) = (c.speed * sa, c.speed * ca);
        let mut sphere = launch(
            &self.sample,
            self.contact.particle_radius,
            point,
            r,
            self.sphere_mass,
            [vt, 0.0, -vn],
        );
        let run = Impact {
            model: &self.model,
            numerics: self.numerics,
            contact: self.contact,
        };
        let eroded_before = self.sample.eroded_mass;
        let detached_before = self.sample.detached_mass;
        let n0 = self.sample.len() as u64;
        let followed = follow(
            &run,
            &mut self.sample,
            &mut sphere,
            self.footprint,
            40.0 * self.hertz.0,
            cancel,
        )
        .map_err(solid)?;
        let v = sphere.velocity;
        let (restitution_normal, restitution_tangential) =
            (v[2] / vn, if vt > 1e-9 * c.speed { v[0] / vt } else { 0.0 });
        if !(restitution_normal.is_finite() && restitution_tangential.is_finite()) {
            return Err(solid(SolidError::Parameters(format!(
                "non-finite rebound velocity {v:?}"
            ))));
        }
        // The waves die out before the next impact.
        let depth = self.sample.x0.iter().map(|x| -x[2]).fold(0.0f64, f64::max);
        let transit = depth / self.model.eos.a;
        let settle_steps = if self.spec.settle > 0.0 {
            run.relax(
                &mut self.sample,
                self.spec.settle * transit,
                1.0 / transit,
                cancel,
            )
            .map_err(solid)?
        } else {
            run.relax(&mut self.sample, 0.0, 0.0, cancel)
                .map_err(solid)?
        };
        let smp = &self.sample;
        let crater_depth = smp.crater_depth();
        self.records.push(ImpactRecord {
            point,
            restitution_normal,
            restitution_tangential,
            eroded_mass: smp.eroded_mass - eroded_before,
            detached_mass: smp.detached_mass - detached_before,
            contact_time: followed.contact_time,
            peak_force: followed.peak_force,
            crater_depth,
            max_damage: smp.damage.iter().copied().fold(0.0, f64::max),
            particle_steps: n0 * (followed.steps + settle_steps) as u64,
            wall_time_s: t0.elapsed().as_secs_f64(),
        });
        Ok(self.records.last().expect("just pushed"))
    }

    /// What the campaign gave so far.
    pub fn result(&self) -> CampaignResult {
        let recs = &self.records;
        let (en, en_se) = mean_stderr(recs.iter().map(|r| r.restitution_normal));
        let (et, et_se) = mean_stderr(recs.iter().map(|r| r.restitution_tangential));
        let rate = self.rate();
        let first = recs.first();
        let wall: f64 = recs.iter().map(|r| r.wall_time_s).sum();
        let fresh = &recs[(self.resumed as usize).min(recs.len())..];
        let fresh_wall: f64 = fresh.iter().map(|r| r.wall_time_s).sum();
        let fresh_steps: u64 = fresh.iter().map(|r| r.particle_steps).sum();
        CampaignResult {
            restitution_normal: en,
            restitution_normal_stderr: en_se,
            restitution_tangential: et,
            restitution_tangential_stderr: et_se,
            converged: self.converged(),
            rate,
            impacts: recs.len() as u32,
            eroded_mass: recs.iter().map(|r| r.eroded_mass).sum(),
            detached_mass: recs.iter().map(|r| r.detached_mass).sum(),
            erodent_mass: recs.len() as f64 * self.sphere_mass,
            contact_time: first.map_or(f64::NAN, |r| r.contact_time),
            peak_force: first.map_or(f64::NAN, |r| r.peak_force),
            crater_depth: first.map_or(f64::NAN, |r| r.crater_depth),
            hertz_contact_time: self.hertz.0,
            hertz_peak_force: self.hertz.1,
            particles: self.particles,
            particle_steps: recs.iter().map(|r| r.particle_steps).sum(),
            particle_steps_per_second: if fresh_wall > 0.0 {
                fresh_steps as f64 / fresh_wall
            } else {
                0.0
            },
            wall_time_s: wall,
            resumed_impacts: self.resumed,
            records: recs.clone(),
        }
    }
}

/// Runs a whole campaign: resumes from `checkpoint` when given and present, writes it
/// after every impact, shows the campaign to `progress` after every impact and stops with
/// [`SolidError::Cancelled`] when `cancel` says so (the checkpoint then holds every
/// finished impact).
pub fn run(
    mut c: Campaign,
    checkpoint: Option<&Path>,
    progress: &dyn Fn(&Campaign),
    cancel: &dyn Fn() -> bool,
) -> Result<CampaignResult, CampaignError> {
    if let Some(p) = checkpoint
        && c.resume(p)?
    {
        tracing::info!(
            "resumed the campaign of {} after impact {}",
            p.display(),
            c.records().len()
        );
    }
    while !c.done() {
        c.impact(cancel)?;
        if let Some(p) = checkpoint {
            c.save(p)?;
        }
        progress(&c);
    }
    Ok(c.result())
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::MaterialCard;

    fn cards() -> (MaterialCard, SedimentCard) {
        (
            MaterialCard::builtin("copper-c1020").unwrap(),
            SedimentCard::builtin("silica").unwrap(),
        )
    }

    /// The same records (wall times aside) and the same sample, byte for byte.
    fn assert_same_campaign(a: &Campaign, b: &Campaign) {
        let strip = |r: &[ImpactRecord]| -> Vec<ImpactRecord> {
            r.iter()
                .map(|x| ImpactRecord {
                    wall_time_s: 0.0,
                    ..*x
                })
                .collect()
        };
        assert_eq!(strip(a.records()), strip(b.records()));
        let bytes =
            |s: &Sample| bincode::serde::encode_to_vec(s, bincode::config::standard()).unwrap();
        assert_eq!(bytes(a.sample()), bytes(b.sample()));
    }

    /// Damage constants that fail copper at ~1 % plastic strain.
    fn weak(t: &MaterialCard) -> SolidModel {
        let mut m = SolidModel::of(t);
        if let Some(d) = &mut m.damage {
            d.d = [0.05, 0.0, 0.0, 0.0, 0.0];
        }
        m
    }

    /// A coarse campaign (4 particles per diameter, 100 µm at 100 m/s, normal).
    fn coarse(max_impacts: u32, model: impl Fn(&MaterialCard) -> SolidModel) -> Campaign {
        let (t, s) = cards();
        let spec = Spec::new(
            ImpactCondition {
                speed: 100.0,
                angle: 90.0,
                diameter: 1e-4,
            },
            4.0,
            max_impacts,
            0.05,
            7,
        );
        Campaign::new(
            spec,
            model(&t),
            Numerics::default(),
            ContactLaw::rigid(&t, &s),
            &s,
        )
        .unwrap()
    }

    #[test]
    fn the_settling_leaves_the_sample_nearly_at_rest_and_at_the_reference_temperature() {
        // One 100 m/s impact at 4 particles per diameter, then the settling. The heat is
        // reset before the settling (its thermal pressure is a wave the settling
        // damps): afterwards the free sample is nearly still. The former order (settle
        // hot, reset after, which launches the thermal wave into the next impact) is
        // measured beside it.
        use super::super::solver::Sphere;
        let (t, sed) = cards();
        let model = SolidModel::of(&t);
        let numerics = Numerics::default();
        let contact = ContactLaw::rigid(&t, &sed);
        let run = Impact {
            model: &model,
            numerics,
            contact,
        };
        let r = 0.5e-4;
        let mass = sed.density * std::f64::consts::FRAC_PI_6 * 8.0 * r * r * r;
        let hit = || {
            let (mut smp, footprint) = impact_sample(&model, &numerics, r, 4.0, 0.0).unwrap();
            let mut sphere = launch(&smp, 0.5, [0.0; 2], r, mass, [0.0, 0.0, -100.0]);
            follow(&run, &mut smp, &mut sphere, footprint, 1e-5, &|| false).unwrap();
            smp
        };
        let depth = |smp: &Sample| smp.x0.iter().map(|x| -x[2]).fold(0.0f64, f64::max);
        let far = || Sphere {
            centre: [0.0, 0.0, 1.0],
            velocity: [0.0; 3],
            radius: r,
            mass,
            omega: [0.0; 3],
        };
        // The largest kinetic energy of the free, undamped-beyond-its-layer sample over a
        // transit time, J.
        let free = |smp: &mut Sample| {
            let (mut time, mut worst, mut sp) = (0.0, 0.0f64, far());
            let transit = depth(smp) / model.eos.a;
            while time < transit {
                time += run.step(smp, &mut sp).unwrap().dt;
                worst = worst.max(smp.kinetic_energy());
            }
            worst
        };
        let mut now = hit();
        assert!(now.temperature.iter().any(|&x| x > model.eos.t0 + 1.0));
        let transit = depth(&now) / model.eos.a;
        run.relax(&mut now, transit, 1.0 / transit, &|| false)
            .unwrap();
        assert!(now.temperature.iter().all(|&x| x == model.eos.t0));
        let quiet = free(&mut now);
        // The former order, by hand: settle hot, then reset the heat.
        let mut before = hit();
        for z in &mut before.zeta {
            *z += 1.0 / transit;
        }
        let (mut time, mut sp) = (0.0, far());
        while time < transit {
            time += run.step(&mut before, &mut sp).unwrap().dt;
        }
        for z in &mut before.zeta {
            *z -= 1.0 / transit;
        }
        before.u.iter_mut().for_each(|u| *u = [0.0; 3]);
        before
            .temperature
            .iter_mut()
            .for_each(|x| *x = model.eos.t0);
        let wave = free(&mut before);
        let e_impact = 0.5 * mass * 100.0 * 100.0;
        eprintln!(
            "kinetic energy after the settling, over the impact energy: {:.2e} (heat reset first), {:.2e} (reset after)",
            quiet / e_impact,
            wave / e_impact
        );
        // Measured: 1.73e-3 and 1.71e-3 — the order of the reset barely matters at this
        // resolution; what motion is left comes from the residual stresses the zeroed
        // velocities leave unbalanced, a thousandth of the next impact's energy.
        assert!(
            quiet < 5e-3 * e_impact && wave < 5e-3 * e_impact,
            "{quiet} vs {wave}"
        );
    }

    #[test]
    fn a_resumed_campaign_is_the_uninterrupted_one_bit_for_bit() {
        let dir = std::env::temp_dir().join(format!("micro-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.ckpt");
        let mut whole = coarse(3, SolidModel::of);
        for _ in 0..3 {
            whole.impact(&|| false).unwrap();
        }
        let mut first = coarse(3, SolidModel::of);
        for _ in 0..2 {
            first.impact(&|| false).unwrap();
        }
        first.save(&path).unwrap();
        drop(first);
        let mut resumed = coarse(3, SolidModel::of);
        assert!(resumed.resume(&path).unwrap());
        resumed.impact(&|| false).unwrap();
        assert_same_campaign(&whole, &resumed);
        assert_eq!(resumed.result().resumed_impacts, 2);
        // The first impact aims at the centre, the next ones elsewhere in the zone.
        assert_eq!(whole.records()[0].point, [0.0, 0.0]);
        assert!(whole.records()[1].point != whole.records()[2].point);
        for r in whole.records() {
            assert!(r.point[0].hypot(r.point[1]) <= 50e-6 + 1e-12);
        }
        // Another campaign's checkpoint is refused, naming the file; so is garbage.
        let mut other = Campaign::new(
            Spec::new(
                ImpactCondition {
                    speed: 50.0,
                    angle: 90.0,
                    diameter: 1e-4,
                },
                4.0,
                3,
                0.05,
                7,
            ),
            SolidModel::of(&cards().0),
            Numerics::default(),
            ContactLaw::rigid(&cards().0, &cards().1),
            &cards().1,
        )
        .unwrap();
        let e = other.resume(&path).unwrap_err().to_string();
        assert!(
            e.contains("c.ckpt")
                && e.contains("another campaign")
                && e.contains("`speed: 100.0` where this campaign has `speed: 50.0`")
                && e.len() < 300,
            "{e}"
        );
        // Any flipped byte or cut is refused as damage, never resumed.
        let good = std::fs::read(&path).unwrap();
        for at in [
            8,
            good.len() / 3,
            good.len() / 2,
            good.len() - 5,
            good.len() - 1,
        ] {
            let mut bad = good.clone();
            bad[at] ^= 0x10;
            std::fs::write(&path, &bad).unwrap();
            let e = coarse(3, SolidModel::of)
                .resume(&path)
                .unwrap_err()
                .to_string();
            assert!(e.contains("damaged"), "byte {at}: {e}");
        }
        std::fs::write(&path, &good[..good.len() - 100]).unwrap();
        let e = coarse(3, SolidModel::of)
            .resume(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("damaged"), "cut: {e}");
        std::fs::write(&path, b"not a checkpoint").unwrap();
        let e = coarse(3, SolidModel::of)
            .resume(&path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.ckpt") && e.contains("not"), "{e}");
        assert!(!coarse(3, SolidModel::of).resume(&dir.join("none")).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn no_flip_nor_cut_of_a_checkpoint_is_resumed() {
        // Random single-bit flips anywhere, random cuts, and runs of garbage bytes: every
        // one is refused (CRC-32 catches any single-bit error and any burst of up to 32
        // bits; the rest with probability 1 − 2⁻³²), never decoded as a sample.
        let mut c = coarse(3, SolidModel::of);
        c.impact(&|| false).unwrap();
        let dir = std::env::temp_dir().join(format!("micro-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.ckpt");
        c.save(&path).unwrap();
        let good = std::fs::read(&path).unwrap();
        assert!(read_checkpoint(&good).is_ok());
        let mut seed = 11u64;
        let mut next = |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        for case in 0..600 {
            let mut bad = good.clone();
            let at = next(bad.len());
            match case % 3 {
                0 => bad[at] ^= 1 << next(8),
                1 => bad.truncate(at),
                _ => {
                    for b in bad.iter_mut().skip(at).take(1 + next(16)) {
                        *b = next(256) as u8;
                    }
                    if bad == good {
                        continue;
                    }
                }
            }
            let e = read_checkpoint(&bad).err();
            assert!(e.is_some(), "case {case}: damage at byte {at} was resumed");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_weak_target_erodes_from_the_first_impacts_and_the_mass_adds_up() {
        // Damage constants that fail copper at ~1 % plastic strain: particles are
        // removed from the first impacts on, so the rate is steady with no incubation
        // and the eroded mass is the removed particles' mass.
        let mut c = coarse(6, weak);
        let m0: f64 = c.sample().mass.iter().sum();
        while !c.done() {
            c.impact(&|| false).unwrap();
        }
        let r = c.result();
        let m1: f64 = c.sample().mass.iter().sum();
        assert!(r.eroded_mass > 0.0, "{r:?}");
        assert!(((m0 - m1) - r.eroded_mass).abs() < 1e-9 * m0);
        assert!(
            r.rate.erosion_begun && r.rate.erosion_rate > 0.0,
            "{:?}",
            r.rate
        );
        assert!(r.rate.incubation_impacts <= 3, "{:?}", r.rate);
        assert!(r.rate.erosion_rate_stderr.is_finite());
        assert!(r.rate.erosion_rate <= r.eroded_mass / (r.erodent_mass * 0.1));
        assert!(r.restitution_normal > 0.0 && r.restitution_normal < 1.0);
        assert_eq!(r.impacts, 6);
    }

    #[test]
    fn an_eroding_campaign_resumes_bit_for_bit_whatever_the_threads() {
        // Removals from the first impact on (the weak target): the voids and the
        // filtered geometry must survive a checkpoint, and one thread must give what two
        // give.
        let pool = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        };
        let whole = pool(1).install(|| {
            let mut c = coarse(4, weak);
            for _ in 0..4 {
                c.impact(&|| false).unwrap();
            }
            c
        });
        assert!(whole.sample().eroded_mass > 0.0);
        let dir = std::env::temp_dir().join(format!("micro-ckpt-w-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("w.ckpt");
        let resumed = pool(2).install(|| {
            let mut first = coarse(4, weak);
            for _ in 0..2 {
                first.impact(&|| false).unwrap();
            }
            first.save(&path).unwrap();
            let mut c = coarse(4, weak);
            assert!(c.resume(&path).unwrap());
            for _ in 0..2 {
                c.impact(&|| false).unwrap();
            }
            c
        });
        assert_same_campaign(&whole, &resumed);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_elastic_campaign_erodes_nothing_and_stops_once_restitution_is_known() {
        let mut c = coarse(20, SolidModel::elastic);
        while !c.done() {
            c.impact(&|| false).unwrap();
        }
        let r = c.result();
        assert!(r.impacts >= 3 && r.impacts < 20, "{}", r.impacts);
        assert_eq!((r.rate.erosion_rate, r.eroded_mass), (0.0, 0.0));
        assert!(r.converged && r.restitution_normal_stderr <= 0.05 * r.restitution_normal);
        assert!(
            r.restitution_normal > 0.4 && r.restitution_normal < 1.0,
            "{r:?}"
        );
    }

    #[test]
    fn a_cancelled_campaign_stops_with_a_typed_error() {
        let mut c = coarse(3, SolidModel::of);
        let e = c.impact(&|| true).unwrap_err();
        assert!(matches!(
            e,
            CampaignError::Solid {
                impact: 1,
                source: SolidError::Cancelled
            }
        ));
        assert!(c.records().is_empty());
    }

    #[test]
    fn the_rate_is_the_mean_after_the_change_point() {
        // Ten impacts of incubation, then one unit per impact with a ±0.5 alternation:
        // incubation 10, rate 1 per sphere mass 2 = 0.5, stderr sd/√n.
        let mut x = vec![0.0; 10];
        x.extend((0..20).map(|i| if i % 2 == 0 { 1.5 } else { 0.5 }));
        let r = rate(&x, 2.0, 0.1);
        assert_eq!(r.incubation_impacts, 10);
        assert!((r.incubation_mass - 20.0).abs() < 1e-12);
        assert!((r.erosion_rate - 0.5).abs() < 1e-12, "{r:?}");
        let sd = (20.0 * 0.25 / 19.0f64).sqrt();
        assert!((r.erosion_rate_stderr - sd / 20f64.sqrt() / 2.0).abs() < 1e-12);
        assert!(r.steady_state);
    }

    #[test]
    fn sparse_removals_after_a_long_incubation_are_found() {
        // The 60° campaign's pattern: nothing for 76 impacts, then 9 particles over 74.
        let mut x = vec![0.0; 150];
        for (k, i) in [76, 91, 99, 110, 132, 138, 143, 147].iter().enumerate() {
            x[*i] = if k == 3 { 2.0 } else { 1.0 };
        }
        let r = rate(&x, 10.0, 1.0);
        assert_eq!(r.incubation_impacts, 76, "{r:?}");
        // Five particles in the first half, four in the second: too few to call steady;
        // the rate is then the upper bound.
        assert!(r.erosion_begun && !r.steady_state, "{r:?}");
        assert!((r.half_rates[0] - 5.0 / 37.0 / 10.0).abs() < 1e-12, "{r:?}");
        assert!((r.half_rates[1] - 4.0 / 37.0 / 10.0).abs() < 1e-12, "{r:?}");
        let bound = 5.0 / 37.0 / 10.0 + 2.0 * r.erosion_rate_stderr;
        assert!((r.erosion_rate - bound).abs() < 1e-12, "{r:?}");
        assert_eq!(r.erosion_rate_upper_bound, Some(r.erosion_rate));
    }

    #[test]
    fn a_rate_still_climbing_is_not_steady() {
        // After the change point the removals double from the first half to the second:
        // the halves disagree by far more than their errors.
        let mut x = vec![0.0; 10];
        x.extend((0..40).map(|i| {
            if i < 20 {
                1.0 + 0.1 * (i % 2) as f64
            } else {
                2.0 + 0.1 * (i % 2) as f64
            }
        }));
        let r = rate(&x, 1.0, 0.1);
        assert!(r.erosion_begun && !r.steady_state, "{r:?}");
        assert!(
            r.erosion_rate_upper_bound.unwrap() > r.half_rates[1],
            "{r:?}"
        );
        // The same removals at a constant rate are steady, the rate their mean.
        let mut y = vec![0.0; 10];
        y.extend((0..40).map(|i| 1.5 + 0.1 * (i % 2) as f64));
        let r = rate(&y, 1.0, 0.1);
        assert!(
            r.steady_state && r.erosion_rate_upper_bound.is_none(),
            "{r:?}"
        );
        assert!((r.erosion_rate - 1.55).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn nothing_eroded_is_a_detection_limit_not_a_rate() {
        let r = rate(&[0.0; 8], 2.0, 0.1);
        assert!(!r.steady_state && !r.erosion_begun);
        // Three particles over the erodent: the 95 % Poisson bound, never a 0.
        assert!((r.erosion_rate - 0.3 / 16.0).abs() < 1e-15);
        assert_eq!(r.erosion_rate_upper_bound, Some(r.erosion_rate));
        assert!((r.erosion_rate_stderr - 0.1 / 16.0).abs() < 1e-15);
        assert_eq!(r.incubation_impacts, 8);
    }

    #[test]
    fn steady_erosion_from_the_start_has_no_incubation() {
        let x: Vec<f64> = (0..12).map(|i| 1.0 + 0.1 * (i % 3) as f64).collect();
        let r = rate(&x, 1.0, 0.1);
        assert_eq!(r.incubation_impacts, 0, "{r:?}");
        assert!((r.erosion_rate - 1.1).abs() < 1e-12);
    }
}
