//! `lookup`: one closure-table query on one thread (every wall impact calls it; the target
//! is at most 200 ns). Two tables: a full-factorial correlation sweep (9 speeds × 19
//! angles × 9 diameters, 1539 samples) and a sparse adaptive-style table (the middle,
//! the ends and a few refinements per axis). Queries are a fixed pseudo-random set over
//! 0.5–20 m/s, 1–90°, 10–800 µm, so some are extrapolated. Run:
//! `cargo bench -p closure --bench lookup`.

use std::hint::black_box;

use closure::interp::{Extrapolation, Interpolator};
use closure::table::{ClosureTable, Provenance, Sample};
use criterion::{Criterion, criterion_group, criterion_main};
use protocol::{Fidelity, ImpactCondition, MaterialCard, SedimentCard};

fn table(conditions: impl Iterator<Item = ImpactCondition>) -> ClosureTable {
    let cu = MaterialCard::builtin("copper-c1020").expect("card");
    let sand = SedimentCard::builtin("silica").expect("card");
    let mut t = ClosureTable::new(&cu.name, &sand.name);
    for (i, c) in conditions.enumerate() {
        let values = closure::correlation::evaluate(&c, &cu, &sand).expect("valid");
        let provenance = Provenance {
            fidelity: Fidelity::Correlation,
            node_id: "bench".into(),
            request_id: i as u64,
            wall_time: 0.0,
            protocol_version: protocol::PROTOCOL_VERSION,
            solver: String::new(),
        };
        t.insert(Sample {
            condition: c,
            values,
            provenance,
        })
        .expect("valid sample");
    }
    t
}

fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (lo.ln() + (hi.ln() - lo.ln()) * i as f64 / (n - 1) as f64).exp())
        .collect()
}

fn queries(n: usize) -> Vec<ImpactCondition> {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    let mut u = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| ImpactCondition {
            speed: (0.5f64.ln() + u() * (40.0f64).ln()).exp(),
            angle: 1.0 + 89.0 * u(),
            diameter: (10e-6f64.ln() + u() * 80.0f64.ln()).exp(),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let speeds = log_space(1.0, 16.0, 9);
    let angles: Vec<f64> = (0..19).map(|i| 5.0 + 85.0 * i as f64 / 18.0).collect();
    let diameters = log_space(20e-6, 500e-6, 9);
    let full = table(speeds.iter().flat_map(|&speed| {
        let diameters = diameters.clone();
        angles.iter().flat_map(move |&angle| {
            diameters
                .clone()
                .into_iter()
                .map(move |diameter| ImpactCondition {
                    speed,
                    angle,
                    diameter,
                })
        })
    }));
    let mid = ImpactCondition {
        speed: 4.0,
        angle: 47.5,
        diameter: 1e-4,
    };
    let mut sparse_conditions = vec![mid];
    for v in [1.0, 2.0, 8.0, 16.0] {
        sparse_conditions.push(ImpactCondition { speed: v, ..mid });
    }
    for a in [5.0, 15.6, 26.25, 36.9, 68.75, 90.0] {
        sparse_conditions.push(ImpactCondition { angle: a, ..mid });
        sparse_conditions.push(ImpactCondition {
            angle: a,
            speed: 16.0,
            ..mid
        });
    }
    for d in [20e-6, 45e-6, 224e-6, 500e-6] {
        sparse_conditions.push(ImpactCondition { diameter: d, ..mid });
        sparse_conditions.push(ImpactCondition {
            diameter: d,
            speed: 16.0,
            ..mid
        });
    }
    let sparse = table(sparse_conditions.into_iter());
    let q = queries(4096);
    for (name, t) in [("lookup/full-1539", &full), ("lookup/sparse-29", &sparse)] {
        let interp = Interpolator::new(t).expect("interpolable");
        let mut i = 0usize;
        c.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) & 4095;
                black_box(interp.lookup(black_box(&q[i]), Extrapolation::PowerLaw, 0.05))
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
