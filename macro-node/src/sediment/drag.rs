//! Haider & Levenspiel (1989) drag for non-spherical grains of sphericity φ
//! (physics.md §6.1):
//!
//! C_D = (24/Re)(1 + A Re^B) + C Re / (Re + D), Re = ρ_f |u_f − u_p| d_v / µ,
//!
//! A = exp(2.3288 − 6.4581 φ + 2.4486 φ²), B = 0.0964 + 0.5565 φ,
//! C = exp(4.905 − 13.8944 φ + 18.4222 φ² − 10.2599 φ³),
//! D = exp(1.4681 + 12.2584 φ − 20.7322 φ² + 15.8855 φ³),
//!
//! d_v the volume-equivalent diameter. The force is F_D = ½ ρ_f C_D (π d²/4) |u_r| u_r,
//! u_r = u_f − u_p, so du_p/dt = u_r / τ_p with τ_p = 4 ρ_p d / (3 ρ_f C_D |u_r|), which is
//! ρ_p d² / (18 µ) in the Stokes limit C_D = 24/Re.
//!
//! ```
//! use macro_node::sediment::drag::HaiderLevenspiel;
//! // physics.md §6.1 check values, φ = 1: C_D(Re = 1, 10, 100, 1000) = 28.47, 4.411, 1.150, 0.484.
//! let hl = HaiderLevenspiel::new(1.0);
//! for (re, cd) in [(1.0, 28.47), (10.0, 4.411), (100.0, 1.150), (1000.0, 0.484)] {
//!     assert!((hl.drag_coefficient(re) / cd - 1.0).abs() < 2e-3, "{re}: {}", hl.drag_coefficient(re));
//! }
//! ```

/// Coefficients of the Haider–Levenspiel correlation for one sphericity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HaiderLevenspiel {
    /// Sphericity φ, dimensionless (0 < φ ≤ 1).
    pub sphericity: f64,
    /// A, dimensionless.
    pub a: f64,
    /// B, dimensionless.
    pub b: f64,
    /// C, dimensionless.
    pub c: f64,
    /// D, dimensionless.
    pub d: f64,
}

/// Below this Reynolds number the drag is taken as its Stokes-like limit 24 (1 + A Re^B)/Re
/// times Re, i.e. the force stays finite and linear as the slip vanishes.
const RE_MIN: f64 = 1e-12;

impl HaiderLevenspiel {
    /// The coefficients at sphericity `phi` (0 < φ ≤ 1; validated by the caller's card).
    pub fn new(phi: f64) -> Self {
        Self {
            sphericity: phi,
            a: (2.3288 - 6.4581 * phi + 2.4486 * phi * phi).exp(),
            b: 0.0964 + 0.5565 * phi,
            c: (4.905 - 13.8944 * phi + 18.4222 * phi.powi(2) - 10.2599 * phi.powi(3)).exp(),
            d: (1.4681 + 12.2584 * phi - 20.7322 * phi.powi(2) + 15.8855 * phi.powi(3)).exp(),
        }
    }

    /// Drag coefficient at particle Reynolds number `re`, dimensionless.
    #[inline]
    pub fn drag_coefficient(&self, re: f64) -> f64 {
        let re = re.max(RE_MIN);
        24.0 / re * (1.0 + self.a * re.powf(self.b)) + self.c * re / (re + self.d)
    }

    /// C_D · Re (finite as Re → 0: 24 in the Stokes limit), dimensionless.
    #[inline]
    pub fn cd_re(&self, re: f64) -> f64 {
        let re = re.max(0.0);
        24.0 * (1.0 + self.a * re.powf(self.b)) + self.c * re * re / (re + self.d)
    }

    /// Drag relaxation time τ_p (s) of a grain of density `rho_p` (kg/m³) and diameter
    /// `d` (m) at slip speed `slip` (m/s) in a fluid of density `rho_f` (kg/m³) and
    /// dynamic viscosity `mu` (Pa·s): τ_p = 4 ρ_p d² / (3 µ C_D Re).
    #[inline]
    pub fn relaxation_time(&self, rho_p: f64, d: f64, slip: f64, rho_f: f64, mu: f64) -> f64 {
        let re = rho_f * slip * d / mu;
        4.0 * rho_p * d * d / (3.0 * mu * self.cd_re(re))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coefficients_and_check_values_match_the_reference_table() {
        // physics.md §6.1: φ, A, B, C, D, C_D(Re = 1, 10, 100, 1000).
        let table = [
            (
                1.0,
                0.1862,
                0.6529,
                0.4373,
                7185.0,
                [28.47, 4.411, 1.150, 0.484],
            ),
            (
                0.9,
                0.2231,
                0.5973,
                0.8543,
                1463.0,
                [29.36, 4.524, 1.133, 0.702],
            ),
            (
                0.8,
                0.2807,
                0.5416,
                1.3863,
                463.9,
                [30.74, 4.774, 1.302, 1.255],
            ),
            (
                0.7,
                0.3708,
                0.4859,
                1.9871,
                208.3,
                [32.91, 5.216, 1.719, 1.924],
            ),
        ];
        for (phi, a, b, c, d, cds) in table {
            let hl = HaiderLevenspiel::new(phi);
            assert!((hl.a / a - 1.0).abs() < 2e-3, "φ {phi}: A {}", hl.a);
            assert!((hl.b - b).abs() < 1e-4, "φ {phi}: B {}", hl.b);
            assert!((hl.c / c - 1.0).abs() < 2e-3, "φ {phi}: C {}", hl.c);
            assert!((hl.d / d - 1.0).abs() < 2e-3, "φ {phi}: D {}", hl.d);
            for (re, cd) in [1.0, 10.0, 100.0, 1000.0].into_iter().zip(cds) {
                let got = hl.drag_coefficient(re);
                assert!(
                    (got / cd - 1.0).abs() < 3e-3,
                    "φ {phi} Re {re}: {got} vs {cd}"
                );
            }
        }
    }

    #[test]
    fn stokes_limit() {
        let hl = HaiderLevenspiel::new(1.0);
        assert!((hl.cd_re(0.0) - 24.0).abs() < 1e-12);
        // τ_p → ρ_p d² / (18 µ).
        let (rho_p, d, mu) = (2650.0, 1e-5, 1e-3);
        let tau = hl.relaxation_time(rho_p, d, 1e-9, 998.2, mu);
        assert!(
            (tau / (rho_p * d * d / (18.0 * mu)) - 1.0).abs() < 1e-5,
            "{tau}"
        );
    }
}
