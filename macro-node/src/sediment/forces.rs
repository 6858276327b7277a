//! The force modules besides drag (physics.md §6.2, §6.3), as accelerations or forces on
//! one grain. Which ones act is a [`ForceSet`] (the scene's `forces = [...]`).

use super::{Fluid, G0};

/// Added-mass coefficient of an isolated sphere (inviscid), dimensionless.
pub const C_VM: f64 = 0.5;

/// The forces a scene switches on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct ForceSet {
    /// Haider–Levenspiel drag.
    pub drag: bool,
    /// Pressure gradient ρ_f V Du_f/Dt (dynamic part).
    pub pressure_gradient: bool,
    /// Added (virtual) mass, C_VM = 0.5.
    pub added_mass: bool,
    /// Saffman–Mei shear lift.
    pub lift: bool,
    /// Buoyancy −ρ_f V g (the hydrostatic pressure force).
    pub buoyancy: bool,
    /// Gravity m g.
    pub gravity: bool,
}

/// A force name the scene may list.
pub const FORCE_NAMES: &[&str] = &[
    "drag",
    "pressure-gradient",
    "added-mass",
    "lift",
    "buoyancy",
    "gravity",
];

impl ForceSet {
    /// Every force.
    pub fn all() -> Self {
        Self {
            drag: true,
            pressure_gradient: true,
            added_mass: true,
            lift: true,
            buoyancy: true,
            gravity: true,
        }
    }

    /// From scene names; an unknown name is an error naming it and the known ones.
    pub fn from_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Self, String> {
        let mut f = Self::default();
        for n in names {
            match n {
                "drag" => f.drag = true,
                "pressure-gradient" => f.pressure_gradient = true,
                "added-mass" => f.added_mass = true,
                "lift" => f.lift = true,
                "buoyancy" => f.buoyancy = true,
                "gravity" => f.gravity = true,
                _ => {
                    return Err(format!(
                        "unknown force {n:?} (known: {})",
                        FORCE_NAMES.join(", ")
                    ));
                }
            }
        }
        Ok(f)
    }
}

/// Saffman–Mei lift coefficient C_l at particle Reynolds number `re` and shear Reynolds
/// number `re_w` = ρ_f |ω| d² / µ (OpenFOAM's `SaffmanMeiLiftForce`), so that
/// F_L = V_p ρ_f C_l (u_f − u_p) × ω. Zero without shear.
///
/// ```
/// // physics.md §6.2 check: Re = 10, Re_ω = 1 → C_l = 1.279.
/// let cl = macro_node::sediment::forces::saffman_mei_cl(10.0, 1.0);
/// assert!((cl - 1.279).abs() < 1e-3, "{cl}");
/// ```
pub fn saffman_mei_cl(re: f64, re_w: f64) -> f64 {
    if re_w <= 0.0 || re <= 0.0 {
        return 0.0;
    }
    let beta = 0.5 * re_w / re;
    let alpha = 0.3314 * beta.sqrt();
    let f = (1.0 - alpha) * (-0.1 * re).exp() + alpha;
    let cld = if re < 40.0 {
        6.46 * f
    } else {
        6.46 * 0.0524 * (beta * re).sqrt()
    };
    3.0 * cld / (2.0 * std::f64::consts::PI * re_w.sqrt())
}

/// Cross product.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Gravity pointing along −z, m/s².
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -G0];

/// The non-drag force on a grain of volume `vol` (m³) and density `rho_p` (kg/m³), N, and
/// the effective inertial mass (kg) the grain's acceleration divides by (its mass, plus
/// C_VM ρ_f V with added mass). `slip` is u_f − u_p (m/s), `dufdt` the fluid's Du_f/Dt
/// (m/s², without hydrostatics), `vorticity` ∇ × u_f (1/s), `re` the particle Reynolds
/// number, `d` the diameter (m).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn other_forces(
    set: &ForceSet,
    fluid: &Fluid,
    rho_p: f64,
    vol: f64,
    d: f64,
    slip: [f64; 3],
    dufdt: [f64; 3],
    vorticity: [f64; 3],
    re: f64,
) -> ([f64; 3], f64) {
    let m = rho_p * vol;
    let mf = fluid.density * vol;
    let mut f = [0.0f64; 3];
    let mut m_eff = m;
    if set.gravity {
        for (fi, g) in f.iter_mut().zip(GRAVITY) {
            *fi += m * g;
        }
    }
    if set.buoyancy {
        for (fi, g) in f.iter_mut().zip(GRAVITY) {
            *fi -= mf * g;
        }
    }
    if set.pressure_gradient {
        for (fi, a) in f.iter_mut().zip(dufdt) {
            *fi += mf * a;
        }
    }
    if set.added_mass {
        // C ρ_f V (Du_f/Dt − du_p/dt): the du_p/dt part moves to the inertia.
        for (fi, a) in f.iter_mut().zip(dufdt) {
            *fi += C_VM * mf * a;
        }
        m_eff += C_VM * mf;
    }
    if set.lift {
        let w = norm(vorticity);
        if w > 0.0 {
            let re_w = fluid.density * w * d * d / fluid.viscosity;
            let cl = saffman_mei_cl(re, re_w);
            let l = cross(slip, vorticity);
            for (fi, li) in f.iter_mut().zip(l) {
                *fi += mf * cl * li;
            }
        }
    }
    (f, m_eff)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_unknown_ones_are_named() {
        let f = ForceSet::from_names(["drag", "gravity", "buoyancy"]).unwrap();
        assert!(f.drag && f.gravity && f.buoyancy && !f.lift && !f.added_mass);
        let e = ForceSet::from_names(["drag", "magnus"]).unwrap_err();
        assert!(e.contains("magnus") && e.contains("lift"), "{e}");
    }

    #[test]
    fn gravity_and_buoyancy_add_up_to_the_reduced_weight_once() {
        let water = Fluid::builtin("water").unwrap();
        let vol = 1e-12;
        let (f, m_eff) = other_forces(
            &ForceSet::from_names(["gravity", "buoyancy", "pressure-gradient"]).unwrap(),
            &water,
            2650.0,
            vol,
            1e-4,
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            0.0,
        );
        // Still fluid: the pressure-gradient force is zero (Du_f/Dt = 0), buoyancy counted once.
        assert!((f[2] + (2650.0 - 998.2) * vol * G0).abs() < 1e-18);
        assert_eq!(m_eff, 2650.0 * vol);
        let (_, m_eff) = other_forces(
            &ForceSet::from_names(["added-mass"]).unwrap(),
            &water,
            2650.0,
            vol,
            1e-4,
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            0.0,
        );
        assert!((m_eff - (2650.0 + 0.5 * 998.2) * vol).abs() < 1e-20);
    }

    #[test]
    fn lift_is_perpendicular_to_slip_and_vorticity() {
        let water = Fluid::builtin("water").unwrap();
        let (f, _) = other_forces(
            &ForceSet::from_names(["lift"]).unwrap(),
            &water,
            2650.0,
            1e-12,
            1e-4,
            [0.1, 0.0, 0.0],
            [0.0; 3],
            [0.0, 0.0, 100.0],
            10.0,
        );
        assert!(
            f[0].abs() < 1e-30 && f[2].abs() < 1e-30 && f[1] < 0.0,
            "{f:?}"
        );
    }
}
