//! FVPM solid throughput: the sample of one 150 m/s elastic impact of a 100 µm sphere at
//! 8, 12 and 16 particles per diameter, on one and two threads — the reference geometry
//! (neighbours, exact interaction vectors, volumes; once per sample and after damage
//! removes particles) and the steps (both Heun stages: gradients, stresses, fluxes,
//! contact). Run: `cargo bench -p micro-node --bench solid`.

use std::time::Instant;

use micro_node::solid::solver::{ContactLaw, Impact, Numerics, Sample, SolidModel, Sphere};
use protocol::{MaterialCard, SedimentCard};

fn main() {
    let target = MaterialCard::builtin("copper-c1020").expect("card");
    let sediment = SedimentCard::builtin("silica").expect("card");
    let numerics = Numerics::default();
    println!(
        "{:>4} {:>8} {:>8} {:>11} {:>9} {:>14}",
        "ppd", "threads", "particles", "geometry s", "steps", "particle-steps/s"
    );
    for ppd in [8.0, 12.0, 16.0] {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            pool.install(|| {
                let model = SolidModel::of(&target);
                let d = 1e-4;
                let r = 0.5 * d;
                let dx = d / ppd;
                let side = (2.0 * (numerics.sample_size * r / dx).ceil()
                    + 2.0 * numerics.damping_layer) as usize;
                let depth =
                    ((numerics.sample_size * r / dx).ceil() + numerics.damping_layer) as usize;
                let t = Instant::now();
                let mut smp =
                    Sample::block(&model, &numerics, dx, [side, side, depth]).expect("sample");
                let t_geo = t.elapsed().as_secs_f64();
                let mut sphere = Sphere {
                    centre: [0.0, 0.0, r + 1e-6 * dx],
                    velocity: [0.0, 0.0, -150.0],
                    radius: r,
                    mass: sediment.density * std::f64::consts::FRAC_PI_6 * d * d * d,
                };
                let run = Impact {
                    model: &model,
                    numerics,
                    contact: ContactLaw::rigid(&target, &sediment),
                };
                let steps = 60;
                let t = Instant::now();
                for _ in 0..steps {
                    run.step(&mut smp, &mut sphere).expect("step");
                }
                let wall = t.elapsed().as_secs_f64();
                println!(
                    "{ppd:>4} {threads:>8} {:>8} {t_geo:>11.3} {steps:>9} {:>14.3e}",
                    smp.len(),
                    (smp.len() * steps) as f64 / wall
                );
            });
        }
    }
}
