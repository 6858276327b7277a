//! Interaction vectors, boundary vectors, volumes and areas of square top-hat kernels in
//! the meridional half-plane (r ≥ 0, z) of an axisymmetric flow, per radian.
//!
//! Particle i's kernel W_i is the indicator of the square B_i = [r_i ± h_i] × [z_i ± h_i]
//! (cut by the axis r = 0); σ = Σ_k W_k and ψ_i = W_i/σ. Per radian of azimuth:
//!
//! * V_i = ∫ ψ_i r dr dz (the particle's ring volume over 2π) and A_i = ∫ ψ_i dr dz;
//! * Γ_ij = ∫ (ψ_i ∇ψ_j − ψ_j ∇ψ_i) r dr dz, antisymmetric;
//! * Γ_i^b = ∫ ψ_i n r dl over the edge of the particle cloud (n outward).
//!
//! The ψ are piecewise constant, so the integrals live on the lines where kernels jump.
//! Crossing such a line along its normal n, every kernel that jumps there is taken to jump
//! together and linearly (W_k = W_k⁻ + t ΔW_k); then ψ_i dψ_j − ψ_j dψ_i integrates to
//! (W_i⁻ ΔW_j − W_j⁻ ΔW_i)/(σ⁻σ⁺) — §8.2 of physics.md where one kernel jumps alone, and
//! the mean of the two orders where two jump on one line (the rows of a lattice share
//! their edges).
//!
//! Γ_ij is not continuous in the positions: when two parallel edges cross, the counts on
//! a whole edge change (test: a 1 nm shift of one square changes Γ_ij from 1 to 3/4 to 2/3
//! of a face). Spheres (the solid's kernels) and circles do not have this: their patches
//! shrink continuously. Splitting by whose jump it is gives Γ_ij = A_ij − A_ji with
//!
//!   A_ij = ∫_{∂B_i covered by B_j} n_i / (σ⁻ σ⁺) r dl,
//!
//! σ⁻ and σ⁺ the counts just inside and just outside B_i, and "covered by B_j" read on the
//! lower side of the line (the side of smaller r or z) in one frame per line: where i and j
//! jump on the same line (a lattice row's shared top edge, two squares that touch) the two
//! terms then add up to the simultaneous jump's (W_i⁻ΔW_j − W_j⁻ΔW_i). Where nothing lies
//! outside (σ⁺ = 0) the edge is the cloud's: Γ_i^b gets n_i/σ⁻ r dl there instead.
//!
//! Identities (tests): Σ_j Γ_ij + Γ_i^b = (A_i, 0) — the radial part is the hoop term, so a
//! uniform pressure exerts no net force on any particle; Σ_i V_i = ∫_cloud r dr dz.
//! Everything is exact to round-off: the edges and their crossings are straight lines.

use rayon::prelude::*;

/// A point of the meridional plane: (r, z), m.
pub type P2 = [f64; 2];

/// What the geometry cannot handle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A position or half-width is not finite, a half-width not positive, or the centre
    /// is on the wrong side of the axis.
    #[error("particle {i}: position (r ≥ 0, z) or kernel half-width not finite and positive")]
    Invalid {
        /// The particle.
        i: usize,
    },
}

/// The neighbours of every particle (kernels overlapping with positive area), row by row,
/// each row sorted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Neighbours {
    /// Row `i` is `index[offset[i]..offset[i + 1]]`.
    pub offset: Vec<usize>,
    /// Neighbour indices.
    pub index: Vec<u32>,
}

impl Neighbours {
    /// The neighbours of squares centred at `x` with half-widths `h` (m).
    pub fn find(x: &[P2], h: &[f64]) -> Self {
        // Squares overlap only if their circumscribed circles do.
        let x3: Vec<[f64; 3]> = x.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let rad: Vec<f64> = h.iter().map(|h| h * std::f64::consts::SQRT_2).collect();
        let coarse = fvpm::Neighbours::find(&x3, &rad);
        let rows: Vec<Vec<u32>> = (0..x.len())
            .into_par_iter()
            .map(|i| {
                coarse.index[coarse.offset[i]..coarse.offset[i + 1]]
                    .iter()
                    .copied()
                    .filter(|&j| {
                        let j = j as usize;
                        let reach = h[i] + h[j];
                        // Squares that only touch along an edge exchange flux there.
                        (x[i][0] - x[j][0]).abs() <= reach && (x[i][1] - x[j][1]).abs() <= reach
                    })
                    .collect()
            })
            .collect();
        let mut offset = Vec::with_capacity(x.len() + 1);
        offset.push(0);
        let mut index = Vec::with_capacity(rows.iter().map(Vec::len).sum());
        for r in rows {
            index.extend_from_slice(&r);
            offset.push(index.len());
        }
        Self { offset, index }
    }

    /// Row `i`.
    pub fn row(&self, i: usize) -> &[u32] {
        &self.index[self.offset[i]..self.offset[i + 1]]
    }
}

/// The plane the particles live in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Frame {
    /// The meridional half-plane (r ≥ 0, z) of an axisymmetric flow: particles are rings
    /// about the z axis, every integral is per radian of azimuth (weight r), and A_i is
    /// the hoop term's area.
    #[default]
    Axisymmetric,
    /// A plane (x, y) of a flow uniform along the third direction: every integral is per
    /// metre of depth (weight 1), there is no axis (x may be negative), and A_i = 0 (no
    /// hoop term). The dam break's frame.
    Planar,
}

/// A periodic direction: what leaves the cell [start, start + length) along `axis` comes
/// back at its other end, and the particles near one end are the neighbours of those near
/// the other (a fully developed pipe or channel, uniform along its axis). Along z only in
/// the axisymmetric frame (r is not periodic), along either axis in the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodic {
    /// The periodic axis: 0 for r (x in the plane), 1 for z (y).
    pub axis: usize,
    /// The cell's lower end along it, m.
    pub start: f64,
    /// The cell's length, m: at least two kernel diameters, so that no two particles are
    /// neighbours twice.
    pub length: f64,
}

impl Periodic {
    /// `p` moved by whole cells into [start, start + length).
    pub fn wrap(&self, mut p: P2) -> P2 {
        let a = self.axis;
        let s = (p[a] - self.start).rem_euclid(self.length);
        p[a] = self.start + if s >= self.length { 0.0 } else { s };
        p
    }

    /// The displacement `d` (m) to the nearest image: its periodic part within half a cell.
    pub fn nearest(&self, mut d: P2) -> P2 {
        let a = self.axis;
        d[a] -= self.length * (d[a] / self.length).round();
        d
    }
}

/// The geometry of a particle cloud, per radian of azimuth (per metre of depth in the
/// planar frame).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Geometry {
    /// The plane the integrals are taken in.
    pub frame: Frame,
    /// The periodic direction, if any: neighbours across the cell's ends are the nearest
    /// images ([`Geometry::offset`]).
    pub period: Option<Periodic>,
    /// Who overlaps whom.
    pub neighbours: Neighbours,
    /// Γ_ij, aligned with `neighbours.index`, m² (planar: m).
    pub gamma: Vec<P2>,
    /// The two parts of Γ_ij = A_ij − A_ji, aligned with `neighbours.index`: [A_ij, A_ji],
    /// A_ij carried by i's kernel edge inside j's kernel (m², planar m). They move with
    /// their particles, so the volumes change at the exact rate (the geometric
    /// conservation law) dV_i/dt = ẋ_i·Γ_i^b + Σ_j (A_ij·ẋ_i − A_ji·ẋ_j) (tests).
    pub parts: Vec<[P2; 2]>,
    /// Γ_i^b, m² (planar: m).
    pub boundary: Vec<P2>,
    /// V_i = ∫ ψ_i r dr dz, m³ (planar: ∫ ψ_i dx dy, m²).
    pub volume: Vec<f64>,
    /// A_i = ∫ ψ_i dr dz, m² (planar: 0).
    pub area: Vec<f64>,
}

impl Geometry {
    /// x_j − x_i (m): to j's nearest image across a periodic cell's ends.
    pub fn offset(&self, x: &[P2], i: usize, j: usize) -> P2 {
        let d = [x[j][0] - x[i][0], x[j][1] - x[i][1]];
        match &self.period {
            Some(p) => p.nearest(d),
            None => d,
        }
    }
}

/// One square: lower and upper corners, the lower r clipped at the axis.
#[derive(Clone, Copy)]
struct Square {
    lo: P2,
    hi: P2,
}

impl Square {
    fn of(x: P2, h: f64) -> Self {
        Self {
            lo: [(x[0] - h).max(0.0), x[1] - h],
            hi: [x[0] + h, x[1] + h],
        }
    }
    /// Whether the square covers the open interval (u0, u1) along axis `t` (tested at its
    /// midpoint: the interval lies between breakpoints, so coverage is all or nothing).
    fn spans(&self, t: usize, mid: f64) -> bool {
        self.lo[t] < mid && mid < self.hi[t]
    }
    /// Whether it covers the side of the line `coord[d] = c` that lies toward `side`
    /// (+1: larger coordinate).
    fn covers_side(&self, d: usize, c: f64, side: f64) -> bool {
        if side > 0.0 {
            self.lo[d] <= c && c < self.hi[d]
        } else {
            self.lo[d] < c && c <= self.hi[d]
        }
    }
}

/// ∫ r dl along a segment of axis `t` from `u0` to `u1`, on the line `coord[1 − t] = c`.
fn measure(t: usize, c: f64, u0: f64, u1: f64) -> f64 {
    if t == 0 {
        0.5 * (u1 * u1 - u0 * u0)
    } else {
        c * (u1 - u0)
    }
}

/// The geometry of squares centred at `x` (r, z; m) with half-widths `h` (m).
pub fn geometry(x: &[P2], h: &[f64]) -> Result<Geometry, GeometryError> {
    assert_eq!(x.len(), h.len(), "one half-width per particle");
    for (i, (p, hi)) in x.iter().zip(h).enumerate() {
        if !(p[0].is_finite() && p[1].is_finite() && p[0] >= 0.0 && hi.is_finite() && *hi > 0.0) {
            return Err(GeometryError::Invalid { i });
        }
    }
    let neighbours = Neighbours::find(x, h);
    let sq: Vec<Square> = x.iter().zip(h).map(|(&p, &h)| Square::of(p, h)).collect();
    // Per row: A_ij for each neighbour, Γ_i^b, V_i, A_i.
    let rows: Vec<(Vec<P2>, P2, f64, f64)> = (0..x.len())
        .into_par_iter()
        .map(|i| own_row(i, &sq, neighbours.row(i)))
        .collect();
    let mut gamma = Vec::with_capacity(neighbours.index.len());
    let mut parts = Vec::with_capacity(neighbours.index.len());
    for (i, row) in rows.iter().enumerate() {
        for (e, &j) in neighbours.row(i).iter().enumerate() {
            let j = j as usize;
            let back = neighbours
                .row(j)
                .binary_search(&(i as u32))
                .map(|k| rows[j].0[k])
                .unwrap_or([0.0, 0.0]);
            gamma.push([row.0[e][0] - back[0], row.0[e][1] - back[1]]);
            parts.push([row.0[e], back]);
        }
    }
    Ok(Geometry {
        frame: Frame::Axisymmetric,
        period: None,
        neighbours,
        gamma,
        parts,
        boundary: rows.iter().map(|r| r.1).collect(),
        volume: rows.iter().map(|r| r.2).collect(),
        area: rows.iter().map(|r| r.3).collect(),
    })
}

/// Particle i's share: A_ij per neighbour, Γ_i^b, V_i and A_i.
fn own_row(i: usize, sq: &[Square], row: &[u32]) -> (Vec<P2>, P2, f64, f64) {
    let me = sq[i];
    let mut a = vec![[0.0; 2]; row.len()];
    let mut boundary = [0.0; 2];
    let mut breaks = Vec::with_capacity(2 * row.len() + 2);
    // The four edges: normal axis d, outward sign s; the left edge on the axis carries no
    // weight (r = 0) and one cut by the axis is not an edge at all.
    for (d, s) in [(0usize, 1.0f64), (0, -1.0), (1, 1.0), (1, -1.0)] {
        let c = if s > 0.0 { me.hi[d] } else { me.lo[d] };
        if d == 0 && s < 0.0 && c <= 0.0 {
            continue;
        }
        let t = 1 - d;
        let (t0, t1) = (me.lo[t], me.hi[t]);
        breaks.clear();
        breaks.extend([t0, t1]);
        for &j in row {
            let o = sq[j as usize];
            for v in [o.lo[t], o.hi[t]] {
                if t0 < v && v < t1 {
                    breaks.push(v);
                }
            }
        }
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        for w in breaks.windows(2) {
            let (u0, u1) = (w[0], w[1]);
            let mid = 0.5 * (u0 + u1);
            let (mut inside, mut outside) = (1usize, 0usize);
            for &j in row {
                let o = sq[j as usize];
                if o.spans(t, mid) {
                    inside += o.covers_side(d, c, -s) as usize;
                    outside += o.covers_side(d, c, s) as usize;
                }
            }
            let m = measure(t, c, u0, u1);
            if outside == 0 {
                boundary[d] += s * m / inside as f64;
                continue;
            }
            // The jump of W_i is split from the jumps of the others in one frame per line
            // (normal toward larger coordinates, W_j read on the lower side): that keeps
            // coincident and touching edges right (see the module doc).
            let weight = s * m / (inside * outside) as f64;
            for (e, &j) in row.iter().enumerate() {
                let o = sq[j as usize];
                if o.spans(t, mid) && o.covers_side(d, c, -1.0) {
                    a[e][d] += weight;
                }
            }
        }
    }
    // Volume and area: the square cut into cells by the neighbours' edges.
    let cuts = |t: usize| -> Vec<f64> {
        let mut v = vec![me.lo[t], me.hi[t]];
        for &j in row {
            let o = sq[j as usize];
            for c in [o.lo[t], o.hi[t]] {
                if me.lo[t] < c && c < me.hi[t] {
                    v.push(c);
                }
            }
        }
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (rs, zs) = (cuts(0), cuts(1));
    let (mut volume, mut area) = (0.0, 0.0);
    for wr in rs.windows(2) {
        let rm = 0.5 * (wr[0] + wr[1]);
        let ring = 0.5 * (wr[1] * wr[1] - wr[0] * wr[0]);
        for wz in zs.windows(2) {
            let zm = 0.5 * (wz[0] + wz[1]);
            let sigma = 1 + row
                .iter()
                .filter(|&&j| {
                    let o = sq[j as usize];
                    o.spans(0, rm) && o.spans(1, zm)
                })
                .count();
            let dz = wz[1] - wz[0];
            volume += ring * dz / sigma as f64;
            area += (wr[1] - wr[0]) * dz / sigma as f64;
        }
    }
    (a, boundary, volume, area)
}

#[cfg(test)]
mod tests;
