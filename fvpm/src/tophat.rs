//! Interaction vectors, boundary vectors and volumes of top-hat (sphere-supported)
//! kernels, physics.md §8.2.
//!
//! With W_i the indicator of the ball B_i (centre x_i, radius h_i) and the Shepard
//! functions ψ_i = W_i/σ, σ = Σ_j W_j,
//!
//! * Γ_ij = A_ij − A_ji with A_ij = ∫_{S_i ∩ B_j} n_i / (σ_o(σ_o + 1)) dS, where σ_o
//!   counts the kernels other than i covering the point of the sphere S_i = ∂B_i;
//! * Γ_i^b = ∫_{S_i, σ_o = 0} n_i dS, the part of S_i no other kernel covers (the
//!   boundary of the particle cloud), so that Σ_j Γ_ij + Γ_i^b = 0;
//! * V_i = ∫ ψ_i dV = ⅓ [∫_{S_i} (x − x_i)·n_i/(σ_o + 1) dS
//!   − Σ_j ∫_{S_j ∩ B_i} (x − x_i)·n_j/(σ_o(σ_o + 1)) dS] (divergence theorem on x ψ_i).
//!
//! Each sphere is cut by its neighbours' spheres along circles into patches of constant
//! σ_o. Two ways to integrate over the patches:
//!
//! * [`Method::Exact`]: the patch integrals reduced to line integrals along the circle
//!   arcs that bound them, in closed form. The vector area of a patch is
//!   ½∮ x × dl over its boundary; its area is ∮ h (n̂·(x × dx))/(h + n̂·x) (the area form
//!   h²(1 − cos θ) dφ about a pole n̂ chosen away from every circle) plus 4πh² where the
//!   patch holds the opposite pole. An arc where σ_o changes from m (outside B_k) to
//!   m + 1 (inside) carries the difference of the patch weights. Exact to round-off, so
//!   Γ_ij = −Γ_ji and Σ_j Γ_ij + Γ_i^b = 0 hold to round-off.
//! * [`Method::Surface`]: `points` quasi-uniform (Fibonacci) points on each sphere,
//!   each weighted 4πh²/points. Antisymmetric by construction, but the sum identity and
//!   the volumes hold only to the quadrature error (the accuracy knob).

use rayon::prelude::*;

use crate::neighbours::Neighbours;
use crate::vec3::{V3, add, axpy, basis, cross, dot, norm, scale, sub};

/// How the sphere-patch integrals are computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Closed-form line integrals along the patch boundaries (exact to round-off).
    Exact,
    /// A Fibonacci quadrature with this many points per sphere.
    Surface {
        /// Points per sphere.
        points: usize,
    },
}

/// What the geometry cannot handle.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// Two particles with the same centre and radius: their kernels are one.
    #[error("particles {i} and {j} coincide (same centre and kernel radius)")]
    Coincident {
        /// One particle.
        i: usize,
        /// The other.
        j: usize,
    },
    /// A position or radius is not finite, or a radius is not positive.
    #[error("particle {i}: position or kernel radius not finite and positive")]
    Invalid {
        /// The particle.
        i: usize,
    },
}

/// Interaction vectors, boundary vectors and volumes of a particle cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// Γ_ij in the layout of the neighbour rows (`Neighbours::index`), m².
    pub gamma: Vec<V3>,
    /// Γ_i^b, m².
    pub boundary: Vec<V3>,
    /// V_i, m³.
    pub volume: Vec<f64>,
    /// The two parts of Γ_ij = A_ij − A_ji in the layout of `gamma`: [A_ij, A_ji], A_ij the
    /// part i's kernel surface carries (∫ over ∂B_i ∩ B_j), m². Between moving kernels
    /// they give the volumes' exact rate, dV_i/dt = ẋ_i·Γ_i^b + Σ_j (A_ij·ẋ_i − A_ji·ẋ_j)
    /// (test).
    pub parts: Vec<[V3; 2]>,
}

/// The patch integrals on one sphere S_i.
#[derive(Debug, Clone, Default)]
struct Row {
    /// A_ij per neighbour slot, m².
    a: Vec<V3>,
    /// ∫_{S_i ∩ B_j} 1/(σ_o(σ_o + 1)) dS per neighbour slot, m².
    w: Vec<f64>,
    /// Γ_i^b, m².
    boundary: V3,
    /// ∫_{S_i} 1/(σ_o + 1) dS, m².
    own: f64,
}

impl Row {
    /// A row of `n` neighbour slots, all zero.
    fn zeros(n: usize) -> Self {
        Self {
            a: vec![[0.0; 3]; n],
            w: vec![0.0; n],
            ..Self::default()
        }
    }
}

/// A neighbour's circle on S_i, in coordinates relative to x_i.
#[derive(Debug, Clone, Copy)]
struct Circle {
    /// Neighbour slot.
    slot: usize,
    /// Unit axis towards the neighbour.
    u: V3,
    /// Distance of the circle's plane from x_i along u, m.
    a: f64,
    /// Circle radius, m.
    rho: f64,
    e1: V3,
    e2: V3,
}

impl Circle {
    fn at(&self, t: f64) -> V3 {
        add(
            scale(self.u, self.a),
            add(
                scale(self.e1, self.rho * t.cos()),
                scale(self.e2, self.rho * t.sin()),
            ),
        )
    }

    fn angle(&self, x: V3) -> f64 {
        let r = sub(x, scale(self.u, self.a));
        dot(r, self.e2).atan2(dot(r, self.e1))
    }

    /// Whether the point x of S_i lies inside this neighbour's ball.
    fn covers(&self, x: V3) -> bool {
        dot(x, self.u) > self.a
    }

    /// The constants of the area form h n̂·(x × dx)/(h + n̂·x) along this circle on a
    /// sphere of radius h with pole n̂ (kept away from the circle).
    fn form(&self, h: f64, pole: V3) -> Form {
        let big_a = dot(pole, self.u);
        let (b1, b2) = (dot(pole, self.e1), dot(pole, self.e2));
        let g0 = h + self.a * big_a;
        let delta = self.rho * b1.hypot(b2);
        Form {
            t_ref: b2.atan2(b1),
            k: ((g0 - delta) / (g0 + delta)).sqrt(),
            scale: 2.0 / ((g0 - delta) * (g0 + delta)).sqrt(),
            h,
            a: self.a,
            big_a,
        }
    }

    /// The point at angle t with what the arc integrals need there.
    fn point(&self, t: f64, form: &Form) -> Point {
        Point {
            t,
            cos: t.cos(),
            sin: t.sin(),
            anti: form.anti(t),
        }
    }

    /// ½∫ x × dl between two points.
    fn vector_area(&self, p: &Point, q: &Point, dt: f64) -> V3 {
        let (c, s) = (q.cos - p.cos, q.sin - p.sin);
        let mut v = scale(self.u, 0.5 * self.rho * self.rho * dt);
        axpy(&mut v, 0.5 * self.rho * self.a * c, self.e2);
        axpy(&mut v, -0.5 * self.rho * self.a * s, self.e1);
        v
    }
}

/// The area form along one circle: with τ = t − t_ref, the integrand is
/// h[−a + h(A h + a)/(g0 + δ cos τ)].
#[derive(Debug, Clone, Copy)]
struct Form {
    t_ref: f64,
    /// √((g0 − δ)/(g0 + δ)).
    k: f64,
    /// 2/√(g0² − δ²).
    scale: f64,
    h: f64,
    a: f64,
    big_a: f64,
}

impl Form {
    /// A continuous antiderivative of the area form in t.
    fn anti(&self, t: f64) -> f64 {
        let tau = t - self.t_ref;
        let psi = 0.5 * tau;
        let n = (psi / std::f64::consts::TAU).round();
        let p = psi - std::f64::consts::TAU * n;
        let inv = self.scale * ((self.k * p.sin()).atan2(p.cos()) + std::f64::consts::TAU * n);
        self.h * (-self.a * tau + self.h * (self.big_a * self.h + self.a) * inv)
    }

    /// The antiderivative's growth over one full turn.
    fn turn(&self) -> f64 {
        self.h
            * (-self.a * std::f64::consts::TAU
                + self.h * (self.big_a * self.h + self.a) * self.scale * std::f64::consts::PI)
    }
}

/// A point of a circle: its angle, cos, sin, and the area form's antiderivative there.
#[derive(Debug, Clone, Copy)]
struct Point {
    t: f64,
    cos: f64,
    sin: f64,
    anti: f64,
}

/// Directions tried as the area form's pole (the one farthest from every circle wins).
const POLES: [V3; 14] = {
    const S: f64 = 0.577_350_269_189_625_8;
    [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [S, S, S],
        [S, S, -S],
        [S, -S, S],
        [S, -S, -S],
        [-S, S, S],
        [-S, S, -S],
        [-S, -S, S],
        [-S, -S, -S],
    ]
};

/// Weights 1/(m(m+1)) and friends as functions of the coverage count.
#[inline]
fn pair_weight(sigma_o: usize) -> f64 {
    if sigma_o == 0 {
        0.0
    } else {
        let s = sigma_o as f64;
        1.0 / (s * (s + 1.0))
    }
}

/// The circles and the always-covering neighbours of S_i.
fn cut(
    i: usize,
    x: &[V3],
    h: &[f64],
    row: &[u32],
) -> Result<(Vec<Circle>, Vec<usize>), GeometryError> {
    let (ci, hi) = (x[i], h[i]);
    let mut circles = Vec::with_capacity(row.len());
    let mut covers = Vec::new();
    for (slot, &j) in row.iter().enumerate() {
        let j = j as usize;
        let d = sub(x[j], ci);
        let dd = norm(d);
        let hj = h[j];
        if dd + hi <= hj {
            // S_i inside B_j: covered everywhere (a coincident larger kernel included).
            if dd == 0.0 && hj == hi {
                return Err(GeometryError::Coincident {
                    i: i.min(j),
                    j: i.max(j),
                });
            }
            covers.push(slot);
        } else if dd + hj <= hi {
            // S_j inside B_i: no point of S_i is in B_j.
        } else {
            let u = scale(d, 1.0 / dd);
            let a = (dd * dd + hi * hi - hj * hj) / (2.0 * dd);
            let rho = (hi * hi - a * a).max(0.0).sqrt();
            let (e1, e2) = basis(u);
            circles.push(Circle {
                slot,
                u,
                a,
                rho,
                e1,
                e2,
            });
        }
    }
    Ok((circles, covers))
}

/// The two points where circles `p` and `q` of a sphere of radius h cross, if they do.
fn crossing(p: &Circle, q: &Circle, h: f64) -> Option<(V3, V3)> {
    let g = dot(p.u, q.u);
    let den = 1.0 - g * g;
    if den < 1e-14 {
        return None;
    }
    let alpha = (p.a - q.a * g) / den;
    let beta = (q.a - p.a * g) / den;
    let base = add(scale(p.u, alpha), scale(q.u, beta));
    let g2 = (h * h - dot(base, base)) / den;
    if g2 <= 0.0 {
        return None;
    }
    let w = scale(cross(p.u, q.u), g2.sqrt());
    Some((add(base, w), sub(base, w)))
}

fn exact_row(i: usize, x: &[V3], h: &[f64], row: &[u32]) -> Result<Row, GeometryError> {
    let hi = h[i];
    let (circles, covers) = cut(i, x, h, row)?;
    let mut out = Row::zeros(row.len());
    // The pole farthest (in height above the opposite pole) from every circle.
    let clearance = |pole: V3| {
        circles
            .iter()
            .map(|c| {
                let a = dot(pole, c.u);
                hi + c.a * a - c.rho * (1.0 - a * a).max(0.0).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let pole = POLES
        .iter()
        .copied()
        .map(|p| (clearance(p), p))
        .fold(
            (f64::NEG_INFINITY, POLES[0]),
            |b, c| if c.0 > b.0 { c } else { b },
        )
        .1;
    // The patch holding the opposite pole contributes 4πh² times its weights.
    let south = scale(pole, -hi);
    let mut inside: Vec<usize> = covers.clone();
    inside.extend(circles.iter().filter(|c| c.covers(south)).map(|c| c.slot));
    let sphere = 4.0 * std::f64::consts::PI * hi * hi;
    let m = inside.len();
    out.own += sphere / (m as f64 + 1.0);
    for &s in &inside {
        out.w[s] += sphere * pair_weight(m);
    }
    // Crossings of every pair of circles, as (angle on the circle, the other circle).
    let nc = circles.len();
    let forms: Vec<Form> = circles.iter().map(|c| c.form(hi, pole)).collect();
    let mut crossings: Vec<Vec<(f64, usize)>> = vec![Vec::new(); nc];
    for k in 0..nc {
        for l in k + 1..nc {
            if let Some((p, q)) = crossing(&circles[k], &circles[l], hi) {
                crossings[k].push((circles[k].angle(p), l));
                crossings[k].push((circles[k].angle(q), l));
                crossings[l].push((circles[l].angle(p), k));
                crossings[l].push((circles[l].angle(q), k));
            }
        }
    }
    // Walking along a circle, each crossing toggles the other circle's membership of the
    // set covering the arc; `place[l]` is l's position in `members` (or none).
    let mut members: Vec<usize> = Vec::new();
    let mut place: Vec<usize> = vec![usize::MAX; nc];
    let mut points: Vec<Point> = Vec::new();
    for (k, c) in circles.iter().enumerate() {
        let form = &forms[k];
        let ts = &mut crossings[k];
        ts.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
        if ts.is_empty() {
            ts.push((-std::f64::consts::PI, usize::MAX));
        }
        let n = ts.len();
        points.clear();
        points.extend(ts.iter().map(|&(t, _)| c.point(t, form)));
        let first = points[0];
        points.push(Point {
            t: first.t + std::f64::consts::TAU,
            anti: first.anti + form.turn(),
            ..first
        });
        // The set covering the longest arc, tested at its midpoint (never at a crossing,
        // where a test would be ambiguous); the walk starts there and goes round.
        for &l in &members {
            place[l] = usize::MAX;
        }
        members.clear();
        let start = (0..n)
            .max_by(|&p, &q| {
                (points[p + 1].t - points[p].t).total_cmp(&(points[q + 1].t - points[q].t))
            })
            .unwrap_or(0);
        let mid = c.at(0.5 * (points[start].t + points[start + 1].t));
        for (l, d) in circles.iter().enumerate() {
            if l != k && d.covers(mid) {
                place[l] = members.len();
                members.push(l);
            }
        }
        for step in 0..n {
            let q = (start + step) % n;
            if step > 0 {
                let l = ts[q].1;
                if place[l] == usize::MAX {
                    place[l] = members.len();
                    members.push(l);
                } else {
                    let at = place[l];
                    members.swap_remove(at);
                    if at < members.len() {
                        place[members[at]] = at;
                    }
                    place[l] = usize::MAX;
                }
            }
            let (p0, p1) = (&points[q], &points[q + 1]);
            let dt = p1.t - p0.t;
            if dt <= 0.0 {
                continue;
            }
            let m = members.len() + covers.len();
            let va = c.vector_area(p0, p1, dt);
            let wa = p1.anti - p0.anti;
            // Patch weights inside B_k minus outside it.
            let (mf, mf1, mf2) = (m as f64, m as f64 + 1.0, m as f64 + 2.0);
            let to_k = 1.0 / (mf1 * mf2);
            axpy(&mut out.a[c.slot], to_k, va);
            out.w[c.slot] += to_k * wa;
            if m > 0 {
                let to_member = -2.0 / (mf * mf1 * mf2);
                for s in members
                    .iter()
                    .map(|&l| circles[l].slot)
                    .chain(covers.iter().copied())
                {
                    axpy(&mut out.a[s], to_member, va);
                    out.w[s] += to_member * wa;
                }
            } else {
                axpy(&mut out.boundary, -1.0, va);
            }
            out.own -= wa / (mf1 * mf2);
        }
    }
    Ok(out)
}

fn surface_row(
    i: usize,
    x: &[V3],
    h: &[f64],
    row: &[u32],
    points: usize,
) -> Result<Row, GeometryError> {
    let hi = h[i];
    let (circles, covers) = cut(i, x, h, row)?;
    let mut out = Row::zeros(row.len());
    let area = 4.0 * std::f64::consts::PI * hi * hi / points as f64;
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut members = Vec::new();
    for q in 0..points {
        let z = 1.0 - (2.0 * q as f64 + 1.0) / points as f64;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = golden * q as f64;
        let n = [r * phi.cos(), r * phi.sin(), z];
        let p = scale(n, hi);
        members.clear();
        members.extend_from_slice(&covers);
        members.extend(circles.iter().filter(|c| c.covers(p)).map(|c| c.slot));
        let m = members.len();
        out.own += area / (m as f64 + 1.0);
        if m == 0 {
            axpy(&mut out.boundary, area, n);
        }
        for &s in &members {
            axpy(&mut out.a[s], area * pair_weight(m), n);
            out.w[s] += area * pair_weight(m);
        }
    }
    Ok(out)
}

/// Γ_ij, Γ_i^b and V_i of particles at `x` (m) with kernel radii `h` (m) and neighbours
/// `nb` (from [`Neighbours::find`] on the same particles). Rows are computed in
/// parallel; the result does not depend on the thread count.
pub fn geometry(
    x: &[V3],
    h: &[f64],
    nb: &Neighbours,
    method: Method,
) -> Result<Geometry, GeometryError> {
    for i in 0..x.len() {
        if !(x[i].iter().all(|v| v.is_finite()) && h[i].is_finite() && h[i] > 0.0) {
            return Err(GeometryError::Invalid { i });
        }
    }
    let rows: Vec<Row> = (0..x.len())
        .into_par_iter()
        .map(|i| match method {
            Method::Exact => exact_row(i, x, h, nb.row(i)),
            Method::Surface { points } => surface_row(i, x, h, nb.row(i), points.max(1)),
        })
        .collect::<Result<_, _>>()?;
    Ok(assemble(x, h, nb, &rows))
}

/// One kernel's surface integrals against its neighbour slots: what both kernels'
/// geometries ([`geometry`], [`crate::cube::geometry`]) assemble into Γ_ij, Γ_i^b and V_i.
pub(crate) trait Surface: Sync {
    /// A_ij, m².
    fn a(&self, slot: usize) -> V3;
    /// The part of A_ij the volume's moment takes, m².
    fn moment(&self, slot: usize) -> V3;
    /// The weight's integral w_ij, m².
    fn w(&self, slot: usize) -> f64;
    /// ∫ dS/(σ_o + 1) over the kernel's own surface, m².
    fn own(&self) -> f64;
    /// Γ_i^b, m².
    fn boundary(&self) -> V3;
}

impl Surface for Row {
    fn a(&self, slot: usize) -> V3 {
        self.a[slot]
    }
    fn moment(&self, slot: usize) -> V3 {
        self.a[slot]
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

/// Γ_ij = A_ij − A_ji, Γ_i^b and V_i = ⅓ [h_i own_i − Σ_j (h_j w_ji + (x_j − x_i)·A'_ji)]
/// from every kernel's `rows`.
pub(crate) fn assemble<R: Surface>(x: &[V3], h: &[f64], nb: &Neighbours, rows: &[R]) -> Geometry {
    // The slot of i in row j, for every slot (j in row i).
    let mirror: Vec<usize> = (0..x.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            nb.row(i).iter().map(move |&j| {
                nb.position(j as usize, i as u32)
                    .expect("neighbour rows are symmetric")
                    - nb.offset[j as usize]
            })
        })
        .collect();
    let parts: Vec<[V3; 2]> = (0..x.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let mirror = &mirror;
            nb.row(i).iter().enumerate().map(move |(s, &j)| {
                let back = mirror[nb.offset[i] + s];
                [rows[i].a(s), rows[j as usize].a(back)]
            })
        })
        .collect();
    let gamma: Vec<V3> = parts.iter().map(|[a, b]| sub(*a, *b)).collect();
    let volume: Vec<f64> = (0..x.len())
        .into_par_iter()
        .map(|i| {
            let mut v = h[i] * rows[i].own();
            for (s, &j) in nb.row(i).iter().enumerate() {
                let j = j as usize;
                let back = mirror[nb.offset[i] + s];
                v -= dot(sub(x[j], x[i]), rows[j].moment(back)) + h[j] * rows[j].w(back);
            }
            v / 3.0
        })
        .collect();
    Geometry {
        gamma,
        boundary: rows.iter().map(|r| r.boundary()).collect(),
        volume,
        parts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A jittered n×n×n lattice of spacing 1 with radii 1.2–1.5 (deterministic).
    fn cloud(n: usize, jitter: f64) -> (Vec<V3>, Vec<f64>) {
        let mut lcg = crate::Lcg(7);
        let mut r = || lcg.uniform();
        let mut x = Vec::new();
        let mut h = Vec::new();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    x.push([
                        i as f64 + jitter * (r() - 0.5),
                        j as f64 + jitter * (r() - 0.5),
                        k as f64 + jitter * (r() - 0.5),
                    ]);
                    h.push(1.2 + 0.3 * r());
                }
            }
        }
        (x, h)
    }

    /// ∫_{B_i} 1/σ dV by the midpoint rule on a grid of side `step` (m), per particle.
    fn volumes_by_grid(x: &[V3], h: &[f64], step: f64) -> Vec<f64> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for (p, &r) in x.iter().zip(h) {
            for d in 0..3 {
                lo[d] = lo[d].min(p[d] - r);
                hi[d] = hi[d].max(p[d] + r);
            }
        }
        let n: [usize; 3] = std::array::from_fn(|d| ((hi[d] - lo[d]) / step).ceil() as usize);
        let mut v = vec![0.0; x.len()];
        let mut inside = Vec::new();
        for a in 0..n[0] {
            for b in 0..n[1] {
                for c in 0..n[2] {
                    let q = [
                        lo[0] + (a as f64 + 0.5) * step,
                        lo[1] + (b as f64 + 0.5) * step,
                        lo[2] + (c as f64 + 0.5) * step,
                    ];
                    inside.clear();
                    inside.extend((0..x.len()).filter(|&i| {
                        let d = sub(q, x[i]);
                        dot(d, d) < h[i] * h[i]
                    }));
                    for &i in &inside {
                        v[i] += step.powi(3) / inside.len() as f64;
                    }
                }
            }
        }
        v
    }

    #[test]
    fn two_kernels_match_the_lens_geometry() {
        // Equal spheres h = 1 at distance d: the circle has ρ² = h² − d²/4, each
        // one-sided vector area is ½ πρ² (σ_o = 1 on the cap), so Γ_01 = πρ² along the
        // line of centres; each volume is half the union 2·4π/3 − π(4h + d)(2h − d)²/12.
        for d in [0.3, 1.0, 1.7] {
            let x = [[0.0, 0.0, 0.0], [d, 0.0, 0.0]];
            let h = [1.0, 1.0];
            let nb = Neighbours::find(&x, &h);
            let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
            let rho2 = 1.0 - d * d / 4.0;
            let pi = std::f64::consts::PI;
            assert!(
                (g.gamma[0][0] - pi * rho2).abs() < 1e-12,
                "{:?}",
                g.gamma[0]
            );
            assert!(g.gamma[0][1].abs() < 1e-12 && g.gamma[0][2].abs() < 1e-12);
            assert_eq!(g.gamma[1], scale(g.gamma[0], -1.0));
            let union = 8.0 * pi / 3.0 - pi * (4.0 + d) * (2.0 - d).powi(2) / 12.0;
            for i in 0..2 {
                assert!(
                    (g.volume[i] - union / 2.0).abs() < 1e-12,
                    "{d}: {:?}",
                    g.volume
                );
            }
        }
    }

    #[test]
    fn interaction_vectors_are_antisymmetric_and_close_with_the_boundary() {
        // A jittered lattice with unequal radii: Γ_ij = −Γ_ji exactly, and
        // Σ_j Γ_ij + Γ_i^b = 0 to round-off (1e-12 of h²) for every particle — so a
        // uniform flux leaves every particle unchanged (free-stream preservation).
        let (x, h) = cloud(5, 0.4);
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let mut worst: f64 = 0.0;
        for (i, &hi) in h.iter().enumerate() {
            let mut sum = g.boundary[i];
            for (s, &j) in nb.row(i).iter().enumerate() {
                let ij = g.gamma[nb.offset[i] + s];
                let ji = g.gamma[nb.position(j as usize, i as u32).unwrap()];
                assert_eq!(ij, scale(ji, -1.0), "({i}, {j})");
                sum = add(sum, ij);
            }
            worst = worst.max(norm(sum) / (hi * hi));
            // A uniform flux F: the residual Σ_j F·Γ_ij + F·Γ_i^b.
            let f = [0.3, -1.1, 2.0];
            let residual = dot(f, sum);
            assert!(residual.abs() < 1e-11, "particle {i}: {residual}");
        }
        assert!(worst < 1e-12, "{worst}");
        // Interior particles have no boundary vector.
        let centre = 2 * 25 + 2 * 5 + 2;
        assert!(norm(g.boundary[centre]) < 1e-12, "{:?}", g.boundary[centre]);
    }

    #[test]
    fn the_parts_give_the_volumes_exact_rate_between_moving_kernels() {
        // A jittered lattice of unequal spheres (and of cubes) moving with random
        // velocities ẋ: dV_i/dt = ẋ_i·Γ_i^b + Σ_j (A_ij·ẋ_i − A_ji·ẋ_j) against the central
        // difference of the volumes over ±δ ẋ (10⁻⁶ of the largest rate), and
        // A_ij − A_ji = Γ_ij exactly. The cubes' volumes are smooth only between the
        // positions where two faces cross: δ = 10⁻⁶ keeps every crossing outside ±δ here
        // (at 10⁻⁴ one particle's difference straddled one and read 10⁻³ off).
        let (x, h) = cloud(4, 0.4);
        let mut lcg = crate::Lcg(3);
        let v: Vec<V3> = (0..x.len())
            .map(|_| {
                [
                    lcg.uniform() - 0.5,
                    lcg.uniform() - 0.5,
                    lcg.uniform() - 0.5,
                ]
            })
            .collect();
        type Build = fn(&[V3], &[f64]) -> (Neighbours, Geometry);
        let spheres: Build = |x, h| {
            let nb = Neighbours::find(x, h);
            let g = geometry(x, h, &nb, Method::Exact).unwrap();
            (nb, g)
        };
        let cubes: Build = |x, h| {
            let nb = Neighbours::find_cubes(x, h);
            let g = crate::cube::geometry(x, h, &nb).unwrap();
            (nb, g)
        };
        for (what, build) in [("spheres", spheres), ("cubes", cubes)] {
            let (nb, g) = build(&x, &h);
            let delta = 1e-6;
            let moved = |s: f64| -> Vec<f64> {
                let y: Vec<V3> = x
                    .iter()
                    .zip(&v)
                    .map(|(p, u)| add(*p, scale(*u, s * delta)))
                    .collect();
                build(&y, &h).1.volume
            };
            let (up, down) = (moved(1.0), moved(-1.0));
            let rate: Vec<f64> = (0..x.len())
                .map(|i| {
                    let mut r = dot(v[i], g.boundary[i]);
                    for (s, &j) in nb.row(i).iter().enumerate() {
                        let [a, b] = g.parts[nb.offset[i] + s];
                        assert_eq!(sub(a, b), g.gamma[nb.offset[i] + s], "{what}");
                        r += dot(a, v[i]) - dot(b, v[j as usize]);
                    }
                    r
                })
                .collect();
            let largest = rate.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
            for i in 0..x.len() {
                let difference = (up[i] - down[i]) / (2.0 * delta);
                assert!(
                    (rate[i] - difference).abs() < 1e-6 * largest,
                    "{what} particle {i}: {} against the difference {difference}",
                    rate[i]
                );
            }
        }
    }

    #[test]
    fn volumes_partition_the_covered_volume() {
        // Σ V_i is the volume of the union of the balls, and each V_i = ∫_{B_i} dV/σ: both
        // against the midpoint rule on a 0.02-spaced grid (its own error ~1e-3).
        let (x, h) = cloud(3, 0.4);
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let grid = volumes_by_grid(&x, &h, 0.02);
        let (total, want): (f64, f64) = (g.volume.iter().sum(), grid.iter().sum());
        assert!((total / want - 1.0).abs() < 1e-3, "{total} vs {want}");
        for (i, (v, want)) in g.volume.iter().zip(&grid).enumerate() {
            assert!((v / want - 1.0).abs() < 5e-3, "particle {i}: {v} vs {want}");
        }
    }

    #[test]
    fn the_surface_quadrature_converges_to_the_exact_geometry() {
        let (x, h) = cloud(3, 0.4);
        let nb = Neighbours::find(&x, &h);
        let exact = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let scale_g = exact.gamma.iter().map(|g| norm(*g)).fold(0.0, f64::max);
        let mut last = f64::INFINITY;
        for points in [200, 2000, 20000] {
            let q = geometry(&x, &h, &nb, Method::Surface { points }).unwrap();
            let err = q
                .gamma
                .iter()
                .zip(&exact.gamma)
                .map(|(a, b)| norm(sub(*a, *b)))
                .fold(0.0, f64::max)
                / scale_g;
            assert!(err < last, "{points}: {err} after {last}");
            last = err;
        }
        assert!(last < 2e-3, "{last}");
    }

    #[test]
    fn coincident_and_invalid_particles_are_typed_errors() {
        let x = [[0.0; 3], [0.0; 3]];
        let h = [1.0, 1.0];
        let nb = Neighbours::find(&x, &h);
        assert_eq!(
            geometry(&x, &h, &nb, Method::Exact),
            Err(GeometryError::Coincident { i: 0, j: 1 })
        );
        let x = [[0.0; 3], [f64::NAN, 0.0, 0.0]];
        let nb = Neighbours::find(&x, &h);
        assert_eq!(
            geometry(&x, &h, &nb, Method::Exact),
            Err(GeometryError::Invalid { i: 1 })
        );
    }
}
#[cfg(test)]
mod lattice {
    use super::*;

    #[test]
    fn a_perfect_lattice_with_its_degenerate_crossings_is_exact() {
        // On a regular lattice many circles cross at one point; the walk along each circle
        // must still find the right covering sets. By symmetry an interior particle's
        // volume is Δx³ and its interaction vectors sum to zero, both to round-off; the
        // finest quadrature agrees to 1e-3.
        for ratio in [1.1, 1.3, 1.5] {
            let mut x = Vec::new();
            for k in 0..7 {
                for j in 0..7 {
                    for i in 0..7 {
                        x.push([i as f64, j as f64, k as f64]);
                    }
                }
            }
            let h = vec![ratio; x.len()];
            let nb = Neighbours::find(&x, &h);
            let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
            let i = (3 * 7 + 3) * 7 + 3;
            let mut sum = g.boundary[i];
            for k in nb.offset[i]..nb.offset[i + 1] {
                sum = add(sum, g.gamma[k]);
            }
            assert!(norm(sum) < 1e-12, "{ratio}: {sum:?}");
            assert!(
                (g.volume[i] - 1.0).abs() < 1e-12,
                "{ratio}: {}",
                g.volume[i]
            );
            let total: f64 = g.volume.iter().sum();
            assert!(total > 216.0, "{total}");
            let q = geometry(&x, &h, &nb, Method::Surface { points: 20000 }).unwrap();
            for k in nb.offset[i]..nb.offset[i + 1] {
                assert!(
                    norm(sub(g.gamma[k], q.gamma[k])) < 1e-3 * ratio * ratio,
                    "{ratio}"
                );
            }
        }
    }
}
