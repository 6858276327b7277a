//! The paper's impinging jet in the r–z plane, printed against ρQC0, ½ρC0² and the
//! inviscid film r0²/(2r). Its plate force and stagnation pressure are validated, its film
//! at 32 per diameter (the module `fluid::axisym::jet` and the README give what it
//! measured). At 8 per
//! diameter about 3 s, at 16 about 25 s, at 32 about 3.5 min (two threads); each window
//! prints the particles and their mean neighbours:
//!
//! `cargo run --release -p fluid --example jet -- [--per-diameter N] [--unscaled]
//! [--shift X] [--surface-shift tangential|full] [--max-time S] [--tolerance T]
//! [--window W] [--plate-radius M] [--pressure-floor PA] [--wall-flux particle|mirror]
//! [--wall-stop on|off] [--k-epsilon] [--inlet-width nominal|particles] [--pipe N] [--developed]
//! [--velocity-diffusion K] [--velocity-jump reconstructed|consistent|raw] [--interface mean|exact]
//! [--viscous stress|laplacian] [--cfl C]
//! [--snapshots DIR] [--field FILE.vtk]`
//!
//! `--unscaled`: AUSM+-up without its low-Mach scaling; `--shift X`: the particle-velocity
//! correction at X × C0 (default 0.1); `--pressure-floor PA`: the lowest gauge pressure
//! (default 0; `-inf` for none); `--window W`: the steady-state windows in transit times
//! (default 0.25); `--cfl C`: the acoustic CFL number (default 0.25); `--snapshots DIR`: the particles as CSV at every window (with each one's
//! neighbours); `--field
//! FILE.vtk`: the flow averaged over the last window, as VTK (the macro-node's imported
//! axisymmetric field, `U`, `p`, `alpha.water`) and as CSV beside it; `--k-epsilon`: the
//! standard k–ε model with wall functions (default laminar); `--inlet-width particles`:
//! the inlet's columns one spacing apart across r ≤ r0 (the resolved jet a kernel radius
//! less half a spacing wider; default: its edge at r0); `--pipe N`: the inlet at the
//! pipe's power-law profile (1 − r/r0)^(1/N) (default uniform); `--velocity-diffusion K`:
//! AUSM+-up's K_u (default 0.75).

use std::io::Write;

use anyhow::{Context, Result, bail};
use fluid::axisym::jet::{InletProfile, InletWidth, JetSpec, run};
use fluid::axisym::solver::{Cloud, Physics, SurfaceShift, WallFlux};

fn main() -> Result<()> {
    let mut spec = JetSpec {
        per_diameter: 8,
        ..JetSpec::default()
    };
    let (mut max_time, mut tolerance) = (0.01, 0.02);
    let mut snapshots: Option<std::path::PathBuf> = None;
    let mut field: Option<std::path::PathBuf> = None;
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
            "--per-diameter" => {
                let v = value("--per-diameter")?;
                spec.per_diameter = v
                    .parse()
                    .with_context(|| format!("--per-diameter {v:?}: not a whole number"))?;
            }
            "--shift" => spec.shift_over_speed = number("--shift")?,
            "--window" => spec.window_over_transit = number("--window")?,
            "--cfl" => spec.cfl = number("--cfl")?,
            "--plate-radius" => spec.plate_radius = number("--plate-radius")?,
            "--pressure-floor" => spec.pressure_floor = number("--pressure-floor")?,
            "--wall-flux" => {
                spec.wall_flux = match value("--wall-flux")?.as_str() {
                    "particle" => WallFlux::Particle,
                    "mirror" => WallFlux::Mirror,
                    v => bail!("--wall-flux {v:?}: expected particle or mirror"),
                }
            }
            "--surface-shift" => {
                spec.surface_shift = match value("--surface-shift")?.as_str() {
                    "tangential" => SurfaceShift::Tangential,
                    "full" => SurfaceShift::Full,
                    v => bail!("--surface-shift {v:?}: expected tangential or full"),
                }
            }
            "--max-time" => max_time = number("--max-time")?,
            "--tolerance" => tolerance = number("--tolerance")?,
            "--unscaled" => spec.low_mach_scaling = false,
            "--inlet-width" => {
                spec.inlet_width = match value("--inlet-width")?.as_str() {
                    "nominal" => InletWidth::Nominal,
                    "particles" => InletWidth::Particles,
                    v => bail!("--inlet-width {v:?}: expected nominal or particles"),
                }
            }
            "--velocity-diffusion" => spec.velocity_diffusion = number("--velocity-diffusion")?,
            "--interface" => {
                spec.interface_velocity = match value("--interface")?.as_str() {
                    "mean" => fluid::axisym::solver::InterfaceVelocity::Mean,
                    "exact" => fluid::axisym::solver::InterfaceVelocity::Exact,
                    v => bail!("--interface {v:?}: mean or exact"),
                }
            }
            "--viscous" => {
                spec.viscous = match value("--viscous")?.as_str() {
                    "stress" => fluid::axisym::solver::Viscous::Stress,
                    "laplacian" => fluid::axisym::solver::Viscous::Laplacian,
                    v => bail!("--viscous {v:?}: stress or laplacian"),
                }
            }
            "--velocity-jump" => {
                spec.velocity_jump = match value("--velocity-jump")?.as_str() {
                    "reconstructed" => fluid::axisym::solver::VelocityJump::Reconstructed,
                    "consistent" => fluid::axisym::solver::VelocityJump::Consistent,
                    "raw" => fluid::axisym::solver::VelocityJump::Raw,
                    v => bail!("--velocity-jump {v:?}: expected reconstructed or raw"),
                }
            }
            "--pipe" => {
                spec.inlet_profile = InletProfile::Pipe {
                    exponent: number("--pipe")?,
                }
            }
            "--developed" => spec.inlet_profile = InletProfile::Developed,
            "--k-epsilon" => spec.turbulence = Some(fluid::axisym::turbulence::KEpsilon::default()),
            "--wall-stop" => {
                spec.wall_stop = match value("--wall-stop")?.as_str() {
                    "on" => true,
                    "off" => false,
                    v => bail!("--wall-stop {v:?}: expected on or off"),
                }
            }
            "--snapshots" => snapshots = Some(std::path::PathBuf::from(value("--snapshots")?)),
            "--field" => field = Some(std::path::PathBuf::from(value("--field")?)),
            other => bail!(
                "{other:?}: expected --per-diameter, --shift, --surface-shift, --window, --cfl, --plate-radius, --pressure-floor, --wall-flux, --wall-stop, --snapshots, --field, --k-epsilon, --max-time, --tolerance or --unscaled"
            ),
        }
    }
    let half_rho_c2 = 0.5 * 998.2 * spec.speed * spec.speed;
    if let Some(dir) = &snapshots {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let physics = spec.physics();
    let mut failed: Option<anyhow::Error> = None;
    let r = run(&spec, max_time, tolerance, |w, cloud| {
        if let (Some(dir), None) = (&snapshots, &failed) {
            let path = dir.join(format!("t{:08.4}ms.csv", w.time_s * 1e3));
            if let Err(e) = write_snapshot(&path, cloud, &physics) {
                failed = Some(e.context(format!("writing {}", path.display())));
            }
        }
        eprintln!(
            "t {:.2} ms: {} particles ({:.1} neighbours each), plate force {:.4} N (change {:.1} %), {:.0} s, {} steps (dt {:.2e}–{:.2e} s)",
            w.time_s * 1e3,
            w.particles,
            cloud.geometry.neighbours.index.len() as f64 / cloud.x.len().max(1) as f64,
            w.plate_force_n,
            100.0 * w.change,
            w.wall_s,
            w.steps,
            w.step_range_s[0],
            w.step_range_s[1]
        );
        if let Some(l) = &w.shortest_by {
            eprintln!(
                "  the shortest step set by a {:?} particle at r {:.3} mm, z {:.3} mm: ρ/ρ0 {:.3}, |u| {:.2} m/s, a {:.1} m/s{}",
                l.kind,
                l.position_m[0] * 1e3,
                l.position_m[1] * 1e3,
                l.density_ratio,
                l.speed_m_s,
                l.sound_m_s,
                if l.viscous { " (viscous limit)" } else { "" }
            );
        }
    })?;
    if let Some(e) = failed {
        return Err(e);
    }
    if let Some(path) = &field {
        let write = |path: &std::path::Path, csv: bool| -> Result<()> {
            let mut out = std::io::BufWriter::new(
                std::fs::File::create(path)
                    .with_context(|| format!("creating {}", path.display()))?,
            );
            if csv {
                r.field.write_csv(&mut out)?;
            } else {
                r.field.write_vtk(&mut out, 2.5)?;
            }
            out.flush()
                .with_context(|| format!("writing {}", path.display()))
        };
        write(path, false)?;
        write(&path.with_extension("csv"), true)?;
        eprintln!(
            "the averaged field: {} (VTK, a ±2.5° wedge) and {}",
            path.display(),
            path.with_extension("csv").display()
        );
    }
    let b = &r.budget;
    println!(
        "momentum toward the plate over the last window (N): inlet rows {:.4} + weight {:.4} − outlet {:.4} − below the plate {:.4} − thrown clear {:.4} − change {:.4} − plate {:.4} − the wall past it {:.4} = {:.4} ({:.2} % of the plate's)",
        b.inlet_n,
        b.weight_n,
        b.outlet_n,
        b.below_plate_n,
        b.thrown_clear_n,
        b.change_n,
        b.plate_n,
        b.beyond_plate_n,
        b.residual_n,
        100.0 * b.residual_n / b.plate_n
    );
    println!(
        "resolved jet radius {:.4} mm; plate force {:.4} N = {:.3} ρQC0 = {:.3} of the inlet's momentum flux; stagnation on the plate {:.0} Pa = {:.3} ½ρC0² (the fluid by the centre {:.3}); ∂u_r/∂r at the stagnation point {:.3} C0/r0; steady at {:.2e} s; {} steps, {} particle-steps, {:.1} s",
        r.resolved_radius_m * 1e3,
        r.plate_force_n,
        r.plate_force_n
            / (spec.physics().eos.rho0
                * std::f64::consts::PI
                * (r.resolved_radius_m * spec.speed).powi(2)),
        r.plate_force_n / r.momentum_flux_n,
        r.stagnation_pressure_pa,
        r.stagnation_pressure_pa / half_rho_c2,
        r.centre_fluid_pressure_pa / half_rho_c2,
        r.stagnation_gradient_per_s * spec.radius / spec.speed,
        r.steady_at_s,
        r.steps,
        r.particle_steps,
        r.fluid_wall_time_s
    );
    for ([rr, hh], [_, hv]) in r.film_thickness_m.iter().zip(&r.film_volume_thickness_m) {
        let inviscid = r.resolved_radius_m.powi(2) / (2.0 * rr);
        println!(
            "  r {:.3} mm: film {:.3} mm (by volume {:.3} mm), inviscid {:.3} mm",
            rr * 1e3,
            hh * 1e3,
            hv * 1e3,
            inviscid * 1e3
        );
    }
    Ok(())
}

/// The particles as CSV: position, kind, kernel radius, density, pressure, velocity.
fn write_snapshot(path: &std::path::Path, cloud: &Cloud, physics: &Physics) -> Result<()> {
    let f = cloud.fields(physics)?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        out,
        "r_m,z_m,kind,h_m,volume_m3,rho_kg_m3,p_pa,u_r_m_s,u_z_m_s,neighbours"
    )?;
    for i in 0..cloud.x.len() {
        writeln!(
            out,
            "{:.6e},{:.6e},{:?},{:.4e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{}",
            cloud.x[i][0],
            cloud.x[i][1],
            cloud.kind[i],
            cloud.h[i],
            cloud.geometry.volume[i],
            f.rho[i],
            f.p[i],
            f.u[i][0],
            f.u[i][1],
            cloud.geometry.neighbours.row(i).len()
        )?;
    }
    out.flush()?;
    Ok(())
}
