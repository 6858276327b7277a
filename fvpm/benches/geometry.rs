//! Cost and accuracy of the top-hat geometry (interaction vectors, boundary vectors,
//! volumes): the exact line-integral method against Fibonacci surface quadratures of
//! increasing point count, on a jittered cubic block. Run:
//! `cargo bench -p fvpm --bench geometry` (block side and h/Δx: `-- 16 1.3`; `-- 16 1.3 cube`: the cubes only).
//!
//! Then the cube-supported kernels' exact geometry (`fvpm::cube`) on the same positions,
//! at three half-widths.
//!
//! Errors are against the exact method: the largest |ΔΓ_ij| over the largest |Γ_ij|,
//! the largest relative volume error, and the largest |Σ_j Γ_ij + Γ_i^b| over h².

use std::time::Instant;

use fvpm::vec3::{add, norm, sub};
use fvpm::{Geometry, Method, Neighbours, cube, geometry};

fn block(n: usize, ratio: f64) -> (Vec<[f64; 3]>, Vec<f64>) {
    let mut s = 3u64;
    let mut r = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut x = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                x.push([
                    i as f64 + 0.1 * r(),
                    j as f64 + 0.1 * r(),
                    k as f64 + 0.1 * r(),
                ]);
            }
        }
    }
    let h = vec![ratio; x.len()];
    (x, h)
}

fn closure_error(g: &Geometry, nb: &Neighbours, h: &[f64]) -> f64 {
    (0..h.len())
        .map(|i| {
            let mut s = g.boundary[i];
            for k in nb.offset[i]..nb.offset[i + 1] {
                s = add(s, g.gamma[k]);
            }
            norm(s) / (h[i] * h[i])
        })
        .fold(0.0, f64::max)
}

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n = args.first().map_or(16, |&v| v as usize);
    let ratio = args.get(1).copied().unwrap_or(1.3);
    let (x, h) = block(n, ratio);
    let t = Instant::now();
    let nb = Neighbours::find(&x, &h);
    let t_nb = t.elapsed().as_secs_f64();
    println!(
        "{} particles (block {n}³, h/Δx = {ratio}), {:.1} neighbours each, {} threads; neighbour search {:.3} s",
        x.len(),
        nb.index.len() as f64 / x.len() as f64,
        rayon::current_num_threads(),
        t_nb
    );
    let time = |m: Method| {
        let mut best = f64::INFINITY;
        let mut g = None;
        for _ in 0..3 {
            let t = Instant::now();
            g = Some(geometry(&x, &h, &nb, m).expect("geometry"));
            best = best.min(t.elapsed().as_secs_f64());
        }
        (g.expect("ran"), best)
    };
    if std::env::args().any(|a| a == "cube") {
        cubes(&x);
        return;
    }
    let (exact, t_exact) = time(Method::Exact);
    let gmax = exact.gamma.iter().map(|g| norm(*g)).fold(0.0, f64::max);
    println!(
        "{:<22} {:>10} {:>13} {:>10} {:>10} {:>10}",
        "method", "wall s", "particles/s", "Γ error", "V error", "closure"
    );
    println!(
        "{:<22} {:>10.3} {:>13.3e} {:>10.1e} {:>10.1e} {:>10.1e}",
        "exact",
        t_exact,
        x.len() as f64 / t_exact,
        0.0,
        0.0,
        closure_error(&exact, &nb, &h)
    );
    for points in [100, 400, 1600, 6400] {
        let (g, t) = time(Method::Surface { points });
        let eg = g
            .gamma
            .iter()
            .zip(&exact.gamma)
            .map(|(a, b)| norm(sub(*a, *b)))
            .fold(0.0, f64::max)
            / gmax;
        let ev = g
            .volume
            .iter()
            .zip(&exact.volume)
            .map(|(a, b)| (a / b - 1.0).abs())
            .fold(0.0, f64::max);
        println!(
            "{:<22} {:>10.3} {:>13.3e} {:>10.1e} {:>10.1e} {:>10.1e}",
            format!("surface, {points} points"),
            t,
            x.len() as f64 / t,
            eg,
            ev,
            closure_error(&g, &nb, &h)
        );
    }
    cubes(&x);
}

/// Cube-supported kernels on the same positions (`cube::geometry`, exact): the
/// half-width of the sphere's volume, and ratios either side.
fn cubes(x: &[[f64; 3]]) {
    let ratio = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse::<f64>().ok())
        .nth(1)
        .unwrap_or(1.3);
    println!(
        "{:<22} {:>10} {:>13} {:>10} {:>10} {:>10}",
        "cube half-width/Δx", "wall s", "particles/s", "neighbours", "search s", "closure"
    );
    let equal = ratio * (std::f64::consts::PI / 6.0).cbrt();
    for half in [0.75, equal, 1.1] {
        let hc = vec![half; x.len()];
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut out = None;
        for _ in 0..3 {
            let t = Instant::now();
            let nb = Neighbours::find_cubes(x, &hc);
            let t_nb = t.elapsed().as_secs_f64();
            let g = cube::geometry(x, &hc, &nb).expect("cube geometry");
            best = (
                best.0.min(t.elapsed().as_secs_f64() - t_nb),
                best.1.min(t_nb),
            );
            out = Some((nb, g));
        }
        let (nb, g) = out.expect("ran");
        println!(
            "{:<22} {:>10.3} {:>13.3e} {:>10.1} {:>10.3} {:>10.1e}",
            format!("{half:.3}"),
            best.0,
            x.len() as f64 / best.0,
            nb.index.len() as f64 / x.len() as f64,
            best.1,
            closure_error(&g, &nb, &hc)
        );
    }
}
