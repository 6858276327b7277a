// Index loops over particles read as the formulas do.
#![allow(clippy::needless_range_loop)]

use super::*;
use crate::Lcg;
use crate::vec3::{add, norm, sub};

/// The sorted distinct values of `v`, in place.
fn sort_dedup(v: &mut Vec<f64>) {
    v.sort_unstable_by(f64::total_cmp);
    v.dedup();
}

/// Γ_ij (dense), Γ_i^b and V_i by brute force: the cells of the grid every cube's faces
/// make, each cell's covering set as a bit mask, and the plane formula of the module's
/// doc applied on every cell face (at most 64 cubes).
struct Reference {
    gamma: Vec<Vec<V3>>,
    boundary: Vec<V3>,
    volume: Vec<f64>,
}

fn reference(x: &[V3], h: &[f64]) -> Reference {
    let n = x.len();
    assert!(n <= 64);
    let lo: Vec<V3> = x.iter().zip(h).map(|(p, r)| p.map(|c| c - r)).collect();
    let hi: Vec<V3> = x.iter().zip(h).map(|(p, r)| p.map(|c| c + r)).collect();
    let edges: [Vec<f64>; 3] = std::array::from_fn(|d| {
        let mut e: Vec<f64> = lo.iter().chain(&hi).map(|p| p[d]).collect();
        sort_dedup(&mut e);
        e
    });
    let dims: [usize; 3] = std::array::from_fn(|d| edges[d].len() - 1);
    let width = |d: usize, k: usize| edges[d][k + 1] - edges[d][k];
    let mid = |d: usize, k: usize| 0.5 * (edges[d][k] + edges[d][k + 1]);
    // Covering masks, with one cell of nothing around the grid.
    let mask = |c: [isize; 3]| -> u64 {
        if (0..3).any(|d| c[d] < 0 || c[d] >= dims[d] as isize) {
            return 0;
        }
        let p: V3 = std::array::from_fn(|d| mid(d, c[d] as usize));
        (0..n)
            .filter(|&i| (0..3).all(|d| lo[i][d] < p[d] && p[d] < hi[i][d]))
            .fold(0, |m, i| m | 1 << i)
    };
    let mut out = Reference {
        gamma: vec![vec![[0.0; 3]; n]; n],
        boundary: vec![[0.0; 3]; n],
        volume: vec![0.0; n],
    };
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        for kb in 0..dims[b] {
            for kc in 0..dims[c] {
                let area = width(b, kb) * width(c, kc);
                let mut cell = [0isize; 3];
                cell[b] = kb as isize;
                cell[c] = kc as isize;
                for ka in -1..dims[a] as isize {
                    cell[a] = ka;
                    let left = mask(cell);
                    cell[a] = ka + 1;
                    let right = mask(cell);
                    if a == 0 && ka >= 0 {
                        let vol = area * width(0, ka as usize);
                        let sigma = f64::from(left.count_ones());
                        for i in (0..n).filter(|&i| left >> i & 1 == 1) {
                            out.volume[i] += vol / sigma;
                        }
                    }
                    if left == right {
                        continue;
                    }
                    let (sl, sr) = (f64::from(left.count_ones()), f64::from(right.count_ones()));
                    let on = |m: u64, i: usize| f64::from((m >> i & 1) as u8);
                    if sl > 0.0 && sr > 0.0 {
                        for i in 0..n {
                            for j in 0..n {
                                let f = on(left, i) * on(right, j) - on(left, j) * on(right, i);
                                out.gamma[i][j][a] += f * area / (sl * sr);
                            }
                        }
                    } else if sr == 0.0 {
                        for i in (0..n).filter(|&i| left >> i & 1 == 1) {
                            out.boundary[i][a] += area / sl;
                        }
                    } else {
                        for i in (0..n).filter(|&i| right >> i & 1 == 1) {
                            out.boundary[i][a] -= area / sr;
                        }
                    }
                }
            }
        }
    }
    out
}

/// The geometry of `x`, `h` checked against the brute force to `tol` (of h²), with the
/// identity Σ_j Γ_ij + Γ_i^b = 0 and the volumes summing to the union's.
fn check(x: &[V3], h: &[f64], tol: f64) {
    let nb = Neighbours::find_cubes(x, h);
    let g = geometry(x, h, &nb).expect("geometry");
    let r = reference(x, h);
    let scale = h.iter().fold(0.0_f64, |m, &v| m.max(v)).powi(2);
    let mut checked = 0;
    for i in 0..x.len() {
        let mut sum = g.boundary[i];
        for (k, &j) in nb.row(i).iter().enumerate() {
            let gij = g.gamma[nb.offset[i] + k];
            let want = r.gamma[i][j as usize];
            assert!(
                norm(sub(gij, want)) < tol * scale,
                "Γ_{i}{j}: {gij:?} against {want:?}"
            );
            sum = add(sum, gij);
            checked += usize::from(norm(want) > 1e-3 * scale);
        }
        // Pairs the search left out have no interaction.
        for j in 0..x.len() {
            if nb.position(i, j as u32).is_none() {
                assert!(norm(r.gamma[i][j]) < tol * scale, "Γ_{i}{j} missed");
            }
        }
        assert!(
            norm(sub(g.boundary[i], r.boundary[i])) < tol * scale,
            "Γ_{i}^b: {:?} against {:?}",
            g.boundary[i],
            r.boundary[i]
        );
        assert!(norm(sum) < tol * scale, "Σ_j Γ_{i}j + Γ_{i}^b = {sum:?}");
        assert!(
            (g.volume[i] - r.volume[i]).abs() < tol * scale * h[i],
            "V_{i}: {} against {}",
            g.volume[i],
            r.volume[i]
        );
    }
    assert!(checked > x.len(), "only {checked} interactions checked");
}

fn lattice(n: usize, jitter: f64, seed: u64) -> Vec<V3> {
    let mut lcg = Lcg(seed);
    let mut x = Vec::new();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let mut r = || jitter * (lcg.uniform() - 0.5);
                x.push([i as f64 + r(), j as f64 + r(), k as f64 + r()]);
            }
        }
    }
    x
}

#[test]
fn jittered_cubes_of_several_sizes_match_the_brute_force() {
    let x = lattice(3, 0.4, 7);
    let mut lcg = Lcg(11);
    let h: Vec<f64> = x.iter().map(|_| 0.6 + 0.5 * lcg.uniform()).collect();
    check(&x, &h, 1e-12);
}

#[test]
fn a_lattice_with_many_faces_in_one_plane_matches_the_brute_force() {
    // h = 1.2 Δx: the faces of a lattice's rows lie in common planes facing the same way.
    let x = lattice(3, 0.0, 1);
    check(&x, &vec![1.2; x.len()], 1e-12);
    // h = Δx: also faces meeting face to face (x_j − x_i = h_i + h_j): such cubes
    // interact, in the limit of smoothed edges, as the brute force reads them.
    check(&x, &vec![1.0; x.len()], 1e-12);
    // A fixed wall lattice under a jittered fluid block.
    let mut x = lattice(3, 0.3, 5);
    for i in 0..4 {
        for j in 0..4 {
            x.push([i as f64 - 0.5, j as f64 - 0.5, -1.0]);
        }
    }
    check(&x, &vec![0.9; x.len()], 1e-12);
    // Cubes that tile space (h = Δx/2) at spacings that are not exact in binary: every
    // face meets a face, decided on the same x ± h by the search and the geometry.
    let x: Vec<V3> = lattice(3, 0.0, 1)
        .iter()
        .map(|p| p.map(|c| 0.3 + 0.1 * c))
        .collect();
    check(&x, &vec![0.05; x.len()], 1e-12);
}

#[test]
fn two_cubes_interact_through_their_cross_section_whatever_their_overlap() {
    // Half-width 1 m, 0 < d < 2 m apart on x: Γ_01 = 4 m² e_x (the cross-section, as the
    // one-dimensional top hat's is 1), V_0 = 4 + 2d m³ (its own part and half the shared).
    for d in [0.3, 1.0, 1.7] {
        let x = [[0.0, 0.0, 0.0], [d, 0.0, 0.0]];
        let h = [1.0, 1.0];
        let nb = Neighbours::find_cubes(&x, &h);
        let g = geometry(&x, &h, &nb).unwrap();
        assert!(
            norm(sub(g.gamma[0], [4.0, 0.0, 0.0])) < 1e-13,
            "{:?}",
            g.gamma[0]
        );
        assert!(norm(add(g.gamma[0], g.boundary[0])) < 1e-13);
        assert!(
            (g.volume[0] - (4.0 + 2.0 * d)).abs() < 1e-13,
            "{}",
            g.volume[0]
        );
        assert!((g.volume[1] - (4.0 + 2.0 * d)).abs() < 1e-13);
    }
}

#[test]
fn coincident_and_invalid_cubes_are_refused() {
    let x = [[0.0; 3], [0.5, 0.0, 0.0], [0.0; 3]];
    let h = [1.0; 3];
    let nb = Neighbours::find_cubes(&x, &h);
    assert_eq!(
        geometry(&x, &h, &nb),
        Err(GeometryError::Coincident { i: 0, j: 2 })
    );
    let h = [1.0, 0.0, 1.0];
    assert_eq!(
        geometry(&x, &h, &Neighbours::find_cubes(&x, &h)),
        Err(GeometryError::Invalid { i: 1 })
    );
}

#[test]
fn cube_neighbours_are_the_overlapping_cubes() {
    let x = lattice(5, 0.5, 3);
    let mut lcg = Lcg(9);
    let h: Vec<f64> = x.iter().map(|_| 0.4 + 0.6 * lcg.uniform()).collect();
    let nb = Neighbours::find_cubes(&x, &h);
    for i in 0..x.len() {
        let want: Vec<u32> = (0..x.len() as u32)
            .filter(|&j| {
                let j = j as usize;
                // A cube's (low, high) face on axis d.
                let ends = |k: usize, d: usize| (x[k][d] - h[k], x[k][d] + h[k]);
                j != i
                    && (0..3).all(|d| ends(i, d).0 <= ends(j, d).1 && ends(j, d).0 <= ends(i, d).1)
                    && (0..3)
                        .filter(|&d| ends(i, d).0 == ends(j, d).1 || ends(j, d).0 == ends(i, d).1)
                        .count()
                        <= 1
            })
            .collect();
        assert_eq!(nb.row(i), &want[..], "row {i}");
    }
}

/// Positions, half-widths, the number of particles, and the images' sources and axes.
type MirroredBlock = (Vec<V3>, Vec<f64>, usize, Vec<usize>, Vec<[bool; 3]>);

/// A jittered block against the planes x = 0 and y = 0 and its images across both (every
/// particle within two kernel sizes of a plane, the corner's across both), as the 3-D
/// solver makes them, less the images `drop`.
fn mirrored_block(drop: &[usize]) -> MirroredBlock {
    let mut lcg = Lcg(11);
    let (mut x, mut h) = (Vec::new(), Vec::new());
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..3 {
                let mut r = || 0.3 * (lcg.uniform() - 0.5);
                x.push([0.5 + i as f64 + r(), 0.5 + j as f64 + r(), k as f64 + r()]);
                h.push(0.6 + 0.2 * lcg.uniform());
            }
        }
    }
    let real = x.len();
    let reach = 2.0 * h.iter().fold(0.0_f64, |m, &v| m.max(v));
    let (mut source, mut flip) = (Vec::new(), Vec::new());
    for q in 0..real {
        for m in 1..4u8 {
            let f = [m & 1 == 1, m & 2 == 2, false];
            if (0..2).all(|d| !f[d] || x[q][d] < reach) {
                source.push(q);
                flip.push(f);
            }
        }
    }
    let kept: Vec<usize> = (0..source.len()).filter(|k| !drop.contains(k)).collect();
    let (source, flip): (Vec<usize>, Vec<[bool; 3]>) =
        kept.iter().map(|&k| (source[k], flip[k])).unzip();
    for (&q, f) in source.iter().zip(&flip) {
        x.push(std::array::from_fn(
            |d| if f[d] { -x[q][d] } else { x[q][d] },
        ));
        h.push(h[q]);
    }
    (x, h, real, source, flip)
}

/// Γ, volumes and boundary vectors of the particles (`0..real`) in `taken` against
/// `direct` (to 10⁻¹²), `entry(i, e)` seeing each compared entry's difference e; the
/// number compared and the number of entries between images that differ (by more than
/// 10⁻⁶: the whole cloud's where the truncated one's edge is).
fn compare_rows(
    nb: &Neighbours,
    (direct, taken): (&Geometry, &Geometry),
    real: usize,
    mut entry: impl FnMut(usize, f64),
) -> (usize, usize) {
    let tol = 1e-12;
    let (mut compared, mut whole_cloud) = (0, 0);
    for i in 0..direct.volume.len() {
        for (s, &j) in nb.row(i).iter().enumerate() {
            let k = nb.offset[i] + s;
            let e = norm(sub(direct.gamma[k], taken.gamma[k]));
            if i < real || (j as usize) < real {
                assert!(e < tol, "Γ_{i},{j} {e:e}");
                compared += 1;
                entry(i, e);
            } else if e > 1e-6 {
                whole_cloud += 1;
            }
        }
    }
    for i in 0..real {
        let e = (direct.volume[i] - taken.volume[i]).abs();
        assert!(e < tol, "V_{i} {e:e}");
        let e = norm(sub(direct.boundary[i], taken.boundary[i]));
        assert!(e < tol, "Γ_{i}^b {e:e}");
    }
    (compared, whole_cloud)
}

#[test]
fn images_take_their_sources_rows_reflected() {
    // Whole, and with images missing: the rows that meet them are computed, the rest
    // still reflected (exact here because no dropped image reaches a cube whose entries
    // are compared, which the function's precondition asks for in general).
    for drop in [&[][..], &[0, 7, 19][..]] {
        let (x, h, real, source, flip) = mirrored_block(drop);
        assert!(source.len() > 40, "{} images", source.len());
        let nb = Neighbours::find_cubes(&x, &h);
        let direct = geometry(&x, &h, &nb).unwrap();
        let mirrors = Mirrors {
            real,
            source: &source,
            flip: &flip,
            shift: &[],
        };
        let by_reflection = geometry_mirrored(&x, &h, &nb, mirrors).unwrap();
        let (compared, whole_cloud) = compare_rows(&nb, (&direct, &by_reflection), real, |_, _| {});
        assert!(compared > 900, "{compared} (drop {drop:?})");
        assert!(
            whole_cloud > 0,
            "the images' rows were computed, not reflected"
        );
    }
}

#[test]
fn moved_images_take_their_sources_rows() {
    // A jittered 4 × 4 × 3 block in a cell periodic along x and y (4 m) on the symmetry
    // plane z = 0, with the images the 3-D solver makes (every particle within two kernel
    // sizes of an end or the plane, moved a cell and reflected, the corners' by every
    // combination): the images' rows taken from their sources' (a move is not exact in
    // floating point) give the particles' Γ, volumes and boundary vectors of the direct
    // computation over the same cloud to 10⁻¹².
    let mut lcg = Lcg(5);
    let (mut x, mut h) = (Vec::new(), Vec::new());
    let l = 4.0;
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..3 {
                let mut r = || 0.3 * (lcg.uniform() - 0.5);
                x.push([
                    0.5 + i as f64 + r(),
                    0.5 + j as f64 + r(),
                    0.5 + k as f64 + r(),
                ]);
                h.push(0.6 + 0.2 * lcg.uniform());
            }
        }
    }
    let real = x.len();
    let reach = 2.0 * h.iter().fold(0.0_f64, |m, &v| m.max(v));
    let (mut source, mut flip, mut shift) = (Vec::new(), Vec::new(), Vec::new());
    for q in 0..real {
        let p = x[q];
        let moves = |d: usize| {
            let mut m = vec![0.0];
            if p[d] < reach {
                m.push(l);
            }
            if p[d] >= l - reach {
                m.push(-l);
            }
            m
        };
        for &sx in &moves(0) {
            for &sy in &moves(1) {
                for fz in [false, true] {
                    if (sx, sy, fz) == (0.0, 0.0, false) || (fz && p[2] >= reach) {
                        continue;
                    }
                    source.push(q);
                    flip.push([false, false, fz]);
                    shift.push([sx, sy, 0.0]);
                }
            }
        }
    }
    for k in 0..source.len() {
        let r = reflect(x[source[k]], flip[k]);
        x.push(std::array::from_fn(|d| r[d] + shift[k][d]));
        h.push(h[source[k]]);
    }
    assert!(source.len() > real, "{} images", source.len());
    let nb = Neighbours::find_cubes(&x, &h);
    let direct = geometry(&x, &h, &nb).unwrap();
    let mirrors = Mirrors {
        real,
        source: &source,
        flip: &flip,
        shift: &shift,
    };
    let taken = geometry_mirrored(&x, &h, &nb, mirrors).unwrap();
    let moved = |i: usize| i >= real && shift[i - real] != [0.0; 3];
    // A moved image's row taken from its source's differs from the direct one by
    // round-off (a computed row would be the direct one bit for bit).
    let mut rounded = 0;
    let (compared, whole_cloud) = compare_rows(&nb, (&direct, &taken), real, |i, e| {
        if moved(i) && e > 0.0 {
            rounded += 1;
        }
    });
    assert!(compared > 1500, "{compared}");
    assert!(whole_cloud > 0, "the images' rows were computed, not taken");
    assert!(
        rounded > 100,
        "{rounded}: the moved images' rows were computed, not taken"
    );
}
