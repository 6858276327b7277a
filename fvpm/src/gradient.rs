//! Particle gradients from the interaction vectors.
//!
//! The FVPM gradient of a field f at particle i, from ∫ψ_i ∇f dV ≈ V_i ∇f_i and the
//! discrete divergence theorem, is V_i ∇f_i ≈ Σ_j ½(f_i + f_j) Γ_ij + f_i Γ_i^b
//! = Σ_j ½(f_j − f_i) Γ_ij (using Σ_j Γ_ij + Γ_i^b = 0). It is exact for constants but
//! not, on irregular clouds and near boundaries, for linear fields. The renormalised
//! form used here replaces ½ ... / V_i by the inverse of the particle's moment matrix
//! M_i = Σ_j Γ_ij ⊗ (x_j − x_i):
//!
//! ∇f_i = M_i⁻¹ Σ_j (f_j − f_i) Γ_ij,
//!
//! exact for every linear field (Σ_j Γ_ij (x_j − x_i)·g = M_i g), and equal to the plain
//! form where M_i = 2 V_i I (a regular interior neighbourhood).

use crate::neighbours::Neighbours;
use crate::vec3::{V3, sub};

/// A 3×3 matrix, rows.
pub type M3 = [[f64; 3]; 3];

/// A particle whose neighbourhood cannot support a gradient.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("particle {i}: its neighbours span no volume (moment matrix singular)")]
pub struct Singular {
    /// The particle.
    pub i: usize,
}

/// M_i = Σ_j Γ_ij ⊗ (x_j − x_i) per particle, m³.
pub fn moments(x: &[V3], nb: &Neighbours, gamma: &[V3]) -> Vec<M3> {
    (0..nb.len())
        .map(|i| {
            let mut m = [[0.0; 3]; 3];
            for k in nb.offset[i]..nb.offset[i + 1] {
                let d = sub(x[nb.index[k] as usize], x[i]);
                for (a, row) in m.iter_mut().enumerate() {
                    for (b, v) in row.iter_mut().enumerate() {
                        *v += gamma[k][a] * d[b];
                    }
                }
            }
            m
        })
        .collect()
}

/// The inverse of `m`, if its determinant is above `tiny` times the cube of its scale.
pub fn invert(m: &M3, tiny: f64) -> Option<M3> {
    let c = |r: usize, s: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (s1, s2) = ((s + 1) % 3, (s + 2) % 3);
        m[r1][s1] * m[r2][s2] - m[r1][s2] * m[r2][s1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    let scale = m.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    if det.is_nan() || det.abs() <= tiny * scale.powi(3) {
        return None;
    }
    Some(std::array::from_fn(|r| {
        std::array::from_fn(|s| c(s, r) / det)
    }))
}

/// The renormalised gradient of the scalar field `f` at every particle.
pub fn gradient(x: &[V3], nb: &Neighbours, gamma: &[V3], f: &[f64]) -> Result<Vec<V3>, Singular> {
    moments(x, nb, gamma)
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let inv = invert(m, 1e-12).ok_or(Singular { i })?;
            let mut r = [0.0; 3];
            for k in nb.offset[i]..nb.offset[i + 1] {
                let df = f[nb.index[k] as usize] - f[i];
                for (a, v) in r.iter_mut().enumerate() {
                    *v += df * gamma[k][a];
                }
            }
            Ok(std::array::from_fn(|a| {
                inv[a][0] * r[0] + inv[a][1] * r[1] + inv[a][2] * r[2]
            }))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tophat::{Method, geometry};
    use crate::vec3::{dot, norm};

    #[test]
    fn a_linear_field_has_its_gradient_everywhere_even_at_the_boundary() {
        // A jittered 5×5×5 block (every particle, edges and corners included).
        let mut lcg = crate::Lcg(11);
        let mut r = || lcg.uniform() - 0.5;
        let mut x = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                for k in 0..5 {
                    x.push([
                        i as f64 + 0.2 * r(),
                        j as f64 + 0.2 * r(),
                        k as f64 + 0.2 * r(),
                    ]);
                }
            }
        }
        let h = vec![1.3; x.len()];
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        let want = [0.7, -2.0, 1.5];
        let f: Vec<f64> = x.iter().map(|p| 3.0 + dot(want, *p)).collect();
        let grad = gradient(&x, &nb, &g.gamma, &f).unwrap();
        for (i, v) in grad.iter().enumerate() {
            assert!(norm(sub(*v, want)) < 1e-12 * norm(want), "{i}: {v:?}");
        }
        // In the interior the moment matrix is close to 2 V_i I (the plain FVPM form).
        let m = moments(&x, &nb, &g.gamma);
        let centre = 2 * 25 + 2 * 5 + 2;
        for (a, row) in m[centre].iter().enumerate() {
            let diag = row[a] / (2.0 * g.volume[centre]);
            assert!((diag - 1.0).abs() < 0.15, "{a}: {diag}");
        }
    }

    #[test]
    fn an_isolated_particle_has_no_gradient() {
        let x = [[0.0; 3], [10.0, 0.0, 0.0]];
        let h = [1.0, 1.0];
        let nb = Neighbours::find(&x, &h);
        let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
        assert_eq!(
            gradient(&x, &nb, &g.gamma, &[1.0, 2.0]),
            Err(Singular { i: 0 })
        );
    }
}
