//! `macro-node closure study`: the adaptive closure refinement against the smallest
//! uniform full-factorial grid, on a known ground truth.
//!
//! * Truths: [`TruthKind::Correlation`] (Thornton restitution and Oka erosion, the
//!   `correlation` fidelity itself) and [`TruthKind::SyntheticPeak`], a harder erosion
//!   field E = E₀ (v/v₀)^{n(d)} g(α) (d/d₀)^{0.2} with a sharp peak in angle,
//!   g(α) = sin(α)^{0.6} (1 + 4 exp(−(α − 30°)² / (2 · (4°)²))), and a speed exponent that
//!   drifts with diameter, n(d) = 2.2 + 0.5 tanh(1.2 ln(d / d₀)) (1.7 to 2.7 over the
//!   diameters), E₀ = 2 mg/kg at v₀ = 10 m/s, d₀ = 100 µm; its restitution is the
//!   correlation's.
//! * Impacts ([`sample_impacts`]): speeds log-uniform over 0.5–15 m/s; angles 45 % near
//!   normal incidence (90° − |N(0, 10°)|), 35 % around 30° (N(30°, 6°)), 20 % uniform over
//!   5–90° (all clipped to 5–90°); diameters Weibull (scale 150 µm, shape 2, clipped to
//!   20–600 µm); each impact carries the mass of its sphere (sediment density).
//! * Adaptive: [`crate::refine::drive`] from an empty table to the tolerance, with an
//!   in-process sampler that evaluates the truth (what a micro-node of that fidelity
//!   would answer).
//! * Uniform: full-factorial grids, n points per axis uniform in (ln v, α, ln d) over the
//!   same sampled box, n ∈ {2, 3, 4, 5, 6, 7, 8, 9, 11, 13, 17, 21, 25, 33}; the smallest
//!   (by run count) whose estimated error of the total is under the tolerance, the same
//!   test the adaptive loop stops on (`uniform_runs`). Reported beside it: the smallest
//!   grid whose *actual* error is under the tolerance and stays under it when any one axis
//!   is refined one step (`uniform_oracle_runs`): a user never knows the truth, so that
//!   figure is an optimistic bound for the uniform approach.
//! * Bound rate: repeated trials with other impact samples; the fraction of trials whose
//!   estimated error is at least the actual error.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use closure::interp::{Extrapolation, Interpolator};
use closure::refine::{Impact, Lattice, RefineOptions, Refiner, estimate};
use closure::table::{ClosureTable, Provenance, Sample};
use protocol::{ClosureValues, Fidelity, ImpactCondition, MaterialCard, SedimentCard};
use serde::Serialize;

use crate::refine::{Answered, RefineError, Sampler, StopReason, drive};
use crate::rng::Rng;

/// Which ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruthKind {
    /// The correlation fidelity.
    Correlation,
    /// The synthetic field with a sharp angle peak and a drifting speed exponent.
    SyntheticPeak,
}

impl std::str::FromStr for TruthKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "correlation" => Ok(Self::Correlation),
            "synthetic-peak" => Ok(Self::SyntheticPeak),
            _ => Err(format!(
                "truth {s:?}: expected correlation or synthetic-peak"
            )),
        }
    }
}

/// A ground truth.
#[derive(Debug, Clone)]
pub struct Truth {
    /// Which.
    pub kind: TruthKind,
    /// Target card.
    pub target: MaterialCard,
    /// Sediment card.
    pub sediment: SedimentCard,
}

impl Truth {
    /// Closure values at `c`.
    pub fn values(&self, c: &ImpactCondition) -> ClosureValues {
        let mut v = closure::correlation::evaluate(c, &self.target, &self.sediment)
            .unwrap_or_else(|e| panic!("truth at {c:?}: {e}"));
        if self.kind == TruthKind::SyntheticPeak {
            v.erosion_rate = synthetic_peak_erosion(c);
        }
        v
    }

    /// Erosion rate at `c`, kg/kg.
    pub fn erosion_rate(&self, c: &ImpactCondition) -> f64 {
        match self.kind {
            TruthKind::Correlation => {
                closure::oka::erosion_rate(&self.target, c.speed, c.angle, c.diameter)
            }
            TruthKind::SyntheticPeak => synthetic_peak_erosion(c),
        }
    }
}

/// The synthetic-peak erosion rate, kg/kg.
pub fn synthetic_peak_erosion(c: &ImpactCondition) -> f64 {
    let (d0, v0, e0) = (1e-4, 10.0, 2e-6);
    let n = 2.2 + 0.5 * (1.2 * (c.diameter / d0).ln()).tanh();
    let a = c.angle;
    let g = a.to_radians().sin().powf(0.6) * (1.0 + 4.0 * (-(a - 30.0).powi(2) / 32.0).exp());
    e0 * (c.speed / v0).powf(n) * g * (c.diameter / d0).powf(0.2)
}

/// A realistic ledger of `n` impacts (see the module documentation).
pub fn sample_impacts(n: usize, seed: u64, sediment_density: f64) -> Vec<Impact> {
    let mut r = Rng::new(seed);
    (0..n)
        .map(|_| {
            let speed = (0.5f64.ln() + r.uniform() * (15.0f64 / 0.5).ln()).exp();
            let pick = r.uniform();
            let angle = if pick < 0.45 {
                90.0 - (10.0 * r.normal()).abs()
            } else if pick < 0.80 {
                30.0 + 6.0 * r.normal()
            } else {
                5.0 + 85.0 * r.uniform()
            }
            .clamp(5.0, 90.0);
            let diameter = (150e-6 * (-(1.0 - r.uniform()).ln()).powf(0.5)).clamp(20e-6, 600e-6);
            Impact {
                condition: ImpactCondition {
                    speed,
                    angle,
                    diameter,
                },
                mass: sediment_density * std::f64::consts::PI / 6.0 * diameter.powi(3),
            }
        })
        .collect()
}

/// A sampler that evaluates a truth in process.
pub struct TruthSampler<'a> {
    truth: &'a Truth,
    queue: Vec<ImpactCondition>,
    next_id: u64,
}

impl<'a> TruthSampler<'a> {
    /// Over `truth`.
    pub fn new(truth: &'a Truth) -> Self {
        Self {
            truth,
            queue: Vec::new(),
            next_id: 1,
        }
    }
}

fn truth_sample(truth: &Truth, c: ImpactCondition, id: u64) -> Sample {
    Sample {
        condition: c,
        values: truth.values(&c),
        provenance: Provenance {
            fidelity: Fidelity::Correlation,
            node_id: format!("truth-{}", truth_name(truth.kind)),
            request_id: id,
            wall_time: 0.0,
            protocol_version: protocol::PROTOCOL_VERSION,
            solver: String::new(),
        },
    }
}

fn truth_name(k: TruthKind) -> &'static str {
    match k {
        TruthKind::Correlation => "correlation",
        TruthKind::SyntheticPeak => "synthetic-peak",
    }
}

impl Sampler for TruthSampler<'_> {
    fn submit(&mut self, c: ImpactCondition) -> Result<(), RefineError> {
        self.queue.push(c);
        Ok(())
    }
    fn poll(&mut self, _wait: Duration) -> Result<Vec<Answered>, RefineError> {
        Ok(std::mem::take(&mut self.queue)
            .into_iter()
            .map(|c| {
                self.next_id += 1;
                Ok(truth_sample(self.truth, c, self.next_id))
            })
            .collect())
    }
}

/// Study settings.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// Ground truth.
    pub truth: Truth,
    /// Refinement settings (tolerance, budget, batch, cost model, policy).
    pub refine: RefineOptions,
    /// Impacts per ledger.
    pub impacts: usize,
    /// Trials for the bound rate (the first one is also compared with the uniform grid).
    pub trials: usize,
    /// Seed of the first trial's impacts.
    pub seed: u64,
    /// Speeds below this are not sampled but served by the fitted power law, m/s.
    pub min_sample_speed: f64,
    /// Finest lattice level per axis (speed, angle, diameter).
    pub max_level: [u8; 3],
    /// Skip the uniform-grid search.
    pub skip_uniform: bool,
}

/// A uniform grid's result.
#[derive(Debug, Clone, Serialize)]
pub struct UniformResult {
    /// Points per axis (speed, angle, diameter).
    pub grid: [usize; 3],
    /// Runs (product of `grid`).
    pub runs: usize,
    /// Relative cost (sum over its runs).
    pub cost: f64,
    /// Actual relative error of the total.
    pub error: f64,
    /// Estimated relative error of the total.
    pub estimated_error: f64,
}

/// One adaptive trial.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Impact seed.
    pub seed: u64,
    /// Runs of the adaptive loop.
    pub runs: usize,
    /// Actual relative error of the total.
    pub error: f64,
    /// Estimated relative error of the total.
    pub estimated_error: f64,
    /// Whether the estimate bounds the actual error.
    pub bounded: bool,
    /// Why the loop stopped.
    pub stopped: StopReason,
}

/// What the study prints.
#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    /// Ground truth.
    pub truth: TruthKind,
    /// Tolerance on the total eroded mass, relative.
    pub tolerance: f64,
    /// Impacts per ledger.
    pub impacts: usize,
    /// Sampled box: speeds, m/s.
    pub sampled_speeds: [f64; 2],
    /// True total eroded mass of the first ledger, kg.
    pub true_eroded_mass: f64,
    /// Adaptive runs (first trial).
    pub adaptive_runs: usize,
    /// Adaptive relative cost.
    pub adaptive_cost: f64,
    /// Adaptive actual relative error.
    pub adaptive_error: f64,
    /// Adaptive estimated relative error.
    pub adaptive_estimated_error: f64,
    /// Impacts served by extrapolation in the adaptive table.
    pub adaptive_extrapolated: u64,
    /// Why the adaptive loop stopped.
    pub adaptive_stopped: StopReason,
    /// Runs of the smallest uniform grid whose estimated error is under the tolerance
    /// (None when none up to 33 per axis is).
    pub uniform_runs: Option<usize>,
    /// That grid.
    pub uniform: Option<UniformResult>,
    /// Its actual relative error.
    pub uniform_error: Option<f64>,
    /// Runs of the smallest uniform grid whose actual error is under the tolerance, stably.
    pub uniform_oracle_runs: Option<usize>,
    /// That grid.
    pub uniform_oracle: Option<UniformResult>,
    /// adaptive_runs / uniform_runs.
    pub run_ratio: Option<f64>,
    /// adaptive_runs / uniform_oracle_runs.
    pub oracle_run_ratio: Option<f64>,
    /// Fraction of trials whose estimated error bounds the actual one.
    pub bound_rate: f64,
    /// Mean adaptive runs over the trials.
    pub mean_adaptive_runs: f64,
    /// Every trial.
    pub trials: Vec<Trial>,
    /// Wall time of the study, s.
    pub wall_time: f64,
}

fn true_total(truth: &Truth, impacts: &[Impact]) -> f64 {
    impacts
        .iter()
        .map(|i| i.mass * truth.erosion_rate(&i.condition))
        .sum()
}

/// Runs the adaptive loop once; returns the table and the trial.
pub fn adaptive(
    o: &StudyOptions,
    impacts: &[Impact],
    seed: u64,
) -> Result<(ClosureTable, Trial, f64, u64), RefineError> {
    let lattice = Lattice::covering(impacts, Some(o.min_sample_speed), o.max_level)?;
    let refiner = Refiner::new(lattice, o.refine);
    let mut table = ClosureTable::new(&o.truth.target.name, &o.truth.sediment.name);
    let mut sampler = TruthSampler::new(&o.truth);
    let stop = AtomicBool::new(false);
    let out = drive(
        &refiner,
        &mut table,
        impacts,
        &mut sampler,
        &stop,
        None,
        false,
        None,
        &mut |_, _, _| Ok(()),
    )?;
    let truth = true_total(&o.truth, impacts);
    let est = out.estimate.expect("at least one sample");
    let error = (est.eroded_mass - truth).abs() / truth;
    Ok((
        table,
        Trial {
            seed,
            runs: out.runs,
            error,
            estimated_error: est.relative_error,
            bounded: est.relative_error >= error,
            stopped: out.stopped,
        },
        out.cost,
        est.counts.extrapolated,
    ))
}

/// Grid sizes per axis tried by the uniform search.
pub const UNIFORM_SIZES: [usize; 14] = [2, 3, 4, 5, 6, 7, 8, 9, 11, 13, 17, 21, 25, 33];

/// The full-factorial grid `n` over the lattice box, evaluated.
pub fn uniform(
    truth: &Truth,
    lattice: &Lattice,
    refiner: &Refiner,
    impacts: &[Impact],
    n: [usize; 3],
    true_total: f64,
) -> Result<UniformResult, RefineError> {
    let mut table = ClosureTable::new(&truth.target.name, &truth.sediment.name);
    let axis = |d: usize| -> Vec<f64> {
        (0..n[d])
            .map(|i| lattice.lo[d] + (lattice.hi[d] - lattice.lo[d]) * i as f64 / (n[d] - 1) as f64)
            .collect()
    };
    let (vs, a_s, ds) = (axis(0), axis(1), axis(2));
    let mut cost = 0.0;
    let mut id = 0;
    for v in &vs {
        for a in &a_s {
            for d in &ds {
                let c = ImpactCondition {
                    speed: v.exp(),
                    angle: a.min(90.0),
                    diameter: d.exp(),
                };
                id += 1;
                cost += refiner.cost(c.speed);
                table.insert(truth_sample(truth, c, id))?;
            }
        }
    }
    let interp = Interpolator::new(&table)?;
    let e = estimate(
        &interp,
        impacts,
        refiner.options.policy,
        refiner.options.tolerance,
    )?;
    Ok(UniformResult {
        grid: n,
        runs: n[0] * n[1] * n[2],
        cost,
        error: (e.eroded_mass - true_total).abs() / true_total,
        estimated_error: e.relative_error,
    })
}

/// Runs the study.
pub fn run(o: &StudyOptions) -> Result<StudyReport, RefineError> {
    let t0 = Instant::now();
    let tol = o.refine.tolerance;
    let density = o.truth.sediment.density;
    let mut trials = Vec::new();
    let mut first = None;
    for t in 0..o.trials.max(1) {
        let seed = o.seed.wrapping_add(t as u64);
        let impacts = sample_impacts(o.impacts, seed, density);
        let (table, trial, cost, extrap) = adaptive(o, &impacts, seed)?;
        if t == 0 {
            first = Some((impacts, table, trial.clone(), cost, extrap));
        }
        trials.push(trial);
    }
    let (impacts, _table, trial0, cost0, extrap0) = first.expect("one trial");
    let lattice = Lattice::covering(&impacts, Some(o.min_sample_speed), o.max_level)?;
    let refiner = Refiner::new(lattice, o.refine);
    let truth_total = true_total(&o.truth, &impacts);
    let (mut uni, mut oracle) = (None, None);
    if !o.skip_uniform {
        let mut combos: Vec<[usize; 3]> = Vec::new();
        for &a in &UNIFORM_SIZES {
            for &b in &UNIFORM_SIZES {
                for &c in &UNIFORM_SIZES {
                    combos.push([a, b, c]);
                }
            }
        }
        combos.sort_by_key(|n| (n[0] * n[1] * n[2], *n));
        let mut cache = std::collections::HashMap::new();
        let mut eval = |n: [usize; 3]| -> Result<UniformResult, RefineError> {
            if let Some(r) = cache.get(&n) {
                return Ok(Clone::clone(r));
            }
            let r = uniform(&o.truth, &lattice, &refiner, &impacts, n, truth_total)?;
            cache.insert(n, r.clone());
            Ok(r)
        };
        for n in &combos {
            let r = eval(*n)?;
            if oracle.is_none() && r.error <= tol {
                let stable = (0..3).all(|d| {
                    let Some(pos) = UNIFORM_SIZES.iter().position(|&s| s == n[d]) else {
                        return false;
                    };
                    let Some(&next) = UNIFORM_SIZES.get(pos + 1) else {
                        return true;
                    };
                    let mut m = *n;
                    m[d] = next;
                    eval(m).is_ok_and(|r| r.error <= tol)
                });
                if stable {
                    oracle = Some(r.clone());
                }
            }
            if uni.is_none() && r.estimated_error <= tol && r.error <= tol {
                uni = Some(r);
            }
            if uni.is_some() && oracle.is_some() {
                break;
            }
        }
    }
    let bounded = trials.iter().filter(|t| t.bounded).count();
    Ok(StudyReport {
        truth: o.truth.kind,
        tolerance: tol,
        impacts: o.impacts,
        sampled_speeds: [lattice.lo[0].exp(), lattice.hi[0].exp()],
        true_eroded_mass: truth_total,
        adaptive_runs: trial0.runs,
        adaptive_cost: cost0,
        adaptive_error: trial0.error,
        adaptive_estimated_error: trial0.estimated_error,
        adaptive_extrapolated: extrap0,
        adaptive_stopped: trial0.stopped,
        uniform_runs: uni.as_ref().map(|u| u.runs),
        uniform_error: uni.as_ref().map(|u| u.error),
        uniform_oracle_runs: oracle.as_ref().map(|u| u.runs),
        run_ratio: uni.as_ref().map(|u| trial0.runs as f64 / u.runs as f64),
        oracle_run_ratio: oracle.as_ref().map(|u| trial0.runs as f64 / u.runs as f64),
        uniform: uni,
        uniform_oracle: oracle,
        bound_rate: bounded as f64 / trials.len() as f64,
        mean_adaptive_runs: trials.iter().map(|t| t.runs as f64).sum::<f64>() / trials.len() as f64,
        trials,
        wall_time: t0.elapsed().as_secs_f64(),
    })
}

/// Default study settings for a truth and tolerance.
pub fn default_options(kind: TruthKind, tolerance: f64) -> StudyOptions {
    StudyOptions {
        truth: Truth {
            kind,
            target: MaterialCard::builtin("copper-c1020").expect("built-in card"),
            sediment: SedimentCard::builtin("silica").expect("built-in card"),
        },
        refine: RefineOptions {
            tolerance,
            policy: Extrapolation::PowerLaw,
            ..RefineOptions::default()
        },
        impacts: 20_000,
        trials: 20,
        seed: 1,
        min_sample_speed: 2.0,
        max_level: [5, 7, 5],
        skip_uniform: false,
    }
}
