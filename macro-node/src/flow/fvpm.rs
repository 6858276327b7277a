//! `[fluid] model = "fvpm"`: the paper's FVPM fluid computed before the sediments fly
//! (one-way coupling, as the paper). The scene's jet — speed, radius, standoff, and the
//! square plate's half diagonal as the plate radius (outside the field the water is at
//! rest, and a grain leaves the plate at its corners) — runs in the `fluid` crate's axisymmetric solver
//! (or, `formulation = "3d"`, its 3-D one, the field averaged over the azimuth)
//! until its plate force is steady; the flow averaged over one more window is written to
//! the run's folder as a VTK wedge (`fluid-field.vtk`, for ParaView and for the transport)
//! with its CSV beside it and the jet's report (`flow.json`), and the transport reads the
//! field back as an imported axisymmetric field. A run resumed in the same folder, or any
//! later scene (`model = "imported"`, `file = ".../fluid-field.vtk"`, `axisymmetric =
//! true`, `axis = [0, 1, 0]`, `volume_fraction = "alpha.water"`), reuses it.
//!
//! Turbulence: the standard k–ε model with wall functions by default (`turbulence =
//! "laminar"` switches it off), the inlet at fully developed pipe flow's k and ε; the
//! field carries k and ε, so the eddy model takes them. The plate load `summary.json`
//! reports comes from the field's pressure.

use std::io::Write;
use std::path::{Path, PathBuf};

use fluid::axisym::jet::{InletProfile, JetError, JetSpec, Window, run};
use fluid::axisym::solver::VelocityJump;
use serde::{Deserialize, Serialize};

use crate::scene::Scene;

/// The field's file in a run folder.
pub const FIELD_FILE: &str = "fluid-field.vtk";
/// Its CSV twin.
pub const FIELD_CSV: &str = "fluid-field.csv";
/// The jet's report.
pub const REPORT_FILE: &str = "flow.json";
/// Half-angle of the written wedge, degrees.
const WEDGE_DEG: f64 = 2.5;
/// Longest simulated time allowed to reach a steady state, in transit times
/// ((standoff + plate radius)/C0): the jets measured were judged steady by 2.25–3.5 (the
/// test needs two transits and then its calm windows).
const MAX_TRANSITS: f64 = 10.0;
/// The steady-state tolerance on the window-averaged plate force.
const TOLERANCE: f64 = 0.02;
/// The pipe profile's power-law exponent (physics.md §7.5: n ≈ 6.5–7 at the jet's
/// Re_D = 3 × 10⁴).
const PIPE_EXPONENT: f64 = 7.0;
/// Fluid particles per jet diameter when the scene leaves it out.
pub const DEFAULT_PER_DIAMETER: usize = 8;

/// What the fluid computed (`flow.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidReport {
    /// Fluid particles per jet diameter.
    pub particles_per_diameter: usize,
    /// The fluid's force on the plate, averaged over the last window, N.
    pub plate_force_n: f64,
    /// The inlet's momentum flux as resolved, N (ρQC0 for a uniform inlet).
    pub momentum_flux_n: f64,
    /// The plate force over ρQC0 = ρπr²C0² with r the resolved radius (1 for a uniform
    /// jet turned parallel to the plate).
    pub plate_force_over_rho_q_c0: f64,
    /// The radius of a uniform jet at C0 with the inlet's mass flux, m (the scene's r0:
    /// the inlet's columns are set so).
    pub resolved_radius_m: f64,
    /// `uniform` or `pipe`.
    pub inlet_profile: String,
    /// The particle-velocity correction's speed over C0.
    pub particle_shift: f64,
    /// AUSM+-up's velocity-diffusion coefficient K_u.
    pub velocity_diffusion: f64,
    /// The acoustic CFL number (null in a report written before it was a key: 0.25).
    #[serde(default)]
    pub cfl: Option<f64>,
    /// What it acts on: `reconstructed` or `raw`.
    pub velocity_jump: String,
    /// Gauge pressure on the plate at its centre, Pa: the fluid's load on the wall's
    /// innermost column of particles over its disc (r < one spacing).
    pub stagnation_pressure_pa: Option<f64>,
    /// Over ½ρC0².
    pub stagnation_over_half_rho_c2: Option<f64>,
    /// Mean gauge pressure of the fluid particles within a spacing of the plate's centre,
    /// Pa (null when none was there): below the plate's, the interface pressure adding
    /// their push toward the wall.
    pub centre_fluid_pressure_pa: Option<f64>,
    /// ∂u_r/∂r at the stagnation point one spacing above the plate, 1/s (null if no
    /// water was there; free-jet theory: about 0.9 C0/r0).
    pub stagnation_gradient_per_s: Option<f64>,
    /// Over C0/r0.
    pub stagnation_gradient_over_c0_per_r0: Option<f64>,
    /// Simulated time at which the flow was judged steady, s.
    pub steady_at_s: f64,
    /// Simulated time at the end, s.
    pub simulated_s: f64,
    /// Wall-clock time of the fluid, s.
    pub fluid_wall_time_s: f64,
    /// Time steps.
    pub steps: u64,
    /// Particle-steps.
    pub particle_steps: u64,
    /// Largest number of particles at once.
    pub particles_max: usize,
    /// Film thickness, the water's depth (mass over ρ0 and area) on annuli one spacing
    /// wide from r0 out, (r, h) in m.
    pub film_thickness_m: Vec<[f64; 2]>,
    /// The same by the particles' volume (r, h), m.
    pub film_volume_thickness_m: Vec<[f64; 2]>,
    /// The averaged field's grid: nodes along r and z.
    pub field_nodes: [usize; 2],
    /// `k-epsilon` or `laminar`.
    pub turbulence: String,
    /// `axisymmetric` or `3d` (the solver that computed it; a report without it is an
    /// axisymmetric one's).
    #[serde(default = "axisymmetric")]
    pub formulation: String,
    /// 3-D: the kernels, `cube` or `sphere` (a 3-D report without it is a sphere one's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<String>,
    /// 3-D: `whole` or `quarter` (a 3-D report without it is a whole one's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<String>,
}

impl FluidReport {
    /// The solver that computed it: formulation, and in 3-D kernel and domain.
    fn solver(&self) -> (String, Option<String>, Option<String>) {
        let three_d = self.formulation == "3d";
        let or = |v: &Option<String>, d: &str| three_d.then(|| v.clone().unwrap_or(d.into()));
        (
            self.formulation.clone(),
            or(&self.kernel, "sphere"),
            or(&self.domain, "whole"),
        )
    }
}

fn axisymmetric() -> String {
    "axisymmetric".into()
}

/// Why the fluid gave no field.
#[derive(Debug, thiserror::Error)]
pub enum FvpmError {
    /// The jet's parameters or its solver.
    #[error("fluid (fvpm): {0}")]
    Jet(#[from] JetError),
    /// The 3-D jet's parameters or its solver.
    #[error("fluid (fvpm, 3-D): {0}")]
    Jet3d(#[from] fluid::three::jet::JetError),
    /// Writing or reading the run folder.
    #[error("fluid (fvpm): {path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: String,
    },
}

/// The jet a scene describes.
pub fn spec_of(scene: &Scene) -> JetSpec {
    let f = &scene.fluid;
    JetSpec {
        speed: f.speed,
        radius: f.radius,
        standoff: f.standoff.unwrap_or(5.0 * f.radius),
        // The film must cover the square plate to its corners, where a grain leaves it.
        plate_radius: std::f64::consts::FRAC_1_SQRT_2 * scene.target.plate,
        per_diameter: f.particles_per_diameter.unwrap_or(DEFAULT_PER_DIAMETER),
        turbulence: (f.turbulence.as_deref() != Some("laminar"))
            .then(fluid::axisym::turbulence::KEpsilon::default),
        shift_over_speed: f
            .particle_shift
            .unwrap_or(JetSpec::default().shift_over_speed),
        velocity_diffusion: f
            .velocity_diffusion
            .unwrap_or(JetSpec::default().velocity_diffusion),
        cfl: f.cfl.unwrap_or(JetSpec::default().cfl),
        velocity_jump: match f.velocity_jump.as_deref() {
            Some("raw") => VelocityJump::Raw,
            Some("consistent") => VelocityJump::Consistent,
            _ => VelocityJump::Reconstructed,
        },
        inlet_profile: match f.inlet_profile.as_deref() {
            Some("developed") => InletProfile::Developed,
            Some("pipe") => InletProfile::Pipe {
                exponent: PIPE_EXPONENT,
            },
            _ => InletProfile::Uniform,
        },
        ..JetSpec::default()
    }
}

/// The solver a scene asks for: `axisymmetric` (default) or `3d`.
pub fn formulation_of(scene: &Scene) -> &str {
    scene.fluid.formulation.as_deref().unwrap_or("axisymmetric")
}

/// The solver a scene asks for: formulation, and in 3-D kernel (`cube` by default) and
/// domain (`whole` by default).
fn solver_of(scene: &Scene) -> (String, Option<String>, Option<String>) {
    let three_d = formulation_of(scene) == "3d";
    let or = |v: &Option<String>, d: &str| three_d.then(|| v.clone().unwrap_or(d.into()));
    (
        formulation_of(scene).into(),
        or(&scene.fluid.kernel, "cube"),
        or(&scene.fluid.domain, "whole"),
    )
}

/// [`Measured`] from either solver's jet report (the same fields by name).
macro_rules! measured {
    ($r:expr) => {{
        let r = $r;
        Measured {
            plate_force_n: r.plate_force_n,
            momentum_flux_n: r.momentum_flux_n,
            resolved_radius_m: r.resolved_radius_m,
            stagnation_pressure_pa: r.stagnation_pressure_pa,
            centre_fluid_pressure_pa: r.centre_fluid_pressure_pa,
            stagnation_gradient_per_s: r.stagnation_gradient_per_s,
            film_thickness_m: r.film_thickness_m,
            film_volume_thickness_m: r.film_volume_thickness_m,
            steady_at_s: r.steady_at_s,
            simulated_s: r.simulated_s,
            fluid_wall_time_s: r.fluid_wall_time_s,
            steps: r.steps,
            particle_steps: r.particle_steps,
            particles_max: r.particles_max,
            field: r.field,
        }
    }};
}

/// What either solver's jet measured, as the report and the field need it.
struct Measured {
    plate_force_n: f64,
    momentum_flux_n: f64,
    resolved_radius_m: f64,
    stagnation_pressure_pa: f64,
    centre_fluid_pressure_pa: f64,
    stagnation_gradient_per_s: f64,
    film_thickness_m: Vec<[f64; 2]>,
    film_volume_thickness_m: Vec<[f64; 2]>,
    steady_at_s: f64,
    simulated_s: f64,
    fluid_wall_time_s: f64,
    steps: u64,
    particle_steps: u64,
    particles_max: usize,
    field: fluid::axisym::field::AxisymField,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The field in `dir`: reused when `reuse` and a report and field are there, otherwise
/// computed (`progress` sees every window) and written. Returns the field's path.
pub fn field_in(
    scene: &Scene,
    dir: &Path,
    reuse: bool,
    progress: impl FnMut(&Window),
) -> Result<(PathBuf, FluidReport), FvpmError> {
    let (field, report_path) = (dir.join(FIELD_FILE), dir.join(REPORT_FILE));
    let io = |p: &Path, e: &dyn std::fmt::Display| FvpmError::Io {
        path: p.display().to_string(),
        cause: e.to_string(),
    };
    if reuse && field.exists() && report_path.exists() {
        let text = std::fs::read_to_string(&report_path).map_err(|e| io(&report_path, &e))?;
        match serde_json::from_str::<FluidReport>(&text) {
            Ok(report) if report.solver() == solver_of(scene) => {
                return Ok((field, report));
            }
            Ok(report) => eprintln!(
                "fluid (fvpm): {}: computed by the {:?} solver, the scene asks for {:?}; \
                 computing the fluid again",
                report_path.display(),
                report.solver(),
                solver_of(scene)
            ),
            // A report this build cannot read (torn, or an older layout): the fluid is
            // computed again, and both files replaced, rather than trusted.
            Err(e) => eprintln!(
                "fluid (fvpm): {}: not readable ({e}); computing the fluid again",
                report_path.display()
            ),
        }
    }
    let spec = spec_of(scene);
    let mut progress = progress;
    let transit = (spec.standoff + spec.plate_radius) / spec.speed;
    let (formulation, kernel, domain) = solver_of(scene);
    let r = if formulation == "3d" {
        let setup = fluid::three::jet::Setup {
            kernel: match kernel.as_deref() {
                Some("sphere") => fluid::three::Kernel::Sphere(fluid::three::Method::Exact),
                _ => fluid::three::Kernel::Cube,
            },
            domain: match domain.as_deref() {
                Some("quarter") => fluid::three::jet::Domain::Quarter,
                _ => fluid::three::jet::Domain::Whole,
            },
            plane_wall: false,
        };
        let r = fluid::three::jet::run(&spec, setup, MAX_TRANSITS * transit, TOLERANCE, |w, _| {
            progress(&Window {
                time_s: w.time_s,
                particles: w.particles,
                plate_force_n: w.plate_force_n,
                change: w.change,
                wall_s: w.wall_s,
                steps: w.steps,
                step_range_s: w.step_range_s,
                // (The 3-D limiter's position is 3-D; the window prints without it.)
                shortest_by: None,
            })
        })?;
        measured!(r)
    } else {
        let r = run(&spec, MAX_TRANSITS * transit, TOLERANCE, |w, _| progress(w))?;
        measured!(r)
    };
    let half = 0.5 * spec.physics().eos.rho0 * spec.speed * spec.speed;
    let report = FluidReport {
        particles_per_diameter: spec.per_diameter,
        plate_force_n: r.plate_force_n,
        momentum_flux_n: r.momentum_flux_n,
        plate_force_over_rho_q_c0: r.plate_force_n
            / (spec.physics().eos.rho0
                * std::f64::consts::PI
                * (r.resolved_radius_m * spec.speed).powi(2)),
        particle_shift: spec.shift_over_speed,
        velocity_diffusion: spec.velocity_diffusion,
        cfl: Some(spec.cfl),
        velocity_jump: match spec.velocity_jump {
            VelocityJump::Raw => "raw".into(),
            VelocityJump::Reconstructed => "reconstructed".into(),
            VelocityJump::Consistent => "consistent".into(),
        },
        inlet_profile: match spec.inlet_profile {
            InletProfile::Uniform => "uniform".into(),
            InletProfile::Pipe { .. } => "pipe".into(),
            InletProfile::Developed => "developed".into(),
        },
        resolved_radius_m: r.resolved_radius_m,
        stagnation_pressure_pa: finite(r.stagnation_pressure_pa),
        stagnation_over_half_rho_c2: finite(r.stagnation_pressure_pa / half),
        centre_fluid_pressure_pa: finite(r.centre_fluid_pressure_pa),
        stagnation_gradient_per_s: finite(r.stagnation_gradient_per_s),
        stagnation_gradient_over_c0_per_r0: finite(
            r.stagnation_gradient_per_s * spec.radius / spec.speed,
        ),
        steady_at_s: r.steady_at_s,
        simulated_s: r.simulated_s,
        fluid_wall_time_s: r.fluid_wall_time_s,
        steps: r.steps,
        particle_steps: r.particle_steps,
        particles_max: r.particles_max,
        film_thickness_m: r.film_thickness_m.clone(),
        film_volume_thickness_m: r.film_volume_thickness_m.clone(),
        field_nodes: [r.field.r.len(), r.field.z.len()],
        turbulence: if spec.turbulence.is_some() {
            "k-epsilon".into()
        } else {
            "laminar".into()
        },
        formulation,
        kernel,
        domain,
    };
    let write = |path: &Path, what: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
        let mut bytes = Vec::new();
        what(&mut bytes).map_err(|e| io(path, &e))?;
        let tmp = path.with_extension("tmp-write");
        protocol::files::replace_atomically(path, &tmp, &bytes).map_err(|e| io(path, &e))
    };
    write(&dir.join(FIELD_CSV), &|b| r.field.write_csv(b))?;
    write(&field, &|b| r.field.write_vtk(b, WEDGE_DEG))?;
    // The report last: its presence says the field beside it is whole.
    write(&report_path, &|b| {
        let text = serde_json::to_string_pretty(&report).map_err(std::io::Error::other)?;
        b.write_all(text.as_bytes())
    })?;
    Ok((field, report))
}
