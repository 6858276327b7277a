//! Martin & Moyce's dam break (n² = 2) in the plane, the front printed against their
//! measurements (the module `fluid::axisym::dam_break` gives the set-up):
//!
//! `cargo run --release -p fluid --example dam_break -- [--per-width N] [--width M]
//! [--end T] [--shift X] [--surface-shift full|tangential] [--sound X]
//! [--pressure-floor PA] [--velocity-jump reconstructed|consistent|raw]
//! [--wall-flux mirror|particle] [--interface mean|exact]
//! [--csv FILE] [--snapshot FILE]`
//!
//! `--per-width N`: particles across the column (default 20); `--width M`: the column's
//! width a (default 0.05715 m, Martin & Moyce's 2.25 in; 0.028575 compares with their
//! 1.125 in series); `--end T`: the run's end in T = t √(2g/a) (default 4); `--shift X`,
//! `--sound X`: the particle correction and the sound speed over Ritter's 2√(gH) (defaults
//! 0 and 10); `--interface`: the ALE interfaces' velocity (default mean); `--csv FILE`: the
//! front and the water's energies at every step; `--snapshot FILE`: the fluid particles
//! near the end (within 50 steps) as CSV.

use std::io::Write;

use anyhow::{Context, Result, bail};
use fluid::axisym::dam_break::{DamBreakSpec, run};
use fluid::axisym::solver::{InterfaceVelocity, Kind, SurfaceShift, VelocityJump, WallFlux};

fn main() -> Result<()> {
    let mut spec = DamBreakSpec::default();
    let mut csv: Option<std::path::PathBuf> = None;
    let mut snapshot: Option<std::path::PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = |name: &str| -> Result<String> {
            args.next().with_context(|| format!("{name} needs a value"))
        };
        let mut number = |name: &str| -> Result<f64> {
            let v = value(name)?;
            v.parse()
                .with_context(|| format!("{name} {v:?}: not a number"))
        };
        match flag.as_str() {
            "--per-width" => {
                let v = value("--per-width")?;
                spec.per_width = v
                    .parse()
                    .with_context(|| format!("--per-width {v:?}: not a whole number"))?;
            }
            "--width" => spec.width = number("--width")?,
            "--end" => spec.end_time_scaled = number("--end")?,
            "--shift" => spec.shift_over_front = number("--shift")?,
            "--pressure-floor" => spec.pressure_floor = number("--pressure-floor")?,
            "--sound" => spec.sound_over_front = number("--sound")?,
            "--velocity-jump" => {
                spec.velocity_jump = match value("--velocity-jump")?.as_str() {
                    "reconstructed" => VelocityJump::Reconstructed,
                    "consistent" => VelocityJump::Consistent,
                    "raw" => VelocityJump::Raw,
                    v => bail!("--velocity-jump {v:?}: reconstructed or raw"),
                }
            }
            "--wall-flux" => {
                spec.wall_flux = match value("--wall-flux")?.as_str() {
                    "mirror" => WallFlux::Mirror,
                    "particle" => WallFlux::Particle,
                    v => bail!("--wall-flux {v:?}: mirror or particle"),
                }
            }
            "--surface-shift" => {
                spec.surface_shift = match value("--surface-shift")?.as_str() {
                    "full" => SurfaceShift::Full,
                    "tangential" => SurfaceShift::Tangential,
                    v => bail!("--surface-shift {v:?}: full or tangential"),
                }
            }
            "--interface" => {
                spec.interface_velocity = match value("--interface")?.as_str() {
                    "mean" => InterfaceVelocity::Mean,
                    "exact" => InterfaceVelocity::Exact,
                    v => bail!("--interface {v:?}: mean or exact"),
                }
            }
            "--csv" => csv = Some(value("--csv")?.into()),
            "--snapshot" => snapshot = Some(value("--snapshot")?.into()),
            other => bail!("unknown flag {other:?} (see the example's doc)"),
        }
    }
    let mut last: Vec<[f64; 6]> = Vec::new();
    let physics = spec.physics();
    let every = if snapshot.is_some() { 50 } else { 0 };
    let report = run(&spec, every, |c| {
        if let Ok(f) = c.fields(&physics) {
            last = (0..c.x.len())
                .filter(|&i| c.kind[i] == Kind::Fluid)
                .map(|i| [c.x[i][0], c.x[i][1], f.u[i][0], f.u[i][1], f.p[i], c.time])
                .collect();
        }
    })
    .context("dam break")?;
    if let Some(path) = snapshot {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?,
        );
        writeln!(f, "x_m,y_m,u_m_s,v_m_s,p_pa,t_s")?;
        for r in &last {
            writeln!(f, "{},{},{},{},{},{}", r[0], r[1], r[2], r[3], r[4], r[5])?;
        }
        f.flush()?;
    }
    println!(
        "dam break a = {} m, n² = {}, {} across: {} fluid / {} particles, {} steps, {:.1} s",
        spec.width,
        spec.height_over_width,
        spec.per_width,
        report.fluid_particles,
        report.particles,
        report.steps,
        report.wall_time_s
    );
    println!(
        "against Martin & Moyce (a = {} m):\n     T   Z measured  Z computed  ratio",
        report.data_width
    );
    for p in &report.against {
        println!(
            "{:6.3}  {:10.3}  {:10.3}  {:5.3}",
            p.time_scaled,
            p.measured,
            p.computed,
            p.computed / p.measured
        );
    }
    println!(
        "residual height at the back wall {:.3} H at T = {:.2}; fluid mass change {:.1e}",
        report.residual_height,
        report.history.last().map_or(0.0, |s| s.time_scaled),
        report.mass_change
    );
    if let Some(s) = report.history.last().filter(|s| s.released > 0.0) {
        println!(
            "energy at T = {:.2}: kinetic {:.4} J/m of {:.4} J/m released ({:.1} % \
             dissipated); largest excess of kinetic over released {:.2} % of it",
            s.time_scaled,
            s.kinetic,
            s.released,
            100.0 * (1.0 - s.kinetic / s.released),
            100.0 * report.energy_excess
        );
    }
    if let Some(path) = csv {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?,
        );
        writeln!(f, "T,Z,kinetic_j_per_m,potential_released_j_per_m")?;
        for s in &report.history {
            writeln!(
                f,
                "{},{},{},{}",
                s.time_scaled, s.front, s.kinetic, s.released
            )?;
        }
        f.flush()?;
    }
    Ok(())
}
