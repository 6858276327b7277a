use super::*;
use crate::table::Provenance;
use protocol::ClosureValues;

/// Off the samples, ln(E + E₀) is what is interpolated, so ln E is matched to about
/// E₀ / E (E₀ = 1e-12 kg/kg, E ≥ 1e-7 kg/kg here).
const REL: f64 = 1e-4;

fn values(e: f64, en: f64, et: f64) -> ClosureValues {
    ClosureValues {
        restitution_normal: en,
        restitution_tangential: et,
        erosion_rate: e,
        restitution_normal_stderr: 0.0,
        restitution_tangential_stderr: 0.0,
        erosion_rate_stderr: 0.0,
        incubation_mass: 0.0,
        impacts_simulated: 0,
    }
}

fn sample(c: ImpactCondition, v: ClosureValues, fidelity: Fidelity) -> Sample {
    Sample {
        condition: c,
        values: v,
        provenance: Provenance {
            fidelity,
            node_id: "t".into(),
            request_id: 0,
            wall_time: 0.0,
            protocol_version: protocol::PROTOCOL_VERSION,
            solver: String::new(),
        },
    }
}

fn cond(speed: f64, angle: f64, diameter: f64) -> ImpactCondition {
    ImpactCondition {
        speed,
        angle,
        diameter,
    }
}

/// A table of `f` (returning ln E, e_n, e_t) at every listed condition.
fn table_of(
    conds: impl IntoIterator<Item = ImpactCondition>,
    f: impl Fn(&ImpactCondition) -> (f64, f64, f64),
) -> ClosureTable {
    let mut t = ClosureTable::new("copper-c1020", "silica");
    for c in conds {
        let (le, en, et) = f(&c);
        t.insert(sample(c, values(le.exp(), en, et), Fidelity::Correlation))
            .unwrap();
    }
    t
}

fn grid(speeds: &[f64], angles: &[f64], diameters: &[f64]) -> Vec<ImpactCondition> {
    let mut v = Vec::new();
    for &s in speeds {
        for &a in angles {
            for &d in diameters {
                v.push(cond(s, a, d));
            }
        }
    }
    v
}

fn look(i: &Interpolator, c: ImpactCondition) -> Answer {
    i.lookup(&c, Extrapolation::PowerLaw, 0.05).unwrap()
}

#[test]
fn reproduces_every_sample() {
    let f = |c: &ImpactCondition| {
        (
            -14.0 + 2.3 * c.speed.ln() + (c.angle / 20.0).sin() + 0.1 * c.diameter.ln(),
            0.2 + 0.005 * c.angle,
            0.5 + 0.001 * c.speed,
        )
    };
    let t = table_of(
        grid(
            &[2.0, 5.0, 11.0, 30.0],
            &[10.0, 25.0, 40.0, 70.0, 90.0],
            &[5e-5, 2e-4],
        ),
        f,
    );
    let i = Interpolator::new(&t).unwrap();
    for s in &t.samples {
        let a = look(&i, s.condition);
        let (le, en, et) = f(&s.condition);
        assert!((a.erosion_rate.ln() - le).abs() < 1e-9, "{:?}", s.condition);
        assert!((a.restitution_normal - en).abs() < 1e-12);
        assert!((a.restitution_tangential - et).abs() < 1e-12);
        assert!(!a.extrapolated);
    }
}

#[test]
fn full_factorial_tables_interpolate_multilinearly() {
    // Trilinear in (ln v, α, ln d) reproduces any function that is linear in each
    // coordinate separately, with products of them included.
    let f = |c: &ImpactCondition| {
        let (x, y, z) = (c.speed.ln(), c.angle, c.diameter.ln());
        (
            -12.0 + 2.0 * x + 0.01 * y + 0.2 * z + 0.003 * x * y + 0.05 * x * z - 0.001 * x * y * z,
            0.5,
            0.5,
        )
    };
    let t = table_of(
        grid(&[1.0, 4.0, 16.0], &[10.0, 50.0, 90.0], &[1e-5, 1e-4, 1e-3]),
        f,
    );
    let i = Interpolator::new(&t).unwrap();
    for c in [
        cond(2.0, 20.0, 3e-5),
        cond(7.0, 77.0, 5e-4),
        cond(15.0, 11.0, 1.1e-5),
    ] {
        let a = look(&i, c);
        assert!((a.erosion_rate.ln() - f(&c).0).abs() < REL, "{c:?}");
    }
}

#[test]
fn a_separable_field_is_reproduced_from_lines_of_samples() {
    // Samples along three lines through the middle (and the mixed corners the sparse grid
    // needs nothing of): ln E = g(α) + n ln v + k ln d is exact everywhere on the knots.
    let g = |a: f64| (a / 15.0).sin() * 0.7;
    let f = |c: &ImpactCondition| {
        (
            -13.0 + g(c.angle) + 2.3 * c.speed.ln() + 0.19 * c.diameter.ln(),
            0.4,
            0.6,
        )
    };
    let mid = cond(4.0, 50.0, 1e-4);
    let mut conds = vec![mid];
    for v in [1.0, 2.0, 16.0] {
        conds.push(ImpactCondition { speed: v, ..mid });
    }
    for a in [10.0, 30.0, 40.0, 70.0, 90.0] {
        conds.push(ImpactCondition { angle: a, ..mid });
    }
    for d in [1e-5, 1e-3] {
        conds.push(ImpactCondition { diameter: d, ..mid });
    }
    let t = table_of(conds, f);
    let i = Interpolator::new(&t).unwrap();
    for c in [
        cond(1.0, 30.0, 1e-3),
        cond(16.0, 90.0, 1e-5),
        cond(2.0, 70.0, 1e-4),
    ] {
        let a = look(&i, c);
        assert!((a.erosion_rate.ln() - f(&c).0).abs() < REL, "{c:?}: {a:?}");
    }
}

#[test]
fn power_law_extrapolation_and_the_policies() {
    let f = |c: &ImpactCondition| {
        (
            -14.0 + 2.4 * c.speed.ln() + 0.2 * c.diameter.ln(),
            0.3 + 0.002 * c.speed,
            0.7,
        )
    };
    let t = table_of(grid(&[20.0, 40.0, 80.0], &[30.0, 90.0], &[1e-4, 2e-4]), f);
    let i = Interpolator::new(&t).unwrap();
    let slow = cond(5.0, 60.0, 1.5e-4);
    let a = i.lookup(&slow, Extrapolation::PowerLaw, 0.05).unwrap();
    assert!((a.erosion_rate.ln() - f(&slow).0).abs() < REL);
    assert!((a.speed_exponent - 2.4).abs() < REL);
    assert!(a.extrapolated && a.extrapolated_speed && !a.extrapolated_angle && !a.covered);
    // Restitution is clamped at the lowest sampled speed, never extrapolated.
    assert!((a.restitution_normal - f(&cond(20.0, 60.0, 1.5e-4)).1).abs() < 1e-12);
    // Clamp: the erosion rate at 20 m/s.
    let c = i.lookup(&slow, Extrapolation::Clamp, 0.05).unwrap();
    assert!((c.erosion_rate.ln() - f(&cond(20.0, 60.0, 1.5e-4)).0).abs() < REL);
    assert!(c.extrapolated);
    // Refuse: a typed error naming the axis and the range.
    match i.lookup(&slow, Extrapolation::Refuse, 0.05) {
        Err(QueryError::OutsideTable { axis, lo, hi, .. }) => {
            assert_eq!(axis, "speed");
            assert!((lo - 20.0).abs() < 1e-9 && (hi - 80.0).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    // Diameter: power law too.
    let big = cond(40.0, 60.0, 8e-4);
    let b = look(&i, big);
    assert!((b.erosion_rate.ln() - f(&big).0).abs() < REL);
    assert!(b.extrapolated_diameter);
    // Inside: covered (exact data, three speeds: the power law is verified).
    let inside = look(&i, cond(30.0, 60.0, 1.5e-4));
    assert!(!inside.extrapolated);
}

#[test]
fn restitution_has_no_overshoot() {
    // A step in restitution between two angles: interpolated values stay within the
    // neighbouring samples' range on a full grid and within the samples' range on a
    // sparse one.
    let f = |c: &ImpactCondition| (-14.0, if c.angle < 45.0 { 0.9 } else { 0.1 }, 0.5);
    let t = table_of(grid(&[2.0, 8.0], &[10.0, 40.0, 50.0, 90.0], &[1e-4]), f);
    let i = Interpolator::new(&t).unwrap();
    for k in 0..=90 {
        let a = k as f64;
        if a == 0.0 {
            continue;
        }
        let ans = look(&i, cond(4.0, a, 1e-4));
        assert!(
            (0.1 - 1e-12..=0.9 + 1e-12).contains(&ans.restitution_normal),
            "{a}: {}",
            ans.restitution_normal
        );
        if a <= 40.0 {
            assert!((ans.restitution_normal - 0.9).abs() < 1e-12);
        }
    }
    let mid = cond(4.0, 50.0, 1e-4);
    let sparse = table_of(
        [
            mid,
            cond(1.0, 50.0, 1e-4),
            cond(16.0, 50.0, 1e-4),
            cond(4.0, 10.0, 1e-4),
            cond(4.0, 90.0, 1e-4),
            cond(16.0, 10.0, 1e-4),
        ],
        |c| {
            (
                -14.0,
                if c.angle < 45.0 { 1.0 } else { 0.0 } * 0.8 + 0.1,
                0.5,
            )
        },
    );
    let i = Interpolator::new(&sparse).unwrap();
    for k in 1..=90 {
        for v in [1.0, 3.0, 9.0, 16.0] {
            let e = look(&i, cond(v, k as f64, 1e-4)).restitution_normal;
            assert!((0.1 - 1e-12..=0.9 + 1e-12).contains(&e), "{v} {k}: {e}");
        }
    }
}

#[test]
fn the_error_estimate_shrinks_with_refinement_and_bounds_a_smooth_error() {
    // ln E with a Gaussian bump in angle (σ = 12°), sampled on nested uniform angle grids
    // from 10° spacing (resolved) down. (At 20° spacing the bump falls between samples
    // and no estimate from the samples can see it.)
    let g = |a: f64| 0.8 * (-((a - 40.0) / 12.0).powi(2)).exp();
    let f = |c: &ImpactCondition| (-13.0 + g(c.angle) + 2.0 * c.speed.ln(), 0.5, 0.5);
    let mut last = f64::INFINITY;
    let mut last_err = 0.0;
    for n in [9usize, 17, 33] {
        let angles: Vec<f64> = (0..n)
            .map(|i| 10.0 + 80.0 * i as f64 / (n - 1) as f64)
            .collect();
        let t = table_of(grid(&[2.0, 3.0, 4.0, 6.0, 8.0], &angles, &[1e-4]), f);
        let i = Interpolator::new(&t).unwrap();
        let (mut worst_est, mut worst_err) = (0.0f64, 0.0f64);
        let (mut sum_est, mut sum_err) = (0.0f64, 0.0f64);
        for k in 0..=400 {
            let a = 10.0 + 80.0 * k as f64 / 400.0;
            let c = cond(3.0, a, 1e-4);
            let ans = look(&i, c);
            let actual = (ans.erosion_rate.ln() - f(&c).0).abs();
            worst_err = worst_err.max(actual);
            worst_est = worst_est.max(ans.relative_error);
            sum_est += ans.relative_error;
            sum_err += actual;
        }
        assert!(
            worst_est >= worst_err,
            "n {n}: est {worst_est} < actual {worst_err}"
        );
        assert!(
            sum_est >= sum_err,
            "n {n}: mean est {sum_est} < mean actual {sum_err}"
        );
        assert!(
            worst_est < last,
            "n {n}: estimate did not shrink ({worst_est} ≥ {last})"
        );
        last = worst_est;
        last_err = worst_err;
    }
    // Resolved (2.5° spacing for σ = 12°): the estimate is a few times the error, no more.
    assert!(
        last < 5.0 * last_err,
        "33 angles: estimate {last}, error {last_err}"
    );
}

#[test]
fn statistical_errors_are_propagated() {
    let mut t = ClosureTable::new("copper-c1020", "silica");
    for (v, rel) in [(10.0, 0.1), (20.0, 0.3)] {
        let mut val = values(1e-6 * v, 0.5, 0.5);
        val.erosion_rate_stderr = rel * val.erosion_rate;
        val.restitution_normal_stderr = 0.02;
        t.insert(sample(cond(v, 90.0, 1e-4), val, Fidelity::Correlation))
            .unwrap();
    }
    let i = Interpolator::new(&t).unwrap();
    let a = look(&i, cond(10.0, 90.0, 1e-4));
    assert!(
        (a.erosion_rate_stat_stderr / a.erosion_rate - 0.1).abs() < 1e-6,
        "{a:?}"
    );
    assert!(a.restitution_normal_stderr >= 0.02);
    let m = look(&i, cond(200f64.sqrt(), 90.0, 1e-4));
    let rel = m.erosion_rate_stat_stderr / m.erosion_rate;

    assert!((rel - 0.2).abs() < 1e-6, "{rel}");
    assert!(m.erosion_rate_stderr >= m.erosion_rate_stat_stderr);
}

#[test]
fn higher_fidelity_wins_at_a_shared_condition() {
    let c = cond(10.0, 45.0, 1e-4);
    let mut t = ClosureTable::new("copper-c1020", "silica");
    t.insert(sample(c, values(1e-6, 0.5, 0.5), Fidelity::Correlation))
        .unwrap();
    let fvpm = Fidelity::Fvpm {
        resolution: 16,
        max_impacts: 200,
        tolerance: 0.1,
        seed: 7,
    };
    t.insert(sample(c, values(3e-6, 0.4, 0.6), fvpm)).unwrap();
    let i = Interpolator::new(&t).unwrap();
    assert_eq!(i.points().len(), 1);
    assert_eq!(i.table_samples(), 2);
    let a = look(&i, c);
    assert!((a.erosion_rate - 3e-6).abs() < 1e-15);
    assert!((a.restitution_normal - 0.4).abs() < 1e-12);
}

#[test]
fn zero_erosion_stays_finite() {
    let t = table_of(grid(&[0.5, 1.0, 2.0], &[90.0], &[1e-4]), |c| {
        (
            if c.speed < 1.5 {
                f64::NEG_INFINITY
            } else {
                (1e-7f64).ln()
            },
            0.9,
            0.7,
        )
    });
    let i = Interpolator::new(&t).unwrap();
    for v in [0.3, 0.7, 1.0, 1.5, 2.0] {
        let a = look(&i, cond(v, 90.0, 1e-4));
        assert!(
            a.erosion_rate.is_finite() && a.erosion_rate >= 0.0,
            "{v}: {a:?}"
        );
        assert!(a.relative_error.is_finite());
    }
    assert!(look(&i, cond(0.7, 90.0, 1e-4)).erosion_rate < 1e-20);
}

#[test]
fn bad_queries_and_empty_tables_are_typed_errors() {
    let t = table_of(grid(&[2.0, 8.0], &[30.0, 90.0], &[1e-4]), |_| {
        (-14.0, 0.5, 0.5)
    });
    let i = Interpolator::new(&t).unwrap();
    for (c, field) in [
        (cond(-1.0, 30.0, 1e-4), "speed"),
        (cond(f64::NAN, 30.0, 1e-4), "speed"),
        (cond(5.0, 95.0, 1e-4), "angle"),
        (cond(5.0, -5.0, 1e-4), "angle"),
        (cond(5.0, 30.0, 0.0), "diameter"),
    ] {
        match i.lookup(&c, Extrapolation::PowerLaw, 0.05) {
            Err(QueryError::Invalid(e)) => assert_eq!(e.field, field),
            other => panic!("{c:?}: {other:?}"),
        }
    }
    assert_eq!(
        Interpolator::new(&ClosureTable::new("a", "b")).unwrap_err(),
        InterpError::Empty
    );
    assert_eq!("clamp".parse::<Extrapolation>(), Ok(Extrapolation::Clamp));
    assert!("linear".parse::<Extrapolation>().is_err());
}

#[test]
fn a_single_knot_axis_is_unknown_off_the_knot() {
    let t = table_of(grid(&[2.0, 4.0, 8.0], &[30.0, 60.0, 90.0], &[1e-4]), |c| {
        (-14.0 + 2.0 * c.speed.ln(), 0.5, 0.5)
    });
    let i = Interpolator::new(&t).unwrap();
    let on = look(&i, cond(3.0, 45.0, 1e-4));
    assert!(!on.extrapolated_diameter);
    let off = look(&i, cond(3.0, 45.0, 2e-4));
    assert!(off.extrapolated_diameter && !off.covered);
    assert!(off.relative_error >= UNKNOWN_ERROR);
}
