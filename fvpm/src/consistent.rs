//! Consistent interaction vectors: the smallest antisymmetric change of the Γ_ij that
//! makes the plain FVPM gradient exact for linear fields at every particle, surfaces
//! included, while keeping each interior particle's sum Σ_j Γ_ij.
//!
//! The plain gradient V_i ∇f_i ≈ Σ_j ½(f_j − f_i) Γ_ij is exact for a linear field only
//! where ½ Σ_j (x_j − x_i) ⊗ Γ_ij = V_i I, which fails near boundaries (a free surface's
//! top layer reads its through-thickness derivatives at about half of the truth) and on
//! irregular clouds. Renormalising the gradient (M_i⁻¹) fixes the gradient but its
//! adjoint, the force of a stress field, is then no longer zero-order consistent (a
//! uniform stress pushes the particles below a surface). Here instead the pair vectors
//! themselves are corrected, Γ̃_ij = Γ_ij + δ_ij with δ_ji = −δ_ij, so that at every
//! particle
//!
//! * Σ_j δ_ij = 0 where Σ_j Γ_ij = −Γ_i^b vanishes (every particle whose kernel does
//!   not reach the cloud's boundary, nor a removed neighbour's void): a uniform stress
//!   then pushes no interior particle, as with Γ;
//! * ½ Σ_j (x_j − x_i) ⊗ Γ̃_ij = V_i I: the gradient ½ Σ_j (f_j − f_i) Γ̃_ij / V_i is
//!   exact for linear fields (where the particle asks for it, see [`consistent`]);
//!
//! and Σ_pairs |δ_ij|² / |Γ_ij| is least. The surface particles' sums cannot be kept as
//! well: for antisymmetric vectors Σ_i Σ_j ½(x_j − x_i) ⊗ Γ̃_ij = −Σ_i x_i ⊗ Σ_j Γ̃_ij,
//! and linear exactness everywhere makes it Σ_i V_i I, which the boundary vectors
//! placed at the particles' centres, Σ_i x_i ⊗ Γ_i^b, miss by about half a layer of
//! volume. So a surface particle's boundary vector moves (the surface traction of a
//! uniform stress is shared a little differently among the surface particles; its sum,
//! zero, is kept). Because the vectors stay antisymmetric, the
//! central flux ½(P_i + P_j)Γ̃_ij is still the exact adjoint of the gradient (the energy
//! budget closes) and conserves momentum; and since Σ_j (x_j − x_i) ⊗ Γ̃_ij = 2V_i I is
//! symmetric, angular momentum too.
//!
//! The Lagrange conditions give δ_ij = |Γ_ij| [λ_i − λ_j + ½(Λ_i + Λ_j)ᵀ(x_j − x_i)]
//! with a vector λ_i and a matrix Λ_i per particle: twelve unknowns per particle in a
//! sparse symmetric positive semi-definite system, solved by Jacobi-preconditioned
//! conjugate gradients (with a relative Tikhonov term [`REGULARISATION`] so that a
//! particle whose neighbours cannot support an exact gradient gets the closest one
//! instead of an unbounded correction). Every sum runs per particle in row order and the
//! global dot products add the particles' shares in index order, so the result has the
//! same bits on any thread count.
//!
//! What it showed (the micro-node's erosion-mechanics study): the conditions cannot be
//! met by a correction local to the surface. In 1-D with nearest-neighbour pairs they
//! contradict each other (linear exactness at the end particle asks g₀ = 2V₀, at the next
//! ½(g₀ + g₁) = V₁, its kept sum g₁ = g₀); in 3-D the solution exists but its largest
//! change grows with the block (3.05, 5.85, 10.5, 26.5 times the largest |Γ_ij| on 6³,
//! 10²×6, 16²×8 and 30²×15 lattices), and vectors changed that much stiffen the scheme
//! beyond a useful step. So no antisymmetric pair vectors give both an exact surface
//! gradient and a zero-order consistent force; the module stays as the instrument of that
//! measurement (the solid's `Gradient::Consistent` study mode).

use rayon::prelude::*;

use crate::neighbours::Neighbours;
use crate::vec3::{V3, norm, sub};

/// The per-particle unknowns: λ (3) then Λ by rows (9).
pub type Multipliers = [f64; 12];

/// The Tikhonov term, relative to the system's diagonal: modes of the constraint system
/// weaker than this are not enforced (on a jittered block the constraints are then met
/// to ~10⁻⁹; see the tests).
pub const REGULARISATION: f64 = 1e-9;

/// |Σ_j Γ_ij| over Σ_j |Γ_ij| at most which a particle is interior (its sum is kept).
pub const INTERIOR: f64 = 1e-6;

/// Relative residual of the conjugate-gradient solve at which it stops.
pub const TOLERANCE: f64 = 1e-11;

/// Most conjugate-gradient iterations.
pub const MAX_ITERATIONS: usize = 5000;

/// The corrected vectors and how well they meet the conditions.
#[derive(Debug, Clone)]
pub struct Consistent {
    /// Γ̃_ij, in the neighbour rows' order, m².
    pub gamma: Vec<V3>,
    /// The solution, per particle (a warm start for a nearby cloud).
    pub multipliers: Vec<Multipliers>,
    /// Conjugate-gradient iterations taken.
    pub iterations: usize,
    /// Largest |½ Σ_j (x_j − x_i) ⊗ Γ̃_ij / V_i − I| entry over the particles that asked
    /// for exactness (dimensionless).
    pub linear_error: f64,
    /// Largest |Σ_j δ_ij| over Σ_j |Γ_ij| of the interior particles (dimensionless).
    pub sum_error: f64,
    /// Largest |δ_ij| over the largest |Γ_ik| of the particle's row (dimensionless): how
    /// far from the plain vectors the correction went.
    pub largest_change: f64,
}

/// The consistent vectors of a cloud: reference positions `x` (m), volumes `vol` (m³),
/// symmetric neighbour rows `nb` and their interaction vectors `gamma` (m², Γ_ji = −Γ_ij).
/// `exact[i]` says whether particle i's gradient must be exact for linear fields (a
/// particle whose neighbours span too little asks only for its sum); `start` is an
/// earlier solution on the same particles, or none.
pub fn consistent(
    x: &[V3],
    vol: &[f64],
    nb: &Neighbours,
    gamma: &[V3],
    exact: &[bool],
    start: Option<&[Multipliers]>,
) -> Consistent {
    let n = x.len();
    assert!(vol.len() == n && nb.len() == n && exact.len() == n);
    let weight: Vec<f64> = gamma.iter().map(|g| norm(*g)).collect();
    // The interior particles, whose sums are kept.
    let interior: Vec<bool> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut s = [0.0; 3];
            let mut area = 0.0;
            for k in nb.offset[i]..nb.offset[i + 1] {
                for b in 0..3 {
                    s[b] += gamma[k][b];
                }
                area += weight[k];
            }
            norm(s) <= INTERIOR * area
        })
        .collect();
    // The pair correction of row entry k (i → j) for the multipliers y.
    let delta = |y: &[Multipliers], i: usize, k: usize| -> V3 {
        let j = nb.index[k] as usize;
        let d = sub(x[j], x[i]);
        let (yi, yj) = (&y[i], &y[j]);
        // Only the multipliers of the rows a particle has (the system stays symmetric).
        let lam = |p: usize, y: &Multipliers, b: usize| if interior[p] { y[b] } else { 0.0 };
        let big = |p: usize, y: &Multipliers, c: usize| if exact[p] { y[c] } else { 0.0 };
        std::array::from_fn(|b| {
            let mut v = lam(i, yi, b) - lam(j, yj, b);
            for (a, da) in d.iter().enumerate() {
                let c = 3 + 3 * a + b;
                v += 0.5 * (big(i, yi, c) + big(j, yj, c)) * da;
            }
            weight[k] * v
        })
    };
    // The constraints' values C δ(y) at particle i (a surface particle has no sum rows,
    // its λ stays 0; a particle not asking for exactness no linear rows, its Λ stays 0).
    let constraints = |y: &[Multipliers], i: usize| -> Multipliers {
        let mut c = [0.0; 12];
        for k in nb.offset[i]..nb.offset[i + 1] {
            let dl = delta(y, i, k);
            let d = sub(x[nb.index[k] as usize], x[i]);
            for b in 0..3 {
                if interior[i] {
                    c[b] += dl[b];
                }
                if exact[i] {
                    for a in 0..3 {
                        c[3 + 3 * a + b] += 0.5 * d[a] * dl[b];
                    }
                }
            }
        }
        c
    };
    // Jacobi diagonal, with the Tikhonov term's scale.
    let diag: Vec<Multipliers> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut m = [0.0; 12];
            for k in nb.offset[i]..nb.offset[i + 1] {
                let d = sub(x[nb.index[k] as usize], x[i]);
                for b in 0..3 {
                    if interior[i] {
                        m[b] += weight[k];
                    }
                    if exact[i] {
                        for a in 0..3 {
                            m[3 + 3 * a + b] += 0.25 * weight[k] * d[a] * d[a];
                        }
                    }
                }
            }
            m.map(|v| if v > 0.0 { v } else { 1.0 })
        })
        .collect();
    let apply = |y: &[Multipliers]| -> Vec<Multipliers> {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut c = constraints(y, i);
                for (c, (yv, dv)) in c.iter_mut().zip(y[i].iter().zip(&diag[i])) {
                    *c += REGULARISATION * dv * yv;
                }
                c
            })
            .collect()
    };
    // The right-hand side: Σ_j δ_ij = 0, ½ Σ_j d ⊗ δ = V_i I − ½ Σ_j d ⊗ Γ_ij.
    let rhs: Vec<Multipliers> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut r = [0.0; 12];
            if exact[i] {
                for a in 0..3 {
                    r[3 + 4 * a] = vol[i];
                }
                for k in nb.offset[i]..nb.offset[i + 1] {
                    let d = sub(x[nb.index[k] as usize], x[i]);
                    for a in 0..3 {
                        for b in 0..3 {
                            r[3 + 3 * a + b] -= 0.5 * d[a] * gamma[k][b];
                        }
                    }
                }
            }
            r
        })
        .collect();
    let dot = |a: &[Multipliers], b: &[Multipliers]| -> f64 {
        let per: Vec<f64> = a
            .par_iter()
            .zip(b)
            .map(|(u, v)| u.iter().zip(v).map(|(p, q)| p * q).sum())
            .collect();
        per.iter().sum()
    };
    let mut y: Vec<Multipliers> = match start {
        Some(s) if s.len() == n => s.to_vec(),
        _ => vec![[0.0; 12]; n],
    };
    let ay = apply(&y);
    let mut r: Vec<Multipliers> = rhs
        .iter()
        .zip(&ay)
        .map(|(b, a)| std::array::from_fn(|c| b[c] - a[c]))
        .collect();
    let precondition = |r: &[Multipliers]| -> Vec<Multipliers> {
        r.iter()
            .zip(&diag)
            .map(|(r, d)| std::array::from_fn(|c| r[c] / d[c]))
            .collect()
    };
    let b_norm = dot(&rhs, &rhs).sqrt();
    let mut z = precondition(&r);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS && dot(&r, &r).sqrt() > TOLERANCE * b_norm {
        let ap = apply(&p);
        let pap = dot(&p, &ap);
        if pap.is_nan() || pap <= 0.0 {
            break;
        }
        let alpha = rz / pap;
        for ((y, r), (p, ap)) in y.iter_mut().zip(r.iter_mut()).zip(p.iter().zip(&ap)) {
            for c in 0..12 {
                y[c] += alpha * p[c];
                r[c] -= alpha * ap[c];
            }
        }
        z = precondition(&r);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for (p, z) in p.iter_mut().zip(&z) {
            for c in 0..12 {
                p[c] = z[c] + beta * p[c];
            }
        }
        iterations += 1;
    }
    // The corrected vectors and their errors.
    let rows: Vec<(Vec<V3>, f64, f64, f64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut out = Vec::with_capacity(nb.offset[i + 1] - nb.offset[i]);
            let mut sum = [0.0; 3];
            let mut area = 0.0;
            let mut change = 0.0f64;
            let largest = (nb.offset[i]..nb.offset[i + 1])
                .map(|k| weight[k])
                .fold(0.0, f64::max);
            let mut m = [[0.0; 3]; 3];
            for k in nb.offset[i]..nb.offset[i + 1] {
                let dl = delta(&y, i, k);
                let g: V3 = std::array::from_fn(|b| gamma[k][b] + dl[b]);
                let d = sub(x[nb.index[k] as usize], x[i]);
                for b in 0..3 {
                    sum[b] += dl[b];
                    for a in 0..3 {
                        m[a][b] += 0.5 * d[a] * g[b] / vol[i];
                    }
                }
                area += weight[k];
                if largest > 0.0 {
                    change = change.max(norm(dl) / largest);
                }
                out.push(g);
            }
            let linear = if exact[i] {
                (0..3)
                    .flat_map(|a| (0..3).map(move |b| (a, b)))
                    .map(|(a, b)| (m[a][b] - if a == b { 1.0 } else { 0.0 }).abs())
                    .fold(0.0, f64::max)
            } else {
                0.0
            };
            let sum = if area > 0.0 && interior[i] {
                norm(sum) / area
            } else {
                0.0
            };
            (out, linear, sum, change)
        })
        .collect();
    let mut out = Consistent {
        gamma: Vec::with_capacity(gamma.len()),
        multipliers: y,
        iterations,
        linear_error: 0.0,
        sum_error: 0.0,
        largest_change: 0.0,
    };
    for (g, linear, sum, change) in rows {
        out.gamma.extend(g);
        out.linear_error = out.linear_error.max(linear);
        out.sum_error = out.sum_error.max(sum);
        out.largest_change = out.largest_change.max(change);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tophat::{Method, geometry};
    use crate::vec3::dot as vdot;

    /// A jittered 6×6×6 block at h/Δx = 1.1 (the solid's kernel ratio).
    fn block(jitter: f64) -> (Vec<V3>, Vec<f64>) {
        let mut lcg = crate::Lcg(5);
        let mut r = || lcg.uniform() - 0.5;
        let mut x = Vec::new();
        for i in 0..6 {
            for j in 0..6 {
                for k in 0..6 {
                    x.push([
                        i as f64 + jitter * r(),
                        j as f64 + jitter * r(),
                        k as f64 + jitter * r(),
                    ]);
                }
            }
        }
        let h = vec![1.1; x.len()];
        (x, h)
    }

    #[test]
    fn the_corrected_plain_gradient_is_exact_for_linear_fields_at_every_particle() {
        for jitter in [0.0, 0.2] {
            let (x, h) = block(jitter);
            let nb = Neighbours::find(&x, &h);
            let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
            let exact = vec![true; x.len()];
            let c = consistent(&x, &g.volume, &nb, &g.gamma, &exact, None);
            eprintln!(
                "jitter {jitter}: {} iterations, linear {:.1e}, sum {:.1e}, change {:.2}",
                c.iterations, c.linear_error, c.sum_error, c.largest_change
            );
            assert!(c.linear_error < 1e-6, "{jitter}: {c:?}");
            // The plain gradient with Γ̃ reads a linear field exactly (corners included);
            // with Γ the top layer's through-thickness derivative is about half.
            let want = [0.7, -2.0, 1.5];
            let f: Vec<f64> = x.iter().map(|p| 3.0 + vdot(want, *p)).collect();
            let plain = |gam: &[V3], i: usize| -> V3 {
                let mut v = [0.0; 3];
                for k in nb.offset[i]..nb.offset[i + 1] {
                    let df = f[nb.index[k] as usize] - f[i];
                    for a in 0..3 {
                        v[a] += 0.5 * df * gam[k][a] / g.volume[i];
                    }
                }
                v
            };
            for i in 0..x.len() {
                let v = plain(&c.gamma, i);
                assert!(
                    norm(sub(v, want)) < 1e-5 * norm(want),
                    "{jitter} {i}: {v:?}"
                );
            }
            let top = 2 * 36 + 2 * 6 + 5;
            let before = plain(&g.gamma, top)[2] / want[2];
            assert!((0.2..0.8).contains(&before), "{before}");
            // Antisymmetric, and each interior particle's sum (zero) kept: a uniform
            // stress pushes none of them.
            let mut interior = 0;
            for i in 0..x.len() {
                let (mut s, mut s0) = ([0.0; 3], [0.0; 3]);
                let mut area = 0.0;
                for k in nb.offset[i]..nb.offset[i + 1] {
                    let j = nb.index[k] as usize;
                    let back = nb.position(j, i as u32).unwrap();
                    for a in 0..3 {
                        assert!((c.gamma[k][a] + c.gamma[back][a]).abs() < 1e-14);
                        s[a] += c.gamma[k][a];
                        s0[a] += g.gamma[k][a];
                    }
                    area += norm(g.gamma[k]);
                }
                if norm(s0) <= INTERIOR * area {
                    interior += 1;
                    assert!(norm(s) < 1e-7 * area, "{i}: {s:?}");
                }
            }
            assert!(interior >= 4 * 4 * 4, "{interior}");
            // A lattice corner reads each derivative at about a third: its vectors grow
            // about three times (measured 3.05).
            assert!(c.largest_change < 4.0, "{c:?}");
        }
    }

    #[test]
    fn a_warm_start_from_the_solution_takes_no_iteration_and_threads_change_no_bit() {
        let (x, h) = block(0.2);
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let exact = vec![true; x.len()];
        let c = consistent(&x, &g.volume, &nb, &g.gamma, &exact, None);
        assert!(c.iterations > 10);
        let again = consistent(&x, &g.volume, &nb, &g.gamma, &exact, Some(&c.multipliers));
        assert!(again.iterations <= 1, "{}", again.iterations);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| consistent(&x, &g.volume, &nb, &g.gamma, &exact, None));
        assert_eq!(one.gamma, c.gamma);
    }

    #[test]
    fn the_correction_grows_with_the_block_it_is_not_a_surface_fix() {
        // The conditions are incompatible near a surface: in 1-D (pairs of nearest
        // neighbours only, g per pair) linear exactness at the end particle asks g₀ = 2V₀
        // and at the next ½(g₀ + g₁) = V₁, while that particle's kept sum asks g₁ = g₀.
        // In 3-D the second neighbours make them solvable, but only through corrections
        // that grow with the block, not a layer's worth of change (measured: largest
        // change 3.05, 5.85, 10.5 on 6³, 10²×6, 16²×8 lattices; 26.5 on 30²×15).
        let lattice = |nx: i32, nz: i32| -> f64 {
            let mut x = Vec::new();
            for i in 0..nx {
                for j in 0..nx {
                    for k in 0..nz {
                        x.push([i as f64, j as f64, k as f64]);
                    }
                }
            }
            let h = vec![1.1; x.len()];
            let nb = Neighbours::find(&x, &h);
            let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
            let exact = vec![true; x.len()];
            let c = consistent(&x, &g.volume, &nb, &g.gamma, &exact, None);
            assert!(c.linear_error < 1e-6 && c.sum_error < 1e-6, "{c:?}");
            c.largest_change
        };
        let (small, medium, large) = (lattice(6, 6), lattice(10, 6), lattice(16, 8));
        assert!((small - 3.05).abs() < 0.05, "{small}");
        assert!(
            medium > 1.8 * small && large > 3.0 * small,
            "{small} {medium} {large}"
        );
    }

    #[test]
    fn a_particle_that_cannot_be_exact_keeps_its_sum_and_the_rest_stay_exact() {
        let (mut x, mut h) = block(0.1);
        // A particle hanging above the top face on one neighbour.
        x.push([2.0, 2.0, 7.1]);
        h.push(1.1);
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let mut exact = vec![true; x.len()];
        *exact.last_mut().unwrap() = false;
        let c = consistent(&x, &g.volume, &nb, &g.gamma, &exact, None);
        eprintln!(
            "hanging: {} iterations, linear {:.1e}, sum {:.1e}, change {:.2}",
            c.iterations, c.linear_error, c.sum_error, c.largest_change
        );
        assert!(c.linear_error < 1e-6 && c.sum_error < 1e-7, "{c:?}");
    }
}
