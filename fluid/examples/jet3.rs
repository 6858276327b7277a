//! The paper's impinging jet in 3-D beside the axisymmetric one on the same spec — the 3-D
//! solver's check (`fluid::three::jet`):
//! `cargo run --release -p fluid --example jet3 -- [--per-diameter N] [--method exact|surface:P|cube]
//! [--quarter] [--cfl C] [--k-epsilon] [--pipe N | --developed] [--interface exact|mean]
//! [--max-time S] [--tolerance T] [--no-axisym] [--wall-normal plane|interactions]`
//! (`--wall-normal`: the plate's normal its plane's, or Σ Γ_ij over the wall neighbours,
//! the default).
//! Defaults: 8 per diameter, the exact sphere geometry (`cube`: cube-supported kernels
//! of the spheres' volume, `fluid::three::Kernel::Cube`), the whole jet (`--quarter`: the
//! quarter between two symmetry planes, `fluid::three::jet::Domain::Quarter`), 10 ms, 2 % between windows, the acoustic CFL number 0.25 (`JetSpec::cfl`); the paper's
//! jet otherwise (`JetSpec::default()`, laminar, a uniform inlet; `--k-epsilon`: the
//! standard k–ε with wall functions in both; `--pipe N`: the inlet at the pipe's
//! (1 − r/r0)^(1/N), `--developed`: at the periodic pipe's flow, `InletProfile`). Prints each 3-D window (plate force, particles, steps, wall
//! time), then both runs' plate force over ρQC0 as resolved, the stagnation pressure over
//! ½ρC0², the film against r0²/(2r), and their cost; with k–ε, the averaged fields' k
//! over C0² in the film (its nodes in the water, z ≤ r0) at r0, 2r0 and 3r0 and by the
//! stagnation point (r < r0/2, z ≤ r0/2).

use anyhow::{Context, Result, bail};
use fluid::axisym::field::AxisymField;
use fluid::axisym::jet::{InletProfile, JetSpec, run as run_axisym};
use fluid::three::Kernel;
use fluid::three::jet::{Domain, Setup, run};
use fvpm::Method;

fn main() -> Result<()> {
    let mut spec = JetSpec {
        per_diameter: 8,
        ..JetSpec::default()
    };
    let (mut max_time, mut tolerance, mut method, mut axisym) =
        (0.01, 0.02, Kernel::Sphere(Method::Exact), true);
    let mut domain = Domain::Whole;
    let mut plane_wall = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().with_context(|| format!("{name} needs a value"));
        match a.as_str() {
            "--per-diameter" => {
                spec.per_diameter = value("--per-diameter")?
                    .parse()
                    .context("--per-diameter: a whole number")?
            }
            "--max-time" => max_time = value("--max-time")?.parse().context("--max-time: s")?,
            "--tolerance" => tolerance = value("--tolerance")?.parse().context("--tolerance")?,
            "--method" => {
                let v = value("--method")?;
                method = match v.as_str() {
                    "exact" => Kernel::Sphere(Method::Exact),
                    "cube" => Kernel::Cube,
                    s => match s.strip_prefix("surface:").map(str::parse::<usize>) {
                        Some(Ok(points)) if points > 0 => {
                            Kernel::Sphere(Method::Surface { points })
                        }
                        _ => bail!("--method {v:?}: expected exact, surface:POINTS or cube"),
                    },
                }
            }
            "--cfl" => spec.cfl = value("--cfl")?.parse().context("--cfl: a number")?,
            "--no-axisym" => axisym = false,
            "--quarter" => domain = Domain::Quarter,
            "--wall-normal" => {
                plane_wall = match value("--wall-normal")?.as_str() {
                    "plane" => true,
                    "interactions" => false,
                    v => bail!("--wall-normal {v:?}: expected plane or interactions"),
                }
            }
            "--k-epsilon" => spec.turbulence = Some(fluid::axisym::turbulence::KEpsilon::default()),
            "--pipe" => {
                let n = value("--pipe")?
                    .parse()
                    .context("--pipe: the power law's n")?;
                spec.inlet_profile = InletProfile::Pipe { exponent: n };
            }
            "--developed" => spec.inlet_profile = InletProfile::Developed,
            "--interface" => {
                spec.interface_velocity = match value("--interface")?.as_str() {
                    "exact" => fluid::axisym::solver::InterfaceVelocity::Exact,
                    "mean" => fluid::axisym::solver::InterfaceVelocity::Mean,
                    v => bail!("--interface {v:?}: expected exact or mean"),
                }
            }
            other => bail!(
                "{other:?}: expected --per-diameter, --method, --quarter, --cfl, --k-epsilon, --pipe, --developed, --interface, --max-time, --tolerance or --no-axisym"
            ),
        }
    }
    let rho_c2 = 0.5 * 998.2 * spec.speed * spec.speed;
    let film = |r: f64, r0: f64| r0 * r0 / (2.0 * r);
    let reference = if axisym {
        let a =
            run_axisym(&spec, max_time, tolerance, |_, _| {}).context("the axisymmetric jet")?;
        println!(
            "axisymmetric, {} per diameter: {:.4} ρQC0 (past the plate radius {:.4}), {:.4} ½ρC0² (the fluid by the centre {:.3}), ∂u_r/∂r {:.3} C0/r0, steady at {:.2} ms, {:.1} s, {} steps, {} particle-steps",
            spec.per_diameter,
            a.plate_force_n / a.momentum_flux_n,
            a.budget.beyond_plate_n / a.momentum_flux_n,
            a.stagnation_pressure_pa / rho_c2,
            a.centre_fluid_pressure_pa / rho_c2,
            a.stagnation_gradient_per_s * spec.radius / spec.speed,
            1e3 * a.steady_at_s,
            a.fluid_wall_time_s,
            a.steps,
            a.particle_steps
        );
        Some(a)
    } else {
        None
    };
    let setup = Setup {
        kernel: method,
        domain,
        plane_wall,
    };
    let r = run(&spec, setup, max_time, tolerance, |w, _| {
        println!(
            "t = {:.3} ms: {:.4} N ({:+.2} %), {} particles, {} steps, dt {:.2e}–{:.2e} s, {:.0} s",
            1e3 * w.time_s,
            w.plate_force_n,
            100.0 * w.change,
            w.particles,
            w.steps,
            w.step_range_s[0],
            w.step_range_s[1],
            w.wall_s
        );
    })
    .context("the 3-D jet")?;
    println!(
        "3-D, {} per diameter ({method:?}, {domain:?}): {} inlet columns, resolved radius {:.4} mm; {:.4} ρQC0 ({:.4} N of {:.4}), {:.4} ½ρC0² (the fluid by the centre {:.3}), ∂u_r/∂r {:.3} C0/r0, steady at {:.2} ms",
        spec.per_diameter,
        r.inlet_columns,
        1e3 * r.resolved_radius_m,
        r.plate_force_n / r.momentum_flux_n,
        r.plate_force_n,
        r.momentum_flux_n,
        r.stagnation_pressure_pa / rho_c2,
        r.centre_fluid_pressure_pa / rho_c2,
        r.stagnation_gradient_per_s * spec.radius / spec.speed,
        1e3 * r.steady_at_s
    );
    println!(
        "3-D: the wall past the plate radius carries {:.4} N ({:.4} of the momentum flux)",
        r.beyond_plate_force_n,
        r.beyond_plate_force_n / r.momentum_flux_n
    );
    println!(
        "3-D cost: {:.1} s ({:.1} s neighbours and geometry at the steps' ends, half of those computed), {} steps, {} particle-steps ({:.3e}/s), at most {} particles",
        r.fluid_wall_time_s,
        r.geometry_wall_time_s,
        r.steps,
        r.particle_steps,
        r.particle_steps as f64 / r.fluid_wall_time_s,
        r.particles_max
    );
    println!("film (water's depth over r0²/(2r)): r mm, 3-D, axisymmetric");
    for (k, f) in r.film_thickness_m.iter().enumerate() {
        let other = reference
            .as_ref()
            .and_then(|a| a.film_thickness_m.get(k))
            .map_or(String::from("—"), |g| {
                format!("{:.3}", g[1] / film(g[0], spec.radius))
            });
        println!(
            "  {:.3}  {:.3}  {other}",
            1e3 * f[0],
            f[1] / film(f[0], spec.radius)
        );
    }
    if spec.turbulence.is_some() {
        let c2 = spec.speed * spec.speed;
        let show = |f: Option<&AxisymField>, at: f64| {
            f.and_then(|f| film_k(f, at, spec.radius))
                .map_or(String::from("—"), |k| format!("{:.2e}", k / c2))
        };
        let a = reference.as_ref().map(|a| &a.field);
        println!("k over C0² (3-D, axisymmetric): where");
        for (name, at) in [("r0", 1.0), ("2r0", 2.0), ("3r0", 3.0), ("stagnation", 0.0)] {
            println!(
                "  {name}: {} {}",
                show(Some(&r.field), at * spec.radius),
                show(a, at * spec.radius)
            );
        }
    }
    Ok(())
}

/// The mean k (m²/s²) of the field's nodes in the water (liquid fraction over ½): at the
/// radius nearest `at` (m) with z ≤ r0 (`r0` m); at `at` = 0 those with r < r0/2 and
/// z ≤ r0/2.
fn film_k(f: &AxisymField, at: f64, r0: f64) -> Option<f64> {
    let t = f.turbulence.as_ref()?;
    let nearest =
        (0..f.r.len()).min_by(|&a, &b| (f.r[a] - at).abs().total_cmp(&(f.r[b] - at).abs()))?;
    let (mut sum, mut n) = (0.0, 0u32);
    for (j, &z) in f.z.iter().enumerate() {
        for (i, &r) in f.r.iter().enumerate() {
            let take = if at == 0.0 {
                r < 0.5 * r0 && z <= 0.5 * r0
            } else {
                i == nearest && z <= r0
            };
            let k = f.index(i, j);
            if take && f.liquid_fraction[k] > 0.5 {
                sum += t[k][0];
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}
