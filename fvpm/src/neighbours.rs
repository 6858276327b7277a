//! Neighbour search: every pair of particles whose kernel supports overlap
//! (|x_i − x_j| < h_i + h_j), found over a uniform cell grid of side 2 max h and stored
//! row by row (compressed sparse rows), each row sorted by index so that everything
//! computed from it is the same whatever the thread count.

use rayon::prelude::*;

use crate::vec3::{V3, dot, sub};

/// The neighbours of every particle (itself excluded), row `i` sorted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Neighbours {
    /// Row `i` is `index[offset[i]..offset[i + 1]]`.
    pub offset: Vec<usize>,
    /// Neighbour indices.
    pub index: Vec<u32>,
}

impl Neighbours {
    /// The neighbours of particles at `x` (m) with kernel radii `h` (m).
    pub fn find(x: &[V3], h: &[f64]) -> Self {
        Self::find_by(x, h, 1.0, |i, j| {
            let (d, reach) = (sub(x[j], x[i]), h[i] + h[j]);
            dot(d, d) < reach * reach
        })
    }

    /// The neighbours of particles at `x` (m) with cube-supported kernels of half-width
    /// `h` (m): every pair whose cubes overlap, or meet face to face over a positive area,
    /// which interact too ([`crate::cube`]). Decided on the cubes' faces x ± h, the
    /// numbers the geometry classifies with: lo_i < hi_j and lo_j < hi_i on every axis but
    /// at most one, where a face may meet the other's.
    pub fn find_cubes(x: &[V3], h: &[f64]) -> Self {
        let (lo, hi) = crate::cube::faces(x, h);
        // (Cells a little wider than the widest reach: a pair that meets face to face is
        // exactly a reach apart.)
        Self::find_by(x, h, 1.0 + 1e-9, |i, j| {
            let mut meets = 0;
            for d in 0..3 {
                if lo[i][d] > hi[j][d] || lo[j][d] > hi[i][d] {
                    return false;
                }
                if lo[i][d] == hi[j][d] || lo[j][d] == hi[i][d] {
                    meets += 1;
                }
            }
            meets <= 1
        })
    }

    /// The pairs (i, j) that `overlap`, which must imply |x_i − x_j|_∞ ≤ h_i + h_j (the
    /// cell grid's stencil; cells of side 2 max h × `widen`).
    fn find_by(
        x: &[V3],
        h: &[f64],
        widen: f64,
        overlap: impl Fn(usize, usize) -> bool + Sync,
    ) -> Self {
        assert_eq!(x.len(), h.len(), "one radius per particle");
        let n = x.len();
        if n == 0 {
            return Self {
                offset: vec![0],
                index: Vec::new(),
            };
        }
        // Particles with a non-finite position or radius get no neighbours (the geometry
        // refuses them with a typed error).
        let valid: Vec<bool> = x
            .iter()
            .zip(h)
            .map(|(p, r)| p.iter().all(|v| v.is_finite()) && r.is_finite() && *r >= 0.0)
            .collect();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        let mut h_max: f64 = 0.0;
        for (i, p) in x.iter().enumerate().filter(|&(i, _)| valid[i]) {
            h_max = h_max.max(h[i]);
            for d in 0..3 {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        if !lo[0].is_finite() {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        // Cells of side 2 max h, grown where a sparse cloud would need too many.
        let mut cell = if h_max > 0.0 {
            2.0 * h_max * widen
        } else {
            1.0
        };
        let count = |cell: f64| -> [usize; 3] {
            std::array::from_fn(|d| (((hi[d] - lo[d]) / cell).floor() as usize + 1).max(1))
        };
        let limit = (8 * n).max(4096) as f64;
        let cells_of = |c: [usize; 3]| c[0] as f64 * c[1] as f64 * c[2] as f64;
        while cells_of(count(cell)) > limit {
            cell *= (cells_of(count(cell)) / limit).cbrt().max(1.01);
        }
        let dims = count(cell);
        let cell_of = |p: V3| -> [usize; 3] {
            std::array::from_fn(|d| (((p[d] - lo[d]) / cell).floor() as usize).min(dims[d] - 1))
        };
        let flat = |c: [usize; 3]| (c[0] * dims[1] + c[1]) * dims[2] + c[2];
        let total = dims[0] * dims[1] * dims[2];
        // Counting sort of the valid particles by cell (index order within a cell).
        let mut start = vec![0u32; total + 1];
        let cells: Vec<[usize; 3]> = x.iter().map(|&p| cell_of(p)).collect();
        for (i, c) in cells.iter().enumerate() {
            if valid[i] {
                start[flat(*c) + 1] += 1;
            }
        }
        for k in 0..total {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; start[total] as usize];
        for (i, c) in cells.iter().enumerate() {
            if valid[i] {
                let k = flat(*c);
                order[fill[k] as usize] = i as u32;
                fill[k] += 1;
            }
        }
        // The rows in blocks of particles, each block's rows end to end (no allocation per
        // row), then the blocks joined in order.
        let row_into = |i: usize, out: &mut Vec<u32>| {
            let start_len = out.len();
            if !valid[i] {
                return;
            }
            let c = cells[i];
            let span = |v: usize, n: usize| v.saturating_sub(1)..=(v + 1).min(n - 1);
            for cx in span(c[0], dims[0]) {
                for cy in span(c[1], dims[1]) {
                    let z0 = c[2].saturating_sub(1);
                    let z1 = (c[2] + 1).min(dims[2] - 1);
                    let a = start[flat([cx, cy, z0])] as usize;
                    let b = start[flat([cx, cy, z1]) + 1] as usize;
                    for &j in &order[a..b] {
                        if j as usize == i {
                            continue;
                        }
                        if overlap(i, j as usize) {
                            out.push(j);
                        }
                    }
                }
            }
            out[start_len..].sort_unstable();
        };
        const BLOCK: usize = 128;
        let blocks: Vec<(Vec<u32>, Vec<usize>)> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (mut index, mut ends) = (Vec::new(), Vec::with_capacity(BLOCK));
                for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                    row_into(i, &mut index);
                    ends.push(index.len());
                }
                (index, ends)
            })
            .collect();
        let mut offset = Vec::with_capacity(n + 1);
        offset.push(0);
        let mut index = Vec::with_capacity(blocks.iter().map(|b| b.0.len()).sum());
        for (rows, ends) in blocks {
            let base = index.len();
            offset.extend(ends.iter().map(|e| base + e));
            index.extend_from_slice(&rows);
        }
        Self { offset, index }
    }

    /// The neighbours of `i`.
    pub fn row(&self, i: usize) -> &[u32] {
        &self.index[self.offset[i]..self.offset[i + 1]]
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.offset.len() - 1
    }

    /// No particles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// For every entry of the rows, the position of the reverse entry ([`reverse`]).
    pub fn reverse(&self) -> Vec<Option<u32>> {
        reverse(&self.offset, &self.index)
    }

    /// Position of `j` in row `i`, if it is there.
    pub fn position(&self, i: usize, j: u32) -> Option<usize> {
        self.row(i)
            .binary_search(&j)
            .ok()
            .map(|k| self.offset[i] + k)
    }
}

/// For every entry of rows `offset`/`index` (row `i` is `index[offset[i]..offset[i + 1]]`,
/// each row sorted), the position in `index` of the reverse entry: entry `k` of row `i`
/// naming `j` maps to the entry of row `j` naming `i`, none where row `j` lacks `i`. One
/// pass over the rows in order, a cursor per row that only moves forward: what a binary
/// search of every partner's row would find, without the search.
pub fn reverse(offset: &[usize], index: &[u32]) -> Vec<Option<u32>> {
    let n = offset.len().saturating_sub(1);
    let mut cursor: Vec<usize> = offset[..n].to_vec();
    let mut out = vec![None; index.len()];
    for i in 0..n {
        for k in offset[i]..offset[i + 1] {
            let j = index[k] as usize;
            let end = offset[j + 1];
            let c = &mut cursor[j];
            while *c < end && (index[*c] as usize) < i {
                *c += 1;
            }
            if *c < end && index[*c] as usize == i {
                out[k] = Some(*c as u32);
                *c += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_overlapping_pairs_in_index_order() {
        // A jittered 6×6×6 lattice against the all-pairs answer.
        let mut x = Vec::new();
        let mut lcg = crate::Lcg(1);
        let mut r = || lcg.uniform();
        for i in 0..6 {
            for j in 0..6 {
                for k in 0..6 {
                    x.push([
                        i as f64 + 0.3 * r(),
                        j as f64 + 0.3 * r(),
                        k as f64 + 0.3 * r(),
                    ]);
                }
            }
        }
        let h: Vec<f64> = (0..x.len()).map(|_| 0.8 + 0.4 * r()).collect();
        let nb = Neighbours::find(&x, &h);
        for i in 0..x.len() {
            let want: Vec<u32> = (0..x.len() as u32)
                .filter(|&j| {
                    let d = sub(x[j as usize], x[i]);
                    j as usize != i && dot(d, d) < (h[i] + h[j as usize]).powi(2)
                })
                .collect();
            assert_eq!(nb.row(i), &want[..], "row {i}");
        }
    }

    #[test]
    fn the_reverse_entries_are_the_searched_ones() {
        // Rows with entries missing from their partners' rows (asymmetric), against
        // `position` entry by entry.
        let rows: [&[u32]; 5] = [&[1, 2, 4], &[0, 3], &[0, 1, 4], &[1], &[0, 3]];
        let mut nb = Neighbours {
            offset: vec![0],
            index: Vec::new(),
        };
        for r in rows {
            nb.index.extend_from_slice(r);
            nb.offset.push(nb.index.len());
        }
        let rev = nb.reverse();
        let mut missing = 0;
        for i in 0..nb.len() {
            let k0 = nb.offset[i];
            for (e, (&j, got)) in nb.row(i).iter().zip(&rev[k0..]).enumerate() {
                let want = nb.position(j as usize, i as u32);
                assert_eq!(got.map(|q| q as usize), want, "row {i}, entry {}", k0 + e);
                missing += usize::from(want.is_none());
            }
        }
        assert_eq!(missing, 3, "the test's rows lack three partners");
    }

    #[test]
    fn sparse_clouds_and_bad_particles_do_not_blow_up_the_grid() {
        // 1 km apart with µm kernels: the grid grows its cells instead of allocating
        // 10¹⁸ of them; non-finite particles get no neighbours.
        let x = [
            [0.0; 3],
            [1e3, 1e3, 1e3],
            [f64::INFINITY, 0.0, 0.0],
            [1e-6, 0.0, 0.0],
        ];
        let h = [1e-6, 1e-6, 1e-6, 1e-6];
        let nb = Neighbours::find(&x, &h);
        assert_eq!(nb.row(0), &[3]);
        assert_eq!(nb.row(3), &[0]);
        assert!(nb.row(1).is_empty() && nb.row(2).is_empty());
    }
}
