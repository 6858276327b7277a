//! The axisymmetric (r–z) formulation: particles are rings about the z axis, represented
//! by their meridional section; every integral is per radian of azimuth. The same solver
//! runs in a plane (x–y, per metre of depth; [`geometry::Frame::Planar`]) for flows
//! uniform along the third direction, such as the dam break.

pub mod dam_break;
pub mod disc;
pub mod field;
pub mod geometry;
pub mod jet;
pub mod pipe;
pub mod solver;
pub mod turbulence;
