use super::*;

#[test]
fn bad_jets_are_refused_naming_the_parameter() {
    for (spec, words) in [
        (
            JetSpec {
                per_diameter: 2,
                ..JetSpec::default()
            },
            "the range is 4–128",
        ),
        (
            JetSpec {
                plate_radius: 1e-3,
                ..JetSpec::default()
            },
            "must exceed the jet radius",
        ),
        (
            JetSpec {
                sound_over_speed: 3.0,
                ..JetSpec::default()
            },
            "not weakly compressible",
        ),
        (
            JetSpec {
                shift_over_speed: -0.1,
                ..JetSpec::default()
            },
            "particle-velocity correction",
        ),
        (
            JetSpec {
                velocity_diffusion: 1.5,
                ..JetSpec::default()
            },
            "velocity diffusion K_u = 1.5",
        ),
        (
            JetSpec {
                speed: f64::NAN,
                ..JetSpec::default()
            },
            "speed = NaN",
        ),
        (
            JetSpec {
                pressure_floor: f64::NAN,
                ..JetSpec::default()
            },
            "pressure floor NaN Pa",
        ),
        (
            JetSpec {
                window_over_transit: 0.0,
                ..JetSpec::default()
            },
            "window over transit = 0",
        ),
    ] {
        let e = run(&spec, 1e-3, 0.02, |_, _| {}).unwrap_err();
        assert!(
            matches!(e, JetError::Spec(_)) && e.to_string().contains(words),
            "{e}"
        );
    }
}

#[test]
fn a_jet_stopped_before_its_windows_settle_is_a_typed_not_steady() {
    // 4 per diameter for 2.5 ms (two transit windows of 1 ms close): too short to be
    // judged steady (that needs two calm windows after two transits), so a typed
    // NotSteady, with every closed window reported.
    let spec = JetSpec {
        per_diameter: 4,
        window_over_transit: 1.0,
        ..JetSpec::default()
    };
    let mut windows = Vec::new();
    let e = run(&spec, 2.5e-3, 0.02, |w, c| {
        windows.push((*w, c.x.len()));
    })
    .unwrap_err();
    match e {
        JetError::NotSteady { simulated, .. } => assert!(simulated > 2.5e-3, "{simulated}"),
        other => panic!("{other}"),
    }
    assert_eq!(windows.len(), 2, "{windows:?}");
    for (w, n) in &windows {
        assert_eq!(w.particles, *n);
        // The jet has reached the plate (it starts 2.5 mm above it at 10 m/s).
        assert!(
            w.plate_force_n.is_finite() && w.plate_force_n > 0.0,
            "{w:?}"
        );
    }
}

#[test]
fn the_jet_at_8_per_diameter_turns_its_momentum_flux_on_the_plate() {
    // The defaults at 8 per diameter (README: 6 s on two threads): steady by 4 ms, and
    // the plate takes the jet's momentum flux ρQC0 within 3 % (a jet turned parallel to
    // the plate gives it all; measured 0.985 over the plate, r ≤ 5 mm — the wall past it
    // carries 3 % more where the film's edge meets the outlet), and the water's momentum
    // balance closes within 0.5 % of it (measured 0.1 %). The stagnation pressure on the plate (its
    // load on the innermost wall column, r < 0.375 mm here) is ½ρC0² within 5 %
    // (measured 1.007; the fluid particles by the centre read 0.74). The film (the water's
    // depth) is pinned as measured at this resolution, 1.6 times the inviscid r0²/(2r)
    // at r = 3.0 and 4.5 mm (it was 3–5 times with the velocity diffusion on the raw
    // jump and the mirror wall's no-slip image in its Riemann problem).
    let spec = JetSpec {
        per_diameter: 8,
        ..JetSpec::default()
    };
    let r = run(&spec, 4e-3, 0.02, |_, _| {}).unwrap();
    // The inlet's columns put the jet's edge at r0: ρQC0 is the scene's, ρπr0²C0².
    assert!((r.resolved_radius_m / spec.radius - 1.0).abs() < 1e-4);
    let rho_q_c0 = 998.2 * std::f64::consts::PI * (spec.radius * spec.speed).powi(2);
    assert!((r.momentum_flux_n / rho_q_c0 - 1.0).abs() < 1e-3);
    let force = r.plate_force_n / rho_q_c0;
    assert!((force - 1.0).abs() < 0.03, "plate force {force} ρQC0");
    let b = r.budget;
    assert!(
        b.residual_n.abs() < 5e-3 * r.plate_force_n && b.plate_n == r.plate_force_n,
        "{b:?}"
    );
    let half = 0.5 * 998.2 * spec.speed * spec.speed;
    let stagnation = r.stagnation_pressure_pa / half;
    let fluid = r.centre_fluid_pressure_pa / half;
    assert!(
        (fluid - 0.74).abs() < 0.05,
        "the fluid by the centre {fluid} ½ρC0²"
    );
    assert!(
        (stagnation - 1.0).abs() < 0.05,
        "stagnation {stagnation} ½ρC0²"
    );
    for at in [3.0e-3, 4.5e-3] {
        let f = &r.film_thickness_m;
        let k = f.iter().position(|p| p[0] >= at).unwrap();
        let (a, b) = (f[k - 1], f[k]);
        let h = a[1] + (b[1] - a[1]) * (at - a[0]) / (b[0] - a[0]);
        let ratio = h / (spec.radius * spec.radius / (2.0 * at));
        assert!(
            (ratio - 1.6).abs() < 0.2,
            "film at {at} m: {ratio} of inviscid"
        );
    }
    assert!(r.steady_at_s <= 4e-3, "{}", r.steady_at_s);
}

#[test]
fn the_inlet_carries_the_scenes_jet_at_every_resolution() {
    // Nominal width: the columns' spacing makes the inlet's mass flux at ρ0 that of a
    // jet of radius r0 (to 10⁻⁵ of r0), within 0.7–1.5 spacings; the former width (one
    // spacing apart across r ≤ r0) is a kernel radius less half a spacing wider, within
    // the scalloped edge's 0.1 spacing.
    let rho0 = JetSpec::default().physics().eos.rho0;
    for n in [4, 8, 12, 16, 32] {
        for width in [InletWidth::Nominal, InletWidth::Particles] {
            let spec = JetSpec {
                per_diameter: n,
                inlet_width: width,
                ..JetSpec::default()
            };
            let dx = 2.0 * spec.radius / n as f64;
            let h = spec.kernel_ratio * dx;
            let c = inlet_columns(&spec, dx, h).unwrap();
            let m = ring_masses(&c, dx, h, rho0).unwrap();
            let r = (TAU * m.iter().sum::<f64>() / (dx * rho0 * std::f64::consts::PI)).sqrt();
            match width {
                InletWidth::Nominal => {
                    assert!((r / spec.radius - 1.0).abs() < 1e-5, "{n}: {r}");
                    if c.len() > 1 {
                        let s = c[1] - c[0];
                        assert!((0.7 * dx..=1.5 * dx).contains(&s), "{n}: {}", s / dx);
                    } else {
                        assert!(c[0] < h, "{n}: {}", c[0] / dx);
                    }
                }
                InletWidth::Particles => {
                    let wider = (r - spec.radius) / dx;
                    assert!(
                        (wider - (spec.kernel_ratio - 0.5)).abs() < 0.1,
                        "{n}: {wider}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_pipe_profile_keeps_the_bulk_speed_and_carries_more_momentum() {
    // (1 − r/r0)^(1/7) on 15 columns: bulk (mass-weighted) mean C0 exactly, the centre
    // faster than C0 and the edge slower, and a momentum flux above ρQC0 by about the
    // continuous profile's 2 % (β = (n+1)(2n+1)²/(4n²(n+2)) = 1.020 for n = 7).
    let spec = JetSpec {
        per_diameter: 32,
        inlet_profile: InletProfile::Pipe { exponent: 7.0 },
        ..JetSpec::default()
    };
    let dx = 2.0 * spec.radius / 32.0;
    let h = spec.kernel_ratio * dx;
    let c = inlet_columns(&spec, dx, h).unwrap();
    let m = ring_masses(&c, dx, h, spec.physics().eos.rho0).unwrap();
    let u = inlet_speeds(&spec, &c, &m, None);
    assert!((dot(&m, &u) / m.iter().sum::<f64>() / spec.speed - 1.0).abs() < 1e-12);
    assert!(
        u[0] > 1.1 * spec.speed && *u.last().unwrap() < 0.85 * spec.speed,
        "{u:?}"
    );
    let beta = m.iter().zip(&u).map(|(m, u)| m * u * u).sum::<f64>() / (dot(&m, &u) * spec.speed);
    assert!(beta > 1.005 && beta < 1.035, "{beta}");
    let e = run(
        &JetSpec {
            inlet_profile: InletProfile::Pipe { exponent: 0.5 },
            ..spec
        },
        1e-3,
        0.02,
        |_, _| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("exponent"), "{e}");
}

#[test]
fn the_developed_inlet_is_the_periodic_pipes_flow() {
    // At 8 per diameter (the pipe at 4 per radius, k–ε, Re = 3 × 10⁴): bulk mean C0
    // exactly, the centre faster than C0 and the edge slower but fuller than the 1/7
    // law's (the log law's wall layer), k highest by the wall, ε too.
    let spec = JetSpec {
        per_diameter: 8,
        turbulence: Some(crate::axisym::turbulence::KEpsilon::default()),
        inlet_profile: InletProfile::Developed,
        ..JetSpec::default()
    };
    let dx = 2.0 * spec.radius / 8.0;
    let h = spec.kernel_ratio * dx;
    let c = inlet_columns(&spec, dx, h).unwrap();
    let m = ring_masses(&c, dx, h, spec.physics().eos.rho0).unwrap();
    let d = developed_inlet(&spec, &c).unwrap();
    let u = inlet_speeds(&spec, &c, &m, Some(&d));
    let power = inlet_speeds(
        &JetSpec {
            inlet_profile: InletProfile::Pipe { exponent: 7.0 },
            ..spec
        },
        &c,
        &m,
        None,
    );
    eprintln!("developed inlet at {c:?} m: {u:?} m/s (1/7 law {power:?}), k, ε {d:?}");
    assert!((dot(&m, &u) / m.iter().sum::<f64>() / spec.speed - 1.0).abs() < 1e-12);
    let last = c.len() - 1;
    assert!(u[0] > 1.05 * spec.speed && u[last] < spec.speed, "{u:?}");
    assert!(u[last] > power[last], "{u:?} against {power:?}");
    assert!(d[last].1 > d[0].1 && d[last].2 > d[0].2, "{d:?}");
    // Laminar: the parabola, bulk C0, no turbulence.
    let laminar = JetSpec {
        turbulence: None,
        ..spec
    };
    let d = developed_inlet(&laminar, &c).unwrap();
    let u = inlet_speeds(&laminar, &c, &m, Some(&d));
    assert!((dot(&m, &u) / m.iter().sum::<f64>() / spec.speed - 1.0).abs() < 1e-12);
    for (k, &r) in c.iter().enumerate() {
        let shape = 1.0 - (r / spec.radius).powi(2);
        assert!((u[k] / u[0] - shape / d[0].0).abs() < 1e-12 && d[k].1 == 0.0);
    }
}

#[test]
fn the_outlet_takes_only_a_particle_whose_viscous_step_undercuts_the_acoustic() {
    // The threshold ρ* = 2μ/(h a0): at 64 per diameter (h = 56 µm) 3.5 × 10⁻⁴ ρ0, below
    // the "0.000 ρ0" the particles that set the short steps read; a surface particle
    // (0.5 ρ0) or the axis column's exposed one at 32 per diameter (~0.002 ρ0) stays.
    let spec = JetSpec::default();
    let physics = spec.physics();
    let (rho0, a0, mu) = (physics.eos.rho0, physics.eos.a0, physics.viscosity);
    let h = |n: f64| spec.kernel_ratio * 2.0 * spec.radius / n;
    let star = 2.0 * mu / (h(64.0) * a0);
    assert!((star / rho0 - 3.5e-4).abs() < 0.2e-4, "{}", star / rho0);
    assert!(left_alone(0.99 * star, h(64.0), &physics));
    assert!(!left_alone(1.01 * star, h(64.0), &physics));
    assert!(left_alone(1e-4 * rho0, h(64.0), &physics));
    assert!(!left_alone(2e-3 * rho0, h(32.0), &physics));
    assert!(!left_alone(0.5 * rho0, h(64.0), &physics));
    let inviscid = Physics {
        viscosity: 0.0,
        ..physics
    };
    assert!(!left_alone(0.0, h(64.0), &inviscid));
}
