//! The update of one grain over a step.
//!
//! With drag relaxation time τ_p (slip-dependent, evaluated at the start of the step),
//! the other forces F and the effective mass m_eff (m, plus C_VM ρ_f V with added mass),
//!
//! du_p/dt = (m / m_eff)(u_f − u_p)/τ_p + F / m_eff = (u_f − u_p)/τ′ + a,  τ′ = τ_p m_eff / m,
//!
//! is integrated exactly over the step for fixed u_f, τ′ and a:
//! u(t + Δt) = u* + (u − u*) e^{−Δt/τ′}, u* = u_f + a τ′, and the position with the
//! matching integral. The update is stable for any Δt/τ′ (a grain far smaller than the
//! step simply reaches its local terminal slip), so small, stiff grains never force the
//! step down; it is exact for a grain relaxing at constant τ (the Stokes regime).

// Component loops index position, velocity and acceleration together.
#![allow(clippy::needless_range_loop)]

use super::Fluid;
use super::drag::HaiderLevenspiel;
use super::forces::{ForceSet, norm, other_forces};
use crate::flow::FlowSample;

/// One grain's state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grain {
    /// Position, m.
    pub x: [f64; 3],
    /// Velocity, m/s.
    pub u: [f64; 3],
    /// Volume-equivalent diameter, m.
    pub diameter: f64,
    /// Density, kg/m³.
    pub density: f64,
}

impl Grain {
    /// Volume, m³.
    pub fn volume(&self) -> f64 {
        std::f64::consts::FRAC_PI_6 * self.diameter.powi(3)
    }

    /// Mass, kg.
    pub fn mass(&self) -> f64 {
        self.density * self.volume()
    }
}

/// What a step reports besides the new state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Particle Reynolds number at the start of the step.
    pub reynolds: f64,
    /// Drag relaxation time τ_p at the start of the step, s (infinite without drag).
    pub relaxation_time: f64,
}

/// Advances `g` by `dt` (s) in the flow `f` sampled at its position.
pub fn step(
    g: &mut Grain,
    f: &FlowSample,
    set: &ForceSet,
    drag: &HaiderLevenspiel,
    fluid: &Fluid,
    dt: f64,
) -> StepInfo {
    let slip = [
        f.velocity[0] - g.u[0],
        f.velocity[1] - g.u[1],
        f.velocity[2] - g.u[2],
    ];
    let s = norm(slip);
    let re = fluid.density * s * g.diameter / fluid.viscosity;
    let vol = g.volume();
    let (force, m_eff) = other_forces(
        set,
        fluid,
        g.density,
        vol,
        g.diameter,
        slip,
        f.acceleration,
        f.vorticity,
        re,
    );
    let m = g.density * vol;
    let a = force.map(|fi| fi / m_eff);
    if !set.drag {
        for i in 0..3 {
            g.x[i] += g.u[i] * dt + 0.5 * a[i] * dt * dt;
            g.u[i] += a[i] * dt;
        }
        return StepInfo {
            reynolds: re,
            relaxation_time: f64::INFINITY,
        };
    }
    let tau_p = drag.relaxation_time(g.density, g.diameter, s, fluid.density, fluid.viscosity);
    let tau = tau_p * m_eff / m;
    let decay = (-dt / tau).exp();
    // ∫₀^Δt e^{−s/τ} ds = τ (1 − e^{−Δt/τ}), computed without cancellation.
    let integral = -tau * (-dt / tau).exp_m1();
    for i in 0..3 {
        let target = f.velocity[i] + a[i] * tau;
        let dev = g.u[i] - target;
        g.x[i] += target * dt + dev * integral;
        g.u[i] = target + dev * decay;
    }
    StepInfo {
        reynolds: re,
        relaxation_time: tau_p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flow::{FlowField, Uniform};

    fn grain(d: f64) -> Grain {
        Grain {
            x: [0.0; 3],
            u: [0.0; 3],
            diameter: d,
            density: 2650.0,
        }
    }

    #[test]
    fn drag_relaxation_in_uniform_flow_matches_the_analytic_solution() {
        // A 2 µm grain in a 0.1 mm/s stream: Re ≈ 2e-4, Stokes drag, u(t) = U (1 − e^{−t/τ}),
        // x(t) = U (t − τ (1 − e^{−t/τ})). Within 0.1 % of U (the Haider–Levenspiel
        // correction A Re^B to Stokes is 7e-4 at this Re), whatever the step, even 10 τ.
        let water = Fluid::builtin("water").unwrap();
        let hl = HaiderLevenspiel::new(1.0);
        let set = ForceSet::from_names(["drag"]).unwrap();
        let flow = Uniform {
            velocity: [1e-4, 0.0, 0.0],
        };
        let d = 2e-6;
        let tau = 2650.0 * d * d / (18.0 * water.viscosity);
        for steps_per_tau in [0.1, 1.0, 20.0] {
            let mut g = grain(d);
            let dt = tau / steps_per_tau;
            let mut t = 0.0;
            while t < 5.0 * tau {
                let here = flow.sample(g.x, t);
                step(&mut g, &here, &set, &hl, &water, dt);
                t += dt;
                let u = 1e-4 * (1.0 - (-t / tau).exp());
                let x = 1e-4 * (t - tau * (1.0 - (-t / tau).exp()));
                assert!(
                    (g.u[0] - u).abs() <= 1e-3 * 1e-4,
                    "dt = τ/{steps_per_tau}, t {t}: {} vs {u}",
                    g.u[0]
                );
                assert!((g.x[0] - x).abs() <= 1e-3 * 1e-4 * t, "x {} vs {x}", g.x[0]);
            }
        }
    }

    #[test]
    fn a_stiff_grain_stays_stable_with_a_step_far_above_its_relaxation_time() {
        let water = Fluid::builtin("water").unwrap();
        let hl = HaiderLevenspiel::new(0.8);
        let set = ForceSet::all();
        let flow = Uniform {
            velocity: [2.0, 0.0, 0.0],
        };
        let mut g = grain(1e-6);
        let tau = 2650.0 * 1e-12 / (18.0 * water.viscosity);
        for i in 0..1000 {
            let here = flow.sample(g.x, 0.0);
            step(&mut g, &here, &set, &hl, &water, 1e4 * tau);
            assert!(g.u.iter().all(|v| v.is_finite()), "step {i}: {:?}", g.u);
        }
        assert!((g.u[0] - 2.0).abs() < 1e-9, "{:?}", g.u);
    }

    #[test]
    fn without_drag_a_falling_grain_follows_the_reduced_gravity() {
        let water = Fluid::builtin("water").unwrap();
        let hl = HaiderLevenspiel::new(1.0);
        let set = ForceSet::from_names(["gravity", "buoyancy", "added-mass"]).unwrap();
        let mut g = grain(1e-4);
        let f = FlowSample::default();
        for _ in 0..100 {
            step(&mut g, &f, &set, &hl, &water, 1e-3);
        }
        let a = -(2650.0 - 998.2) / (2650.0 + 0.5 * 998.2) * super::super::G0;
        assert!((g.u[2] / (a * 0.1) - 1.0).abs() < 1e-12);
        assert!((g.x[2] / (0.5 * a * 0.01) - 1.0).abs() < 1e-12);
    }
}
