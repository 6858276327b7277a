//! Adiabatic heating of the solid (heat conduction neglected, §II.A.3 of the paper):
//! by plastic work, eq. (13), ΔT = β σ_y Δε_p/(ρ c_p), and by contact friction, eq. (14),
//! of which the fraction η of eq. (15) goes into the solid:
//! η_1 = [1 + √(κ2 c_p2 ρ2 / (κ1 c_p1 ρ1))]⁻¹.
//!
//! ```
//! use micro_node::solid::heating::{friction_share, plastic_heating};
//! // 1 % plastic strain at 233 MPa in copper, β = 0.9: 0.611 K.
//! let dt = plastic_heating(0.9, 233e6, 0.01, 8960.0, 383.0);
//! assert!((dt / 0.6110709623274897 - 1.0).abs() < 1e-12);
//! // Copper against quartz (physics.md §3.2): 90 % of the friction heat.
//! let eta = friction_share((386.0, 383.0, 8960.0), (7.7, 740.0, 2650.0));
//! assert!((eta / 0.9035325260381342 - 1.0).abs() < 1e-12);
//! ```

/// Temperature rise (K) of plastic strain `d_eps_p` at flow stress `sigma_y` (Pa), with
/// Taylor-Quinney fraction `beta`, density `rho` (kg/m³), specific heat `cp` (J/(kg K)).
pub fn plastic_heating(beta: f64, sigma_y: f64, d_eps_p: f64, rho: f64, cp: f64) -> f64 {
    beta * sigma_y * d_eps_p / (rho * cp)
}

/// Share of the friction heat that goes into body 1, from each body's (conductivity
/// W/(m K), specific heat J/(kg K), density kg/m³).
pub fn friction_share(body1: (f64, f64, f64), body2: (f64, f64, f64)) -> f64 {
    let e1 = body1.0 * body1.1 * body1.2;
    let e2 = body2.0 * body2.1 * body2.2;
    1.0 / (1.0 + (e2 / e1).sqrt())
}
