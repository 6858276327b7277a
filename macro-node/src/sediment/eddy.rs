//! Turbulent dispersion: the Gosman–Ioannides eddy interaction model (physics.md §6.4).
//!
//! A grain meets one eddy at a time. A new eddy draws a fluctuation u′ = Γ sqrt(2k/3)
//! per component, Γ ~ N(0, 1) (the CFX form), from the grain's own random stream; the
//! eddy's length is l_e = C_µ^{3/4} k^{3/2}/ε (C_µ^{3/4} = 0.16432), its lifetime
//! τ_e = l_e / sqrt(2k/3). The grain leaves the eddy after the interaction time
//! min(τ_e, τ_R), with the crossing time τ_R = −τ_p ln[1 − l_e/(τ_p |u_f − u_p|)] when
//! l_e < τ_p |u_f − u_p| (otherwise it cannot cross the eddy and stays τ_e). The fluid
//! velocity the grain sees is the mean plus u′.
//!
//! For tracers (τ_p ≪ τ_e) the fluctuation is a random velocity held for τ_e, so the
//! long-time dispersion per component is ⟨x²⟩ = (2k/3) τ_e t: Taylor's 2 u′² T_L t with
//! Lagrangian integral time T_L = τ_e/2 (tested).

use crate::rng::Rng;

/// C_µ^{3/4} for C_µ = 0.09.
pub const C_MU_34: f64 = 0.16432;

/// One grain's eddy state.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct EddyState {
    /// Current fluctuation, m/s.
    pub fluctuation: [f64; 3],
    /// Time left in the current eddy, s.
    pub remaining: f64,
}

impl EddyState {
    /// The fluctuation to add to the mean flow over the next `dt` (s), drawing a new eddy
    /// when the current one is over. `k` (m²/s²) and `eps` (m²/s³) are the local
    /// turbulence, `tau_p` the grain's relaxation time (s), `slip` |u_f − u_p| (m/s).
    pub fn fluctuation(
        &mut self,
        k: f64,
        eps: f64,
        tau_p: f64,
        slip: f64,
        dt: f64,
        rng: &mut Rng,
    ) -> [f64; 3] {
        if k <= 0.0 || eps <= 0.0 {
            *self = EddyState::default();
            return [0.0; 3];
        }
        if self.remaining <= 0.0 {
            let s = (2.0 * k / 3.0).sqrt();
            self.fluctuation = [s * rng.normal(), s * rng.normal(), s * rng.normal()];
            let le = C_MU_34 * k.powf(1.5) / eps;
            let tau_e = le / s;
            let cross = tau_p * slip;
            let tau_r = if le < cross {
                -tau_p * (1.0 - le / cross).ln()
            } else {
                f64::INFINITY
            };
            self.remaining += tau_e.min(tau_r);
        }
        self.remaining -= dt;
        self.fluctuation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracer_dispersion_matches_taylor_with_the_eddy_lifetime() {
        // Homogeneous turbulence k = 0.01 m²/s², ε = 0.01 m²/s³: u′ = 0.0816 m/s,
        // l_e = 1.64 mm, τ_e = 20.1 ms. Tracers moving with the seen fluid velocity for
        // 100 τ_e: ⟨x²⟩ / ((2k/3) τ_e t) = 1 within 6 % (2000 grains × 3 components).
        let (k, eps) = (0.01, 0.01);
        let s = (2.0 * k / 3.0f64).sqrt();
        let tau_e = C_MU_34 * k.powf(1.5) / eps / s;
        let dt = tau_e / 20.0;
        let steps = 2000;
        let t = dt * steps as f64;
        let (mut sum, mut n) = (0.0, 0usize);
        for g in 0..2000u64 {
            let mut rng = Rng::stream(42, g);
            let mut st = EddyState::default();
            let mut x = [0.0f64; 3];
            for _ in 0..steps {
                let u = st.fluctuation(k, eps, 1e-9, 0.0, dt, &mut rng);
                for i in 0..3 {
                    x[i] += u[i] * dt;
                }
            }
            sum += x.iter().map(|v| v * v).sum::<f64>();
            n += 3;
        }
        let ratio = sum / n as f64 / (s * s * tau_e * t);
        assert!((ratio - 1.0).abs() < 0.06, "{ratio}");
    }

    #[test]
    fn a_heavy_fast_grain_crosses_eddies_sooner() {
        let mut rng = Rng::new(1);
        let mut st = EddyState::default();
        let (k, eps) = (0.01, 0.01);
        let s = (2.0 * k / 3.0f64).sqrt();
        let tau_e = C_MU_34 * k.powf(1.5) / eps / s;
        st.fluctuation(k, eps, 1.0, 1.0, 0.0, &mut rng);
        // l_e = 1.64 mm crossed at 1 m/s with τ_p = 1 s: τ_R ≈ 1.64 ms < τ_e.
        assert!(st.remaining < 0.1 * tau_e, "{}", st.remaining);
        let mut calm = EddyState::default();
        assert_eq!(
            calm.fluctuation(0.0, 0.0, 1.0, 1.0, 1e-3, &mut rng),
            [0.0; 3]
        );
    }
}
