//! The standard k–ε model with the standard wall function (paper §II.A.1, eqs. 5–6;
//! physics.md §7.2–7.3) on the 3-D fluid's particles: the axisymmetric model
//! ([`crate::axisym::turbulence`], its constants [`KEpsilon`], its wall law and its update
//! shared) with the 3-D strain and no hoop terms.
//!
//! Each fluid particle carries k and ε, moving with it. After every step, at the step's
//! end state (images included, their k and ε their sources'):
//!
//! * production P = μ_t Φ, Φ = 2 Σ_a (∂u_a/∂x_a)² + Σ_{a<b} (∂u_a/∂x_b + ∂u_b/∂x_a)²
//!   − ⅔ (∇·u)², μ_t = ρ C_μ k²/ε;
//! * diffusion between fluid particles (and their images), two-point:
//!   Σ_j (μ + μ̄_t/σ) |Γ_ij| (φ_j − φ_i)/d_ij over m_i (none to walls: ∂k/∂n = 0);
//! * the sinks implicit ([`KEpsilon`]'s update), so k and ε stay positive.
//!
//! Next to a wall (a fluid particle with a wall particle among its neighbours), y_P is
//! the distance to the wall's surface (the nearest wall particle's less half the wall
//! spacing, as the mirror wall's), U_P the speed along the wall (normal the walls' plane's,
//! [`super::solver::Cloud::wall_plane`], or Σ Γ_ij over the wall neighbours): above y⁺_lam = 11.53 the log law gives τ_w, the production
//! τ_w u_τ/(κ y_P) and ε = C_μ^¾ k^{3/2}/(κ y_P); the wall's two-point traction takes
//! μ + μ_w = τ_w y_P/U_P, the particle's faces to the water μ + ρ C_μ k²/ε. A wall
//! particle's μ_t is the mean μ_w of its fluid neighbours next to it (a wall of particles
//! carries the wall stress through its stress faces). The isotropic −⅔ρk stays in the
//! pressure.

use fvpm::Neighbours;
use fvpm::vec3::{dot, norm, sub};
use rayon::prelude::*;

pub use crate::axisym::turbulence::KEpsilon;

use super::solver::{Cloud, Fields, Images, Kind, Physics, Side, StepError, wall_distance};

/// The wall function at a fluid particle next to a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WallLaw {
    /// The wall's eddy viscosity μ_w, Pa s: its two-point traction (μ + μ_w) U_P/y_P is
    /// the wall function's τ_w.
    pub mu_w: f64,
    /// The production there, W/m³.
    pub production: f64,
    /// ε there, m²/s³.
    pub epsilon: f64,
}

/// What k–ε gives the fluxes at one state, particles then images.
#[derive(Debug, Clone)]
pub(crate) struct Eddies {
    /// μ_t of every particle and image, Pa s.
    pub mu_t: Vec<f64>,
    /// The wall function at every fluid particle and image next to a wall.
    pub wall: Vec<Option<WallLaw>>,
}

impl Eddies {
    /// μ + μ_w of a fluid particle next to a wall for the wall's two-point traction
    /// (μ + μ_t if it has no wall function), Pa s.
    pub fn at_wall(&self, i: usize, mu: f64) -> f64 {
        mu + self.wall[i].map_or(self.mu_t[i], |w| w.mu_w)
    }
}

/// The eddy viscosities at a state: `n` particles then `images`, with their kinds,
/// neighbours `nb`, geometry `g`, fields `f` and wall sides `sides` (all images
/// included), and the particles' own `k` and `epsilon`; `spacing` the wall particles'
/// (m).
#[allow(clippy::too_many_arguments)]
pub(crate) fn eddies(
    model: &KEpsilon,
    images: &Images,
    kind: &[Kind],
    nb: &Neighbours,
    f: &Fields,
    (k, epsilon): (&[f64], &[f64]),
    sides: &[Option<Side>],
    spacing: f64,
    physics: &Physics,
) -> Eddies {
    let n = k.len();
    let wall: Vec<Option<WallLaw>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (normal, nearest, _) = sides[i]?;
            (kind[i] == Kind::Fluid).then(|| {
                let u = f.u[i];
                let along = dot(u, normal);
                let up = norm(std::array::from_fn(|d| u[d] - along * normal[d]));
                let y = wall_distance(nearest, spacing);
                let (_, mu_w, production, epsilon) =
                    model.wall_law(k[i], f.rho[i], up, y, physics.viscosity);
                WallLaw {
                    mu_w,
                    production,
                    epsilon,
                }
            })
        })
        .collect();
    let wall = images.extend(&wall, |w, _| w);
    let mu_t: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| match kind[i] {
            Kind::Inlet | Kind::Fluid => model.bulk(f.rho[i], k[i], epsilon[i]),
            Kind::Wall => {
                let (mut sum, mut count) = (0.0, 0u32);
                for &j in nb.row(i) {
                    if let Some(w) = wall[j as usize] {
                        sum += w.mu_w;
                        count += 1;
                    }
                }
                if count > 0 { sum / count as f64 } else { 0.0 }
            }
        })
        .collect();
    Eddies {
        mu_t: images.extend(&mu_t, |v, _| v),
        wall,
    }
}

/// The strain function Φ of the velocity gradient `g` (g[a][b] = ∂u_a/∂x_b), 1/s²:
/// P = μ_t Φ.
#[allow(clippy::needless_range_loop)]
pub(crate) fn strain(g: &[[f64; 3]; 3]) -> f64 {
    let div = g[0][0] + g[1][1] + g[2][2];
    let mut phi = 0.0;
    for a in 0..3 {
        phi += 2.0 * g[a][a] * g[a][a];
        for b in a + 1..3 {
            phi += (g[a][b] + g[b][a]).powi(2);
        }
    }
    phi - 2.0 / 3.0 * div * div
}

/// Advances k and ε of the cloud's fluid particles by `dt` (s) at its current state
/// (module docs); inlet particles keep theirs.
pub(crate) fn advance(
    model: &KEpsilon,
    c: &mut Cloud,
    dt: f64,
    physics: &Physics,
) -> Result<(), StepError> {
    let n = c.x.len();
    let s = c.state(physics)?;
    let (nb, g) = (&c.neighbours, &c.geometry);
    let e = eddies(
        model,
        &c.images,
        &s.kind,
        nb,
        &s.f,
        (&c.k, &c.epsilon),
        &s.sides,
        c.wall_spacing,
        physics,
    );
    let kx = c.images.extend(&c.k, |v, _| v);
    let ex = c.images.extend(&c.epsilon, |v, _| v);
    let next: Vec<(f64, f64)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let (k, eps) = (kx[i], ex[i]);
            if s.kind[i] != Kind::Fluid {
                return (k, eps);
            }
            let rho = s.f.rho[i];
            let (production, eps_wall) = match e.wall[i] {
                Some(w) => (w.production, Some(w.epsilon)),
                None => {
                    let grad = super::solver::velocity_gradient(i, nb, g, &s.f.u);
                    (e.mu_t[i] * strain(&grad).max(0.0), None)
                }
            };
            let (mut dk, mut de) = (0.0, 0.0);
            let gam = &g.gamma[nb.offset[i]..nb.offset[i + 1]];
            for (&j, gij) in nb.row(i).iter().zip(gam) {
                let j = j as usize;
                if s.kind[j] == Kind::Wall {
                    continue;
                }
                let d = norm(sub(s.x[j], s.x[i]));
                if d <= 0.0 {
                    continue;
                }
                let w = norm(*gij) / d;
                let mt = 0.5 * (e.mu_t[i] + e.mu_t[j]);
                dk += (physics.viscosity + mt / model.sigma_k) * w * (kx[j] - k);
                de += (physics.viscosity + mt / model.sigma_e) * w * (ex[j] - eps);
            }
            let m = c.mass[i];
            model.update(k, eps, production, rho, (dk / m, de / m), eps_wall, dt)
        })
        .collect();
    for (i, (k, eps)) in next.into_iter().enumerate() {
        if !(k.is_finite() && eps.is_finite()) {
            return Err(StepError::Broken {
                i,
                x: c.x[i],
                what: "k or ε not finite",
            });
        }
        c.k[i] = k;
        c.epsilon[i] = eps;
    }
    Ok(())
}

/// The eddy viscosity of the cloud's particles and images at its current state, Pa s
/// (zeros when laminar).
pub(crate) fn viscosity_now(c: &Cloud, physics: &Physics) -> Result<Vec<f64>, StepError> {
    let Some(model) = &c.turbulence else {
        return Ok(vec![0.0; c.x.len() + c.images.len()]);
    };
    let s = c.state(physics)?;
    Ok(eddies(
        model,
        &c.images,
        &s.kind,
        &c.neighbours,
        &s.f,
        (&c.k, &c.epsilon),
        &s.sides,
        c.wall_spacing,
        physics,
    )
    .mu_t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_strain_function_reads_shear_stretching_and_rotation() {
        // Simple shear u_x = S z: Φ = S². Uniaxial stretching u = (−a/2 x, −a/2 y, a z)
        // (divergence-free): Φ = 2(a²/4 + a²/4 + a²) = 3a². A rigid rotation: 0. A
        // uniform expansion ∇u = c I: 6c² − ⅔ 9c² = 0.
        let (s, a, c) = (3.0, 2.0, 5.0);
        let shear = [[0.0, 0.0, s], [0.0; 3], [0.0; 3]];
        assert!((strain(&shear) - s * s).abs() < 1e-12);
        let stretch = [[-a / 2.0, 0.0, 0.0], [0.0, -a / 2.0, 0.0], [0.0, 0.0, a]];
        assert!((strain(&stretch) - 3.0 * a * a).abs() < 1e-12);
        let rotation = [[0.0, -s, 0.0], [s, 0.0, 0.0], [0.0; 3]];
        assert!(strain(&rotation).abs() < 1e-12);
        let expansion = [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]];
        assert!(strain(&expansion).abs() < 1e-9);
    }
}
