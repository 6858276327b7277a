//! The FVPM solver's knobs, one set for `micro-node impact`, `run` and `serve`: the same
//! flags, the same checks, and one line that says how a closure was computed (the
//! response's `solver` provenance, kept with every table sample).

use crate::solid::solver::{ContactLaw, Gradient, Numerics, Separation, SolidModel};
use protocol::{MaterialCard, SedimentCard};

/// The solver flags (clap), with the defaults of the studies in the README.
#[derive(Debug, Clone, Copy, PartialEq, clap::Args)]
pub struct SolverArgs {
    /// Velocity gradient: plain (FVPM, under-reads the top layer), consistent (the plain
    /// gradient on interaction vectors corrected to be exact for linear fields at
    /// surfaces too), surface (renormalised where the neighbourhood is not full: surfaces,
    /// crater walls) or renormalised (everywhere).
    #[arg(long, default_value = "plain", value_parser = parse_gradient)]
    pub gradient: Gradient,
    /// What a removed particle leaves: cut (a traction-free void; fragments cut loose are
    /// eroded) or heal (the neighbours fill it: the study of what cutting changes).
    #[arg(long, default_value = "cut", value_parser = parse_separation)]
    pub separation: Separation,
    /// Return the second Heun stage's predictor to the yield surface (a study switch: it
    /// moves the restitution by ~1 % and breaks the energy budget's closure by ~6 %).
    #[arg(long = "stage-return")]
    pub stage_return: bool,
    /// Lax–Friedrichs dissipation coefficient (0 = central fluxes, unstable).
    #[arg(long, default_value_t = 0.2)]
    pub dissipation: f64,
    /// Kernel radius over particle spacing.
    #[arg(long = "kernel-ratio", default_value_t = 1.1)]
    pub kernel_ratio: f64,
    /// Courant number of the step.
    #[arg(long, default_value_t = 0.4)]
    pub cfl: f64,
    /// Penalty stiffness over the Hertz stiffness of a sphere–particle pair.
    #[arg(long = "penalty-stiffness", default_value_t = 10.0)]
    pub penalty_stiffness: f64,
    /// Contact radius of a solid particle over the particle spacing (0.5: the particles'
    /// spheres touch; larger spreads the contact over more particles).
    #[arg(long = "contact-radius", default_value_t = 0.5)]
    pub contact_radius: f64,
    /// Coulomb friction coefficient of the contact (default: the sediment card's).
    #[arg(long)]
    pub friction: Option<f64>,
    /// The sphere may spin (friction torque, moment of inertia 2/5 m R²); default: it
    /// only translates, as in the paper.
    #[arg(long)]
    pub rotation: bool,
    /// No adiabatic or friction heating (isothermal solid).
    #[arg(long = "no-heating")]
    pub no_heating: bool,
}

impl Default for SolverArgs {
    fn default() -> Self {
        let n = Numerics::default();
        Self {
            gradient: n.gradient,
            separation: n.separation,
            stage_return: n.stage_return,
            dissipation: n.dissipation,
            kernel_ratio: n.kernel_ratio,
            cfl: n.cfl,
            penalty_stiffness: 10.0,
            contact_radius: 0.5,
            friction: None,
            rotation: false,
            no_heating: false,
        }
    }
}

fn parse_gradient(s: &str) -> Result<Gradient, String> {
    match s {
        "plain" => Ok(Gradient::Plain),
        "surface" => Ok(Gradient::Surface),
        "consistent" => Ok(Gradient::Consistent),
        "renormalised" | "renormalized" => Ok(Gradient::Renormalised),
        _ => Err(format!("{s:?}: plain, consistent, surface or renormalised")),
    }
}

fn parse_separation(s: &str) -> Result<Separation, String> {
    match s {
        "cut" => Ok(Separation::Cut),
        "heal" => Ok(Separation::Heal),
        _ => Err(format!("{s:?}: cut or heal")),
    }
}

/// A knob outside its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{flag} {value}: must be within {lo}..={hi}")]
pub struct OutOfRange {
    /// The flag.
    pub flag: &'static str,
    /// Its value.
    pub value: f64,
    /// Smallest allowed.
    pub lo: f64,
    /// Largest allowed.
    pub hi: f64,
}

impl SolverArgs {
    /// Checks every knob's range.
    pub fn check(&self) -> Result<(), OutOfRange> {
        for (flag, value, lo, hi) in [
            ("--penalty-stiffness", self.penalty_stiffness, 0.01, 1e4),
            ("--dissipation", self.dissipation, 0.0, 10.0),
            ("--kernel-ratio", self.kernel_ratio, 1.0, 2.0),
            ("--cfl", self.cfl, 0.01, 1.0),
            ("--contact-radius", self.contact_radius, 0.1, 3.0),
            ("--friction", self.friction.unwrap_or(0.0), 0.0, 2.0),
        ] {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(OutOfRange {
                    flag,
                    value,
                    lo,
                    hi,
                });
            }
        }
        Ok(())
    }

    /// The knobs applied to a model (heating), numerics and contact law.
    pub fn apply(
        &self,
        model: &mut SolidModel,
        numerics: &mut Numerics,
        target: &MaterialCard,
        sediment: &SedimentCard,
    ) -> ContactLaw {
        if self.no_heating {
            model.heating = None;
        }
        numerics.gradient = self.gradient;
        numerics.separation = self.separation;
        numerics.stage_return = self.stage_return;
        numerics.dissipation = self.dissipation;
        numerics.kernel_ratio = self.kernel_ratio;
        numerics.cfl = self.cfl;
        let base = ContactLaw::rigid(target, sediment);
        ContactLaw {
            stiffness: self.penalty_stiffness,
            particle_radius: self.contact_radius,
            friction: self.friction.unwrap_or(base.friction),
            rotation: self.rotation,
            ..base
        }
    }

    /// One line naming every knob's value, e.g. `gradient=surface separation=cut …`.
    pub fn describe(&self, friction: f64) -> String {
        format!(
            "gradient={} separation={} stage-return={} dissipation={} kernel-ratio={} cfl={} penalty-stiffness={} contact-radius={} friction={} rotation={} heating={}",
            self.gradient.name(),
            self.separation.name(),
            if self.stage_return { "on" } else { "off" },
            self.dissipation,
            self.kernel_ratio,
            self.cfl,
            self.penalty_stiffness,
            self.contact_radius,
            friction,
            if self.rotation { "on" } else { "off" },
            if self.no_heating { "off" } else { "on" },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_solvers_and_a_bad_knob_is_named() {
        let a = SolverArgs::default();
        let target = MaterialCard::builtin("copper-c1020").unwrap();
        let sediment = SedimentCard::builtin("silica").unwrap();
        let (mut model, mut numerics) = (SolidModel::of(&target), Numerics::default());
        let c = a.apply(&mut model, &mut numerics, &target, &sediment);
        assert_eq!(numerics, Numerics::default());
        assert_eq!(c, ContactLaw::rigid(&target, &sediment));
        assert_eq!(model, SolidModel::of(&target));
        assert!(
            a.describe(c.friction)
                .starts_with("gradient=plain separation=cut")
        );
        let bad = SolverArgs { cfl: 3.0, ..a };
        assert_eq!(bad.check().unwrap_err().flag, "--cfl");
    }
}
