//! The solid's constitutive models (§II.A.3 of the paper), one file per model, each with
//! its equation and a pinned value:
//!
//! * [`mie_gruneisen`]: pressure, eq. (9);
//! * [`plasticity`]: Hooke's law for the deviator with the Jaumann rate, eq. (8), and
//!   the von Mises radial return;
//! * [`johnson_cook`]: flow stress, eq. (10), failure strain, eq. (11), damage, eq. (12);
//! * [`heating`]: plastic and friction heating, eqs. (13)–(15);
//! * [`solver`]: the total-Lagrangian FVPM solid and the rigid sphere's Hertz contact;
//! * [`impact`]: one impact on a fresh sample, against Hertz;
//! * [`campaign`]: many impacts on one sample, the steady-state erosion rate.

pub mod campaign;
pub mod heating;
pub mod impact;
pub mod johnson_cook;
pub mod mie_gruneisen;
pub mod plasticity;
pub mod solver;
