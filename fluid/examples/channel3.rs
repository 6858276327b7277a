//! Fully developed channel flow in 3-D on a cell periodic along x and y, turbulent (k–ε,
//! standard wall function) against the log law and Dean's friction, or `--laminar`
//! against plane Poiseuille's 96/Re (README "Fully developed channel flow in 3-D"):
//! `cargo run --release -p fluid --example channel3 -- --per-height N [--laminar]
//! [--speed U] [--half-height H] [--nu NU] [--width W] [--kernel cube|sphere] [--sound S]
//! [--window W] [--end E] [--tolerance T] [--velocity-jump consistent|reconstructed|raw]
//! [--viscous laplacian|stress] [--motion along|fluid] [--interface exact|mean] [--shift S]
//! [--velocity-diffusion K] [--cfl C] [--wall-normal plane|interactions]
//! [--limit-jump minmod|none] [--csv F]`
//! (`--shift`: the particle-velocity correction's speed over U_b; `--wall-normal`: the
//! wall's normal its plane's, the default, or Σ Γ_ij over the wall neighbours).

use anyhow::{Context, Result, bail};
use fluid::three::Method;
use fluid::three::channel::{ChannelSpec, run};
use fluid::three::solver::{InterfaceVelocity, Kernel, Motion, VelocityJump, Viscous};

fn main() -> Result<()> {
    let mut spec = ChannelSpec::default();
    let mut csv: Option<String> = None;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || args.next().with_context(|| format!("{flag} needs a value"));
        let number = |v: String| -> Result<f64> {
            v.parse()
                .with_context(|| format!("{flag} {v}: not a number"))
        };
        let count = |v: String| -> Result<usize> {
            v.parse()
                .with_context(|| format!("{flag} {v}: not a whole number"))
        };
        match flag.as_str() {
            "--per-height" => spec.per_height = count(value()?)?,
            "--width" => spec.width = count(value()?)?,
            "--speed" => spec.bulk_speed = number(value()?)?,
            "--half-height" => spec.half_height = number(value()?)?,
            "--nu" => spec.nu = number(value()?)?,
            "--velocity-diffusion" => spec.velocity_diffusion = number(value()?)?,
            "--sound" => spec.sound_over_speed = number(value()?)?,
            "--cfl" => spec.cfl = number(value()?)?,
            "--shift" => spec.shift_over_speed = number(value()?)?,
            "--window" => spec.window = number(value()?)?,
            "--end" => spec.end = number(value()?)?,
            "--tolerance" => spec.tolerance = number(value()?)?,
            "--laminar" => spec.turbulence = None,
            "--kernel" => {
                spec.kernel = match value()?.as_str() {
                    "cube" => Kernel::Cube,
                    "sphere" => Kernel::Sphere(Method::Exact),
                    other => bail!("--kernel {other}: cube or sphere"),
                }
            }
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
                    "along" => Motion::Along(0),
                    other => bail!("--motion {other}: fluid or along"),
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
                    "exact" => InterfaceVelocity::Exact,
                    "mean" => InterfaceVelocity::Mean,
                    other => bail!("--interface {other}: exact or mean"),
                }
            }
            "--csv" => csv = Some(value()?),
            other => bail!("unknown flag {other}"),
        }
    }
    let r = run(&spec, |w| {
        eprintln!(
            "t = {:7.1} H/U_b: wall shear {:.4} Pa (drive {:.4} Pa), density {:.5}–{:.5} ρ0, \
             the wall row's {:.5}",
            w.end,
            w.wall_shear,
            w.drive_shear,
            w.density_range[0],
            w.density_range[1],
            w.wall_row_density
        );
    })?;
    println!(
        "Re {:.0} (4H), Re_tau {:.0}; wall shear {:.4} Pa (drive {:.4}); f {:.5}: laminar \
         96/Re {:.5} ({:+.2} %), Dean {:.5} ({:+.1} %), Blasius on 4H {:.5} ({:+.1} %); \
         steady at {}; {} fluid of {} particles, {} steps, {:.1} s",
        r.reynolds,
        r.reynolds_tau,
        r.wall_shear,
        r.drive_shear,
        r.friction_factor,
        r.laminar,
        100.0 * (r.friction_factor / r.laminar - 1.0),
        r.dean,
        100.0 * (r.friction_factor / r.dean - 1.0),
        r.blasius,
        100.0 * (r.friction_factor / r.blasius - 1.0),
        r.steady_at
            .map_or("never".to_string(), |t| format!("{t:.0} H/U_b")),
        r.fluid_particles,
        r.particles,
        r.steps,
        r.wall_time_s
    );
    println!(
        "  y (m)        y+      u (m/s)   u+      log law  error    Poiseuille  error    \
         k (m2/s2)  eps (m2/s3)"
    );
    for s in &r.rows {
        println!(
            "  {:.4e}  {:7.1}  {:7.4}  {:7.3}  {:7.3}  {:+6.1} %  {:8.4}  {:+6.2} %  {:.3e}  {:.3e}",
            s.y,
            s.y_plus,
            s.u,
            s.u_plus,
            s.log_law,
            100.0 * (s.u_plus / s.log_law - 1.0),
            s.poiseuille,
            100.0 * (s.u / s.poiseuille - 1.0),
            s.k,
            s.epsilon
        );
    }
    if let Some(path) = csv {
        let mut text = String::from(
            "y_m,y_plus,u_m_per_s,u_plus,log_law,poiseuille_m_per_s,k_m2_per_s2,epsilon_m2_per_s3\n",
        );
        for s in &r.rows {
            text += &format!(
                "{:e},{},{},{},{},{},{:e},{:e}\n",
                s.y, s.y_plus, s.u, s.u_plus, s.log_law, s.poiseuille, s.k, s.epsilon
            );
        }
        std::fs::write(&path, text).with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}
