//! Grain sizes from a truncated Weibull (Rosin–Rammler) law, physics.md §6.5.
//!
//! CDF F(d) = 1 − exp[−(d/λ)^k] on [d_min, d_max]; inverse sampling with u ~ U(0, 1):
//! q_min = (d_min/λ)^k, q_max = (d_max/λ)^k, r = 1 − exp(−q_max + q_min),
//! d = λ [q_min − ln(1 − u r)]^{1/k}.
//!
//! The basis matters: a sieve analysis gives the *mass* distribution. With
//! [`Basis::Mass`] the law describes the mass fraction, and grains (counted one by one) are
//! drawn from the number density f_N(d) ∝ f_M(d)/d³ by rejection from the mass law, so
//! small grains are not under-represented.

use crate::rng::Rng;

/// What the Weibull law describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// The number of grains per size.
    Number,
    /// The mass of grains per size (a sieve curve).
    Mass,
}

/// A truncated Weibull law.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Weibull {
    /// Scale λ, m.
    pub scale: f64,
    /// Shape k, dimensionless.
    pub shape: f64,
    /// Smallest diameter, m.
    pub min: f64,
    /// Largest diameter, m.
    pub max: f64,
    /// What the law describes.
    pub basis: Basis,
}

/// Why a size law is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("size law: {what} = {value}: {why}")]
pub struct SizeError {
    /// Parameter.
    pub what: &'static str,
    /// Value.
    pub value: f64,
    /// Requirement.
    pub why: &'static str,
}

impl Weibull {
    /// A validated law.
    pub fn new(
        scale: f64,
        shape: f64,
        min: f64,
        max: f64,
        basis: Basis,
    ) -> Result<Self, SizeError> {
        let err = |what, value, why| Err(SizeError { what, value, why });
        if !(scale.is_finite() && scale > 0.0) {
            return err("scale", scale, "must be finite and > 0 m");
        }
        if !(shape.is_finite() && shape > 0.0) {
            return err("shape", shape, "must be finite and > 0");
        }
        if !(min.is_finite() && min > 0.0) {
            return err("min", min, "must be finite and > 0 m");
        }
        if !(max.is_finite() && max > min) {
            return err("max", max, "must be finite and above min");
        }
        Ok(Self {
            scale,
            shape,
            min,
            max,
            basis,
        })
    }

    /// One draw of the truncated law itself (its own basis).
    fn draw_law(&self, rng: &mut Rng) -> f64 {
        let qmin = (self.min / self.scale).powf(self.shape);
        let qmax = (self.max / self.scale).powf(self.shape);
        let r = -(-(qmax - qmin)).exp_m1();
        let u = rng.uniform();
        let d = self.scale * (qmin - (-u * r).ln_1p()).powf(1.0 / self.shape);
        d.clamp(self.min, self.max)
    }

    /// One grain diameter, m (number-weighted whatever the basis).
    pub fn sample(&self, rng: &mut Rng) -> f64 {
        match self.basis {
            Basis::Number => self.draw_law(rng),
            Basis::Mass => loop {
                // Accept with probability (d_min / d)³ ∝ 1/d³.
                let d = self.draw_law(rng);
                if rng.uniform() <= (self.min / d).powi(3) {
                    return d;
                }
            },
        }
    }

    /// The law's own CDF at `d` (truncated), dimensionless.
    pub fn cdf(&self, d: f64) -> f64 {
        let q = |x: f64| (x / self.scale).powf(self.shape);
        let d = d.clamp(self.min, self.max);
        (-(-(q(d) - q(self.min))).exp_m1()) / (-(-(q(self.max) - q(self.min))).exp_m1())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_basis_follows_the_truncated_cdf() {
        let w = Weibull::new(150e-6, 2.0, 20e-6, 600e-6, Basis::Number).unwrap();
        let mut r = Rng::new(7);
        let n = 100_000;
        let ds: Vec<f64> = (0..n).map(|_| w.sample(&mut r)).collect();
        assert!(ds.iter().all(|d| (20e-6..=600e-6).contains(d)));
        for q in [50e-6, 100e-6, 150e-6, 300e-6] {
            let emp = ds.iter().filter(|&&d| d <= q).count() as f64 / n as f64;
            // Kolmogorov bound at 100 000 draws: a few 1e-3.
            assert!((emp - w.cdf(q)).abs() < 0.006, "{q}: {emp} vs {}", w.cdf(q));
        }
    }

    #[test]
    fn mass_basis_grains_carry_the_mass_law() {
        // Grains drawn number-weighted from a mass law: the mass fraction below q equals
        // the law's CDF at q.
        let w = Weibull::new(150e-6, 2.0, 20e-6, 600e-6, Basis::Mass).unwrap();
        let mut r = Rng::new(11);
        let ds: Vec<f64> = (0..200_000).map(|_| w.sample(&mut r)).collect();
        let total: f64 = ds.iter().map(|d| d.powi(3)).sum();
        for q in [100e-6, 150e-6, 300e-6] {
            let below: f64 = ds.iter().filter(|&&d| d <= q).map(|d| d.powi(3)).sum();
            assert!(
                (below / total - w.cdf(q)).abs() < 0.02,
                "{q}: {} vs {}",
                below / total,
                w.cdf(q)
            );
        }
        // And there are more small grains than the number law would give.
        let n = Weibull {
            basis: Basis::Number,
            ..w
        };
        let mut r2 = Rng::new(11);
        let small_n = (0..50_000).filter(|_| n.sample(&mut r2) < 60e-6).count();
        let small_m = ds[..50_000].iter().filter(|&&d| d < 60e-6).count();
        assert!(small_m > 2 * small_n, "{small_m} vs {small_n}");
    }

    #[test]
    fn bad_laws_are_named() {
        assert_eq!(
            Weibull::new(-1.0, 2.0, 1e-5, 1e-3, Basis::Number)
                .unwrap_err()
                .what,
            "scale"
        );
        assert_eq!(
            Weibull::new(1e-4, 0.0, 1e-5, 1e-3, Basis::Number)
                .unwrap_err()
                .what,
            "shape"
        );
        assert_eq!(
            Weibull::new(1e-4, 2.0, 1e-3, 1e-5, Basis::Number)
                .unwrap_err()
                .what,
            "max"
        );
    }
}
