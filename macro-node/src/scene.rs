//! Scene files (TOML): what a coupled run models. Unknown keys, negative sizes, bad
//! names are refused before any work starts, naming the file, the key and the reason.
//!
//! ```toml
//! [fluid]
//! model = "impinging-jet"    # or "fvpm", "imported", "uniform", "still"
//! # fvpm: the FVPM fluid's axisymmetric jet is computed first (speed, radius, standoff,
//! # the plate's half diagonal as its radius), particles_per_diameter = 8 (4–128),
//! # turbulence = "k-epsilon" (or "laminar"), inlet_profile = "uniform" (or "pipe", "developed"),
//! # particle_shift = 0.1 (× C0, 0–1), velocity_diffusion = 0.75 (AUSM+-up's K_u, 0–1),
//! # velocity_jump = "reconstructed" (or "consistent", "raw": what K_u acts on),
//! # formulation = "axisymmetric" (or "3d": the same turbulence and inlets; then
//! # kernel = "cube" (or "sphere") and domain = "whole" (or "quarter")),
//! # cfl = 0.25 (the acoustic CFL number, 0.05–0.5: the step's size, README's trade)
//! # imported: file = "internal.vtu" (relative to the scene), axisymmetric = true,
//! # axis = [0, 1, 0], origin = [0, 0, 0], velocity = "U",
//! # volume_fraction = "alpha.water", gas = "air", pressure = "p" (see FluidSection)
//! fluid = "water"
//! speed = 10.0               # jet speed (or uniform velocity magnitude along −z), m/s
//! radius = 1.5e-3            # jet radius r0, m
//! intensity = 0.05           # turbulence intensity, dimensionless
//! standoff = 5e-3            # injection height above the plate, m
//!
//! [sediment]
//! material = "silica"
//! forces = ["drag", "pressure-gradient", "added-mass", "lift", "buoyancy", "gravity"]
//! eddies = true
//! collisions = false         # sediment–sediment collisions (all stepped together)
//! mass_concentration = 0.01  # kg of sediment per kg of liquid
//! count = 2000               # sediments injected
//! size = { distribution = "weibull", scale = 1.5e-4, shape = 2.0, min = 2e-5, max = 6e-4, basis = "mass" }
//!
//! [target]
//! material = "copper-c1020"
//! plate = 10e-3              # side of the square plate, m
//! wall_spacing = 1e-4        # wall-particle spacing, m
//!
//! [closure]
//! source = "correlation"     # or "table:FILE", "adaptive", "mcap:FILE"
//! tolerance = 0.05
//! fidelity = "correlation"   # adaptive: what the micro-nodes compute
//! budget = 200               # adaptive: micro runs at most
//! min_sample_speed = 2.0     # adaptive: slower impacts served by the power law, m/s
//!
//! [numerics]
//! dt_factor = 0.05           # step = dt_factor · r0 / V
//! max_time = 0.02            # per sediment, s
//! max_impacts = 200          # per sediment
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::sediment::forces::ForceSet;
use crate::sediment::sizes::{Basis, Weibull};

/// `[fluid]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    /// `impinging-jet`, `fvpm`, `imported`, `uniform` or `still`.
    pub model: String,
    /// Imported field, relative to the scene file: a CSV of points on a rectilinear grid
    /// (`x,y,z,ux,uy,uz[,k,epsilon]`), or a VTK file as CFD codes write it (`.vtu`,
    /// `.pvtu`, `.vts`, `.vtr`, `.vti`, `.vtm`, legacy `.vtk`; see `flow::vtk`).
    #[serde(default)]
    pub file: Option<String>,
    /// Revolve the file's field about `axis` (a wedge or sector of an axisymmetric case).
    #[serde(default)]
    pub axisymmetric: bool,
    /// The file's direction from the plate into the fluid (the scene's +z),
    /// dimensionless (normalised); default [0, 0, 1].
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// The file's point at the plate centre, m; default [0, 0, 0].
    #[serde(default)]
    pub origin: Option<[f64; 3]>,
    /// Name of the file's velocity array (default `U`, else `velocity`, else its only
    /// 3-component array).
    #[serde(default)]
    pub velocity: Option<String>,
    /// Name of the file's liquid volume-fraction array (VOF, e.g. `alpha.water`): where
    /// it is below one half a grain moves through `gas`.
    #[serde(default)]
    pub volume_fraction: Option<String>,
    /// Name of the file's static-pressure array (Pa above the ambient; default `p`):
    /// only for the plate load `summary.json` reports.
    #[serde(default)]
    pub pressure: Option<String>,
    /// The gas card of a VOF field (default `air`).
    #[serde(default = "air")]
    pub gas: String,
    /// Carrier fluid card.
    #[serde(default = "water")]
    pub fluid: String,
    /// Jet speed, or the uniform flow's speed along −z, m/s.
    #[serde(default)]
    pub speed: f64,
    /// Jet radius r0, m.
    #[serde(default)]
    pub radius: f64,
    /// Turbulence intensity, dimensionless.
    #[serde(default)]
    pub intensity: f64,
    /// Height above the plate where sediments are injected, m (impinging jet: the
    /// nozzle's standoff; default 5 r0).
    #[serde(default)]
    pub standoff: Option<f64>,
    /// `fvpm`: fluid particles per jet diameter (the flow's accuracy knob; 4–128, the
    /// paper's 32; default 8, the coarsest that is steady).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particles_per_diameter: Option<usize>,
    /// `fvpm`: `k-epsilon` (the paper's standard k–ε with wall functions, the default) or
    /// `laminar` (no turbulence, nothing paid for it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turbulence: Option<String>,
    /// `fvpm`: the inlet's velocity across the jet, `uniform` (C0, default), `pipe`
    /// (fully developed turbulent pipe flow, (1 − r/r0)^(1/7), bulk speed C0, uniform k and
    /// ε) or `developed` (the velocity, k and ε of the periodic pipe computed first at the
    /// nozzle's Re, README).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inlet_profile: Option<String>,
    /// `fvpm`: the particle-velocity correction's speed over C0 (0–1, default 0.1): the
    /// particles pushed apart where kernels crowd. Less crowds the stagnation point, its
    /// pressure above ½ρC0² (README: 1.24 at 8 per diameter without it, 1.17 at 16 with
    /// 0.02); on the reconstructed jump it barely moves the film.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_shift: Option<f64>,
    /// `fvpm`: AUSM+-up's velocity-diffusion coefficient K_u (0–1, default 0.75): a
    /// numerical viscosity of order K_u f_a a h; less thins the film (README's trade).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_diffusion: Option<f64>,
    /// `fvpm`: what the velocity diffusion acts on between fluid particles,
    /// `reconstructed` (default: the jump between velocities reconstructed to the face,
    /// zero for a linear flow), `consistent` (reconstructed from the kernels' centroids
    /// with the wall's no-slip: zero to second order, the periodic pipe's, README) or `raw`
    /// (the particles' own velocities: a viscosity of order K_u a h on every sheared pair).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_jump: Option<String>,
    /// `fvpm`: `axisymmetric` (the r–z solver, default) or `3d` (the 3-D solver with
    /// exact interaction vectors, its field averaged over the azimuth for the transport;
    /// laminar or k–ε, every inlet profile, and some 30 (cubes) to 500 (spheres) times
    /// the axisymmetric run's cost at 8 per diameter, README).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub formulation: Option<String>,
    /// `fvpm`, `formulation = "3d"`: the kernels' support, `cube` (default: exact and
    /// ~16× cheaper on the jet) or `sphere` (exact).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel: Option<String>,
    /// `fvpm`, `formulation = "3d"`: `whole` (default) or `quarter` (the quarter of the
    /// jet between two symmetry planes: a quarter of the particles, README).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub domain: Option<String>,
    /// `fvpm`: the acoustic CFL number, the time step over h/(a + |u|) (0.05–0.5,
    /// default 0.25): twice it halves the fluid's steps (README: at 0.5 the jet's force,
    /// film and ∂u_r/∂r moved by 1.5 % or less, its stagnation pressure by up to 2.5 %;
    /// above 0.5 not measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cfl: Option<f64>,
}

fn water() -> String {
    "water".into()
}

fn air() -> String {
    "air".into()
}

/// `[sediment].size`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SizeSection {
    /// Only `weibull`.
    pub distribution: String,
    /// Scale λ, m.
    pub scale: f64,
    /// Shape k.
    pub shape: f64,
    /// Smallest diameter, m.
    pub min: f64,
    /// Largest diameter, m.
    pub max: f64,
    /// `number` or `mass`.
    pub basis: String,
}

/// `[sediment]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SedimentSection {
    /// Sediment card.
    pub material: String,
    /// Forces on the grains.
    pub forces: Vec<String>,
    /// Turbulent dispersion (Gosman–Ioannides).
    #[serde(default)]
    pub eddies: bool,
    /// Sediment–sediment collisions (Hertz contact with Coulomb friction); all sediments
    /// are then stepped together.
    #[serde(default)]
    pub collisions: bool,
    /// Mass of sediment per mass of liquid, dimensionless.
    pub mass_concentration: f64,
    /// Sediments injected.
    pub count: usize,
    /// Size law.
    pub size: SizeSection,
}

/// `[target]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSection {
    /// Target card.
    pub material: String,
    /// Side of the square plate, m.
    pub plate: f64,
    /// Wall-particle spacing, m.
    pub wall_spacing: f64,
}

/// `[closure]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClosureSection {
    /// `correlation`, `table:FILE`, `adaptive` or `mcap:FILE`.
    pub source: String,
    /// Tolerance of the closure, relative.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Fidelity the micro-nodes are asked for (adaptive): `correlation` or `fvpm`.
    #[serde(default = "default_fidelity")]
    pub fidelity: String,
    /// Micro runs at most (adaptive).
    #[serde(default = "default_budget")]
    pub budget: usize,
    /// Impacts slower than this are served by the fitted power law, not sampled, m/s
    /// (adaptive; default: none).
    #[serde(default)]
    pub min_sample_speed: Option<f64>,
    /// When the adaptive refinement merges answers: `rounds` (the default: the result
    /// depends only on the conditions, never on which node answered first) or `arrival`
    /// (keeps every node busy; the samples chosen depend on arrival order).
    #[serde(default)]
    pub merge: closure::refine::MergeOrder,
}

fn default_fidelity() -> String {
    "correlation".into()
}
fn default_budget() -> usize {
    200
}

fn default_tolerance() -> f64 {
    0.05
}

/// `[numerics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsSection {
    /// Step as a fraction of r0 / V, dimensionless.
    #[serde(default = "default_dt_factor")]
    pub dt_factor: f64,
    /// Longest time a sediment is followed, s.
    #[serde(default = "default_max_time")]
    pub max_time: f64,
    /// Most impacts a sediment makes before it is dropped.
    #[serde(default = "default_max_impacts")]
    pub max_impacts: u32,
}

fn default_dt_factor() -> f64 {
    0.05
}
fn default_max_time() -> f64 {
    0.02
}
fn default_max_impacts() -> u32 {
    200
}

impl Default for NumericsSection {
    fn default() -> Self {
        Self {
            dt_factor: default_dt_factor(),
            max_time: default_max_time(),
            max_impacts: default_max_impacts(),
        }
    }
}

/// A scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Flow.
    pub fluid: FluidSection,
    /// Sediments.
    pub sediment: SedimentSection,
    /// Target.
    pub target: TargetSection,
    /// Closure.
    pub closure: ClosureSection,
    /// Numerical knobs.
    #[serde(default)]
    pub numerics: NumericsSection,
}

/// Why a scene is refused.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// Unreadable file.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// Not valid TOML of this schema (unknown key, wrong type, missing key).
    #[error("{path}: {reason}")]
    Parse {
        /// File.
        path: String,
        /// The parser's message (names the key and the line).
        reason: String,
    },
    /// A value out of range or an unknown name.
    #[error("{path}: {key}: {reason}")]
    Invalid {
        /// File.
        path: String,
        /// Dotted key.
        key: String,
        /// Why.
        reason: String,
    },
}

/// Largest `sediment.mass_concentration`, kg/kg: the dilute-suspension limit of a
/// one-way coupled flow (10 % by mass, ~4 % by volume of quartz in water).
pub const MAX_MASS_CONCENTRATION: f64 = 0.1;

/// Most wall cells along the plate (`target.plate / target.wall_spacing`): the wall
/// statistics and their files grow as its square.
pub const MAX_WALL_CELLS: f64 = 2000.0;

/// Largest `numerics.dt_factor` (step over the jet's transit time r0/V).
pub const MAX_DT_FACTOR: f64 = 0.25;

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Io {
            path: p.clone(),
            cause: e,
        })?;
        Self::parse(&text, &p)
    }

    /// Parses and validates scene text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, SceneError> {
        let s: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: origin.into(),
            reason: e.to_string().trim_end().to_string(),
        })?;
        s.validate(origin)?;
        Ok(s)
    }

    fn validate(&self, origin: &str) -> Result<(), SceneError> {
        let bad = |key: &str, reason: String| {
            Err(SceneError::Invalid {
                path: origin.into(),
                key: key.into(),
                reason,
            })
        };
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else if v == 0.0 {
                bad(
                    key,
                    "0 (missing from the scene?): must be finite and > 0".into(),
                )
            } else {
                bad(key, format!("{v}: must be finite and > 0"))
            }
        };
        let at_most = |key: &str, v: f64, limit: f64, why: &str| {
            if v <= limit {
                Ok(())
            } else {
                bad(key, format!("{v}: must be at most {limit} ({why})"))
            }
        };
        match self.fluid.model.as_str() {
            "impinging-jet" => {
                positive("fluid.speed", self.fluid.speed)?;
                positive("fluid.radius", self.fluid.radius)?;
            }
            "imported" => {
                if self.fluid.file.is_none() {
                    return bad(
                        "fluid.file",
                        "missing: the imported field's file (.vtu, .vtk, .csv, ...)".into(),
                    );
                }
                positive("fluid.speed", self.fluid.speed)?;
                positive("fluid.radius", self.fluid.radius)?;
                if let Some(a) = self.fluid.axis {
                    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                    if !(n.is_finite() && n > 0.0) {
                        return bad(
                            "fluid.axis",
                            format!("{a:?}: must be a finite non-zero direction"),
                        );
                    }
                }
                if let Some(o) = self.fluid.origin
                    && !o.iter().all(|v| v.is_finite())
                {
                    return bad("fluid.origin", format!("{o:?}: must be finite"));
                }
                if crate::sediment::Fluid::builtin(&self.fluid.gas).is_none() {
                    return bad(
                        "fluid.gas",
                        format!(
                            "{:?}: built in: {}",
                            self.fluid.gas,
                            crate::sediment::BUILTIN_FLUIDS.join(", ")
                        ),
                    );
                }
            }
            "uniform" => positive("fluid.speed", self.fluid.speed)?,
            "still" => {}
            "fvpm" => {
                positive("fluid.speed", self.fluid.speed)?;
                positive("fluid.radius", self.fluid.radius)?;
                if let Some(n) = self.fluid.particles_per_diameter
                    && !(4..=128).contains(&n)
                {
                    return bad(
                        "fluid.particles_per_diameter",
                        format!("{n}: the range is 4–128"),
                    );
                }
                if self.fluid.fluid != "water" {
                    return bad(
                        "fluid.fluid",
                        format!(
                            "{:?}: the FVPM fluid is Tait water (paper eq. 4); only \"water\"",
                            self.fluid.fluid
                        ),
                    );
                }
                if self.fluid.intensity != 0.0 {
                    return bad(
                        "fluid.intensity",
                        format!(
                            "{}: the FVPM fluid computes its own turbulence (fluid.turbulence \
                             = \"k-epsilon\" or \"laminar\"); leave it out",
                            self.fluid.intensity
                        ),
                    );
                }
                if let Some(t) = &self.fluid.turbulence
                    && !matches!(t.as_str(), "k-epsilon" | "laminar")
                {
                    return bad(
                        "fluid.turbulence",
                        format!("{t:?}: expected k-epsilon or laminar"),
                    );
                }
                if let Some(v) = self.fluid.particle_shift
                    && !(0.0..=1.0).contains(&v)
                {
                    return bad(
                        "fluid.particle_shift",
                        format!("{v}: the range is 0–1 (times the jet speed)"),
                    );
                }
                if let Some(v) = self.fluid.cfl
                    && !(0.05..=0.5).contains(&v)
                {
                    return bad(
                        "fluid.cfl",
                        format!("{v}: the range is 0.05–0.5 (the acoustic CFL number)"),
                    );
                }
                if let Some(v) = self.fluid.velocity_diffusion
                    && !(0.0..=1.0).contains(&v)
                {
                    return bad(
                        "fluid.velocity_diffusion",
                        format!("{v}: the range is 0–1 (AUSM+-up's K_u: 0.75)"),
                    );
                }
                if let Some(t) = &self.fluid.velocity_jump
                    && !matches!(t.as_str(), "reconstructed" | "consistent" | "raw")
                {
                    return bad(
                        "fluid.velocity_jump",
                        format!("{t:?}: expected reconstructed, consistent or raw"),
                    );
                }
                if let Some(t) = &self.fluid.inlet_profile
                    && !matches!(t.as_str(), "uniform" | "pipe" | "developed")
                {
                    return bad(
                        "fluid.inlet_profile",
                        format!("{t:?}: expected uniform, pipe or developed"),
                    );
                }
                match self.fluid.formulation.as_deref() {
                    None | Some("axisymmetric") => {}
                    Some("3d") => {
                        let f = &self.fluid;
                        if let Some(k) = &f.kernel
                            && !matches!(k.as_str(), "cube" | "sphere")
                        {
                            return bad("fluid.kernel", format!("{k:?}: expected cube or sphere"));
                        }
                        if let Some(d) = &f.domain
                            && !matches!(d.as_str(), "whole" | "quarter")
                        {
                            return bad(
                                "fluid.domain",
                                format!("{d:?}: expected whole or quarter"),
                            );
                        }
                    }
                    Some(t) => {
                        return bad(
                            "fluid.formulation",
                            format!("{t:?}: expected axisymmetric or 3d"),
                        );
                    }
                }
                if self.fluid.formulation.as_deref() != Some("3d") {
                    for (key, set) in [
                        ("fluid.kernel", self.fluid.kernel.is_some()),
                        ("fluid.domain", self.fluid.domain.is_some()),
                    ] {
                        if set {
                            return bad(key, "only for formulation = \"3d\"".into());
                        }
                    }
                }
            }
            m => {
                return bad(
                    "fluid.model",
                    format!("{m:?}: expected impinging-jet, fvpm, imported, uniform or still"),
                );
            }
        }
        if self.fluid.model != "fvpm" {
            let f = &self.fluid;
            for (key, set, also) in [
                (
                    "fluid.turbulence",
                    f.turbulence.is_some(),
                    "; the analytic jet's is fluid.intensity",
                ),
                ("fluid.particle_shift", f.particle_shift.is_some(), ""),
                ("fluid.cfl", f.cfl.is_some(), ""),
                (
                    "fluid.velocity_diffusion",
                    f.velocity_diffusion.is_some(),
                    "",
                ),
                ("fluid.velocity_jump", f.velocity_jump.is_some(), ""),
                ("fluid.inlet_profile", f.inlet_profile.is_some(), ""),
                ("fluid.formulation", f.formulation.is_some(), ""),
                ("fluid.kernel", f.kernel.is_some(), ""),
                ("fluid.domain", f.domain.is_some(), ""),
                (
                    "fluid.particles_per_diameter",
                    f.particles_per_diameter.is_some(),
                    "",
                ),
            ] {
                if set {
                    return bad(
                        key,
                        format!(
                            "only for model = \"fvpm\" (this scene's is {:?}{also})",
                            f.model
                        ),
                    );
                }
            }
        }
        if self.fluid.model != "imported" {
            let f = &self.fluid;
            for (key, set) in [
                ("fluid.file", f.file.is_some()),
                ("fluid.axisymmetric", f.axisymmetric),
                ("fluid.axis", f.axis.is_some()),
                ("fluid.origin", f.origin.is_some()),
                ("fluid.velocity", f.velocity.is_some()),
                ("fluid.volume_fraction", f.volume_fraction.is_some()),
                ("fluid.pressure", f.pressure.is_some()),
            ] {
                if set {
                    return bad(
                        key,
                        format!(
                            "only for model = \"imported\" (this scene's is {:?})",
                            f.model
                        ),
                    );
                }
            }
        }
        if let Some(h) = self.fluid.standoff {
            positive("fluid.standoff", h)?;
        }
        if !(self.fluid.intensity.is_finite() && (0.0..1.0).contains(&self.fluid.intensity)) {
            return bad(
                "fluid.intensity",
                format!("{}: must lie in [0, 1)", self.fluid.intensity),
            );
        }
        if crate::sediment::Fluid::builtin(&self.fluid.fluid).is_none() {
            return bad(
                "fluid.fluid",
                format!(
                    "{:?}: built in: {}",
                    self.fluid.fluid,
                    crate::sediment::BUILTIN_FLUIDS.join(", ")
                ),
            );
        }
        if protocol::SedimentCard::builtin(&self.sediment.material).is_none() {
            return bad(
                "sediment.material",
                format!(
                    "{:?}: built in: {}",
                    self.sediment.material,
                    protocol::cards::BUILTIN_SEDIMENTS.join(", ")
                ),
            );
        }
        if protocol::MaterialCard::builtin(&self.target.material).is_none() {
            return bad(
                "target.material",
                format!(
                    "{:?}: built in: {}",
                    self.target.material,
                    protocol::cards::BUILTIN_TARGETS.join(", ")
                ),
            );
        }
        if let Err(e) = self.forces() {
            return bad("sediment.forces", e);
        }
        positive(
            "sediment.mass_concentration",
            self.sediment.mass_concentration,
        )?;
        at_most(
            "sediment.mass_concentration",
            self.sediment.mass_concentration,
            MAX_MASS_CONCENTRATION,
            "10 % by mass, ~4 % by volume of quartz in water: past it the suspension is not dilute and the flow cannot ignore the sediments",
        )?;
        if self.sediment.count == 0 {
            return bad("sediment.count", "0: at least one sediment".into());
        }
        if let Err(e) = self.sizes() {
            return bad("sediment.size", e.to_string());
        }
        positive("target.plate", self.target.plate)?;
        positive("target.wall_spacing", self.target.wall_spacing)?;
        if self.target.wall_spacing > self.target.plate {
            return bad("target.wall_spacing", "larger than the plate".into());
        }
        let cells = self.target.plate / self.target.wall_spacing;
        if cells > MAX_WALL_CELLS {
            return bad(
                "target.wall_spacing",
                format!(
                    "{}: the plate would have {cells:.0} cells a side, at most {MAX_WALL_CELLS} ({}² cells already write a ~100 MB wall.csv); use at least plate / {MAX_WALL_CELLS} = {:e} m",
                    self.target.wall_spacing,
                    MAX_WALL_CELLS,
                    self.target.plate / MAX_WALL_CELLS
                ),
            );
        }
        let s = &self.closure.source;
        if !(s == "correlation"
            || s == "adaptive"
            || s.starts_with("table:")
            || s.starts_with("mcap:"))
        {
            return bad(
                "closure.source",
                format!("{s:?}: expected correlation, adaptive, table:FILE or mcap:FILE"),
            );
        }
        positive("closure.tolerance", self.closure.tolerance)?;
        if !matches!(self.closure.fidelity.as_str(), "correlation" | "fvpm") {
            return bad(
                "closure.fidelity",
                format!("{:?}: expected correlation or fvpm", self.closure.fidelity),
            );
        }
        if self.closure.budget == 0 {
            return bad("closure.budget", "0: at least one micro run".into());
        }
        if let Some(v) = self.closure.min_sample_speed {
            positive("closure.min_sample_speed", v)?;
        }
        positive("numerics.dt_factor", self.numerics.dt_factor)?;
        at_most(
            "numerics.dt_factor",
            self.numerics.dt_factor,
            MAX_DT_FACTOR,
            "a step of at most a quarter of the jet's transit time r0/V: larger steps cross the jet in a few steps and change the impacts",
        )?;
        positive("numerics.max_time", self.numerics.max_time)?;
        if self.numerics.max_impacts == 0 {
            return bad("numerics.max_impacts", "0: at least one".into());
        }
        Ok(())
    }

    /// The force set.
    pub fn forces(&self) -> Result<ForceSet, String> {
        ForceSet::from_names(self.sediment.forces.iter().map(String::as_str))
    }

    /// The size law.
    pub fn sizes(&self) -> Result<Weibull, String> {
        let z = &self.sediment.size;
        if z.distribution != "weibull" {
            return Err(format!("distribution {:?}: only weibull", z.distribution));
        }
        let basis = match z.basis.as_str() {
            "number" => Basis::Number,
            "mass" => Basis::Mass,
            b => return Err(format!("basis {b:?}: expected number or mass")),
        };
        Weibull::new(z.scale, z.shape, z.min, z.max, basis).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = include_str!("../../scenes/jet_analytic.toml");

    #[test]
    fn the_shipped_scene_parses() {
        let s = Scene::parse(GOOD, "jet_analytic.toml").unwrap();
        assert_eq!(s.fluid.model, "impinging-jet");
        assert_eq!(s.target.material, "copper-c1020");
        assert!(s.forces().unwrap().drag);
    }

    #[test]
    fn bad_scenes_name_the_key() {
        for (from, to, needle) in [
            ("plate = 10e-3", "plate = -10e-3", "target.plate"),
            ("plate = 10e-3", "plate = 10e-3\ncolour = 3", "colour"),
            (
                "material = \"silica\"",
                "material = \"mud\"",
                "sediment.material",
            ),
            ("\"lift\",", "\"magnus\",", "magnus"),
            (
                "source = \"correlation\"",
                "source = \"oracle\"",
                "closure.source",
            ),
            ("basis = \"mass\"", "basis = \"volume\"", "volume"),
            (
                "model = \"impinging-jet\"",
                "model = \"vortex\"",
                "fluid.model",
            ),
            (
                "model = \"impinging-jet\"",
                "model = \"fvpm\"",
                "computes its own turbulence",
            ),
            // Impossible values name their limit.
            ("dt_factor = 0.05", "dt_factor = 100", "at most 0.25"),
            (
                "mass_concentration = 0.010101",
                "mass_concentration = 1e6",
                "not dilute",
            ),
            ("wall_spacing = 1e-4", "wall_spacing = 1e-9", "at most 2000"),
            (
                "speed = 10.0",
                "",
                "fluid.speed: 0 (missing from the scene?)",
            ),
        ] {
            assert!(GOOD.contains(from), "{from}");
            let text = GOOD.replacen(from, to, 1);
            let e = Scene::parse(&text, "x.toml").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("x.toml"), "{to}: {e}");
        }
    }

    const FVPM: &str = include_str!("../../scenes/jet_fvpm.toml");

    #[test]
    fn fvpm_scenes_parse_and_their_mistakes_are_named() {
        let s = Scene::parse(FVPM, "jet_fvpm.toml").unwrap();
        assert_eq!(s.fluid.model, "fvpm");
        assert_eq!(s.fluid.particles_per_diameter, Some(32));
        for (from, to, needle) in [
            (
                "particles_per_diameter = 32",
                "particles_per_diameter = 2",
                "fluid.particles_per_diameter: 2: the range is 4–128",
            ),
            (
                "standoff = 5e-3",
                "standoff = 5e-3\nintensity = 0.05",
                "computes its own turbulence",
            ),
            (
                "turbulence = \"k-epsilon\"",
                "turbulence = \"k-omega\"",
                "fluid.turbulence: \"k-omega\": expected k-epsilon or laminar",
            ),
            ("fluid = \"water\"", "fluid = \"air\"", "only \"water\""),
            (
                "inlet_profile = \"uniform\"",
                "inlet_profile = \"parabolic\"",
                "fluid.inlet_profile: \"parabolic\": expected uniform, pipe or developed",
            ),
            (
                "particle_shift = 0.1",
                "particle_shift = -0.1",
                "fluid.particle_shift: -0.1: the range is 0–1",
            ),
            (
                "cfl = 0.25",
                "cfl = 0.7",
                "fluid.cfl: 0.7: the range is 0.05–0.5",
            ),
            (
                "velocity_diffusion = 0.75",
                "velocity_diffusion = 2",
                "fluid.velocity_diffusion: 2: the range is 0–1",
            ),
            (
                "velocity_jump = \"reconstructed\"",
                "velocity_jump = \"limited\"",
                "fluid.velocity_jump: \"limited\": expected reconstructed, consistent or raw",
            ),
            (
                "standoff = 5e-3",
                "standoff = 5e-3\nfile = \"f.vtk\"",
                "fluid.file: only for model = \"imported\"",
            ),
            (
                "standoff = 5e-3",
                "standoff = 5e-3\nformulation = \"2d\"",
                "fluid.formulation: \"2d\": expected axisymmetric or 3d",
            ),
        ] {
            assert!(FVPM.contains(from), "{from}");
            let text = FVPM.replacen(from, to, 1);
            let e = Scene::parse(&text, "x.toml").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("x.toml"), "{to}: {e}");
        }
        // 3-D: k–ε or laminar, any inlet profile, every velocity jump.
        let turbulent = FVPM.replacen(
            "standoff = 5e-3",
            "standoff = 5e-3\nformulation = \"3d\"",
            1,
        );
        let s = Scene::parse(&turbulent, "x.toml").unwrap();
        assert_eq!(s.fluid.turbulence.as_deref(), Some("k-epsilon"));
        let piped =
            turbulent.replacen("inlet_profile = \"uniform\"", "inlet_profile = \"pipe\"", 1);
        let s = Scene::parse(&piped, "x.toml").unwrap();
        assert_eq!(s.fluid.inlet_profile.as_deref(), Some("pipe"));
        let laminar = FVPM
            .replacen("turbulence = \"k-epsilon\"", "turbulence = \"laminar\"", 1)
            .replacen(
                "standoff = 5e-3",
                "standoff = 5e-3\nformulation = \"3d\"",
                1,
            );
        let s = Scene::parse(&laminar, "x.toml").unwrap();
        assert_eq!(s.fluid.formulation.as_deref(), Some("3d"));
        let quarter = laminar.replacen(
            "formulation = \"3d\"",
            "formulation = \"3d\"\nkernel = \"sphere\"\ndomain = \"quarter\"",
            1,
        );
        let s = Scene::parse(&quarter, "x.toml").unwrap();
        assert_eq!(
            (s.fluid.kernel.as_deref(), s.fluid.domain.as_deref()),
            (Some("sphere"), Some("quarter"))
        );
        for (to, needle) in [
            (
                "kernel = \"box\"",
                "fluid.kernel: \"box\": expected cube or sphere",
            ),
            (
                "domain = \"half\"",
                "fluid.domain: \"half\": expected whole or quarter",
            ),
        ] {
            let text = laminar.replacen(
                "formulation = \"3d\"",
                &format!("formulation = \"3d\"\n{to}"),
                1,
            );
            let e = Scene::parse(&text, "x.toml").unwrap_err().to_string();
            assert!(e.contains(needle), "{to}: {e}");
        }
        let e = Scene::parse(
            &FVPM.replacen(
                "standoff = 5e-3",
                "standoff = 5e-3\ndomain = \"quarter\"",
                1,
            ),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("fluid.domain: only for formulation = \"3d\""),
            "{e}"
        );
        let consistent = laminar.replacen(
            "velocity_jump = \"reconstructed\"",
            "velocity_jump = \"consistent\"",
            1,
        );
        let s = Scene::parse(&consistent, "x.toml").unwrap();
        assert_eq!(s.fluid.velocity_jump.as_deref(), Some("consistent"));
        let e = Scene::parse(
            &GOOD.replacen(
                "standoff = 5e-3",
                "standoff = 5e-3\nformulation = \"3d\"",
                1,
            ),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("fluid.formulation: only for model = \"fvpm\""),
            "{e}"
        );
        // The knob is the FVPM fluid's only.
        let text = GOOD.replacen(
            "standoff = 5e-3",
            "standoff = 5e-3\nparticles_per_diameter = 8",
            1,
        );
        let e = Scene::parse(&text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("only for model = \"fvpm\""), "{e}");
    }
}
