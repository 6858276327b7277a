//! Interaction vectors, boundary vectors and volumes of top-hat kernels with cube
//! supports (the rectangular kernel of Jahanbakhsh et al. 2016 and Quinlan et al. 2014,
//! physics.md §8.2), exact to round-off and cheap for moving particles.
//!
//! W_i is the indicator of the axis-aligned cube B_i = x_i + [−h_i, h_i]³ (h_i its
//! half-width) and ψ_i = W_i/σ, σ = Σ_k W_k. Every jump of a ψ lies on a plane normal to
//! an axis e, where kernels end or begin. Smoothing every kernel's edge alike and letting
//! the smoothing vanish gives, at a point of such a plane with σ_L kernels on its
//! negative side and σ_R on its positive one,
//!
//!   ψ_i∇ψ_j − ψ_j∇ψ_i → (W_i^L W_j^R − W_j^L W_i^R)/(σ_L σ_R) e δ(plane),
//!
//! whatever the number of kernels that end or begin there together (lattices put many
//! faces in one plane). So Γ_ij = ∫(ψ_i∇ψ_j − ψ_j∇ψ_i) dV = A_ij − A_ji with A_ij summed
//! over the faces F of B_i (outward normal n):
//!
//! * A_ij = ∫_{F ∩ B_j} n/(σ_in σ_out) dS where j covers the face's plane on both sides,
//!   σ_in (σ_out) the kernels inside (outside) B_i's side of it; half of that where j's
//!   own face lies in the same plane facing the other way; nothing where j's face lies
//!   in it facing the same way (ψ_i and ψ_j jump together);
//! * Γ_i^b = ∫_{F, σ_out = 0} n/σ_in dS (the cloud's boundary), so Σ_j Γ_ij + Γ_i^b = 0;
//! * V_i = ∫ ψ_i dV = ⅓ [h_i ∫_{∂B_i} dS/σ_in − Σ_j (h_j w_ji + (x_j − x_i)·A'_ji)]
//!   (divergence theorem on (x − x_i) ψ_i), A'_ji and w_ji = ∫ dS/(σ_in σ_out) the parts
//!   of A_ji where i covers j's face on both sides.
//!
//! On one face the other kernels are rectangles, σ_in and σ_out are constant on the cells
//! of the grid their edges make, and each A_ij is a sum over the cells its rectangle
//! covers, read from a running (summed-area) table of 1/(σ_in σ_out): O(m²) per face for
//! m rectangles, arithmetic only.

use rayon::prelude::*;

use crate::neighbours::Neighbours;
use crate::tophat::{Geometry, GeometryError, Surface, assemble};
use crate::vec3::{V3, reflect};

/// How a neighbour's cube meets a face's plane.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Meets {
    /// The plane crosses the cube's inside: it covers both sides.
    Both,
    /// The cube's own face lies in the plane facing the same way (inside only).
    Same,
    /// The cube's own face lies in the plane facing the other way (outside only).
    Opposite,
}

/// A neighbour's rectangle on a face: its slot, how it meets the plane, and its extent
/// across the face as indices into the face's edges (`Scratch::us`, `Scratch::vs`).
#[derive(Debug, Clone, Copy)]
struct Rect {
    slot: usize,
    meets: Meets,
    span: [usize; 4],
}

/// No rectangle on this face.
const NONE: u32 = u32::MAX;

/// Scratch space for one row, reused over the rows a thread computes.
#[derive(Debug, Default)]
struct Scratch {
    /// Per slot, the neighbour's low and high faces (gathered once per row).
    lo: Vec<V3>,
    hi: Vec<V3>,
    /// Per slot, the axes (bits 0–2) across which the neighbour's cube and B_i overlap
    /// with a positive length.
    across: Vec<u8>,
    /// Per axis, the neighbours' cube edges strictly inside B_i's extent, sorted, each
    /// with its slot and end (2 slot + 0 for the low edge, + 1 for the high one).
    edges: [Vec<(f64, u32)>; 3],
    /// Per slot, its rectangle's index on the face at hand, or [`NONE`].
    rect_of: Vec<u32>,
    rects: Vec<Rect>,
    us: Vec<f64>,
    vs: Vec<f64>,
    /// Two-dimensional differences of the kernels inside (σ_in − 1) and outside, packed;
    /// all zero between faces.
    counts: Vec<i32>,
    /// The running counts of the cells of the row at hand, per column.
    column: Vec<i32>,
    /// 1/k for k = 0, 1, … (1/0 unused).
    recip: Vec<f64>,
    /// Summed-area table of area/(σ_in σ_out), (nu) × (nv) with a zero first row and column.
    table: Vec<f64>,
}

/// The face integrals of one cube B_i.
#[derive(Debug, Clone, Default)]
struct Row {
    /// A_ij per neighbour slot, m².
    a: Vec<V3>,
    /// A'_ij (where j covers both sides), m².
    a_both: Vec<V3>,
    /// w_ij = ∫ dS/(σ_in σ_out) where j covers both sides, m².
    w: Vec<f64>,
    /// Γ_i^b, m².
    boundary: V3,
    /// ∫_{∂B_i} dS/σ_in, m².
    own: f64,
}

/// The face integrals of cube `i` against its neighbours `row` (cubes `lo`–`hi`).
fn cube_row(
    i: usize,
    lo: &[V3],
    hi: &[V3],
    row: &[u32],
    s: &mut Scratch,
) -> Result<Row, GeometryError> {
    let m = row.len();
    let mut out = Row {
        a: vec![[0.0; 3]; m],
        a_both: vec![[0.0; 3]; m],
        w: vec![0.0; m],
        ..Row::default()
    };
    let (lo_i, hi_i) = (lo[i], hi[i]);
    s.lo.clear();
    s.hi.clear();
    s.across.clear();
    for &j in row {
        let j = j as usize;
        let (lo_j, hi_j) = (lo[j], hi[j]);
        if lo_j == lo_i && hi_j == hi_i {
            return Err(GeometryError::Coincident {
                i: i.min(j),
                j: i.max(j),
            });
        }
        s.lo.push(lo_j);
        s.hi.push(hi_j);
        let mut across = 0;
        for d in 0..3 {
            if lo_i[d].max(lo_j[d]) < hi_i[d].min(hi_j[d]) {
                across |= 1 << d;
            }
        }
        s.across.push(across);
    }
    // The neighbours' edges across each axis, sorted once for the four faces that use
    // them.
    for d in 0..3 {
        let e = &mut s.edges[d];
        e.clear();
        for (slot, (l, h)) in s.lo.iter().zip(&s.hi).enumerate() {
            for (end, x) in [l[d], h[d]].into_iter().enumerate() {
                if lo_i[d] < x && x < hi_i[d] {
                    e.push((x, 2 * slot as u32 + end as u32));
                }
            }
        }
        e.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    }
    s.rect_of.clear();
    s.rect_of.resize(m, NONE);
    for axis in 0..3 {
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        let lateral = (1 << b) | (1 << c);
        for outward in [false, true] {
            let plane = if outward { hi_i[axis] } else { lo_i[axis] };
            let sign = if outward { 1.0 } else { -1.0 };
            s.rects.clear();
            for slot in 0..m {
                let (l, h) = (s.lo[slot][axis], s.hi[slot][axis]);
                if s.across[slot] & lateral != lateral || plane < l || plane > h {
                    continue;
                }
                let meets = if l < plane && plane < h {
                    Meets::Both
                } else if (plane == h) == outward {
                    Meets::Same
                } else {
                    Meets::Opposite
                };
                s.rect_of[slot] = s.rects.len() as u32;
                s.rects.push(Rect {
                    slot,
                    meets,
                    span: [0, usize::MAX, 0, usize::MAX],
                });
            }
            // The face's edges across it: its own and its rectangles', in order.
            for (lateral, out_edges, first) in [(b, &mut s.us, 0), (c, &mut s.vs, 2)] {
                out_edges.clear();
                out_edges.push(lo_i[lateral]);
                for &(x, tag) in &s.edges[lateral] {
                    let r = s.rect_of[(tag >> 1) as usize];
                    if r == NONE {
                        continue;
                    }
                    if *out_edges.last().expect("the face's low edge") != x {
                        out_edges.push(x);
                    }
                    s.rects[r as usize].span[first + (tag & 1) as usize] = out_edges.len() - 1;
                }
                out_edges.push(hi_i[lateral]);
                let last = out_edges.len() - 1;
                for r in &mut s.rects {
                    if r.span[first + 1] == usize::MAX {
                        r.span[first + 1] = last;
                    }
                }
            }
            face(s, axis, sign, &mut out);
            for r in &s.rects {
                s.rect_of[r.slot] = NONE;
            }
        }
    }
    Ok(out)
}

/// Integrates one face (normal `sign` e_axis, its edges across in `s.us` and `s.vs`)
/// against the rectangles in `s.rects`, adding to `out`.
fn face(s: &mut Scratch, axis: usize, sign: f64, out: &mut Row) {
    let (nu, nv) = (s.us.len(), s.vs.len());
    // The kernels inside (less i) and outside packed in one integer: inside + OUT ·
    // outside, as two-dimensional differences on the grid's nodes.
    const OUT: i32 = 1 << 16;
    if s.counts.len() < nu * nv {
        s.counts.resize(nu * nv, 0);
    }
    for r in &s.rects {
        let add = match r.meets {
            Meets::Both => 1 + OUT,
            Meets::Same => 1,
            Meets::Opposite => OUT,
        };
        let [u0, u1, v0, v1] = r.span;
        s.counts[u0 * nv + v0] += add;
        s.counts[u0 * nv + v1] -= add;
        s.counts[u1 * nv + v0] -= add;
        s.counts[u1 * nv + v1] += add;
    }
    let need = s.rects.len() + 2;
    if s.recip.len() < need {
        s.recip = (0..need.max(64)).map(|k| 1.0 / k as f64).collect();
    }
    // One pass over the (nu − 1) × (nv − 1) cells: their counts summed from the
    // differences (which are zeroed as they are read, for the next face), and the
    // summed-area table of the pair weight with the boundary and own integrals.
    if s.table.len() < nu * nv {
        s.table.resize(nu * nv, 0.0);
    }
    s.column.clear();
    s.column.resize(nv - 1, 0);
    let Scratch {
        counts,
        column,
        recip,
        table,
        us,
        vs,
        ..
    } = s;
    let recip = &recip[..];
    table[..nv].fill(0.0);
    let (mut boundary, mut own) = (0.0, 0.0);
    for iu in 0..nu - 1 {
        let du = us[iu + 1] - us[iu];
        let diff = &mut counts[iu * nv..(iu + 1) * nv];
        let (done, rest) = table.split_at_mut((iu + 1) * nv);
        let above = &done[iu * nv + 1..];
        rest[0] = 0.0;
        let row = &mut rest[1..nv];
        let (mut along, mut running) = (0, 0.0);
        for ((((d, column), dv), up), cell) in diff
            .iter_mut()
            .zip(column.iter_mut())
            .zip(vs.windows(2))
            .zip(above)
            .zip(row.iter_mut())
        {
            along += *d;
            *d = 0;
            *column += along;
            let packed = *column;
            let by_inside = du * (dv[1] - dv[0]) * recip[1 + (packed & (OUT - 1)) as usize];
            let outside = (packed >> 16) as usize;
            own += by_inside;
            // The pair weight's 1/σ_out; none on the cloud's boundary (σ_out = 0).
            if outside == 0 {
                boundary += by_inside;
            } else {
                running += by_inside * recip[outside];
            }
            *cell = up + running;
        }
        diff[nv - 1] = 0;
    }
    counts[(nu - 1) * nv..nu * nv].fill(0);
    out.own += own;
    out.boundary[axis] += sign * boundary;
    for r in &s.rects {
        if r.meets == Meets::Same {
            continue;
        }
        let [u0, u1, v0, v1] = r.span;
        let t = &s.table;
        let w = t[u1 * nv + v1] - t[u0 * nv + v1] - t[u1 * nv + v0] + t[u0 * nv + v0];
        if r.meets == Meets::Both {
            out.a[r.slot][axis] += sign * w;
            out.a_both[r.slot][axis] += sign * w;
            out.w[r.slot] += w;
        } else {
            out.a[r.slot][axis] += 0.5 * sign * w;
        }
    }
}

/// The cubes' low and high faces x − h and x + h per axis, m: the numbers every
/// comparison of the geometry and of [`Neighbours::find_cubes`] is made on.
pub fn faces(x: &[V3], h: &[f64]) -> (Vec<V3>, Vec<V3>) {
    (
        x.iter().zip(h).map(|(p, r)| p.map(|c| c - r)).collect(),
        x.iter().zip(h).map(|(p, r)| p.map(|c| c + r)).collect(),
    )
}

/// Γ_ij, Γ_i^b and V_i of cube-supported kernels at `x` (m) with half-widths `h` (m)
/// and neighbours `nb` (from [`Neighbours::find_cubes`] on the same particles). Rows are
/// computed in parallel; the result does not depend on the thread count.
pub fn geometry(x: &[V3], h: &[f64], nb: &Neighbours) -> Result<Geometry, GeometryError> {
    let none = Mirrors {
        real: x.len(),
        source: &[],
        flip: &[],
        shift: &[],
    };
    geometry_mirrored(x, h, nb, none)
}

/// Mirror images among the cubes: cube `real + k` is cube `source[k]` (a particle,
/// `source[k] < real`) reflected through the planes x_d = 0 of the axes `flip[k]` and
/// then moved by `shift[k]` (a periodic cell's image; empty: no image is moved).
#[derive(Debug, Clone, Copy)]
pub struct Mirrors<'a> {
    /// Number of particles (the cubes before the images).
    pub real: usize,
    /// The particle each image reflects.
    pub source: &'a [usize],
    /// The axes each image is reflected on.
    pub flip: &'a [[bool; 3]],
    /// Each image's move after its reflection, m (one per image, or none at all).
    pub shift: &'a [V3],
}

/// [`geometry`] of particles `0..mirrors.real` and their images, at the particles' cost:
/// the particles' rows computed, an image j' = T(j) of j (T: x ↦ R_f x + s) given j's
/// row reflected, A_{j'i} = R_f A_{j T⁻¹(i)}, when every neighbour i of j' has its
/// T⁻¹(i) among j's neighbours (else its row is computed). A_{j'i} depends only on the
/// kernels covering B_i ∩ ∂B_{j'}; for the reflection to be exact, every kernel of the
/// whole symmetric (or periodic) cloud that reaches a particle's cube must be there: the
/// particles on the planes' positive sides (in the cell) and every one within 2 max h of
/// a plane (an end) imaged, as the 3-D solver's images are; an image farther out never
/// reaches a particle's cube. Then Γ between a particle and an image, and the particles'
/// rows, are those [`geometry`] gives to round-off (a reflection is exact in floating
/// point, a move is not: a moved image's row is its source's, the direct computation's to
/// round-off). An image's entries against other images and its volume are those of the
/// whole cloud, not of the truncated one: read the particles' rows only.
pub fn geometry_mirrored(
    x: &[V3],
    h: &[f64],
    nb: &Neighbours,
    mirrors: Mirrors,
) -> Result<Geometry, GeometryError> {
    let Mirrors {
        real,
        source,
        flip,
        shift,
    } = mirrors;
    assert!(
        real <= x.len() && source.len() == x.len() - real && flip.len() == source.len(),
        "one source and one flip per image"
    );
    assert!(
        shift.is_empty() || shift.len() == source.len(),
        "one shift per image, or none"
    );
    let moved = |k: usize| shift.get(k).copied().unwrap_or([0.0; 3]);
    for i in 0..x.len() {
        if !(x[i].iter().all(|v| v.is_finite()) && h[i].is_finite() && h[i] > 0.0) {
            return Err(GeometryError::Invalid { i });
        }
    }
    let (lo, hi) = faces(x, h);
    let mut rows: Vec<Row> = (0..real)
        .into_par_iter()
        .map_init(Scratch::default, |s, i| cube_row(i, &lo, &hi, nb.row(i), s))
        .collect::<Result<_, _>>()?;
    // A particle's images by the axes they are reflected on (mask Σ 2^d).
    let mask = |f: [bool; 3]| (0..3).filter(|&d| f[d]).map(|d| 1u8 << d).sum::<u8>();
    let mut first = vec![0usize; real + 1];
    for &q in source {
        first[q + 1] += 1;
    }
    for q in 0..real {
        first[q + 1] += first[q];
    }
    let mut by_source = vec![0usize; source.len()];
    let mut fill = first.clone();
    for (k, &q) in source.iter().enumerate() {
        by_source[fill[q]] = k;
        fill[q] += 1;
    }
    // q's image reflected on the axes of mask m and then moved by t.
    let image_of = |q: usize, m: u8, t: V3| {
        by_source[first[q]..first[q + 1]]
            .iter()
            .find(|&&k| mask(flip[k]) == m && moved(k) == t)
            .map(|&k| real + k)
    };
    let reflected = |k: usize| -> Option<Row> {
        let (j, f, t) = (source[k], flip[k], moved(k));
        let m = mask(f);
        let from = &rows[j];
        let row = nb.row(real + k);
        let mut out = Row {
            a: vec![[0.0; 3]; row.len()],
            a_both: vec![[0.0; 3]; row.len()],
            w: vec![0.0; row.len()],
            boundary: reflect(from.boundary, f),
            own: from.own,
        };
        for (slot, &i) in row.iter().enumerate() {
            let i = i as usize;
            // T⁻¹(i) = R_f (x_i − t): a particle's image, or an image's source or
            // another of its images (i = R_g q + t_g: T⁻¹(i) = R_f R_g q + R_f (t_g − t)).
            let partner = if i < real {
                image_of(i, m, reflect(t.map(|v| -v), f))?
            } else {
                let (q, g, tg) = (source[i - real], mask(flip[i - real]), moved(i - real));
                let back = reflect(std::array::from_fn(|d| tg[d] - t[d]), f);
                if g == m && back == [0.0; 3] {
                    q
                } else {
                    image_of(q, g ^ m, back)?
                }
            };
            let at = nb.position(j, partner as u32)? - nb.offset[j];
            out.a[slot] = reflect(from.a[at], f);
            out.a_both[slot] = reflect(from.a_both[at], f);
            out.w[slot] = from.w[at];
        }
        Some(out)
    };
    let images: Vec<Row> = (0..source.len())
        .into_par_iter()
        .map_init(Scratch::default, |s, k| match reflected(k) {
            Some(r) => Ok(r),
            None => cube_row(real + k, &lo, &hi, nb.row(real + k), s),
        })
        .collect::<Result<_, _>>()?;
    rows.extend(images);
    Ok(assemble(x, h, nb, &rows))
}

impl Surface for Row {
    fn a(&self, slot: usize) -> V3 {
        self.a[slot]
    }
    fn moment(&self, slot: usize) -> V3 {
        self.a_both[slot]
    }
    fn w(&self, slot: usize) -> f64 {
        self.w[slot]
    }
    fn own(&self) -> f64 {
        self.own
    }
    fn boundary(&self) -> V3 {
        self.boundary
    }
}

#[cfg(test)]
mod tests;
