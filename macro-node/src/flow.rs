//! The flow the sediments move in: one interface giving, at a point and time, the fluid
//! velocity, its material derivative Du_f/Dt (without the hydrostatic part: buoyancy is
//! its own force), the vorticity, and the turbulence k and ε. Implemented so far: still
//! fluid and uniform flow; the analytic stagnation and impinging-jet fields, imported
//! frozen fields and the FVPM fluid plug into the same trait.

use serde::Serialize;

/// The flow at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FlowSample {
    /// Fluid velocity, m/s.
    pub velocity: [f64; 3],
    /// Material derivative of the velocity Du_f/Dt (no hydrostatic part), m/s².
    pub acceleration: [f64; 3],
    /// Vorticity ∇ × u_f, 1/s.
    pub vorticity: [f64; 3],
    /// Turbulent kinetic energy k, m²/s².
    pub k: f64,
    /// Dissipation rate ε, m²/s³.
    pub epsilon: f64,
}

/// A flow field.
pub trait FlowField: Send + Sync {
    /// The flow at position `x` (m) and time `t` (s).
    fn sample(&self, x: [f64; 3], t: f64) -> FlowSample;
}

/// Fluid at rest.
#[derive(Debug, Clone, Copy, Default)]
pub struct Still;

impl FlowField for Still {
    fn sample(&self, _x: [f64; 3], _t: f64) -> FlowSample {
        FlowSample::default()
    }
}

/// Uniform flow at a fixed velocity, laminar.
#[derive(Debug, Clone, Copy)]
pub struct Uniform {
    /// Velocity, m/s.
    pub velocity: [f64; 3],
}

impl FlowField for Uniform {
    fn sample(&self, _x: [f64; 3], _t: f64) -> FlowSample {
        FlowSample {
            velocity: self.velocity,
            ..FlowSample::default()
        }
    }
}
