use super::*;

/// A jittered n×n×n lattice of spacing `dx` (deterministic), kernels 1.2 spacings.
fn block(n: usize, dx: f64, jitter: f64) -> (Vec<V3>, Vec<f64>) {
    let mut s = 11u64;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut x = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                x.push([
                    (i as f64 + jitter * r()) * dx,
                    (j as f64 + jitter * r()) * dx,
                    (k as f64 + jitter * r()) * dx,
                ]);
            }
        }
    }
    let h = vec![1.2 * dx; x.len()];
    (x, h)
}

/// The cloud's rates as it stands.
fn rates(c: &Cloud, physics: &Physics) -> Derivative {
    derivative(
        &c.x,
        &c.neighbours,
        &c.geometry,
        c,
        &c.mass,
        &c.momentum,
        physics,
    )
    .unwrap()
}

#[test]
fn the_fluxes_conserve_mass_and_momentum_between_moving_particles() {
    // Random velocities and densities, walls on one face (as particles, which exchange
    // mass and momentum, and as mirrors with their no-slip traction, which pass no mass),
    // viscosity, the correction, the wall stop and the reconstructed jump: what the
    // particles lose their neighbours gain, so Σ dm = 0 and the fluid's Σ dq plus the
    // walls' load is the fluid's weight.
    let dx = 1e-3;
    let (x, h) = block(5, dx, 0.3);
    let n = x.len();
    let kind: Vec<Kind> = x
        .iter()
        .map(|p| {
            if p[2] < 0.5 * dx {
                Kind::Wall
            } else {
                Kind::Fluid
            }
        })
        .collect();
    let rho: Vec<f64> = (0..n)
        .map(|i| 998.2 * (1.0 + 0.01 * ((i * 7) % 5) as f64))
        .collect();
    for wall_flux in [WallFlux::Particle, WallFlux::Mirror] {
        let mut c =
            Cloud::at_rest(x.clone(), h.clone(), kind.clone(), &rho, Method::Exact).unwrap();
        for i in 0..n {
            if kind[i] == Kind::Fluid {
                let u = [(i % 3) as f64 - 1.0, ((i * 5) % 7) as f64 * 0.3, -0.5];
                c.momentum[i] = u.map(|v| v * c.mass[i]);
            }
        }
        c.shift = 1.0;
        c.wall_flux = wall_flux;
        c.wall_stop = true;
        c.wall_spacing = dx;
        let physics = Physics {
            mach_ref: 0.1,
            viscosity: 0.05,
            ..Physics::default()
        };
        let d = rates(&c, &physics);
        let scale: f64 = d.dm.iter().map(|v| v.abs()).sum();
        assert!(scale > 0.0);
        assert!(
            d.dm.iter().sum::<f64>().abs() < 1e-12 * scale,
            "{wall_flux:?}: {scale}"
        );
        if wall_flux == WallFlux::Mirror {
            for i in (0..n).filter(|&i| kind[i] == Kind::Wall) {
                // (To round-off: the image's pressure p + ρg·d less p is not ρg·d to
                // the bit.)
                assert!(d.dm[i].abs() < 1e-12 * scale, "a mirror wall gained mass");
            }
        }
        let weight: f64 = (0..n)
            .filter(|&i| kind[i] == Kind::Fluid)
            .map(|i| c.mass[i] * physics.gravity[2])
            .sum();
        let qscale: f64 = d.dq.iter().map(|q| norm(*q)).sum();
        for k in 0..3 {
            let total: f64 = d.dq.iter().map(|q| q[k]).sum::<f64>() + d.wall_force[k];
            let expect = if k == 2 { weight } else { 0.0 };
            assert!(
                (total - expect).abs() < 1e-11 * qscale,
                "{wall_flux:?} {k}: {total} {expect}"
            );
        }
    }
}

#[test]
fn a_uniform_pressure_pushes_no_interior_particle() {
    // A jittered block at 1.02 ρ0 (2.9 kPa), at rest, no gravity: Σ_j Γ_ij = 0 inside,
    // so the interior particles feel no force; the edge ones are pushed outward.
    let dx = 1e-3;
    let (x, h) = block(7, dx, 0.2);
    let n = x.len();
    let physics = Physics {
        gravity: [0.0; 3],
        viscosity: 0.0,
        ..Physics::default()
    };
    let rho = vec![1.02 * physics.eos.rho0; n];
    let c = Cloud::at_rest(x, h, vec![Kind::Fluid; n], &rho, Method::Exact).unwrap();
    let p = physics.eos.pressure(rho[0]);
    let d = rates(&c, &physics);
    let (mut inside, mut edge_out) = (0, 0);
    let centre = [3.0 * dx; 3];
    for i in 0..n {
        let b = norm(c.geometry.boundary[i]);
        if b == 0.0 {
            inside += 1;
            assert!(norm(d.dq[i]) < 1e-12 * p * dx * dx, "{i}: {:?}", d.dq[i]);
            assert!(d.dm[i].abs() < 1e-15, "{i}: {}", d.dm[i]);
        } else if dot(d.dq[i], sub(c.x[i], centre)) > 0.0 {
            edge_out += 1;
        }
    }
    assert!(inside >= 27, "{inside}");
    assert_eq!(edge_out, n - inside);
}

#[test]
fn what_the_3d_solver_does_not_build_is_a_typed_error() {
    let dx = 1e-3;
    let (x, h) = block(3, dx, 0.1);
    let n = x.len();
    let mut c = Cloud::at_rest(x, h, vec![Kind::Fluid; n], &vec![998.2; n], Method::Exact).unwrap();
    let physics = Physics {
        velocity_jump: VelocityJump::Consistent,
        ..Physics::default()
    };
    assert!(matches!(
        c.step(1e-7, &physics),
        Err(StepError::NotSupported(_))
    ));
    // Two kernels at one point: the geometry's typed error.
    let e = Cloud::at_rest(
        vec![[0.0; 3], [0.0; 3]],
        vec![dx; 2],
        vec![Kind::Fluid; 2],
        &[998.2; 2],
        Method::Exact,
    );
    assert!(matches!(e, Err(StepError::Geometry(_))), "{e:?}");
}

/// An open tank: `n` × `n` × `nz` fluid particles of spacing `dx` on a lattice, two layers
/// of wall particles under and around them (up to two layers above the water), the
/// densities hydrostatic from the free surface a kernel radius above the top layer;
/// returns the cloud and the surface's height.
fn open_tank(n: usize, nz: usize, dx: f64, physics: &Physics) -> (Cloud, f64) {
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for k in 0..nz {
        for i in 0..n {
            for j in 0..n {
                x.push([
                    (i as f64 + 0.5) * dx,
                    (j as f64 + 0.5) * dx,
                    (k as f64 + 0.5) * dx,
                ]);
                kind.push(Kind::Fluid);
            }
        }
    }
    let w = n as i64 + 2;
    for k in -2..nz as i64 + 2 {
        for i in -2..w {
            for j in -2..w {
                let inside = (0..n as i64).contains(&i) && (0..n as i64).contains(&j);
                if k < 0 || !inside {
                    x.push([
                        (i as f64 + 0.5) * dx,
                        (j as f64 + 0.5) * dx,
                        (k as f64 + 0.5) * dx,
                    ]);
                    kind.push(Kind::Wall);
                }
            }
        }
    }
    let surface = (nz as f64 - 0.5 + 1.2) * dx;
    let g = -physics.gravity[2];
    let rho: Vec<f64> = x
        .iter()
        .map(|p| {
            physics
                .eos
                .density(physics.eos.rho0 * g * (surface - p[2]).max(0.0))
        })
        .collect();
    let h = vec![1.2 * dx; x.len()];
    (
        Cloud::at_rest(x, h, kind, &rho, Method::Exact).unwrap(),
        surface,
    )
}

#[test]
fn an_open_tank_of_moving_particles_stays_hydrostatic_in_3d() {
    // 4 × 4 × 8 particles (spheres of radius 1.2 Δx) in an open tank of mirror walls, a0 =
    // 20 m/s, water's viscosity, AUSM+-up, the velocity diffusion on the reconstructed
    // jump, the particles moving with the fluid. After 2 ms (five acoustic crossings of
    // the column): no mass has crossed a wall; below the top two layers the pressure
    // rises layer by layer by ρ₀ g Δz within 1 % (measured: 0.9 % at worst); the free
    // surface those pressures imply (z + p/ρ₀g per layer) lies within half a spacing of the cloud's edge, a kernel
    // radius above the top layer, where the densities started hydrostatic from (measured:
    // 0.19 Δx above it, in an acoustic oscillation of 0–0.33 Δx over 2.6 ms that nothing
    // damps: the discrete balance next to the cloud's edge is first order); and no
    // particle moves faster than 1 % of √(gH) = 0.29 m/s (measured: 0.15 %).
    let physics = Physics {
        eos: Tait::water(20.0),
        ..Physics::default()
    };
    let (n, nz, dx) = (4, 8, 1e-3);
    let (mut c, surface) = open_tank(n, nz, dx, &physics);
    c.wall_flux = WallFlux::Mirror;
    c.wall_spacing = dx;
    let walls: Vec<usize> = (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Wall)
        .collect();
    let wall_mass: Vec<f64> = walls.iter().map(|&i| c.mass[i]).collect();
    let dt = c.limiting_step(&physics, 0.25).unwrap().0;
    for _ in 0..(2e-3 / dt).ceil() as usize {
        c.step(dt, &physics).unwrap();
    }
    let after: Vec<f64> = walls.iter().map(|&i| c.mass[i]).collect();
    assert_eq!(wall_mass, after, "a mirror wall's mass changed");
    let f = c.fields(&physics).unwrap();
    let rho_g = -physics.gravity[2] * physics.eos.rho0;
    let layer = n * n;
    let mean = |l: usize, v: &dyn Fn(usize) -> f64| {
        (l * layer..(l + 1) * layer).map(v).sum::<f64>() / layer as f64
    };
    let (mut gradient, mut level) = (0.0f64, 0.0f64);
    for l in 0..nz - 2 {
        let (p, z) = (mean(l, &|i| f.p[i]), mean(l, &|i| c.x[i][2]));
        level = level.max((z + p / rho_g - surface).abs() / dx);
        if l + 1 < nz - 2 {
            let (p_up, z_up) = (mean(l + 1, &|i| f.p[i]), mean(l + 1, &|i| c.x[i][2]));
            gradient = gradient.max(((p - p_up) / (rho_g * (z_up - z)) - 1.0).abs());
        }
    }
    let speed = (0..c.x.len())
        .filter(|&i| c.kind[i] == Kind::Fluid)
        .map(|i| norm(f.u[i]))
        .fold(0.0, f64::max);
    let reference = (-physics.gravity[2] * surface).sqrt();
    eprintln!(
        "3-D open tank after 2 ms: layer-to-layer pressure within {gradient:.2e} of ρgΔz, \
         implied surface within {level:.3} Δx of the cloud's edge, |u| ≤ {speed:.2e} m/s \
         ({:.2e} √(gH))",
        speed / reference
    );
    assert!(gradient < 0.01, "{gradient}");
    assert!(level < 0.5, "{level}");
    assert!(speed < 0.01 * reference, "{speed}");
}
