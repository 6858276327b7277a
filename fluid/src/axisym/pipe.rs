//! Fully developed turbulent pipe flow: the k–ε model with the standard wall function
//! ([`super::turbulence`]) on a cell of the pipe periodic along its axis ([`Periodic`]),
//! against the log law and the smooth pipe's friction factor (Blasius, Colebrook).
//!
//! The pipe (radius R, mirror walls of two layers at r = R + ½Δ and R + 3⁄2Δ, the wall's
//! surface at R) is `length` spacings long and periodic along z; the water is driven at
//! a constant bulk speed U_b (the constant-flow-rate drive of channel simulations): after
//! every step each fluid particle gains the same axial velocity, the one that restores
//! U_b = Σ m u_z / Σ m. The drive's acceleration G is the mean pressure gradient over ρ,
//! so at steady state the wall's shear is τ_w = ρ G R/2 — and, measured directly, the
//! fluid's axial force on the wall particles over the wall's area. The friction factor is
//! f = 8 τ_w/(ρ U_b²) at Re = U_b 2R/ν; u⁺ = u/u_τ against y⁺ = y u_τ/ν, u_τ = √(τ_w/ρ).
//!
//! Set-up, from the jet's defaults (nothing fitted): disc kernels 1.2 spacings wide,
//! AUSM+-up with the velocity diffusion on the reconstructed jump, the water's viscosity,
//! the standard k–ε constants, no particle-velocity correction (a parallel flow does not
//! crowd its particles), a sound speed of 10 × the start's centreline speed, CFL 0.25.
//! The water starts on the 1/7 power law (physics.md §7.5) with the uniform k and ε of
//! code_saturne's hydraulic-diameter estimate ([`KEpsilon::pipe_inlet`]); the steady
//! state does not depend on it (a start from a uniform speed is a sensitivity row).
//!
//! Steady: the wall shear's mean over a window of `window` R/U_b changed by less than
//! `tolerance` from the previous window's, twice running; the report's figures are the
//! last window's means.
//!
//! The particles move with the water's axial velocity only ([`Motion::Along`]: moving with
//! the shear, the rows drift off their radii and collapse onto the wall by ~55 R/U), the
//! interfaces at the exact rate of the volumes, the viscous force two-point
//! ([`Viscous::Laplacian`]), the velocity diffusion on the consistent reconstruction
//! ([`VelocityJump::Consistent`]: on the jet's, it straightens the near-wall profile),
//! AUSM+-up scaled at the reference Mach number 1/`sound_over_speed` as the jet's.
//! Measured (README): laminar at Re = 400, f = 0.940 / 0.982 / 0.996 × 64/Re at 4 / 8 / 16
//! per radius; k–ε at Re = 3.0 × 10⁴, f +1.8 % / −1.1 % of Blasius at 8 / 16, u⁺ within
//! 4.9 % / 5.3 % of the log law for y⁺ 30–300.

use std::time::Instant;

use super::geometry::{Frame, Periodic};
use super::solver::{
    Cloud, InterfaceVelocity, Kernel, Kind, Motion, Physics, StepError, VelocityJump, Viscous,
    WallFlux,
};
use super::turbulence::KEpsilon;
use crate::developed::{Steady, check_shared};
use crate::tait::Tait;

/// What the pipe cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipeError {
    /// A specification value is out of range.
    #[error("pipe: {0}")]
    Spec(String),
    /// The solver stopped.
    #[error("pipe at t = {t:.4e} s: {source}")]
    Step {
        /// Simulated time, s.
        t: f64,
        /// Why.
        source: StepError,
    },
}

/// How the water starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PipeStart {
    /// The 1/7 power law u = U_max (1 − r/R)^{1/7}, U_max = U_b/0.817.
    #[default]
    PowerLaw,
    /// A uniform speed U_b (plug flow).
    Uniform,
}

/// The pipe to run.
#[derive(Debug, Clone, PartialEq)]
pub struct PipeSpec {
    /// The pipe's radius R, m (default 1.5 mm: the jet's nozzle).
    pub radius: f64,
    /// The bulk speed U_b the drive holds, m/s (default 10: the jet's, Re = 3.0 × 10⁴).
    pub bulk_speed: f64,
    /// Kinematic viscosity ν, m²/s (water: 1.0e-6).
    pub nu: f64,
    /// Particles across the radius.
    pub per_radius: usize,
    /// The periodic cell's length in spacings (at least 5: two kernel diameters).
    pub length: usize,
    /// Kernel radius over the spacing.
    pub kernel_ratio: f64,
    /// Sound speed over the start's centreline speed.
    pub sound_over_speed: f64,
    /// CFL number.
    pub cfl: f64,
    /// AUSM+-up's velocity diffusion K_u ([`Physics::velocity_diffusion`]).
    pub velocity_diffusion: f64,
    /// The viscous force's discretisation ([`Viscous`]).
    pub viscous: Viscous,
    /// What the velocity diffusion acts on ([`VelocityJump`]).
    pub velocity_jump: VelocityJump,
    /// The turbulence model (none: laminar, against Hagen–Poiseuille's f = 64/Re).
    pub turbulence: Option<KEpsilon>,
    /// How the water starts.
    pub start: PipeStart,
    /// The interfaces' velocity between the moving particles.
    pub interface_velocity: InterfaceVelocity,
    /// How the particles move (default: with the water's axial velocity, so that the rows
    /// keep their radii; [`Motion`]).
    pub motion: Motion,
    /// Whether the wall's normal is its line's, (1, 0) ([`Cloud::wall_plane`]), or Σ Γ_ij
    /// over each particle's wall neighbours (false, default).
    pub plane_wall: bool,
    /// The reconstructed jump limited by the raw one ([`Physics::limit_jump`]; default
    /// off).
    pub limit_jump: bool,
    /// The averaging window, in R/U_b.
    pub window: f64,
    /// The steady test: the relative change of the window's mean wall shear.
    pub tolerance: f64,
    /// The longest run, in R/U_b (not steady by then: the report says so).
    pub end: f64,
}

impl Default for PipeSpec {
    fn default() -> Self {
        Self {
            radius: 1.5e-3,
            bulk_speed: 10.0,
            nu: 1.0e-6,
            per_radius: 8,
            length: 8,
            kernel_ratio: 1.2,
            sound_over_speed: 10.0,
            cfl: 0.25,
            velocity_diffusion: crate::ausm_plus::K_U,
            viscous: Viscous::Laplacian,
            velocity_jump: VelocityJump::Consistent,
            turbulence: Some(KEpsilon::default()),
            start: PipeStart::default(),
            interface_velocity: InterfaceVelocity::Exact,
            motion: Motion::Along(1),
            plane_wall: false,
            limit_jump: false,
            window: 20.0,
            tolerance: 5e-3,
            end: 2000.0,
        }
    }
}

/// One radial row of particles in the last window (means over the window's samples and
/// the row's particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowSample {
    /// Distance to the wall's surface, m.
    pub y: f64,
    /// Axial speed, m/s.
    pub u: f64,
    /// Turbulent kinetic energy, m²/s².
    pub k: f64,
    /// Its dissipation, m²/s³.
    pub epsilon: f64,
    /// y u_τ/ν.
    pub y_plus: f64,
    /// u/u_τ.
    pub u_plus: f64,
    /// The log law's (1/κ) ln(E y⁺) there.
    pub log_law: f64,
}

/// What the pipe gave.
#[derive(Debug, Clone, PartialEq)]
pub struct PipeReport {
    /// Re = U_b 2R/ν.
    pub reynolds: f64,
    /// The wall shear from the fluid's force on the wall particles, Pa (last window's mean).
    pub wall_shear: f64,
    /// The wall shear from the drive's momentum, ρ G R/2, Pa (last window's mean).
    pub drive_shear: f64,
    /// u_τ = √(τ_w/ρ₀) from the wall force, m/s.
    pub friction_velocity: f64,
    /// Re_τ = u_τ R/ν.
    pub reynolds_tau: f64,
    /// Darcy's f = 8 τ_w/(ρ₀ U_b²) from the wall force.
    pub friction_factor: f64,
    /// Blasius's 0.316 Re^−¼.
    pub blasius: f64,
    /// Colebrook's smooth pipe: 1/√f = −2 log₁₀(2.51/(Re √f)).
    pub colebrook: f64,
    /// The radial rows, wall first.
    pub rows: Vec<RowSample>,
    /// When the flow was judged steady, in R/U_b (none: not by `end`).
    pub steady_at: Option<f64>,
    /// The windows: (end time in R/U_b, mean wall shear from the wall force in Pa, from
    /// the drive in Pa).
    pub windows: Vec<(f64, f64, f64)>,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// All particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Wall time, s.
    pub wall_time_s: f64,
}

/// Colebrook's smooth-pipe friction factor at Reynolds number `re` (fixed point, from
/// Blasius's).
pub fn colebrook(re: f64) -> f64 {
    let mut f = 0.316 * re.powf(-0.25);
    for _ in 0..50 {
        let s = -2.0 * (2.51 / (re * f.sqrt())).log10();
        f = 1.0 / (s * s);
    }
    f
}

impl PipeSpec {
    fn check(&self) -> Result<(), PipeError> {
        let bad = |what: String| Err(PipeError::Spec(what));
        let positive = [
            ("radius", self.radius),
            ("bulk speed", self.bulk_speed),
            ("viscosity", self.nu),
            ("sound over speed", self.sound_over_speed),
            ("window", self.window),
            ("end", self.end),
        ];
        check_shared(
            &positive,
            self.kernel_ratio,
            self.velocity_diffusion,
            self.cfl,
            self.tolerance,
        )
        .map_err(PipeError::Spec)?;
        if self.per_radius < 4 {
            return bad(format!(
                "{} particles across the radius: at least 4",
                self.per_radius
            ));
        }
        if (self.length as f64) < 4.0 * self.kernel_ratio + 0.5 {
            return bad(format!(
                "cell {} spacings long: at least two kernel diameters ({:.1})",
                self.length,
                4.0 * self.kernel_ratio
            ));
        }
        Ok(())
    }

    /// The start's centreline speed, m/s.
    fn centreline(&self) -> f64 {
        match self.start {
            PipeStart::PowerLaw => self.bulk_speed / (2.0 * 49.0 / (8.0 * 15.0)),
            PipeStart::Uniform => self.bulk_speed,
        }
    }

    /// The fluid's physics: water (ρ₀ 998.2 kg/m³) at ν, sound at `sound_over_speed` ×
    /// the centreline speed, AUSM+-up's reference Mach number its inverse (the jet's low-Mach
    /// scaling), no gravity (the drive moves the water).
    pub fn physics(&self) -> Physics {
        let eos = Tait::water(self.sound_over_speed * self.centreline());
        Physics {
            eos,
            viscosity: self.nu * eos.rho0,
            gravity: [0.0; 2],
            mach_ref: 1.0 / self.sound_over_speed,
            velocity_diffusion: self.velocity_diffusion,
            viscous: self.viscous,
            velocity_jump: self.velocity_jump,
            limit_jump: self.limit_jump,
            ..Physics::default()
        }
    }
}

/// Runs the pipe to its steady state (or `spec.end`); `progress` sees every closed
/// window (its end in R/U_b, the wall shear from the wall force, from the drive).
pub fn run(
    spec: &PipeSpec,
    mut progress: impl FnMut(f64, f64, f64),
) -> Result<PipeReport, PipeError> {
    spec.check()?;
    let started = Instant::now();
    let (radius, nr, nz) = (spec.radius, spec.per_radius, spec.length);
    let dx = radius / nr as f64;
    let h = spec.kernel_ratio * dx;
    let physics = spec.physics();
    let rho0 = physics.eos.rho0;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz {
        let z = (l as f64 + 0.5) * dx;
        for k in 0..nr + 2 {
            x.push([(k as f64 + 0.5) * dx, z]);
            kind.push(if k < nr { Kind::Fluid } else { Kind::Wall });
        }
    }
    let n = x.len();
    let err0 = |source| PipeError::Step { t: 0.0, source };
    let mut cloud = Cloud::at_rest_in(
        Frame::Axisymmetric,
        x,
        vec![h; n],
        kind,
        &vec![rho0; n],
        Kernel::Disc,
    )
    .and_then(|c| {
        c.with_period(Periodic {
            axis: 1,
            start: 0.0,
            length: nz as f64 * dx,
        })
    })
    .map_err(err0)?;
    cloud.wall_flux = WallFlux::Mirror;
    cloud.wall_spacing = dx;
    cloud.wall_plane = spec.plane_wall.then_some([1.0, 0.0]);
    cloud.interface_velocity = spec.interface_velocity;
    cloud.motion = spec.motion;
    cloud.turbulence = spec.turbulence;
    let [k0, e0] = spec.turbulence.map_or([0.0; 2], |m| {
        m.pipe_inlet(spec.bulk_speed, 2.0 * radius, spec.nu)
    });
    let fluid: Vec<usize> = (0..n).filter(|&i| cloud.kind[i] == Kind::Fluid).collect();
    let u_max = spec.centreline();
    for &i in &fluid {
        let u = match spec.start {
            PipeStart::PowerLaw => u_max * (1.0 - cloud.x[i][0] / radius).powf(1.0 / 7.0),
            PipeStart::Uniform => u_max,
        };
        cloud.momentum[i] = [0.0, cloud.mass[i] * u];
        cloud.k[i] = k0;
        cloud.epsilon[i] = e0;
    }
    let total: f64 = fluid.iter().map(|&i| cloud.mass[i]).sum();
    let drive = |c: &mut Cloud| -> f64 {
        let held: f64 = fluid.iter().map(|&i| c.momentum[i][1]).sum();
        let du = spec.bulk_speed - held / total;
        for &i in &fluid {
            c.momentum[i][1] += c.mass[i] * du;
        }
        du
    };
    drive(&mut cloud);
    let unit = radius / spec.bulk_speed;
    let wall_area = radius * nz as f64 * dx; // per radian
    let (mut steps, mut windows) = (0u64, Vec::new());
    let (mut window_end, mut steady, mut steady_at) =
        (spec.window * unit, Steady::new(spec.tolerance), None);
    let (mut sum_wall, mut sum_drive, mut sum_t) = (0.0, 0.0, 0.0);
    let mut rows = vec![[0.0f64; 5]; nr]; // Σ dt (y, u, k, ε, 1) per row in the window
    loop {
        let t = cloud.time;
        let err = |source| PipeError::Step { t, source };
        let dt = cloud.stable_step(&physics, spec.cfl).map_err(err)?;
        cloud.step(dt, &physics).map_err(err)?;
        let du = drive(&mut cloud);
        steps += 1;
        sum_wall += dt * cloud.wall_force[1] / wall_area;
        sum_drive += rho0 * du * radius / 2.0;
        sum_t += dt;
        for &i in &fluid {
            let r = cloud.x[i][0];
            let row = ((r / dx) as usize).min(nr - 1);
            let u = cloud.momentum[i][1] / cloud.mass[i];
            let s = &mut rows[row];
            s[0] += dt * (radius - r);
            s[1] += dt * u;
            s[2] += dt * cloud.k[i];
            s[3] += dt * cloud.epsilon[i];
            s[4] += dt;
        }
        if cloud.time < window_end {
            continue;
        }
        let (wall, by_drive) = (sum_wall / sum_t, sum_drive / sum_t);
        windows.push((cloud.time / unit, wall, by_drive));
        progress(cloud.time / unit, wall, by_drive);
        let calm = steady.close(wall);
        let done = calm || cloud.time / unit >= spec.end;
        if calm {
            steady_at = Some(cloud.time / unit);
        }
        if done {
            let u_tau = (wall / rho0).sqrt();
            let m = spec.turbulence.unwrap_or_default();
            let rows = rows
                .iter()
                .filter(|s| s[4] > 0.0)
                .map(|s| {
                    let (y, u) = (s[0] / s[4], s[1] / s[4]);
                    let y_plus = y * u_tau / spec.nu;
                    RowSample {
                        y,
                        u,
                        k: s[2] / s[4],
                        epsilon: s[3] / s[4],
                        y_plus,
                        u_plus: u / u_tau,
                        log_law: (m.e * y_plus).ln() / m.kappa,
                    }
                })
                .rev()
                .collect();
            let reynolds = 2.0 * radius * spec.bulk_speed / spec.nu;
            return Ok(PipeReport {
                reynolds,
                wall_shear: wall,
                drive_shear: by_drive,
                friction_velocity: u_tau,
                reynolds_tau: u_tau * radius / spec.nu,
                friction_factor: 8.0 * wall / (rho0 * spec.bulk_speed * spec.bulk_speed),
                blasius: 0.316 * reynolds.powf(-0.25),
                colebrook: colebrook(reynolds),
                rows,
                steady_at,
                windows,
                fluid_particles: fluid.len(),
                particles: n,
                steps,
                wall_time_s: started.elapsed().as_secs_f64(),
            });
        }
        window_end += spec.window * unit;
        (sum_wall, sum_drive, sum_t) = (0.0, 0.0, 0.0);
        rows.iter_mut().for_each(|s| *s = [0.0; 5]);
    }
}

#[cfg(test)]
mod tests;
