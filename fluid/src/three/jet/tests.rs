use super::*;
use fvpm::Method;

#[test]
fn the_3d_jet_refuses_what_it_does_not_build() {
    let k = JetSpec {
        per_diameter: 8,
        surface_shift: crate::axisym::solver::SurfaceShift::Tangential,
        ..JetSpec::default()
    };
    let e = run(&k, Method::Exact, 1e-3, 0.02, |_, _| {});
    assert!(matches!(e, Err(JetError::NotSupported(_))), "{e:?}");
    let bad = JetSpec {
        per_diameter: 2,
        ..JetSpec::default()
    };
    assert!(matches!(
        run(&bad, Method::Exact, 1e-3, 0.02, |_, _| {}),
        Err(JetError::Spec(_))
    ));
}

#[test]
fn the_nominal_inlet_carries_the_jets_mass_flux() {
    // At 8 per diameter the columns are chosen and spaced so that the resolved jet's
    // radius is r0 to 10⁻⁵ (the secant's tolerance).
    let spec = JetSpec {
        per_diameter: 8,
        ..JetSpec::default()
    };
    let dx = 2.0 * spec.radius / 8.0;
    let h = spec.kernel_ratio * dx;
    let (c, m) = inlet(&spec, dx, h, 998.2, Method::Exact.into()).unwrap();
    let resolved = (m.iter().sum::<f64>() / (dx * 998.2 * PI)).sqrt();
    assert!(
        (resolved / spec.radius - 1.0).abs() < 1e-5,
        "{resolved} with {} columns",
        c.len()
    );
    // Symmetric about the axis: the columns' centroid on it.
    let cx: f64 = c.iter().map(|p| p[0]).sum::<f64>();
    let cy: f64 = c.iter().map(|p| p[1]).sum::<f64>();
    assert!(cx.abs() < 1e-12 && cy.abs() < 1e-12);
}

#[test]
fn the_plate_pressure_and_the_azimuthal_average_read_a_known_field() {
    // Two layers of wall particles on the lattice out to 1 mm and four layers of water
    // over 0.8 mm of it. Each wall particle carrying half of 1000 Pa × Δx² toward the
    // plate: every ring reads 1000 Pa. Water moving radially outward at 3 m/s and down at
    // 1 m/s everywhere: every node the water covers off the plate and the axis reads
    // (u_r, u_z) = (3, −1) m/s to round-off.
    let dx = 1e-4;
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for p in disc(1e-3, dx) {
        for w in 0..2 {
            x.push([p[0], p[1], -(w as f64 + 0.5) * dx]);
            kind.push(Kind::Wall);
        }
    }
    for p in disc(8e-4, dx) {
        for l in 0..4 {
            x.push([p[0], p[1], (l as f64 + 0.5) * dx]);
            kind.push(Kind::Fluid);
        }
    }
    let n = x.len();
    let mut c = Cloud::at_rest(x, vec![1.2 * dx; n], kind, &vec![998.2; n], Method::Exact).unwrap();
    c.wall_spacing = dx;
    for i in 0..n {
        if c.kind[i] == Kind::Wall {
            c.wall_load[i] = [0.0, 0.0, -0.5 * 1000.0 * dx * dx];
        }
    }
    let plate = plate_pressure(&c, dx);
    assert!(plate.len() >= 10, "{}", plate.len());
    for (r, p) in &plate {
        assert!((p - 1000.0).abs() < 1e-9, "{r}: {p}");
    }
    let u: Vec<V3> =
        c.x.iter()
            .map(|p| {
                let r = p[0].hypot(p[1]);
                [3.0 * p[0] / r, 3.0 * p[1] / r, -1.0]
            })
            .collect();
    let f = super::super::solver::Fields {
        rho: vec![998.2; n],
        p: vec![0.0; n],
        u,
        a: vec![100.0; n],
    };
    let mut averager = Averager::new(dx, 6e-4, 3e-4);
    averager.add_3d(&c, &f);
    let field = averager.field();
    let mut checked = 0;
    for j in 1..field.z.len() {
        for i in 1..field.r.len() {
            let k = field.index(i, j);
            if field.liquid_fraction[k] > 0.0 {
                let [ur, uz] = field.velocity[k];
                assert!(
                    (ur - 3.0).abs() < 1e-12 && (uz + 1.0).abs() < 1e-12,
                    "{i} {j}: {ur} {uz}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 18, "{checked}");
    // The plate's row carries the wall's pressure.
    assert!((field.pressure[field.index(3, 0)] - 1000.0).abs() < 1e-9);
    // A radial velocity growing with r, u_r = a r: weighted by 1/r, each ring's 2πr/Δx
    // particles count as one, so the nodes 3–6 spacings from the axis read a r on the
    // mean within 0.5 % and each within the lattice's discreteness, 3 % (measured: 1.001
    // on the mean, 0.975–1.026; unweighted 1.023 on the mean, 1.003–1.043, the bias
    // (h²/4r) ∂u_r/∂r of the r-weighted mean).
    let a = 4000.0;
    let f = super::super::solver::Fields {
        u: c.x.iter().map(|p| [a * p[0], a * p[1], 0.0]).collect(),
        ..f
    };
    let mut averager = Averager::new(dx, 6e-4, 3e-4);
    averager.add_3d(&c, &f);
    let field = averager.field();
    let (mut worst, mut sum, mut nodes) = (0.0f64, 0.0, 0.0);
    for j in 1..3 {
        for i in 3..=6 {
            let ratio = field.velocity[field.index(i, j)][0] / (a * field.r[i]);
            worst = worst.max((ratio - 1.0).abs());
            sum += ratio;
            nodes += 1.0;
        }
    }
    let mean = sum / nodes;
    eprintln!(
        "u_r = a r over 3–6 spacings from the axis: {mean:.4} on the mean, each within {worst:.3e}"
    );
    assert!((mean - 1.0).abs() < 0.005 && worst < 0.03, "{mean} {worst}");
}

#[test]
fn the_pipe_profile_holds_in_3d() {
    // The axisymmetric jet's profiles by each column's radius. At 16 per diameter, the
    // 1/7 law: bulk (mass-weighted) mean C0 exactly, so the mass flux is the uniform
    // jet's; the centre faster than C0, the edge slower; the momentum flux above ρQC0 by
    // about the continuous profile's 2 % (β = 1.020 for n = 7); columns at one radius at
    // one speed. With k–ε, pipe flow's k and ε on every column. (`Developed` takes the
    // periodic pipe's rows by the same radii, as the axisymmetric jet's test checks: a
    // pipe run of its own here would add a minute to the suite.)
    let rho0 = 998.2;
    let model = crate::axisym::turbulence::KEpsilon::default();
    let spec = JetSpec {
        per_diameter: 16,
        inlet_profile: InletProfile::Pipe { exponent: 7.0 },
        turbulence: Some(model),
        ..JetSpec::default()
    };
    let dx = 2.0 * spec.radius / 16.0;
    let h = Kernel::Cube.of_sphere(spec.kernel_ratio * dx);
    let (c, m) = inlet(&spec, dx, h, rho0, Kernel::Cube).unwrap();
    let (u, t) = inlet_state(&spec, &c, &m, rho0).unwrap();
    let (mu, mm): (f64, f64) = (m.iter().zip(&u).map(|(m, u)| m * u).sum(), m.iter().sum());
    assert!((mu / mm / spec.speed - 1.0).abs() < 1e-12);
    let r: Vec<f64> = c.iter().map(|p| p[0].hypot(p[1])).collect();
    let (inner, outer) = (
        (0..c.len()).min_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap(),
        (0..c.len()).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap(),
    );
    assert!(
        u[inner] > 1.1 * spec.speed && u[outer] < 0.85 * spec.speed,
        "{} {}",
        u[inner],
        u[outer]
    );
    let beta = m.iter().zip(&u).map(|(m, u)| m * u * u).sum::<f64>() / (mu * spec.speed);
    assert!(beta > 1.005 && beta < 1.035, "{beta}");
    for a in 0..c.len() {
        for b in 0..c.len() {
            if (r[a] - r[b]).abs() < 1e-12 * spec.radius {
                assert!((u[a] - u[b]).abs() < 1e-12 * spec.speed);
            }
        }
    }
    let pipe = model.pipe_inlet(spec.speed, 2.0 * spec.radius, spec.viscosity / rho0);
    assert!(t.iter().all(|&k| k == pipe), "{:?}", t[0]);
    // Uniform and laminar: C0 and no turbulence on every column.
    let flat = JetSpec {
        inlet_profile: InletProfile::Uniform,
        turbulence: None,
        ..spec
    };
    let (u, t) = inlet_state(&flat, &c, &m, rho0).unwrap();
    assert!(u.iter().all(|&v| v == spec.speed) && t.iter().all(|&k| k == [0.0; 2]));
}
