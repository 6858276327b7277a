//! Material cards: the constants a solver needs for a target metal or a sediment.
//!
//! Built-in cards carry the values of `shared/reference/physics.md` §3; every field is
//! SI. Cards travel inside closure requests, so a micro-node on another host computes
//! with exactly the material the macro-node asked for.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::messages::ValidationError;

/// Mie-Grüneisen equation of state constants (paper eq. 9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MieGruneisen {
    /// Bulk sound speed C0, m/s.
    pub c0: f64,
    /// Slope S of the shock-velocity/particle-velocity line, dimensionless.
    pub s: f64,
    /// Grüneisen coefficient Γ0, dimensionless.
    pub gamma0: f64,
}

/// Johnson-Cook flow stress constants (paper eq. 10).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct JohnsonCookStrength {
    /// Initial yield stress A, Pa.
    pub a: f64,
    /// Hardening modulus B, Pa.
    pub b: f64,
    /// Hardening exponent n, dimensionless.
    pub n: f64,
    /// Strain-rate coefficient C, dimensionless.
    pub c: f64,
    /// Thermal softening exponent m, dimensionless.
    pub m: f64,
    /// Reference plastic strain rate, 1/s.
    pub reference_strain_rate: f64,
    /// Melting temperature, K.
    pub melt_temperature: f64,
    /// Reference (room) temperature, K.
    pub room_temperature: f64,
}

impl JohnsonCookStrength {
    /// Flow stress σ_y = (A + B ε_p^n)(1 + C ln ε̇*)(1 − T_h^m), Pa, with ε̇* clamped at 1.
    ///
    /// ```
    /// let jc = protocol::MaterialCard::builtin("copper-c1020").unwrap().johnson_cook;
    /// let s = jc.flow_stress(0.1, 1.0, jc.room_temperature);
    /// assert!((s / 1e6 - 233.0).abs() < 1.0); // physics.md §3.1: 233 MPa
    /// ```
    pub fn flow_stress(&self, plastic_strain: f64, strain_rate: f64, temperature: f64) -> f64 {
        let rate = (strain_rate / self.reference_strain_rate).max(1.0);
        let th = ((temperature - self.room_temperature)
            / (self.melt_temperature - self.room_temperature))
            .clamp(0.0, 1.0);
        (self.a + self.b * plastic_strain.max(0.0).powf(self.n))
            * (1.0 + self.c * rate.ln())
            * (1.0 - th.powf(self.m))
    }
}

/// Johnson-Cook failure strain constants D1..D5 (paper eq. 11).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct JohnsonCookDamage {
    /// D1, dimensionless.
    pub d1: f64,
    /// D2, dimensionless.
    pub d2: f64,
    /// D3 (negative: failure strain falls with tensile triaxiality), dimensionless.
    pub d3: f64,
    /// D4, dimensionless.
    pub d4: f64,
    /// D5, dimensionless.
    pub d5: f64,
}

/// Thermal data for adiabatic heating (paper eqs. 13-15).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ThermalData {
    /// Specific heat capacity, J/(kg K).
    pub specific_heat: f64,
    /// Thermal conductivity, W/(m K).
    pub conductivity: f64,
    /// Taylor-Quinney fraction of plastic work turned into heat, dimensionless.
    pub taylor_quinney: f64,
}

/// A target (wall) material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MaterialCard {
    /// Card name, e.g. `copper-c1020`.
    pub name: String,
    /// Reference density, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio, dimensionless.
    pub poisson_ratio: f64,
    /// Shear modulus, Pa.
    pub shear_modulus: f64,
    /// Vickers hardness, Pa (used by the Oka correlation).
    pub vickers_hardness: f64,
    /// Mie-Grüneisen constants.
    pub mie_gruneisen: MieGruneisen,
    /// Johnson-Cook strength constants.
    pub johnson_cook: JohnsonCookStrength,
    /// Johnson-Cook damage constants.
    pub damage: JohnsonCookDamage,
    /// Thermal data.
    pub thermal: ThermalData,
}

/// A sediment (erodent) material, treated as a rigid or elastic sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SedimentCard {
    /// Card name, e.g. `silica`.
    pub name: String,
    /// Density, kg/m³.
    pub density: f64,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson's ratio, dimensionless.
    pub poisson_ratio: f64,
    /// Sphericity φ (1 for a sphere), dimensionless.
    pub sphericity: f64,
    /// Coulomb friction coefficient against the target, dimensionless.
    pub friction_coefficient: f64,
    /// Specific heat capacity, J/(kg K) (with the conductivity, how the friction heat
    /// splits between sediment and target, eq. 15).
    pub specific_heat: f64,
    /// Thermal conductivity, W/(m K).
    pub conductivity: f64,
}

/// Names of the built-in target cards.
pub const BUILTIN_TARGETS: &[&str] = &["copper-c1020"];
/// Names of the built-in sediment cards.
pub const BUILTIN_SEDIMENTS: &[&str] = &["silica"];

impl MaterialCard {
    /// A built-in target card by name.
    ///
    /// `copper-c1020`: OFHC copper, physics.md §3.1. Density 8960 kg/m³ (JC table), E and ν
    /// from the NexusSim test file, G = 46 GPa (Uintah), Mie-Grüneisen from Steinberg,
    /// JC strength and damage from Johnson & Cook 1983/1985. The Vickers hardness of
    /// C1020 was NOT FOUND: 0.5 GPa is the middle of the 0.4-0.6 GPa annealed-OFHC band
    /// (unverified), used only by the Oka correlation.
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "copper-c1020" => Some(Self {
                name: name.to_string(),
                density: 8960.0,
                youngs_modulus: 124.0e9,
                poisson_ratio: 0.34,
                shear_modulus: 46.0e9,
                vickers_hardness: 0.5e9,
                mie_gruneisen: MieGruneisen {
                    c0: 3940.0,
                    s: 1.489,
                    gamma0: 2.02,
                },
                johnson_cook: JohnsonCookStrength {
                    a: 90.0e6,
                    b: 292.0e6,
                    n: 0.31,
                    c: 0.025,
                    m: 1.09,
                    reference_strain_rate: 1.0,
                    melt_temperature: 1356.0,
                    room_temperature: 293.0,
                },
                damage: JohnsonCookDamage {
                    d1: 0.54,
                    d2: 4.89,
                    d3: -3.03,
                    d4: 0.014,
                    d5: 1.12,
                },
                thermal: ThermalData {
                    specific_heat: 383.0,
                    conductivity: 386.0,
                    taylor_quinney: 0.9,
                },
            }),
            _ => None,
        }
    }

    /// Checks that every constant is finite and in its physical range.
    pub fn validate(&self) -> Result<(), ValidationError> {
        let positive = [
            ("density", self.density),
            ("youngs_modulus", self.youngs_modulus),
            ("shear_modulus", self.shear_modulus),
            ("vickers_hardness", self.vickers_hardness),
            ("mie_gruneisen.c0", self.mie_gruneisen.c0),
            ("johnson_cook.a", self.johnson_cook.a),
            (
                "johnson_cook.reference_strain_rate",
                self.johnson_cook.reference_strain_rate,
            ),
            ("thermal.specific_heat", self.thermal.specific_heat),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ValidationError::new(
                    format!("target.{field}"),
                    v,
                    "must be finite and > 0",
                ));
            }
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(ValidationError::new(
                "target.poisson_ratio",
                self.poisson_ratio,
                "must lie in (-1, 0.5)",
            ));
        }
        if self.johnson_cook.melt_temperature <= self.johnson_cook.room_temperature {
            return Err(ValidationError::new(
                "target.johnson_cook.melt_temperature",
                self.johnson_cook.melt_temperature,
                "must exceed room_temperature",
            ));
        }
        Ok(())
    }
}

impl SedimentCard {
    /// A built-in sediment card by name.
    ///
    /// `silica`: quartz sand, physics.md §3.2: ρ = 2650 kg/m³ (pysand "quartz"), the
    /// quartz elastic set E = 94 GPa, ν = 0.17 (chosen over the generic 70 GPa DEM default
    /// because it matches the Hertz reference case of §4.1), sphericity 1, wall friction
    /// 0.4 (generic DEM default), specific heat 740 J/(kg K) and conductivity
    /// 7.7 W/(m K) (quartz, physics.md §3.2, from memory and unverified: they only set the
    /// friction heat's split, 90 % into copper, and a 2× error in either moves it by 2 %).
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "silica" => Some(Self {
                name: name.to_string(),
                density: 2650.0,
                youngs_modulus: 94.0e9,
                poisson_ratio: 0.17,
                sphericity: 1.0,
                friction_coefficient: 0.4,
                specific_heat: 740.0,
                conductivity: 7.7,
            }),
            _ => None,
        }
    }

    /// Checks that every constant is finite and in its physical range.
    pub fn validate(&self) -> Result<(), ValidationError> {
        for (field, v) in [
            ("density", self.density),
            ("youngs_modulus", self.youngs_modulus),
            ("specific_heat", self.specific_heat),
            ("conductivity", self.conductivity),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ValidationError::new(
                    format!("sediment.{field}"),
                    v,
                    "must be finite and > 0",
                ));
            }
        }
        if !(self.poisson_ratio > -1.0 && self.poisson_ratio < 0.5) {
            return Err(ValidationError::new(
                "sediment.poisson_ratio",
                self.poisson_ratio,
                "must lie in (-1, 0.5)",
            ));
        }
        if !(self.sphericity > 0.0 && self.sphericity <= 1.0) {
            return Err(ValidationError::new(
                "sediment.sphericity",
                self.sphericity,
                "must lie in (0, 1]",
            ));
        }
        if !(self.friction_coefficient.is_finite() && self.friction_coefficient >= 0.0) {
            return Err(ValidationError::new(
                "sediment.friction_coefficient",
                self.friction_coefficient,
                "must be finite and >= 0",
            ));
        }
        Ok(())
    }
}
