//! Single-grain probes: what users check settling and rebound with, from the same force
//! modules and grain update the transport uses.
//!
//! `settling`: a grain released at rest in still fluid under gravity, buoyancy, drag and
//! added mass, integrated until its velocity stops changing. The terminal velocity is
//! also solved directly from the force balance ½ ρ_f C_D(Re) (π d²/4) w² = (ρ_p − ρ_f) V g
//! (bisection on w), an independent check of the integration.

use serde::Serialize;

use crate::flow::{FlowField, Still};
use crate::sediment::drag::HaiderLevenspiel;
use crate::sediment::forces::ForceSet;
use crate::sediment::grain::{Grain, step};
use crate::sediment::{Fluid, G0};

/// Settling of one grain.
#[derive(Debug, Clone, Serialize)]
pub struct Settling {
    /// Diameter (volume-equivalent), m.
    pub diameter: f64,
    /// Sphericity, dimensionless.
    pub sphericity: f64,
    /// Grain density, kg/m³.
    pub sediment_density: f64,
    /// Fluid.
    pub fluid: Fluid,
    /// Terminal settling velocity from the time integration, m/s.
    pub terminal_velocity: f64,
    /// Terminal settling velocity from the force balance, m/s.
    pub terminal_velocity_balance: f64,
    /// Stokes settling velocity (ρ_p − ρ_f) g d² / (18 µ), for reference, m/s.
    pub stokes_velocity: f64,
    /// Particle Reynolds number at terminal velocity.
    pub reynolds: f64,
    /// Drag coefficient at terminal velocity.
    pub drag_coefficient: f64,
    /// Drag relaxation time at terminal velocity, s.
    pub relaxation_time: f64,
    /// Time to reach 95 % of the terminal velocity, s.
    pub time_to_95_percent: f64,
    /// Distance fallen by then, m.
    pub distance_to_95_percent: f64,
}

/// Why a probe cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProbeError {
    /// A parameter out of range.
    #[error("{what} = {value}: {why}")]
    Invalid {
        /// Parameter.
        what: &'static str,
        /// Value.
        value: f64,
        /// Requirement.
        why: &'static str,
    },
    /// The grain does not sink (not denser than the fluid).
    #[error("a grain of density {grain} kg/m³ does not sink in a fluid of density {fluid} kg/m³")]
    Buoyant {
        /// Grain density.
        grain: f64,
        /// Fluid density.
        fluid: f64,
    },
}

/// Settling of a grain of `diameter` (m), `sphericity` and density `rho_p` (kg/m³).
pub fn settling(
    diameter: f64,
    sphericity: f64,
    rho_p: f64,
    fluid: &Fluid,
) -> Result<Settling, ProbeError> {
    let check = |what, value: f64, ok: bool, why| {
        if ok {
            Ok(())
        } else {
            Err(ProbeError::Invalid { what, value, why })
        }
    };
    check(
        "diameter",
        diameter,
        diameter.is_finite() && diameter > 0.0,
        "must be finite and > 0 m",
    )?;
    check(
        "sphericity",
        sphericity,
        sphericity.is_finite() && sphericity > 0.0 && sphericity <= 1.0,
        "must lie in (0, 1]",
    )?;
    check(
        "density",
        rho_p,
        rho_p.is_finite() && rho_p > 0.0,
        "must be finite and > 0 kg/m³",
    )?;
    if rho_p <= fluid.density {
        return Err(ProbeError::Buoyant {
            grain: rho_p,
            fluid: fluid.density,
        });
    }
    let hl = HaiderLevenspiel::new(sphericity);
    let vol = std::f64::consts::FRAC_PI_6 * diameter.powi(3);
    let area = std::f64::consts::FRAC_PI_4 * diameter * diameter;
    let weight = (rho_p - fluid.density) * vol * G0;
    let re_of = |w: f64| fluid.density * w * diameter / fluid.viscosity;
    let drag = |w: f64| 0.5 * fluid.density * hl.drag_coefficient(re_of(w)) * area * w * w;
    // Bisection on the monotone drag(w) = weight.
    let stokes = weight / (3.0 * std::f64::consts::PI * fluid.viscosity * diameter);
    let (mut lo, mut hi) = (0.0, stokes.max(1e-9));
    while drag(hi) < weight {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if drag(mid) < weight {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let w_balance = 0.5 * (lo + hi);
    // Time integration from rest.
    let set = ForceSet::from_names([
        "drag",
        "gravity",
        "buoyancy",
        "added-mass",
        "pressure-gradient",
    ])
    .expect("known forces");
    let flow = Still;
    let mut g = Grain {
        x: [0.0; 3],
        u: [0.0; 3],
        diameter,
        density: rho_p,
    };
    let tau0 = hl.relaxation_time(rho_p, diameter, w_balance, fluid.density, fluid.viscosity)
        * (rho_p + 0.5 * fluid.density)
        / rho_p;
    let dt = tau0 / 200.0;
    let (mut t, mut t95, mut x95) = (0.0, f64::NAN, f64::NAN);
    let mut last = f64::INFINITY;
    for _ in 0..2_000_000 {
        let here = flow.sample(g.x, t);
        step(&mut g, &here, &set, &hl, fluid, dt);
        t += dt;
        let w = -g.u[2];
        if t95.is_nan() && w >= 0.95 * w_balance {
            t95 = t;
            x95 = -g.x[2];
        }
        if (w - last).abs() <= 1e-13 * w && t > 20.0 * tau0 {
            break;
        }
        last = w;
    }
    let w = -g.u[2];
    let re = re_of(w);
    Ok(Settling {
        diameter,
        sphericity,
        sediment_density: rho_p,
        fluid: fluid.clone(),
        terminal_velocity: w,
        terminal_velocity_balance: w_balance,
        stokes_velocity: (rho_p - fluid.density) * G0 * diameter * diameter
            / (18.0 * fluid.viscosity),
        reynolds: re,
        drag_coefficient: hl.drag_coefficient(re),
        relaxation_time: hl.relaxation_time(rho_p, diameter, w, fluid.density, fluid.viscosity),
        time_to_95_percent: t95,
        distance_to_95_percent: x95,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_velocity_matches_haider_levenspiel_for_several_sizes_and_shapes() {
        // The integrated terminal velocity satisfies the Haider–Levenspiel force balance
        // within 1 % (here within 1e-6) from Stokes grains to 2 mm, φ from 0.7 to 1.
        let water = Fluid::builtin("water").unwrap();
        for d in [1e-5, 5e-5, 1e-4, 3e-4, 1e-3, 2e-3] {
            for phi in [1.0, 0.9, 0.8, 0.7] {
                let s = settling(d, phi, 2650.0, &water).unwrap();
                let rel = (s.terminal_velocity / s.terminal_velocity_balance - 1.0).abs();
                assert!(
                    rel < 1e-6,
                    "d {d} φ {phi}: {} vs {}",
                    s.terminal_velocity,
                    s.terminal_velocity_balance
                );
                // Balance: drag equals the reduced weight.
                let area = std::f64::consts::FRAC_PI_4 * d * d;
                let drag =
                    0.5 * water.density * s.drag_coefficient * area * s.terminal_velocity.powi(2);
                let weight =
                    (2650.0 - water.density) * std::f64::consts::FRAC_PI_6 * d.powi(3) * G0;
                assert!((drag / weight - 1.0).abs() < 1e-5, "d {d} φ {phi}");
            }
        }
    }

    #[test]
    fn small_grains_settle_at_the_stokes_velocity_and_large_ones_slower() {
        let water = Fluid::builtin("water").unwrap();
        let s = settling(5e-6, 1.0, 2650.0, &water).unwrap();
        assert!(s.reynolds < 1e-3);
        // Haider–Levenspiel departs from Stokes by A Re^B (≈ 0.1 % here).
        assert!(
            (s.terminal_velocity / s.stokes_velocity - 1.0).abs() < 2e-3,
            "{s:?}"
        );
        let big = settling(1e-3, 1.0, 2650.0, &water).unwrap();
        assert!(big.terminal_velocity < 0.5 * big.stokes_velocity);
        // 1 mm quartz sphere in water: about 0.15 m/s (Re ≈ 150).
        assert!(
            (0.12..0.18).contains(&big.terminal_velocity),
            "{}",
            big.terminal_velocity
        );
        // A less spherical grain settles more slowly.
        let flat = settling(1e-3, 0.7, 2650.0, &water).unwrap();
        assert!(flat.terminal_velocity < big.terminal_velocity);
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        let water = Fluid::builtin("water").unwrap();
        assert!(matches!(
            settling(0.0, 1.0, 2650.0, &water),
            Err(ProbeError::Invalid {
                what: "diameter",
                ..
            })
        ));
        assert!(matches!(
            settling(1e-4, 1.5, 2650.0, &water),
            Err(ProbeError::Invalid {
                what: "sphericity",
                ..
            })
        ));
        assert!(matches!(
            settling(1e-4, 1.0, 900.0, &water),
            Err(ProbeError::Buoyant { .. })
        ));
    }
}
