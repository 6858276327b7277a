use super::*;

#[test]
fn a_laminar_periodic_pipe_has_hagen_poiseuilles_friction() {
    // Re = 400 (R = 1 mm, U_b = 0.2 m/s), 8 per radius, laminar, from the 1/7 power law:
    // steady, f within 3 % of 64/Re (measured −1.8 %; 4 and 16 per radius −6.0 % and
    // −0.44 %; +14.6 % on the reconstruction the jet runs, README), and the drive's
    // momentum is what the wall takes, within 2 %.
    let spec = PipeSpec {
        radius: 1e-3,
        bulk_speed: 0.2,
        per_radius: 8,
        turbulence: None,
        tolerance: 2e-3,
        end: 400.0,
        ..PipeSpec::default()
    };
    let r = run(&spec, |_, _, _| {}).unwrap();
    let laminar = 64.0 / r.reynolds;
    eprintln!(
        "laminar pipe, 8 per radius: f {:.5} against {laminar:.5}, wall {:.4} Pa, drive \
         {:.4} Pa, steady at {:?} R/U_b, {:.1} s",
        r.friction_factor, r.wall_shear, r.drive_shear, r.steady_at, r.wall_time_s
    );
    assert!(r.steady_at.is_some());
    assert!((r.friction_factor / laminar - 1.0).abs() < 0.03);
    assert!((r.drive_shear / r.wall_shear - 1.0).abs() < 0.02);
    assert!(
        (colebrook(3e4) - 0.02349).abs() < 2e-4,
        "{}",
        colebrook(3e4)
    );
}

#[test]
fn bad_pipes_are_named() {
    let bad = |spec: PipeSpec| match run(&spec, |_, _, _| {}) {
        Err(PipeError::Spec(what)) => what,
        other => panic!("{other:?}"),
    };
    assert!(
        bad(PipeSpec {
            per_radius: 2,
            ..PipeSpec::default()
        })
        .contains("across")
    );
    assert!(
        bad(PipeSpec {
            length: 4,
            ..PipeSpec::default()
        })
        .contains("long")
    );
    assert!(
        bad(PipeSpec {
            bulk_speed: -1.0,
            ..PipeSpec::default()
        })
        .contains("bulk speed")
    );
    assert!(
        bad(PipeSpec {
            cfl: 2.0,
            ..PipeSpec::default()
        })
        .contains("CFL")
    );
}

#[test]
fn a_turbulent_periodic_pipe_follows_the_log_law_and_blasius() {
    // Re = 3.0 × 10⁴ (the jet's nozzle), k–ε with the standard wall function, 8 per
    // radius: f within 10 % of Blasius's and Colebrook's (measured +1.8 % and +4.1 %; 16
    // per radius −1.1 % and +1.2 %), u⁺ within 5 % of the log law at every row with
    // y⁺ in 30–300 (measured −4.9, −4.5, −2.4 % at y⁺ 52, 156, 259), the drive's momentum
    // the wall's within 2 %.
    let r = run(
        &PipeSpec {
            end: 300.0,
            ..PipeSpec::default()
        },
        |_, _, _| {},
    )
    .unwrap();
    eprintln!(
        "turbulent pipe, 8 per radius: f {:.5} (Blasius {:.5}, Colebrook {:.5}), Re_tau {:.0}, \
         steady at {:?} R/U_b, {:.1} s; rows (y+, u+, log law) {:?}",
        r.friction_factor,
        r.blasius,
        r.colebrook,
        r.reynolds_tau,
        r.steady_at,
        r.wall_time_s,
        r.rows
            .iter()
            .map(|s| (s.y_plus, s.u_plus, s.log_law))
            .collect::<Vec<_>>()
    );
    assert!(r.steady_at.is_some());
    assert!((r.friction_factor / r.blasius - 1.0).abs() < 0.10);
    assert!((r.friction_factor / r.colebrook - 1.0).abs() < 0.10);
    assert!((r.drive_shear / r.wall_shear - 1.0).abs() < 0.02);
    let in_range: Vec<_> = r
        .rows
        .iter()
        .filter(|s| (30.0..=300.0).contains(&s.y_plus))
        .collect();
    assert!(in_range.len() >= 3, "{:?}", r.rows);
    for s in in_range {
        assert!((s.u_plus / s.log_law - 1.0).abs() < 0.05, "{s:?}");
    }
}
