//! The three-dimensional formulation: particles on top-hat kernels whose interaction
//! vectors, boundary vectors and volumes are recomputed at every stage as the particles
//! move with the fluid ([`solver::Kernel`]): sphere-supported ([`fvpm::geometry`], exact,
//! [`fvpm::Method::Exact`], or by a surface quadrature whose point count is the accuracy
//! knob) or cube-supported ([`fvpm::cube::geometry`], exact and ~20× cheaper).
//! The same fluxes as the axisymmetric solver ([`crate::axisym`]), with nothing
//! mirrored and no hoop terms, and the same k–ε with wall functions ([`turbulence`]):
//! its check is the jet, run in both ([`jet`]).

pub mod channel;
pub mod jet;
/// How the 3-D geometry is computed (the accuracy knob), re-exported from `fvpm`.
pub use fvpm::Method;
pub mod solver;
pub mod turbulence;
pub use solver::Kernel;
