use super::*;

/// Uniform in [−½, ½) from `seed` (a 64-bit linear congruential generator).
fn jitter(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// Both kernels: the exact spheres and the cubes.
const KERNELS: [Kernel; 2] = [Kernel::Sphere(Method::Exact), Kernel::Cube];

/// A jittered n×n×n lattice of spacing `dx` (deterministic), spheres of radius 1.2
/// spacings (or cubes of their volume: `of` the kernel).
fn block(n: usize, dx: f64, jitter: f64, of: Kernel) -> (Vec<V3>, Vec<f64>) {
    let mut r = self::jitter(11);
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
    let h = vec![of.of_sphere(1.2 * dx); x.len()];
    (x, h)
}

/// The cloud's rates as it stands.
fn rates(c: &Cloud, physics: &Physics) -> Derivative {
    derivative(
        &c.x,
        &c.images,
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
    for kernel in KERNELS {
        conserves(kernel);
    }
}

fn conserves(kernel: Kernel) {
    let dx = 1e-3;
    let (x, h) = block(5, dx, 0.3, kernel);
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
    let models = [None, Some(KEpsilon::default())];
    for (wall_flux, model) in [WallFlux::Particle, WallFlux::Mirror]
        .into_iter()
        .flat_map(|w| models.map(|m| (w, m)))
    {
        let mut c = Cloud::at_rest(x.clone(), h.clone(), kind.clone(), &rho, kernel).unwrap();
        // With k–ε, k and ε varying from particle to particle, water's viscosity: the
        // particles next to the wall in the log layer (y⁺ 20–60), so the wall's μ_w is
        // not 0, and a particle wall carries it in its stress.
        c.turbulence = model;
        for i in 0..n {
            c.k[i] = 0.01 * (1.0 + (i % 4) as f64);
            c.epsilon[i] = 2.0 + (i % 3) as f64;
        }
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
            viscosity: if model.is_some() { 1e-3 } else { 0.05 },
            ..Physics::default()
        };
        if let Some(m) = &model {
            let st = c.state(&physics).unwrap();
            let e = turbulence::eddies(
                m,
                &c.images,
                &st.kind,
                &c.neighbours,
                &st.f,
                (&c.k, &c.epsilon),
                &st.sides,
                c.wall_spacing,
                &physics,
            );
            assert!(
                (0..n).any(|i| kind[i] == Kind::Wall && e.mu_t[i] > 0.0),
                "{kernel:?}: no wall particle carries μ_w"
            );
        }
        let d = rates(&c, &physics);
        let scale: f64 = d.dm.iter().map(|v| v.abs()).sum();
        assert!(scale > 0.0);
        assert!(
            d.dm.iter().sum::<f64>().abs() < 1e-12 * scale,
            "{kernel:?} {wall_flux:?} {model:?}: {scale}"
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
                "{kernel:?} {wall_flux:?} {model:?} {k}: {total} {expect}"
            );
        }
    }
}

#[test]
fn a_uniform_pressure_pushes_no_interior_particle() {
    // A jittered block at 1.02 ρ0 (2.9 kPa), at rest, no gravity: Σ_j Γ_ij = 0 inside,
    // so the interior particles feel no force; the edge ones are pushed outward.
    for kernel in KERNELS {
        uniform_pressure(kernel);
    }
}

fn uniform_pressure(kernel: Kernel) {
    let dx = 1e-3;
    let (x, h) = block(7, dx, 0.2, kernel);
    let n = x.len();
    let physics = Physics {
        gravity: [0.0; 3],
        viscosity: 0.0,
        ..Physics::default()
    };
    let rho = vec![1.02 * physics.eos.rho0; n];
    let c = Cloud::at_rest(x, h, vec![Kind::Fluid; n], &rho, kernel).unwrap();
    let p = physics.eos.pressure(rho[0]);
    let d = rates(&c, &physics);
    let (mut inside, mut edge_out) = (0, 0);
    let centre = [3.0 * dx; 3];
    for i in 0..n {
        let b = norm(c.geometry.boundary[i]);
        if b == 0.0 {
            inside += 1;
            assert!(
                norm(d.dq[i]) < 1e-12 * p * dx * dx,
                "{kernel:?} {i}: {:?}",
                d.dq[i]
            );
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
    let (x, h) = block(3, dx, 0.1, KERNELS[0]);
    let n = x.len();
    let mut c = Cloud::at_rest(x, h, vec![Kind::Fluid; n], &vec![998.2; n], Method::Exact).unwrap();
    c.motion = Motion::Fixed;
    assert!(matches!(
        c.step(1e-7, &Physics::default()),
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
/// densities hydrostatic from the free surface a kernel size above the top layer
/// (spheres of radius 1.2 Δx, or cubes of their volume); returns the cloud and the
/// surface's height.
fn open_tank(n: usize, nz: usize, dx: f64, physics: &Physics, kernel: Kernel) -> (Cloud, f64) {
    let size = kernel.of_sphere(1.2 * dx);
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
    let surface = (nz as f64 - 0.5) * dx + size;
    let g = -physics.gravity[2];
    let rho: Vec<f64> = x
        .iter()
        .map(|p| {
            physics
                .eos
                .density(physics.eos.rho0 * g * (surface - p[2]).max(0.0))
        })
        .collect();
    let h = vec![size; x.len()];
    (Cloud::at_rest(x, h, kind, &rho, kernel).unwrap(), surface)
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
    tank(Kernel::Sphere(Method::Exact), 0.01, 0.5);
}

#[test]
fn an_open_tank_of_cube_kernels_stays_hydrostatic() {
    // The tank above on cubes of the spheres' volume (half-width 0.967 Δx), the surface a
    // half-width above the top layer (the cubes' top faces). Measured: the layers'
    // pressure gradient within 2.8 % of ρ₀g (within 1.6 % but between the fifth and sixth
    // layers, under the top two; the spheres' 0.9 %), the implied surface 0.14–0.16 Δx
    // above the edge at every layer, |u| ≤ 0.26 % of √(gH).
    tank(Kernel::Cube, 0.03, 0.5);
}

/// The open tank on `kernel`, the layers' pressure gradient within `gradient_tol` of
/// ρ₀g and the implied surface within `level_tol` Δx of the cloud's edge.
fn tank(kernel: Kernel, gradient_tol: f64, level_tol: f64) {
    let physics = Physics {
        eos: Tait::water(20.0),
        ..Physics::default()
    };
    let (n, nz, dx) = (4, 8, 1e-3);
    let (mut c, surface) = open_tank(n, nz, dx, &physics, kernel);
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
        "3-D open tank ({kernel:?}) after 2 ms: layer-to-layer pressure within {gradient:.2e} of ρgΔz, \
         implied surface within {level:.3} Δx of the cloud's edge, |u| ≤ {speed:.2e} m/s \
         ({:.2e} √(gH))",
        speed / reference
    );
    assert!(gradient < gradient_tol, "{gradient}");
    assert!(level < level_tol, "{level}");
    assert!(speed < 0.01 * reference, "{speed}");
}

#[test]
fn a_quarter_with_two_symmetry_planes_moves_as_the_whole() {
    // A jittered 3 × 3 × 5 quarter block (walls under it) with symmetry planes x = 0 and
    // y = 0, against the whole it stands for (the quarter and its three reflections):
    // every rate of the quarter's particles is the whole's, for both kernels, with mirror
    // walls, viscosity, the correction, the wall stop and the reconstructed jump, laminar
    // and with k–ε (its eddy viscosity in the stress, its wall function in the mirror
    // wall's traction); the quarter's Σ dm = 0. After a step, k and ε too.
    let dx = 1e-3;
    let models = [None, Some(KEpsilon::default())];
    for (kernel, model) in KERNELS.into_iter().flat_map(|k| models.map(|m| (k, m))) {
        let mut r = jitter(5);
        let (mut x, mut kind, mut u) = (Vec::new(), Vec::new(), Vec::new());
        let (mut turb, mut rt) = (Vec::new(), jitter(9));
        for k in 0..5 {
            for i in 0..3 {
                for j in 0..3 {
                    let wall = k == 0;
                    let jitter = if wall { 0.0 } else { 0.3 };
                    x.push([
                        (i as f64 + 0.5 + jitter * r()) * dx,
                        (j as f64 + 0.5 + jitter * r()) * dx,
                        (k as f64 - 0.5 + jitter * r()) * dx,
                    ]);
                    kind.push(if wall { Kind::Wall } else { Kind::Fluid });
                    u.push(if wall {
                        [0.0; 3]
                    } else {
                        [r(), r(), r() - 0.5]
                    });
                    // k and ε varying from particle to particle (diffusion and
                    // production across the planes).
                    turb.push([0.02 * (1.0 + rt()), 5.0 * (1.0 + rt())]);
                }
            }
        }
        let n = x.len();
        let size = kernel.of_sphere(1.2 * dx);
        let rho: Vec<f64> = (0..n)
            .map(|i| 998.2 * (1.0 + 0.002 * (i % 5) as f64))
            .collect();
        let setup = |x: Vec<V3>, kind: Vec<Kind>, rho: &[f64], u: &[V3], symmetry| {
            let m = x.len();
            let mut c =
                Cloud::at_rest_symmetric(x, vec![size; m], kind, rho, kernel, symmetry).unwrap();
            for i in 0..m {
                c.momentum[i] = u[i].map(|v| v * c.mass[i]);
                [c.k[i], c.epsilon[i]] = turb[i % n];
            }
            c.turbulence = model;
            c.shift = 1.0;
            c.wall_flux = WallFlux::Mirror;
            c.wall_stop = true;
            c.wall_spacing = dx;
            c
        };
        let quarter = setup(x.clone(), kind.clone(), &rho, &u, [true, true, false]);
        let (mut xw, mut kw, mut rw, mut uw) = (x.clone(), kind.clone(), rho.clone(), u.clone());
        for flip in [
            [true, false, false],
            [false, true, false],
            [true, true, false],
        ] {
            xw.extend(x.iter().map(|p| reflect(*p, flip)));
            kw.extend_from_slice(&kind);
            rw.extend_from_slice(&rho);
            uw.extend(u.iter().map(|v| reflect(*v, flip)));
        }
        let whole = setup(xw, kw, &rw, &uw, [false; 3]);
        assert!(quarter.images.len() > n, "{}", quarter.images.len());
        // (With k–ε, water's viscosity: the particles next to the wall in the log layer,
        // y⁺ 20–180, so the wall function's μ_w and production cross the planes.)
        let physics = Physics {
            mach_ref: 0.1,
            viscosity: if model.is_some() { 1e-3 } else { 0.05 },
            ..Physics::default()
        };
        if let Some(m) = &model {
            let st = quarter.state(&physics).unwrap();
            let e = turbulence::eddies(
                m,
                &quarter.images,
                &st.kind,
                &quarter.neighbours,
                &st.f,
                (&quarter.k, &quarter.epsilon),
                &st.sides,
                quarter.wall_spacing,
                &physics,
            );
            let logged = (n..e.wall.len())
                .filter(|&i| e.wall[i].is_some_and(|w| w.mu_w > 0.0))
                .count();
            assert!(logged > 0, "{kernel:?}: no image in the log layer");
        }
        let (dq, dw) = (rates(&quarter, &physics), rates(&whole, &physics));
        let scale_m: f64 = dw.dm.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let scale_q: f64 = dw.dq.iter().map(|v| norm(*v)).fold(0.0, f64::max);
        for i in 0..n {
            assert!(
                (quarter.mass[i] / whole.mass[i] - 1.0).abs() < 1e-12,
                "{kernel:?} m {i}"
            );
            assert!(
                (dq.dm[i] - dw.dm[i]).abs() < 1e-9 * scale_m,
                "{kernel:?} dm {i}: {} {}",
                dq.dm[i],
                dw.dm[i]
            );
            assert!(
                norm(sub(dq.dq[i], dw.dq[i])) < 1e-9 * scale_q,
                "{kernel:?} {model:?} dq {i}: {:?} {:?}",
                dq.dq[i],
                dw.dq[i]
            );
            assert!(norm(sub(dq.dx[i], dw.dx[i])) < 1e-12, "{kernel:?} dx {i}");
        }
        let total: f64 = dq.dm.iter().sum();
        assert!(
            total.abs() < 1e-12 * scale_m * n as f64,
            "{kernel:?} Σ dm {total}"
        );
        // A whole step whose predictor takes a particle across the plane x = 0 (0.05 Δx
        // from it at −5 m/s, a step of 0.1 ms, sound at 2 m/s): the quarter's is the
        // whole's, reflected where the whole's went negative.
        let slow = Physics {
            eos: Tait::water(2.0),
            ..physics
        };
        let near = (0..n)
            .find(|&i| kind[i] == Kind::Fluid && x[i][0] < 0.7 * dx)
            .expect("a particle by the plane");
        let (mut q, mut w) = (quarter, whole);
        for c in [&mut q, &mut w] {
            c.x[near][0] = 0.05 * dx;
            c.momentum[near] = [-5.0 * c.mass[near], 0.0, 0.0];
        }
        for k in 1..4 {
            // The whole's reflections of it.
            let flip = [
                [true, false, false],
                [false, true, false],
                [true, true, false],
            ][k - 1];
            w.x[k * n + near] = reflect(w.x[near], flip);
            w.momentum[k * n + near] = reflect(w.momentum[near], flip);
        }
        q.rebuild().unwrap();
        w.rebuild().unwrap();
        q.step(1e-4, &slow).unwrap();
        w.step(1e-4, &slow).unwrap();
        // (Cubes: after the predictor the whole's reflections are mirror images only to
        // round-off, and faces that lie in one plane in the quarter, a particle's and its
        // image's, need not in the whole, where Γ jumps: 2 × 10⁻³, measured 3 × 10⁻⁴. Not
        // reflecting the corrector's rates of the particle that crossed puts it 10 %
        // off.)
        let tol = if kernel == Kernel::Cube { 2e-3 } else { 1e-9 };
        // k and ε on cubes: 5 × 10⁻³ (measured 3 × 10⁻³: the production reads the
        // velocity gradient, whose Γ jumps where the whole's faces are not coplanar, and
        // the log law's production goes as u_τ U_P/y).
        let tol_k = if kernel == Kernel::Cube { 5e-3 } else { 1e-9 };
        if model.is_some() {
            // The step moved k (the check above is not of numbers left as they were).
            let moved = (0..n)
                .filter(|&i| kind[i] == Kind::Fluid)
                .map(|i| (q.k[i] / turb[i][0] - 1.0).abs())
                .fold(0.0, f64::max);
            assert!(moved > 1e-3, "{kernel:?}: k moved by {moved}");
        }
        for i in 0..n {
            let flip: [bool; 3] = std::array::from_fn(|d| d < 2 && w.x[i][d] < 0.0);
            let (xw, qw) = (reflect(w.x[i], flip), reflect(w.momentum[i], flip));
            assert!(norm(sub(q.x[i], xw)) < tol * dx, "{kernel:?} x {i}");
            assert!(
                norm(sub(q.momentum[i], qw)) < tol * norm(qw).max(q.mass[i] * 1e-3),
                "{kernel:?} {model:?} q {i}: {:?} {:?}",
                q.momentum[i],
                qw
            );
            assert!(
                (q.k[i] / w.k[i] - 1.0).abs() < tol_k
                    && (q.epsilon[i] / w.epsilon[i] - 1.0).abs() < tol_k,
                "{kernel:?} {model:?} k, ε {i}: {} {} against {} {}",
                q.k[i],
                q.epsilon[i],
                w.k[i],
                w.epsilon[i]
            );
        }
    }
}

#[test]
fn the_exact_interface_velocity_keeps_a_uniform_flow_uniform_between_moving_particles() {
    // Water of uniform density moving at a uniform velocity through a jittered block
    // whose particles do not move with it (the particle-velocity correction moves them
    // apart): with the interfaces at the volumes' exact rate every interior particle's
    // mass changes as its volume does, dm_i/dt = ρ dV_i/dt (the geometric conservation
    // law; dV/dt the central difference of the volumes along the particles' motion), to
    // 10⁻⁶ of the largest (measured 2 × 10⁻⁹ on spheres, 5 × 10⁻¹⁰ on cubes); with the
    // mean ½(ẋ_i + ẋ_j) it does not (8 % and 12 % off somewhere; the test: over 10⁻²).
    let dx = 1e-3;
    let physics = Physics {
        viscosity: 0.0,
        gravity: [0.0; 3],
        ..Physics::default()
    };
    for kernel in KERNELS {
        let (x, h) = block(5, dx, 0.3, kernel);
        let n = x.len();
        let rho = physics.eos.rho0;
        let mut c = Cloud::at_rest(
            x.clone(),
            h.clone(),
            vec![Kind::Fluid; n],
            &vec![rho; n],
            kernel,
        )
        .unwrap();
        let u = [0.3, -0.2, 0.1];
        for i in 0..n {
            c.momentum[i] = u.map(|v| v * c.mass[i]);
        }
        c.shift = 0.5;
        let mut off = [0.0; 2];
        for (k, interface) in [InterfaceVelocity::Exact, InterfaceVelocity::Mean]
            .into_iter()
            .enumerate()
        {
            c.interface_velocity = interface;
            let d = rates(&c, &physics);
            let fastest = d.dx.iter().map(|v| norm(*v)).fold(0.0, f64::max);
            let delta = 1e-6 * dx / fastest;
            let volumes = |s: f64| {
                let y: Vec<V3> = (0..n)
                    .map(|i| std::array::from_fn(|e| x[i][e] + s * delta * d.dx[i][e]))
                    .collect();
                geometry_at(&y, &h, kernel, [false; 3], [None; 3])
                    .unwrap()
                    .2
                    .volume
            };
            let (up, down) = (volumes(1.0), volumes(-1.0));
            let rate: Vec<f64> = (0..n).map(|i| (up[i] - down[i]) / (2.0 * delta)).collect();
            let largest = rate.iter().fold(0.0_f64, |m, r| m.max(r.abs())) * rho;
            let interior = (0..n).filter(|&i| norm(c.geometry.boundary[i]) < 1e-9 * dx * dx);
            let mut checked = 0;
            for i in interior {
                off[k] = f64::max(off[k], (d.dm[i] - rho * rate[i]).abs() / largest);
                checked += 1;
            }
            assert!(checked >= 27, "{kernel:?}: {checked} interior particles");
        }
        assert!(
            off[0] < 1e-6,
            "{kernel:?}: exact interfaces {:e} off",
            off[0]
        );
        assert!(
            off[1] > 1e-2,
            "{kernel:?}: mean interfaces only {:e} off",
            off[1]
        );
    }
}

#[test]
fn the_consistent_reconstruction_extends_couette_flow_into_a_mirror_wall() {
    // Couette flow u_x = S (H − z) under a mirror wall whose surface is at z = H (two
    // layers of wall particles above it), on a lattice periodic along x and y: the
    // consistent reconstruction's gradient, with the wall particles' velocities the
    // extension of each particle's own (the no-slip line when laminar), reads −S in every
    // row, the wall's included (10⁻⁹), and its centroid offsets vanish on the lattice;
    // the plain gradient, the wall particles at rest, is off in the rows that see the
    // wall (measured 25 % on cubes, 28 % and 3.4 % in the two rows of spheres; the test:
    // over 2 %), reading them as u = 0 where the line is below zero.
    let dx = 1e-3;
    let (w, rows) = (5usize, 7usize);
    let height = rows as f64 * dx;
    let shear = 100.0;
    for kernel in KERNELS {
        let (mut x, mut kind) = (Vec::new(), Vec::new());
        for l in 0..rows + 2 {
            for i in 0..w {
                for j in 0..w {
                    let at = |c: usize| (c as f64 + 0.5) * dx;
                    x.push([at(i), at(j), at(l)]);
                    kind.push(if l < rows { Kind::Fluid } else { Kind::Wall });
                }
            }
        }
        let n = x.len();
        let side = w as f64 * dx;
        let mut c = Cloud::at_rest_in(
            x,
            vec![kernel.of_sphere(1.2 * dx); n],
            kind.clone(),
            &vec![998.2; n],
            kernel,
            [false; 3],
            [Some(side), Some(side), None],
        )
        .unwrap();
        c.wall_flux = WallFlux::Mirror;
        c.wall_spacing = dx;
        for i in 0..n {
            if kind[i] == Kind::Fluid {
                c.momentum[i] = [c.mass[i] * shear * (height - c.x[i][2]), 0.0, 0.0];
            }
        }
        let own = c.fields(&Physics::default()).unwrap();
        let st = extended(
            &c.images,
            (&c.x, &c.kind, &c.h),
            &own,
            (&c.neighbours, &c.geometry),
            Some(None),
        );
        let walls: Vec<Option<MirrorWall>> = st
            .sides
            .iter()
            .map(|side| {
                side.map(|(normal, nearest, _)| MirrorWall {
                    normal,
                    distance: wall_distance(nearest, dx),
                })
            })
            .collect();
        let plain: Vec<[[f64; 3]; 3]> = (0..n)
            .map(|i| velocity_gradient(i, &c.neighbours, &c.geometry, &st.f.u))
            .collect();
        let (delta, grads) = consistent_reconstruction(
            n,
            &c.images,
            (&st.x, &st.kind),
            (&c.neighbours, &c.geometry),
            (&st.f.u, &plain),
            &walls,
            |_| 1.0,
            dx,
        );
        // The rows whose kernels reach no further down than the lattice's bottom row.
        let (mut wall_row, mut checked) = (0, 0);
        for i in (0..n).filter(|&i| kind[i] == Kind::Fluid && c.x[i][2] > 3.0 * dx) {
            let g = grads[i];
            assert!(
                (g[0][2] / -shear - 1.0).abs() < 1e-9,
                "{kernel:?} particle {i} at z = {:e}: ∂u/∂z {}",
                c.x[i][2],
                g[0][2]
            );
            assert!(norm(delta[i]) < 1e-12 * dx, "{kernel:?} δ {:?}", delta[i]);
            checked += 1;
            if walls[i].is_some() {
                wall_row += 1;
                assert!(
                    (plain[i][0][2] / -shear - 1.0).abs() > 0.02,
                    "{kernel:?}: the plain gradient {} by the wall",
                    plain[i][0][2]
                );
            }
        }
        assert!(
            wall_row >= w * w && checked >= 3 * w * w,
            "{kernel:?}: {wall_row} {checked}"
        );
    }
}

#[test]
fn a_periodic_cell_moves_as_the_middle_of_tiled_copies() {
    // A jittered 5 × 5 × 4 block in a cell periodic along x and y (5 Δx), the plane z = 0
    // a symmetry plane, two layers of mirror-wall particles on top (the channel's cell),
    // against the whole it stands for: 3 × 3 tiles of the block along x and y and their
    // reflections across z = 0 (the middle tile a tile from the whole's edges, where the
    // whole is not the periodic flow: a stage's rates reach 4h, the viscous stress's).
    // Every rate of the cell's particles is the middle tile's (10⁻⁹), for both kernels,
    // laminar and with k–ε; after a step that takes a particle out of the cell (it comes
    // back at the other end), the cell's state is a doubled cell's copies' (10⁻⁹).
    let dx = 1e-3;
    let (w, layers) = (5usize, 6usize);
    let side = w as f64 * dx;
    let models = [None, Some(KEpsilon::default())];
    for (kernel, model) in KERNELS.into_iter().flat_map(|k| models.map(|m| (k, m))) {
        let mut r = jitter(7);
        let (mut x, mut kind, mut u, mut turb) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for k in 0..layers {
            for i in 0..w {
                for j in 0..w {
                    let wall = k >= layers - 2;
                    let jitter = if wall { 0.0 } else { 0.3 };
                    x.push([
                        (i as f64 + 0.5 + jitter * r()) * dx,
                        (j as f64 + 0.5 + jitter * r()) * dx,
                        (k as f64 + 0.5 + jitter * r()) * dx,
                    ]);
                    kind.push(if wall { Kind::Wall } else { Kind::Fluid });
                    u.push(if wall { [0.0; 3] } else { [r(), r(), r()] });
                    turb.push([0.02 * (1.0 + r()), 5.0 * (1.0 + r())]);
                }
            }
        }
        let n = x.len();
        let size = kernel.of_sphere(1.2 * dx);
        let rho: Vec<f64> = (0..n)
            .map(|i| 998.2 * (1.0 + 0.002 * (i % 7) as f64))
            .collect();
        let setup = |x: Vec<V3>, kind: Vec<Kind>, u: &[V3], symmetry, period| {
            let m = x.len();
            let rho: Vec<f64> = (0..m).map(|i| rho[i % n]).collect();
            let mut c =
                Cloud::at_rest_in(x, vec![size; m], kind, &rho, kernel, symmetry, period).unwrap();
            for i in 0..m {
                c.momentum[i] = u[i].map(|v| v * c.mass[i]);
                [c.k[i], c.epsilon[i]] = turb[i % n];
            }
            c.turbulence = model;
            c.wall_flux = WallFlux::Mirror;
            c.wall_spacing = dx;
            c
        };
        let cell = setup(
            x.clone(),
            kind.clone(),
            &u,
            [false, false, true],
            [Some(side), Some(side), None],
        );
        // The whole: the middle tile first (the cell's numbering), then the others.
        let tiles: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
            .chain(
                (0..9)
                    .map(|t| ((t % 3) as f64 - 1.0, (t / 3) as f64 - 1.0))
                    .filter(|&t| t != (0.0, 0.0)),
            )
            .collect();
        let (mut xw, mut kw, mut uw) = (Vec::new(), Vec::new(), Vec::new());
        for flip in [false, true] {
            for &(a, b) in &tiles {
                let f = [false, false, flip];
                xw.extend(x.iter().map(|p| {
                    let q = reflect(*p, f);
                    [q[0] + a * side, q[1] + b * side, q[2]]
                }));
                kw.extend_from_slice(&kind);
                uw.extend(u.iter().map(|v| reflect(*v, f)));
            }
        }
        assert_eq!(xw.len(), 18 * n);
        let whole = setup(xw, kw, &uw, [false; 3], [None; 3]);
        assert!(cell.images.len() > n, "{}", cell.images.len());
        let physics = Physics {
            mach_ref: 0.1,
            viscosity: if model.is_some() { 1e-3 } else { 0.05 },
            ..Physics::default()
        };
        let (dc, dw) = (rates(&cell, &physics), rates(&whole, &physics));
        let scale_m: f64 = dw.dm.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let scale_q: f64 = dw.dq.iter().map(|v| norm(*v)).fold(0.0, f64::max);
        for i in 0..n {
            assert!(
                (cell.mass[i] / whole.mass[i] - 1.0).abs() < 1e-12,
                "{kernel:?} m {i}"
            );
            assert!(
                (dc.dm[i] - dw.dm[i]).abs() < 1e-9 * scale_m,
                "{kernel:?} {model:?} dm {i}: {} {}",
                dc.dm[i],
                dw.dm[i]
            );
            assert!(
                norm(sub(dc.dq[i], dw.dq[i])) < 1e-9 * scale_q,
                "{kernel:?} {model:?} dq {i}: {:?} {:?}",
                dc.dq[i],
                dw.dq[i]
            );
        }
        // The wall force is the tile's (the whole's wall particles of the middle tile).
        let tile: V3 = (0..n).fold([0.0; 3], |s, i| {
            std::array::from_fn(|d| s[d] + dw.wall_load[i][d])
        });
        assert!(
            norm(sub(dc.wall_force, tile)) < 1e-9 * scale_q * n as f64,
            "{kernel:?} {model:?} wall force {:?} against {tile:?}",
            dc.wall_force
        );
        // A step that takes a fluid particle by the end x = L out of the cell (0.02 Δx
        // from it at +2 m/s for 0.1 ms, sound at 2 m/s; it comes back at x = 0), against
        // a cell twice as long and wide holding 2 × 2 copies (periodic too: the tiles'
        // whole is not the periodic flow over a step's two stages, whose reach is 8h).
        let slow = Physics {
            eos: Tait::water(2.0),
            ..physics
        };
        let near = (0..n)
            .find(|&i| kind[i] == Kind::Fluid && x[i][0] > side - 0.8 * dx)
            .expect("a particle by the end");
        let mut xm = x.clone();
        xm[near][0] = side - 0.02 * dx;
        let mut um = u.clone();
        um[near] = [2.0, 0.0, 0.0];
        let copies = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
        let (mut xd, mut kd, mut ud) = (Vec::new(), Vec::new(), Vec::new());
        for (a, b) in copies {
            xd.extend(xm.iter().map(|p| [p[0] + a * side, p[1] + b * side, p[2]]));
            kd.extend_from_slice(&kind);
            ud.extend_from_slice(&um);
        }
        let period = |l: f64| [Some(l), Some(l), None];
        let mut c = setup(xm, kind.clone(), &um, [false, false, true], period(side));
        let mut d = setup(xd, kd, &ud, [false, false, true], period(2.0 * side));
        c.step(1e-4, &slow).unwrap();
        d.step(1e-4, &slow).unwrap();
        assert!(
            c.x[near][0] < 0.5 * dx,
            "{kernel:?}: {:?} did not wrap",
            c.x[near]
        );
        assert!(
            d.x[near][0] > side && d.x[3 * n + near][0] < 0.5 * dx,
            "{kernel:?}: the copies crossed as they should not"
        );
        for copy in 0..4 {
            for i in 0..n {
                let k = copy * n + i;
                let p: V3 = std::array::from_fn(|e| {
                    if e < 2 {
                        d.x[k][e].rem_euclid(side)
                    } else {
                        d.x[k][e]
                    }
                });
                let near_end = |v: f64| v.min(side - v) < 1e-9 * dx;
                let off = norm(sub(c.x[i], p));
                assert!(
                    off < 1e-12 * dx || (near_end(c.x[i][0]) && near_end(p[0])),
                    "{kernel:?} x {i} copy {copy}: {:?} {:?}",
                    c.x[i],
                    p
                );
                let q = d.momentum[k];
                assert!(
                    norm(sub(c.momentum[i], q)) < 1e-9 * norm(q).max(c.mass[i] * 1e-3),
                    "{kernel:?} {model:?} q {i} copy {copy}: {:?} {:?}",
                    c.momentum[i],
                    q
                );
                assert!(
                    (c.k[i] - d.k[k]).abs() <= 1e-9 * c.k[i]
                        && (c.epsilon[i] - d.epsilon[k]).abs() <= 1e-9 * c.epsilon[i],
                    "{kernel:?} {model:?} k, ε {i} copy {copy}"
                );
            }
        }
    }
}

#[test]
fn a_cell_that_is_not_one_is_refused_by_name() {
    let dx = 1e-3;
    let (x, h) = block(4, dx, 0.0, Kernel::Cube);
    let x: Vec<V3> = x.iter().map(|p| p.map(|v| v + 0.5 * dx)).collect();
    let n = x.len();
    let make = |x: Vec<V3>, symmetry, period| {
        Cloud::at_rest_in(
            x,
            h.clone(),
            vec![Kind::Fluid; n],
            &vec![998.2; n],
            Kernel::Cube,
            symmetry,
            period,
        )
    };
    let side = 4.0 * dx;
    assert!(make(x.clone(), [false; 3], [Some(side), None, None]).is_ok());
    let both = make(x.clone(), [true, false, false], [Some(side), None, None]);
    assert!(
        matches!(&both, Err(StepError::Cell(m)) if m.contains("both periodic and a symmetry")),
        "{both:?}"
    );
    let short = make(x.clone(), [false; 3], [None, Some(3.0 * dx), None]);
    assert!(
        matches!(&short, Err(StepError::Cell(m)) if m.contains("four kernel sizes")),
        "{short:?}"
    );
    let mut out = x.clone();
    out[5][0] = side;
    let outside = make(out, [false; 3], [Some(side), None, None]);
    assert!(
        matches!(outside, Err(StepError::Broken { i: 5, what, .. }) if what.contains("periodic")),
    );
    // Particles fixed in 3-D are not built.
    let mut c = make(x, [false; 3], [Some(side), None, None]).unwrap();
    c.motion = Motion::Fixed;
    assert!(matches!(
        c.step(1e-7, &Physics::default()),
        Err(StepError::NotSupported(_))
    ));
}

#[test]
fn k_and_epsilon_of_water_at_rest_decay_as_homogeneous_turbulence() {
    // Water at rest with uniform k0, ε0: no production, no diffusion, and the model's
    // dk/dt = −ε, dε/dt = −C₂ε ε²/k give k = k0 (1 + (C₂ε − 1) ε0 t/k0)^(−1/(C₂ε − 1)).
    // Over 2 k0/ε0 in 400 steps (the sinks implicit: first order), within 1 %, on both
    // kernels; ε by the same law, ε = ε0 (k/k0)^C₂ε.
    let dx = 1e-3;
    let physics = Physics {
        gravity: [0.0; 3],
        ..Physics::default()
    };
    let model = KEpsilon::default();
    let (k0, e0) = (1e-2, 1e2);
    for kernel in KERNELS {
        let (x, h) = block(4, dx, 0.0, kernel);
        let n = x.len();
        let mut c = Cloud::at_rest(x, h, vec![Kind::Fluid; n], &vec![998.2; n], kernel).unwrap();
        c.turbulence = Some(model);
        // The eddy viscosity sets the stable step when it is large: k = 1, ε = 10⁻³ make
        // μ_t = ρ C_μ k²/ε ≈ 9 × 10⁴ Pa s, the step CFL ρh²/(2(μ + μ_t)).
        c.k = vec![1.0; n];
        c.epsilon = vec![1e-3; n];
        let (dt, by) = c.limiting_step(&physics, 0.25).unwrap();
        let mu = physics.viscosity + 998.2 * model.c_mu / 1e-3;
        let expect = 0.25 * 0.5 * 998.2 * c.h[0] * c.h[0] / mu;
        assert!(by.is_some_and(|b| b.viscous), "{kernel:?}: {by:?}");
        assert!(
            (dt / expect - 1.0).abs() < 1e-9,
            "{kernel:?}: {dt} against {expect}"
        );
        c.k = vec![k0; n];
        c.epsilon = vec![e0; n];
        let t_end = 2.0 * k0 / e0;
        let steps = 400;
        for _ in 0..steps {
            c.step(t_end / steps as f64, &physics).unwrap();
        }
        let c2 = model.c2;
        let k = k0 * (1.0 + (c2 - 1.0) * e0 * t_end / k0).powf(-1.0 / (c2 - 1.0));
        let e = e0 * (k / k0).powf(c2);
        for i in 0..n {
            assert!(
                (c.k[i] / k - 1.0).abs() < 0.01,
                "{kernel:?} k {} against {k}",
                c.k[i]
            );
            assert!(
                (c.epsilon[i] / e - 1.0).abs() < 0.02,
                "{kernel:?} ε {} against {e}",
                c.epsilon[i]
            );
            let speed = norm(c.momentum[i]) / c.mass[i];
            assert!(
                speed < 1e-9,
                "{kernel:?}: water at rest moved at {speed} m/s"
            );
        }
    }
}

#[test]
fn water_sliding_over_a_mirror_wall_feels_the_log_laws_stress() {
    // Water sliding at U = 1 m/s along x over a mirror wall (two layers of wall particles
    // under z = 0, spacing Δx = 1 mm, 8 × 8 columns), k = 0.01 m²/s² everywhere, ε so
    // large that the water's own μ_t vanishes: what k–ε adds to the force on a fluid
    // particle next to the wall (away from the block's sides, whose wall normal tilts)
    // is the wall's traction less the laminar one, (τ_w − μU/y) over the particle's wall
    // faces' share Σ Γ_ij · n, τ_w the standard wall function's ρ u_τ κ U/ln(E y*),
    // u_τ = C_μ^¼ k^½, y* = u_τ y/ν, y the distance to the nearest wall particle less
    // Δx/2 (to 10⁻⁸; y⁺ = 27 and 82, the log layer, where τ_w is 2 and 5 times μU/y).
    let dx = 1e-3;
    let physics = Physics {
        gravity: [0.0; 3],
        ..Physics::default()
    };
    let model = KEpsilon::default();
    let (u, k) = (1.0, 1e-2);
    for kernel in KERNELS {
        let (mut x, mut kind) = (Vec::new(), Vec::new());
        for l in 0..6 {
            for i in 0..8 {
                for j in 0..8 {
                    x.push([i as f64 * dx, j as f64 * dx, (l as f64 - 1.5) * dx]);
                    kind.push(if l < 2 { Kind::Wall } else { Kind::Fluid });
                }
            }
        }
        let n = x.len();
        let h = vec![kernel.of_sphere(1.2 * dx); n];
        let mut c = Cloud::at_rest(x, h, kind.clone(), &vec![998.2; n], kernel).unwrap();
        c.wall_flux = WallFlux::Mirror;
        c.wall_spacing = dx;
        c.turbulence = Some(model);
        for i in 0..n {
            if kind[i] == Kind::Fluid {
                c.momentum[i] = [u * c.mass[i], 0.0, 0.0];
            }
            c.k[i] = k;
            c.epsilon[i] = 1e300;
        }
        // The columns 3 and 4 in x and y: every kernel that reaches them is in the block.
        let inside = |p: V3| (0..2).all(|d| (2.5 * dx..4.5 * dx).contains(&p[d]));
        let d = rates(&c, &physics);
        let mut lam = c.clone();
        lam.turbulence = None;
        let dl = rates(&lam, &physics);
        let (nb, g) = (&c.neighbours, &c.geometry);
        let mut checked = 0;
        for i in (0..n).filter(|&i| kind[i] == Kind::Fluid && inside(c.x[i])) {
            let mut share = 0.0;
            let mut nearest = f64::INFINITY;
            for (&j, gij) in nb
                .row(i)
                .iter()
                .zip(&g.gamma[nb.offset[i]..nb.offset[i + 1]])
            {
                if kind[j as usize] == Kind::Wall {
                    share += -gij[2];
                    nearest = nearest.min(norm(sub(c.x[j as usize], c.x[i])));
                }
            }
            if share == 0.0 {
                continue;
            }
            let y = nearest - 0.5 * dx;
            let u_tau = model.c_mu.powf(0.25) * k.sqrt();
            let y_star = u_tau * y / (physics.viscosity / 998.2);
            assert!(
                y_star > 11.53,
                "{kernel:?}: y* {y_star} not in the log layer"
            );
            let tau = 998.2 * u_tau * model.kappa * u / (model.e * y_star).ln();
            let laminar = physics.viscosity * u / y;
            assert!(
                tau > 1.5 * laminar,
                "{kernel:?}: τ_w {tau} Pa, μU/y {laminar} Pa"
            );
            let expected = -(tau - laminar) * share;
            let added = d.dq[i][0] - dl.dq[i][0];
            assert!(
                (added / expected - 1.0).abs() < 1e-8,
                "{kernel:?} particle {i} at {:?}: k–ε adds {added} N against τ_w's {expected} N",
                c.x[i]
            );
            checked += 1;
        }
        // Four columns: one row of cubes (reach 1.93 Δx), two of spheres (2.4 Δx).
        let rows = if kernel == Kernel::Cube { 1 } else { 2 };
        assert_eq!(
            checked,
            4 * rows,
            "{kernel:?}: {checked} particles next to the wall"
        );
    }
}

#[test]
fn a_stream_along_a_plane_mirror_wall_is_dragged_only_by_a_tilted_normal() {
    // Inviscid water streaming at U = 1 m/s along x under a mirror wall (two layers of
    // wall particles above z = 4Δx) in a cell periodic along x and y (5Δx) on a symmetry
    // plane, the fluid particles jittered by up to ±0.2 Δx along x (three seeds), moving
    // with the water; the velocity diffusion on the raw jump (nil between the fluid
    // particles: a reconstructed one reads the wall particles at rest). With the wall's
    // normal its plane's (`Cloud::wall_plane`) no fluid particle feels a force (10⁻¹² of
    // ρ a U Δx²; measured 1.6 × 10⁻¹⁵): nothing approaches the wall. With Σ Γ_ij over the
    // wall neighbours the normal tilts, the sliding particles approach the wall along it
    // and the mirror's Riemann problem pushes them back along the tilt: the stream is
    // dragged at every seed (measured over ten seeds: 0.3–1.1 × 10⁻³ N on spheres,
    // 7–16 × 10⁻³ N on cubes; the test asks for 10⁻³ ρ a U Δx², 10⁻⁴ N).
    let dx = 1e-3;
    let physics = Physics {
        gravity: [0.0; 3],
        viscosity: 0.0,
        velocity_jump: VelocityJump::Raw,
        ..Physics::default()
    };
    let scale = 998.2 * 100.0 * 1.0 * dx * dx;
    for (kernel, seed) in KERNELS
        .into_iter()
        .flat_map(|k| (1..4).map(move |s| (k, s)))
    {
        let (mut x, mut kind) = (Vec::new(), Vec::new());
        let mut r = jitter(seed);
        for l in 0..6 {
            for i in 0..5 {
                for j in 0..5 {
                    let off = if l < 4 { 0.4 * r() * dx } else { 0.0 };
                    let at = |c: usize| (c as f64 + 0.5) * dx;
                    x.push([at(i) + off, at(j), at(l)]);
                    kind.push(if l < 4 { Kind::Fluid } else { Kind::Wall });
                }
            }
        }
        let n = x.len();
        let side = 5.0 * dx;
        let mut c = Cloud::at_rest_in(
            x,
            vec![kernel.of_sphere(1.2 * dx); n],
            kind.clone(),
            &vec![998.2; n],
            kernel,
            [false, false, true],
            [Some(side), Some(side), None],
        )
        .unwrap();
        c.wall_flux = WallFlux::Mirror;
        c.wall_spacing = dx;
        for i in 0..n {
            if kind[i] == Kind::Fluid {
                c.momentum[i] = [c.mass[i], 0.0, 0.0];
            }
        }
        // The stream's x force and the largest force on a fluid particle, N.
        let forces = |c: &Cloud| -> (f64, f64) {
            let d = rates(c, &physics);
            let fluid = (0..n).filter(|&i| kind[i] == Kind::Fluid);
            let largest = fluid.clone().map(|i| norm(d.dq[i])).fold(0.0, f64::max);
            (fluid.map(|i| d.dq[i][0]).sum::<f64>(), largest)
        };
        c.wall_plane = Some([0.0, 0.0, 1.0]);
        let (_, largest) = forces(&c);
        assert!(
            largest < 1e-12 * scale,
            "{kernel:?} seed {seed}: a force of {largest:e} N with the plane's normal"
        );
        c.wall_plane = None;
        let (drag, _) = forces(&c);
        assert!(
            drag < -1e-3 * scale,
            "{kernel:?} seed {seed}: the tilted normal's drag {drag:e} N"
        );
    }
}
