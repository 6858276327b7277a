//! The `correlation` fidelity: restitution from elastic-plastic contact theory
//! ([`thornton`]) and erosion from the Oka (2005) correlation
//! ([`oka`]). It is deterministic, so its standard errors are zero: they
//! describe sampling noise, which an analytic model has none of (its model error is
//! what the FVPM fidelity is compared against).
//!
//! ```
//! use protocol::{ImpactCondition, MaterialCard, SedimentCard};
//! let v = closure::correlation::evaluate(
//!     &ImpactCondition { speed: 50.0, angle: 90.0, diameter: 1e-4 },
//!     &MaterialCard::builtin("copper-c1020").unwrap(),
//!     &SedimentCard::builtin("silica").unwrap(),
//! ).unwrap();
//! assert!((v.restitution_normal - 0.26).abs() < 0.01);
//! ```

use protocol::{ClosureValues, ImpactCondition, MaterialCard, SedimentCard, ValidationError};

use crate::{oka, thornton};

/// Closure values of the correlation at `c`.
pub fn evaluate(
    c: &ImpactCondition,
    target: &MaterialCard,
    sediment: &SedimentCard,
) -> Result<ClosureValues, ValidationError> {
    c.validate()?;
    target.validate()?;
    sediment.validate()?;
    let vn = c.speed * c.angle.to_radians().sin();
    let en = thornton::normal_restitution(vn, thornton::yield_velocity(target, sediment));
    let et = thornton::tangential_restitution(c.angle, sediment.friction_coefficient, en);
    let v = ClosureValues {
        restitution_normal: en,
        restitution_tangential: et,
        erosion_rate: oka::erosion_rate(target, c.speed, c.angle, c.diameter),
        restitution_normal_stderr: 0.0,
        restitution_tangential_stderr: 0.0,
        erosion_rate_stderr: 0.0,
        incubation_mass: 0.0,
        impacts_simulated: 0,
    };
    v.validate()?;
    Ok(v)
}
