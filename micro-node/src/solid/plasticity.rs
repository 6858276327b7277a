//! Von Mises radial return (physics.md §9) and the Jaumann rate of the deviatoric stress.
//!
//! Elastic trial: s* = s + Δt [2G D′ + W s − s W] (Hooke's law, eq. (8), for the
//! deviator, integrated with the Jaumann rate s^∇ = ṡ − W s + s W). With
//! q* = √(3/2 s*:s*), a trial above the flow stress σ_y returns to the yield surface:
//! Δε_p = (q* − σ_y)/(3G) (the flow stress lagged, no hardening slope in the return),
//! s = (σ_y/q*) s*.
//!
//! ```
//! use micro_node::solid::plasticity::{radial_return, von_mises};
//! // Pure shear τ = 200 MPa (q = √3 τ = 346 MPa) against σ_y = 233 MPa, G = 46 GPa.
//! let tau = 200e6;
//! let s = [[0.0, tau, 0.0], [tau, 0.0, 0.0], [0.0, 0.0, 0.0]];
//! let (back, d_eps) = radial_return(s, 233e6, 46e9);
//! assert!((von_mises(&back) - 233e6).abs() < 1e-3);
//! assert!((d_eps - (3f64.sqrt() * tau - 233e6) / (3.0 * 46e9)).abs() < 1e-15);
//! ```

/// A symmetric 3×3 tensor, rows.
pub type T3 = [[f64; 3]; 3];

/// The von Mises equivalent stress √(3/2 s:s) of a deviator, Pa.
pub fn von_mises(s: &T3) -> f64 {
    (1.5 * s.iter().flatten().map(|v| v * v).sum::<f64>()).sqrt()
}

/// The deviator's rate ṡ = 2G D′ + W s − s W under the rate of deformation `d` and spin
/// `w` (1/s), shear modulus `g` (Pa): Hooke's law for the deviator with the Jaumann rate.
pub fn jaumann_rate(s: &T3, d: &T3, w: &T3, g: f64) -> T3 {
    let tr = (d[0][0] + d[1][1] + d[2][2]) / 3.0;
    std::array::from_fn(|a| {
        std::array::from_fn(|b| {
            let dev = d[a][b] - if a == b { tr } else { 0.0 };
            let (mut ws, mut sw) = (0.0, 0.0);
            for k in 0..3 {
                ws += w[a][k] * s[k][b];
                sw += s[a][k] * w[k][b];
            }
            2.0 * g * dev + ws - sw
        })
    })
}

/// The elastic trial deviator after `dt` (s): s + Δt ṡ ([`jaumann_rate`]).
pub fn trial(s: &T3, d: &T3, w: &T3, g: f64, dt: f64) -> T3 {
    let r = jaumann_rate(s, d, w, g);
    std::array::from_fn(|a| std::array::from_fn(|b| s[a][b] + dt * r[a][b]))
}

/// Returns a trial deviator to the yield surface of flow stress `sigma_y` (Pa) with shear
/// modulus `g` (Pa): (deviator, plastic strain increment).
pub fn radial_return(s: T3, sigma_y: f64, g: f64) -> (T3, f64) {
    let q = von_mises(&s);
    if q <= sigma_y || q == 0.0 {
        return (s, 0.0);
    }
    let k = sigma_y.max(0.0) / q;
    (
        s.map(|r| r.map(|v| v * k)),
        (q - sigma_y.max(0.0)) / (3.0 * g),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigid_rotation_turns_the_stress_without_changing_its_magnitude() {
        // Spin about z at ω (W_xy = −ω/2·2 …): a uniaxial deviator rotates, its von Mises
        // norm is kept to second order in ω Δt per step.
        let s0 = [[2e8, 0.0, 0.0], [0.0, -1e8, 0.0], [0.0, 0.0, -1e8]];
        let omega = 1e6;
        let w = [[0.0, -omega, 0.0], [omega, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let mut s = s0;
        let dt = 1e-10;
        for _ in 0..1000 {
            s = trial(&s, &[[0.0; 3]; 3], &w, 46e9, dt);
        }
        // Rotated by ω t = 0.1 rad.
        assert!((von_mises(&s) / von_mises(&s0) - 1.0).abs() < 1e-4);
        assert!(s[0][1].abs() > 1e7, "{s:?}");
    }

    #[test]
    fn a_stress_inside_the_surface_is_left_alone_and_one_outside_lands_on_it() {
        let s = [[1e8, 0.0, 0.0], [0.0, -5e7, 0.0], [0.0, 0.0, -5e7]];
        assert_eq!(radial_return(s, 2e8, 46e9), (s, 0.0));
        let (r, de) = radial_return(s, 1e8, 46e9);
        assert!((von_mises(&r) - 1e8).abs() < 1e-6 && de > 0.0);
    }
}
