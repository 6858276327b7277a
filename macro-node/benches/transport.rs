//! Sediment transport throughput: sediment-steps per second over the analytic
//! impinging-jet field of `scenes/jet_analytic.toml`, and where the time goes (the same
//! run with parts switched off, and the flow-field evaluation alone); the same over the
//! imported OpenFOAM jet of `scenes/jet_openfoam` (an unstructured wedge, revolved). Run:
//! `cargo bench -p macro-node --bench transport` (sediment count: `-- 6000`).
//!
//! Each line is the best of three runs (the machine is shared); ratios are between lines
//! of one invocation.

use std::time::Instant;

use macro_node::run::{Closure, Setup, run};
use macro_node::scene::Scene;

const ALL: &str =
    "[\"drag\", \"pressure-gradient\", \"added-mass\", \"lift\", \"buoyancy\", \"gravity\"]";

fn scene(forces: &str, eddies: bool, collisions: bool) -> Scene {
    let text = include_str!("../../scenes/jet_analytic.toml")
        .replace(ALL, forces)
        .replace("eddies = true", &format!("eddies = {eddies}"))
        .replace("collisions = true", &format!("collisions = {collisions}"));
    Scene::parse(&text, "bench").expect("bench scene")
}

/// (sediment-steps, best wall time s) of `count` sediments on `threads` threads.
fn measure(scene: &Scene, count: u32, threads: usize) -> (u64, f64) {
    let setup = Setup::new(scene.clone(), Closure::Correlation, 1).expect("setup");
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..3 {
        let t = Instant::now();
        let r = run(&setup, count, threads, 0, &|_| {});
        best = best.min(t.elapsed().as_secs_f64());
        steps = r.sediment_steps;
    }
    (steps, best)
}

fn main() {
    let count: u32 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(3000);
    println!("sediment transport over the analytic jet, {count} sediments (best of 3)");
    println!(
        "{:<54} {:>7} {:>11} {:>8} {:>10}",
        "configuration", "threads", "steps", "wall s", "steps/s"
    );
    let basic = "[\"drag\", \"buoyancy\", \"gravity\"]";
    let rows = [
        (
            "all forces + eddies, independent tracks",
            scene(ALL, true, false),
            1,
        ),
        (
            "all forces + eddies, independent tracks",
            scene(ALL, true, false),
            2,
        ),
        ("all forces, no eddies", scene(ALL, false, false), 1),
        (
            "drag + gravity + buoyancy, no eddies",
            scene(basic, false, false),
            1,
        ),
        (
            "all forces + eddies + collisions (shipped scene)",
            scene(ALL, true, true),
            1,
        ),
        (
            "all forces + eddies + collisions (shipped scene)",
            scene(ALL, true, true),
            2,
        ),
    ];
    for (name, s, threads) in rows {
        let (steps, wall) = measure(&s, count, threads);
        println!(
            "{name:<54} {threads:>7} {steps:>11} {wall:>8.3} {:>10.3e}",
            steps as f64 / wall
        );
    }
    // The imported OpenFOAM jet (no collisions: each sediment tracked alone).
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/jet_openfoam");
    let mut imported = Scene::load(&dir.join("jet.toml")).expect("OpenFOAM scene");
    imported.fluid.file = Some(dir.join("internal.vtu").display().to_string());
    imported.sediment.collisions = false;
    let (steps, wall) = measure(&imported, count, 1);
    println!(
        "{:<54} {:>7} {steps:>11} {wall:>8.3} {:>10.3e}",
        "imported OpenFOAM jet, all forces, independent tracks",
        1,
        steps as f64 / wall
    );
    // The flow fields alone, at points spread over the jet's domain.
    let analytic = Setup::new(scene(ALL, true, false), Closure::Correlation, 1).expect("setup");
    let t = Instant::now();
    let openfoam = Setup::new(imported, Closure::Correlation, 1).expect("setup");
    println!(
        "{:<54} {:>7} {:>11} {:>8.3}",
        "imported OpenFOAM jet: read, split, index",
        1,
        "",
        t.elapsed().as_secs_f64()
    );
    for (name, setup) in [
        ("impinging-jet field sample alone", &analytic),
        ("imported OpenFOAM field sample alone", &openfoam),
    ] {
        sample_rate(name, setup.flow.as_ref());
    }
}

fn sample_rate(name: &str, flow: &dyn macro_node::flow::FlowField) {
    let n = 2_000_000u64;
    let mut best = f64::INFINITY;
    let mut sink = 0.0;
    for _ in 0..3 {
        let t = Instant::now();
        for i in 0..n {
            let f = (i as f64 * 0.618_033_988_749_895).fract();
            let x = [
                6e-3 * (f - 0.5),
                6e-3 * ((f * 7.0).fract() - 0.5),
                5e-3 * (f * 13.0).fract(),
            ];
            let s = flow.sample(x, 0.0);
            sink += s.velocity[2] + s.k;
        }
        best = best.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{:<54} {:>7} {:>11} {:>8.3} {:>10.3e} samples/s (checksum {sink:.3e})",
        name,
        1,
        n,
        best,
        n as f64 / best
    );
}
