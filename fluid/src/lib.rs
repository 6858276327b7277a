//! The macro scale's fluid: weakly compressible water solved with the finite volume
//! particle method (paper §II.A.1, §II.B), on top-hat kernels whose interaction vectors
//! are exact: squares (fixed particles) and discs (moving ones) in the meridional plane,
//! spheres in 3-D.
//!
//! * [`axisym::geometry`]: interaction vectors Γ_ij, cloud-boundary vectors, volumes and
//!   areas in the meridional plane of an axisymmetric flow;
//! * [`three`]: the same fluid in 3-D on sphere-supported kernels with exact interaction
//!   vectors ([`fvpm::geometry`]), checked against the axisymmetric solver on the jet;
//! * [`tait`]: the Tait equation of state (paper eq. 4);
//! * [`ausm_plus`]: Liou's AUSM+ interface flux for the isothermal, weakly compressible
//!   equations, with the particles' own velocity (ALE).
//!
//! ```
//! use fluid::axisym::geometry::geometry;
//! // Two touching squares of half-width 1 mm, one above the other at r = 5 mm: they share
//! // a face, through which Γ points from the lower to the upper one.
//! let g = geometry(&[[5e-3, 0.0], [5e-3, 2e-3]], &[1e-3, 1e-3]).unwrap();
//! let face = 0.5 * (6e-3f64.powi(2) - 4e-3f64.powi(2)); // ∫ r dr over the face
//! assert!((g.gamma[0][1] - face).abs() < 1e-15);
//! ```

pub mod ausm_plus;
pub mod axisym;
mod developed;
pub mod tait;
pub mod three;
