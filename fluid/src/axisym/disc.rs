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
    for i in 0..n {
        for &j in &coarse.index[coarse.offset[i]..coarse.offset[i + 1]] {
            let j = j as usize;
            if xe[i] == xe[j] && he[i] == he[j] {
                let j = origin(j as u32) as usize;
                return Err(DiscError::Coincident {
                    i: i.min(j),
                    j: i.max(j),
                });
            }
        }
    }
    let (neighbours, rows): (Neighbours, Vec<Row>) = match &images {
        // Open: the coarse rows are the neighbours.
        None => {
            let neighbours = Neighbours {
                offset: coarse.offset,
                index: coarse.index,
            };
            let rows = (0..n)
                .into_par_iter()
                .map(|i| own_row(i, x, h, neighbours.row(i), planar))
                .collect();
            (neighbours, rows)
        }
        // Periodic: each row swept among the images, then sorted by the originals'
        // indices (a neighbour is met once: the cell is at least two kernel diameters long).
        Some(_) => {
            let sweep = |i: usize| {
                let row = &coarse.index[coarse.offset[i]..coarse.offset[i + 1]];
                let own = own_row(i, xe, he, row, planar);
                let mut order: Vec<usize> = (0..row.len()).collect();
                order.sort_unstable_by_key(|&e| origin(row[e]));
                let pick = |v: &[f64]| order.iter().map(|&e| v[e]).collect::<Vec<f64>>();
                let sorted = Row {
                    a: order.iter().map(|&e| own.a[e]).collect(),
                    b: pick(&own.b),
                    c: pick(&own.c),
                    ..own
                };
                (
                    order.iter().map(|&e| origin(row[e])).collect::<Vec<u32>>(),
                    sorted,
                )
            };
            let swept: Vec<(Vec<u32>, Row)> = (0..n).into_par_iter().map(sweep).collect();
            let mut offset = Vec::with_capacity(n + 1);
            offset.push(0);
            let mut index = Vec::with_capacity(swept.iter().map(|r| r.0.len()).sum());
            for (row, _) in &swept {
                index.extend_from_slice(row);
                offset.push(index.len());
            }
            let rows = swept.into_iter().map(|(_, r)| r).collect();
            (Neighbours { offset, index }, rows)
        }
    };
    let back =
        |j: usize, i: usize| -> Option<usize> { neighbours.row(j).binary_search(&(i as u32)).ok() };
    let mut gamma = Vec::with_capacity(neighbours.index.len());
    let mut parts = Vec::with_capacity(neighbours.index.len());
    let mut volume = Vec::with_capacity(n);
    let mut area = Vec::with_capacity(n);
    let offset_of = |i: usize, j: usize| {
        let d = [x[j][0] - x[i][0], x[j][1] - x[i][1]];
        period.map_or(d, |p| p.nearest(d))
    };
    for (i, row) in rows.iter().enumerate() {
        let (mut v, mut ar) = (row.own_volume, row.own_area);
        for (e, &j) in neighbours.row(i).iter().enumerate() {
            let j = j as usize;
            let (aji, bji, cji) = back(j, i).map_or(([0.0; 2], 0.0, 0.0), |k| {
                (rows[j].a[k], rows[j].b[k], rows[j].c[k])
            });
            gamma.push([row.a[e][0] - aji[0], row.a[e][1] - aji[1]]);
            parts.push([row.a[e], aji]);
            if planar {
                v -= bji + offset_of(i, j)[0] * aji[0];
            } else {
                v -= bji;
                ar -= cji;
            }
        }
        volume.push(v);
        area.push(ar);
    }
    Ok(Geometry {
        frame,
        period,
        neighbours,
        gamma,
        parts,
        boundary: rows.iter().map(|r| r.boundary).collect(),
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

/// Particle i's share: per neighbour j, A_ij and the weights B_ij (r²/2) and C_ij (r) of
/// its circle's arcs inside D_j; its own arcs' volume and area terms; Γ_i^b.
struct Row {
    a: Vec<P2>,
    b: Vec<f64>,
    c: Vec<f64>,
    own_volume: f64,
    own_area: f64,
    boundary: P2,
}

fn own_row(i: usize, x: &[P2], h: &[f64], row: &[u32], planar: bool) -> Row {
    /// An event of the sweep round the circle: who toggles there (a neighbour's index in
    /// the row, `AXIS`, or `END` for the sweep's close at 2π).
    const AXIS: u32 = u32::MAX;
    const END: u32 = u32::MAX - 1;
    let (ci, rad) = (x[i], h[i]);
    let angle = |t: f64| {
        let t = t.rem_euclid(TAU);
        if t >= TAU { 0.0 } else { t }
    };
    // Who covers the circle at θ = 0, and where each neighbour's cover starts and ends: a
    // disc that holds the whole circle covers every arc; one inside it or apart none; the
    // others cover the arc [φ − α, φ + α]. Toggles at the same angle commute, so ties need
    // no order (the arcs between them have no length).
    // An event: its angle, who toggles there, and the angle's sine and cosine (from the
    // centres' offsets and the law of cosines: no trigonometric call but the angle's).
    let mut events: Vec<(f64, u32, f64, f64)> = Vec::with_capacity(2 * row.len() + 2);
    let mut covering: Vec<u32> = Vec::with_capacity(row.len());
    for (e, &j) in row.iter().enumerate() {
        let j = j as usize;
        let (dr, dz) = (x[j][0] - ci[0], x[j][1] - ci[1]);
        let d = (dr * dr + dz * dz).sqrt();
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
            t0,
            e as u32,
            sin_phi * cos_alpha - cos_phi * sin_alpha,
            cos_phi * cos_alpha + sin_phi * sin_alpha,
        ));
        events.push((
            t1,
            e as u32,
            sin_phi * cos_alpha + cos_phi * sin_alpha,
            cos_phi * cos_alpha - sin_phi * sin_alpha,
        ));
    }
    // The axis: the circle leaves r ≥ 0 where cos θ < −a/R (none in the planar frame).
    if !planar && ci[0] < rad {
        let c = -ci[0] / rad;
        let (t, s) = (c.acos(), (1.0 - c * c).max(0.0).sqrt());
        events.push((t, AXIS, s, c));
        events.push((TAU - t, AXIS, -s, c));
    }
    events.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    events.push((TAU, END, 0.0, 1.0));
    let mut out = Row {
        a: vec![[0.0; 2]; row.len()],
        b: vec![0.0; row.len()],
        c: vec![0.0; row.len()],
        own_volume: 0.0,
        own_area: 0.0,
        boundary: [0.0; 2],
    };
    let mut off_axis = false;
    let primitive = |t: f64, s: f64, c: f64| {
        if planar {
            planar_primitive(rad, t, s, c)
        } else {
            arc_primitive(ci[0], rad, t, s, c)
        }
    };
    let (mut t0, mut p0) = (0.0, primitive(0.0, 0.0, 1.0));
    for &(t1, who, s1, c1) in &events {
        if t1 > t0 {
            let p1 = primitive(t1, s1, c1);
            if !off_axis {
                let nr = [p1.0[0] - p0.0[0], p1.0[1] - p0.0[1]];
                let v = p1.1 - p0.1;
                let outside = covering.len() as f64;
                let inside = outside + 1.0;
                out.own_volume += v / inside;
                if !planar {
                    out.own_area += nr[0] / inside;
                }
                if covering.is_empty() {
                    out.boundary[0] += nr[0];
                    out.boundary[1] += nr[1];
                } else {
                    let wgt = 1.0 / (inside * outside);
                    for &e in &covering {
                        let e = e as usize;
                        out.a[e][0] += nr[0] * wgt;
                        out.a[e][1] += nr[1] * wgt;
                        out.b[e] += v * wgt;
                        out.c[e] += nr[0] * wgt;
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
    out
}

#[cfg(test)]
mod tests;
