//! The axisymmetric (r–z) formulation: particles are rings about the z axis, represented
//! by their meridional section; every integral is per radian of azimuth.

pub mod disc;
pub mod field;
pub mod geometry;
pub mod jet;
pub mod solver;
pub mod turbulence;
