//! Fully developed channel flow in 3-D: the k–ε model with the standard wall function
//! ([`super::turbulence`]) on a cell of the channel periodic along x and y
//! ([`Cloud::period`]), against plane Poiseuille flow (laminar), the log law and the
//! channel's friction (Dean's correlation) — the 3-D solver's check of what the
//! axisymmetric pipe ([`crate::axisym::pipe`]) checks.
//!
//! Half the channel is computed: the water between the symmetry plane z = 0 (the
//! channel's centre plane) and the wall's surface at z = H, the rows of particles at
//! z = (l + ½)Δ, Δ = H/`per_height`, two layers of mirror-wall particles at H + ½Δ and
//! H + 3⁄2Δ, the cell `width` spacings along x and y. The water is driven at a constant
//! bulk speed U_b as the pipe's: after every step each fluid particle gains the same x
//! velocity, the one that restores U_b = Σ m u_x / Σ m. The drive's acceleration G is
//! the mean pressure gradient over ρ, so at steady state the wall's shear is τ_w = ρ G H
//! — and, measured directly, the fluid's x force on the wall particles over the cell's
//! area. With the hydraulic diameter D_h = 4H, Darcy's f = 8 τ_w/(ρ U_b²) at
//! Re = U_b D_h/ν: laminar f = 96/Re exactly (u = (3/2) U_b (1 − z²/H²)); turbulent
//! against Dean's C_f = 0.073 Re_m^−¼ (f = 4 C_f, Re_m = 2 H U_b/ν, the full height's;
//! Dean 1978, Re_m 6 × 10³ – 6 × 10⁵) and, for scale, Blasius's 0.316 Re^−¼ on D_h, which
//! reads 9 % under Dean's. u⁺ = u/u_τ against y⁺ = y u_τ/ν, u_τ = √(τ_w/ρ), y = H − z.
//!
//! Set-up, from the pipe's (nothing fitted): kernels of the volume of spheres 1.2
//! spacings wide (cubes by default, the 3-D jet's), AUSM+-up with the velocity diffusion
//! on the consistent reconstruction (the pipe's: [`VelocityJump::Consistent`]), the
//! two-point viscous operator ([`Viscous::Laplacian`]), the water's viscosity, the
//! standard k–ε constants, sound at 10 × the start's centreline speed and the low-Mach
//! scaling at its inverse, CFL 0.25, the particles moving with the water's x velocity
//! only ([`Motion::Along`]) with the particle-velocity correction along x at 0.1 U_b, and
//! the interfaces at the volumes' exact rate ([`InterfaceVelocity::Exact`]): without
//! either the k–ε channel's rows bunched along x and its row by the wall lost its mass
//! (README). The water starts on the 1/7 power law (turbulent) or the
//! parabola (laminar) with the uniform k and ε of the hydraulic diameter's estimate
//! ([`KEpsilon::pipe_inlet`]).
//!
//! Steady: the wall shear's mean over a window of `window` H/U_b changed by less than
//! `tolerance` from the previous window's, twice running; the report's figures are the
//! last window's means.

use std::time::Instant;

use super::solver::{
    Cloud, InterfaceVelocity, Kernel, Kind, Motion, Physics, StepError, VelocityJump, Viscous,
};
use super::turbulence::KEpsilon;
use crate::axisym::solver::WallFlux;
use crate::developed::{Steady, check_shared};
use crate::tait::Tait;

/// What the channel cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ChannelError {
    /// A specification value is out of range.
    #[error("channel: {0}")]
    Spec(String),
    /// The solver stopped.
    #[error("channel at t = {t:.4e} s: {source}")]
    Step {
        /// Simulated time, s.
        t: f64,
        /// Why.
        source: StepError,
    },
}

/// The channel to run.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSpec {
    /// The half height H (centre plane to wall), m (default 0.75 mm: the hydraulic
    /// diameter 4H of the jet's 3 mm nozzle).
    pub half_height: f64,
    /// The bulk speed U_b the drive holds, m/s (default 10: the jet's; Re = 3.0 × 10⁴ on
    /// D_h, as the pipe's).
    pub bulk_speed: f64,
    /// Kinematic viscosity ν, m²/s (water: 1.0e-6).
    pub nu: f64,
    /// Rows of particles across the half height.
    pub per_height: usize,
    /// The periodic cell's size along x and y, in spacings.
    pub width: usize,
    /// The kernels.
    pub kernel: Kernel,
    /// Kernel size over the spacing, as a sphere's radius (a cube has that sphere's volume).
    pub kernel_ratio: f64,
    /// Sound speed over the start's centreline speed.
    pub sound_over_speed: f64,
    /// CFL number.
    pub cfl: f64,
    /// AUSM+-up's velocity diffusion K_u ([`Physics::velocity_diffusion`]).
    pub velocity_diffusion: f64,
    /// The viscous force's discretisation ([`Viscous`]).
    pub viscous: Viscous,
    /// What the velocity diffusion acts on ([`VelocityJump`]; default the consistent
    /// reconstruction, as the pipe's: on the reconstructed jump the k–ε channel's wall
    /// shear read 21 % under Dean's, README).
    pub velocity_jump: VelocityJump,
    /// The turbulence model (none: laminar, against plane Poiseuille's f = 96/Re).
    pub turbulence: Option<KEpsilon>,
    /// How the particles move (default: with the water's x velocity, so that the rows
    /// keep their heights; [`Motion`]).
    pub motion: Motion,
    /// The interfaces' velocity between the moving particles (default: the volumes' exact
    /// rate, as the pipe's).
    pub interface_velocity: InterfaceVelocity,
    /// The particle-velocity correction's speed over U_b ([`Cloud::shift`]; along x only
    /// when the particles move along x; default 0.1, the jet's: without it the k–ε
    /// channel's rows bunched along x until the row by the wall lost its mass at
    /// 96 H/U_b, README).
    pub shift_over_speed: f64,
    /// Whether the wall's normal is its plane's, (0, 0, 1) (default; [`Cloud::wall_plane`]),
    /// or Σ Γ_ij over each particle's wall neighbours (false), which tilts as the rows
    /// slide past the wall's lattice and drags them (README).
    pub plane_wall: bool,
    /// The reconstructed jump limited by the raw one ([`Physics::limit_jump`]; default
    /// on: without it the velocity diffusion carried momentum up the log law's gradient
    /// and the profile stood 6–9 % above the log law from y⁺ 120 out, README).
    pub limit_jump: bool,
    /// The averaging window, in H/U_b.
    pub window: f64,
    /// The steady test: the relative change of the window's mean wall shear.
    pub tolerance: f64,
    /// The longest run, in H/U_b (not steady by then: the report says so).
    pub end: f64,
}

impl Default for ChannelSpec {
    fn default() -> Self {
        Self {
            half_height: 0.75e-3,
            bulk_speed: 10.0,
            nu: 1.0e-6,
            per_height: 8,
            width: 4,
            kernel: Kernel::Cube,
            kernel_ratio: 1.2,
            sound_over_speed: 10.0,
            cfl: 0.25,
            velocity_diffusion: crate::ausm_plus::K_U,
            viscous: Viscous::Laplacian,
            velocity_jump: VelocityJump::Consistent,
            turbulence: Some(KEpsilon::default()),
            motion: Motion::Along(0),
            interface_velocity: InterfaceVelocity::Exact,
            shift_over_speed: 0.1,
            plane_wall: true,
            limit_jump: true,
            window: 40.0,
            tolerance: 5e-3,
            end: 4000.0,
        }
    }
}

/// One row of particles at one height in the last window (means over the window's
/// samples and the row's particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowSample {
    /// Distance to the wall's surface, m.
    pub y: f64,
    /// Speed along x, m/s.
    pub u: f64,
    /// Turbulent kinetic energy, m²/s².
    pub k: f64,
    /// Its dissipation, m²/s³.
    pub epsilon: f64,
    /// Density over ρ0.
    pub density_ratio: f64,
    /// y u_τ/ν.
    pub y_plus: f64,
    /// u/u_τ.
    pub u_plus: f64,
    /// The log law's (1/κ) ln(E y⁺) there.
    pub log_law: f64,
    /// Plane Poiseuille's (3/2) U_b (1 − z²/H²) there, m/s.
    pub poiseuille: f64,
}

/// What the channel gave.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelReport {
    /// Re = U_b 4H/ν (the hydraulic diameter's).
    pub reynolds: f64,
    /// The wall shear from the fluid's force on the wall particles, Pa (last window's mean).
    pub wall_shear: f64,
    /// The wall shear from the drive's momentum, Σ m G over the wall's area (ρ G H), Pa
    /// (last window's mean).
    pub drive_shear: f64,
    /// u_τ = √(τ_w/ρ₀) from the wall force, m/s.
    pub friction_velocity: f64,
    /// Re_τ = u_τ H/ν.
    pub reynolds_tau: f64,
    /// Darcy's f = 8 τ_w/(ρ₀ U_b²) from the wall force.
    pub friction_factor: f64,
    /// Laminar: 96/Re.
    pub laminar: f64,
    /// Dean's 4 × 0.073 (Re/2)^−¼.
    pub dean: f64,
    /// Blasius's 0.316 Re^−¼ on the hydraulic diameter.
    pub blasius: f64,
    /// The rows, wall first.
    pub rows: Vec<RowSample>,
    /// When the flow was judged steady, in H/U_b (none: not by `end`).
    pub steady_at: Option<f64>,
    /// The windows: (end time in H/U_b, mean wall shear from the wall force in Pa, from
    /// the drive in Pa).
    pub windows: Vec<(f64, f64, f64)>,
    /// Fluid particles.
    pub fluid_particles: usize,
    /// All particles (images not counted).
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Wall time, s.
    pub wall_time_s: f64,
}

impl ChannelSpec {
    fn check(&self) -> Result<(), ChannelError> {
        let bad = |what: String| Err(ChannelError::Spec(what));
        let positive = [
            ("half height", self.half_height),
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
        .map_err(ChannelError::Spec)?;
        if self.per_height < 3 {
            return bad(format!(
                "{} rows across the half height: at least 3",
                self.per_height
            ));
        }
        let cell = 4.0 * self.kernel.of_sphere(self.kernel_ratio);
        if (self.width as f64) < cell {
            return bad(format!(
                "cell {} spacings wide: at least four kernel sizes ({cell:.2})",
                self.width
            ));
        }
        if !(0.0..=1.0).contains(&self.shift_over_speed) {
            return bad(format!(
                "correction {} × U_b: the range is 0–1",
                self.shift_over_speed
            ));
        }
        Ok(())
    }

    /// The start's centreline speed, m/s: the 1/7 law's U_b · 8/7 (turbulent) or the
    /// parabola's (3/2) U_b (laminar).
    fn centreline(&self) -> f64 {
        match self.turbulence {
            Some(_) => self.bulk_speed * 8.0 / 7.0,
            None => 1.5 * self.bulk_speed,
        }
    }

    /// The fluid's physics: water (ρ₀ 998.2 kg/m³) at ν, sound at `sound_over_speed` ×
    /// the centreline speed, AUSM+-up's reference Mach number its inverse, no gravity
    /// (the drive moves the water).
    pub fn physics(&self) -> Physics {
        let eos = Tait::water(self.sound_over_speed * self.centreline());
        Physics {
            eos,
            viscosity: self.nu * eos.rho0,
            gravity: [0.0; 3],
            mach_ref: 1.0 / self.sound_over_speed,
            velocity_diffusion: self.velocity_diffusion,
            viscous: self.viscous,
            velocity_jump: self.velocity_jump,
            limit_jump: self.limit_jump,
            ..Physics::default()
        }
    }
}

/// What a closed window shows ([`run`]'s progress).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Its end, in H/U_b.
    pub end: f64,
    /// The mean wall shear from the wall force, Pa.
    pub wall_shear: f64,
    /// From the drive, Pa.
    pub drive_shear: f64,
    /// The lowest and highest density over ρ0 of a fluid particle in it.
    pub density_range: [f64; 2],
    /// The mean density over ρ0 of the row by the wall in it.
    pub wall_row_density: f64,
}

/// Runs the channel to its steady state (or `spec.end`); `progress` sees every closed
/// window.
pub fn run(
    spec: &ChannelSpec,
    mut progress: impl FnMut(&Window),
) -> Result<ChannelReport, ChannelError> {
    spec.check()?;
    let started = Instant::now();
    let (height, nz, nw) = (spec.half_height, spec.per_height, spec.width);
    let dx = height / nz as f64;
    let h = spec.kernel.of_sphere(spec.kernel_ratio * dx);
    let physics = spec.physics();
    let rho0 = physics.eos.rho0;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz + 2 {
        for i in 0..nw {
            for j in 0..nw {
                let at = |c: usize| (c as f64 + 0.5) * dx;
                x.push([at(i), at(j), at(l)]);
                kind.push(if l < nz { Kind::Fluid } else { Kind::Wall });
            }
        }
    }
    let n = x.len();
    let side = nw as f64 * dx;
    let err0 = |source| ChannelError::Step { t: 0.0, source };
    let mut cloud = Cloud::at_rest_in(
        x,
        vec![h; n],
        kind,
        &vec![rho0; n],
        spec.kernel,
        [false, false, true],
        [Some(side), Some(side), None],
    )
    .map_err(err0)?;
    cloud.wall_flux = WallFlux::Mirror;
    cloud.wall_spacing = dx;
    cloud.wall_plane = spec.plane_wall.then_some([0.0, 0.0, 1.0]);
    cloud.motion = spec.motion;
    cloud.interface_velocity = spec.interface_velocity;
    cloud.shift = spec.shift_over_speed * spec.bulk_speed;
    cloud.turbulence = spec.turbulence;
    let [k0, e0] = spec.turbulence.map_or([0.0; 2], |m| {
        m.pipe_inlet(spec.bulk_speed, 4.0 * height, spec.nu)
    });
    let fluid: Vec<usize> = (0..n).filter(|&i| cloud.kind[i] == Kind::Fluid).collect();
    let u_max = spec.centreline();
    for &i in &fluid {
        let z = cloud.x[i][2] / height;
        let u = match spec.turbulence {
            Some(_) => u_max * (1.0 - z).powf(1.0 / 7.0),
            None => u_max * (1.0 - z * z),
        };
        cloud.momentum[i] = [cloud.mass[i] * u, 0.0, 0.0];
        cloud.k[i] = k0;
        cloud.epsilon[i] = e0;
    }
    let total: f64 = fluid.iter().map(|&i| cloud.mass[i]).sum();
    let drive = |c: &mut Cloud| -> f64 {
        let held: f64 = fluid.iter().map(|&i| c.momentum[i][0]).sum();
        let du = spec.bulk_speed - held / total;
        for &i in &fluid {
            c.momentum[i][0] += c.mass[i] * du;
        }
        du
    };
    drive(&mut cloud);
    let unit = height / spec.bulk_speed;
    let wall_area = side * side;
    let (mut steps, mut windows) = (0u64, Vec::new());
    let (mut window_end, mut steady, mut steady_at) =
        (spec.window * unit, Steady::new(spec.tolerance), None);
    let (mut sum_wall, mut sum_drive, mut sum_t) = (0.0, 0.0, 0.0);
    let mut rows = vec![[0.0f64; 6]; nz]; // Σ dt (z, u, k, ε, 1, ρ/ρ0) per row in the window
    let mut range = [f64::INFINITY, 0.0f64];
    loop {
        let t = cloud.time;
        let err = |source| ChannelError::Step { t, source };
        let (dt, _) = cloud.limiting_step(&physics, spec.cfl).map_err(err)?;
        cloud.step(dt, &physics).map_err(err)?;
        let du = drive(&mut cloud);
        steps += 1;
        sum_wall += dt * cloud.wall_force[0] / wall_area;
        sum_drive += total * du / wall_area;
        sum_t += dt;
        for &i in &fluid {
            let z = cloud.x[i][2];
            let row = ((z / dx) as usize).min(nz - 1);
            let u = cloud.momentum[i][0] / cloud.mass[i];
            let density = cloud.mass[i] / (cloud.geometry.volume[i] * rho0);
            range = [range[0].min(density), range[1].max(density)];
            let s = &mut rows[row];
            s[5] += dt * density;
            s[0] += dt * z;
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
        progress(&Window {
            end: cloud.time / unit,
            wall_shear: wall,
            drive_shear: by_drive,
            density_range: range,
            wall_row_density: rows[nz - 1][5] / rows[nz - 1][4],
        });
        range = [f64::INFINITY, 0.0];
        let calm = steady.close(wall);
        if calm {
            steady_at = Some(cloud.time / unit);
        }
        if calm || cloud.time / unit >= spec.end {
            let u_tau = (wall / rho0).sqrt();
            let m = spec.turbulence.unwrap_or_default();
            let rows = rows
                .iter()
                .filter(|s| s[4] > 0.0)
                .map(|s| {
                    let (z, u) = (s[0] / s[4], s[1] / s[4]);
                    let y = height - z;
                    let y_plus = y * u_tau / spec.nu;
                    RowSample {
                        y,
                        u,
                        k: s[2] / s[4],
                        epsilon: s[3] / s[4],
                        density_ratio: s[5] / s[4],
                        y_plus,
                        u_plus: u / u_tau,
                        log_law: (m.e * y_plus).ln() / m.kappa,
                        poiseuille: 1.5 * spec.bulk_speed * (1.0 - (z / height).powi(2)),
                    }
                })
                .rev()
                .collect();
            let reynolds = 4.0 * height * spec.bulk_speed / spec.nu;
            return Ok(ChannelReport {
                reynolds,
                wall_shear: wall,
                drive_shear: by_drive,
                friction_velocity: u_tau,
                reynolds_tau: u_tau * height / spec.nu,
                friction_factor: 8.0 * wall / (rho0 * spec.bulk_speed * spec.bulk_speed),
                laminar: 96.0 / reynolds,
                dean: 4.0 * 0.073 * (0.5 * reynolds).powf(-0.25),
                blasius: 0.316 * reynolds.powf(-0.25),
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
        rows.iter_mut().for_each(|s| *s = [0.0; 6]);
    }
}

#[cfg(test)]
mod tests;
