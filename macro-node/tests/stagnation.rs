//! Grains in a planar stagnation-point flow against the plate: with Stokes drag the
//! normal motion is a damped oscillator τ z̈ + ż + a z = 0 (a the strain rate, τ the
//! relaxation time), so point grains reach the wall only above the critical Stokes number
//! St = a τ = 1/4 and then at the oscillator's first zero with its speed there. The grain
//! update, the drag law and the flow field are checked against that analytic solution.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use macro_node::flow::{FlowField, Stagnation};
use macro_node::sediment::Fluid;
use macro_node::sediment::drag::HaiderLevenspiel;
use macro_node::sediment::forces::ForceSet;
use macro_node::sediment::grain::{Grain, step};

/// A viscous, light carrier so that the drag is Stokes (Re ~ 1e-3) and the grain's
/// inertia dominates buoyancy and added mass (both off here).
fn syrup() -> Fluid {
    Fluid {
        name: "test-syrup".into(),
        density: 1.2,
        viscosity: 1.0,
    }
}

/// (time of first arrival at z = 0, normal speed there) of a point grain released at
/// height z0 with the fluid's velocity, or None within `t_max`.
fn arrival(st: f64, z0: f64, steps_per_tau: f64, t_max_taus: f64) -> Option<(f64, f64)> {
    let fluid = syrup();
    let (d, rho) = (1e-3, 2650.0);
    let tau = rho * d * d / (18.0 * fluid.viscosity);
    let flow = Stagnation::inviscid(st / tau);
    let hl = HaiderLevenspiel::new(1.0);
    let set = ForceSet::from_names(["drag"]).unwrap();
    let x0 = [0.0, 0.0, z0];
    let mut g = Grain {
        x: x0,
        u: flow.sample(x0, 0.0).velocity,
        diameter: d,
        density: rho,
    };
    let dt = tau / steps_per_tau;
    let mut t = 0.0;
    while t < t_max_taus * tau {
        let here = flow.sample(g.x, t);
        let z_before = g.x[2];
        let w_before = g.u[2];
        step(&mut g, &here, &set, &hl, &fluid, dt);
        t += dt;
        if g.x[2] <= 0.0 {
            // Linear interpolation inside the step.
            let f = z_before / (z_before - g.x[2]);
            return Some((t - dt + f * dt, -(w_before + f * (g.u[2] - w_before))));
        }
    }
    None
}

/// The analytic arrival (time, speed) of τ z̈ + ż + a z = 0 from z0 with ż(0) = −a z0.
fn analytic(st: f64, z0: f64, tau: f64) -> (f64, f64) {
    let a = st / tau;
    let w = (a / tau - 0.25 / (tau * tau)).sqrt();
    let b = (-a * z0 + z0 / (2.0 * tau)) / w;
    // z = e^{−t/2τ}(z0 cos ωt + b sin ωt) = 0 at the first t > 0.
    let mut t = (-z0).atan2(b) / w;
    if t <= 0.0 {
        t += std::f64::consts::PI / w;
    }
    let e = (-t / (2.0 * tau)).exp();
    let dz = e
        * ((-z0 / (2.0 * tau) + b * w) * (w * t).cos()
            + (-b / (2.0 * tau) - z0 * w) * (w * t).sin());
    (t, -dz)
}

#[test]
fn below_the_critical_stokes_number_nothing_arrives() {
    for st in [0.1, 0.2, 0.24] {
        assert!(arrival(st, 1e-3, 50.0, 200.0).is_none(), "St {st} arrived");
    }
    for st in [0.3, 0.5, 1.0, 4.0] {
        assert!(
            arrival(st, 1e-3, 50.0, 200.0).is_some(),
            "St {st} never arrived"
        );
    }
}

#[test]
fn arrival_time_and_speed_match_the_damped_oscillator() {
    let tau = 2650.0 * 1e-6 / 18.0;
    for st in [0.5, 1.0, 4.0] {
        let (t, v) = arrival(st, 1e-3, 200.0, 200.0).unwrap();
        let (ta, va) = analytic(st, 1e-3, tau);
        // Haider–Levenspiel departs from Stokes by A Re^B ≈ 0.5 % at these Re; the step
        // adds less.
        assert!((t / ta - 1.0).abs() < 0.01, "St {st}: t {t} vs {ta}");
        assert!((v / va - 1.0).abs() < 0.02, "St {st}: v {v} vs {va}");
    }
}
