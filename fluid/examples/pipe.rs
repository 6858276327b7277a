//! Fully developed pipe flow on a periodic cell, turbulent (k–ε, standard wall function)
//! against the log law and Blasius/Colebrook, or `--laminar` against 64/Re (8 per radius:
//! about 30 s; README "Fully developed pipe flow"):
//! `cargo run --release -p fluid --example pipe -- --per-radius N [--laminar] [--speed U]
//! [--radius R] [--length L] [--sound S] [--start power|uniform] [--window W] [--end E]
//! [--tolerance T] [--velocity-jump consistent|reconstructed|raw] [--viscous
//! laplacian|stress] [--motion along|fluid|fixed] [--interface exact|mean]
//! [--velocity-diffusion K] [--wall-normal plane|interactions] [--limit-jump minmod|none]
//! [--csv F]`.

use anyhow::{Context, Result, bail};
use fluid::axisym::pipe::{PipeSpec, PipeStart, run};
use fluid::axisym::solver::{InterfaceVelocity, Motion, VelocityJump, Viscous};

fn main() -> Result<()> {
    let mut spec = PipeSpec::default();
    let mut csv: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().with_context(|| format!("{flag} needs a value"));
        let number = |v: String| -> Result<f64> {
            v.parse()
                .with_context(|| format!("{flag} {v}: not a number"))
        };
        match flag.as_str() {
            "--per-radius" => {
                let v = value()?;
                spec.per_radius = v.parse().with_context(|| format!("--per-radius {v}"))?;
            }
            "--length" => {
                let v = value()?;
                spec.length = v.parse().with_context(|| format!("--length {v}"))?;
            }
            "--speed" => spec.bulk_speed = number(value()?)?,
            "--radius" => spec.radius = number(value()?)?,
            "--velocity-diffusion" => spec.velocity_diffusion = number(value()?)?,
            "--sound" => spec.sound_over_speed = number(value()?)?,
            "--window" => spec.window = number(value()?)?,
            "--end" => spec.end = number(value()?)?,
            "--tolerance" => spec.tolerance = number(value()?)?,
            "--start" => {
                spec.start = match value()?.as_str() {
                    "power" => PipeStart::PowerLaw,
                    "uniform" => PipeStart::Uniform,
                    other => bail!("--start {other}: power or uniform"),
                }
            }
            "--laminar" => spec.turbulence = None,
            "--velocity-jump" => {
                spec.velocity_jump = match value()?.as_str() {
                    "reconstructed" => VelocityJump::Reconstructed,
                    "consistent" => VelocityJump::Consistent,
                    "raw" => VelocityJump::Raw,
                    other => bail!("--velocity-jump {other}: reconstructed, consistent or raw"),
                }
            }
            "--viscous" => {
                spec.viscous = match value()?.as_str() {
                    "stress" => Viscous::Stress,
                    "laplacian" => Viscous::Laplacian,
                    other => bail!("--viscous {other}: stress or laplacian"),
                }
            }
            "--motion" => {
                spec.motion = match value()?.as_str() {
                    "fluid" => Motion::Fluid,
                    "along" => Motion::Along(1),
                    "fixed" => Motion::Fixed,
                    other => bail!("--motion {other}: fluid, along or fixed"),
                }
            }
            "--wall-normal" => {
                spec.plane_wall = match value()?.as_str() {
                    "plane" => true,
                    "interactions" => false,
                    other => bail!("--wall-normal {other}: plane or interactions"),
                }
            }
            "--limit-jump" => {
                spec.limit_jump = match value()?.as_str() {
                    "minmod" => true,
                    "none" => false,
                    other => bail!("--limit-jump {other}: minmod or none"),
                }
            }
            "--interface" => {
                spec.interface_velocity = match value()?.as_str() {
                    "mean" => InterfaceVelocity::Mean,
                    "exact" => InterfaceVelocity::Exact,
                    other => bail!("--interface {other}: mean or exact"),
                }
            }
            "--csv" => csv = Some(value()?),
            other => bail!("unknown flag {other}"),
        }
    }
    let r = run(&spec, |t, wall, drive| {
        eprintln!("t = {t:7.1} R/U_b: wall shear {wall:.3} Pa (drive {drive:.3} Pa)");
    })?;
    if spec.turbulence.is_none() {
        println!(
            "laminar: f {:.5} against Hagen-Poiseuille's 64/Re {:.5} ({:+.2} %)",
            r.friction_factor,
            64.0 / r.reynolds,
            100.0 * (r.friction_factor * r.reynolds / 64.0 - 1.0)
        );
    }
    println!(
        "Re {:.0}, Re_tau {:.0}; wall shear {:.3} Pa (drive {:.3}); f {:.5} against Blasius \
         {:.5} ({:+.1} %), Colebrook {:.5} ({:+.1} %); steady at {}; {} fluid of {} \
         particles, {} steps, {:.1} s",
        r.reynolds,
        r.reynolds_tau,
        r.wall_shear,
        r.drive_shear,
        r.friction_factor,
        r.blasius,
        100.0 * (r.friction_factor / r.blasius - 1.0),
        r.colebrook,
        100.0 * (r.friction_factor / r.colebrook - 1.0),
        r.steady_at
            .map_or("never".to_string(), |t| format!("{t:.0} R/U_b")),
        r.fluid_particles,
        r.particles,
        r.steps,
        r.wall_time_s
    );
    println!("  y (m)        y+      u (m/s)   u+      log law  error   k (m2/s2)  eps (m2/s3)");
    for s in &r.rows {
        println!(
            "  {:.4e}  {:7.1}  {:7.3}  {:7.3}  {:7.3}  {:+6.1} %  {:.3e}  {:.3e}",
            s.y,
            s.y_plus,
            s.u,
            s.u_plus,
            s.log_law,
            100.0 * (s.u_plus / s.log_law - 1.0),
            s.k,
            s.epsilon
        );
    }
    if let Some(path) = csv {
        let mut text =
            String::from("y_m,y_plus,u_m_per_s,u_plus,log_law,k_m2_per_s2,epsilon_m2_per_s3\n");
        for s in &r.rows {
            text += &format!(
                "{:e},{},{},{},{},{:e},{:e}\n",
                s.y, s.y_plus, s.u, s.u_plus, s.log_law, s.k, s.epsilon
            );
        }
        std::fs::write(&path, text).with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}
