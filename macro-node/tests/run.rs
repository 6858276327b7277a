//! The coupled run: bit-identical whatever the thread count, the ledger accounts for the
//! erosion, a table closure reproduces the correlation it was sampled from.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use closure::interp::{Extrapolation, Interpolator};
use closure::table::{ClosureTable, Provenance, Sample};
use macro_node::run::{Closure, Setup, run};
use macro_node::scene::Scene;
use protocol::{Fidelity, ImpactCondition, MaterialCard, SedimentCard};

fn scene() -> Scene {
    Scene::parse(
        include_str!("../../scenes/jet_analytic.toml"),
        "jet_analytic.toml",
    )
    .unwrap()
}

#[test]
fn one_and_two_threads_give_the_same_ledger() {
    let s = scene();
    let a = run(
        &Setup::new(s.clone(), Closure::Correlation, 7),
        400,
        1,
        &|_| {},
    );
    let b = run(&Setup::new(s, Closure::Correlation, 7), 400, 2, &|_| {});
    assert!(!a.ledger.is_empty());
    assert_eq!(a.ledger, b.ledger);
    assert_eq!(a.sediments, b.sediments);
    // Another seed gives another ledger.
    let c = run(
        &Setup::new(scene(), Closure::Correlation, 8),
        400,
        2,
        &|_| {},
    );
    assert_ne!(a.ledger, c.ledger);
}

#[test]
fn impacts_are_physical_and_the_erosion_is_the_ledger_sum() {
    let s = scene();
    let setup = Setup::new(s.clone(), Closure::Correlation, 3);
    let r = run(&setup, 500, 2, &|_| {});
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    let half = 0.5 * s.target.plate;
    for e in &r.ledger {
        assert!(e.speed > 0.0 && e.speed < 1.5 * s.fluid.speed, "{e:?}");
        assert!((0.0..=90.0).contains(&e.angle));
        assert!(e.x.abs() <= half && e.y.abs() <= half);
        assert!((0.0..=1.0).contains(&e.restitution_normal));
        let want = closure::oka::erosion_rate(&cu, e.speed, e.angle, e.diameter);
        assert!((e.erosion_rate / want - 1.0).abs() < 1e-12);
    }
    // Near normal incidence under the jet, oblique further out (the film).
    let (inner, outer): (Vec<_>, Vec<_>) = r
        .ledger
        .iter()
        .filter(|e| e.impact == 0)
        .partition(|e| (e.x * e.x + e.y * e.y).sqrt() < 0.5 * s.fluid.radius);
    let mean = |v: &[&macro_node::run::LedgerEntry]| {
        v.iter().map(|e| e.angle).sum::<f64>() / v.len() as f64
    };
    assert!(!inner.is_empty() && !outer.is_empty());
    assert!(
        mean(&inner) > mean(&outer) + 10.0,
        "{} vs {}",
        mean(&inner),
        mean(&outer)
    );
}

#[test]
fn a_table_of_the_correlation_reproduces_the_correlation_run() {
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    let sand = SedimentCard::builtin("silica").unwrap();
    let mut t = ClosureTable::new(&cu.name, &sand.name);
    let mut id = 0;
    for v in [0.3, 0.6, 1.2, 2.5, 5.0, 10.0, 20.0] {
        for a in [
            1.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 75.0, 90.0,
        ] {
            for d in [2e-5, 6e-5, 1.5e-4, 5e-4] {
                let c = ImpactCondition {
                    speed: v,
                    angle: a,
                    diameter: d,
                };
                id += 1;
                t.insert(Sample {
                    condition: c,
                    values: closure::correlation::evaluate(&c, &cu, &sand).unwrap(),
                    provenance: Provenance {
                        fidelity: Fidelity::Correlation,
                        node_id: "t".into(),
                        request_id: id,
                        wall_time: 0.0,
                        protocol_version: protocol::PROTOCOL_VERSION,
                    },
                })
                .unwrap();
            }
        }
    }
    let interp = Interpolator::new(&t).unwrap();
    let total = |c: Closure| {
        let r = run(&Setup::new(scene(), c, 5), 600, 2, &|_| {});
        let e: f64 = r.ledger.iter().map(|e| e.mass * e.erosion_rate).sum();
        let m: f64 = r
            .sediments
            .iter()
            .map(|(d, _)| 2650.0 * std::f64::consts::FRAC_PI_6 * d.powi(3))
            .sum();
        e / m
    };
    let exact = total(Closure::Correlation);
    let tabled = total(Closure::Table {
        interp: Box::new(interp),
        policy: Extrapolation::PowerLaw,
        tolerance: 0.05,
    });
    // Restitution and erosion interpolated from a 7 × 12 × 4 grid: the global rate within 5 %.
    assert!((tabled / exact - 1.0).abs() < 0.05, "{tabled} vs {exact}");
}
