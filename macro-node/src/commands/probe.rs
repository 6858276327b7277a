//! `macro-node probe settling`: one grain settling in still fluid.

use anyhow::{Context, Result};
use clap::Subcommand;
use macro_node::sediment::{BUILTIN_FLUIDS, Fluid};

#[derive(Subcommand)]
pub enum ProbeCmd {
    /// Terminal settling velocity of one grain in still fluid (drag, gravity, buoyancy,
    /// added mass: the transport's own force modules).
    Settling(SettlingArgs),
}

#[derive(clap::Args)]
pub struct SettlingArgs {
    /// Volume-equivalent diameter, m.
    #[arg(long, allow_negative_numbers = true)]
    diameter: f64,
    /// Sphericity φ in (0, 1] (default: the sediment card's).
    #[arg(long, allow_negative_numbers = true)]
    sphericity: Option<f64>,
    /// Sediment card.
    #[arg(long, default_value = "silica")]
    sediment: String,
    /// Fluid.
    #[arg(long, default_value = "water")]
    fluid: String,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: ProbeCmd) -> Result<i32> {
    match cmd {
        ProbeCmd::Settling(a) => settling(a),
    }
}

fn settling(a: SettlingArgs) -> Result<i32> {
    let sed = protocol::SedimentCard::builtin(&a.sediment).with_context(|| {
        format!(
            "unknown sediment card {:?} (built in: {})",
            a.sediment,
            protocol::cards::BUILTIN_SEDIMENTS.join(", ")
        )
    })?;
    let fluid = Fluid::builtin(&a.fluid).with_context(|| {
        format!(
            "unknown fluid {:?} (built in: {})",
            a.fluid,
            BUILTIN_FLUIDS.join(", ")
        )
    })?;
    let phi = a.sphericity.unwrap_or(sed.sphericity);
    protocol::validate_diameter("--diameter", a.diameter)?;
    let s = macro_node::probe::settling(a.diameter, phi, sed.density, &fluid)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "{} grain, {:.1} µm, φ {}: terminal velocity {:.6e} m/s in {} (force balance {:.6e} m/s, Stokes {:.4e} m/s), Re {:.4}, C_D {:.4}, τ_p {:.3e} s, 95 % after {:.3e} s and {:.3e} m",
            sed.name,
            a.diameter * 1e6,
            phi,
            s.terminal_velocity,
            fluid.name,
            s.terminal_velocity_balance,
            s.stokes_velocity,
            s.reynolds,
            s.drag_coefficient,
            s.relaxation_time,
            s.time_to_95_percent,
            s.distance_to_95_percent
        );
    }
    Ok(0)
}
