//! Interaction vectors, boundary vectors, volumes and areas of disc top-hat kernels in the
//! meridional half-plane (r ≥ 0, z) of an axisymmetric flow, per radian — the kernel for
//! moving particles: its Γ_ij vary continuously with the positions (the square kernel's
//! jump when parallel edges cross, [`super::geometry`]).
//!
//! Particle i's kernel is the indicator of the disc D_i of radius h_i about x_i (cut by the
//! axis); σ = Σ_k W_k, ψ_i = W_i/σ. Each circle C_i = ∂D_i is cut by its neighbours'
//! circles (and by the axis) into arcs of constant σ_o, the count of other discs covering
//! the arc; inside the arc σ⁻ = σ_o + 1, outside σ⁺ = σ_o. With n the outward normal:
//!
//! * Γ_ij = A_ij − A_ji, A_ij = ∫_{C_i ∩ D_j} n r/(σ⁻σ⁺) dl (physics.md §8.2, r-weighted);
//! * Γ_i^b = ∫_{C_i, σ_o = 0} n r dl;
//! * V_i = ∫ ψ_i r dA = −∫ (r²/2) ∂_r ψ_i dA (by parts; nothing at the axis, where r² = 0):
//!   V_i = ∫_{C_i} (r²/2) n_r/σ⁻ dl − Σ_j B_ji, B_ji = ∫_{C_j ∩ D_i} (r²/2) n_r/(σ⁻σ⁺) dl;
//! * A_i = ∫ ψ_i dA likewise with r in place of r²/2.
//!
//! On an arc θ ∈ [θ₀, θ₁] of the circle about (a, b) of radius R (r = a + R cos θ,
//! n = (cos θ, sin θ), dl = R dθ) the three integrals are closed forms:
//! ∫ n r dl = R [a (sin θ, −cos θ) + R (θ/2 + sin 2θ/4, sin²θ/2)],
//! ∫ (r²/2) n_r dl = (R/2) [a² sin θ + aR (θ + sin 2θ/2) + R² (sin θ − sin³θ/3)].
//! Exact to round-off: Σ_j Γ_ij + Γ_i^b = (A_i, 0) and Σ V_i = ∫_cloud r dA (tests).
//!
//! In the planar frame ([`Frame::Planar`], [`disc_geometry_in`]) the weight r is 1, there
//! is no axis, and the same sweep gives Γ_ij, Γ_i^b and V_i = ∫ ψ_i dA (A_i = 0).

use std::f64::consts::TAU;

use rayon::prelude::*;

use super::geometry::{Frame, Geometry, Neighbours, P2, Periodic};

/// What the disc geometry cannot handle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscError {
    /// A position or radius is not finite, a radius not positive, or r < 0.
    #[error(
        "particle {i}: position (r ≥ 0 on an axisymmetric cloud, z) or kernel radius not finite and positive"
    )]
    Invalid {
        /// The particle.
        i: usize,
    },
    /// A periodic cell that cannot be built (its axis or length).
    #[error("periodic cell: {0}")]
    Period(&'static str),
    /// A particle outside the periodic cell [start, start + length).
    #[error("particle {i} lies outside the periodic cell")]
    Outside {
        /// The particle.
        i: usize,
    },
    /// Two particles with the same centre and radius: their kernels are one.
    #[error("particles {i} and {j} coincide (same centre and kernel radius)")]
    Coincident {
        /// One particle.
        i: usize,
        /// The other.
        j: usize,
    },
}

/// The primitive at θ = `t` (`s`, `c` its sine and cosine) of ∫ n r dl and ∫ (r²/2) n_r dl
/// on the circle about (a, ·) of radius `rad`: an arc's integrals are the difference of
/// its ends' primitives.
fn arc_primitive(a: f64, rad: f64, t: f64, s: f64, c: f64) -> (P2, f64) {
    let s2 = 2.0 * s * c;
    let n_r = rad * (a * s + rad * (0.5 * t + 0.25 * s2));
    let n_z = rad * (-a * c + rad * 0.5 * s * s);
    let v = 0.5 * rad * (a * a * s + a * rad * (t + 0.5 * s2) + rad * rad * (s - s * s * s / 3.0));
    ([n_r, n_z], v)
}

/// The primitive at θ = `t` (`s`, `c` its sine and cosine) of ∫ n dl and ∫ (x − a) n_x dl
/// on the circle about (a, ·) of radius `rad` in the planar frame (relative to the centre,
/// so that far from the origin nothing cancels).
fn planar_primitive(rad: f64, t: f64, s: f64, c: f64) -> (P2, f64) {
    let s2 = 2.0 * s * c;
    ([rad * s, -rad * c], rad * rad * (0.5 * t + 0.25 * s2))
}

/// The geometry of discs centred at `x` (r, z; m) with radii `h` (m), axisymmetric.
pub fn disc_geometry(x: &[P2], h: &[f64]) -> Result<Geometry, DiscError> {
    disc_geometry_in(Frame::Axisymmetric, x, h)
}

/// The geometry of discs centred at `x` (m) with radii `h` (m) in `frame`. In the planar
/// frame V_i = ∫ ψ_i dA = −∫ (x − x_i) ∂_x ψ_i dA by parts about the particle's own centre:
/// V_i = ∫_{C_i} (x − x_i) n_x/σ⁻ dl − Σ_j [B_ji + (x_j − x_i) A_ji,x], B_ji taken about x_j;
/// A_i = 0; Σ_j Γ_ij + Γ_i^b = 0.
pub fn disc_geometry_in(frame: Frame, x: &[P2], h: &[f64]) -> Result<Geometry, DiscError> {
    disc_geometry_periodic(frame, None, x, h)
}

/// [`disc_geometry_in`] on a cell periodic along `period` (none: open): the particles
/// must lie in the cell, and those within a kernel diameter of one end see the images of
/// those near the other (neighbour indices are the originals'; [`Geometry::offset`] gives
/// the displacement to the image). Translation leaves the planar geometry, and the
/// axisymmetric one along z, unchanged, so an image's integrals are its original's.
pub fn disc_geometry_periodic(
    frame: Frame,
    period: Option<Periodic>,
    x: &[P2],
    h: &[f64],
) -> Result<Geometry, DiscError> {
    assert_eq!(x.len(), h.len(), "one radius per particle");
    let planar = frame == Frame::Planar;
    for (i, (p, hi)) in x.iter().zip(h).enumerate() {
        if !(p[0].is_finite()
            && p[1].is_finite()
            && (planar || p[0] >= 0.0)
            && hi.is_finite()
            && *hi > 0.0)
        {
            return Err(DiscError::Invalid { i });
        }
    }
    let n = x.len();
    // The images: every particle within a kernel diameter of an end, carried to the other.
    let images = match period {
        None => None,
        Some(p) => Some(images(frame, p, x, h)?),
    };
    let (xe, he) = match &images {
        Some((xe, he, _)) => (xe.as_slice(), he.as_slice()),
        None => (x, h),
    };
    let origin = |j: u32| -> u32 {
        match &images {
            Some((_, _, from)) if j as usize >= n => from[j as usize - n],
            _ => j,
        }
    };
    let x3: Vec<[f64; 3]> = xe.iter().map(|p| [p[0], p[1], 0.0]).collect();
    let coarse = fvpm::Neighbours::find(&x3, he);
    // Per entry of the rows: A_ij and the weights B_ij, C_ij of i's arcs inside D_j; each
    // row written in place, in parallel (every row has the coarse row's length: on a
    // periodic cell a neighbour is met once, the cell being at least two kernel
    // diameters long); the images' own rows are not needed.
    let offset = coarse.offset[..=n].to_vec();
    let m = offset[n];
    let (mut pa, mut pb, mut pc) = (vec![[0.0; 2]; m], vec![0.0; m], vec![0.0; m]);
    let rows_of = split_rows(&mut pa, &offset)
        .into_par_iter()
        .zip(split_rows(&mut pb, &offset))
        .zip(split_rows(&mut pc, &offset))
        .enumerate();
    let (index, own): (Vec<u32>, Vec<Own>) = match &images {
        // Open: the coarse rows are the neighbours.
        None => {
            let own = rows_of
                .map_init(Sweep::default, |sweep, (i, ((a, b), c))| {
                    let row = &coarse.index[offset[i]..offset[i + 1]];
                    sweep_row(i, x, h, row, planar, (a, b, c), sweep)
                })
                .collect();
            let mut index = coarse.index;
            index.truncate(m);
            (index, own)
        }
        // Periodic: each row swept among the images, then sorted by the originals' indices.
        Some(_) => {
            let mut index = vec![0u32; m];
            let own = rows_of
                .zip(split_rows(&mut index, &offset))
                .map_init(Sweep::default, |sweep, ((i, ((a, b), c)), index)| {
                    let row = &coarse.index[offset[i]..offset[i + 1]];
                    let (mut ta, mut tb, mut tc) = (
                        vec![[0.0; 2]; row.len()],
                        vec![0.0; row.len()],
                        vec![0.0; row.len()],
                    );
                    let own = sweep_row(i, xe, he, row, planar, (&mut ta, &mut tb, &mut tc), sweep);
                    let mut order: Vec<usize> = (0..row.len()).collect();
                    order.sort_unstable_by_key(|&e| origin(row[e]));
                    for (q, &e) in order.iter().enumerate() {
                        index[q] = origin(row[e]);
                        (a[q], b[q], c[q]) = (ta[e], tb[e], tc[e]);
                    }
                    own
                })
                .collect();
            (index, own)
        }
    };
    // Coincident kernels (the first particle with one, and its first).
    if let Some((i, j)) = own
        .iter()
        .enumerate()
        .find_map(|(i, o)| o.coincident.map(|j| (i, origin(j) as usize)))
    {
        return Err(DiscError::Coincident {
            i: i.min(j),
            j: i.max(j),
        });
    }
    let neighbours = Neighbours { offset, index };
    // Γ_ij = A_ij − A_ji, the parts, and the volumes (the sums in the rows' order, as one
    // thread would), row by row in parallel; A_ji is none where j's circle does not reach
    // into i's disc (j's row lacks i).
    let offset_of = |i: usize, j: usize| {
        let d = [x[j][0] - x[i][0], x[j][1] - x[i][1]];
        period.map_or(d, |p| p.nearest(d))
    };
    let reverse = fvpm::neighbours::reverse(&neighbours.offset, &neighbours.index);
    let (mut gamma, mut parts) = (vec![[0.0; 2]; m], vec![[[0.0; 2]; 2]; m]);
    let sums: Vec<(f64, f64)> = split_rows(&mut gamma, &neighbours.offset)
        .into_par_iter()
        .zip(split_rows(&mut parts, &neighbours.offset))
        .enumerate()
        .map(|(i, (gamma, parts))| {
            let (mut v, mut ar) = (own[i].volume, own[i].area);
            let k0 = neighbours.offset[i];
            for (e, &j) in neighbours.row(i).iter().enumerate() {
                let j = j as usize;
                let (aji, bji, cji) = reverse[k0 + e].map_or(([0.0; 2], 0.0, 0.0), |q| {
                    let q = q as usize;
                    (pa[q], pb[q], pc[q])
                });
                let aij = pa[k0 + e];
                gamma[e] = [aij[0] - aji[0], aij[1] - aji[1]];
                parts[e] = [aij, aji];
                if planar {
                    v -= bji + offset_of(i, j)[0] * aji[0];
                } else {
                    v -= bji;
                    ar -= cji;
                }
            }
            (v, ar)
        })
        .collect();
    let (volume, area) = sums.into_iter().unzip();
    Ok(Geometry {
        frame,
        period,
        neighbours,
        gamma,
        parts,
        boundary: own.iter().map(|o| o.boundary).collect(),
        volume,
        area,
    })
}

/// The particles followed by the images of those within a kernel diameter (2 max h) of
/// either end of the periodic cell, carried by one cell length to the other end: their
/// positions, radii, and originals.
type Images = (Vec<P2>, Vec<f64>, Vec<u32>);

fn images(frame: Frame, p: Periodic, x: &[P2], h: &[f64]) -> Result<Images, DiscError> {
    if p.axis > 1 || (frame == Frame::Axisymmetric && p.axis == 0) {
        return Err(DiscError::Period(
            "the periodic axis must be z (1) on an axisymmetric cloud, x (0) or y (1) in the plane",
        ));
    }
    let reach = 2.0 * h.iter().fold(0.0f64, |m, &h| m.max(h));
    if !(p.start.is_finite() && p.length.is_finite() && p.length >= 2.0 * reach) {
        return Err(DiscError::Period(
            "the cell's start must be finite and its length at least two kernel diameters",
        ));
    }
    let (a, lo, hi) = (p.axis, p.start, p.start + p.length);
    let (mut xe, mut he, mut from) = (x.to_vec(), h.to_vec(), Vec::new());
    for (i, (q, &hi_)) in x.iter().zip(h).enumerate() {
        if !(lo <= q[a] && q[a] < hi) {
            return Err(DiscError::Outside { i });
        }
        for (near, shift) in [
            (q[a] - lo < reach, p.length),
            (hi - q[a] < reach, -p.length),
        ] {
            if near {
                let mut image = *q;
                image[a] += shift;
                xe.push(image);
                he.push(hi_);
                from.push(i as u32);
            }
        }
    }
    Ok((xe, he, from))
}

/// `v` cut into the rows `offset` gives (row `i` is `offset[i]..offset[i + 1]`).
fn split_rows<'a, T>(mut v: &'a mut [T], offset: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(offset.len().saturating_sub(1));
    for w in offset.windows(2) {
        let (head, tail) = std::mem::take(&mut v).split_at_mut(w[1] - w[0]);
        out.push(head);
        v = tail;
    }
    out
}

/// Particle i's own terms: its own arcs' volume and area terms, and Γ_i^b.
#[derive(Debug, Clone, Copy, Default)]
struct Own {
    volume: f64,
    area: f64,
    boundary: P2,
    /// The first neighbour with the same centre and radius.
    coincident: Option<u32>,
}

/// Particle i's share: per neighbour j, A_ij and the weights B_ij (r²/2) and C_ij (r) of
/// its circle's arcs inside D_j; its own terms.
#[cfg(test)]
struct Row {
    a: Vec<P2>,
    b: Vec<f64>,
    c: Vec<f64>,
    own_volume: f64,
    own_area: f64,
    boundary: P2,
}

/// [`sweep_row`] into a row of its own.
#[cfg(test)]
fn own_row(i: usize, x: &[P2], h: &[f64], row: &[u32], planar: bool) -> Row {
    let (mut a, mut b, mut c) = (
        vec![[0.0; 2]; row.len()],
        vec![0.0; row.len()],
        vec![0.0; row.len()],
    );
    let own = sweep_row(
        i,
        x,
        h,
        row,
        planar,
        (&mut a, &mut b, &mut c),
        &mut Sweep::default(),
    );
    Row {
        a,
        b,
        c,
        own_volume: own.volume,
        own_area: own.area,
        boundary: own.boundary,
    }
}

/// A sweep's working space, kept between the rows one thread sweeps.
#[derive(Default)]
struct Sweep {
    /// The events: who toggles there (a neighbour's index in the row, `AXIS`, or `END`),
    /// the angle, and its sine and cosine.
    events: Vec<(u32, f64, f64, f64)>,
    /// The events' order: the angle's bits (non-negative, so ordered as the angles), and
    /// the event.
    order: Vec<(u64, u32)>,
    /// The neighbours covering the current arc.
    covering: Vec<u32>,
}

/// Particle i's share into `out` = (A_ij, B_ij, C_ij), zeros on entry, one per neighbour
/// in `row`; returns its own terms.
fn sweep_row(
    i: usize,
    x: &[P2],
    h: &[f64],
    row: &[u32],
    planar: bool,
    out: (&mut [P2], &mut [f64], &mut [f64]),
    sweep: &mut Sweep,
) -> Own {
    /// An event of the sweep round the circle: who toggles there (a neighbour's index in
    /// the row, `AXIS`, or `END` for the sweep's close at 2π).
    const AXIS: u32 = u32::MAX;
    const END: u32 = u32::MAX - 1;
    let (out_a, out_b, out_c) = out;
    let (ci, rad) = (x[i], h[i]);
    // θ in [0, 2π) from θ in [−2π, 2π] (φ ± α); −0 read as +0, so that the angles' bits
    // order them.
    let angle = |t: f64| {
        let t = if t < 0.0 {
            t + TAU
        } else if t >= TAU {
            t - TAU
        } else {
            t
        };
        if t >= TAU { 0.0 } else { t + 0.0 }
    };
    // Who covers the circle at θ = 0, and where each neighbour's cover starts and ends: a
    // disc that holds the whole circle covers every arc; one inside it or apart none; the
    // others cover the arc [φ − α, φ + α]. Toggles at the same angle commute, so ties need
    // no order (the arcs between them have no length).
    // An event's angle's sine and cosine come from the centres' offsets and the law of
    // cosines: no trigonometric call but the angle's.
    let Sweep {
        events,
        order,
        covering,
    } = sweep;
    events.clear();
    covering.clear();
    let mut own = Own::default();
    for (e, &j) in row.iter().enumerate() {
        let j = j as usize;
        let (dr, dz) = (x[j][0] - ci[0], x[j][1] - ci[1]);
        let d = (dr * dr + dz * dz).sqrt();
        if x[j] == ci && h[j] == rad && own.coincident.is_none() {
            own.coincident = Some(j as u32);
        }
        if d <= h[j] - rad {
            covering.push(e as u32);
            continue;
        }
        if d >= rad + h[j] || d <= rad - h[j] {
            continue;
        }
        let phi = dz.atan2(dr);
        let cos_alpha = ((rad * rad + d * d - h[j] * h[j]) / (2.0 * rad * d)).clamp(-1.0, 1.0);
        let alpha = cos_alpha.acos();
        let sin_alpha = (1.0 - cos_alpha * cos_alpha).max(0.0).sqrt();
        let (sin_phi, cos_phi) = (dz / d, dr / d);
        let (t0, t1) = (angle(phi - alpha), angle(phi + alpha));
        if t0 > t1 || (t0 == t1 && alpha > 0.5 * std::f64::consts::PI) {
            covering.push(e as u32);
        }
        events.push((
            e as u32,
            t0,
            sin_phi * cos_alpha - cos_phi * sin_alpha,
            cos_phi * cos_alpha + sin_phi * sin_alpha,
        ));
        events.push((
            e as u32,
            t1,
            sin_phi * cos_alpha + cos_phi * sin_alpha,
            cos_phi * cos_alpha - sin_phi * sin_alpha,
        ));
    }
    // The axis: the circle leaves r ≥ 0 where cos θ < −a/R (none in the planar frame).
    if !planar && ci[0] < rad {
        let c = -ci[0] / rad;
        let (t, s) = (c.acos(), (1.0 - c * c).max(0.0).sqrt());
        events.push((AXIS, t, s, c));
        events.push((AXIS, TAU - t, -s, c));
    }
    order.clear();
    order.extend(
        events
            .iter()
            .enumerate()
            .map(|(q, e)| (e.1.to_bits(), q as u32)),
    );
    order.sort_unstable();
    let end = events.len() as u32;
    events.push((END, TAU, 0.0, 1.0));
    order.push((TAU.to_bits(), end));
    let mut off_axis = false;
    let primitive = |t: f64, s: f64, c: f64| {
        if planar {
            planar_primitive(rad, t, s, c)
        } else {
            arc_primitive(ci[0], rad, t, s, c)
        }
    };
    let (mut t0, mut p0) = (0.0, primitive(0.0, 0.0, 1.0));
    for &(_, q) in order.iter() {
        let (who, t1, s1, c1) = events[q as usize];
        if t1 > t0 {
            let p1 = primitive(t1, s1, c1);
            if !off_axis {
                let nr = [p1.0[0] - p0.0[0], p1.0[1] - p0.0[1]];
                let v = p1.1 - p0.1;
                let outside = covering.len() as f64;
                let inside = outside + 1.0;
                own.volume += v / inside;
                if !planar {
                    own.area += nr[0] / inside;
                }
                if covering.is_empty() {
                    own.boundary[0] += nr[0];
                    own.boundary[1] += nr[1];
                } else {
                    let wgt = 1.0 / (inside * outside);
                    for &e in covering.iter() {
                        let e = e as usize;
                        out_a[e][0] += nr[0] * wgt;
                        out_a[e][1] += nr[1] * wgt;
                        out_b[e] += v * wgt;
                        out_c[e] += nr[0] * wgt;
                    }
                }
            }
            (t0, p0) = (t1, p1);
        }
        match who {
            AXIS => off_axis = !off_axis,
            END => {}
            e => match covering.iter().position(|&c| c == e) {
                Some(k) => {
                    covering.swap_remove(k);
                }
                None => covering.push(e),
            },
        }
    }
    own
}

#[cfg(test)]
mod tests;
