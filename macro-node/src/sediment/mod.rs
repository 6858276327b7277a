//! Sediment grains in a flow: the force modules (each switched on by the scene, and costing
//! nothing when off) and the grain update. Formulas: physics.md §6.
//!
//! * [`drag`]: Haider & Levenspiel (1989) with sphericity;
//! * [`forces`]: pressure gradient, added mass, Saffman–Mei shear lift, gravity and
//!   buoyancy (without double counting: a [`crate::flow::FlowField`] gives the fluid's
//!   acceleration Du_f/Dt without its hydrostatic part, so the pressure-gradient force is
//!   ρ_f V Du_f/Dt and buoyancy −ρ_f V g is separate);
//! * [`grain`]: the update of one grain over a step, exact for the drag relaxation at
//!   fixed relaxation time (an exponential update), so grains whose relaxation time is far
//!   below the step stay stable without shrinking the step.

pub mod contact;
pub mod drag;
pub mod eddy;
pub mod forces;
pub mod grain;
pub mod sizes;

use serde::Serialize;

/// A carrier fluid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fluid {
    /// Name, e.g. `water`.
    pub name: String,
    /// Density, kg/m³.
    pub density: f64,
    /// Dynamic viscosity, Pa·s.
    pub viscosity: f64,
}

/// Names of the built-in fluids.
pub const BUILTIN_FLUIDS: &[&str] = &["water", "air"];

impl Fluid {
    /// A built-in fluid: `water` at 20 °C, ρ = 998.2 kg/m³, ν = 1.0e-6 m²/s (physics.md
    /// §1.3), so µ = 9.982e-4 Pa·s; `air` at 20 °C and 1 atm, ρ = 1.204 kg/m³,
    /// µ = 1.81e-5 Pa·s (standard tables, e.g. the CRC Handbook; the gas of a VOF field).
    pub fn builtin(name: &str) -> Option<Self> {
        match name {
            "air" => Some(Self {
                name: name.into(),
                density: 1.204,
                viscosity: 1.81e-5,
            }),
            "water" => Some(Self {
                name: name.into(),
                density: 998.2,
                viscosity: 998.2 * 1.0e-6,
            }),
            _ => None,
        }
    }

    /// Kinematic viscosity, m²/s.
    pub fn kinematic_viscosity(&self) -> f64 {
        self.viscosity / self.density
    }
}

/// Standard gravity, m/s².
pub const G0: f64 = 9.80665;
