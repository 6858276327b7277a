//! Temperature-corrected Mie-Grüneisen equation of state, eq. (9) of the paper:
//!
//! p = ρ0 a² µ [1 + (1 − γ0/2) µ] / [1 − (S − 1) µ]² + γ0 ρ0 c_p (T − T0),
//! µ = ρ/ρ0 − 1,
//!
//! with a the bulk sound speed, S the linear Hugoniot slope, γ0 Grüneisen's parameter.
//! Constants for OFHC copper: physics.md §3.1 (Steinberg: a = 3940 m/s, S = 1.489,
//! γ0 = 2.02).
//!
//! ```
//! use micro_node::solid::mie_gruneisen::MieGruneisen;
//! let eos = MieGruneisen::of(&protocol::MaterialCard::builtin("copper-c1020").unwrap());
//! // 1 % compression at the reference temperature: 1.404 GPa.
//! let p = eos.pressure(8960.0 * 1.01, eos.t0);
//! assert!((p / 1_404_477_676.2066598 - 1.0).abs() < 1e-12);
//! // 100 K hotter adds γ0 ρ0 c_p ΔT = 0.693 GPa.
//! let hot = eos.pressure(8960.0 * 1.01, eos.t0 + 100.0);
//! assert!((hot / 2_097_677_036.2066598 - 1.0).abs() < 1e-12);
//! ```

use protocol::MaterialCard;

/// Mie-Grüneisen constants of one material.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MieGruneisen {
    /// Reference density ρ0, kg/m³.
    pub rho0: f64,
    /// Bulk sound speed a, m/s.
    pub a: f64,
    /// Linear Hugoniot slope S, dimensionless.
    pub s: f64,
    /// Grüneisen parameter γ0, dimensionless.
    pub gamma0: f64,
    /// Specific heat c_p, J/(kg K).
    pub cp: f64,
    /// Reference temperature T0, K.
    pub t0: f64,
}

impl MieGruneisen {
    /// The constants of a target card (T0 its Johnson-Cook room temperature).
    pub fn of(card: &MaterialCard) -> Self {
        Self {
            rho0: card.density,
            a: card.mie_gruneisen.c0,
            s: card.mie_gruneisen.s,
            gamma0: card.mie_gruneisen.gamma0,
            cp: card.thermal.specific_heat,
            t0: card.johnson_cook.room_temperature,
        }
    }

    /// The compression µ beyond which the Hugoniot term's denominator vanishes,
    /// 1/(S − 1): no state may reach it.
    pub fn compression_limit(&self) -> f64 {
        if self.s > 1.0 {
            1.0 / (self.s - 1.0)
        } else {
            f64::INFINITY
        }
    }

    /// Pressure at density `rho` (kg/m³) and temperature `t` (K), Pa.
    pub fn pressure(&self, rho: f64, t: f64) -> f64 {
        let mu = rho / self.rho0 - 1.0;
        let den = 1.0 - (self.s - 1.0) * mu;
        self.rho0 * self.a * self.a * mu * (1.0 + (1.0 - 0.5 * self.gamma0) * mu) / (den * den)
            + self.gamma0 * self.rho0 * self.cp * (t - self.t0)
    }

    /// dp/dρ at constant temperature, m²/s² (the bulk part of the squared sound speed).
    pub fn dp_drho(&self, rho: f64) -> f64 {
        let mu = rho / self.rho0 - 1.0;
        let k = 1.0 - 0.5 * self.gamma0;
        let den = 1.0 - (self.s - 1.0) * mu;
        // d/dµ of µ(1 + kµ)/den², divided by ρ0 (dµ/dρ = 1/ρ0), times ρ0 a².
        let num = 1.0 + 2.0 * k * mu;
        let d = num / (den * den) + 2.0 * (self.s - 1.0) * mu * (1.0 + k * mu) / (den * den * den);
        self.a * self.a * d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bulk_sound_speed_at_rest_is_a_and_dp_drho_matches_a_difference() {
        let eos = MieGruneisen::of(&MaterialCard::builtin("copper-c1020").unwrap());
        assert!((eos.dp_drho(eos.rho0).sqrt() / eos.a - 1.0).abs() < 1e-12);
        for mu in [-0.05, 0.02, 0.2] {
            let rho = eos.rho0 * (1.0 + mu);
            let d = 1e-6 * rho;
            let fd = (eos.pressure(rho + d, eos.t0) - eos.pressure(rho - d, eos.t0)) / (2.0 * d);
            assert!((eos.dp_drho(rho) / fd - 1.0).abs() < 1e-7, "{mu}");
        }
        assert!((eos.compression_limit() - 1.0 / 0.489).abs() < 1e-12);
    }
}
