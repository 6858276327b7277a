//! The paper's validation flow in the r–z plane (§III.A, Fig. 2): a round water jet of
//! speed C0 and radius r0 leaves an inlet at the standoff height and falls onto a plate.
//!
//! * Inlet: columns of [`Kind::Inlet`] particles above the standoff, set across the jet so
//!   that the cloud's edge is at r0 ([`InletWidth`]), moving at their column's speed at
//!   the reference density (a free jet carries no pressure); a particle that has moved
//!   below the standoff becomes fluid and a new one enters on top of its column. The
//!   velocity profile is uniform (a nozzle's core, default) or fully developed turbulent
//!   pipe flow's power law ([`InletProfile`]).
//! * Plate: two layers of wall particles under z = 0 (one layer leaves the fluid layer next
//!   to it 12.5 % short of support), out past the outlet radius.
//! * Outlet: fluid three kernel radii beyond the plate radius leaves (the plate runs two
//!   further); the free surface is the cloud's edge.
//! * Steady state: the force on the plate averaged over windows of one transit time
//!   ((standoff + plate radius)/C0; [`JetSpec::window_over_transit`] sets another length)
//!   changes by less than the tolerance in successive windows spanning two transit times
//!   and at least two windows (one calm window once let a jet that blew up a window later
//!   pass); the outputs are then averaged over one more window.
//!
//! Reported against physics.md §1.3 and §11.1: the plate force ρQC0 = ρπr0²C0², the
//! stagnation pressure ½ρC0², the film thickness r0²/(2r) of an inviscid film. The film
//! is the water's depth: the fluid's mass over an annulus of the plate divided by ρ0 and
//! the annulus' area, which needs no choice of where a particle's surface is; its depth
//! by the particles' volume is reported beside it (larger where the film, at no gauge
//! pressure, has spread below ρ0: 0.65–0.86 ρ0 at 8 per diameter).
//!
//! **Plate force, stagnation pressure and film validated at 32 per diameter** (the
//! macro-node's `[fluid] model = "fvpm"` runs it). With the defaults (the inlet's
//! edge at r0, a 0.1 C0 particle-velocity correction, mirror walls, the wall stop, no
//! gauge pressure below 0, the velocity diffusion on the reconstructed jump) the plate
//! force (r ≤ the plate radius) is 0.985, 0.984 and 0.978 ρQC0 at 8, 16 and 32 particles
//! per diameter, the stagnation pressure on the plate 1.007, 1.012 and 1.025 ½ρC0², the
//! film (water's depth) 1.59, 1.19 and 1.09 times the inviscid r0²/(2r) at r = 2r0,
//! steady by 2.75 ms (README; on the raw jump the film was 2–8 times). The path there,
//! measured at 8 particles per jet diameter (`cargo run --release -p fluid --example
//! jet`; the jet then as resolved had radius 1.75 mm, the cloud's edge a kernel radius
//! outside the outer particles, ρQC0 = 0.960 N; ½ρC0² = 49.9 kPa), with the switches as
//! they were:
//!
//! * AUSM+-up unscaled (f_a = 1), outlet at the plate radius: steady by 6 ms, plate force
//!   1.08 ρQC0, stagnation pressure 0.56 ½ρC0² (the axis wall's density then), a film 4–5 times the inviscid thickness
//!   moving at about 1.8 m/s instead of 10. Its velocity diffusion scales with the sound
//!   speed: an artificial viscosity of order K_u a h ≈ 0.03 m²/s on every sheared pair (a
//!   jet Reynolds number below 1), and the fluid next to the plate slides into the wall
//!   layers. With the outlet moved three kernel radii out (now) it is not steady by 7 ms
//!   (window forces 1.34, 1.23, 1.34, 1.31, 1.21, 1.08 ρQC0 over 2–7 ms).
//! * With Liou's low-Mach scaling (M_∞ = C0/a0 = 0.1, f_a = 0.19; the default) and the
//!   axis as a mirror: window forces 0.82, 1.05, 0.88, 0.98, 0.92 ρQC0 over 1–5 ms, then
//!   at 5.0 ms a particle in spray past the plate radius (r = 6.2 mm, z = 2.0 mm) has lost
//!   all its mass: it is one of 15 fluid particles collapsed to within 10 µm of each other
//!   (kernel radius 0.45 mm). Coincident kernels have no interaction vector, so nothing
//!   keeps particles that move with the fluid apart; the paper's ALE velocity correction
//!   or a particle shift is needed. Without the mirror the jet's leading particle on the
//!   axis crosses it within 0.1 ms.
//! * With a particle-velocity correction of 0.05 C0 ([`JetSpec::shift_over_speed`]):
//!   0.78, 0.87, 0.86 ρQC0 over 1–3 ms, then between 3 and 4 ms the film is blown apart
//!   (particles 281 → 152, force 1.68 ρQC0, stagnation pressure −3.7 ½ρC0²); a single
//!   calm window had let that run pass as steady at 3 ms, so two are now required.
//! * The interface velocity ½(ẋ_i + ẋ_j) breaks the geometric conservation law next to a
//!   velocity jump (pinned in the disc tests). A film at 8 per diameter is thinner than
//!   one spacing beyond r = 2.5 r0.
//! * Where it goes wrong, from snapshots every 0.1 ms (the example's `--snapshots DIR
//!   --window 0.1`): from about 1.5 ms fluid particles sink into the plate's two wall
//!   layers (their densities there 1.02 ρ₀, the walls' read 3.5–4.3 ρ₀: the wall kernels
//!   lose their volume to the fluid inside them), and the plate force in 20 µs windows
//!   swings by ±50 % from 1.7 ms. Switches tried at 0.05 C0 correction: a tangential
//!   correction at the free surface ([`SurfaceShift::Tangential`]) blows apart as the
//!   full one does (0.83, 0.91, 0.75 ρQC0 over 1–3 ms, 178 particles at 4 ms); mirror
//!   walls ([`WallFlux::Mirror`]) alone sooner (2.5 ms), the fluid still entering them;
//!   mirror walls with the wall stop ([`JetSpec::wall_stop`]) keep the fluid above the
//!   plate and give 0.96, 1.00, 1.02, 0.96, 1.07 ρQC0 in 0.25 ms windows over 1–2 ms,
//!   then an acoustic oscillation grows (20 µs windows: 0.6–1.7 N at 1.8 ms, −44 N at
//!   2.3 ms); the same unscaled (f_a = 1) does not blow up by 3.5 ms but its film is the
//!   slow puddle of the unscaled scheme and the water accumulates (316 → 452 particles
//!   over 2.3–3.5 ms). The falling column, which should be at zero gauge pressure, carries
//!   bands of ±50 kPa: acoustic waves that nothing at these Mach numbers damps.

use std::f64::consts::TAU;
use std::time::Instant;

use super::field::{Averager, AxisymField};
use super::solver::{
    Cloud, InterfaceVelocity, Kernel, Kind, Limiter, Physics, StepError, SurfaceShift,
    VelocityJump, Viscous, WallFlux,
};
use super::turbulence::KEpsilon;
use crate::tait::Tait;

/// The jet and its numerics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JetSpec {
    /// Jet speed C0, m/s.
    pub speed: f64,
    /// Jet radius r0, m.
    pub radius: f64,
    /// Height of the inlet above the plate, m.
    pub standoff: f64,
    /// Radius beyond which fluid leaves the plate, m.
    pub plate_radius: f64,
    /// Fluid particles per jet diameter (the accuracy knob; the paper's: 32).
    pub per_diameter: usize,
    /// Kernel radius over particle spacing.
    pub kernel_ratio: f64,
    /// Speed of sound over jet speed (weakly compressible: ≥ 10, physics.md §7.1).
    pub sound_over_speed: f64,
    /// Dynamic viscosity, Pa s.
    pub viscosity: f64,
    /// Gravity toward the plate, m/s².
    pub gravity: f64,
    /// Acoustic CFL number.
    pub cfl: f64,
    /// AUSM+-up scaled for low Mach numbers with M_∞ = 1/`sound_over_speed` (Liou's f_a);
    /// false: unscaled (f_a = 1, a velocity diffusion of order K_u a h).
    pub low_mach_scaling: bool,
    /// The particle-velocity correction's speed over C0 ([`Cloud::shift`]; 0: particles
    /// move with the fluid).
    pub shift_over_speed: f64,
    /// The correction at the free surface ([`SurfaceShift`]).
    pub surface_shift: SurfaceShift,
    /// Length of the steady-state test's windows over the transit time (standoff + plate
    /// radius)/C0: shorter windows see the flow more often and average less.
    pub window_over_transit: f64,
    /// How the fluid meets the plate's particles ([`WallFlux`]).
    pub wall_flux: WallFlux,
    /// Fluid particles stop approaching the plate's particles ([`Cloud::wall_stop`]).
    pub wall_stop: bool,
    /// The lowest gauge pressure, Pa ([`Physics::pressure_floor`]; −∞: none).
    pub pressure_floor: f64,
    /// The standard k–ε model with wall functions ([`KEpsilon`]); none: laminar. The
    /// inlet's k and ε are fully developed pipe flow's at the jet's Reynolds number
    /// ([`KEpsilon::pipe_inlet`]).
    pub turbulence: Option<KEpsilon>,
    /// AUSM+-up's velocity-diffusion coefficient ([`Physics::velocity_diffusion`]).
    pub velocity_diffusion: f64,
    /// What the velocity diffusion acts on ([`Physics::velocity_jump`]).
    pub velocity_jump: VelocityJump,
    /// The viscous force's discretisation ([`Physics::viscous`]).
    pub viscous: Viscous,
    /// The ALE interfaces' velocity ([`Cloud::interface_velocity`]).
    pub interface_velocity: InterfaceVelocity,
    /// Where the inlet's particles sit across the jet ([`InletWidth`]).
    pub inlet_width: InletWidth,
    /// The inlet's velocity across the jet ([`InletProfile`]).
    pub inlet_profile: InletProfile,
}

/// Where the inlet's columns of particles sit across the jet. A particle's disc reaches a
/// kernel radius out, so the cloud's edge — the jet's surface — lies a kernel radius
/// outside its outer column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InletWidth {
    /// The jet as resolved is the scene's: the columns' radial spacing (within 0.7–1.5
    /// spacings; one column within a kernel radius of the axis) is chosen so that the inlet's mass flux at the reference density is
    /// ρπr0²C0 to 10⁻⁴, so the plate force and the impact statistics compare with r0's.
    #[default]
    Nominal,
    /// Columns one spacing apart filling r ≤ r0: the resolved jet is wider than r0 by a
    /// kernel radius less half a spacing (1.75 mm for r0 = 1.5 mm at 8 per diameter).
    Particles,
}

/// The inlet's velocity across the jet; its bulk (mass-weighted) mean is C0 either way.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum InletProfile {
    /// C0 everywhere (a nozzle's flat core).
    #[default]
    Uniform,
    /// Fully developed turbulent pipe flow, u/U_max = (1 − r/r0)^(1/n) (physics.md §7.5:
    /// n ≈ 6.5–7 at Re_D = 3 × 10⁴); its momentum flux is about 1.02 ρQC0 at n = 7 and
    /// its centreline 1.22 C0.
    Pipe {
        /// The power law's n.
        exponent: f64,
    },
    /// Fully developed pipe flow as the periodic pipe computes it under k–ε ([`super::pipe`]:
    /// the nozzle's radius and bulk speed C0, the jet's viscosity, half the jet's particles
    /// per diameter across the radius, run to its steady state first — not steady is an
    /// error): the velocity, k and ε across the nozzle, interpolated to the inlet's columns
    /// (the power law's uniform k and ε are code_saturne's estimate; the radial profiles
    /// the paper used were not found, physics.md §7.5). Laminar: Hagen–Poiseuille's
    /// parabola.
    Developed,
}

impl Default for JetSpec {
    /// The paper's jet (10 m/s, r0 = 1.5 mm, 5 mm standoff, 10 mm plate) in water at 32
    /// particles per jet diameter, kernels 1.2 spacings wide, sound at 10 C0, CFL 0.25,
    /// AUSM+-up scaled for low Mach numbers; the switches that make it steady (README):
    /// a particle-velocity correction of 0.1 C0, mirror walls that fluid particles stop
    /// approaching, no gauge pressure below 0; windows of a quarter transit.
    fn default() -> Self {
        Self {
            speed: 10.0,
            radius: 1.5e-3,
            standoff: 5e-3,
            plate_radius: 5e-3,
            per_diameter: 32,
            kernel_ratio: 1.2,
            sound_over_speed: 10.0,
            viscosity: 1.0e-3,
            gravity: 9.81,
            cfl: 0.25,
            low_mach_scaling: true,
            shift_over_speed: 0.1,
            surface_shift: SurfaceShift::Full,
            window_over_transit: 0.25,
            wall_flux: WallFlux::Mirror,
            wall_stop: true,
            pressure_floor: 0.0,
            turbulence: None,
            velocity_diffusion: crate::ausm_plus::K_U,
            velocity_jump: VelocityJump::default(),
            viscous: Viscous::default(),
            interface_velocity: InterfaceVelocity::default(),
            inlet_width: InletWidth::Nominal,
            inlet_profile: InletProfile::Uniform,
        }
    }
}

/// What the jet run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct JetReport {
    /// Force of the fluid on the plate (its wall particles out to the plate radius), N
    /// (averaged over the last window).
    pub plate_force_n: f64,
    /// The inlet's momentum flux as resolved, N (ρQC0 for a uniform inlet; about 2 %
    /// more for the pipe's profile).
    pub momentum_flux_n: f64,
    /// The radius of a uniform jet with the inlet's mass flux, m (the particles' jet: its
    /// edge is the cloud's, a kernel radius outside its outer particles).
    pub resolved_radius_m: f64,
    /// Pressure on the plate at its centre, Pa: the fluid's load on the wall's innermost
    /// column of particles over its disc (r < Δx; [`Cloud::plate_pressure`]), averaged
    /// over the last window.
    pub stagnation_pressure_pa: f64,
    /// The fluid particles' own pressure there, Pa: their mean within a spacing of the
    /// centre (r < Δx, 0 ≤ z < 1.5 Δx; NaN if none was there), over the last window —
    /// below the plate's (the interface pressure adds their push toward the wall).
    pub centre_fluid_pressure_pa: f64,
    /// The radial velocity gradient at the stagnation point, 1/s: ∂u_r/∂r of the averaged
    /// field one spacing above the plate over r ≤ r0/2 ([`AxisymField::radial_gradient`];
    /// free-jet theory: about 0.9 C0/r0). NaN if no water was there.
    pub stagnation_gradient_per_s: f64,
    /// Film thickness, the water's depth (mass over ρ0 and area), (r, h) in m, at annuli
    /// one spacing wide from r0 outward.
    pub film_thickness_m: Vec<[f64; 2]>,
    /// The same by the particles' volume, (r, h) in m.
    pub film_volume_thickness_m: Vec<[f64; 2]>,
    /// Simulated time at which the flow was judged steady, s.
    pub steady_at_s: f64,
    /// Simulated time at the end, s.
    pub simulated_s: f64,
    /// Wall-clock time of the fluid, s.
    pub fluid_wall_time_s: f64,
    /// Time steps taken.
    pub steps: u64,
    /// Particle-steps taken (particles summed over steps).
    pub particle_steps: u64,
    /// Largest number of particles at once.
    pub particles_max: usize,
    /// The fluid's axial momentum balance over the last window ([`MomentumBudget`]).
    pub budget: MomentumBudget,
    /// The flow averaged over the last window on a grid of one particle spacing over the
    /// plate (r ≤ plate radius) up to the inlet (z ≤ standoff), [`AxisymField`].
    pub field: AxisymField,
}

/// The fluid's axial (toward the plate) momentum balance over a window, N (rates over the
/// full circle): what the inlet's rows bring as they become water, what leaves with the
/// particles removed, the water's weight, the change of the momentum held, and the plate's
/// force and the wall's past it. `residual` = inlet + weight − removed − change − plate −
/// beyond: what the fluxes between the inlet's rows and the water add (their pressure),
/// and any defect of conservation. Measured (README): within 0.12 % of the plate force
/// at 8, 16 and 32 per diameter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MomentumBudget {
    /// Momentum of the inlet rows that became water, per second, N.
    pub inlet_n: f64,
    /// Momentum removed with water past the outlet radius, per second, N.
    pub outlet_n: f64,
    /// Removed with water that went below the plate's wall layers, per second, N.
    pub below_plate_n: f64,
    /// Removed with water thrown above the inlet, per second, N.
    pub thrown_clear_n: f64,
    /// The water's weight (mean over the window), N.
    pub weight_n: f64,
    /// The change of the water's momentum over the window, per second, N.
    pub change_n: f64,
    /// The plate force (mean over the window; r ≤ the plate radius), N.
    pub plate_n: f64,
    /// The force on the wall past the plate radius, out to the outlet (mean), N.
    pub beyond_plate_n: f64,
    /// inlet + weight − removed − change − plate − beyond, N.
    pub residual_n: f64,
}

/// Why the jet did not give a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JetError {
    /// A parameter out of its range.
    #[error("jet: {0}")]
    Spec(String),
    /// The developed inlet's pipe failed.
    #[error("jet's developed inlet: {0}")]
    Inlet(#[from] super::pipe::PipeError),
    /// The solver stopped.
    #[error("jet at t = {t:.3e} s: {source}")]
    Step {
        /// Simulated time, s.
        t: f64,
        /// Why.
        source: StepError,
    },
    /// No steady state within the time allowed.
    #[error(
        "jet: not steady after {simulated:.3e} s (the plate force still changed by {change:.1} % between windows, tolerance {tolerance:.1} %)"
    )]
    NotSteady {
        /// Simulated time, s.
        simulated: f64,
        /// Last change between windows, %.
        change: f64,
        /// Tolerance, %.
        tolerance: f64,
    },
}

impl JetSpec {
    /// The fluid's physics for this jet: Tait water with a0 = `sound_over_speed` × C0,
    /// gravity toward the plate, AUSM+-up's reference Mach number.
    pub fn physics(&self) -> Physics {
        Physics {
            eos: Tait::water(self.sound_over_speed * self.speed),
            viscosity: self.viscosity,
            gravity: [0.0, -self.gravity],
            mach_ref: if self.low_mach_scaling {
                1.0 / self.sound_over_speed
            } else {
                1.0
            },
            pressure_floor: self.pressure_floor,
            velocity_diffusion: self.velocity_diffusion,
            velocity_jump: self.velocity_jump,
            limit_jump: false,
            viscous: self.viscous,
        }
    }

    pub(crate) fn check(&self) -> Result<(), JetError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(JetError::Spec(format!(
                    "{name} = {v}: must be finite and > 0"
                )))
            }
        };
        pos("speed", self.speed)?;
        pos("radius", self.radius)?;
        pos("standoff", self.standoff)?;
        pos("cfl", self.cfl)?;
        pos("window over transit", self.window_over_transit)?;
        if self.plate_radius <= self.radius {
            return Err(JetError::Spec(format!(
                "plate radius {} m: must exceed the jet radius {} m",
                self.plate_radius, self.radius
            )));
        }
        if !(4..=128).contains(&self.per_diameter) {
            return Err(JetError::Spec(format!(
                "{} particles per jet diameter: the range is 4–128",
                self.per_diameter
            )));
        }
        if !(1.0..=2.0).contains(&self.kernel_ratio) {
            return Err(JetError::Spec(format!(
                "kernel ratio {}: the range is 1–2 spacings",
                self.kernel_ratio
            )));
        }
        if self.sound_over_speed < 5.0 {
            return Err(JetError::Spec(format!(
                "sound speed {} × C0: below 5 × C0 the water is not weakly compressible",
                self.sound_over_speed
            )));
        }
        if !(0.0..=1.0).contains(&self.shift_over_speed) {
            return Err(JetError::Spec(format!(
                "particle-velocity correction {} × C0: the range is 0–1",
                self.shift_over_speed
            )));
        }
        if self.pressure_floor.is_nan() || self.pressure_floor > 0.0 {
            return Err(JetError::Spec(format!(
                "pressure floor {} Pa: must be at most 0 (gauge; −inf for none)",
                self.pressure_floor
            )));
        }
        if !(0.0..=1.0).contains(&self.velocity_diffusion) {
            return Err(JetError::Spec(format!(
                "velocity diffusion K_u = {}: the range is 0–1 (AUSM+-up's: 0.75)",
                self.velocity_diffusion
            )));
        }
        if let InletProfile::Pipe { exponent } = self.inlet_profile
            && !(exponent.is_finite() && (1.0..=20.0).contains(&exponent))
        {
            return Err(JetError::Spec(format!(
                "pipe profile exponent n = {exponent}: the range is 1–20 (physics.md §7.5: 6–10)"
            )));
        }
        if !(self.viscosity >= 0.0 && self.gravity >= 0.0 && self.cfl <= 1.0) {
            return Err(JetError::Spec(
                "viscosity and gravity must be >= 0 and the CFL number <= 1".into(),
            ));
        }
        Ok(())
    }
}

/// One window of the steady-state test, as it closes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Simulated time at the window's end, s.
    pub time_s: f64,
    /// Particles (fluid, wall and inlet) at the window's end.
    pub particles: usize,
    /// Plate force averaged over the window, N.
    pub plate_force_n: f64,
    /// Relative change of the plate force from the previous window (∞ for the first).
    pub change: f64,
    /// Wall-clock time so far, s.
    pub wall_s: f64,
    /// Time steps so far.
    pub steps: u64,
    /// The window's shortest and longest time step, s.
    pub step_range_s: [f64; 2],
    /// The particle that set the window's shortest step, as it was then.
    pub shortest_by: Option<Limiter>,
}

/// The steady-state test on window-averaged plate forces: steady once the force has
/// changed by less than the tolerance in successive windows spanning two transit times
/// (at least two windows), after two transit times.
#[derive(Debug, Clone)]
pub(crate) struct SteadyTest {
    tolerance: f64,
    transit: f64,
    calm_needed: u32,
    calm: u32,
    previous: Option<f64>,
    /// The last window's relative change (∞ before two windows).
    pub(crate) last_change: f64,
}

impl SteadyTest {
    /// For windows of `window_over_transit` transit times of `transit` s.
    pub(crate) fn new(tolerance: f64, transit: f64, window_over_transit: f64) -> Self {
        Self {
            tolerance,
            transit,
            calm_needed: (2.0 / window_over_transit).ceil().max(2.0) as u32,
            calm: 0,
            previous: None,
            last_change: f64::INFINITY,
        }
    }

    /// A window closing at `time` (s) with mean force `mean` (N): its relative change
    /// from the previous one, and whether the flow is now steady.
    pub(crate) fn close(&mut self, mean: f64, time: f64) -> (f64, bool) {
        if let Some(p) = self.previous {
            self.last_change = ((mean - p) / mean).abs();
        }
        self.calm = if self.previous.is_some() && self.last_change < self.tolerance {
            self.calm + 1
        } else {
            0
        };
        self.previous = Some(mean);
        (
            self.last_change,
            time > 2.0 * self.transit && self.calm >= self.calm_needed,
        )
    }
}

/// Runs the jet until steady (tolerance: relative change of the window-averaged plate
/// force), for at most `max_time` s of simulated time; `progress` sees every window and
/// the particles as it closes.
pub fn run(
    spec: &JetSpec,
    max_time: f64,
    tolerance: f64,
    mut progress: impl FnMut(&Window, &Cloud),
) -> Result<JetReport, JetError> {
    spec.check()?;
    let started = Instant::now();
    let dx = 2.0 * spec.radius / spec.per_diameter as f64;
    let h = spec.kernel_ratio * dx;
    let physics = spec.physics();
    let rho0 = physics.eos.rho0;
    let columns = inlet_columns(spec, dx, h)?;
    let cols = columns.len();
    // Plate, a few spacings past the outlet; the inlet's rows; a column of falling water
    // under them down to half the standoff.
    // The fluid leaves three kernel radii past the plate radius (a removal makes its
    // neighbours' kernels a free surface at once: kept away from what is measured), over
    // a plate that runs two kernel radii further.
    let outlet = spec.plate_radius + 3.0 * h;
    let plate_cols = ((outlet + 2.0 * h) / dx).ceil() as usize;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for w in 0..2 {
        for k in 0..plate_cols {
            x.push([(k as f64 + 0.5) * dx, -(w as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
        }
    }
    let inlet_rows = (spec.kernel_ratio.ceil() as usize) + 1;
    let fill = ((0.5 * spec.standoff) / dx).floor() as usize;
    for l in 0..fill + inlet_rows {
        let z = spec.standoff - (fill as f64 - l as f64 - 0.5) * dx;
        for &r in &columns {
            x.push([r, z]);
            kind.push(if l < fill { Kind::Fluid } else { Kind::Inlet });
        }
    }
    let rho = vec![rho0; x.len()];
    let mut cloud = Cloud::at_rest(x, vec![h; kind.len()], kind, &rho, Kernel::Disc)
        .map_err(|source| JetError::Step { t: 0.0, source })?;
    cloud.shift = spec.shift_over_speed * spec.speed;
    cloud.surface_shift = spec.surface_shift;
    cloud.wall_flux = spec.wall_flux;
    cloud.wall_stop = spec.wall_stop;
    cloud.interface_velocity = spec.interface_velocity;
    cloud.wall_spacing = dx;
    cloud.turbulence = spec.turbulence;
    // Every column of the jet carries the mass of its particle in a row of the falling
    // column's middle: density ρ₀ there, the jet's edge at the cloud's edge (a kernel
    // radius outside its outer particles).
    let first = 2 * plate_cols;
    let developed = match spec.inlet_profile {
        InletProfile::Developed => Some(developed_inlet(spec, &columns)?),
        _ => None,
    };
    let inlet_turbulence = inlet_turbulence(spec, developed.as_deref(), cols, rho0);
    for i in first..cloud.x.len() {
        let [k, e] = inlet_turbulence[(i - first) % cols];
        cloud.k[i] = k;
        cloud.epsilon[i] = e;
    }
    // The masses the inlet's spacing was set with (a row with rows enough on both sides:
    // the falling column's own middle row is one such only when the column is tall).
    let column_mass = ring_masses(&columns, dx, h, rho0)?;
    let column_speed = inlet_speeds(spec, &columns, &column_mass, developed.as_deref());
    for i in first..cloud.x.len() {
        let k = (i - first) % cols;
        cloud.mass[i] = column_mass[k];
        cloud.momentum[i] = [0.0, -column_mass[k] * column_speed[k]];
    }
    // The jet as resolved (each column's particles enter one spacing apart at its
    // speed): its mass and momentum fluxes, and the radius of a uniform jet at C0 that
    // carries its mass.
    let mass_flux = TAU * dot(&column_mass, &column_speed) / dx;
    let momentum_flux = TAU
        * column_mass
            .iter()
            .zip(&column_speed)
            .map(|(m, u)| m * u * u)
            .sum::<f64>()
        / dx;
    let resolved_radius = (mass_flux / (rho0 * std::f64::consts::PI * spec.speed)).sqrt();
    // Each column's top row, moving with it.
    let mut top = vec![spec.standoff + (inlet_rows as f64 - 0.5) * dx; cols];
    let transit = (spec.standoff + spec.plate_radius) / spec.speed;
    let window = spec.window_over_transit * transit;
    // Calm windows that make the flow steady: two, and at least two transit times of them.
    let mut test = SteadyTest::new(tolerance, transit, spec.window_over_transit);
    let (mut steps, mut particle_steps, mut particles_max) = (0u64, 0u64, 0usize);
    let (mut window_force, mut window_p, mut window_n) = (0.0, 0.0, 0u64);
    let mut window_beyond = 0.0;
    let mut window_p_n = 0u64;
    let mut window_plate_p = 0.0;
    let mut steady_at: Option<f64> = None;
    let mut window_end = window;
    // The window's shortest and longest step, s.
    let mut window_dt = [f64::INFINITY, 0.0f64];
    let mut shortest_by: Option<Limiter> = None;
    let bins: Vec<f64> = {
        let mut v = Vec::new();
        let mut r = spec.radius;
        while r + dx <= spec.plate_radius {
            v.push(r);
            r += dx;
        }
        v
    };
    let mut film = vec![[0.0; 2]; bins.len()];
    let mut film_n = 0u64;
    let mut averager = Averager::new(dx, spec.plate_radius, spec.standoff);
    // The window's momentum balance: sums (N s) and the water's momentum at its start.
    let toward = |c: &Cloud| -> f64 {
        (0..c.x.len())
            .filter(|&i| c.kind[i] == Kind::Fluid)
            .map(|i| -TAU * c.momentum[i][1])
            .sum()
    };
    let mut flow_in = [0.0; 4]; // inlet, outlet, below the plate, thrown clear
    let mut weight = 0.0;
    let (mut held_at_start, mut window_start) = (toward(&cloud), cloud.time);
    loop {
        let t = cloud.time;
        let err = |source| JetError::Step { t, source };
        let (dt, by) = cloud.limiting_step(&physics, spec.cfl).map_err(err)?;
        if dt < window_dt[0] {
            shortest_by = by;
        }
        window_dt = [window_dt[0].min(dt), window_dt[1].max(dt)];
        let stale = cloud.step_deferring_geometry(dt, &physics).map_err(err)?;
        steps += 1;
        particle_steps += cloud.x.len() as u64;
        particles_max = particles_max.max(cloud.x.len());
        for (t, u) in top.iter_mut().zip(&column_speed) {
            *t -= u * dt;
        }
        // Inlet rows that passed the standoff become water (no change of geometry); a new
        // row enters on top.
        for ((k, x), q) in cloud.kind.iter_mut().zip(&cloud.x).zip(&cloud.momentum) {
            if *k == Kind::Inlet && x[1] < spec.standoff {
                *k = Kind::Fluid;
                flow_in[0] += -TAU * q[1];
            }
        }
        let mut changed = false;
        for k in 0..cols {
            while top[k] + dx < spec.standoff + inlet_rows as f64 * dx {
                top[k] += dx;
                let u = [0.0, -column_speed[k]];
                let m = column_mass[k];
                cloud.push(
                    [columns[k], top[k]],
                    h,
                    Kind::Inlet,
                    m,
                    u,
                    inlet_turbulence[k],
                );
                changed = true;
            }
        }
        // The outlet, and water thrown clear of the plate.
        let highest = top.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let (out_r, floor, ceiling) = (outlet, -3.0 * dx, highest + 2.0 * dx);
        // Past the plate's radius, where nothing is measured, the outlet also takes a
        // fluid particle that the removals ahead of it have left nearly alone: one from
        // the columns by the axis (their mass per radian ∝ r_k) whose kernel, open on two
        // sides, holds thousands of times its water's volume. Its viscous step ρh²/(2μ)
        // is then shorter than water's acoustic step h/a0 (at 64 per diameter it set
        // steps of 1.8–3.2 × 10⁻⁸ s against 1.27 × 10⁻⁷, measured; at 8–32 per diameter
        // no particle is that alone). Its density is read on the step's starting
        // geometry (the rebuild follows).
        let alone = |i: usize| left_alone(cloud.mass[i] / cloud.geometry.volume[i], h, &physics);
        let leaves: Vec<Option<usize>> = (0..cloud.x.len())
            .map(|i| {
                let [r, z] = cloud.x[i];
                if cloud.kind[i] != Kind::Fluid {
                    None
                } else if r > out_r {
                    Some(1)
                } else if z <= floor {
                    Some(2)
                } else if z >= ceiling {
                    Some(3)
                } else if r > spec.plate_radius && alone(i) {
                    Some(1)
                } else {
                    None
                }
            })
            .collect();
        if leaves.iter().any(Option::is_some) {
            for (i, slot) in leaves.iter().enumerate() {
                if let Some(slot) = slot {
                    flow_in[*slot] += -TAU * cloud.momentum[i][1];
                }
            }
            let keep: Vec<bool> = leaves.iter().map(Option::is_none).collect();
            cloud.retain(&keep);
            changed = true;
        }
        // The step's end geometry (one, after the inlet and the outlet) and k–ε's advance
        // on it, for the particles that stay.
        if changed || stale {
            cloud.rebuild().map_err(err)?;
        }
        cloud.advance_turbulence(dt, &physics).map_err(err)?;
        // Averages over the current window: the plate's pressure at its centre, and the
        // mean of the fluid particles within a spacing of it (r < Δx, 0 ≤ z < 1.5 Δx).
        // The plate's force: its particles' out to the plate radius. Past it the wall
        // only carries the film to the outlet, where the water's edge (its neighbours
        // removed) presses on it: 4.3 % of ρQC0 on it at 16 per diameter, and the film's
        // bottom leaves there rising at ~0.5 m/s (the momentum balance, [`MomentumBudget`]).
        let on_plate: f64 = (0..cloud.x.len())
            .filter(|&i| cloud.kind[i] == Kind::Wall && cloud.x[i][0] <= spec.plate_radius)
            .map(|i| -TAU * cloud.wall_load[i][1])
            .sum();
        window_force += on_plate;
        window_beyond += -TAU * cloud.wall_force[1] - on_plate;
        weight += (0..cloud.x.len())
            .filter(|&i| cloud.kind[i] == Kind::Fluid)
            .map(|i| -TAU * cloud.mass[i] * physics.gravity[1])
            .sum::<f64>();
        let (mut centre_p, mut centre_n) = (0.0, 0u32);
        for i in 0..cloud.x.len() {
            let [r, z] = cloud.x[i];
            if cloud.kind[i] == Kind::Fluid && r < dx && (0.0..1.5 * dx).contains(&z) {
                let rho = cloud.mass[i] / cloud.geometry.volume[i];
                centre_p += physics.eos.pressure(rho).max(physics.pressure_floor);
                centre_n += 1;
            }
        }
        if centre_n > 0 {
            window_p += centre_p / centre_n as f64;
            window_p_n += 1;
        }
        window_plate_p += cloud.plate_pressure().first().map_or(0.0, |c| c.1);
        window_n += 1;
        if steady_at.is_some() {
            let mut volume = vec![[0.0; 2]; bins.len()];
            for (i, x) in cloud.x.iter().enumerate() {
                let b = ((x[0] - spec.radius) / dx).floor();
                if cloud.kind[i] == Kind::Fluid && b >= 0.0 && (b as usize) < bins.len() {
                    volume[b as usize][0] += cloud.mass[i] / rho0;
                    volume[b as usize][1] += cloud.geometry.volume[i];
                }
            }
            for ((f, v), r0) in film.iter_mut().zip(&volume).zip(&bins) {
                let area = 0.5 * ((r0 + dx).powi(2) - r0 * r0);
                f[0] += v[0] / area;
                f[1] += v[1] / area;
            }
            film_n += 1;
            let f = cloud.fields(&physics).map_err(err)?;
            averager.add(&cloud, &f);
        }
        if cloud.time >= window_end {
            let mean = window_force / window_n as f64;
            let span = cloud.time - window_start;
            let held = toward(&cloud);
            let budget = {
                let [inlet_n, outlet_n, below_plate_n, thrown_clear_n] = flow_in.map(|f| f / span);
                let weight_n = weight / window_n as f64;
                let change_n = (held - held_at_start) / span;
                let beyond_plate_n = window_beyond / window_n as f64;
                MomentumBudget {
                    inlet_n,
                    outlet_n,
                    below_plate_n,
                    thrown_clear_n,
                    weight_n,
                    change_n,
                    plate_n: mean,
                    beyond_plate_n,
                    residual_n: inlet_n + weight_n
                        - outlet_n
                        - below_plate_n
                        - thrown_clear_n
                        - change_n
                        - mean
                        - beyond_plate_n,
                }
            };
            if let Some(at) = steady_at {
                let field = averager.field();
                return Ok(JetReport {
                    plate_force_n: mean,
                    momentum_flux_n: momentum_flux,
                    resolved_radius_m: resolved_radius,
                    stagnation_pressure_pa: window_plate_p / window_n as f64,
                    centre_fluid_pressure_pa: if window_p_n > 0 {
                        window_p / window_p_n as f64
                    } else {
                        f64::NAN
                    },
                    film_thickness_m: bins
                        .iter()
                        .zip(&film)
                        .map(|(r, f)| [r + 0.5 * dx, f[0] / film_n.max(1) as f64])
                        .collect(),
                    film_volume_thickness_m: bins
                        .iter()
                        .zip(&film)
                        .map(|(r, f)| [r + 0.5 * dx, f[1] / film_n.max(1) as f64])
                        .collect(),
                    steady_at_s: at,
                    simulated_s: cloud.time,
                    fluid_wall_time_s: started.elapsed().as_secs_f64(),
                    steps,
                    particle_steps,
                    particles_max,
                    budget,
                    stagnation_gradient_per_s: field
                        .radial_gradient(1, 0.5 * spec.radius)
                        .unwrap_or(f64::NAN),
                    field,
                });
            }
            let (change, steady) = test.close(mean, cloud.time);
            progress(
                &Window {
                    time_s: cloud.time,
                    particles: cloud.x.len(),
                    plate_force_n: mean,
                    change,
                    wall_s: started.elapsed().as_secs_f64(),
                    steps,
                    step_range_s: window_dt,
                    shortest_by,
                },
                &cloud,
            );
            if steady {
                steady_at = Some(cloud.time);
            }
            window_force = 0.0;
            window_beyond = 0.0;
            window_p = 0.0;
            window_plate_p = 0.0;
            window_p_n = 0;
            window_n = 0;
            window_end = cloud.time + window;
            flow_in = [0.0; 4];
            weight = 0.0;
            held_at_start = held;
            window_start = cloud.time;
            window_dt = [f64::INFINITY, 0.0];
            shortest_by = None;
        }
        if cloud.time > max_time && steady_at.is_none() {
            return Err(JetError::NotSteady {
                simulated: cloud.time,
                change: 100.0 * test.last_change,
                tolerance: 100.0 * tolerance,
            });
        }
    }
}

/// Whether a particle of density `rho` (kg/m³) and kernel radius `h` (m) is so nearly
/// alone that its viscous step ρh²/(2μ) is shorter than water's acoustic step h/a0.
pub(crate) fn left_alone(rho: f64, h: f64, physics: &Physics) -> bool {
    physics.viscosity > 0.0 && rho * h * physics.eos.a0 < 2.0 * physics.viscosity
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Ring masses of a falling column's middle row at the reference density, with its
/// columns at `columns` and rows one spacing `dx` apart.
fn ring_masses(columns: &[f64], dx: f64, h: f64, rho0: f64) -> Result<Vec<f64>, JetError> {
    let rows = 2 * (h / dx).ceil() as usize + 3;
    let x: Vec<[f64; 2]> = (0..rows)
        .flat_map(|l| columns.iter().map(move |&r| [r, l as f64 * dx]))
        .collect();
    let n = x.len();
    let cloud = Cloud::at_rest(
        x,
        vec![h; n],
        vec![Kind::Fluid; n],
        &vec![rho0; n],
        Kernel::Disc,
    )
    .map_err(|source| JetError::Step { t: 0.0, source })?;
    let middle = (rows / 2) * columns.len();
    Ok(cloud.mass[middle..middle + columns.len()].to_vec())
}

/// The inlet columns' radii ([`InletWidth`]).
fn inlet_columns(spec: &JetSpec, dx: f64, h: f64) -> Result<Vec<f64>, JetError> {
    let at = |n: usize, s: f64| (0..n).map(|k| (k as f64 + 0.5) * s).collect::<Vec<_>>();
    if spec.inlet_width == InletWidth::Particles {
        return Ok(at(spec.per_diameter / 2, dx));
    }
    // The outer column a kernel radius inside r0, the spacing then mended (Newton on the
    // resolved radius, whose slope in the spacing is the outer column's index + ½) for
    // the scalloped edge of the discs' union.
    let rho0 = spec.physics().eos.rho0;
    let n = (((spec.radius - h) / dx + 0.5).round() as usize).max(1);
    let mut s = (spec.radius - h).max(0.5 * dx) / (n as f64 - 0.5);
    let mut converged = false;
    for _ in 0..12 {
        let m = ring_masses(&at(n, s), dx, h, rho0)?;
        let resolved = (TAU * m.iter().sum::<f64>() / (dx * rho0 * std::f64::consts::PI)).sqrt();
        let miss = spec.radius - resolved;
        if (miss / spec.radius).abs() < 1e-5 {
            converged = true;
            break;
        }
        s += miss / (n as f64 - 0.5);
    }
    if !converged {
        return Err(JetError::Spec(format!(
            "{} particles per diameter: no inlet spacing gives the jet its radius {} m",
            spec.per_diameter, spec.radius
        )));
    }
    // One column: its disc and its mirror image through the axis must overlap.
    let fits = if n == 1 {
        0.5 * s < h
    } else {
        (0.7 * dx..=1.5 * dx).contains(&s)
    };
    if !fits {
        return Err(JetError::Spec(format!(
            "{} particles per diameter: the inlet's columns would be {:.2} spacings apart to \
             give the jet its radius (the range is 0.7–1.5); use another resolution",
            spec.per_diameter,
            s / dx
        )));
    }
    Ok(at(n, s))
}

/// The `cols` inlet columns' turbulence (k, ε; m²/s², m²/s³): the developed pipe's per
/// column (`developed`, [`developed_inlet`]) or fully developed pipe flow's
/// ([`KEpsilon::pipe_inlet`]) with k–ε, zeros when laminar.
pub(crate) fn inlet_turbulence(
    spec: &JetSpec,
    developed: Option<&[(f64, f64, f64)]>,
    cols: usize,
    rho0: f64,
) -> Vec<[f64; 2]> {
    match (&spec.turbulence, developed) {
        (Some(_), Some(d)) => d.iter().map(|c| [c.1, c.2]).collect(),
        (Some(m), None) => {
            vec![m.pipe_inlet(spec.speed, 2.0 * spec.radius, spec.viscosity / rho0); cols]
        }
        (None, _) => vec![[0.0; 2]; cols],
    }
}

/// The inlet columns' speeds ([`InletProfile`]): bulk (mass-weighted) mean C0, so the
/// mass flux is a uniform jet's at C0.
pub(crate) fn inlet_speeds(
    spec: &JetSpec,
    columns: &[f64],
    mass: &[f64],
    developed: Option<&[(f64, f64, f64)]>,
) -> Vec<f64> {
    let power = |n: f64| -> Vec<f64> {
        columns
            .iter()
            .map(|r| (1.0 - r / spec.radius).max(0.0).powf(1.0 / n))
            .collect()
    };
    let shape: Vec<f64> = match spec.inlet_profile {
        InletProfile::Uniform => return vec![spec.speed; columns.len()],
        InletProfile::Pipe { exponent } => power(exponent),
        // (Computed by `run` before the speeds; the power law only if it was not.)
        InletProfile::Developed => {
            developed.map_or_else(|| power(7.0), |d| d.iter().map(|c| c.0).collect())
        }
    };
    let scale = spec.speed * mass.iter().sum::<f64>() / dot(mass, &shape);
    shape.iter().map(|f| scale * f).collect()
}

/// The developed pipe flow at the inlet's columns (radii `columns`, m): per column its
/// speed (m/s, rescaled to the bulk C0 by [`inlet_speeds`]), k (m²/s²) and ε (m²/s³),
/// linear in r between the periodic pipe's rows (the axis row's value inside it, the
/// wall row's outside it).
pub(crate) fn developed_inlet(
    spec: &JetSpec,
    columns: &[f64],
) -> Result<Vec<(f64, f64, f64)>, JetError> {
    if spec.turbulence.is_none() {
        // Laminar: Hagen–Poiseuille's parabola (the periodic pipe would take R²/ν, some
        // 10⁴ R/U at the nozzle's Re, to develop it).
        return Ok(columns
            .iter()
            .map(|&r| ((1.0 - (r / spec.radius).powi(2)).max(0.0), 0.0, 0.0))
            .collect());
    }
    let rho0 = spec.physics().eos.rho0;
    let pipe = super::pipe::PipeSpec {
        radius: spec.radius,
        bulk_speed: spec.speed,
        nu: spec.viscosity / rho0,
        per_radius: (spec.per_diameter / 2).max(4),
        turbulence: spec.turbulence,
        ..super::pipe::PipeSpec::default()
    };
    let r = super::pipe::run(&pipe, |_, _, _| {})?;
    if r.steady_at.is_none() {
        return Err(JetError::Spec(format!(
            "developed inlet: the periodic pipe was not steady by {} R/U (its wall shear \
             still changed by more than {} between windows)",
            pipe.end, pipe.tolerance
        )));
    }
    // Rows from the axis out: (r, u, k, ε).
    let rows: Vec<(f64, f64, f64, f64)> = r
        .rows
        .iter()
        .rev()
        .map(|s| (spec.radius - s.y, s.u, s.k, s.epsilon))
        .collect();
    Ok(columns
        .iter()
        .map(|&c| {
            let at = rows.partition_point(|row| row.0 <= c);
            let (a, b) = match at {
                0 => (rows[0], rows[0]),
                k if k == rows.len() => (rows[k - 1], rows[k - 1]),
                k => (rows[k - 1], rows[k]),
            };
            let t = if b.0 > a.0 {
                (c - a.0) / (b.0 - a.0)
            } else {
                0.0
            };
            let mix = |p: f64, q: f64| p + t * (q - p);
            (mix(a.1, b.1), mix(a.2, b.2), mix(a.3, b.3))
        })
        .collect())
}

#[cfg(test)]
mod tests;
