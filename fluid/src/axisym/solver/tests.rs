use super::*;
use crate::axisym::geometry::Periodic;

/// A cylindrical tank of water at rest: `nr × nz` fluid particles of spacing `dx` from the
/// axis inside `layers` layers of wall particles (below, beside, and above if `closed`),
/// with the hydrostatic densities of a free surface at z = nz·dx (a lid holds a small
/// suction).
fn tank(
    nr: usize,
    nz: usize,
    dx: f64,
    layers: usize,
    physics: &Physics,
    kernel: Kernel,
    closed: bool,
) -> Cloud {
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz {
        for k in 0..nr {
            x.push([(k as f64 + 0.5) * dx, (l as f64 + 0.5) * dx]);
            kind.push(Kind::Fluid);
        }
    }
    for w in 0..layers {
        for k in 0..nr + layers {
            x.push([(k as f64 + 0.5) * dx, -(w as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
            if closed {
                x.push([(k as f64 + 0.5) * dx, ((nz + w) as f64 + 0.5) * dx]);
                kind.push(Kind::Wall);
            }
        }
        for l in 0..nz {
            x.push([((nr + w) as f64 + 0.5) * dx, (l as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
        }
    }
    let surface = nz as f64 * dx;
    let g = -physics.gravity[1];
    let rho: Vec<f64> = x
        .iter()
        .map(|p| physics.eos.density(physics.eos.rho0 * g * (surface - p[1])))
        .collect();
    let h = vec![dx; x.len()];
    Cloud::at_rest(x, h, kind, &rho, kernel).unwrap()
}

/// The largest net force on a fluid particle at rest, relative to its weight.
fn imbalance(c: &Cloud, physics: &Physics) -> f64 {
    let d = derivative(&c.x, &c.geometry, c, &c.mass, &c.momentum, physics).unwrap();
    (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Fluid)
        .map(|i| d.dq[i][0].hypot(d.dq[i][1]) / (c.mass[i] * 9.81))
        .fold(0.0, f64::max)
}

fn physics() -> Physics {
    Physics {
        eos: Tait::water(20.0),
        ..Physics::default()
    }
}

#[test]
fn a_closed_tank_stays_hydrostatic() {
    // Spacing 2⁻¹⁰ m: every centre and edge is exact, so rows share their edges exactly.
    // Reference: p = ρ₀ g (H − z) within 1 %, velocities under 10 µm/s after 0.05 s (six
    // acoustic crossings of the column at a₀ = 20 m/s).
    let physics = physics();
    let (nr, nz, dx) = (8, 16, 1.0 / 1024.0);
    let mut c = tank(nr, nz, dx, 2, &physics, Kernel::Square, true);
    assert!(
        imbalance(&c, &physics) < 5e-4,
        "{}",
        imbalance(&c, &physics)
    );
    let dt = c.stable_step(&physics, 0.25).unwrap();
    for _ in 0..(0.05 / dt).ceil() as usize {
        c.step(dt, &physics).unwrap();
    }
    let f = c.fields(&physics).unwrap();
    let g = -physics.gravity[1];
    let surface = nz as f64 * dx;
    let (mut worst_p, mut worst_u) = (0.0f64, 0.0f64);
    for i in (0..c.x.len()).filter(|&i| c.kind[i] == Kind::Fluid) {
        let want = physics.eos.rho0 * g * (surface - c.x[i][1]);
        worst_p = worst_p.max((f.p[i] - want).abs() / want);
        worst_u = worst_u.max(f.u[i][0].hypot(f.u[i][1]));
    }
    eprintln!(
        "closed tank after 0.05 s: largest |p − ρgh|/ρgh {worst_p:.2e}, largest |u| {worst_u:.2e} m/s"
    );
    for i in (0..c.x.len()).filter(|&i| c.kind[i] == Kind::Fluid) {
        let want = physics.eos.rho0 * g * (surface - c.x[i][1]);
        assert!(
            (f.p[i] - want).abs() < 0.01 * want,
            "particle {i} at {:?}: p {} Pa, ρgh {want} Pa",
            c.x[i],
            f.p[i]
        );
        let speed = f.u[i][0].hypot(f.u[i][1]);
        assert!(
            speed < 1e-5,
            "particle {i} at {:?}: |u| = {speed:e} m/s",
            c.x[i]
        );
    }
}

#[test]
fn one_wall_layer_and_misaligned_edges_unbalance_the_tank() {
    // The two measured causes of spurious forces, pinned: next to a one-layer wall the
    // first fluid layer misses 1/8 of its support; on a 1 mm lattice (edges misaligned by
    // round-off) the interaction vectors take the other edge order in some rows.
    let physics = physics();
    let one = imbalance(
        &tank(8, 16, 1.0 / 1024.0, 1, &physics, Kernel::Square, true),
        &physics,
    );
    assert!((one - 0.1253).abs() < 2e-3, "{one}");
    let misaligned = imbalance(
        &tank(8, 16, 1e-3, 2, &physics, Kernel::Square, true),
        &physics,
    );
    assert!(misaligned > 0.1, "{misaligned}");
}

/// The tank with disc kernels of radius `ratio·dx`, its densities hydrostatic for a
/// surface at z = nz·dx.
fn disc_tank(nr: usize, nz: usize, dx: f64, ratio: f64, closed: bool, physics: &Physics) -> Cloud {
    let c = tank(nr, nz, dx, 2, physics, Kernel::Disc, closed);
    let g = -physics.gravity[1];
    let rho: Vec<f64> =
        c.x.iter()
            .map(|p| {
                physics
                    .eos
                    .density(physics.eos.rho0 * g * (nz as f64 * dx - p[1]))
            })
            .collect();
    Cloud::at_rest(
        c.x.clone(),
        vec![ratio * dx; c.x.len()],
        c.kind.clone(),
        &rho,
        Kernel::Disc,
    )
    .unwrap()
}

#[test]
fn the_stable_step_names_the_particle_that_sets_it() {
    // A tank at rest with one fluid particle thrown at 50 m/s: it sets the acoustic limit
    // 0.25 h/(a + |u|); with a viscosity of 1000 Pa s the viscous limit ρh²/(2μ) sets it.
    let mut physics = physics();
    let (nr, nz, dx) = (6, 12, 1e-3);
    let mut c = disc_tank(nr, nz, dx, 1.2, true, &physics);
    let fast = (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Fluid)
        .nth(20)
        .unwrap();
    c.momentum[fast] = [0.0, -50.0 * c.mass[fast]];
    let (dt, by) = c.limiting_step(&physics, 0.25).unwrap();
    assert_eq!(dt, c.stable_step(&physics, 0.25).unwrap());
    let by = by.unwrap();
    assert_eq!((by.index, by.kind, by.viscous), (fast, Kind::Fluid, false));
    assert_eq!(by.position_m, c.x[fast]);
    assert!((by.speed_m_s - 50.0).abs() < 1e-9, "{}", by.speed_m_s);
    let want = 0.25 * c.h[fast] / (by.sound_m_s + by.speed_m_s);
    assert!((dt - want).abs() <= 1e-15 * want, "{dt} against {want}");
    physics.viscosity = 1000.0;
    let (dt, by) = c.limiting_step(&physics, 0.25).unwrap();
    let by = by.unwrap();
    assert!(by.viscous);
    let rho = by.density_ratio * physics.eos.rho0;
    let want = 0.25 * 0.5 * rho * c.h[by.index].powi(2) / physics.viscosity;
    assert!((dt - want).abs() <= 1e-12 * want, "{dt} against {want}");
}

#[test]
fn a_closed_tank_of_moving_particles_stays_hydrostatic() {
    // Discs of radius 1.2 Δx on a 1 mm lattice (edges misaligned by round-off do not
    // matter to discs), particles moving with the fluid. At rest the largest net force is
    // 0.2 % of a particle's weight; after 0.02 s (two acoustic crossings) every pressure
    // below the top layer is within 1 % of ρ₀ g (H − z), the top layer's within 1 % of
    // ρ₀ g H, and no particle moves faster than 2 mm/s (0.6 % of √(gH) = 0.34 m/s).
    let physics = physics();
    let (nr, nz, dx) = (6, 12, 1e-3);
    let mut c = disc_tank(nr, nz, dx, 1.2, true, &physics);
    let at_rest = imbalance(&c, &physics);
    assert!(at_rest < 5e-3, "{at_rest}");
    let dt = c.stable_step(&physics, 0.25).unwrap();
    for _ in 0..(0.02 / dt).ceil() as usize {
        c.step(dt, &physics).unwrap();
    }
    let f = c.fields(&physics).unwrap();
    let g = -physics.gravity[1];
    let depth = nz as f64 * dx;
    let (mut deep, mut top, mut speed) = (0.0f64, 0.0f64, 0.0f64);
    for i in (0..c.x.len()).filter(|&i| c.kind[i] == Kind::Fluid) {
        let want = physics.eos.rho0 * g * (depth - c.x[i][1]);
        if i / nr + 1 < nz {
            deep = deep.max((f.p[i] - want).abs() / want);
        } else {
            top = top.max((f.p[i] - want).abs() / (physics.eos.rho0 * g * depth));
        }
        speed = speed.max(f.u[i][0].hypot(f.u[i][1]));
    }
    eprintln!(
        "moving particles, closed tank after 0.02 s: |p − ρgh|/ρgh ≤ {deep:.2e} below the top \
         layer, ≤ {top:.2e} of ρgH in it; |u| ≤ {speed:.2e} m/s"
    );
    assert!(
        deep < 0.01 && top < 0.01 && speed < 2e-3,
        "{deep} {top} {speed}"
    );
}

#[test]
fn a_free_surface_leaves_the_top_layers_short_of_support() {
    // Measured and pinned (the fluid's open problem): with the central pressure flux, the
    // two layers within a kernel radius of a free surface are not in balance at the
    // hydrostatic state — the second layer misses 15 % of its weight's support, the top
    // layer 31 % — the first-order error at a cloud's edge that the solid's surface
    // gradient also shows (README). Deeper layers balance to 0.2 %.
    let physics = physics();
    let (nr, nz) = (8, 16);
    let c = disc_tank(nr, nz, 1e-3, 1.2, false, &physics);
    let d = derivative(&c.x, &c.geometry, &c, &c.mass, &c.momentum, &physics).unwrap();
    let row = |l: usize| -> f64 {
        (0..nr)
            .map(|k| {
                let i = l * nr + k;
                d.dq[i][1] / (c.mass[i] * 9.81)
            })
            .sum::<f64>()
            / nr as f64
    };
    assert!((row(15) + 0.317).abs() < 0.01, "top {}", row(15));
    assert!((row(14) + 0.150).abs() < 0.01, "second {}", row(14));
    assert!(row(8).abs() < 3e-3, "middle {}", row(8));
}

/// An open tank of `nr` × `nz` discs (radius 1.2 Δx, particle walls) whose free surface
/// is the cloud's edge, a kernel radius above the top particles, the densities
/// hydrostatic from there; and that surface's height, m.
fn open_tank(nr: usize, nz: usize, dx: f64, physics: &Physics) -> (Cloud, f64) {
    let surface = (nz as f64 - 0.5 + 1.2) * dx;
    let c0 = disc_tank(nr, nz, dx, 1.2, false, physics);
    let g = -physics.gravity[1];
    let rho: Vec<f64> =
        c0.x.iter()
            .map(|p| physics.eos.density(physics.eos.rho0 * g * (surface - p[1])))
            .collect();
    let c = Cloud::at_rest(c0.x, c0.h, c0.kind, &rho, Kernel::Disc).unwrap();
    (c, surface)
}

/// After running `c` for `duration` s at CFL 0.25: the largest relative departure of a
/// layer's mean pressure from ρ₀ g (surface − z) below the top two of the `nz` layers of
/// `nr` fluid particles (stored layer by layer first), and the fastest fluid particle, m/s.
fn settle(
    c: &mut Cloud,
    physics: &Physics,
    nr: usize,
    nz: usize,
    surface: f64,
    duration: f64,
) -> (f64, f64) {
    let g = -physics.gravity[1];
    let dt = c.stable_step(physics, 0.25).unwrap();
    for _ in 0..(duration / dt).ceil() as usize {
        c.step(dt, physics).unwrap();
    }
    let f = c.fields(physics).unwrap();
    let (mut deep, mut speed) = (0.0f64, 0.0f64);
    for l in 0..nz - 2 {
        let layer = l * nr..(l + 1) * nr;
        let p = layer.clone().map(|i| f.p[i]).sum::<f64>() / nr as f64;
        let z = layer.map(|i| c.x[i][1]).sum::<f64>() / nr as f64;
        let want = physics.eos.rho0 * g * (surface - z);
        deep = deep.max((p - want).abs() / want);
    }
    for i in (0..c.x.len()).filter(|&i| c.kind[i] == Kind::Fluid) {
        speed = speed.max(f.u[i][0].hypot(f.u[i][1]));
    }
    (deep, speed)
}

#[test]
fn an_open_tank_of_moving_particles_stays_hydrostatic() {
    // A free surface: 6 × 12 particles (discs of radius 1.2 Δx) in an open tank, water's
    // viscosity, AUSM+-up. The free surface (p = 0) is the cloud's edge, a kernel radius
    // above the top particles, so the densities start hydrostatic from there. After 0.1 s
    // the mean pressure of every layer below the top two is within 1 % of ρ₀ g (H − z), no
    // particle moves faster than 0.8 mm/s (0.23 % of √(gH) = 0.35 m/s; measured 0.59, and
    // 0.22 with the velocity diffusion on the raw jump, a viscosity of order K_u a h that
    // damped the currents the surface's missing support drives). (With the paper's AUSM+
    // the same tank breaks up: README.)
    let physics = physics();
    let (nr, nz, dx) = (6, 12, 1e-3);
    let (mut c, surface) = open_tank(nr, nz, dx, &physics);
    let (deep, speed) = settle(&mut c, &physics, nr, nz, surface, 0.1);
    eprintln!(
        "open tank after 0.1 s: |p − ρgh|/ρgh ≤ {deep:.2e} below the top two layers; |u| ≤ {speed:.2e} m/s"
    );
    assert!(deep < 0.01 && speed < 8e-4, "{deep} {speed}");
}

#[test]
fn the_axis_mirrors_a_particle_carried_across_it() {
    let mut x = vec![[-1e-5, 0.0], [2e-5, 1e-3]];
    let mut q = vec![[-3.0, 1.0], [-1.0, 2.0]];
    reflect_at_axis(&mut x, &mut q);
    assert_eq!(x, vec![[1e-5, 0.0], [2e-5, 1e-3]]);
    assert_eq!(q, vec![[3.0, 1.0], [-1.0, 2.0]]);
}

#[test]
fn the_velocity_correction_parts_crowded_particles_and_is_off_by_default() {
    // Three fluid particles on a row, the middle one pushed 0.3 Δx toward the left one,
    // no gravity, at rest.
    let dx = 1e-4;
    let x = vec![[2.0 * dx, 0.0], [2.7 * dx, 0.0], [4.0 * dx, 0.0]];
    let physics = Physics {
        gravity: [0.0, 0.0],
        ..physics()
    };
    let make = |shift: f64| {
        let mut c = Cloud::at_rest(
            x.clone(),
            vec![1.2 * dx; 3],
            vec![Kind::Fluid; 3],
            &[physics.eos.rho0; 3],
            Kernel::Disc,
        )
        .unwrap();
        c.shift = shift;
        c.step(1e-7, &physics).unwrap();
        c
    };
    // Off: the middle particle moves only with the fluid, which is still at rest after
    // one short step (its displacement is second order in dt).
    let c = make(0.0);
    assert!((c.x[1][0] - 2.7 * dx).abs() < 1e-3 * dx, "{:?}", c.x[1]);
    // On at 1 m/s: it moves away from its nearer neighbour, at about
    // 1 m/s × [(1 − 0.7/2.4)² − (1 − 1.3/2.4)²] = 0.29 m/s.
    let c = make(1.0);
    let speed = (c.x[1][0] - 2.7 * dx) / 1e-7;
    assert!((speed - 0.291).abs() < 0.02, "{speed} m/s");
}

#[test]
fn mirror_walls_pass_no_mass_and_hold_an_open_tank() {
    // The open tank of the test above with mirror walls: no mass crosses a wall (every
    // wall particle keeps its mass bit for bit), and after 0.1 s the layers below the top
    // two are within 0.6 % of ρ₀ g (H − z), no particle faster than 0.5 mm/s (measured:
    // 0.35 % and 0.36 mm/s, against 0.44 % and 0.59 mm/s with particle walls; 0.13 mm/s
    // on the raw jump, whose K_u a h viscosity damped them; growing to 0.43 at 0.2 s).
    let physics = physics();
    let (nr, nz, dx) = (6, 12, 1e-3);
    let (mut c, surface) = open_tank(nr, nz, dx, &physics);
    c.wall_flux = WallFlux::Mirror;
    let wall_mass: Vec<f64> = (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Wall)
        .map(|i| c.mass[i])
        .collect();
    let (deep, speed) = settle(&mut c, &physics, nr, nz, surface, 0.1);
    let after: Vec<f64> = (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Wall)
        .map(|i| c.mass[i])
        .collect();
    assert_eq!(wall_mass, after, "a mirror wall's mass changed");
    eprintln!(
        "open tank, mirror walls, after 0.1 s: |p − ρgh|/ρgh ≤ {deep:.2e} below the top two layers; |u| ≤ {speed:.2e} m/s"
    );
    assert!(deep < 0.006 && speed < 5e-4, "{deep} {speed}");
}

#[test]
fn a_stopped_wall_is_not_approached_and_the_stop_is_off_by_default() {
    // One fluid particle 0.8 Δx above a row of wall particles, moving down at 1 m/s,
    // no gravity: with the stop it does not move toward the wall over a short step but
    // for the 4 % of its speed that lies across the wall's normal as the particle sees
    // it (Σ Γ_ij over six wall particles of a ring, tilted) (the fluid's momentum is
    // untouched); without it it moves at the fluid's speed.
    let dx = 1e-4;
    let mut x: Vec<P2> = (0..6).map(|k| [(k as f64 + 0.5) * dx, 0.0]).collect();
    let mut kind = vec![Kind::Wall; 6];
    x.push([2.5 * dx, 0.8 * dx]);
    kind.push(Kind::Fluid);
    let physics = Physics {
        gravity: [0.0, 0.0],
        ..physics()
    };
    let make = |stop: bool| {
        let n = x.len();
        let mut c = Cloud::at_rest(
            x.clone(),
            vec![1.2 * dx; n],
            kind.clone(),
            &vec![physics.eos.rho0; n],
            Kernel::Disc,
        )
        .unwrap();
        c.wall_flux = WallFlux::Mirror;
        c.wall_stop = stop;
        c.momentum[6] = [0.0, -c.mass[6]];
        c.step(1e-8, &physics).unwrap();
        (c.x[6][1] - 0.8 * dx) / 1e-8
    };
    let stopped = make(true);
    let free = make(false);
    assert!(
        stopped.abs() < 0.05,
        "stopped: {stopped} m/s toward the wall"
    );
    assert!((free + 1.0).abs() < 1e-2, "free: {free} m/s");
}

#[test]
fn a_tangential_correction_does_not_push_a_surface_particle_out() {
    // A column of three fluid particles far from the axis, the top one 0.7 Δx above the
    // middle one, no gravity, at rest: the full correction lifts the top particle out
    // of the water (its only neighbours are below it); the tangential one leaves it
    // where it is (its boundary vector points up).
    let dx = 1e-4;
    let x = vec![
        [20.0 * dx, 0.0],
        [20.0 * dx, 1.0 * dx],
        [20.0 * dx, 1.7 * dx],
    ];
    let physics = Physics {
        gravity: [0.0, 0.0],
        ..physics()
    };
    let rise = |mode: SurfaceShift| {
        let mut c = Cloud::at_rest(
            x.clone(),
            vec![1.2 * dx; 3],
            vec![Kind::Fluid; 3],
            &[physics.eos.rho0; 3],
            Kernel::Disc,
        )
        .unwrap();
        c.shift = 1.0;
        c.surface_shift = mode;
        c.step(1e-8, &physics).unwrap();
        (c.x[2][1] - 1.7 * dx) / 1e-8
    };
    let full = rise(SurfaceShift::Full);
    let tangential = rise(SurfaceShift::Tangential);
    assert!(full > 0.3, "full: the top particle rises at {full} m/s");
    assert!(
        tangential.abs() < 0.05 * full,
        "tangential: {tangential} m/s"
    );
}

#[test]
fn k_epsilon_decays_as_homogeneous_turbulence_does() {
    // A block of water at rest, no gravity, uniform k₀ and ε₀, far from any wall: no
    // production, no diffusion, so dk/dt = −ε, dε/dt = −C₂ε²/k, whose solution is
    // k = k₀ (1 + (C₂ − 1) ε₀ t/k₀)^(−1/(C₂ − 1)). After one eddy turnover k₀/ε₀ in
    // 2000 steps the semi-implicit update is within 0.2 % (first order in Δt), and a
    // laminar cloud carries no k at all.
    let physics = Physics {
        gravity: [0.0, 0.0],
        viscosity: 0.0,
        ..physics()
    };
    let dx = 1e-3;
    let mut x = Vec::new();
    for l in 0..6 {
        for k in 0..6 {
            x.push([(k as f64 + 10.5) * dx, (l as f64 + 0.5) * dx]);
        }
    }
    let n = x.len();
    let mut c = Cloud::at_rest(
        x,
        vec![1.2 * dx; n],
        vec![Kind::Fluid; n],
        &vec![physics.eos.rho0; n],
        Kernel::Disc,
    )
    .unwrap();
    let model = crate::axisym::turbulence::KEpsilon::default();
    c.turbulence = Some(model);
    let (k0, e0) = (1.0e-4, 1.0e-3);
    c.k = vec![k0; n];
    c.epsilon = vec![e0; n];
    let t = k0 / e0;
    let steps = 2000;
    for _ in 0..steps {
        model.advance(&mut c, t / steps as f64, &physics).unwrap();
    }
    let want = k0 * (1.0 + (model.c2 - 1.0) * e0 * t / k0).powf(-1.0 / (model.c2 - 1.0));
    for &k in &c.k {
        assert!((k - want).abs() / want < 2e-3, "k {k} against {want}");
    }
    let laminar = disc_tank(4, 4, dx, 1.2, true, &physics);
    assert!(laminar.turbulence.is_none() && laminar.k.iter().all(|&k| k == 0.0));
}

#[test]
fn the_pipe_inlet_has_the_hydraulic_diameter_estimate() {
    // physics.md §7.5 at the paper's jet: U = 10 m/s, D = 3 mm, ν = 1e-6 m²/s (Re = 3e4):
    // λ = 1/(1.8 log₁₀ 3e4 − 1.64)² = 0.02426, u*² = 0.3032, k = 1.011 m²/s²,
    // ε = u*³/(κ D/10) = 1357 m²/s³.
    let [k, e] = crate::axisym::turbulence::KEpsilon::default().pipe_inlet(10.0, 3e-3, 1e-6);
    assert!((k - 1.011).abs() < 2e-3, "k {k}");
    assert!((e - 1357.0).abs() < 3.0, "ε {e}");
}

/// J0 and J1 by their power series (|x| ≤ 25 here: good to about 1e-7).
fn bessel_j01(x: f64) -> (f64, f64) {
    let q = -0.25 * x * x;
    let (mut t0, mut t1) = (1.0, 0.5 * x);
    let (mut j0, mut j1) = (t0, t1);
    for k in 1..80 {
        let k = k as f64;
        t0 *= q / (k * k);
        t1 *= q / (k * (k + 1.0));
        j0 += t0;
        j1 += t1;
    }
    (j0, j1)
}

/// The axial velocity of a pipe's water at rest at t = 0 under gravity g along −z, wall
/// at r = R (no slip): Hagen–Poiseuille's start, the Bessel series
/// u_z = −(gR²/4ν) [1 − (r/R)² − 8 Σ J0(λ_n r/R)/(λ_n³ J1(λ_n)) exp(−λ_n² ν t/R²)].
fn poiseuille_start(r: f64, t: f64, radius: f64, nu: f64, g: f64) -> f64 {
    const ZEROS: [f64; 8] = [
        2.404_825_557_695_773,
        5.520_078_110_286_311,
        8.653_727_912_911_013,
        11.791_534_439_014_28,
        14.930_917_708_487_79,
        18.071_063_967_910_92,
        21.211_636_629_879_26,
        24.352_471_530_749_3,
    ];
    let s = r / radius;
    let series: f64 = ZEROS
        .iter()
        .map(|&l| {
            let (j0, _) = bessel_j01(l * s);
            let (_, j1) = bessel_j01(l);
            j0 / (l * l * l * j1) * (-l * l * nu * t / (radius * radius)).exp()
        })
        .sum();
    -(g * radius * radius / (4.0 * nu)) * (1.0 - s * s - 8.0 * series)
}

/// A column of water `nr` spacings wide and 6 radii tall inside a pipe of two wall layers
/// (no ends: the column's top and bottom are free), at rest, falling under gravity from
/// t = 0; returns the largest error of u_z over the middle third's particles against
/// Hagen–Poiseuille's start at t (over the steady centreline speed), and that speed.
fn pipe_start(
    nr: usize,
    radius: f64,
    nu: f64,
    t: f64,
    wall_flux: WallFlux,
    sound: f64,
    jump: VelocityJump,
) -> (f64, f64) {
    let dx = radius / nr as f64;
    let nz = 6 * 2 * nr;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz {
        for k in 0..nr {
            x.push([(k as f64 + 0.5) * dx, (l as f64 + 0.5) * dx]);
            kind.push(Kind::Fluid);
        }
    }
    for w in 0..2 {
        for l in 0..nz + 8 {
            x.push([((nr + w) as f64 + 0.5) * dx, (l as f64 - 3.5) * dx]);
            kind.push(Kind::Wall);
        }
    }
    let physics = Physics {
        eos: Tait::water(sound),
        viscosity: nu * 998.2,
        velocity_jump: jump,
        ..Physics::default()
    };
    let rho = vec![physics.eos.rho0; x.len()];
    let h = vec![1.2 * dx; x.len()];
    let mut c = Cloud::at_rest(x, h, kind, &rho, Kernel::Disc).unwrap();
    c.wall_flux = wall_flux;
    c.wall_spacing = dx;
    let dt0 = c.stable_step(&physics, 0.25).unwrap();
    let steps = (t / dt0).ceil() as usize;
    let dt = t / steps as f64;
    for _ in 0..steps {
        c.step(dt, &physics).unwrap();
    }
    let f = c.fields(&physics).unwrap();
    let g = -physics.gravity[1];
    let scale = g * radius * radius / (4.0 * nu);
    let mut err = 0.0f64;
    for l in nz / 3..2 * nz / 3 {
        for k in 0..nr {
            let i = l * nr + k;
            let want = poiseuille_start(c.x[i][0], t, radius, nu, g);
            err = err.max((f.u[i][1] - want).abs() / scale);
        }
    }
    (err, scale)
}

#[test]
fn the_bessel_series_of_the_pipes_start_is_right() {
    // J0(1) = 0.7651976866, J1(1) = 0.4400505857; the series at t = 0 is the water at
    // rest (to the truncation), at large t the parabola.
    let (j0, j1) = bessel_j01(1.0);
    assert!((j0 - 0.765_197_686_6).abs() < 1e-9 && (j1 - 0.440_050_585_7).abs() < 1e-9);
    for s in [0.0, 0.3, 0.7, 0.95] {
        let at_rest = poiseuille_start(s * 1e-3, 0.0, 1e-3, 1e-3, 9.81);
        let scale = 9.81 * 1e-6 / 4e-3;
        assert!(at_rest.abs() < 0.02 * scale, "{s}: {at_rest}");
        let steady = poiseuille_start(s * 1e-3, 10.0, 1e-3, 1e-3, 9.81);
        let want = -9.81 * 1e-6 / 4e-3 * (1.0 - s * s);
        assert!((steady / want - 1.0).abs() < 1e-9, "{s}: {steady}");
    }
}

#[test]
fn a_pipe_starts_as_hagen_poiseuille_does() {
    // A column of water (R = 0.8 mm, ν = 6.4e-4 m²/s) in a pipe of mirror walls, falling
    // from rest, against Hagen–Poiseuille's start at t = 0.25 R²/ν (the Bessel series):
    // the largest error of u_z over the column's middle third, over the steady centreline
    // speed gR²/(4ν). With the velocity diffusion on the reconstructed jump and the wall's
    // traction two-point (defaults) the error is a few per cent whatever the sound speed;
    // on the raw jump it grows with the sound speed (a viscosity of order K_u a h).
    let (radius, nu) = (8e-4, 6.4e-4);
    let t = 0.25 * radius * radius / nu;
    let run = |nr, sound, jump| pipe_start(nr, radius, nu, t, WallFlux::Mirror, sound, jump).0;
    let rec = VelocityJump::Reconstructed;
    let (e4, e8, e8_fast) = (run(4, 20.0, rec), run(8, 20.0, rec), run(8, 40.0, rec));
    let (raw20, raw40) = (
        run(8, 20.0, VelocityJump::Raw),
        run(8, 40.0, VelocityJump::Raw),
    );
    eprintln!(
        "pipe start: reconstructed {e4:.4} (4 across), {e8:.4} (8), {e8_fast:.4} (8, sound at \
         40 m/s); raw {raw20:.4} (8, 20 m/s), {raw40:.4} (8, 40 m/s)"
    );
    assert!(
        e8 < 0.03 && e8_fast < 0.03 && e4 < 0.05,
        "{e4} {e8} {e8_fast}"
    );
    assert!(raw40 > 1.3 * raw20 && raw20 > 2.0 * e8, "{raw20} {raw40}");
}

#[test]
fn the_plate_pressure_carries_the_walls_load() {
    // An open tank (6 × 12 discs, the free surface a kernel radius above the top
    // particles) after one step: the wall particles' loads sum to the wall force, the
    // columns' pressures over their rings (midpoint rings from the axis) integrate to its
    // −z part, and the bottom's pressure under the water is ρ₀ g H within 5 %.
    let physics = physics();
    let (nr, nz, dx) = (6, 12, 1e-3);
    let g = -physics.gravity[1];
    let (mut c, surface) = open_tank(nr, nz, dx, &physics);
    let dt = c.stable_step(&physics, 0.25).unwrap();
    c.step(dt, &physics).unwrap();
    let sum = c
        .wall_load
        .iter()
        .fold([0.0; 2], |a, l| [a[0] + l[0], a[1] + l[1]]);
    for d in 0..2 {
        assert!(
            (sum[d] - c.wall_force[d]).abs() <= 1e-12 * c.wall_force[1].abs(),
            "{d}"
        );
    }
    let plate = c.plate_pressure();
    let mut integral = 0.0;
    for k in 0..plate.len() {
        let inner = if k == 0 {
            0.0
        } else {
            0.5 * (plate[k - 1].0 + plate[k].0)
        };
        let outer = plate
            .get(k + 1)
            .map_or(2.0 * plate[k].0 - inner, |n| 0.5 * (plate[k].0 + n.0));
        integral += plate[k].1 * 0.5 * (outer * outer - inner * inner);
    }
    assert!((integral + c.wall_force[1]).abs() <= 1e-9 * c.wall_force[1].abs());
    let want = physics.eos.rho0 * g * surface;
    for &(r, p) in &plate[..nr] {
        assert!(
            (p / want - 1.0).abs() < 0.05,
            "r {r}: {p} Pa against {want} Pa"
        );
    }
}

#[test]
fn a_planar_open_tank_stays_hydrostatic_and_squares_are_refused_there() {
    // The open tank of the axisymmetric tests in the plane (per metre of depth, no axis:
    // the tank straddles x = 0 with walls on both sides), mirror walls: after 0.1 s the
    // layers below the top two are within 1 % of ρ₀ g (H − y), no particle faster than
    // 1 mm/s.
    let physics = physics();
    let (nx, ny, dx) = (8, 12, 1e-3);
    let g = -physics.gravity[1];
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..ny {
        for k in 0..nx {
            x.push([(k as f64 - 3.5) * dx, (l as f64 + 0.5) * dx]);
            kind.push(Kind::Fluid);
        }
    }
    for w in 0..2 {
        for k in 0..nx + 4 {
            x.push([(k as f64 - 5.5) * dx, -(w as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
        }
        for l in 0..ny {
            for side in [-1.0, 1.0] {
                x.push([side * (4.5 + w as f64) * dx, (l as f64 + 0.5) * dx]);
                kind.push(Kind::Wall);
            }
        }
    }
    let surface = (ny as f64 - 0.5 + 1.2) * dx;
    let rho: Vec<f64> = x
        .iter()
        .map(|p| physics.eos.density(physics.eos.rho0 * g * (surface - p[1])))
        .collect();
    let h = vec![1.2 * dx; x.len()];
    assert!(matches!(
        Cloud::at_rest_in(
            Frame::Planar,
            x.clone(),
            h.clone(),
            kind.clone(),
            &rho,
            Kernel::Square
        ),
        Err(StepError::NotSupported(_))
    ));
    let mut c = Cloud::at_rest_in(Frame::Planar, x, h, kind, &rho, Kernel::Disc).unwrap();
    c.wall_flux = WallFlux::Mirror;
    c.wall_spacing = dx;
    let (deep, speed) = settle(&mut c, &physics, nx, ny, surface, 0.1);
    eprintln!(
        "planar open tank after 0.1 s: |p − ρgh|/ρgh ≤ {deep:.2e} below the top two layers; |u| ≤ {speed:.2e} m/s"
    );
    assert!(deep < 0.01 && speed < 1e-3, "{deep} {speed}");
}

/// The axial acceleration of each radial row (axis first) of a periodic pipe (R = 1 mm,
/// `nr` across, mirror walls) holding the Poiseuille parabola u_z = 0.4 (1 − r²/R²) m/s,
/// over the exact −4ν c, with the velocity diffusion off: the viscous operator alone.
fn parabola_forces(nr: usize, viscous: Viscous) -> Vec<f64> {
    let (nz, radius) = (8, 1e-3);
    let dx = radius / nr as f64;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz {
        for k in 0..nr + 2 {
            x.push([(k as f64 + 0.5) * dx, (l as f64 + 0.5) * dx]);
            kind.push(if k < nr { Kind::Fluid } else { Kind::Wall });
        }
    }
    let n = x.len();
    let physics = Physics {
        eos: Tait::water(2.0),
        gravity: [0.0; 2],
        velocity_diffusion: 0.0,
        viscous,
        ..Physics::default()
    };
    let rho = vec![physics.eos.rho0; n];
    let mut c = Cloud::at_rest(x, vec![1.2 * dx; n], kind, &rho, Kernel::Disc)
        .and_then(|c| {
            c.with_period(Periodic {
                axis: 1,
                start: 0.0,
                length: nz as f64 * dx,
            })
        })
        .unwrap();
    c.wall_flux = WallFlux::Mirror;
    c.wall_spacing = dx;
    c.motion = Motion::Along(1);
    let curvature = 0.4 / (radius * radius);
    for i in 0..n {
        if c.kind[i] == Kind::Fluid {
            let r = c.x[i][0];
            c.momentum[i] = [0.0, c.mass[i] * curvature * (radius * radius - r * r)];
        }
    }
    let before = c.momentum.clone();
    let dt = 1e-7;
    c.step(dt, &physics).unwrap();
    let want = -4.0 * physics.viscosity / physics.eos.rho0 * curvature;
    (0..nr)
        .map(|k| {
            let i = 3 * (nr + 2) + k;
            (c.momentum[i][1] - before[i][1]) / c.mass[i] / dt / want
        })
        .collect()
}

#[test]
fn the_two_point_viscous_operator_holds_the_pipes_parabola() {
    // The two-point (Laplacian) operator: exact inside at 8 and 16 per radius, the axis
    // row 0.927, the next 0.983, the wall's last two rows 0.97 and 0.83 (its two-point
    // traction is first order) at both; the stress operator misses by resolution-
    // independent factors in the wall's last three rows.
    for nr in [8, 16] {
        let two_point = parabola_forces(nr, Viscous::Laplacian);
        eprintln!("{nr} per radius, two-point: {two_point:.3?}");
        let near = |got: f64, want: f64, tol: f64| (got - want).abs() < tol;
        assert!(near(two_point[0], 0.927, 0.005) && near(two_point[1], 0.983, 0.005));
        for &a in &two_point[2..nr - 2] {
            assert!(near(a, 1.0, 1e-3), "{two_point:?}");
        }
        assert!(near(two_point[nr - 2], 0.97, 0.01) && near(two_point[nr - 1], 0.83, 0.01));
        let stress = parabola_forces(nr, Viscous::Stress);
        eprintln!("{nr} per radius, stress: {stress:.3?}");
        assert!(stress[nr - 2] < 0.75 && stress[nr - 1] > 1.3, "{stress:?}");
    }
}

/// The largest reconstructed jump of the Poiseuille parabola u_z = 1 − (r/R)² over the
/// fluid pairs of each radial row (axis first), over cΔ² (c = 1/R²), on a periodic pipe
/// lattice `nr` across whose rows are sheared by 0.3 spacings each (as rows sliding past
/// each other are), with mirror walls: (the jet's reconstruction, the consistent one).
fn parabola_jumps(nr: usize) -> (Vec<f64>, Vec<f64>) {
    let (nz, radius) = (8, 1e-3);
    let dx = radius / nr as f64;
    let period = Periodic {
        axis: 1,
        start: 0.0,
        length: nz as f64 * dx,
    };
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..nz {
        for k in 0..nr + 2 {
            let z = (l as f64 + 0.5 + 0.3 * k as f64) * dx;
            x.push(period.wrap([(k as f64 + 0.5) * dx, z]));
            kind.push(if k < nr { Kind::Fluid } else { Kind::Wall });
        }
    }
    let n = x.len();
    let rho = vec![998.2; n];
    let mut c = Cloud::at_rest(x, vec![1.2 * dx; n], kind, &rho, Kernel::Disc)
        .and_then(|c| c.with_period(period))
        .unwrap();
    c.wall_flux = WallFlux::Mirror;
    c.wall_spacing = dx;
    let (x, g) = (&c.x, &c.geometry);
    let u: Vec<P2> = (0..n)
        .map(|i| match c.kind[i] {
            Kind::Wall => [0.0; 2],
            _ => [0.0, 1.0 - (x[i][0] / radius).powi(2)],
        })
        .collect();
    let walls: Vec<Option<MirrorWall>> = (0..n)
        .map(|i| {
            (c.kind[i] != Kind::Wall)
                .then(|| mirror_wall(&c, wall_side(i, &c, x, g)))
                .flatten()
        })
        .collect();
    let grads: Vec<([[f64; 2]; 2], f64)> = (0..n)
        .map(|i| velocity_gradient(i, x, &c.h, g, &u))
        .collect();
    let plain: Vec<[[f64; 2]; 2]> = grads.iter().map(|gr| gr.0).collect();
    let (delta, consistent) = consistent_reconstruction(&c, x, g, (&u, &grads), &walls, None, None);
    let scale = dx * dx / (radius * radius);
    let (mut a, mut b) = (vec![0.0f64; nr], vec![0.0f64; nr]);
    for i in 0..n {
        if c.kind[i] != Kind::Fluid {
            continue;
        }
        let row = (x[i][0] / dx) as usize;
        let gam = &g.gamma[g.neighbours.offset[i]..g.neighbours.offset[i + 1]];
        for (&j, gij) in g.neighbours.row(i).iter().zip(gam) {
            let j = j as usize;
            let len = gij[0].hypot(gij[1]);
            if c.kind[j] != Kind::Fluid || len == 0.0 {
                continue;
            }
            let nn = [gij[0] / len, gij[1] / len];
            let d = g.offset(x, i, j);
            let db = [
                d[0] + delta[j][0] - delta[i][0],
                d[1] + delta[j][1] - delta[i][1],
            ];
            let ja = reconstructed_jump(u[i], u[j], (plain[i], plain[j]), d, nn);
            let jb = reconstructed_jump(u[i], u[j], (consistent[i], consistent[j]), db, nn);
            a[row] = a[row].max(ja.abs() / scale);
            b[row] = b[row].max(jb.abs() / scale);
        }
    }
    (a, b)
}

#[test]
fn the_consistent_reconstruction_follows_the_pipes_parabola() {
    // The jet's reconstruction leaves jumps of ~cΔ² in the axis rows and 2.7 / 5.2 cΔ² (8
    // / 16 per radius: first order) in the wall's rows, which the velocity diffusion then
    // drives to zero (the laminar pipe's f +14.6 % at 8, README); the consistent one,
    // from the kernels' centroids and with the wall's no-slip, 0.4–0.5 cΔ² in the axis
    // rows, under 0.1 cΔ² from the fifth row on, 0.3 cΔ² in the wall's.
    for nr in [8, 16] {
        let (plain, consistent) = parabola_jumps(nr);
        eprintln!("{nr} per radius: jet's {plain:.3?}, consistent {consistent:.3?}");
        assert!(plain[nr - 1] > 2.5 && plain[0] > 0.9, "{plain:?}");
        assert!(
            consistent[0] < 0.45 && consistent[1] < 0.55,
            "{consistent:?}"
        );
        for &j in &consistent[4..nr - 3] {
            assert!(j < 0.1, "{consistent:?}");
        }
        for &j in &consistent[nr - 3..] {
            assert!(j < 0.35, "{consistent:?}");
        }
    }
}
