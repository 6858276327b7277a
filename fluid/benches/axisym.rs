//! Where the axisymmetric fluid's time goes, on one and two threads: the interaction
//! vectors of moving disc kernels (the sweep of `disc`), of fixed squares, and one Heun
//! step of a closed tank of moving particles (two disc geometries and two right-hand
//! sides). Run: `cargo bench -p fluid --bench axisym` (columns and rows: `-- 40 40`).
//!
//! Rates are particle-geometries per second and particle-steps per second, the median of
//! five repetitions.

use std::time::Instant;

use fluid::axisym::disc::disc_geometry;
use fluid::axisym::geometry::{P2, geometry};
use fluid::axisym::solver::{Cloud, Kernel, Kind, Physics, VelocityJump};

fn lattice(cols: usize, rows: usize, dx: f64) -> (Vec<P2>, Vec<Kind>) {
    let (mut x, mut kind) = (Vec::new(), Vec::new());
    for l in 0..rows + 2 {
        for k in 0..cols {
            x.push([(k as f64 + 0.5) * dx, (l as f64 - 1.5) * dx]);
            kind.push(if l < 2 { Kind::Wall } else { Kind::Fluid });
        }
    }
    (x, kind)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn rate(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    median(
        (0..5)
            .map(|_| {
                let t = Instant::now();
                f();
                n as f64 / t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let cols = args.first().copied().unwrap_or(40);
    let rows = args.get(1).copied().unwrap_or(40);
    let dx = 1e-4;
    let (x, kind) = lattice(cols, rows, dx);
    let h = vec![1.2 * dx; x.len()];
    let n = x.len();
    println!("{n} particles ({cols} × {rows} fluid, 2 wall rows), h = 1.2 Δx");
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool");
        pool.install(|| {
            let disc = rate(n, || {
                disc_geometry(&x, &h).expect("disc geometry");
            });
            let square = rate(n, || {
                geometry(&x, &h).expect("square geometry");
            });
            let step_rate = |physics: Physics| {
                let rho = vec![physics.eos.rho0; n];
                let mut cloud =
                    Cloud::at_rest(x.clone(), h.clone(), kind.clone(), &rho, Kernel::Disc)
                        .expect("a cloud");
                let dt = cloud.stable_step(&physics, 0.25).expect("a step");
                rate(n, || cloud.step(dt, &physics).expect("a step"))
            };
            let steps = step_rate(Physics::default());
            let raw = step_rate(Physics {
                velocity_jump: VelocityJump::Raw,
                ..Physics::default()
            });
            println!(
                "{threads} thread(s): disc geometry {disc:.3e} particles/s, square geometry {square:.3e} particles/s, Heun step (moving discs) {steps:.3e} particle-steps/s ({raw:.3e} on the raw jump), {:.0} % of it in the two disc geometries",
                100.0 * 2.0 * steps / disc
            );
        });
    }
}
