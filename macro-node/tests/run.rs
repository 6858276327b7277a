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
        &Setup::new(s.clone(), Closure::Correlation, 7).unwrap(),
        400,
        1,
        10,
        &|_| {},
    );
    let b = run(
        &Setup::new(s, Closure::Correlation, 7).unwrap(),
        400,
        2,
        10,
        &|_| {},
    );
    assert!(!a.ledger.is_empty());
    assert_eq!(a.ledger, b.ledger);
    assert_eq!(a.sediments, b.sediments);
    assert_eq!(a.tracks.len(), 10);
    assert_eq!(a.tracks, b.tracks);
    // Another seed gives another ledger.
    let c = run(
        &Setup::new(scene(), Closure::Correlation, 8).unwrap(),
        400,
        2,
        0,
        &|_| {},
    );
    assert_ne!(a.ledger, c.ledger);
}

#[test]
fn impacts_are_physical_and_the_erosion_is_the_ledger_sum() {
    let s = scene();
    let setup = Setup::new(s.clone(), Closure::Correlation, 3).unwrap();
    let r = run(&setup, 500, 2, 0, &|_| {});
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
                        solver: String::new(),
                    },
                })
                .unwrap();
            }
        }
    }
    let interp = Interpolator::new(&t).unwrap();
    let total = |c: Closure| {
        let r = run(&Setup::new(scene(), c, 5).unwrap(), 600, 2, 0, &|_| {});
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

#[test]
fn an_imported_uniform_field_gives_the_same_impacts_as_the_analytic_one() {
    // A downward uniform flow, analytic and imported on a 1 mm grid (linear, so the
    // interpolation is exact): same step (the imported field's is dt_factor r0/V, the
    // uniform flow's dt_factor wall_spacing/V: dt_factor 0.01 with r0 = 5 wall spacings),
    // same sediments, the same impacts (only the injection times differ, set by the two
    // models' liquid mass flows).
    let dir = std::env::temp_dir().join(format!("imported-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let field = dir.join("field.csv");
    let mut csv = String::from("x,y,z,ux,uy,uz\n");
    for i in -8..=8 {
        for j in -8..=8 {
            for k in 0..=12 {
                csv.push_str(&format!(
                    "{},{},{},0,0,-2\n",
                    i as f64 * 1e-3,
                    j as f64 * 1e-3,
                    k as f64 * 1e-3
                ));
            }
        }
    }
    std::fs::write(&field, csv).unwrap();
    let text = |fluid: &str| {
        format!(
            "[fluid]\n{fluid}\nspeed = 2.0\nradius = 5e-3\nstandoff = 5e-3\n\n[sediment]\nmaterial = \"silica\"\nforces = [\"drag\", \"gravity\", \"buoyancy\"]\nmass_concentration = 0.01\ncount = 100\nsize = {{ distribution = \"weibull\", scale = 1.2e-4, shape = 2.0, min = 2e-5, max = 5e-4, basis = \"number\" }}\n\n[target]\nmaterial = \"copper-c1020\"\nplate = 10e-3\nwall_spacing = 1e-3\n\n[closure]\nsource = \"correlation\"\n"
        )
    };
    let analytic = Scene::parse(&text("model = \"uniform\""), "u.toml").unwrap();
    let imported = Scene::parse(
        &(text(&format!(
            "model = \"imported\"\nfile = \"{}\"",
            field.display()
        )) + "\n[numerics]\ndt_factor = 0.01\n"),
        "i.toml",
    )
    .unwrap();
    let a = run(
        &Setup::new(analytic, Closure::Correlation, 2).unwrap(),
        100,
        1,
        0,
        &|_| {},
    );
    let b = run(
        &Setup::new(imported, Closure::Correlation, 2).unwrap(),
        100,
        1,
        0,
        &|_| {},
    );
    assert!(!a.ledger.is_empty());
    assert_eq!(a.ledger.len(), b.ledger.len());
    for (x, y) in a.ledger.iter().zip(&b.ledger) {
        assert_eq!(
            (x.sediment, x.impact, x.wall),
            (y.sediment, y.impact, y.wall)
        );
        assert!(
            (x.speed / y.speed - 1.0).abs() < 1e-9 && (x.angle - y.angle).abs() < 1e-6,
            "{x:?} {y:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
