//! Finite volume particle method (FVPM) numerics shared by the micro- and macro-nodes:
//! particle clouds with sphere- (or cube-) supported top-hat kernels, their neighbour search, and the
//! geometry the method's fluxes need (physics.md §8).
//!
//! * [`Neighbours`]: every pair of overlapping kernel supports, row by row in index
//!   order (so parallel loops over rows give the same bits on any thread count);
//! * [`geometry`]: interaction vectors Γ_ij, boundary vectors Γ_i^b and volumes V_i of
//!   the Shepard partition of unity, exact ([`Method::Exact`]) or by a surface
//!   quadrature whose point count is the accuracy knob ([`Method::Surface`]);
//! * [`cube::geometry`]: the same for cube-supported kernels (the rectangular kernel of
//!   Jahanbakhsh et al.), exact to round-off and some 20× cheaper than the exact spheres,
//!   on the neighbours of [`Neighbours::find_cubes`];
//! * [`consistent::consistent`]: the least change of the Γ_ij that makes the plain
//!   gradient exact for linear fields everywhere, surfaces included;
//! * [`gradient::gradient`]: the renormalised particle gradient, exact for linear fields;
//! * [`rk2`]: Heun's second-order Runge–Kutta step and the stability-limited step size.
//!
//! ```
//! use fvpm::{Method, Neighbours, geometry};
//! // Two overlapping kernels of radius 1 m, 1 m apart.
//! let x = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
//! let h = [1.0, 1.0];
//! let nb = Neighbours::find(&x, &h);
//! let g = geometry(&x, &h, &nb, Method::Exact).unwrap();
//! // Each holds half the union of the balls: 2·(4π/3) − π(4 + 1)(2 − 1)²/12.
//! let union = 8.0 * std::f64::consts::PI / 3.0 - 5.0 * std::f64::consts::PI / 12.0;
//! assert!((g.volume[0] - union / 2.0).abs() < 1e-12);
//! // Γ_01 points from 0 to 1; Γ_01 + Γ_0^b = 0.
//! assert!(g.gamma[0][0] > 0.0);
//! assert!((g.gamma[0][0] + g.boundary[0][0]).abs() < 1e-12);
//! ```

pub mod consistent;
pub mod cube;
pub mod gradient;
pub mod neighbours;
pub mod rk2;
pub mod tophat;
pub mod vec3;

/// The tests' deterministic jitter: a 64-bit linear congruential generator.
#[cfg(test)]
pub(crate) struct Lcg(pub(crate) u64);

#[cfg(test)]
impl Lcg {
    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub use neighbours::Neighbours;
pub use tophat::{Geometry, GeometryError, Method, geometry};
