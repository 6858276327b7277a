//! FVPM solid throughput: the sample of one 150 m/s elastic impact of a 100 µm sphere at
//! 8, 12 and 16 particles per diameter (uniform), and the graded sample of a campaign at
//! 8 and 16 (particles twice as coarse away from the impact zone), on one and two
//! threads — where the time goes: the neighbour search and the exact interaction
//! vectors (once per sample, and after damage removes particles) and the steps (both
//! Heun stages: gradients, constitutive update, fluxes, contact).
//! Run: `cargo bench -p micro-node --bench solid`.

use std::time::Instant;

use fvpm::{Method, Neighbours, geometry};
use micro_node::solid::solver::{ContactLaw, Impact, Numerics, SolidModel, Sphere, impact_sample};
use protocol::{MaterialCard, SedimentCard};

fn main() {
    let target = MaterialCard::builtin("copper-c1020").expect("card");
    let sediment = SedimentCard::builtin("silica").expect("card");
    println!(
        "{:>8} {:>4} {:>7} {:>9} {:>11} {:>11} {:>6} {:>16}",
        "sample",
        "ppd",
        "threads",
        "particles",
        "neighbours",
        "geometry",
        "steps",
        "particle-steps/s"
    );
    for (name, ppd, coarsening, zone) in [
        ("uniform", 8.0, 1, 0.0),
        ("uniform", 12.0, 1, 0.0),
        ("uniform", 16.0, 1, 0.0),
        ("campaign", 8.0, 2, 1.0),
        ("campaign", 16.0, 2, 1.0),
    ] {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            pool.install(|| {
                let numerics = Numerics {
                    coarsening,
                    ..Numerics::default()
                };
                let model = SolidModel::of(&target);
                let d = 1e-4;
                let r = 0.5 * d;
                let (mut smp, _) =
                    impact_sample(&model, &numerics, r, ppd, zone).expect("sample");
                // The reference geometry again, timed in its two parts.
                let t = Instant::now();
                let nb = Neighbours::find(&smp.x0, &smp.h);
                let t_nb = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let g = geometry(&smp.x0, &smp.h, &nb, Method::Exact).expect("geometry");
                let t_geo = t.elapsed().as_secs_f64();
                std::hint::black_box(g);
                let mut sphere = Sphere {
                    centre: [0.0, 0.0, r + 1e-6 * smp.dx],
                    velocity: [0.0, 0.0, -150.0],
                    radius: r,
                    mass: sediment.density * std::f64::consts::FRAC_PI_6 * d * d * d,
                    omega: [0.0; 3],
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
                    "{name:>8} {ppd:>4} {threads:>7} {:>9} {t_nb:>10.3}s {t_geo:>10.3}s {steps:>6} {:>16.3e}",
                    smp.len(),
                    (smp.len() * steps) as f64 / wall
                );
            });
        }
    }
}
