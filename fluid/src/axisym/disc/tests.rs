#![allow(clippy::needless_range_loop)] // particle loops index several arrays

use std::f64::consts::PI;

use super::*;

struct Lcg(u64);
impl Lcg {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn cloud(
    nr: usize,
    nz: usize,
    ratio: f64,
    jitter: f64,
    hjitter: f64,
    seed: u64,
) -> (Vec<P2>, Vec<f64>) {
    let dx = 1e-4;
    let mut rng = Lcg(seed);
    let (mut x, mut h) = (Vec::new(), Vec::new());
    for l in 0..nz {
        for k in 0..nr {
            let mut j = || (2.0 * rng.uniform() - 1.0) * jitter * dx;
            x.push([((k as f64 + 0.5) * dx + j()).max(0.0), l as f64 * dx + j()]);
            h.push(ratio * dx * (1.0 + (2.0 * rng.uniform() - 1.0) * hjitter));
        }
    }
    (x, h)
}

/// ∫ r dA over the union of the discs (r ≥ 0; planar: its area ∫ dA), by a midpoint rule
/// on `n × n` cells.
fn union_volume(frame: Frame, x: &[P2], h: &[f64], n: usize) -> f64 {
    let edge = |d: usize, s: f64| x.iter().zip(h).map(move |(p, h)| p[d] + s * h);
    let lo = [
        match frame {
            Frame::Axisymmetric => 0.0,
            Frame::Planar => edge(0, -1.0).fold(f64::MAX, f64::min),
        },
        edge(1, -1.0).fold(f64::MAX, f64::min),
    ];
    let hi = [
        edge(0, 1.0).fold(f64::MIN, f64::max),
        edge(1, 1.0).fold(f64::MIN, f64::max),
    ];
    let (dr, dz) = ((hi[0] - lo[0]) / n as f64, (hi[1] - lo[1]) / n as f64);
    let mut v = 0.0;
    for a in 0..n {
        let r = lo[0] + (a as f64 + 0.5) * dr;
        let weight = match frame {
            Frame::Axisymmetric => r,
            Frame::Planar => 1.0,
        };
        for b in 0..n {
            let z = lo[1] + (b as f64 + 0.5) * dz;
            if x.iter()
                .zip(h)
                .any(|(p, h)| (r - p[0]).hypot(z - p[1]) < *h)
            {
                v += weight * dr * dz;
            }
        }
    }
    v
}

fn assert_identities(x: &[P2], h: &[f64], what: &str) -> Geometry {
    assert_identities_in(Frame::Axisymmetric, x, h, what)
}

/// Γ antisymmetric, Σ_j Γ_ij + Γ_i^b = (A_i, 0), V_i > 0, and A_i > 0 (axisymmetric) or
/// A_i = 0 (planar).
fn assert_identities_in(frame: Frame, x: &[P2], h: &[f64], what: &str) -> Geometry {
    let g = disc_geometry_in(frame, x, h).unwrap();
    let scale = h.iter().cloned().fold(0.0, f64::max);
    let tol = match frame {
        Frame::Axisymmetric => 1e-11 * scale * (x.iter().map(|p| p[0]).fold(0.0, f64::max) + scale),
        Frame::Planar => 1e-11 * scale,
    };
    for i in 0..x.len() {
        let mut sum = g.boundary[i];
        for (e, &j) in g.neighbours.row(i).iter().enumerate() {
            let k = g
                .neighbours
                .row(j as usize)
                .binary_search(&(i as u32))
                .unwrap();
            let back = g.gamma[g.neighbours.offset[j as usize] + k];
            let here = g.gamma[g.neighbours.offset[i] + e];
            assert!(
                (here[0] + back[0]).abs() < tol && (here[1] + back[1]).abs() < tol,
                "{what}: Γ_{i}{j} = {here:?}, Γ_{j}{i} = {back:?}"
            );
            sum[0] += here[0];
            sum[1] += here[1];
        }
        assert!(
            (sum[0] - g.area[i]).abs() < tol && sum[1].abs() < tol,
            "{what}: particle {i} at {:?}: Σ_j Γ_ij + Γ_i^b = {sum:?}, A_i = {:e}",
            x[i],
            g.area[i]
        );
        let area_ok = match frame {
            Frame::Axisymmetric => g.area[i] > 0.0,
            Frame::Planar => g.area[i] == 0.0,
        };
        assert!(
            g.volume[i] > 0.0 && area_ok,
            "{what}: particle {i}: {} {}",
            g.volume[i],
            g.area[i]
        );
    }
    g
}

#[test]
fn single_discs_have_pappus_volumes() {
    // Away from the axis: V = π R² a (Pappus), A = π R², Γ^b = (A, 0).
    let g = disc_geometry(&[[3e-3, 1e-3]], &[1e-3]).unwrap();
    assert!(
        (g.volume[0] - PI * 1e-6 * 3e-3).abs() < 1e-18,
        "{}",
        g.volume[0]
    );
    assert!((g.area[0] - PI * 1e-6).abs() < 1e-18);
    assert!((g.boundary[0][0] - PI * 1e-6).abs() < 1e-18 && g.boundary[0][1].abs() < 1e-18);
    // Centred on the axis: the half disc, ∫ r dA = 2R³/3, A = πR²/2.
    let g = disc_geometry(&[[0.0, 0.0]], &[1e-3]).unwrap();
    assert!((g.volume[0] - 2e-9 / 3.0).abs() < 1e-20, "{}", g.volume[0]);
    assert!((g.area[0] - 0.5 * PI * 1e-6).abs() < 1e-18, "{}", g.area[0]);
}

#[test]
fn identities_hold_on_lattices_and_jittered_clouds() {
    for ratio in [0.8, 1.0, 1.3, 1.6] {
        let (x, h) = cloud(7, 6, ratio, 0.0, 0.0, 1);
        assert_identities(&x, &h, &format!("lattice h/Δx = {ratio}"));
    }
    for seed in 1..6 {
        let (x, h) = cloud(8, 7, 1.2, 0.3, 0.25, seed);
        assert_identities(&x, &h, &format!("jittered, seed {seed}"));
    }
}

#[test]
fn the_volumes_fill_the_union() {
    // Σ V_i = ∫ r dA over the union: exact against a 1200² midpoint rule (error ~1e-3).
    let (x, h) = cloud(5, 4, 1.2, 0.3, 0.2, 9);
    let g = assert_identities(&x, &h, "union");
    let sum: f64 = g.volume.iter().sum();
    let grid = union_volume(Frame::Axisymmetric, &x, &h, 1200);
    assert!(
        (sum - grid).abs() < 2e-3 * grid,
        "Σ V {sum:e}, union {grid:e}"
    );
}

#[test]
fn interaction_vectors_are_continuous_in_the_positions() {
    // The square kernel's test case (a column i, j, k; k moved by ±1 nm, which there
    // changes Γ_ij by a quarter): with discs Γ_ij changes by O(ε) where k cuts i's circle
    // and by O(√ε) where it becomes tangent to it (k at 2 mm, i at 0, both of radius 1 mm).
    let gz = |zk: f64| {
        let x = [[5e-3, 0.0], [5e-3, 1e-3], [5e-3, zk]];
        let g = disc_geometry(&x, &[1e-3; 3]).unwrap();
        g.gamma[g.neighbours.offset[0]][1]
    };
    for (zk, bound) in [(1.6e-3, 1e-5), (2e-3, 1e-3)] {
        let (a, b) = (gz(zk + 1e-9), gz(zk - 1e-9));
        assert!((a - b).abs() < bound * a.abs(), "k at {zk}: {a:e} vs {b:e}");
    }
}

#[test]
fn bad_particles_are_named() {
    assert_eq!(
        disc_geometry(&[[-1e-3, 0.0]], &[1e-3]).unwrap_err(),
        DiscError::Invalid { i: 0 }
    );
    assert_eq!(
        disc_geometry(&[[1e-3, 0.0], [2e-3, 0.0], [1e-3, 0.0]], &[1e-3; 3]).unwrap_err(),
        DiscError::Coincident { i: 0, j: 2 }
    );
}

/// The sweep's reference: every arc between sorted cuts tested at its midpoint against
/// every neighbour's disc (O(n²) per particle, the first implementation).
fn own_row_by_midpoints(i: usize, x: &[P2], h: &[f64], row: &[u32]) -> Row {
    let (ci, rad) = (x[i], h[i]);
    let mut cuts: Vec<f64> = vec![0.0];
    // The neighbours' centres and squared radii, side by side for the coverage test.
    let (mut cen_r, mut cen_z, mut nh2) = (Vec::with_capacity(row.len()), Vec::new(), Vec::new());
    for &j in row {
        let j = j as usize;
        cen_r.push(x[j][0]);
        cen_z.push(x[j][1]);
        nh2.push(h[j] * h[j]);
    }
    // Neighbours whose disc holds the whole circle cover every arc; the others cut it.
    for &j in row {
        let j = j as usize;
        let (dr, dz) = (x[j][0] - ci[0], x[j][1] - ci[1]);
        let d = (dr * dr + dz * dz).sqrt();
        if d >= rad + h[j] || d <= (rad - h[j]).abs() {
            continue;
        }
        let phi = dz.atan2(dr);
        let alpha = ((rad * rad + d * d - h[j] * h[j]) / (2.0 * rad * d))
            .clamp(-1.0, 1.0)
            .acos();
        cuts.extend([(phi - alpha).rem_euclid(TAU), (phi + alpha).rem_euclid(TAU)]);
    }
    // The axis: the circle leaves r ≥ 0 where cos θ < −a/R.
    if ci[0] < rad {
        let t = (-ci[0] / rad).acos();
        cuts.extend([t, TAU - t]);
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    cuts.push(TAU);
    let mut out = Row {
        a: vec![[0.0; 2]; row.len()],
        b: vec![0.0; row.len()],
        c: vec![0.0; row.len()],
        own_volume: 0.0,
        own_area: 0.0,
        boundary: [0.0; 2],
    };
    let mut covering = Vec::with_capacity(row.len());
    let prims: Vec<(P2, f64)> = cuts
        .iter()
        .map(|&t| {
            let (s, c) = t.sin_cos();
            arc_primitive(ci[0], rad, t, s, c)
        })
        .collect();
    for (w, pw) in cuts.windows(2).zip(prims.windows(2)) {
        let (t0, t1) = (w[0], w[1]);
        if t1 <= t0 {
            continue;
        }
        let tm = 0.5 * (t0 + t1);
        let p = [ci[0] + rad * tm.cos(), ci[1] + rad * tm.sin()];
        if p[0] < 0.0 {
            continue;
        }
        covering.clear();
        for e in 0..row.len() {
            let (dr, dz) = (p[0] - cen_r[e], p[1] - cen_z[e]);
            if dr * dr + dz * dz < nh2[e] {
                covering.push(e);
            }
        }
        let (nr, v) = (
            [pw[1].0[0] - pw[0].0[0], pw[1].0[1] - pw[0].0[1]],
            pw[1].1 - pw[0].1,
        );
        let outside = covering.len() as f64;
        let inside = outside + 1.0;
        out.own_volume += v / inside;
        out.own_area += nr[0] / inside;
        if covering.is_empty() {
            out.boundary[0] += nr[0];
            out.boundary[1] += nr[1];
            continue;
        }
        let wgt = 1.0 / (inside * outside);
        for &e in &covering {
            out.a[e][0] += nr[0] * wgt;
            out.a[e][1] += nr[1] * wgt;
            out.b[e] += v * wgt;
            out.c[e] += nr[0] * wgt;
        }
    }
    out
}

#[test]
fn the_sweep_agrees_with_midpoint_tests() {
    for (seed, jitter, hjitter) in [(1, 0.0, 0.0), (2, 0.3, 0.0), (3, 0.45, 0.3), (4, 0.2, 0.5)] {
        let (x, h) = cloud(7, 6, 1.3, jitter, hjitter, seed);
        let x3: Vec<[f64; 3]> = x.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let nb = fvpm::Neighbours::find(&x3, &h);
        let nb = Neighbours {
            offset: nb.offset,
            index: nb.index,
        };
        for i in 0..x.len() {
            let (a, b) = (
                own_row(i, &x, &h, nb.row(i), false),
                own_row_by_midpoints(i, &x, &h, nb.row(i)),
            );
            let scale = h[i] * h[i] * (x[i][0] + h[i]);
            let close = |u: f64, v: f64| (u - v).abs() <= 1e-12 * scale;
            assert!(
                close(a.own_volume, b.own_volume) && close(a.own_area * h[i], b.own_area * h[i]),
                "seed {seed}, particle {i}"
            );
            assert!(
                close(a.boundary[0] * h[i], b.boundary[0] * h[i])
                    && close(a.boundary[1] * h[i], b.boundary[1] * h[i])
            );
            for e in 0..nb.row(i).len() {
                assert!(
                    close(a.a[e][0] * h[i], b.a[e][0] * h[i])
                        && close(a.a[e][1] * h[i], b.a[e][1] * h[i]),
                    "seed {seed}, particle {i}, neighbour {e}"
                );
                assert!(close(a.b[e], b.b[e]) && close(a.c[e] * h[i], b.c[e] * h[i]));
            }
        }
    }
}

/// The interface velocity ½(ẋ_i + ẋ_j) against the exact rate of change of the volumes
/// (the geometric conservation law dV_i/dt = Σ_j Γ_ij·ẋ_ij + Γ_i^b·ẋ_i): residual of each
/// row of a lattice (12 × 6, h = 1.2 Δx) whose rows `moving..` move along r at 1 m/s,
/// over A_i × 1 m/s.
fn gcl_residuals(moving: usize) -> Vec<f64> {
    let dx = 1e-4;
    let (mut x, mut h, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for l in 0..6 {
        for k in 0..12 {
            x.push([(k as f64 + 0.5) * dx, (l as f64 + 0.5) * dx]);
            h.push(1.2 * dx);
            v.push(if l < moving { [0.0, 0.0] } else { [1.0, 0.0] });
        }
    }
    let g = disc_geometry(&x, &h).expect("geometry");
    let d = 1e-9;
    let moved = |s: f64| -> Vec<P2> {
        x.iter()
            .zip(&v)
            .map(|(p, u)| [p[0] + s * u[0], p[1] + s * u[1]])
            .collect()
    };
    let gp = disc_geometry(&moved(d), &h).expect("geometry");
    let gm = disc_geometry(&moved(-d), &h).expect("geometry");
    // A particle in the middle of each row (the lattice's r-ends are cloud edges).
    (0..6)
        .map(|l| {
            let i = 12 * l + 6;
            let dvdt = (gp.volume[i] - gm.volume[i]) / (2.0 * d);
            let mut s = g.boundary[i][0] * v[i][0] + g.boundary[i][1] * v[i][1];
            for (e, &j) in g.neighbours.row(i).iter().enumerate() {
                let (j, k) = (j as usize, g.neighbours.offset[i] + e);
                let xd = [0.5 * (v[i][0] + v[j][0]), 0.5 * (v[i][1] + v[j][1])];
                s += g.gamma[k][0] * xd[0] + g.gamma[k][1] * xd[1];
            }
            (dvdt - s) / g.area[i]
        })
        .collect()
}

#[test]
fn the_midpoint_interface_velocity_breaks_the_gcl_across_a_velocity_jump() {
    // Uniform motion: exact (the identity Σ_j Γ_ij + Γ_i^b = (A_i, 0)), to the finite
    // difference's error.
    for (l, r) in gcl_residuals(0).iter().enumerate() {
        assert!(r.abs() < 1e-6, "row {l}: {r:.2e}");
    }
    // Two rows at rest under four sliding at 1 m/s (a film over a wall): the rows on
    // either side of the jump are off by 11.6 % and 11.9 % of A_i u, the next ones by
    // 0.7 % and 1.1 %, the rest exact (measured; pinned so that a change of the interface
    // velocity shows).
    let r = gcl_residuals(2);
    let pinned = [-0.0066, -0.116, 0.119, 0.011, 0.0, 0.0];
    for (l, (got, want)) in r.iter().zip(pinned).enumerate() {
        assert!(
            (got - want).abs() < 0.003,
            "row {l}: {got:.4} (pinned {want})"
        );
    }
}

#[test]
fn planar_discs_have_their_areas_and_close_their_interaction_vectors() {
    // One disc: V = πR², no boundary vector (∮ n dl = 0), wherever it is (x < 0 too).
    for c in [[3e-3, 1e-3], [-2e-3, 0.0], [12.5, -3.0]] {
        let g = disc_geometry_in(Frame::Planar, &[c], &[1e-3]).unwrap();
        assert!(
            (g.volume[0] - PI * 1e-6).abs() < 1e-15,
            "{c:?}: {}",
            g.volume[0]
        );
        assert!(g.boundary[0][0].abs() < 1e-15 && g.boundary[0][1].abs() < 1e-15);
        assert_eq!(g.area[0], 0.0);
    }
    // Lattices and jittered clouds straddling x = 0, and the same clouds 10 m away: the
    // identities hold, and the volumes do not depend on where the cloud is (they are
    // taken about each particle's own centre).
    for seed in 1..5 {
        let (x, h) = cloud(8, 7, 1.2, 0.3, 0.25, seed);
        let x: Vec<P2> = x.iter().map(|p| [p[0] - 4e-4, p[1]]).collect();
        let near = assert_identities_in(Frame::Planar, &x, &h, &format!("jittered, seed {seed}"));
        let far: Vec<P2> = x.iter().map(|p| [p[0] + 10.0, p[1] - 7.0]).collect();
        let g = assert_identities_in(Frame::Planar, &far, &h, &format!("far, seed {seed}"));
        for i in 0..x.len() {
            assert!(
                (g.volume[i] - near.volume[i]).abs() < 1e-9 * near.volume[i],
                "seed {seed}, particle {i}: {} vs {}",
                g.volume[i],
                near.volume[i]
            );
        }
    }
    for ratio in [0.8, 1.0, 1.3, 1.6] {
        let (x, h) = cloud(7, 6, ratio, 0.0, 0.0, 1);
        assert_identities_in(Frame::Planar, &x, &h, &format!("lattice h/Δx = {ratio}"));
    }
    // Σ V_i is the union's area (1200² midpoint rule, error ~1e-3).
    let (x, h) = cloud(5, 4, 1.2, 0.3, 0.2, 9);
    let x: Vec<P2> = x.iter().map(|p| [p[0] - 2e-4, p[1]]).collect();
    let g = assert_identities_in(Frame::Planar, &x, &h, "union");
    let sum: f64 = g.volume.iter().sum();
    let area = union_volume(Frame::Planar, &x, &h, 1200);
    assert!(
        (sum - area).abs() < 2e-3 * area,
        "Σ V {sum:e}, union {area:e}"
    );
}

#[test]
fn the_parts_of_the_interaction_vectors_give_the_volumes_rate_exactly() {
    // The geometric conservation law: with particles moving at random velocities ẋ,
    // dV_i/dt (central difference, ±1 ns) = ẋ_i·Γ_i^b + Σ_j (A_ij·ẋ_i − A_ji·ẋ_j) to 1e-6 of
    // the largest rate, in both frames; the mean interface velocity ½(ẋ_i + ẋ_j) on Γ_ij
    // misses it by more than 10 % of the largest rate (measured 25–100 % of a particle's).
    for frame in [Frame::Planar, Frame::Axisymmetric] {
        let (x, h) = cloud(8, 7, 1.2, 0.3, 0.1, 3);
        let x: Vec<P2> = match frame {
            Frame::Planar => x.iter().map(|p| [p[0] - 4e-4, p[1]]).collect(),
            Frame::Axisymmetric => x.iter().map(|p| [p[0] + 1e-4, p[1]]).collect(),
        };
        let mut rng = Lcg(77);
        let v: Vec<P2> = x
            .iter()
            .map(|_| [2.0 * rng.uniform() - 1.0, 2.0 * rng.uniform() - 1.0])
            .collect();
        let eps = 1e-9;
        let at = |s: f64| -> Vec<P2> {
            x.iter()
                .zip(&v)
                .map(|(p, w)| [p[0] + s * w[0], p[1] + s * w[1]])
                .collect()
        };
        let g = disc_geometry_in(frame, &x, &h).unwrap();
        let gp = disc_geometry_in(frame, &at(eps), &h).unwrap();
        let gm = disc_geometry_in(frame, &at(-eps), &h).unwrap();
        let (mut worst_exact, mut worst_mean, mut largest) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..x.len() {
            let rate = (gp.volume[i] - gm.volume[i]) / (2.0 * eps);
            let own = g.boundary[i][0] * v[i][0] + g.boundary[i][1] * v[i][1];
            let (mut exact, mut mean) = (own, own);
            for (e, &j) in g.neighbours.row(i).iter().enumerate() {
                let j = j as usize;
                let k = g.neighbours.offset[i] + e;
                let (gij, [a, b]) = (g.gamma[k], g.parts[k]);
                assert!(
                    (a[0] - b[0] - gij[0]).abs() < 1e-15 && (a[1] - b[1] - gij[1]).abs() < 1e-15,
                    "Γ_ij = A_ij − A_ji"
                );
                exact += a[0] * v[i][0] + a[1] * v[i][1] - b[0] * v[j][0] - b[1] * v[j][1];
                let w = [0.5 * (v[i][0] + v[j][0]), 0.5 * (v[i][1] + v[j][1])];
                mean += gij[0] * w[0] + gij[1] * w[1];
            }
            worst_exact = worst_exact.max((exact - rate).abs());
            worst_mean = worst_mean.max((mean - rate).abs());
            largest = largest.max(rate.abs());
        }
        assert!(
            worst_exact < 1e-6 * largest,
            "{frame:?}: {worst_exact:e} of {largest:e}"
        );
        assert!(
            worst_mean > 0.1 * largest,
            "{frame:?}: {worst_mean:e} of {largest:e}"
        );
    }
}

#[test]
fn a_wall_row_takes_a_share_of_the_first_fluid_rows_gradient() {
    // The gradient stencil ½ Σ_j d_j ⊗ Γ_ij / V_i (the identity for a linear field) of a
    // planar lattice (radius 1.2 Δx) whose two bottom rows are walls: the first fluid row
    // gets 0.712 of its ∂/∂x and 0.5 of its ∂/∂y from its fluid neighbours, the rest from
    // the wall's (0.288, 0.5); the second 0.967 / 0.749; from the third on all. A mirror
    // wall's image pressure is the fluid particle's own (plus the hydrostatic part), so
    // the pressure gradient along the wall reaches the first row at 0.712 (README: the
    // dam break's bed row).
    let dx = 1e-3;
    let (mut x, mut h) = (Vec::new(), Vec::new());
    for l in 0..12 {
        for k in 0..12 {
            x.push([k as f64 * dx, l as f64 * dx]);
            h.push(1.2 * dx);
        }
    }
    let g = disc_geometry_in(Frame::Planar, &x, &h).unwrap();
    for (row, want) in [(2usize, [0.712, 0.5]), (3, [0.967, 0.749]), (4, [1.0, 1.0])] {
        let i = row * 12 + 6;
        let (mut fluid, mut all) = ([0.0; 2], [0.0; 2]);
        for (e, &j) in g.neighbours.row(i).iter().enumerate() {
            let j = j as usize;
            let gij = g.gamma[g.neighbours.offset[i] + e];
            let d = [x[j][0] - x[i][0], x[j][1] - x[i][1]];
            let s = [
                0.5 * d[0] * gij[0] / g.volume[i],
                0.5 * d[1] * gij[1] / g.volume[i],
            ];
            if j / 12 >= 2 {
                fluid[0] += s[0];
                fluid[1] += s[1];
            }
            all[0] += s[0];
            all[1] += s[1];
        }
        for k in 0..2 {
            assert!((fluid[k] - want[k]).abs() < 2e-3, "row {row}: {fluid:?}");
            assert!((all[k] - 1.0).abs() < 1e-9, "row {row}: {all:?}");
        }
    }
}

#[test]
fn a_periodic_cell_has_the_geometry_of_its_tiled_copies() {
    // A jittered cloud on a periodic cell (along z on the axisymmetric frame, along x in
    // the plane) against the middle of three copies tiled along that axis: the middle
    // copy's particles have the same neighbours (by original), interaction vectors,
    // boundary vectors, volumes and areas, to round-off.
    for (frame, axis) in [(Frame::Axisymmetric, 1), (Frame::Planar, 0)] {
        let (nr, nz) = (6, 8);
        let (x, h) = cloud(nr, nz, 1.2, 0.3, 0.1, 7);
        let dx = 1e-4;
        let (start, length) = match axis {
            1 => (-0.5 * dx, nz as f64 * dx),
            _ => (0.0, nr as f64 * dx),
        };
        let period = Periodic {
            axis,
            start,
            length,
        };
        let g = disc_geometry_periodic(frame, Some(period), &x, &h).unwrap();
        assert_eq!(g.period, Some(period));
        let n = x.len();
        let (mut xt, mut ht) = (Vec::new(), Vec::new());
        for copy in [-1.0, 0.0, 1.0] {
            for (p, &r) in x.iter().zip(&h) {
                let mut q = *p;
                q[axis] += copy * length;
                xt.push(q);
                ht.push(r);
            }
        }
        let t = disc_geometry_in(frame, &xt, &ht).unwrap();
        let scale = match frame {
            Frame::Axisymmetric => 1e-12 * dx * dx,
            Frame::Planar => 1e-12 * dx,
        };
        for i in 0..n {
            let m = n + i;
            let mut tiled: Vec<(u32, P2)> = t
                .neighbours
                .row(m)
                .iter()
                .zip(&t.gamma[t.neighbours.offset[m]..t.neighbours.offset[m + 1]])
                .map(|(&j, &gam)| (j % n as u32, gam))
                .collect();
            tiled.sort_by_key(|e| e.0);
            let row: Vec<u32> = g.neighbours.row(i).to_vec();
            assert_eq!(
                row,
                tiled.iter().map(|e| e.0).collect::<Vec<_>>(),
                "{frame:?} {i}"
            );
            for (e, (_, want)) in tiled.iter().enumerate() {
                let got = g.gamma[g.neighbours.offset[i] + e];
                assert!(
                    (got[0] - want[0]).abs() < scale && (got[1] - want[1]).abs() < scale,
                    "{frame:?} {i}: {got:?} against {want:?}"
                );
            }
            assert!(
                (g.volume[i] / t.volume[m] - 1.0).abs() < 1e-10,
                "{frame:?} {i}"
            );
            assert!((g.area[i] - t.area[m]).abs() < scale, "{frame:?} {i}");
            for d in 0..2 {
                assert!((g.boundary[i][d] - t.boundary[m][d]).abs() < scale);
            }
            let o = g.offset(&x, i, row[0] as usize);
            assert!(o[axis].abs() < 0.5 * length);
        }
    }
    // Cells that cannot be built are named.
    let (x, h) = cloud(4, 8, 1.2, 0.0, 0.0, 1);
    let bad = |axis, length| {
        disc_geometry_periodic(
            Frame::Axisymmetric,
            Some(Periodic {
                axis,
                start: -0.5e-4,
                length,
            }),
            &x,
            &h,
        )
    };
    assert!(matches!(bad(0, 8e-4), Err(DiscError::Period(_))));
    assert!(matches!(bad(1, 4e-4), Err(DiscError::Period(_))));
    assert!(matches!(bad(1, 6e-4), Err(DiscError::Outside { .. })));
}
