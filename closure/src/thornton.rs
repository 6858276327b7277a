//! Normal restitution of an elastic-perfectly-plastic impact, Thornton (1997), and the
//! tangential restitution of a sphere under Coulomb friction.
//!
//! Yield velocity (Hertz p0 reaching the limiting pressure p_y, physics.md §4.2):
//!
//! V_Y = 1.5605 (p_y⁵ / (E*⁴ ρ_p))^{1/2}
//!
//! Restitution for V > V_Y (Thornton, J. Appl. Mech. 64 (1997) 383), r = V_Y/V:
//!
//! e_n = sqrt(6√3/5) · sqrt(1 − r²/6) · [ r / (r + 2 sqrt(6/5 − r²/5)) ]^{1/4},
//! and e_n = 1 for V ≤ V_Y. For V ≫ V_Y, e_n → 1.185 r^{1/4} (the classic V^{-1/4} law).
//!
//! The limiting pressure is taken hardness-like, p_y = 3 σ_JC(ε_p = 0.1) at the
//! reference rate and room temperature (699 MPa for copper C1020), the choice that puts
//! e_n in the 0.2-0.4 band at 50-100 m/s (physics.md §4.2 table).
//!
//! Tangential: the contact impulse is Coulomb-limited, J_t ≤ μ J_n with
//! J_n = m (1 + e_n) V_n; the sphere slides, unless friction would stop the contact
//! point first, in which case it leaves rolling (V_t' = 5/7 V_t for a solid sphere):
//!
//! e_t = max(1 − μ (1 + e_n) tan α, 5/7).
//!
//! ```
//! use closure::thornton::*;
//! let cu = protocol::MaterialCard::builtin("copper-c1020").unwrap();
//! let sand = protocol::SedimentCard::builtin("silica").unwrap();
//! let vy = yield_velocity(&cu, &sand);
//! assert!((vy - 0.1187).abs() < 0.002, "{vy}"); // physics.md §4.2: 0.12 m/s
//! assert!((normal_restitution(10.0, vy) - 0.39).abs() < 0.01); // table: e(10) = 0.39
//! ```

use protocol::{MaterialCard, SedimentCard};

/// Effective modulus E* of the pair, Pa: 1/E* = (1−ν1²)/E1 + (1−ν2²)/E2.
pub fn effective_modulus(target: &MaterialCard, sediment: &SedimentCard) -> f64 {
    1.0 / ((1.0 - target.poisson_ratio.powi(2)) / target.youngs_modulus
        + (1.0 - sediment.poisson_ratio.powi(2)) / sediment.youngs_modulus)
}

/// Limiting contact pressure p_y = 3 σ_JC(ε_p = 0.1), Pa.
pub fn limiting_pressure(target: &MaterialCard) -> f64 {
    let jc = &target.johnson_cook;
    3.0 * jc.flow_stress(0.1, jc.reference_strain_rate, jc.room_temperature)
}

/// Normal impact speed at first yield V_Y, m/s.
pub fn yield_velocity(target: &MaterialCard, sediment: &SedimentCard) -> f64 {
    let py = limiting_pressure(target);
    let es = effective_modulus(target, sediment);
    1.5605 * (py.powi(5) / (es.powi(4) * sediment.density)).sqrt()
}

/// Thornton normal restitution at normal speed `vn` for yield velocity `vy` (m/s).
pub fn normal_restitution(vn: f64, vy: f64) -> f64 {
    if vn <= vy {
        return 1.0;
    }
    let r = vy / vn;
    let a = (6.0 * 3f64.sqrt() / 5.0).sqrt() * (1.0 - r * r / 6.0).sqrt();
    let b = (r / (r + 2.0 * (6.0 / 5.0 - r * r / 5.0).sqrt())).powf(0.25);
    (a * b).min(1.0)
}

/// Tangential restitution (rebound over incoming tangential velocity) at impact angle
/// `angle_deg` from the surface, friction `mu`, normal restitution `en`.
pub fn tangential_restitution(angle_deg: f64, mu: f64, en: f64) -> f64 {
    const ROLLING: f64 = 5.0 / 7.0;
    if angle_deg >= 90.0 {
        return ROLLING;
    }
    let tan = angle_deg.to_radians().tan();
    (1.0 - mu * (1.0 + en) * tan).max(ROLLING)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> (MaterialCard, SedimentCard) {
        (
            MaterialCard::builtin("copper-c1020").unwrap(),
            SedimentCard::builtin("silica").unwrap(),
        )
    }

    #[test]
    fn matches_the_physics_reference_table() {
        // physics.md §4.2, p_y = 699 MPa row: e(1, 10, 50, 100 m/s) = 0.69, 0.39, 0.26, 0.22 (2 digits).
        let (t, s) = pair();
        assert!((limiting_pressure(&t) / 1e6 - 699.0).abs() < 3.0);
        let vy = yield_velocity(&t, &s);
        for (v, want) in [(1.0, 0.69), (10.0, 0.39), (50.0, 0.26), (100.0, 0.22)] {
            let e = normal_restitution(v, vy);
            assert!((e - want).abs() < 0.011, "e({v}) = {e}, reference {want}");
        }
    }

    #[test]
    fn restitution_is_one_at_yield_and_follows_v_to_the_minus_quarter() {
        assert_eq!(normal_restitution(0.05, 0.1), 1.0);
        assert!((normal_restitution(0.1, 0.1) - 1.0).abs() < 1e-12);
        // Far above yield the ratio e(16V)/e(V) tends to 16^{-1/4} = 0.5.
        let r = normal_restitution(1600.0, 0.1) / normal_restitution(100.0, 0.1);
        assert!((r - 0.5).abs() < 0.01, "{r}");
        // e → 1.185 (V_Y/V)^{1/4}.
        let e = normal_restitution(1e6, 1.0);
        assert!((e / (1e-6f64).powf(0.25) - 1.185).abs() < 0.005);
    }

    #[test]
    fn tangential_slides_at_grazing_and_rolls_at_normal_incidence() {
        assert!((tangential_restitution(1e-6, 0.4, 0.5) - 1.0).abs() < 1e-6);
        assert!(
            (tangential_restitution(10.0, 0.4, 0.5) - (1.0 - 0.6 * 10f64.to_radians().tan())).abs()
                < 1e-12
        );
        assert_eq!(tangential_restitution(90.0, 0.4, 0.5), 5.0 / 7.0);
        assert_eq!(tangential_restitution(60.0, 0.4, 0.5), 5.0 / 7.0);
    }
}
