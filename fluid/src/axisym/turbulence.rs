//! The standard k–ε model with the standard wall function (paper §II.A.1, eqs. 5–6;
//! physics.md §7.2–7.3), on the particles of the axisymmetric fluid.
//!
//! Each fluid particle carries k and ε, moving with it (the particles move with the
//! water, so their advection is the particles' own motion; what the velocity correction
//! moves across faces is left out, 5 % of C0 at most). After every fluid step, with the
//! step's end state:
//!
//! * production P = μ_t Φ, Φ = 2(∂u_r/∂r² + ∂u_z/∂z² + (u_r/r)²) + (∂u_r/∂z + ∂u_z/∂r)²
//!   − ⅔ (∇·u)², μ_t = ρ C_μ k²/ε;
//! * diffusion between fluid particles, two-point: Σ_j (μ + μ̄_t/σ) |Γ_ij| (φ_j − φ_i)/d_ij
//!   over m_i (no flux to walls: ∂k/∂n = 0 there, nor to the cloud's edge);
//! * k ← (k + Δt(P/ρ + D_k))/(1 + Δt ε/k), ε ← (ε + Δt(C₁ε P/(ρk) + D_ε))/(1 + Δt C₂ε/k):
//!   the sinks implicit, so k and ε stay positive whatever the step.
//!
//! Next to a wall (a fluid particle with a wall particle among its neighbours: with
//! kernels 1.2 spacings wide, the first two rows of a lattice): the distance to the wall
//! surface y_P is the distance to the nearest wall particle less half the wall spacing;
//! u_τ = C_μ^¼ k^½, y* = u_τ y_P/ν; above y⁺_lam = 11.53 the wall stress is
//! τ_w = ρ u_τ κ U_P/ln(E y*) (U_P the particle's speed along the wall), the production
//! P = τ_w u_τ/(κ y_P) and ε = C_μ^¾ k^{3/2}/(κ y_P) (the log layer's equilibrium, so the
//! second row may take them as the first does); below it the sublayer is laminar (no
//! production). The wall's two-point traction on the particle, (μ + μ_w) U_P/y_P over its
//! wall faces' share, carries τ_w: μ + μ_w = τ_w y_P/U_P ([`KEpsilon::viscosities`]);
//! the particle's faces to the water take its own ρ C_μ k²/ε (with the wall's ε, ρ κ u_τ
//! y_P: the log layer's eddy viscosity — the wall's μ_w is ln(E y*) ≈ 6–8 times smaller,
//! and carried the water's shear until the periodic pipe showed it). Wall particles take
//! the mean μ_w of their fluid neighbours next to the wall, so that a fluid–wall face of
//! particle walls carries the wall stress. (Until then a particle was next to a wall only
//! within 0.4 (h_i + h_j) = 0.96 spacings of a wall particle, as the wall stop — so a
//! lattice's first row, one spacing from the wall, never had the wall function.)
//!
//! The isotropic part −⅔ρk of the Reynolds stress is left in the pressure (a modified
//! pressure, as usual for incompressible k–ε).

use rayon::prelude::*;

use super::geometry::{Geometry, P2};
use super::solver::{Cloud, Fields, Kind, Physics, StepError, velocity_gradient, wall_side};

/// The model's constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KEpsilon {
    /// C_μ.
    pub c_mu: f64,
    /// C₁ε.
    pub c1: f64,
    /// C₂ε.
    pub c2: f64,
    /// σ_k.
    pub sigma_k: f64,
    /// σ_ε.
    pub sigma_e: f64,
    /// von Kármán's κ.
    pub kappa: f64,
    /// The log law's E.
    pub e: f64,
}

impl Default for KEpsilon {
    /// The standard constants (physics.md §7.2–7.3): C_μ 0.09, C₁ε 1.44, C₂ε 1.92, σ_k 1.0,
    /// σ_ε 1.3, κ 0.41, E 9.8.
    fn default() -> Self {
        Self {
            c_mu: 0.09,
            c1: 1.44,
            c2: 1.92,
            sigma_k: 1.0,
            sigma_e: 1.3,
            kappa: 0.41,
            e: 9.8,
        }
    }
}

/// The smallest k and ε kept, m²/s² and m²/s³ (quiescent water).
const K_MIN: f64 = 1e-12;
const E_MIN: f64 = 1e-12;

/// y⁺ where the log law meets the linear sublayer for κ = 0.41, E = 9.8 (physics.md §7.3).
const Y_PLUS_LAM: f64 = 11.53;

/// What a fluid particle next to a wall sees: y_P (m) and the wall's unit normal (into
/// the wall, as Σ Γ_ij over its wall neighbours points).
fn near_wall(i: usize, c: &Cloud, x: &[P2], g: &Geometry) -> Option<(f64, P2)> {
    let (normal, nearest, _) = wall_side(i, c, x, g)?;
    nearest.is_finite().then(|| {
        let y = (nearest - 0.5 * c.wall_spacing).max(0.05 * c.wall_spacing.max(1e-12));
        (y, normal)
    })
}

/// The wall function at a near-wall particle: (τ_w in Pa, the eddy viscosity that carries
/// it in Pa s, the production in W/m³, ε in m²/s³).
fn wall_law(
    m: &KEpsilon,
    k: f64,
    rho: f64,
    u: P2,
    y: f64,
    n: P2,
    physics: &Physics,
) -> (f64, f64, f64, f64) {
    let along = u[0] * n[0] + u[1] * n[1];
    let tangential = [u[0] - along * n[0], u[1] - along * n[1]];
    m.wall_law(
        k,
        rho,
        tangential[0].hypot(tangential[1]),
        y,
        physics.viscosity,
    )
}

impl KEpsilon {
    /// The wall's eddy viscosity μ_w of every fluid particle next to a wall, Pa s (none
    /// for the others): what makes the wall's two-point traction (μ + μ_w) U_P/y_P the
    /// wall function's τ_w.
    fn wall_viscosity(
        &self,
        c: &Cloud,
        x: &[P2],
        g: &Geometry,
        f: &Fields,
        physics: &Physics,
    ) -> Vec<Option<f64>> {
        (0..x.len())
            .into_par_iter()
            .map(|i| {
                (c.kind[i] == Kind::Fluid)
                    .then(|| near_wall(i, c, x, g))
                    .flatten()
                    .map(|(y, nrm)| wall_law(self, c.k[i], f.rho[i], f.u[i], y, nrm, physics).1)
            })
            .collect()
    }

    /// The eddy viscosity μ_t of every particle at positions `x` (geometry `g`, fields
    /// `f`), Pa s: ρ C_μ k²/ε in the water, for a wall particle the mean wall viscosity of
    /// its fluid neighbours next to it, 0 elsewhere ([`KEpsilon::viscosities`]).
    pub fn viscosity(
        &self,
        c: &Cloud,
        x: &[P2],
        g: &Geometry,
        f: &Fields,
        physics: &Physics,
    ) -> Vec<f64> {
        self.viscosities(c, x, g, f, physics).0
    }

    /// The eddy viscosity μ_t of every particle ([`KEpsilon::viscosity`]) and the wall's
    /// eddy viscosity μ_w of every fluid particle next to a wall (none for the others; none
    /// at all without wall particles), Pa s: what makes the wall's two-point traction
    /// (μ + μ_w) U_P/y_P the wall function's τ_w. One pass over the walls for both.
    pub fn viscosities(
        &self,
        c: &Cloud,
        x: &[P2],
        g: &Geometry,
        f: &Fields,
        physics: &Physics,
    ) -> (Vec<f64>, Vec<Option<f64>>) {
        let n = x.len();
        let mut mu: Vec<f64> = (0..n)
            .into_par_iter()
            .map(|i| match c.kind[i] {
                Kind::Wall => 0.0,
                Kind::Inlet | Kind::Fluid => self.bulk(f.rho[i], c.k[i], c.epsilon[i]),
            })
            .collect();
        if !c.kind.contains(&Kind::Wall) {
            return (mu, vec![None; n]);
        }
        let at_wall = self.wall_viscosity(c, x, g, f, physics);
        let wall: Vec<(usize, f64)> = (0..n)
            .into_par_iter()
            .filter(|&i| c.kind[i] == Kind::Wall)
            .map(|i| {
                let (mut sum, mut count) = (0.0, 0u32);
                for &j in g.neighbours.row(i) {
                    if let Some(m) = at_wall[j as usize] {
                        sum += m;
                        count += 1;
                    }
                }
                (i, if count > 0 { sum / count as f64 } else { 0.0 })
            })
            .collect();
        for (i, m) in wall {
            mu[i] = m;
        }
        (mu, at_wall)
    }

    /// The standard wall function (module docs) at a fluid particle with k (m²/s²),
    /// density `rho` (kg/m³), speed along the wall `up` (m/s), `y` (m) from the wall's
    /// surface, in a fluid of dynamic viscosity `mu` (Pa s): (τ_w in Pa, the wall's eddy
    /// viscosity μ_w that carries it in a two-point traction (μ + μ_w) U_P/y_P in Pa s,
    /// the production in W/m³, ε in m²/s³). Below y⁺_lam = 11.53 the sublayer is laminar:
    /// τ_w = μ U_P/y, no production. The axisymmetric and the 3-D solvers' one law.
    pub(crate) fn wall_law(
        &self,
        k: f64,
        rho: f64,
        up: f64,
        y: f64,
        mu: f64,
    ) -> (f64, f64, f64, f64) {
        let nu = mu / rho;
        let u_tau = self.c_mu.powf(0.25) * k.max(0.0).sqrt();
        let y_star = u_tau * y / nu.max(1e-300);
        let eps = (self.c_mu.powf(0.75) * k.max(0.0).powf(1.5) / (self.kappa * y)).max(E_MIN);
        if y_star > Y_PLUS_LAM {
            let tau = rho * u_tau * self.kappa * up / (self.e * y_star).ln();
            let mu_w = if up > 0.0 {
                (tau * y / up - mu).max(0.0)
            } else {
                0.0
            };
            (tau, mu_w, tau * u_tau / (self.kappa * y), eps)
        } else {
            (mu * up / y, 0.0, 0.0, eps)
        }
    }

    /// k and ε a step of `dt` (s) takes a particle from (k, ε) with the production
    /// `production` (W/m³), density `rho` (kg/m³) and diffusion rates `dk`, `de` (m²/s³,
    /// m²/s⁴), the sinks implicit; ε is `eps_wall` next to a wall (module docs). The
    /// axisymmetric and the 3-D solvers' one update.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update(
        &self,
        k: f64,
        e: f64,
        production: f64,
        rho: f64,
        (dk, de): (f64, f64),
        eps_wall: Option<f64>,
        dt: f64,
    ) -> (f64, f64) {
        let k_safe = k.max(K_MIN);
        let k_new = ((k + dt * (production / rho + dk)) / (1.0 + dt * e / k_safe)).max(K_MIN);
        let e_new = match eps_wall {
            Some(eps) => eps,
            None => ((e + dt * (self.c1 * e * production / (rho * k_safe) + de))
                / (1.0 + dt * self.c2 * e / k_safe))
                .max(E_MIN),
        };
        (k_new, e_new)
    }

    pub(crate) fn bulk(&self, rho: f64, k: f64, eps: f64) -> f64 {
        if eps > 0.0 {
            rho * self.c_mu * k * k / eps
        } else {
            0.0
        }
    }

    /// Advances k and ε of the fluid particles by `dt` (s) from the cloud's current state
    /// (module docs); inlet particles keep theirs.
    pub fn advance(&self, c: &mut Cloud, dt: f64, physics: &Physics) -> Result<(), StepError> {
        let f = c.fields(physics)?;
        let (x, g) = (&c.x, &c.geometry);
        let mu_t = self.viscosity(c, x, g, &f, physics);
        let cloud: &Cloud = c;
        let next: Vec<(f64, f64)> = (0..x.len())
            .into_par_iter()
            .map(|i| {
                let (k, e) = (cloud.k[i], cloud.epsilon[i]);
                if cloud.kind[i] != Kind::Fluid {
                    return (k, e);
                }
                let rho = f.rho[i];
                let wall = near_wall(i, cloud, x, g);
                let (production, eps_wall) = match wall {
                    Some((y, n)) => {
                        let (_, _, p, eps) = wall_law(self, k, rho, f.u[i], y, n, physics);
                        (p, Some(eps))
                    }
                    None => {
                        let (grad, hoop) = velocity_gradient(i, x, &cloud.h, g, &f.u);
                        let div = grad[0][0] + grad[1][1] + hoop;
                        let shear = grad[0][1] + grad[1][0];
                        let phi = 2.0 * (grad[0][0].powi(2) + grad[1][1].powi(2) + hoop * hoop)
                            + shear * shear
                            - 2.0 / 3.0 * div * div;
                        (mu_t[i] * phi.max(0.0), None)
                    }
                };
                // Diffusion among the water's particles.
                let (mut dk, mut de) = (0.0, 0.0);
                let gam = &g.gamma[g.neighbours.offset[i]..g.neighbours.offset[i + 1]];
                for (&j, gij) in g.neighbours.row(i).iter().zip(gam) {
                    let j = j as usize;
                    if cloud.kind[j] == Kind::Wall {
                        continue;
                    }
                    let o = g.offset(x, i, j);
                    let d = o[0].hypot(o[1]);
                    if d <= 0.0 {
                        continue;
                    }
                    let w = gij[0].hypot(gij[1]) / d;
                    let mt = 0.5 * (mu_t[i] + mu_t[j]);
                    dk += (physics.viscosity + mt / self.sigma_k) * w * (cloud.k[j] - k);
                    de += (physics.viscosity + mt / self.sigma_e) * w * (cloud.epsilon[j] - e);
                }
                let m = cloud.mass[i];
                let (k_new, e_new) =
                    self.update(k, e, production, rho, (dk / m, de / m), eps_wall, dt);
                (k_new, e_new)
            })
            .collect();
        for (i, (k, e)) in next.into_iter().enumerate() {
            if !(k.is_finite() && e.is_finite()) {
                return Err(StepError::Broken {
                    i,
                    x: c.x[i],
                    what: "k or ε not finite",
                });
            }
            c.k[i] = k;
            c.epsilon[i] = e;
        }
        Ok(())
    }

    /// k and ε of fully developed pipe flow of mean speed `speed` (m/s) in a pipe of
    /// diameter `diameter` (m) of a fluid of kinematic viscosity `nu` (m²/s), physics.md
    /// §7.5 (code_saturne's hydraulic-diameter estimate): λ = 1/(1.8 log₁₀ Re − 1.64)²,
    /// u*² = λU²/8, k = u*²/√C_μ, ε = u*³/(κ D/10).
    pub fn pipe_inlet(&self, speed: f64, diameter: f64, nu: f64) -> [f64; 2] {
        let re = speed * diameter / nu;
        let lambda = 1.0 / (1.8 * re.log10() - 1.64).powi(2);
        let u2 = lambda * speed * speed / 8.0;
        [
            u2 / self.c_mu.sqrt(),
            u2.powf(1.5) / (self.kappa * diameter / 10.0),
        ]
    }
}
