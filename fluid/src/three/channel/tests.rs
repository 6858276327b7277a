use super::*;

/// The laminar channel of the tests: H = 1 mm, U_b = 0.1 m/s and a liquid a thousand
/// times as viscous as water (Re = 0.4 on 4H), so that the viscous limit sets the step
/// and the flow settles within a few thousand steps; no particle-velocity correction (a
/// creeping parallel flow keeps its rows).
fn laminar(per_height: usize) -> ChannelSpec {
    ChannelSpec {
        half_height: 1e-3,
        bulk_speed: 0.1,
        nu: 1e-3,
        per_height,
        turbulence: None,
        shift_over_speed: 0.0,
        window: 0.05,
        tolerance: 1e-3,
        end: 5.0,
        ..ChannelSpec::default()
    }
}

#[test]
fn the_laminar_channel_in_3d_is_plane_poiseuille_flow() {
    // 8 rows across the half height on cubes in a 4 × 4 periodic cell, the interfaces at
    // the volumes' exact rate: Darcy's f within 3 % of 96/Re (measured −2.5 %; −5.2 % at
    // 4 rows, −1.6 % at 16: the mirror wall's traction is first order), every row's
    // speed within 4 % of (3/2) U_b (1 − z²/H²) (measured +3.5 % in the row by the wall,
    // under 1.6 % in the others), and the drive's momentum the wall's force (the cell
    // passes no momentum elsewhere).
    let spec = laminar(8);
    let r = run(&spec, |_| {}).unwrap();
    assert!(r.steady_at.is_some(), "not steady: {:?}", r.windows);
    assert!((r.laminar * r.reynolds - 96.0).abs() < 1e-9);
    let error = r.friction_factor / r.laminar - 1.0;
    assert!(
        error.abs() < 0.03,
        "f {} against 96/Re {}",
        r.friction_factor,
        r.laminar
    );
    assert!(
        (r.drive_shear / r.wall_shear - 1.0).abs() < 1e-9,
        "drive {} Pa, wall {} Pa",
        r.drive_shear,
        r.wall_shear
    );
    assert_eq!(r.rows.len(), 8);
    for (l, row) in r.rows.iter().enumerate() {
        let off = row.u / row.poiseuille - 1.0;
        let tol = if l == 0 { 0.04 } else { 0.02 };
        assert!(
            off.abs() < tol,
            "row {l} at y = {:e} m: {} m/s against {} m/s",
            row.y,
            row.u,
            row.poiseuille
        );
    }
}

#[test]
fn a_channel_out_of_range_is_refused_by_name() {
    let cases = [
        (
            ChannelSpec {
                width: 3,
                ..laminar(8)
            },
            "four kernel sizes",
        ),
        (
            ChannelSpec {
                per_height: 2,
                ..laminar(8)
            },
            "at least 3",
        ),
        (
            ChannelSpec {
                nu: -1.0,
                ..laminar(8)
            },
            "viscosity",
        ),
        (
            ChannelSpec {
                cfl: 1.5,
                ..laminar(8)
            },
            "CFL",
        ),
    ];
    for (spec, what) in cases {
        let e = run(&spec, |_| {}).unwrap_err();
        assert!(
            matches!(&e, ChannelError::Spec(m) if m.contains(what)),
            "{e} does not name {what}"
        );
    }
}

#[test]
fn the_k_epsilon_channel_in_3d_at_four_rows_has_blasius_friction_and_the_log_law() {
    // The jet's Re = 3 × 10⁴ on 4H with k–ε and the wall function (`ChannelSpec`'s
    // defaults: the wall's plane normal, the limited jump) at 4 rows, run to 12 H/U_b
    // from the 1/7 law at the bulk speed (2,486 steps): measured τ_w 306 Pa, f +2.1 % of
    // Blasius on 4H (−7.1 % of Dean's), u⁺ +3.3 / +0.2 / −0.3 / −1.8 % off the log law at
    // y⁺ 52 / 156 / 260 / 363. The test holds f within 10 % of Blasius on 4H (the
    // issue's), every row within 6 % of the log law, the drive's momentum the wall's
    // force to 10⁻⁴ (the windows are not yet steady) and the density within 0.2 % of ρ0:
    // the coarse guard of what the 8- to 16-row channels measure (README).
    let spec = ChannelSpec {
        per_height: 4,
        window: 4.0,
        tolerance: 1e-12,
        end: 12.0,
        ..ChannelSpec::default()
    };
    let r = run(&spec, |_| {}).unwrap();
    assert_eq!(r.windows.len(), 3, "{:?}", r.windows);
    let error = r.friction_factor / r.blasius - 1.0;
    assert!(
        error.abs() < 0.1,
        "f {} against Blasius's {} on 4H",
        r.friction_factor,
        r.blasius
    );
    assert!(
        (r.drive_shear / r.wall_shear - 1.0).abs() < 1e-4,
        "drive {} Pa, wall {} Pa",
        r.drive_shear,
        r.wall_shear
    );
    assert_eq!(r.rows.len(), 4);
    assert!(
        (30.0..70.0).contains(&r.rows[0].y_plus),
        "the row by the wall at y⁺ {}",
        r.rows[0].y_plus
    );
    for (l, row) in r.rows.iter().enumerate() {
        let off = row.u_plus / row.log_law - 1.0;
        assert!(
            off.abs() < 0.06,
            "row {l} at y⁺ {}: u⁺ {} against the log law's {}",
            row.y_plus,
            row.u_plus,
            row.log_law
        );
        assert!(row.k > 0.0 && row.epsilon > 0.0, "row {l}: {row:?}");
        assert!(
            (row.density_ratio - 1.0).abs() < 2e-3,
            "row {l}: density {} ρ0",
            row.density_ratio
        );
    }
}
