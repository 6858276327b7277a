//! The paper's impinging jet in 3-D (§III.A, Fig. 2), the check of the 3-D solver against
//! the axisymmetric one ([`crate::axisym::jet`]): the same [`JetSpec`], the same
//! boundaries, the same steady-state test and the same measures, on particles in a cubic
//! lattice of the spec's spacing.
//!
//! * Inlet: columns of [`Kind::Inlet`] particles on the lattice's points within a radius
//!   of the axis (which runs between four columns), above the standoff, moving at C0 at
//!   the reference density; a particle below the standoff becomes fluid and a new row
//!   enters on top. [`InletWidth::Nominal`] takes the radius among the lattice's that
//!   gives the mass flux of a jet of radius r0 most nearly (the cloud's edge lies a kernel
//!   radius outside the outer columns; each column carries the mass of its particle in a
//!   tall column's middle row, density ρ0 there), then spaces those columns so that it is
//!   r0's to 10⁻⁵; [`InletWidth::Particles`] all points within r0, Δx apart.
//! * Plate: two layers of wall particles under z = 0 on the lattice's points out to two
//!   kernel radii past the outlet.
//! * Outlet: fluid three kernel radii past the plate radius leaves, and past the plate
//!   radius a particle left so nearly alone that its viscous step undercuts water's
//!   acoustic step; water below the plate's layers or thrown above the inlet leaves.
//! * Steady state: the window-averaged plate force, as the axisymmetric jet's.
//!
//! Measured: the force on the plate's particles out to the plate radius; the stagnation
//! pressure as the fluid's load on the plate's central columns (r < Δx) over their area;
//! the film as the water's depth (mass over ρ0 and the annulus' area) in annuli one
//! spacing wide from r0 out. Laminar or with the spec's k–ε; the inlet's profile
//! ([`InletProfile`]) as the axisymmetric jet's, by each column's radius: its speed
//! (bulk, mass-weighted, C0) and, with k–ε, its k and ε (fully developed pipe flow's,
//! [`KEpsilon::pipe_inlet`], or the periodic pipe's across the nozzle for `Developed`),
//! each column's rows entering at its own speed. The other options of the spec are
//! typed [`JetError::NotSupported`] errors.
//!
//! [`KEpsilon::pipe_inlet`]: crate::axisym::turbulence::KEpsilon::pipe_inlet

use std::f64::consts::PI;
use std::time::Instant;

use fvpm::Method;
use fvpm::vec3::V3;

use super::solver::{Cloud, Kernel, Kind, Limiter, Physics, StepError};
use crate::axisym::field::{Averager, AxisymField};
use crate::axisym::jet::{
    InletProfile, InletWidth, JetSpec, SteadyTest, developed_inlet, inlet_speeds, inlet_turbulence,
    left_alone,
};
use crate::axisym::solver::SurfaceShift;

/// What the 3-D jet measured (the axisymmetric [`crate::axisym::jet::JetReport`]'s
/// measures, over the full circle).
#[derive(Debug, Clone, PartialEq)]
pub struct JetReport {
    /// Force of the fluid on the plate (its wall particles out to the plate radius), N,
    /// averaged over the last window.
    pub plate_force_n: f64,
    /// The force on the wall past the plate radius, out to the outlet (mean over the last
    /// window), N: the film's edge, its neighbours removed, presses there.
    pub beyond_plate_force_n: f64,
    /// The inlet's momentum flux as resolved, N.
    pub momentum_flux_n: f64,
    /// The radius of a uniform jet at C0 with the inlet's mass flux, m.
    pub resolved_radius_m: f64,
    /// The inlet's columns.
    pub inlet_columns: usize,
    /// The fluid's load on the plate's central columns of wall particles (r < Δx) over
    /// their area, Pa, averaged over the last window.
    pub stagnation_pressure_pa: f64,
    /// The fluid particles' own pressure there, Pa: their mean within a spacing of the
    /// centre (r < Δx, 0 ≤ z < 1.5 Δx; NaN if none was there), over the last window.
    pub centre_fluid_pressure_pa: f64,
    /// The radial velocity gradient at the stagnation point, 1/s, of the azimuthally
    /// averaged field ([`AxisymField::radial_gradient`]; NaN if no water was there).
    pub stagnation_gradient_per_s: f64,
    /// Film thickness, the water's depth (mass over ρ0 and area), (r, h) in m, at annuli
    /// one spacing wide from r0 outward.
    pub film_thickness_m: Vec<[f64; 2]>,
    /// The same by the particles' volume, (r, h) in m.
    pub film_volume_thickness_m: Vec<[f64; 2]>,
    /// The flow averaged over the last window and over the azimuth on a grid of one
    /// particle spacing in the meridional plane (r ≤ plate radius, z ≤ standoff), as the
    /// axisymmetric jet's ([`Averager::add_3d`]).
    pub field: AxisymField,
    /// Simulated time at which the flow was judged steady, s.
    pub steady_at_s: f64,
    /// Simulated time at the end, s.
    pub simulated_s: f64,
    /// Wall-clock time of the fluid, s.
    pub fluid_wall_time_s: f64,
    /// Wall-clock time in the neighbours and the geometry, s.
    pub geometry_wall_time_s: f64,
    /// Time steps taken.
    pub steps: u64,
    /// Particle-steps taken.
    pub particle_steps: u64,
    /// Largest number of particles at once.
    pub particles_max: usize,
}

/// One window of the steady-state test, as it closes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Simulated time at the window's end, s.
    pub time_s: f64,
    /// Particles at the window's end.
    pub particles: usize,
    /// Plate force averaged over the window, N.
    pub plate_force_n: f64,
    /// Relative change from the previous window (∞ for the first).
    pub change: f64,
    /// Wall-clock time so far, s.
    pub wall_s: f64,
    /// Time steps so far.
    pub steps: u64,
    /// The window's shortest and longest time step, s.
    pub step_range_s: [f64; 2],
    /// The particle that set the window's shortest step.
    pub shortest_by: Option<Limiter>,
}

/// Why the 3-D jet did not give a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JetError {
    /// The spec is out of its range.
    #[error(transparent)]
    Spec(#[from] crate::axisym::jet::JetError),
    /// An option the 3-D jet does not build.
    #[error("3-D jet: not supported: {0}")]
    NotSupported(&'static str),
    /// The solver stopped.
    #[error("3-D jet at t = {t:.3e} s: {source}")]
    Step {
        /// Simulated time, s.
        t: f64,
        /// Why.
        source: StepError,
    },
    /// No steady state within the time allowed.
    #[error(
        "3-D jet: not steady after {simulated:.3e} s (the plate force still changed by {change:.1} % between windows, tolerance {tolerance:.1} %)"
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

/// The 3-D solver's physics for `spec` (the axisymmetric jet's, gravity along −z).
pub fn physics(spec: &JetSpec) -> Physics {
    let p = spec.physics();
    Physics {
        eos: p.eos,
        viscosity: p.viscosity,
        gravity: [0.0, 0.0, p.gravity[1]],
        mach_ref: p.mach_ref,
        pressure_floor: p.pressure_floor,
        velocity_diffusion: p.velocity_diffusion,
        velocity_jump: p.velocity_jump,
        limit_jump: false,
        viscous: p.viscous,
    }
}

fn supported(spec: &JetSpec) -> Result<(), JetError> {
    spec.check()?;
    if spec.surface_shift != SurfaceShift::Full {
        return Err(JetError::NotSupported(
            "the tangential correction at the free surface",
        ));
    }
    physics(spec)
        .check()
        .map_err(|source| JetError::Step { t: 0.0, source })
}

/// The lattice's points (x, y) = ((i + ½)Δx, (j + ½)Δx) within radius `r` of the axis.
fn disc(r: f64, dx: f64) -> Vec<[f64; 2]> {
    let n = (r / dx).ceil() as i64 + 1;
    let mut v = Vec::new();
    for i in -n..n {
        for j in -n..n {
            let p = [(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx];
            if p[0].hypot(p[1]) <= r {
                v.push(p);
            }
        }
    }
    v
}

/// Masses at ρ0 of a tall column's middle row with columns at `columns`, rows `dx` apart.
fn column_masses(
    columns: &[[f64; 2]],
    dx: f64,
    h: f64,
    rho0: f64,
    kernel: Kernel,
) -> Result<Vec<f64>, JetError> {
    let rows = 2 * (h / dx).ceil() as usize + 3;
    let x: Vec<V3> = (0..rows)
        .flat_map(|l| columns.iter().map(move |c| [c[0], c[1], l as f64 * dx]))
        .collect();
    let n = x.len();
    let cloud = Cloud::at_rest(x, vec![h; n], vec![Kind::Fluid; n], &vec![rho0; n], kernel)
        .map_err(|source| JetError::Step { t: 0.0, source })?;
    let middle = (rows / 2) * columns.len();
    Ok(cloud.mass[middle..middle + columns.len()].to_vec())
}

/// The inlet's columns and their masses ([`InletWidth`]).
fn inlet(
    spec: &JetSpec,
    dx: f64,
    h: f64,
    rho0: f64,
    kernel: Kernel,
) -> Result<(Vec<[f64; 2]>, Vec<f64>), JetError> {
    if spec.inlet_width == InletWidth::Particles {
        let c = disc(spec.radius, dx);
        let m = column_masses(&c, dx, h, rho0, kernel)?;
        return Ok((c, m));
    }
    // The lattice's radii a kernel radius inside r0, give or take: the one whose resolved
    // jet's radius is nearest r0; then the columns' spacing across the jet mended (the
    // secant method on the resolved radius; the rows stay Δx apart) so that it is r0 to
    // 10⁻⁵, as the axisymmetric inlet's is.
    let resolved = |c: &[[f64; 2]]| -> Result<(f64, Vec<f64>), JetError> {
        let m = column_masses(c, dx, h, rho0, kernel)?;
        Ok(((m.iter().sum::<f64>() / (dx * rho0 * PI)).sqrt(), m))
    };
    let mut radii: Vec<f64> = disc(spec.radius, dx)
        .iter()
        .map(|p| p[0].hypot(p[1]))
        .filter(|&r| (spec.radius - 1.6 * h..=spec.radius - 0.4 * h).contains(&r))
        .collect();
    radii.sort_by(f64::total_cmp);
    radii.dedup_by(|a, b| (*a - *b).abs() < 1e-9 * dx);
    let mut best: Option<(f64, Vec<[f64; 2]>, f64)> = None;
    for r in radii {
        let c = disc(r * (1.0 + 1e-12), dx);
        let (at, _) = resolved(&c)?;
        let miss = (at - spec.radius).abs();
        if best.as_ref().is_none_or(|b| miss < b.0) {
            best = Some((miss, c, at));
        }
    }
    let no_fit = |why: String| {
        JetError::Spec(crate::axisym::jet::JetError::Spec(format!(
            "{} particles per diameter: {why}",
            spec.per_diameter
        )))
    };
    let Some((_, lattice, at)) = best else {
        return Err(no_fit(format!(
            "no lattice radius within a kernel radius of r0 = {} m",
            spec.radius
        )));
    };
    let spaced =
        |s: f64| -> Vec<[f64; 2]> { lattice.iter().map(|p| p.map(|v| v * s / dx)).collect() };
    let (mut s0, mut r0) = (dx, at);
    let mut s1 = dx * spec.radius / at;
    for _ in 0..12 {
        let (r1, m) = resolved(&spaced(s1))?;
        if ((r1 - spec.radius) / spec.radius).abs() < 1e-5 {
            if !(0.7 * dx..=1.5 * dx).contains(&s1) {
                return Err(no_fit(format!(
                    "the inlet's columns would be {:.2} spacings apart to give the jet its \
                     radius (the range is 0.7–1.5); use another resolution",
                    s1 / dx
                )));
            }
            return Ok((spaced(s1), m));
        }
        let next = s1 + (spec.radius - r1) * (s1 - s0) / (r1 - r0);
        (s0, r0, s1) = (s1, r1, next);
    }
    Err(no_fit(format!(
        "no inlet spacing gives the jet its radius {} m",
        spec.radius
    )))
}

/// Each inlet column's speed (m/s, downward) and turbulence (k, ε; m²/s², m²/s³) by its
/// radius ([`InletProfile`]: the bulk, mass-weighted, speed C0, so the mass flux is the
/// uniform jet's), for columns at `columns` with masses `mass` (kg).
fn inlet_state(
    spec: &JetSpec,
    columns: &[[f64; 2]],
    mass: &[f64],
    rho0: f64,
) -> Result<(Vec<f64>, Vec<[f64; 2]>), JetError> {
    let radii: Vec<f64> = columns.iter().map(|c| c[0].hypot(c[1])).collect();
    let developed = match spec.inlet_profile {
        InletProfile::Developed => Some(developed_inlet(spec, &radii)?),
        _ => None,
    };
    let speed = inlet_speeds(spec, &radii, mass, developed.as_deref());
    let turbulence = inlet_turbulence(spec, developed.as_deref(), radii.len(), rho0);
    Ok((speed, turbulence))
}

/// The plate's pressure averaged over rings `spacing` wide from the axis: per ring, the
/// fluid's force toward the plate (−z) on its columns of wall particles (their layers
/// together) over the columns' area (their count times the wall spacing squared, or
/// `spacing` squared where that is unset), at the columns' mean radius; (r, p) in m and
/// Pa, rising in r, rings without a column left out.
pub fn plate_pressure(cloud: &Cloud, spacing: f64) -> Vec<(f64, f64)> {
    let mut walls: Vec<(f64, f64, f64)> = (0..cloud.x.len())
        .filter(|&i| cloud.kind[i] == Kind::Wall)
        .map(|i| (cloud.x[i][0], cloud.x[i][1], -cloud.wall_load[i][2]))
        .collect();
    walls.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut columns: Vec<(f64, f64, f64)> = Vec::new();
    for w in walls {
        match columns.last_mut() {
            Some(c) if c.0 == w.0 && c.1 == w.1 => c.2 += w.2,
            _ => columns.push(w),
        }
    }
    let side = if cloud.wall_spacing > 0.0 {
        cloud.wall_spacing
    } else {
        spacing
    };
    // Per ring: Σ load, Σ r, columns.
    let mut rings: Vec<(f64, f64, u32)> = Vec::new();
    for (x, y, load) in columns {
        let r = x.hypot(y);
        let k = (r / spacing).floor() as usize;
        if rings.len() <= k {
            rings.resize(k + 1, (0.0, 0.0, 0));
        }
        rings[k].0 += load;
        rings[k].1 += r;
        rings[k].2 += 1;
    }
    rings
        .into_iter()
        .filter(|r| r.2 > 0)
        .map(|(load, r, n)| (r / n as f64, load / (n as f64 * side * side)))
        .collect()
}

/// What the 3-D jet's cloud holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Domain {
    /// The whole jet.
    #[default]
    Whole,
    /// The quarter x, y > 0 between the symmetry planes x = 0 and y = 0 (the jet is
    /// axisymmetric; [`Cloud::symmetry`]): a quarter of the particles, the forces and
    /// fluxes reported for the whole.
    Quarter,
}

/// How the 3-D jet is computed: its kernels and its domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// The kernels and their geometry.
    pub kernel: Kernel,
    /// The whole jet or a quarter.
    pub domain: Domain,
    /// Whether the plate's normal is its plane's, (0, 0, −1) ([`Cloud::wall_plane`]), or
    /// Σ Γ_ij over each particle's wall neighbours (false, default: the jet's numbers in
    /// the README were made so; the channel's default is the plane, README).
    pub plane_wall: bool,
}

impl From<Kernel> for Setup {
    fn from(kernel: Kernel) -> Self {
        Self {
            kernel,
            domain: Domain::Whole,
            plane_wall: false,
        }
    }
}

impl From<Method> for Setup {
    fn from(method: Method) -> Self {
        Kernel::from(method).into()
    }
}

/// Runs the 3-D jet until steady (tolerance: relative change of the window-averaged
/// plate force), for at most `max_time` s of simulated time, on `setup`'s kernels (a
/// cube's half-width that of the sphere of radius `spec.kernel_ratio` Δx's volume) and
/// domain; `progress` sees every window and the particles as it closes.
pub fn run(
    spec: &JetSpec,
    setup: impl Into<Setup>,
    max_time: f64,
    tolerance: f64,
    mut progress: impl FnMut(&Window, &Cloud),
) -> Result<JetReport, JetError> {
    supported(spec)?;
    let started = Instant::now();
    let dx = 2.0 * spec.radius / spec.per_diameter as f64;
    let Setup {
        kernel,
        domain,
        plane_wall,
    } = setup.into();
    let h = kernel.of_sphere(spec.kernel_ratio * dx);
    let physics = physics(spec);
    let axisym = spec.physics();
    let rho0 = physics.eos.rho0;
    let (mut columns, mut column_mass) = inlet(spec, dx, h, rho0, kernel)?;
    let (mut column_speed, mut column_turbulence) =
        inlet_state(spec, &columns, &column_mass, rho0)?;
    // The whole inlet's fluxes; in a quarter, its columns and the plate's there.
    let cols = columns.len();
    let mass_flux: f64 = column_mass
        .iter()
        .zip(&column_speed)
        .map(|(m, u)| m * u)
        .sum::<f64>()
        / dx;
    let momentum_flux: f64 = column_mass
        .iter()
        .zip(&column_speed)
        .map(|(m, u)| m * u * u)
        .sum::<f64>()
        / dx;
    let mut plate = disc(spec.plate_radius + 5.0 * h, dx);
    let (copies, symmetry) = match domain {
        Domain::Whole => (1.0, [false; 3]),
        Domain::Quarter => {
            let inside = |c: &[f64; 2]| c[0] > 0.0 && c[1] > 0.0;
            let keep: Vec<bool> = columns.iter().map(inside).collect();
            fn by<T>(v: &mut Vec<T>, keep: &[bool]) {
                let mut k = keep.iter();
                v.retain(|_| *k.next().expect("one per column"));
            }
            by(&mut column_mass, &keep);
            by(&mut column_speed, &keep);
            by(&mut column_turbulence, &keep);
            columns.retain(inside);
            plate.retain(inside);
            (4.0, [true, true, false])
        }
    };
    let outlet = spec.plate_radius + 3.0 * h;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for w in 0..2 {
        for p in &plate {
            x.push([p[0], p[1], -(w as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
        }
    }
    let first = x.len();
    let inlet_rows = (spec.kernel_ratio.ceil() as usize) + 1;
    let fill = ((0.5 * spec.standoff) / dx).floor() as usize;
    for l in 0..fill + inlet_rows {
        let z = spec.standoff - (fill as f64 - l as f64 - 0.5) * dx;
        for c in &columns {
            x.push([c[0], c[1], z]);
            kind.push(if l < fill { Kind::Fluid } else { Kind::Inlet });
        }
    }
    let n = x.len();
    let mut cloud = Cloud::at_rest_symmetric(x, vec![h; n], kind, &vec![rho0; n], kernel, symmetry)
        .map_err(|source| JetError::Step { t: 0.0, source })?;
    cloud.shift = spec.shift_over_speed * spec.speed;
    cloud.wall_flux = spec.wall_flux;
    cloud.wall_stop = spec.wall_stop;
    cloud.interface_velocity = spec.interface_velocity;
    cloud.wall_spacing = dx;
    cloud.wall_plane = plane_wall.then_some([0.0, 0.0, -1.0]);
    cloud.turbulence = spec.turbulence;
    for i in first..cloud.x.len() {
        let k = (i - first) % columns.len();
        let m = column_mass[k];
        cloud.mass[i] = m;
        cloud.momentum[i] = [0.0, 0.0, -m * column_speed[k]];
        [cloud.k[i], cloud.epsilon[i]] = column_turbulence[k];
    }
    let resolved_radius = (mass_flux / (rho0 * PI * spec.speed)).sqrt();
    // The plate's central columns, and their area.
    let central = |p: &V3| p[0].hypot(p[1]) < dx;
    let central_area = plate.iter().filter(|p| p[0].hypot(p[1]) < dx).count() as f64 * dx * dx;
    // Each column's top row, moving with it.
    let mut top = vec![spec.standoff + (inlet_rows as f64 - 0.5) * dx; columns.len()];
    let transit = (spec.standoff + spec.plate_radius) / spec.speed;
    let window = spec.window_over_transit * transit;
    // Calm windows that make the flow steady: two, and at least two transit times of them.
    let mut test = SteadyTest::new(tolerance, transit, spec.window_over_transit);
    let (mut steps, mut particle_steps, mut particles_max) = (0u64, 0u64, 0usize);
    let (mut window_force, mut window_p, mut window_n) = (0.0, 0.0, 0u64);
    let mut window_beyond = 0.0;
    let mut steady_at: Option<f64> = None;
    let mut window_end = window;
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
    let mut averager = Averager::new(dx, spec.plate_radius, spec.standoff);
    let (mut window_centre, mut window_centre_n) = (0.0, 0u64);
    let mut film_n = 0u64;
    let mut geometry_s = 0.0;
    loop {
        let t = cloud.time;
        let err = |source| JetError::Step { t, source };
        let (dt, by) = cloud.limiting_step(&physics, spec.cfl).map_err(err)?;
        if dt < window_dt[0] {
            shortest_by = by;
        }
        window_dt = [window_dt[0].min(dt), window_dt[1].max(dt)];
        cloud.step_deferring_geometry(dt, &physics).map_err(err)?;
        steps += 1;
        particle_steps += cloud.x.len() as u64;
        particles_max = particles_max.max(cloud.x.len());
        for (t, u) in top.iter_mut().zip(&column_speed) {
            *t -= u * dt;
        }
        for (k, x) in cloud.kind.iter_mut().zip(&cloud.x) {
            if *k == Kind::Inlet && x[2] < spec.standoff {
                *k = Kind::Fluid;
            }
        }
        for k in 0..columns.len() {
            while top[k] + dx < spec.standoff + inlet_rows as f64 * dx {
                top[k] += dx;
                let c = columns[k];
                cloud.push(
                    [c[0], c[1], top[k]],
                    h,
                    Kind::Inlet,
                    column_mass[k],
                    [0.0, 0.0, -column_speed[k]],
                    column_turbulence[k],
                );
            }
        }
        let highest = top.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        let (floor, ceiling) = (-3.0 * dx, highest + 2.0 * dx);
        let keep: Vec<bool> = (0..cloud.x.len())
            .map(|i| {
                let p = cloud.x[i];
                let r = p[0].hypot(p[1]);
                // (The particles pushed this step are inlets: the geometry, the step's
                // start's, holds every fluid particle; densities read on it.)
                let alone = || left_alone(cloud.mass[i] / cloud.geometry.volume[i], h, &axisym);
                cloud.kind[i] != Kind::Fluid
                    || !(r > outlet
                        || p[2] <= floor
                        || p[2] >= ceiling
                        || (r > spec.plate_radius && alone()))
            })
            .collect();
        if keep.iter().any(|k| !k) {
            cloud.retain(&keep);
        }
        let g0 = Instant::now();
        cloud.rebuild().map_err(err)?;
        geometry_s += g0.elapsed().as_secs_f64();
        cloud.advance_turbulence(dt, &physics).map_err(err)?;
        let on_plate: f64 = (0..cloud.x.len())
            .filter(|&i| {
                cloud.kind[i] == Kind::Wall
                    && cloud.x[i][0].hypot(cloud.x[i][1]) <= spec.plate_radius
            })
            .map(|i| -cloud.wall_load[i][2])
            .sum::<f64>()
            * copies;
        window_force += on_plate;
        window_beyond += -cloud.wall_force[2] * copies - on_plate;
        window_p += (0..cloud.x.len())
            .filter(|&i| cloud.kind[i] == Kind::Wall && central(&cloud.x[i]))
            .map(|i| -cloud.wall_load[i][2])
            .sum::<f64>()
            / central_area;
        window_n += 1;
        let (mut centre_p, mut centre_n) = (0.0, 0u32);
        for i in 0..cloud.x.len() {
            let p = cloud.x[i];
            if cloud.kind[i] == Kind::Fluid
                && p[0].hypot(p[1]) < dx
                && (0.0..1.5 * dx).contains(&p[2])
            {
                let rho = cloud.mass[i] / cloud.geometry.volume[i];
                centre_p += physics.eos.pressure(rho).max(physics.pressure_floor);
                centre_n += 1;
            }
        }
        if centre_n > 0 {
            window_centre += centre_p / centre_n as f64;
            window_centre_n += 1;
        }
        if steady_at.is_some() {
            let mut water = vec![[0.0; 2]; bins.len()];
            for (i, p) in cloud.x.iter().enumerate() {
                let b = ((p[0].hypot(p[1]) - spec.radius) / dx).floor();
                if cloud.kind[i] == Kind::Fluid && b >= 0.0 && (b as usize) < bins.len() {
                    water[b as usize][0] += copies * cloud.mass[i] / rho0;
                    water[b as usize][1] += copies * cloud.geometry.volume[i];
                }
            }
            for ((f, w), r0) in film.iter_mut().zip(&water).zip(&bins) {
                let area = PI * ((r0 + dx).powi(2) - r0 * r0);
                f[0] += w[0] / area;
                f[1] += w[1] / area;
            }
            film_n += 1;
            let f = cloud.fields(&physics).map_err(err)?;
            averager.add_3d(&cloud, &f);
        }
        if cloud.time >= window_end {
            let mean = window_force / window_n as f64;
            if let Some(at) = steady_at {
                let field = averager.field();
                let film_by = |k: usize| -> Vec<[f64; 2]> {
                    bins.iter()
                        .zip(&film)
                        .map(|(r, f)| [r + 0.5 * dx, f[k] / film_n.max(1) as f64])
                        .collect()
                };
                return Ok(JetReport {
                    plate_force_n: mean,
                    beyond_plate_force_n: window_beyond / window_n as f64,
                    momentum_flux_n: momentum_flux,
                    resolved_radius_m: resolved_radius,
                    inlet_columns: cols,
                    stagnation_pressure_pa: window_p / window_n as f64,
                    centre_fluid_pressure_pa: if window_centre_n > 0 {
                        window_centre / window_centre_n as f64
                    } else {
                        f64::NAN
                    },
                    stagnation_gradient_per_s: field
                        .radial_gradient(1, 0.5 * spec.radius)
                        .unwrap_or(f64::NAN),
                    film_thickness_m: film_by(0),
                    film_volume_thickness_m: film_by(1),
                    field,
                    steady_at_s: at,
                    simulated_s: cloud.time,
                    fluid_wall_time_s: started.elapsed().as_secs_f64(),
                    geometry_wall_time_s: geometry_s,
                    steps,
                    particle_steps,
                    particles_max,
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
            window_n = 0;
            window_centre = 0.0;
            window_centre_n = 0;
            window_end = cloud.time + window;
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

#[cfg(test)]
mod tests;
