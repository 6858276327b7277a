//! Erosion rate from the Oka et al. (2005) correlation (Wear 259, 95-101 and 102-109),
//! constants for SiO2 particles as tabulated in physics.md §5.3.
//!
//! Volume eroded per unit erodent mass, mm³/kg:
//!
//! E(α) = g(α) · E90,
//! g(α) = (sin α)^{n1} · (1 + Hv (1 − sin α))^{n2},
//! E90 = K · Hv^{k1} · (v / v′)^{k2} · (D / D′)^{k3},
//!
//! with Hv the target's Vickers hardness in GPa, n1 = 0.71 Hv^{0.14},
//! n2 = 2.4 Hv^{−0.94}, k2 = 2.3 Hv^{0.038}, K = 65, k1 = −0.12, k3 = 0.19,
//! v′ = 104 m/s, D′ = 326 µm. The particle-property factors that physics.md writes as
//! (a Hv)^{k1 b} are taken as a = b = 1 (the SiO2 constants are fitted for them).
//! The mass erosion rate (kg of target per kg of erodent) is E · 1e-9 · ρ_target.
//!
//! For copper (Hv = 0.5 GPa) this peaks near 21.6° with E90/E_max = 0.54, and gives
//! about 4 mg/kg at 10 m/s and 90° for 100 µm sand, the order of the 2.95 mg/kg measured
//! by Sugiyama et al. (2008) on the paper's jet.
//!
//! ```
//! let cu = protocol::MaterialCard::builtin("copper-c1020").unwrap();
//! // Pinned: v = v′, D = D′, α = 90°: E90 = 65 · 0.5^-0.12 mm³/kg = 70.64 mm³/kg → ×8960e-9.
//! let e = closure::oka::erosion_rate(&cu, 104.0, 90.0, 326e-6);
//! assert!((e - 6.3295e-4).abs() < 1e-7, "{e}");
//! ```

use protocol::MaterialCard;

/// Oka constants for SiO2 particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OkaConstants {
    /// K, mm³/kg.
    pub k: f64,
    /// Hardness exponent k1.
    pub k1: f64,
    /// Diameter exponent k3.
    pub k3: f64,
    /// Reference speed v′, m/s.
    pub v_ref: f64,
    /// Reference diameter D′, m.
    pub d_ref: f64,
}

/// SiO2 constants (Oka & Yoshida 2005).
pub const SIO2: OkaConstants = OkaConstants {
    k: 65.0,
    k1: -0.12,
    k3: 0.19,
    v_ref: 104.0,
    d_ref: 326e-6,
};

/// Angle function g(α) for hardness `hv_gpa` (GPa), α in degrees from the surface.
pub fn angle_function(hv_gpa: f64, angle_deg: f64) -> f64 {
    let n1 = 0.71 * hv_gpa.powf(0.14);
    let n2 = 2.4 * hv_gpa.powf(-0.94);
    let s = angle_deg.to_radians().sin();
    s.powf(n1) * (1.0 + hv_gpa * (1.0 - s)).powf(n2)
}

/// Speed exponent k2 = 2.3 Hv^{0.038}.
pub fn speed_exponent(hv_gpa: f64) -> f64 {
    2.3 * hv_gpa.powf(0.038)
}

/// Erosion rate, kg of target per kg of erodent, at speed (m/s), angle (degrees from the
/// surface) and diameter (m).
pub fn erosion_rate(target: &MaterialCard, speed: f64, angle_deg: f64, diameter: f64) -> f64 {
    let hv = target.vickers_hardness / 1e9;
    let c = SIO2;
    let e90 = c.k
        * hv.powf(c.k1)
        * (speed / c.v_ref).powf(speed_exponent(hv))
        * (diameter / c.d_ref).powf(c.k3);
    angle_function(hv, angle_deg) * e90 * 1e-9 * target.density
}

#[cfg(test)]
mod tests {
    use super::*;

    fn copper() -> MaterialCard {
        MaterialCard::builtin("copper-c1020").unwrap()
    }

    #[test]
    fn angle_of_maximum_and_normal_ratio_match_the_reference_table() {
        // physics.md §5.3: Hv = 0.5 GPa → α_max = 21.6°, E90/E_max = 0.54, k2 = 2.24.
        let cu = copper();
        let (mut best, mut amax) = (0.0, 0.0);
        for i in 1..=9000 {
            let a = i as f64 * 0.01;
            let e = erosion_rate(&cu, 50.0, a, 1e-4);
            if e > best {
                best = e;
                amax = a;
            }
        }
        assert!((amax - 21.6).abs() < 0.15, "{amax}");
        let ratio = erosion_rate(&cu, 50.0, 90.0, 1e-4) / best;
        assert!((ratio - 0.54).abs() < 0.01, "{ratio}");
        assert!((speed_exponent(0.5) - 2.24).abs() < 0.005);
    }

    #[test]
    fn power_law_in_speed_and_diameter() {
        let cu = copper();
        let r = erosion_rate(&cu, 100.0, 30.0, 1e-4) / erosion_rate(&cu, 10.0, 30.0, 1e-4);
        assert!((r.log10() - speed_exponent(0.5)).abs() < 1e-12);
        let r = erosion_rate(&cu, 10.0, 30.0, 2e-4) / erosion_rate(&cu, 10.0, 30.0, 1e-4);
        assert!((r - 2f64.powf(0.19)).abs() < 1e-12);
    }

    #[test]
    fn test_case_order_of_magnitude() {
        // 10 m/s, 90°, 100 µm sand on copper: a few mg/kg (measured 2.95 mg/kg globally).
        let e = erosion_rate(&copper(), 10.0, 90.0, 1e-4) * 1e6;
        assert!(e > 1.0 && e < 10.0, "{e} mg/kg");
    }
}
