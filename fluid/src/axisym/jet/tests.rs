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
    // The defaults at 8 per diameter (README: 38 s on one thread): steady by 4 ms, and
    // the plate takes the jet's momentum flux ρQC0 within 3 % (a jet turned parallel to
    // the plate gives it all; measured 1.014). The stagnation pressure is pinned as
    // measured at this resolution, 0.74 of ½ρC0² (fluid particles within a spacing of the
    // centre, 0.375 mm here; 16 per diameter reads the particles next to the wall at
    // 1.0–1.2 of it), and the film is 3–5 times the inviscid r0²/(2r): both are the
    // coarse resolution's, not validated.
    let spec = JetSpec {
        per_diameter: 8,
        ..JetSpec::default()
    };
    let r = run(&spec, 4e-3, 0.02, |_, _| {}).unwrap();
    let force = r.plate_force_n / r.momentum_flux_n;
    assert!((force - 1.0).abs() < 0.03, "plate force {force} ρQC0");
    let half = 0.5 * 998.2 * spec.speed * spec.speed;
    let stagnation = r.stagnation_pressure_pa / half;
    assert!(
        (stagnation - 0.74).abs() < 0.05,
        "stagnation {stagnation} ½ρC0²"
    );
    assert!(r.steady_at_s <= 4e-3, "{}", r.steady_at_s);
}
