//! Johnson-Cook flow stress, eq. (10), failure strain, eq. (11), and cumulative damage,
//! eq. (12), of the paper:
//!
//! σ_y = (A + B ε_p^n)(1 + C ln ε̇*)(1 − T_h^m),
//! ε_f = (D1 + D2 exp(D3 σ*))(1 + D4 ln ε̇*)(1 + D5 T_h),
//! δ = Σ Δε_p/ε_f (removed at δ ≥ 1),
//!
//! with ε̇* = ε̇_p/ε̇0 clamped to at least 1 (the rate terms never soften below the
//! reference rate; common practice, physics.md §3.1), T_h = (T − T_room)/(T_melt − T_room)
//! clamped to [0, 1], and the triaxiality σ* = σ_mean/σ_eq = −p/σ_eq, positive in tension
//! (physics.md §3.1: the paper's exp(D3 p/σ_v) has the sign of mean stress, with
//! D3 = −3.03 < 0 failure comes sooner in tension).
//!
//! ```
//! use micro_node::solid::johnson_cook::{JohnsonCook, Damage};
//! let card = protocol::MaterialCard::builtin("copper-c1020").unwrap();
//! let jc = JohnsonCook::of(&card);
//! // physics.md §3.1: 233 MPa at ε_p = 0.1, reference rate, room temperature.
//! assert!((jc.flow_stress(0.1, 1.0, 293.0) / 233_015_415.2555863 - 1.0).abs() < 1e-12);
//! // 10³ times the reference rate: × (1 + 0.025 ln 1000).
//! assert!((jc.flow_stress(0.1, 1e3, 293.0) / 273_255_751.87598604 - 1.0).abs() < 1e-12);
//! let d = Damage::of(&card);
//! // Uniaxial tension (σ* = 1/3): ε_f = 0.54 + 4.89 e^{−1.01} = 2.321.
//! assert!((d.failure_strain(1.0 / 3.0, 1.0, 293.0) / 2.321030810104749 - 1.0).abs() < 1e-12);
//! ```

use protocol::MaterialCard;

/// Johnson-Cook strength constants and the temperatures of the homologous scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JohnsonCook {
    /// A, Pa.
    pub a: f64,
    /// B, Pa.
    pub b: f64,
    /// n, dimensionless.
    pub n: f64,
    /// C, dimensionless.
    pub c: f64,
    /// m, dimensionless.
    pub m: f64,
    /// Reference plastic strain rate ε̇0, 1/s.
    pub rate0: f64,
    /// Melt temperature, K.
    pub t_melt: f64,
    /// Room temperature, K.
    pub t_room: f64,
}

impl JohnsonCook {
    /// The constants of a target card.
    pub fn of(card: &MaterialCard) -> Self {
        let j = &card.johnson_cook;
        Self {
            a: j.a,
            b: j.b,
            n: j.n,
            c: j.c,
            m: j.m,
            rate0: j.reference_strain_rate,
            t_melt: j.melt_temperature,
            t_room: j.room_temperature,
        }
    }

    /// Homologous temperature of `t` (K), clamped to [0, 1].
    pub fn homologous(&self, t: f64) -> f64 {
        ((t - self.t_room) / (self.t_melt - self.t_room)).clamp(0.0, 1.0)
    }

    /// Flow stress at equivalent plastic strain `eps_p`, plastic strain rate `rate`
    /// (1/s) and temperature `t` (K), Pa (0 at or above the melt).
    pub fn flow_stress(&self, eps_p: f64, rate: f64, t: f64) -> f64 {
        let star = (rate / self.rate0).max(1.0);
        (self.a + self.b * eps_p.max(0.0).powf(self.n))
            * (1.0 + self.c * star.ln())
            * (1.0 - self.homologous(t).powf(self.m))
    }
}

/// Johnson-Cook damage constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Damage {
    /// D1..D5, dimensionless.
    pub d: [f64; 5],
    /// Reference plastic strain rate, 1/s.
    pub rate0: f64,
    /// Melt temperature, K.
    pub t_melt: f64,
    /// Room temperature, K.
    pub t_room: f64,
}

impl Damage {
    /// The constants of a target card.
    pub fn of(card: &MaterialCard) -> Self {
        let d = &card.damage;
        Self {
            d: [d.d1, d.d2, d.d3, d.d4, d.d5],
            rate0: card.johnson_cook.reference_strain_rate,
            t_melt: card.johnson_cook.melt_temperature,
            t_room: card.johnson_cook.room_temperature,
        }
    }

    /// Failure plastic strain at triaxiality `triax` (σ_mean/σ_eq, tension positive),
    /// plastic strain rate `rate` (1/s) and temperature `t` (K); never below a
    /// micro-strain so that a damage increment stays finite.
    pub fn failure_strain(&self, triax: f64, rate: f64, t: f64) -> f64 {
        let [d1, d2, d3, d4, d5] = self.d;
        let star = (rate / self.rate0).max(1.0);
        let th = ((t - self.t_room) / (self.t_melt - self.t_room)).clamp(0.0, 1.0);
        ((d1 + d2 * (d3 * triax).exp()) * (1.0 + d4 * star.ln()) * (1.0 + d5 * th)).max(1e-6)
    }

    /// The damage after a plastic strain increment `d_eps_p` from `delta`, eq. (12).
    pub fn accumulate(&self, delta: f64, d_eps_p: f64, triax: f64, rate: f64, t: f64) -> f64 {
        delta + d_eps_p.max(0.0) / self.failure_strain(triax, rate, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hardening_softening_and_failure_follow_the_published_table() {
        let card = MaterialCard::builtin("copper-c1020").unwrap();
        let jc = JohnsonCook::of(&card);
        // physics.md §3.1: 233, 326, 382 MPa at ε_p = 0.1, 0.5, 1.
        for (e, want) in [(0.1, 233e6), (0.5, 326e6), (1.0, 382e6)] {
            assert!(
                (jc.flow_stress(e, 1.0, 293.0) / want - 1.0).abs() < 2e-3,
                "{e}"
            );
        }
        // Below the reference rate nothing softens; at the melt nothing is left.
        assert_eq!(
            jc.flow_stress(0.1, 1e-3, 293.0),
            jc.flow_stress(0.1, 1.0, 293.0)
        );
        assert_eq!(jc.flow_stress(0.1, 1.0, 1356.0), 0.0);
        let hot = jc.flow_stress(0.1, 1.0, 600.0);
        assert!((hot / 172_836_518.19154823 - 1.0).abs() < 1e-12);
        // Compression delays failure, tension hastens it.
        let d = Damage::of(&card);
        assert!(d.failure_strain(-1.0, 1.0, 293.0) > d.failure_strain(1.0 / 3.0, 1.0, 293.0));
        let f = d.failure_strain(-1.0, 1e4, 600.0);
        assert!((f / 152.02544452756354 - 1.0).abs() < 1e-12);
        // Eq. (12): ε_f = 2.321 in uniaxial tension, so 0.2321 of plastic strain is 0.1.
        let delta = d.accumulate(0.0, 0.232_103_081_010_474_9, 1.0 / 3.0, 1.0, 293.0);
        assert!((delta - 0.1).abs() < 1e-12);
    }
}
