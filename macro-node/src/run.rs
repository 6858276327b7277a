//! The coupled run: sediments injected into the flow, tracked (one-way
//! coupling: the flow does not feel them), every wall impact looked up in the closure and
//! written to the ledger, the wall statistics and the global erosion rate computed from
//! the ledger.
//!
//! What is modelled (each documented where it is built):
//! * injection: sizes from the scene's truncated Weibull law (number-weighted draws, also
//!   from a mass-basis law), positions uniform over the jet disk at the standoff height,
//!   starting with the local fluid velocity; injection times spaced so that the sediment
//!   mass flow is the concentration times the liquid mass flow;
//! * transport: the scene's force modules, the Gosman–Ioannides eddies when switched on,
//!   the exponential grain update (`sediment::grain`);
//! * wall: a plate z = 0 of side `target.plate`, one layer of square wall particles of
//!   side `target.wall_spacing` tiling it; a grain reaching the plate is an impact (speed,
//!   angle from the surface, diameter and mass at the wall particle under it, looked up
//!   in the closure, rebound v_n' = e_n v_n, v_t' = e_t v_t with the closure's
//!   restitution) unless it arrives slower than [`RESTING_NORMAL_SPEED`] or no faster
//!   than twice what the step's own forcing drove into the wall: then it rests on the
//!   wall particle, in the quasi-static limit of the Hertz contact with static–kinetic
//!   Coulomb friction ([`Hertz::resting`]; the contact time, 10–100 ns, is far below the
//!   step): the wall takes the penetrating momentum and friction holds the grain or
//!   brakes its slide, until the flow lifts it off;
//! * sediment–sediment collisions (`sediment.collisions`): all sediments stepped on one
//!   clock, continuous detection over a cell list, the Hertz contact with Coulomb
//!   friction sub-stepped over the contact (see `run_together`).
//!
//! Determinism: every sediment has its own random stream (seed, sediment index); without
//! collisions each is integrated independently, threads take contiguous blocks and the
//! results are joined in sediment order; with them, the step of one sediment depends on
//! nothing but itself and pairs are resolved in index order on one thread. Either way
//! the ledger is bit-identical whatever the thread count.

use closure::interp::{Extrapolation, Interpolator};
use protocol::{ImpactCondition, MaterialCard, SedimentCard};
use serde::Serialize;

use crate::flow::mesh::{FieldNames, Turbulence};
use crate::flow::{FieldError, FlowField, ImpingingJet, Placed, Still, Uniform};
use crate::resume::{CheckpointError, Checkpointer, Together};
use crate::rng::Rng;
use crate::scene::Scene;
use crate::sediment::Fluid;
use crate::sediment::contact::Hertz;
use crate::sediment::drag::HaiderLevenspiel;
use crate::sediment::eddy::EddyState;
use crate::sediment::forces::{ForceSet, norm};
use crate::sediment::grain::{Grain, step};
use crate::sediment::sizes::Weibull;

/// A recorded track keeps one position every this many steps.
pub const TRACK_EVERY: u64 = 4;

/// Arrivals slower than this (normal component, m/s), or no faster than twice what the
/// last step's forces drove into the wall, rest on the plate instead of impacting it.
pub const RESTING_NORMAL_SPEED: f64 = 1e-3;

/// Where the closure comes from.
pub enum Closure {
    /// The analytic correlation.
    Correlation,
    /// A table, interpolated, with its extrapolation policy and tolerance.
    Table {
        /// The interpolator.
        interp: Box<Interpolator>,
        /// Policy outside the sampled box (`power-law` or `clamp`; a run never refuses).
        policy: Extrapolation,
        /// Tolerance for `covered`.
        tolerance: f64,
    },
}

/// One wall impact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct LedgerEntry {
    /// Sediment index.
    pub sediment: u32,
    /// Impact number of that sediment (from 0).
    pub impact: u32,
    /// Simulated time, s.
    pub time: f64,
    /// Wall particle index (row-major from the plate's −x, −y corner).
    pub wall: u32,
    /// Impact point x, m.
    pub x: f64,
    /// Impact point y, m.
    pub y: f64,
    /// Impact speed, m/s.
    pub speed: f64,
    /// Impact angle from the surface, degrees.
    pub angle: f64,
    /// Diameter, m.
    pub diameter: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Erosion rate from the closure, kg/kg.
    pub erosion_rate: f64,
    /// Normal restitution used, dimensionless.
    pub restitution_normal: f64,
    /// Tangential restitution used, dimensionless.
    pub restitution_tangential: f64,
    /// The closure extrapolated here.
    pub extrapolated: bool,
}

/// How a sediment's track ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fate {
    /// Left the plate or the domain.
    Left,
    /// Followed for the longest time allowed.
    MaxTime,
    /// Made the most impacts allowed.
    MaxImpacts,
    /// Its position or velocity went non-finite (a flow field or force returning NaN or
    /// infinity there): stopped before it could reach the ledger.
    NonFinite,
    /// Stuck on the wall (static friction holds it, no eddies act there) in a steady
    /// flow for two steps from the same state: every later step would repeat the last, so
    /// the track ends at once with nothing lost (it would have ended at max-time with no
    /// further impact).
    Deposited,
}

impl Fate {
    /// Its name in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Fate::Left => "left",
            Fate::MaxTime => "max-time",
            Fate::MaxImpacts => "max-impacts",
            Fate::NonFinite => "non-finite",
            Fate::Deposited => "deposited",
        }
    }
}

/// Everything the run needs, resolved from the scene.
pub struct Setup {
    /// The scene.
    pub scene: Scene,
    /// Flow.
    pub flow: Box<dyn FlowField>,
    /// Fluid.
    pub fluid: Fluid,
    /// The gas a grain moves through where the imported field's liquid fraction is below
    /// one half (VOF fields); none for a single-phase flow.
    pub gas: Option<Fluid>,
    /// The imported field: what was read, and the turbulence it carries.
    pub import: Option<(String, Turbulence)>,
    /// Sediment card.
    pub sediment: SedimentCard,
    /// Target card.
    pub target: MaterialCard,
    /// Forces.
    pub forces: ForceSet,
    /// Sizes.
    pub sizes: Weibull,
    /// Drag law at the card's sphericity.
    pub drag: HaiderLevenspiel,
    /// Closure.
    pub closure: Closure,
    /// The grains' contact law against the wall (resting grains; in its quasi-static
    /// limit only the friction coefficients act).
    pub wall: Hertz,
    /// Time step, s.
    pub dt: f64,
    /// Injection height, m.
    pub standoff: f64,
    /// Injection disk radius, m.
    pub inlet_radius: f64,
    /// Seed.
    pub seed: u64,
}

impl Setup {
    /// Resolves a validated scene (cards and laws are known to exist); an imported field
    /// is read from `fluid.file` as given (the caller resolves it against the scene's
    /// folder).
    pub fn new(scene: Scene, closure: Closure, seed: u64) -> Result<Self, FieldError> {
        let f = &scene.fluid;
        let mut import = None;
        let (flow, scale, inlet): (Box<dyn FlowField>, f64, f64) = match f.model.as_str() {
            model @ ("imported" | "fvpm") => {
                let fvpm = model == "fvpm";
                let Some(file) = f.file.as_deref() else {
                    return Err(FieldError::Bad {
                        path: "fluid.file".into(),
                        line: 0,
                        reason: "the FVPM fluid has not been computed: `macro-node run` \
                                 computes it first (flow::fvpm::field_in)"
                            .into(),
                    });
                };
                let path = std::path::PathBuf::from(file);
                // The FVPM fluid's field is its own wedge: axis +y, plate centre at 0.
                let names = if fvpm {
                    FieldNames {
                        velocity: "U".into(),
                        volume_fraction: Some("alpha.water".into()),
                        pressure: "p".into(),
                    }
                } else {
                    FieldNames {
                        velocity: f.velocity.clone().unwrap_or_default(),
                        volume_fraction: f.volume_fraction.clone(),
                        pressure: f.pressure.clone().unwrap_or_else(|| "p".into()),
                    }
                };
                let imp = crate::flow::vtk::load(&path, &names)?;
                import = Some((imp.description, imp.turbulence));
                let (origin, axis, revolve) = if fvpm {
                    ([0.0; 3], [0.0, 1.0, 0.0], true)
                } else {
                    (
                        f.origin.unwrap_or([0.0; 3]),
                        f.axis.unwrap_or([0.0, 0.0, 1.0]),
                        f.axisymmetric,
                    )
                };
                let placed = Placed::new(imp.field, origin, axis, revolve, &imp.points).map_err(
                    |reason| FieldError::Bad {
                        path: path.display().to_string(),
                        line: 0,
                        reason,
                    },
                )?;
                let field: Box<dyn FlowField> = if placed.is_identity() {
                    placed.into_inner()
                } else {
                    Box::new(placed)
                };
                // The step of the analytic jet (dt_factor r0/V): the grains' motion, not the
                // file's smallest cell, sets it.
                (field, f.radius / f.speed, f.radius)
            }
            "impinging-jet" => (
                Box::new(ImpingingJet {
                    speed: f.speed,
                    radius: f.radius,
                    intensity: f.intensity,
                }),
                f.radius / f.speed,
                f.radius,
            ),
            "uniform" => (
                Box::new(Uniform {
                    velocity: [0.0, 0.0, -f.speed],
                }),
                scene.target.wall_spacing / f.speed,
                0.5 * scene.target.plate,
            ),
            _ => (Box::new(Still), 1e-3, 0.5 * scene.target.plate),
        };
        let sediment = SedimentCard::builtin(&scene.sediment.material).expect("validated scene");
        let target = MaterialCard::builtin(&scene.target.material).expect("validated scene");
        let standoff = f
            .standoff
            .unwrap_or(5.0 * f.radius.max(scene.target.wall_spacing));
        Ok(Self {
            flow,
            fluid: Fluid::builtin(&f.fluid).expect("validated scene"),
            gas: (f.volume_fraction.is_some() || f.model == "fvpm")
                .then(|| Fluid::builtin(&f.gas).expect("validated scene")),
            import,
            forces: scene.forces().expect("validated scene"),
            sizes: scene.sizes().expect("validated scene"),
            drag: HaiderLevenspiel::new(sediment.sphericity),
            wall: Hertz::new(
                sediment.youngs_modulus,
                sediment.poisson_ratio,
                target.youngs_modulus,
                target.poisson_ratio,
                0.5 * scene.sizes().expect("validated scene").max,
                sediment.friction_coefficient,
                sediment.friction_coefficient,
            ),
            sediment,
            target,
            closure,
            dt: scene.numerics.dt_factor * scale,
            standoff,
            inlet_radius: inlet,
            seed,
            scene,
        })
    }

    /// The closure at `c`: (normal restitution, tangential restitution, erosion rate
    /// kg/kg, extrapolated).
    pub fn answer(&self, c: &ImpactCondition) -> (f64, f64, f64, bool) {
        match &self.closure {
            Closure::Correlation => {
                let v = closure::correlation::evaluate(c, &self.target, &self.sediment)
                    .expect("valid impact");
                (
                    v.restitution_normal,
                    v.restitution_tangential,
                    v.erosion_rate,
                    false,
                )
            }
            Closure::Table {
                interp,
                policy,
                tolerance,
            } => {
                let a = interp
                    .lookup(c, *policy, *tolerance)
                    .expect("impact conditions are valid and the run never refuses extrapolation");
                (
                    a.restitution_normal,
                    a.restitution_tangential,
                    a.erosion_rate,
                    a.extrapolated,
                )
            }
        }
    }

    /// The diameter of sediment `id`.
    pub fn diameter(&self, id: u32) -> f64 {
        let mut r = Rng::stream(self.seed, id as u64);
        self.sizes.sample(&mut r)
    }

    /// Tracks sediment `id` injected at `t0` (s).
    pub fn track(&self, id: u32, t0: f64) -> (Vec<LedgerEntry>, Fate) {
        self.track_with_path(id, t0, None)
    }

    /// [`track`](Self::track), also appending the grain's position every
    /// [`TRACK_EVERY`] steps (and at every impact) to `path`.
    pub fn track_with_path(
        &self,
        id: u32,
        t0: f64,
        path: Option<&mut Vec<[f64; 3]>>,
    ) -> (Vec<LedgerEntry>, Fate) {
        let mut s = self.launch(id, t0, path.is_some());
        while s.fate.is_none() {
            self.advance(&mut s);
        }
        if let (Some(p), Some(mine)) = (path, s.path.take()) {
            *p = mine;
        }
        (s.ledger, s.fate.unwrap_or(Fate::MaxTime))
    }

    /// A sediment at its injection point at `t0` (s), with its own random stream.
    pub fn launch(&self, id: u32, t0: f64, keep_path: bool) -> Tracked {
        let mut rng = Rng::stream(self.seed, id as u64);
        let d = self.sizes.sample(&mut rng);
        let (ang, rad) = (
            std::f64::consts::TAU * rng.uniform(),
            self.inlet_radius * rng.uniform().sqrt(),
        );
        let x0 = [rad * ang.cos(), rad * ang.sin(), self.standoff];
        Tracked {
            id,
            g: Grain {
                x: x0,
                u: self.flow.sample(x0, t0).velocity,
                diameter: d,
                density: self.sediment.density,
            },
            x_prev: x0,
            rng,
            eddy: EddyState::default(),
            tau_p: f64::INFINITY,
            t0,
            t: t0,
            steps: 0,
            resting: false,
            resting_speed: 0.0,
            ledger: Vec::new(),
            path: keep_path.then(Vec::new),
            fate: None,
        }
    }

    /// One step of a launched sediment (nothing once it has a fate).
    pub fn advance(&self, s: &mut Tracked) {
        if s.fate.is_some() {
            return;
        }
        if s.t >= s.t0 + self.scene.numerics.max_time {
            s.fate = Some(Fate::MaxTime);
            return;
        }
        let g = &mut s.g;
        let d = g.diameter;
        let r_p = 0.5 * d;
        let half = 0.5 * self.scene.target.plate;
        let spacing = self.scene.target.wall_spacing;
        let n_side = (self.scene.target.plate / spacing).ceil() as u32;
        let mut here = self.flow.sample(g.x, s.t);
        if self.scene.sediment.eddies && here.k > 0.0 {
            let slip = norm([
                here.velocity[0] - g.u[0],
                here.velocity[1] - g.u[1],
                here.velocity[2] - g.u[2],
            ]);
            let u = s
                .eddy
                .fluctuation(here.k, here.epsilon, s.tau_p, slip, self.dt, &mut s.rng);
            for (v, du) in here.velocity.iter_mut().zip(u) {
                *v += du;
            }
        }
        let before = g.x;
        let uz_before = g.u[2];
        // Stuck at rest on the wall at the start of this step (for `Fate::Deposited`).
        let was_stuck = s.resting
            && s.resting_speed == 0.0
            && g.u == [0.0; 3]
            && !(self.scene.sediment.eddies && here.k > 0.0);
        s.x_prev = before;
        let fluid = match &self.gas {
            Some(gas) if here.liquid_fraction < 0.5 => gas,
            _ => &self.fluid,
        };
        let info = step(g, &here, &self.forces, &self.drag, fluid, self.dt);
        if !(g.x.iter().chain(&g.u).all(|v| v.is_finite())) {
            s.fate = Some(Fate::NonFinite);
            return;
        }
        s.tau_p = info.relaxation_time;
        s.t += self.dt;
        s.steps += 1;
        if let Some(p) = s.path.as_mut()
            && (s.steps.is_multiple_of(TRACK_EVERY) || p.is_empty())
        {
            p.push(g.x);
        }
        if g.x[2] - r_p <= 0.0 && g.u[2] < 0.0 {
            // Where the sphere touched the plate within the step.
            let f = ((before[2] - r_p) / (before[2] - g.x[2])).clamp(0.0, 1.0);
            let (xi, yi) = (
                before[0] + f * (g.x[0] - before[0]),
                before[1] + f * (g.x[1] - before[1]),
            );
            if xi.abs() > half || yi.abs() > half {
                s.fate = Some(Fate::Left);
                return;
            }
            let un = -g.u[2];
            let ut = (g.u[0] * g.u[0] + g.u[1] * g.u[1]).sqrt();
            g.x[2] = r_p;
            // What the step's own forcing drove into the wall, m/s: an arrival no faster
            // than two steps of it cannot be told from a grain pressed onto the wall
            // (bouncing at that speed would chatter, one micro-impact per step).
            let pressed = (uz_before - g.u[2]).max(0.0);
            if s.resting || un < RESTING_NORMAL_SPEED.max(2.0 * pressed) {
                // Resting contact (quasi-static Hertz–Coulomb): the wall takes the
                // penetrating momentum, friction brakes or holds the tangential motion.
                g.u[2] = 0.0;
                let moving = s.resting_speed > 0.0;
                let [ux, uy] = self.wall.resting([g.u[0], g.u[1]], un, moving);
                g.u[0] = ux;
                g.u[1] = uy;
                // The step moved it with the unbraked velocity: along the wall it moves
                // with the braked one (implicit in the contact).
                g.x[0] = before[0] + ux * self.dt;
                g.x[1] = before[1] + uy * self.dt;
                s.resting = true;
                s.resting_speed = ux.hypot(uy);
                if was_stuck && s.resting_speed == 0.0 && g.x == before {
                    // Same state as at the start of the step, in a steady field with no
                    // eddies here: a fixed point.
                    s.fate = Some(Fate::Deposited);
                }
                return;
            }
            let speed = (un * un + ut * ut).sqrt();
            let angle = un.atan2(ut).to_degrees().clamp(1e-6, 90.0);
            let c = ImpactCondition {
                speed,
                angle,
                diameter: d,
            };
            let (en, et, e, extrapolated) = self.answer(&c);
            let ix = (((xi + half) / spacing) as u32).min(n_side - 1);
            let iy = (((yi + half) / spacing) as u32).min(n_side - 1);
            s.ledger.push(LedgerEntry {
                sediment: s.id,
                impact: s.ledger.len() as u32,
                time: s.t,
                wall: iy * n_side + ix,
                x: xi,
                y: yi,
                speed,
                angle,
                diameter: d,
                mass: g.mass(),
                erosion_rate: e,
                restitution_normal: en,
                restitution_tangential: et,
                extrapolated,
            });
            g.u[2] = en * un;
            g.u[0] *= et;
            g.u[1] *= et;
            if let Some(p) = s.path.as_mut() {
                p.push([xi, yi, r_p]);
            }
            if s.ledger.len() as u32 >= self.scene.numerics.max_impacts {
                s.fate = Some(Fate::MaxImpacts);
                return;
            }
        }
        // Not pressed onto the wall this step: it has lifted off (or never rested).
        s.resting = false;
        let r = (g.x[0] * g.x[0] + g.x[1] * g.x[1]).sqrt();
        if r > std::f64::consts::SQRT_2 * half || g.x[2] > 2.0 * self.standoff + r_p {
            s.fate = Some(Fate::Left);
        }
    }
}

/// A sediment being tracked.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct Tracked {
    /// Sediment index.
    pub id: u32,
    /// The grain.
    pub g: Grain,
    /// Its position at the start of the last step, m.
    pub x_prev: [f64; 3],
    rng: Rng,
    eddy: EddyState,
    tau_p: f64,
    /// Injection time, s.
    pub t0: f64,
    /// Its clock, s.
    pub t: f64,
    steps: u64,
    /// Resting on the wall (pressed onto it at the end of the last step).
    pub resting: bool,
    /// Its sliding speed after the last resting contact, m/s (0 when stuck).
    resting_speed: f64,
    /// Its impacts.
    pub ledger: Vec<LedgerEntry>,
    /// Its recorded path, when kept.
    pub path: Option<Vec<[f64; 3]>>,
    /// How its track ended, once it has.
    pub fate: Option<Fate>,
}

/// The result of a run.
pub struct RunResult {
    /// Every impact, in sediment order.
    pub ledger: Vec<LedgerEntry>,
    /// Each sediment's diameter, m, and fate.
    pub sediments: Vec<(f64, Fate)>,
    /// Each sediment's steps, in the same order.
    pub steps: Vec<u64>,
    /// Injection interval between sediments, s.
    pub injection_interval: f64,
    /// Positions along the tracks of the first sediments (see [`run`]'s `tracks`), m.
    pub tracks: Vec<Vec<[f64; 3]>>,
    /// Sediment–sediment collisions resolved (0 when they are switched off).
    pub collisions: u64,
    /// Steps taken, summed over the sediments.
    pub sediment_steps: u64,
}

/// Runs `count` sediments on `threads` threads, reporting progress (done count), and
/// keeps the tracks of the first `tracks` sediments.
pub fn run(
    setup: &Setup,
    count: u32,
    threads: usize,
    tracks: usize,
    progress: &(dyn Fn(u64) + Sync),
) -> RunResult {
    run_checkpointed(setup, count, threads, tracks, progress, None)
        .expect("no checkpoint, nothing to fail")
}

/// [`run`], checkpointing into (and resuming from) `ck`: the result is the same as an
/// uninterrupted run's, bit for bit.
pub fn run_checkpointed(
    setup: &Setup,
    count: u32,
    threads: usize,
    tracks: usize,
    progress: &(dyn Fn(u64) + Sync),
    ck: Option<&Checkpointer>,
) -> Result<RunResult, CheckpointError> {
    // Injection spacing from the sediment mass flow: concentration × liquid mass flow.
    let masses: f64 = (0..count)
        .map(|i| setup.sediment.density * std::f64::consts::FRAC_PI_6 * setup.diameter(i).powi(3))
        .sum();
    let liquid_flow = match setup.scene.fluid.model.as_str() {
        "impinging-jet" | "imported" | "fvpm" => {
            setup.fluid.density
                * setup.scene.fluid.speed
                * std::f64::consts::PI
                * setup.scene.fluid.radius.powi(2)
        }
        _ => {
            setup.fluid.density
                * setup.scene.fluid.speed.max(1e-3)
                * setup.scene.target.plate.powi(2)
        }
    };
    let sediment_flow = setup.scene.sediment.mass_concentration * liquid_flow;
    let interval = masses / count as f64 / sediment_flow;
    let threads = threads.max(1).min(count.max(1) as usize);
    if setup.scene.sediment.collisions {
        return run_together(setup, count, threads, tracks, interval, progress, ck);
    }
    let resumed = match ck {
        Some(c) => c.resume_log()?,
        None => Vec::new(),
    };
    let mut have = vec![false; count as usize];
    for g in &resumed {
        if let Some(h) = have.get_mut(g.id as usize) {
            *h = true;
        }
    }
    let have = &have;
    let per = (count as usize).div_ceil(threads);
    let done = std::sync::atomic::AtomicU64::new(resumed.len() as u64);
    let failed: std::sync::Mutex<Option<CheckpointError>> = std::sync::Mutex::new(None);
    let chunks: Vec<Vec<Tracked>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                let (done, failed) = (&done, &failed);
                s.spawn(move || {
                    let lo = (k * per) as u32;
                    let hi = ((k + 1) * per).min(count as usize) as u32;
                    (lo..hi)
                        .filter(|&id| !have[id as usize])
                        .map(|id| {
                            let mut g =
                                setup.launch(id, id as f64 * interval, (id as usize) < tracks);
                            while g.fate.is_none() {
                                setup.advance(&mut g);
                            }
                            if let Some(c) = ck
                                && let Err(e) = c.append(&g)
                            {
                                failed.lock().expect("lock").get_or_insert(e);
                            }
                            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                            g
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("tracking thread"))
            .collect()
    });
    if let Some(e) = failed.into_inner().expect("lock") {
        return Err(e);
    }
    if let Some(c) = ck {
        c.flush()?;
    }
    let mut all: Vec<Tracked> = resumed
        .into_iter()
        .chain(chunks.into_iter().flatten())
        .collect();
    all.sort_by_key(|g| g.id);
    Ok(finish(all.into_iter(), count, interval, 0))
}

/// The result of tracked sediments given in index order.
fn finish(
    all: impl Iterator<Item = Tracked>,
    count: u32,
    interval: f64,
    collisions: u64,
) -> RunResult {
    let mut ledger = Vec::new();
    let mut sediments = Vec::with_capacity(count as usize);
    let mut paths = Vec::new();
    let mut steps = 0;
    let mut each = Vec::with_capacity(count as usize);
    for g in all {
        ledger.extend(g.ledger);
        sediments.push((g.g.diameter, g.fate.unwrap_or(Fate::MaxTime)));
        steps += g.steps;
        each.push(g.steps);
        if let Some(p) = g.path
            && !p.is_empty()
        {
            paths.push(p);
        }
    }
    RunResult {
        ledger,
        sediments,
        steps: each,
        injection_interval: interval,
        tracks: paths,
        collisions,
        sediment_steps: steps,
    }
}

/// Statistics of the impacts on one part of the wall (a ring, a wall particle).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ImpactStats {
    /// Impacts.
    pub impacts: u64,
    /// Erodent mass arrived, kg.
    pub erodent_mass: f64,
    /// Erodent flux, kg/(m² s) over the simulated time.
    pub erodent_flux: f64,
    /// Mean impact speed, m/s.
    pub mean_speed: f64,
    /// Its standard deviation, m/s.
    pub std_speed: f64,
    /// Mean impact angle, degrees.
    pub mean_angle: f64,
    /// Its standard deviation, degrees.
    pub std_angle: f64,
    /// Mean impacting diameter, m.
    pub mean_diameter: f64,
    /// Its standard deviation, m.
    pub std_diameter: f64,
    /// Eroded mass, kg.
    pub eroded_mass: f64,
    /// Eroded depth over the simulated time, m (eroded volume over the area).
    pub depth: f64,
    /// Erosion depth rate, m/s.
    pub depth_rate: f64,
    /// Impacts served by extrapolation.
    pub extrapolated: u64,
}

/// Running sums behind [`ImpactStats`].
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    n: u64,
    mass: f64,
    sum: [f64; 3],
    squares: [f64; 3],
    eroded: f64,
    extrapolated: u64,
}

impl Sums {
    fn add(&mut self, e: &LedgerEntry) {
        self.n += 1;
        self.mass += e.mass;
        for (k, v) in [e.speed, e.angle, e.diameter].into_iter().enumerate() {
            self.sum[k] += v;
            self.squares[k] += v * v;
        }
        self.eroded += e.mass * e.erosion_rate;
        self.extrapolated += e.extrapolated as u64;
    }

    /// Over `area` (m²) and `span` (s) on a target of density `rho` (kg/m³).
    fn stats(&self, area: f64, span: f64, rho: f64) -> ImpactStats {
        let c = self.n as f64;
        let mean = |k: usize| if c > 0.0 { self.sum[k] / c } else { 0.0 };
        let sd = |k: usize| {
            if c > 1.0 {
                ((self.squares[k] - self.sum[k] * self.sum[k] / c) / (c - 1.0))
                    .max(0.0)
                    .sqrt()
            } else {
                0.0
            }
        };
        let depth = self.eroded / rho / area;
        ImpactStats {
            impacts: self.n,
            erodent_mass: self.mass,
            erodent_flux: self.mass / area / span,
            mean_speed: mean(0),
            std_speed: sd(0),
            mean_angle: mean(1),
            std_angle: sd(1),
            mean_diameter: mean(2),
            std_diameter: sd(2),
            eroded_mass: self.eroded,
            depth,
            depth_rate: depth / span,
            extrapolated: self.extrapolated,
        }
    }
}

/// One ring of the azimuthal averages.
#[derive(Debug, Clone, Serialize)]
pub struct RadialBin {
    /// Inner radius, m.
    pub r_inner: f64,
    /// Outer radius, m.
    pub r_outer: f64,
    /// The ring's impacts.
    #[serde(flatten)]
    pub stats: ImpactStats,
}

/// Azimuthal averages over rings of width `width` (m) out to `r_max` (m), over the
/// simulated time `span` (s).
pub fn radial_profile(
    ledger: &[LedgerEntry],
    width: f64,
    r_max: f64,
    span: f64,
    target_density: f64,
) -> Vec<RadialBin> {
    let n = (r_max / width).ceil().max(1.0) as usize;
    let mut sums = vec![Sums::default(); n];
    for e in ledger {
        let r = (e.x * e.x + e.y * e.y).sqrt();
        sums[((r / width) as usize).min(n - 1)].add(e);
    }
    sums.iter()
        .enumerate()
        .map(|(i, s)| {
            let (ri, ro) = (i as f64 * width, (i + 1) as f64 * width);
            let area = std::f64::consts::PI * (ro * ro - ri * ri);
            RadialBin {
                r_inner: ri,
                r_outer: ro,
                stats: s.stats(area, span, target_density),
            }
        })
        .collect()
}

/// One wall particle's impacts.
#[derive(Debug, Clone, Serialize)]
pub struct WallStats {
    /// Wall particle index.
    pub wall: u32,
    /// Centre x, m.
    pub x: f64,
    /// Centre y, m.
    pub y: f64,
    /// Its impacts.
    #[serde(flatten)]
    pub stats: ImpactStats,
}

/// Per wall particle (only those hit, in index order), on a plate of side `plate` with
/// spacing `spacing` (m), over the simulated time `span` (s).
pub fn wall_stats(
    ledger: &[LedgerEntry],
    plate: f64,
    spacing: f64,
    span: f64,
    target_density: f64,
) -> Vec<WallStats> {
    let n_side = (plate / spacing).ceil() as u32;
    let mut sums: std::collections::BTreeMap<u32, Sums> = Default::default();
    for e in ledger {
        sums.entry(e.wall).or_default().add(e);
    }
    sums.into_iter()
        .map(|(wall, s)| WallStats {
            wall,
            x: -0.5 * plate + ((wall % n_side) as f64 + 0.5) * spacing,
            y: -0.5 * plate + ((wall / n_side) as f64 + 0.5) * spacing,
            stats: s.stats(spacing * spacing, span, target_density),
        })
        .collect()
}

/// All sediments stepped together on one clock, so that they can collide: each step
/// advances every injected, unfinished sediment (threads take contiguous blocks; a
/// sediment's step depends on nothing but itself), then finds the pairs whose straight
/// paths over the step brought them into contact (a cell list over the step's start
/// positions, continuous detection so that fast grains cannot pass through each other),
/// and resolves each, in index order, with the Hertz contact and Coulomb friction of the
/// sediment card, sub-stepped over the contact (fluid forces are negligible during the
/// ~0.1 µs of a contact). The pair is rewound to the moment of contact, collided, and
/// carried ballistically over the rest of the step.
fn run_together(
    setup: &Setup,
    count: u32,
    threads: usize,
    tracks: usize,
    interval: f64,
    progress: &(dyn Fn(u64) + Sync),
    ck: Option<&Checkpointer>,
) -> Result<RunResult, CheckpointError> {
    // The injected, unfinished sediments in index order; finished ones move to `done`.
    let Together {
        mut live,
        mut done,
        mut next,
        mut t,
        mut collisions,
    } = match ck.map(|c| c.resume_snapshot()).transpose()?.flatten() {
        Some(state) => state,
        None => Together {
            live: Vec::new(),
            done: Vec::with_capacity(count as usize),
            next: 0,
            t: 0.0,
            collisions: 0,
        },
    };
    let threads = threads.max(1);
    let dt = setup.dt;
    let law = |ri: f64, rj: f64| {
        let c = &setup.sediment;
        crate::sediment::contact::Hertz::new(
            c.youngs_modulus,
            c.poisson_ratio,
            c.youngs_modulus,
            c.poisson_ratio,
            ri * rj / (ri + rj),
            c.friction_coefficient,
            c.friction_coefficient,
        )
    };
    let mut cells = CellList::default();
    let mut near: Vec<usize> = Vec::new();
    while (done.len() as u32) < count {
        if let Some(c) = ck
            && c.snapshot_due()
        {
            // The state at the top of a step is all the loop carries.
            let state = Together {
                live,
                done,
                next,
                t,
                collisions,
            };
            c.snapshot(&state)?;
            (live, done) = (state.live, state.done);
        }
        while next < count && next as f64 * interval <= t {
            live.push(setup.launch(next, next as f64 * interval, (next as usize) < tracks));
            next += 1;
        }
        let step_all = |chunk: &mut [Tracked]| {
            for g in chunk.iter_mut() {
                setup.advance(g);
            }
        };
        // Threads are spawned per step: worth it only for many sediments in flight.
        if threads == 1 || live.len() < PARALLEL_STEP_MIN * threads {
            step_all(&mut live);
        } else {
            let per = live.len().div_ceil(threads);
            std::thread::scope(|s| {
                for chunk in live.chunks_mut(per) {
                    s.spawn(move || step_all(chunk));
                }
            });
        }
        // Pairs among the sediments that moved this step and go on.
        let reach = live
            .iter()
            .filter(|g| g.fate.is_none())
            .map(|g| {
                0.5 * g.g.diameter
                    + norm([
                        g.g.x[0] - g.x_prev[0],
                        g.g.x[1] - g.x_prev[1],
                        g.g.x[2] - g.x_prev[2],
                    ])
            })
            .fold(0.0f64, f64::max);
        if reach > 0.0 && live.len() > 1 {
            cells.build(&live, 2.0 * reach);
            for i in 0..live.len() {
                if live[i].fate.is_some() {
                    continue;
                }
                cells.neighbours_after(i, &mut near);
                for &j in &near {
                    if cells.may_meet(i, j) && collide(&mut live, i, j, dt, &law) {
                        collisions += 1;
                        cells.moved(i, live[i].g.x);
                        cells.moved(j, live[j].g.x);
                    }
                }
            }
        }
        t += dt;
        if live.iter().any(|g| g.fate.is_some()) {
            let (gone, stay): (Vec<Tracked>, Vec<Tracked>) =
                live.drain(..).partition(|g| g.fate.is_some());
            live = stay;
            done.extend(gone);
            progress(done.len() as u64);
        }
        // Nothing in flight: on to the step of the next injection (the clock is a sum of
        // steps, as when stepping through).
        while live.is_empty() && next < count && next as f64 * interval > t {
            t += dt;
        }
    }
    done.sort_by_key(|g| g.id);
    Ok(finish(done.into_iter(), count, interval, collisions))
}

/// Sediments in flight per thread below which a colliding run steps them on one thread
/// (the bench `transport` shows spawning threads per step costing more than it saves
/// below it).
const PARALLEL_STEP_MIN: usize = 8192;

/// A cell list over the step's start positions of the sediments in flight: a dense grid
/// of cubic cells over their bounding box (z the fastest index, so the three cells along z
/// of one (x, y) column are consecutive), filled by a counting sort in index order so that
/// each cell lists its sediments in index order.
#[derive(Default)]
struct CellList {
    /// Cell side, m.
    cell: f64,
    /// Lower corner of the grid, m.
    lo: [f64; 3],
    /// Cells per axis.
    n: [usize; 3],
    /// Start of each cell's run in `order` (one more entry than cells).
    start: Vec<u32>,
    /// Live indices, grouped by cell.
    order: Vec<u32>,
    /// Each live sediment's cell (x, y, z), or none when it is finished.
    cell_of: Vec<Option<[usize; 3]>>,
    /// Each live sediment's position at the start of the step, m.
    from: Vec<[f64; 3]>,
    /// Each live sediment's position at the end of the step (after the collisions
    /// resolved so far), m.
    to: Vec<[f64; 3]>,
    /// Each live sediment's radius, m.
    radius: Vec<f64>,
}

impl CellList {
    /// At most this many cells per sediment in flight (bigger cells beyond: more
    /// candidates, same pairs).
    const CELLS_PER_SEDIMENT: usize = 8;

    fn build(&mut self, live: &[Tracked], cell: f64) {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut active = 0usize;
        for g in live.iter().filter(|g| g.fate.is_none()) {
            active += 1;
            for d in 0..3 {
                lo[d] = lo[d].min(g.x_prev[d]);
                hi[d] = hi[d].max(g.x_prev[d]);
            }
        }
        let limit = (Self::CELLS_PER_SEDIMENT * active).max(4096) as f64;
        let mut side = cell;
        let extent = |side: f64| -> [usize; 3] {
            std::array::from_fn(|d| ((hi[d] - lo[d]) / side).floor() as usize + 1)
        };
        let cells = |n: [usize; 3]| n[0] as f64 * n[1] as f64 * n[2] as f64;
        while cells(extent(side)) > limit {
            side *= (cells(extent(side)) / limit).cbrt().max(1.01);
        }
        self.cell = side;
        self.lo = lo;
        self.n = extent(side);
        let total = self.n[0] * self.n[1] * self.n[2];
        self.start.clear();
        self.start.resize(total + 1, 0);
        self.cell_of.clear();
        self.from.clear();
        self.to.clear();
        self.radius.clear();
        for g in live {
            self.from.push(g.x_prev);
            self.to.push(g.g.x);
            self.radius.push(0.5 * g.g.diameter);
            let c = g.fate.is_none().then(|| {
                std::array::from_fn(|d| {
                    (((g.x_prev[d] - lo[d]) / side).floor() as usize).min(self.n[d] - 1)
                })
            });
            if let Some(c) = c {
                let k = self.index(c);
                self.start[k + 1] += 1;
            }
            self.cell_of.push(c);
        }
        for k in 0..total {
            self.start[k + 1] += self.start[k];
        }
        self.order.clear();
        self.order.resize(active, 0);
        let mut fill = self.start.clone();
        for (i, c) in self.cell_of.iter().enumerate() {
            if let Some(c) = c {
                let k = self.index(*c);
                self.order[fill[k] as usize] = i as u32;
                fill[k] += 1;
            }
        }
    }

    /// Sediment `i`'s end-of-step position is now `x` (m).
    fn moved(&mut self, i: usize, x: [f64; 3]) {
        self.to[i] = x;
    }

    /// Whether the straight paths of `i` and `j` over the step come within contact: the
    /// closest approach of the relative motion, with a relative margin of 1e-6 so that
    /// [`collide`]'s own test decides every borderline pair. Finished sediments never
    /// meet.
    fn may_meet(&self, i: usize, j: usize) -> bool {
        if self.cell_of[j].is_none() {
            return false;
        }
        let (a0, a1, b0, b1) = (self.from[i], self.to[i], self.from[j], self.to[j]);
        let p0: [f64; 3] = std::array::from_fn(|d| a0[d] - b0[d]);
        let dp: [f64; 3] = std::array::from_fn(|d| (a1[d] - a0[d]) - (b1[d] - b0[d]));
        let (pp, pd) = (
            p0[0] * p0[0] + p0[1] * p0[1] + p0[2] * p0[2],
            p0[0] * dp[0] + p0[1] * dp[1] + p0[2] * dp[2],
        );
        let dd = dp[0] * dp[0] + dp[1] * dp[1] + dp[2] * dp[2];
        let f = if dd > 0.0 {
            (-pd / dd).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let closest = pp + 2.0 * f * pd + f * f * dd;
        let reach = (self.radius[i] + self.radius[j]) * (1.0 + 1e-6);
        closest <= reach * reach
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.n[1] + c[1]) * self.n[2] + c[2]
    }

    /// The sediments after `i` in the 27 cells around its own, in index order.
    fn neighbours_after(&self, i: usize, out: &mut Vec<usize>) {
        out.clear();
        let Some(c) = self.cell_of[i] else {
            return;
        };
        let range = |v: usize, n: usize| v.saturating_sub(1)..=(v + 1).min(n - 1);
        let (z0, z1) = (c[2].saturating_sub(1), (c[2] + 1).min(self.n[2] - 1));
        for x in range(c[0], self.n[0]) {
            for y in range(c[1], self.n[1]) {
                let a = self.start[self.index([x, y, z0])] as usize;
                let b = self.start[self.index([x, y, z1]) + 1] as usize;
                out.extend(
                    self.order[a..b]
                        .iter()
                        .map(|&j| j as usize)
                        .filter(|&j| j > i),
                );
            }
        }
        out.sort_unstable();
    }
}

/// Collides sediments `i` < `j` if their straight paths over the last step (from
/// `x_prev` to `x`) met; true when they did.
#[allow(clippy::needless_range_loop)] // component loops over two grains' vectors
fn collide(
    all: &mut [Tracked],
    i: usize,
    j: usize,
    dt: f64,
    law: &dyn Fn(f64, f64) -> crate::sediment::contact::Hertz,
) -> bool {
    let (a, b) = (&all[i], &all[j]);
    let (ri, rj) = (0.5 * a.g.diameter, 0.5 * b.g.diameter);
    let reach = ri + rj;
    // Relative motion over the step, assumed straight.
    let p0: [f64; 3] = std::array::from_fn(|d| a.x_prev[d] - b.x_prev[d]);
    let p1: [f64; 3] = std::array::from_fn(|d| a.g.x[d] - b.g.x[d]);
    let dp: [f64; 3] = std::array::from_fn(|d| p1[d] - p0[d]);
    let (aa, bb, cc) = (
        dp.iter().map(|v| v * v).sum::<f64>(),
        2.0 * (0..3).map(|d| p0[d] * dp[d]).sum::<f64>(),
        p0.iter().map(|v| v * v).sum::<f64>() - reach * reach,
    );
    // Fraction of the step at first contact.
    let f = if cc <= 0.0 {
        0.0 // already touching at the start of the step
    } else {
        if aa <= 0.0 {
            return false;
        }
        let disc = bb * bb - 4.0 * aa * cc;
        if disc < 0.0 {
            return false;
        }
        let f = (-bb - disc.sqrt()) / (2.0 * aa);
        if !(0.0..=1.0).contains(&f) {
            return false;
        }
        f
    };
    let (mi, mj) = (a.g.mass(), b.g.mass());
    let m_star = mi * mj / (mi + mj);
    let v_rel: [f64; 3] = std::array::from_fn(|d| a.g.u[d] - b.g.u[d]);
    let at: [f64; 3] = std::array::from_fn(|d| p0[d] + f * dp[d]);
    let dist = norm(at).max(1e-300);
    let n: [f64; 3] = at.map(|v| v / dist);
    let vn = (0..3).map(|d| v_rel[d] * n[d]).sum::<f64>();
    if vn >= 0.0 {
        return false; // separating
    }
    // Sub-stepped Hertz contact of the relative motion from touching.
    let h = law(ri, rj);
    let tc = h.contact_time(m_star, -vn);
    let sub = tc / 60.0;
    let mut r = at.map(|v| v * (reach / dist));
    let mut v = v_rel;
    let mut spring = crate::sediment::contact::Spring::default();
    let force = |r: &[f64; 3], v: &[f64; 3], s: &mut crate::sediment::contact::Spring| {
        let d = norm(*r).max(1e-300);
        h.force(reach - d, r.map(|x| x / d), *v, s, sub)
    };
    let mut fr = force(&r, &v, &mut spring);
    for _ in 0..100_000 {
        for d in 0..3 {
            v[d] += 0.5 * sub * fr[d] / m_star;
            r[d] += sub * v[d];
        }
        fr = force(&r, &v, &mut spring);
        for d in 0..3 {
            v[d] += 0.5 * sub * fr[d] / m_star;
        }
        if norm(r) >= reach && (0..3).map(|d| r[d] * v[d]).sum::<f64>() > 0.0 {
            break;
        }
    }
    // New velocities (momentum conserved), positions from the contact point carried
    // ballistically over the rest of the step.
    let dv: [f64; 3] = std::array::from_fn(|d| v[d] - v_rel[d]);
    let rest = (1.0 - f) * dt;
    let (wi, wj) = (m_star / mi, m_star / mj);
    for (k, w, sign) in [(i, wi, 1.0), (j, wj, -1.0)] {
        let g = &mut all[k];
        let x_contact: [f64; 3] =
            std::array::from_fn(|d| g.x_prev[d] + f * (g.g.x[d] - g.x_prev[d]));
        for d in 0..3 {
            g.g.u[d] += sign * w * dv[d];
            g.g.x[d] = x_contact[d] + g.g.u[d] * rest;
        }
    }
    // Keep them apart if the rest of the step would overlap them again.
    let sep: [f64; 3] = std::array::from_fn(|d| all[i].g.x[d] - all[j].g.x[d]);
    let ds = norm(sep);
    if ds < reach && ds > 0.0 {
        let push = reach - ds;
        for d in 0..3 {
            all[i].g.x[d] += wi * push * sep[d] / ds;
            all[j].g.x[d] -= wj * push * sep[d] / ds;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> Setup {
        let scene = Scene::parse(include_str!("../../scenes/jet_analytic.toml"), "jet").unwrap();
        Setup::new(scene, Closure::Correlation, 1).unwrap()
    }

    /// Quartz on quartz, µ = 0.4.
    fn quartz(ri: f64, rj: f64) -> crate::sediment::contact::Hertz {
        crate::sediment::contact::Hertz::new(94e9, 0.17, 94e9, 0.17, ri * rj / (ri + rj), 0.4, 0.4)
    }

    fn ke(all: &[Tracked]) -> f64 {
        all.iter()
            .map(|g| 0.5 * g.g.mass() * g.g.u.iter().map(|v| v * v).sum::<f64>())
            .sum()
    }

    fn momentum(all: &[Tracked]) -> [f64; 3] {
        std::array::from_fn(|d| all.iter().map(|g| g.g.mass() * g.g.u[d]).sum())
    }

    /// Two grains of diameter `d` moving with `ua`, `ub` from `xa`, `xb` over one step.
    fn pair(
        d: f64,
        xa: [f64; 3],
        ua: [f64; 3],
        xb: [f64; 3],
        ub: [f64; 3],
        dt: f64,
    ) -> Vec<Tracked> {
        let s = setup();
        let mut v = vec![s.launch(0, 0.0, false), s.launch(1, 0.0, false)];
        for (g, (x, u)) in v.iter_mut().zip([(xa, ua), (xb, ub)]) {
            g.g.diameter = d;
            g.x_prev = x;
            g.g.u = u;
            g.g.x = std::array::from_fn(|k| x[k] + u[k] * dt);
        }
        v
    }

    #[test]
    fn a_head_on_collision_of_equal_grains_exchanges_their_velocities() {
        // 100 µm grains closing at 2 m/s, passing through each other within the step if
        // nothing stopped them: the continuous detection finds the contact, the Hertz
        // contact (elastic, no tangential motion) swaps the velocities.
        let dt = 1e-4;
        let mut v = pair(
            1e-4,
            [-1e-4, 0.0, 1e-3],
            [1.0, 0.0, 0.0],
            [1e-4, 0.0, 1e-3],
            [-1.0, 0.0, 0.0],
            dt,
        );
        let (e0, p0) = (ke(&v), momentum(&v));
        let law = quartz;
        assert!(collide(&mut v, 0, 1, dt, &law));
        assert!(
            (v[0].g.u[0] + 1.0).abs() < 1e-4 && (v[1].g.u[0] - 1.0).abs() < 1e-4,
            "{:?} {:?}",
            v[0].g.u,
            v[1].g.u
        );
        assert!((ke(&v) / e0 - 1.0).abs() < 1e-4);
        let p1 = momentum(&v);
        assert!((0..3).all(|d| (p1[d] - p0[d]).abs() < 1e-12 * e0.sqrt()));
        // Apart again after the step.
        assert!((v[1].g.x[0] - v[0].g.x[0]) >= 1e-4 * (1.0 - 1e-9));
    }

    #[test]
    fn an_oblique_collision_with_friction_creates_no_energy_and_conserves_momentum() {
        let dt = 1e-4;
        let mut v = pair(
            1e-4,
            [-1e-4, 3e-5, 1e-3],
            [1.0, 0.3, 0.0],
            [1e-4, 0.0, 1e-3],
            [-1.0, -0.2, 0.1],
            dt,
        );
        let (e0, p0) = (ke(&v), momentum(&v));
        let law = quartz;
        assert!(collide(&mut v, 0, 1, dt, &law));
        assert!(ke(&v) <= e0 * (1.0 + 1e-6), "{} > {e0}", ke(&v));
        let p1 = momentum(&v);
        assert!((0..3).all(|d| (p1[d] - p0[d]).abs() < 1e-9 * (p0[d].abs() + 1e-12)));
        // Grains that miss each other do not collide.
        let mut w = pair(
            1e-4,
            [-1e-4, 5e-4, 1e-3],
            [1.0, 0.0, 0.0],
            [1e-4, 0.0, 1e-3],
            [-1.0, 0.0, 0.0],
            dt,
        );
        assert!(!collide(&mut w, 0, 1, dt, &law));
    }

    /// The jet scene in still water (or a flow set afterwards) with the given forces.
    fn resting_setup(forces: &str) -> Setup {
        let text = include_str!("../../scenes/jet_analytic.toml")
            .replace("model = \"impinging-jet\"", "model = \"still\"")
            .replace("eddies = true", "eddies = false")
            .replace("max_time = 0.02", "max_time = 10.0")
            .replace(
                "forces = [\"drag\", \"pressure-gradient\", \"added-mass\", \"lift\", \"buoyancy\", \"gravity\"]",
                &format!("forces = {forces}"),
            );
        let scene = Scene::parse(&text, "resting").unwrap();
        Setup::new(scene, Closure::Correlation, 1).unwrap()
    }

    /// A grain of diameter `d` resting on the plate at the origin with velocity `u`.
    fn resting_grain(s: &Setup, d: f64, u: [f64; 3]) -> Tracked {
        let mut g = s.launch(0, 0.0, false);
        g.g.diameter = d;
        g.g.x = [0.0, 0.0, 0.5 * d];
        g.g.u = u;
        g
    }

    #[test]
    fn a_grain_sliding_on_the_plate_stops_where_coulomb_says() {
        // Gravity and buoyancy only: kinetic friction under the reduced weight g' stops a
        // grain launched along the plate at v0 after v0² / (2 µ g') (within 1 %), it
        // records no impact and then stays: stuck in a steady field, it is deposited.
        let s = resting_setup("[\"gravity\", \"buoyancy\"]");
        let (v0, mu) = (0.05, s.sediment.friction_coefficient);
        let g_red = (1.0 - s.fluid.density / s.sediment.density) * crate::sediment::G0;
        let mut g = resting_grain(&s, 1e-4, [v0, 0.0, 0.0]);
        let t_stop = v0 / (mu * g_red);
        for _ in 0..(1.5 * t_stop / s.dt) as usize {
            s.advance(&mut g);
        }
        let want = v0 * v0 / (2.0 * mu * g_red);
        assert!(
            (g.g.x[0] / want - 1.0).abs() < 0.01,
            "{} vs {want}",
            g.g.x[0]
        );
        assert!(g.ledger.is_empty() && g.resting);
        assert_eq!(g.fate, Some(Fate::Deposited));
        assert_eq!(g.g.u, [0.0; 3]);
        assert_eq!(g.g.x[2], 0.5e-4);
    }

    #[test]
    fn a_grain_pressed_on_the_plate_by_the_flow_sticks_or_slides_as_coulomb_says() {
        // A flow pressing onto the plate at 0.5 m/s with a tangential part: below the
        // friction cone (0.1 / 0.5 < µ = 0.4) the grain stays where it is; above it
        // (0.5 / 0.5) it slides, slower than the flow. Neither records an impact.
        for (ux, slides) in [(0.1, false), (0.5, true)] {
            let mut s = resting_setup(
                "[\"drag\", \"pressure-gradient\", \"added-mass\", \"buoyancy\", \"gravity\"]",
            );
            s.flow = Box::new(Uniform {
                velocity: [ux, 0.0, -0.5],
            });
            let mut g = resting_grain(&s, 1e-4, [0.0; 3]);
            for _ in 0..2000 {
                s.advance(&mut g);
            }
            assert!(g.ledger.is_empty(), "{} impacts", g.ledger.len());
            assert!(g.resting);
            if slides {
                assert!(g.g.u[0] > 0.0 && g.g.u[0] < ux, "{:?}", g.g.u);
            } else {
                assert_eq!((g.g.x[0], g.g.u[0]), (0.0, 0.0));
            }
        }
    }

    #[test]
    fn a_grain_that_goes_non_finite_is_stopped_and_counted_not_recorded() {
        // A field that returns NaN below 1 mm: the grain stops there with its own fate
        // and nothing non-finite reaches the ledger.
        struct Broken;
        impl FlowField for Broken {
            fn sample(&self, x: [f64; 3], t: f64) -> crate::flow::FlowSample {
                let mut s = Uniform {
                    velocity: [0.0, 0.0, -1.0],
                }
                .sample(x, t);
                if x[2] < 1e-3 {
                    s.velocity = [f64::NAN; 3];
                }
                s
            }
        }
        let mut s = setup();
        s.flow = Box::new(Broken);
        let r = run(&s, 20, 1, 0, &|_| {});
        assert!(
            r.sediments.iter().all(|(_, f)| *f == Fate::NonFinite),
            "{:?}",
            r.sediments
        );
        assert!(r.ledger.is_empty());
    }

    #[test]
    fn colliding_runs_are_deterministic_and_do_collide() {
        let mut scene =
            Scene::parse(include_str!("../../scenes/jet_analytic.toml"), "jet").unwrap();
        scene.sediment.collisions = true;
        let a = run(
            &Setup::new(scene.clone(), Closure::Correlation, 4).unwrap(),
            400,
            1,
            5,
            &|_| {},
        );
        let b = run(
            &Setup::new(scene, Closure::Correlation, 4).unwrap(),
            400,
            2,
            5,
            &|_| {},
        );
        assert!(
            a.collisions > 0,
            "no collision among 400 grains at 1 % in the jet"
        );
        assert_eq!(a.collisions, b.collisions);
        assert_eq!(a.ledger, b.ledger);
        assert_eq!(a.tracks, b.tracks);
        assert_eq!(a.sediments.len(), 400);
    }
}
