//! The flow the sediments move in: one interface giving, at a point and time, the fluid
//! velocity, its material derivative Du_f/Dt (without the hydrostatic part: buoyancy is
//! its own force), the vorticity, and the turbulence k and ε. Implemented: still fluid,
//! uniform flow, the planar stagnation-point flow (inviscid or Hiemenz), the analytic
//! impinging jet, and frozen fields imported from CSV points on a rectilinear grid or from
//! VTK files (legacy and XML; `vtk` module) on structured grids (trilinear) or unstructured
//! meshes (`mesh` module), placed in the scene's frame or revolved about an axis
//! ([`Placed`]); the FVPM fluid's averaged jet is read as such an imported field
//! ([`fvpm`]).

use serde::Serialize;

pub mod fvpm;
pub mod mesh;
pub mod vtk;

/// The flow at one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlowSample {
    /// Fluid velocity, m/s.
    pub velocity: [f64; 3],
    /// Material derivative of the velocity Du_f/Dt (no hydrostatic part), m/s².
    pub acceleration: [f64; 3],
    /// Vorticity ∇ × u_f, 1/s.
    pub vorticity: [f64; 3],
    /// Turbulent kinetic energy k, m²/s².
    pub k: f64,
    /// Dissipation rate ε, m²/s³.
    pub epsilon: f64,
    /// Volume fraction of the liquid (VOF fields; 1 in a single-phase flow),
    /// dimensionless: below one half the point is in the gas.
    pub liquid_fraction: f64,
}

impl Default for FlowSample {
    /// Liquid at rest, laminar.
    fn default() -> Self {
        Self {
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
            vorticity: [0.0; 3],
            k: 0.0,
            epsilon: 0.0,
            liquid_fraction: 1.0,
        }
    }
}

/// Values an imported field carries per point, in this order: velocity (3), Du/Dt (3),
/// vorticity (3), k, ε, liquid fraction.
pub(crate) const POINT_VALUES: usize = 12;

/// The sample that interpolated point values (in [`POINT_VALUES`] order) stand for.
pub(crate) fn sample_of(v: &[f64; POINT_VALUES]) -> FlowSample {
    FlowSample {
        velocity: [v[0], v[1], v[2]],
        acceleration: [v[3], v[4], v[5]],
        vorticity: [v[6], v[7], v[8]],
        k: v[9],
        epsilon: v[10],
        liquid_fraction: v[11],
    }
}

/// Fills a point's Du/Dt = (∇u)·u and ω = ∇ × u from its velocity gradient
/// `g[c][d] = ∂u_c/∂x_d` (a steady field).
pub(crate) fn derive(v: &mut [f64; POINT_VALUES], g: &[[f64; 3]; 3]) {
    for c in 0..3 {
        v[3 + c] = g[c][0] * v[0] + g[c][1] * v[1] + g[c][2] * v[2];
    }
    v[6] = g[2][1] - g[1][2];
    v[7] = g[0][2] - g[2][0];
    v[8] = g[1][0] - g[0][1];
}

/// A flow field.
pub trait FlowField: Send + Sync {
    /// The flow at position `x` (m) and time `t` (s).
    fn sample(&self, x: [f64; 3], t: f64) -> FlowSample;

    /// The static pressure above the ambient at `x` (Pa), where the field carries one
    /// (imported fields with a pressure array); the grains do not need it (the
    /// pressure-gradient force uses Du/Dt), the plate-load check does.
    fn pressure(&self, _x: [f64; 3]) -> Option<f64> {
        None
    }
}

/// Fluid at rest.
#[derive(Debug, Clone, Copy, Default)]
pub struct Still;

impl FlowField for Still {
    fn sample(&self, _x: [f64; 3], _t: f64) -> FlowSample {
        FlowSample::default()
    }
}

/// Uniform flow at a fixed velocity, laminar.
#[derive(Debug, Clone, Copy)]
pub struct Uniform {
    /// Velocity, m/s.
    pub velocity: [f64; 3],
}

impl FlowField for Uniform {
    fn sample(&self, _x: [f64; 3], _t: f64) -> FlowSample {
        FlowSample {
            velocity: self.velocity,
            ..FlowSample::default()
        }
    }
}

/// An axisymmetric liquid jet of speed `speed` and radius `r0` falling along −z onto a
/// plate at z = 0, as a piecewise potential-flow model:
///
/// * **jet column** (z ≥ r0, r ≤ r0): u = (0, 0, −V);
/// * **stagnation region** (z < r0, r < 2 r0, above the film): the axisymmetric
///   stagnation-point flow u_r = a r, u_z = −2 a z with a = V / (2 r0), which matches the
///   jet on the axis at z = r0 and reaches the jet speed u_r = V at r = 2 r0;
///   Du/Dt = (a² r, 4 a² z);
/// * **wall film** (r ≥ 2 r0, z ≤ h(r) = r0² / (2 r)): radial plug flow u_r = V, the film
///   thickness following from mass conservation π r0² V = 2π r h V;
/// * elsewhere: ambient fluid at rest.
///
/// Inside the jet, stagnation region and film the turbulence is k = 1.5 (I V)² with
/// intensity I, ε = C_µ^{3/4} k^{3/2} / l with l = 0.1 r0; zero outside. Vorticity is zero
/// (potential flow). A crude model of the paper's slurry jet, documented as such: the
/// FVPM fluid replaces it behind the same trait.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpingingJet {
    /// Jet speed V, m/s.
    pub speed: f64,
    /// Nozzle (jet) radius r0, m.
    pub radius: f64,
    /// Turbulence intensity I, dimensionless.
    pub intensity: f64,
}

impl ImpingingJet {
    /// Film thickness at radius `r`, m.
    pub fn film_thickness(&self, r: f64) -> f64 {
        self.radius * self.radius / (2.0 * r.max(1e-300))
    }

    fn turbulence(&self) -> (f64, f64) {
        let k = 1.5 * (self.intensity * self.speed).powi(2);
        if k <= 0.0 {
            return (0.0, 0.0);
        }
        let l = 0.1 * self.radius;
        (k, crate::sediment::eddy::C_MU_34 * k.powf(1.5) / l)
    }
}

impl FlowField for ImpingingJet {
    fn sample(&self, x: [f64; 3], _t: f64) -> FlowSample {
        let (v, r0) = (self.speed, self.radius);
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let z = x[2];
        let (er_x, er_y) = if r > 0.0 {
            (x[0] / r, x[1] / r)
        } else {
            (0.0, 0.0)
        };
        let radial = |ur: f64, uz: f64| [ur * er_x, ur * er_y, uz];
        let (k, eps) = self.turbulence();
        let inside = |velocity: [f64; 3], acceleration: [f64; 3]| FlowSample {
            velocity,
            acceleration,
            vorticity: [0.0; 3],
            k,
            epsilon: eps,
            liquid_fraction: 1.0,
        };
        if z < 0.0 {
            return FlowSample::default();
        }
        if r >= 2.0 * r0 {
            return if z <= self.film_thickness(r) {
                inside(radial(v, 0.0), [0.0; 3])
            } else {
                FlowSample::default()
            };
        }
        if z < r0 {
            let a = v / (2.0 * r0);
            return inside(
                radial(a * r, -2.0 * a * z),
                radial(a * a * r, 4.0 * a * a * z),
            );
        }
        if r <= r0 {
            return inside([0.0, 0.0, -v], [0.0; 3]);
        }
        FlowSample::default()
    }
}

/// Planar stagnation-point flow against the plate z = 0, strain rate `a` (1/s), in the
/// x–z plane: inviscid, u = (a x, 0, −a z); or, with a kinematic viscosity ν, the
/// Hiemenz solution u = (a x f′(η), 0, −(a ν)^{1/2} f(η)), η = z (a/ν)^{1/2}, with
/// f‴ + f f″ − f′² + 1 = 0, f(0) = f′(0) = 0, f′(∞) = 1 (solved by shooting on f″(0) at
/// construction and tabulated; f″(0) = 1.2326). Laminar (k = ε = 0).
#[derive(Debug, Clone)]
pub struct Stagnation {
    /// Strain rate a, 1/s.
    pub strain_rate: f64,
    /// Kinematic viscosity ν, m²/s, and the Hiemenz table (f, f′, f″ at η = i Δη).
    viscous: Option<(f64, Vec<[f64; 3]>)>,
}

/// Table step and extent of the Hiemenz solution in η.
const HIEMENZ_DETA: f64 = 0.005;
const HIEMENZ_ETA_MAX: f64 = 10.0;

fn hiemenz_rhs(y: [f64; 3]) -> [f64; 3] {
    [y[1], y[2], -y[0] * y[2] + y[1] * y[1] - 1.0]
}

fn hiemenz_integrate(fpp0: f64, table: Option<&mut Vec<[f64; 3]>>) -> f64 {
    let n = (HIEMENZ_ETA_MAX / HIEMENZ_DETA) as usize;
    let h = HIEMENZ_DETA;
    let mut y = [0.0, 0.0, fpp0];
    let mut out = table;
    if let Some(t) = out.as_deref_mut() {
        t.push(y);
    }
    for _ in 0..n {
        let k1 = hiemenz_rhs(y);
        let k2 = hiemenz_rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k1[i]));
        let k3 = hiemenz_rhs(std::array::from_fn(|i| y[i] + 0.5 * h * k2[i]));
        let k4 = hiemenz_rhs(std::array::from_fn(|i| y[i] + h * k3[i]));
        y = std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        if y[1].abs() > 10.0 {
            return y[1];
        }
        if let Some(t) = out.as_deref_mut() {
            t.push(y);
        }
    }
    y[1]
}

impl Stagnation {
    /// The inviscid stagnation-point flow.
    pub fn inviscid(strain_rate: f64) -> Self {
        Self {
            strain_rate,
            viscous: None,
        }
    }

    /// The Hiemenz (viscous) stagnation-point flow.
    pub fn hiemenz(strain_rate: f64, nu: f64) -> Self {
        // Shooting: f′(η_max) − 1 changes sign across the right f″(0) within [1.2, 1.25]
        // (below 1.15 or so another branch diverges upwards too).
        let (mut lo, mut hi) = (1.2, 1.25);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if hiemenz_integrate(mid, None) > 1.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let mut table = Vec::new();
        hiemenz_integrate(0.5 * (lo + hi), Some(&mut table));
        Self {
            strain_rate,
            viscous: Some((nu, table)),
        }
    }

    /// f″(0) of the Hiemenz solution (None when inviscid).
    pub fn wall_shear_factor(&self) -> Option<f64> {
        self.viscous.as_ref().map(|(_, t)| t[0][2])
    }

    fn profile(&self, eta: f64) -> [f64; 3] {
        let (_, t) = self.viscous.as_ref().expect("viscous");
        let x = eta / HIEMENZ_DETA;
        let i = x.floor() as usize;
        if i + 1 >= t.len() {
            // Far field: f ≈ η − 0.6479, f′ = 1, f″ = 0.
            let last = t[t.len() - 1];
            return [
                last[0] + (eta - HIEMENZ_DETA * (t.len() - 1) as f64),
                1.0,
                0.0,
            ];
        }
        let w = x - i as f64;
        std::array::from_fn(|k| t[i][k] * (1.0 - w) + t[i + 1][k] * w)
    }
}

impl FlowField for Stagnation {
    fn sample(&self, x: [f64; 3], _t: f64) -> FlowSample {
        let a = self.strain_rate;
        let z = x[2].max(0.0);
        match &self.viscous {
            None => FlowSample {
                velocity: [a * x[0], 0.0, -a * z],
                acceleration: [a * a * x[0], 0.0, a * a * z],
                ..FlowSample::default()
            },
            Some((nu, _)) => {
                let s = (a / nu).sqrt();
                let [f, fp, fpp] = self.profile(z * s);
                let root = (a * nu).sqrt();
                FlowSample {
                    velocity: [a * x[0] * fp, 0.0, -root * f],
                    acceleration: [a * a * x[0] * (fp * fp - f * fpp), 0.0, a * root * f * fp],
                    vorticity: [0.0, a * x[0] * fpp * s, 0.0],
                    ..FlowSample::default()
                }
            }
        }
    }
}

/// An imported field placed in the scene's frame, whose plate is z = 0 with the fluid
/// on +z. The file's frame: `origin` (its point at the plate centre, m) and `axis` (its
/// unit direction from the plate into the fluid); `radial` completes them (a unit
/// vector normal to `axis`) with `axis × radial`.
///
/// * **3-D**: scene point (x, y, z) is file point origin + x radial + y (axis × radial)
///   + z axis; vectors are rotated back the same way.
/// * **Axisymmetric** (a wedge or any sector of a revolved field): scene point at radius
///   r = (x² + y²)^{1/2}, azimuth φ and height z is the file point origin + r radial +
///   z axis, where `radial` lies in the file's sector (its mid-plane, found from the
///   mesh); a vector's radial, azimuthal and axial components there are turned by φ.
///   This is exact for a field that is axisymmetric, and Du/Dt and ω, computed in the
///   file's 3-D frame in the sector, carry their hoop terms.
pub struct Placed {
    inner: Box<dyn FlowField>,
    origin: [f64; 3],
    /// radial, axis × radial, axis.
    basis: [[f64; 3]; 3],
    axisymmetric: bool,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = dot(a, a).sqrt();
    (n > 0.0 && n.is_finite()).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

impl Placed {
    /// Places `inner`. `axis` need not be unit (it is normalised; zero is refused);
    /// `points` (the file's mesh points) give the sector's mid-plane for an axisymmetric
    /// field: the mean of their unit radial directions when it is clearly one direction
    /// (length > 0.5: a sector narrower than about 240°), else the file's x (or y when the
    /// axis is along x) projected normal to the axis — as for a 3-D placement.
    pub fn new(
        inner: Box<dyn FlowField>,
        origin: [f64; 3],
        axis: [f64; 3],
        axisymmetric: bool,
        points: &[[f64; 3]],
    ) -> Result<Self, String> {
        let a = unit(axis).ok_or_else(|| format!("axis {axis:?}: not a direction"))?;
        let perp = |v: [f64; 3]| {
            let d = dot(v, a);
            [v[0] - d * a[0], v[1] - d * a[1], v[2] - d * a[2]]
        };
        let fallback = || {
            let x = if a[0].abs() > 0.9 {
                [0.0, 1.0, 0.0]
            } else {
                [1.0, 0.0, 0.0]
            };
            unit(perp(x)).expect("normal to the axis")
        };
        let mut radial = fallback();
        if axisymmetric {
            let mut m = [0.0; 3];
            let mut n = 0usize;
            for p in points {
                if let Some(u) = unit(perp([p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]]))
                {
                    m = [m[0] + u[0], m[1] + u[1], m[2] + u[2]];
                    n += 1;
                }
            }
            if n > 0 {
                let mean = [m[0] / n as f64, m[1] / n as f64, m[2] / n as f64];
                if dot(mean, mean).sqrt() > 0.5 {
                    radial = unit(mean).expect("non-zero");
                }
            }
        }
        Ok(Self {
            inner,
            origin,
            basis: [radial, cross(a, radial), a],
            axisymmetric,
        })
    }

    /// Whether the placement changes nothing (3-D, file frame = scene frame).
    pub fn is_identity(&self) -> bool {
        !self.axisymmetric
            && self.origin == [0.0; 3]
            && self.basis == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    }

    /// The field it places.
    pub fn into_inner(self) -> Box<dyn FlowField> {
        self.inner
    }
}

impl Placed {
    /// The file point of scene point `x`.
    fn file_point(&self, x: [f64; 3]) -> [f64; 3] {
        let [e0, e1, e2] = self.basis;
        let c = if self.axisymmetric {
            [x[0].hypot(x[1]), 0.0, x[2]]
        } else {
            x
        };
        std::array::from_fn(|i| self.origin[i] + c[0] * e0[i] + c[1] * e1[i] + c[2] * e2[i])
    }
}

impl FlowField for Placed {
    fn pressure(&self, x: [f64; 3]) -> Option<f64> {
        self.inner.pressure(self.file_point(x))
    }

    fn sample(&self, x: [f64; 3], t: f64) -> FlowSample {
        let [e0, e1, e2] = self.basis;
        let o = self.origin;
        let at = |c: [f64; 3]| {
            std::array::from_fn(|i| o[i] + c[0] * e0[i] + c[1] * e1[i] + c[2] * e2[i])
        };
        if !self.axisymmetric {
            let s = self.inner.sample(at(x), t);
            let back = |v: [f64; 3]| [dot(v, e0), dot(v, e1), dot(v, e2)];
            return FlowSample {
                velocity: back(s.velocity),
                acceleration: back(s.acceleration),
                vorticity: back(s.vorticity),
                ..s
            };
        }
        let r = x[0].hypot(x[1]);
        let (c, sn) = if r > 0.0 {
            (x[0] / r, x[1] / r)
        } else {
            (1.0, 0.0)
        };
        let s = self.inner.sample(at([r, 0.0, x[2]]), t);
        let turn = |v: [f64; 3]| {
            let (vr, vt, va) = (dot(v, e0), dot(v, e1), dot(v, e2));
            [vr * c - vt * sn, vr * sn + vt * c, va]
        };
        FlowSample {
            velocity: turn(s.velocity),
            acceleration: turn(s.acceleration),
            vorticity: turn(s.vorticity),
            ..s
        }
    }
}

/// The load of a field with a pressure on the plate z = 0, against the momentum of a
/// free jet of density ρ, speed V and radius r0 brought to rest normal to the plate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlateLoad {
    /// ∫ p dA over the square plate (ambient where the field has no value), N.
    pub plate_force_n: f64,
    /// Its ratio to ρ Q V = ρ π r0² V², dimensionless.
    pub plate_force_over_rho_q_v: f64,
    /// Pressure at the plate centre, Pa.
    pub stagnation_pressure_pa: f64,
    /// Its ratio to ½ ρ V², dimensionless.
    pub stagnation_over_half_rho_v2: f64,
    /// Samples per side of the plate (midpoint rule).
    pub samples_per_side: usize,
}

/// The plate load of `flow` over a square plate of side `plate` (m), sampled at the
/// centres of `n` × `n` cells; `None` when the field has no pressure at the centre.
pub fn plate_load(
    flow: &dyn FlowField,
    plate: f64,
    n: usize,
    density: f64,
    speed: f64,
    radius: f64,
) -> Option<PlateLoad> {
    let p0 = flow.pressure([0.0; 3])?;
    let h = plate / n as f64;
    let mut force = 0.0;
    for i in 0..n {
        for j in 0..n {
            let x = [
                -0.5 * plate + (i as f64 + 0.5) * h,
                -0.5 * plate + (j as f64 + 0.5) * h,
                0.0,
            ];
            force += flow.pressure(x).unwrap_or(0.0) * h * h;
        }
    }
    let momentum = density * std::f64::consts::PI * radius * radius * speed * speed;
    Some(PlateLoad {
        plate_force_n: force,
        plate_force_over_rho_q_v: force / momentum,
        stagnation_pressure_pa: p0,
        stagnation_over_half_rho_v2: p0 / (0.5 * density * speed * speed),
        samples_per_side: n,
    })
}

/// A frozen flow imported from points on a rectilinear grid (every combination of the
/// distinct x, y and z values present once), interpolated trilinearly. CSV: a header with
/// `x,y,z,ux,uy,uz` and optionally `k,epsilon` (m, m/s, m²/s², m²/s³), any column order.
/// Du_f/Dt = (u·∇)u and the vorticity are computed at the grid nodes by central
/// differences (one-sided at the edges) and interpolated the same way. Outside the grid the
/// fluid is at rest.
#[derive(Debug, Clone)]
pub struct Gridded {
    axes: [Vec<f64>; 3],
    /// Per node: velocity, acceleration, vorticity, k, ε, liquid fraction.
    nodes: Vec<[f64; POINT_VALUES]>,
    /// Whether k and ε were given.
    turbulent: bool,
}

/// Why an imported field is refused.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// Unreadable file.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// A malformed file, naming the line.
    #[error("{path}:{line}: {reason}")]
    Bad {
        /// File.
        path: String,
        /// Line (1-based; 0 for the whole file).
        line: usize,
        /// Why.
        reason: String,
    },
}

impl Gridded {
    /// Reads a CSV field.
    pub fn from_csv(path: &std::path::Path) -> Result<Self, FieldError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| FieldError::Io {
            path: p.clone(),
            cause: e,
        })?;
        Self::parse_csv(&text, &p)
    }

    /// Parses CSV text; `origin` names it in errors.
    pub fn parse_csv(text: &str, origin: &str) -> Result<Self, FieldError> {
        let bad = |line: usize, reason: String| FieldError::Bad {
            path: origin.into(),
            line,
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or_else(|| bad(0, "empty file".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let col = |n: &str| cols.iter().position(|c| *c == n);
        let need = ["x", "y", "z", "ux", "uy", "uz"];
        let mut idx = [0usize; 6];
        for (i, n) in need.iter().enumerate() {
            idx[i] = col(n).ok_or_else(|| bad(1, format!("no column {n:?} in {header:?}")))?;
        }
        let (ik, ie) = (col("k"), col("epsilon"));
        let mut pts: Vec<([f64; 3], [f64; 5])> = Vec::new();
        for (n, l) in lines {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            let num = |i: usize| -> Result<f64, FieldError> {
                let s = f.get(i).ok_or_else(|| {
                    bad(
                        n + 1,
                        format!("{} fields, expected {}", f.len(), cols.len()),
                    )
                })?;
                let v: f64 = s
                    .parse()
                    .map_err(|_| bad(n + 1, format!("{s:?} is not a number")))?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(bad(n + 1, format!("{s:?} is not finite")))
                }
            };
            let x = [num(idx[0])?, num(idx[1])?, num(idx[2])?];
            let k = ik.map(num).transpose()?.unwrap_or(0.0);
            let e = ie.map(num).transpose()?.unwrap_or(0.0);
            if k < 0.0 || e < 0.0 {
                return Err(bad(n + 1, "negative k or epsilon".into()));
            }
            pts.push((x, [num(idx[3])?, num(idx[4])?, num(idx[5])?, k, e]));
        }
        let axes: [Vec<f64>; 3] = std::array::from_fn(|d| {
            let mut v: Vec<f64> = pts.iter().map(|p| p.0[d]).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            v
        });
        let n = [axes[0].len(), axes[1].len(), axes[2].len()];
        if n.iter().any(|&k| k < 2) {
            return Err(bad(
                0,
                format!(
                    "{}×{}×{} distinct coordinates: need at least 2 on every axis",
                    n[0], n[1], n[2]
                ),
            ));
        }
        if pts.len() != n[0] * n[1] * n[2] {
            return Err(bad(
                0,
                format!(
                    "{} points, but a rectilinear grid of {}×{}×{} needs {}",
                    pts.len(),
                    n[0],
                    n[1],
                    n[2],
                    n[0] * n[1] * n[2]
                ),
            ));
        }
        let at = |d: usize, v: f64| axes[d].partition_point(|&a| a < v);
        let mut nodes = vec![[f64::NAN; POINT_VALUES]; pts.len()];
        for (x, v) in &pts {
            let i = (at(0, x[0]) * n[1] + at(1, x[1])) * n[2] + at(2, x[2]);
            if !nodes[i][0].is_nan() {
                return Err(bad(0, format!("point {x:?} given twice")));
            }
            nodes[i] = [
                v[0], v[1], v[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, v[3], v[4], 1.0,
            ];
        }
        let mut g = Gridded {
            axes,
            nodes,
            turbulent: ik.is_some(),
        };
        g.derivatives();
        Ok(g)
    }

    /// The smallest grid spacing, m.
    pub fn min_spacing(&self) -> f64 {
        self.axes
            .iter()
            .flat_map(|a| a.windows(2).map(|w| w[1] - w[0]))
            .fold(f64::INFINITY, f64::min)
    }

    fn index(&self, i: [usize; 3]) -> usize {
        (i[0] * self.axes[1].len() + i[1]) * self.axes[2].len() + i[2]
    }

    /// A grid from arrays in VTK's point order (x fastest): the velocity (3 per point,
    /// m/s) and optionally k (m²/s²), ε (m²/s³) and the liquid fraction. The caller has
    /// checked the lengths and that every axis has at least 2 increasing coordinates.
    pub(crate) fn from_vtk_order(
        axes: [Vec<f64>; 3],
        u: &[f64],
        k: Option<&[f64]>,
        e: Option<&[f64]>,
        alpha: Option<&[f64]>,
    ) -> Self {
        let dims = [axes[0].len(), axes[1].len(), axes[2].len()];
        let n = dims[0] * dims[1] * dims[2];
        let mut nodes = vec![[0.0f64; POINT_VALUES]; n];
        for iz in 0..dims[2] {
            for iy in 0..dims[1] {
                for ix in 0..dims[0] {
                    let src = (iz * dims[1] + iy) * dims[0] + ix;
                    let dst = (ix * dims[1] + iy) * dims[2] + iz;
                    let node = &mut nodes[dst];
                    node[..3].copy_from_slice(&u[3 * src..3 * src + 3]);
                    node[9] = k.map_or(0.0, |k| k[src].max(0.0));
                    node[10] = e.map_or(0.0, |e| e[src].max(0.0));
                    node[11] = alpha.map_or(1.0, |a| a[src].clamp(0.0, 1.0));
                }
            }
        }
        let mut g = Gridded {
            axes,
            nodes,
            turbulent: k.is_some(),
        };
        g.derivatives();
        g
    }

    /// Whether the field carries k and ε.
    pub fn turbulent(&self) -> bool {
        self.turbulent
    }

    /// Grid points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether the grid has no points (never, once built).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The eight corners of the grid's box, m.
    pub fn corners(&self) -> Vec<[f64; 3]> {
        let a = &self.axes;
        let ends = |d: usize| [a[d][0], a[d][a[d].len() - 1]];
        let mut out = Vec::new();
        for x in ends(0) {
            for y in ends(1) {
                for z in ends(2) {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    /// ∂u_c/∂x_d at node i by central (edge: one-sided) differences.
    fn gradient(&self, i: [usize; 3], c: usize, d: usize) -> f64 {
        let n = self.axes[d].len();
        let (lo, hi) = (i[d].saturating_sub(1), (i[d] + 1).min(n - 1));
        let (mut a, mut b) = (i, i);
        a[d] = lo;
        b[d] = hi;
        (self.nodes[self.index(b)][c] - self.nodes[self.index(a)][c])
            / (self.axes[d][hi] - self.axes[d][lo])
    }

    fn derivatives(&mut self) {
        let n = [self.axes[0].len(), self.axes[1].len(), self.axes[2].len()];
        let mut out = self.nodes.clone();
        for i0 in 0..n[0] {
            for i1 in 0..n[1] {
                for i2 in 0..n[2] {
                    let i = [i0, i1, i2];
                    let g: [[f64; 3]; 3] =
                        std::array::from_fn(|c| std::array::from_fn(|d| self.gradient(i, c, d)));
                    derive(&mut out[self.index(i)], &g);
                }
            }
        }
        self.nodes = out;
    }
}

impl FlowField for Gridded {
    fn sample(&self, x: [f64; 3], _t: f64) -> FlowSample {
        let mut cell = [(0usize, 0.0f64); 3];
        for d in 0..3 {
            let a = &self.axes[d];
            if x[d] < a[0] || x[d] > a[a.len() - 1] {
                return FlowSample::default();
            }
            let i = a
                .partition_point(|&v| v <= x[d])
                .saturating_sub(1)
                .min(a.len() - 2);
            cell[d] = (i, (x[d] - a[i]) / (a[i + 1] - a[i]));
        }
        let mut v = [0.0f64; POINT_VALUES];
        for corner in 0..8usize {
            let b = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let w: f64 = (0..3)
                .map(|d| {
                    if b[d] == 1 {
                        cell[d].1
                    } else {
                        1.0 - cell[d].1
                    }
                })
                .product();
            if w == 0.0 {
                continue;
            }
            let node =
                &self.nodes[self.index([cell[0].0 + b[0], cell[1].0 + b[1], cell[2].0 + b[2]])];
            for (vi, ni) in v.iter_mut().zip(node) {
                *vi += w * ni;
            }
        }
        sample_of(&v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jet_model_is_continuous_where_it_says_and_conserves_mass() {
        let j = ImpingingJet {
            speed: 10.0,
            radius: 1.5e-3,
            intensity: 0.05,
        };
        let r0 = j.radius;
        // On the axis, the jet meets the stagnation flow at z = r0.
        let above = j.sample([0.0, 0.0, r0 * 1.0001], 0.0).velocity[2];
        let below = j.sample([0.0, 0.0, r0 * 0.9999], 0.0).velocity[2];
        assert!((above - below).abs() < 1e-3, "{above} {below}");
        // The stagnation flow reaches the jet speed at r = 2 r0, where the film starts.
        let s = j.sample([2.0 * r0 * 0.9999, 0.0, 0.1 * r0], 0.0).velocity[0];
        assert!((s - 10.0).abs() < 1e-2, "{s}");
        // Film flux 2π r h V equals the jet flux π r0² V at every radius.
        for r in [3e-3, 5e-3, 1e-2] {
            let q = 2.0 * std::f64::consts::PI * r * j.film_thickness(r) * 10.0;
            assert!((q / (std::f64::consts::PI * r0 * r0 * 10.0) - 1.0).abs() < 1e-12);
        }
        // The stagnation flow is divergence-free: ∂(r u_r)/(r ∂r) + ∂u_z/∂z = 2a − 2a.
        let a = 10.0 / (2.0 * r0);
        let f = j.sample([1e-3, 0.0, 0.5e-3], 0.0);
        assert!(
            (f.velocity[0] - a * 1e-3).abs() < 1e-12
                && (f.velocity[2] + 2.0 * a * 0.5e-3).abs() < 1e-12
        );
        // Du/Dt = u·∇u for the stagnation flow.
        assert!(
            (f.acceleration[0] - a * a * 1e-3).abs() < 1e-9
                && (f.acceleration[2] - 4.0 * a * a * 0.5e-3).abs() < 1e-9
        );
        // Ambient fluid is at rest and laminar.
        let out = j.sample([1e-2, 0.0, 5e-3], 0.0);
        assert_eq!(out.velocity, [0.0; 3]);
        assert_eq!(out.k, 0.0);
        assert!(f.k > 0.0 && f.epsilon > 0.0);
    }

    #[test]
    fn hiemenz_matches_its_known_constants_and_the_inviscid_far_field() {
        let h = Stagnation::hiemenz(100.0, 1e-6);
        // f″(0) = 1.23259 (Hiemenz 1911; e.g. Schlichting, Boundary-Layer Theory).
        assert!(
            (h.wall_shear_factor().unwrap() - 1.23259).abs() < 1e-4,
            "{:?}",
            h.wall_shear_factor()
        );
        // Displacement: f(η) → η − 0.64790 far from the wall.
        let eta = 8.0;
        assert!(
            (h.profile(eta)[0] - (eta - 0.6479)).abs() < 1e-3,
            "{:?}",
            h.profile(eta)
        );
        // Far from the wall the velocity is the inviscid one shifted by the displacement.
        let z = 8.0 / (100.0f64 / 1e-6).sqrt();
        let v = h.sample([1e-3, 0.0, z], 0.0).velocity;
        assert!((v[0] - 100.0 * 1e-3).abs() < 1e-6, "{v:?}");
        // No slip at the wall.
        let w = h.sample([1e-3, 0.0, 0.0], 0.0).velocity;
        assert!(w[0].abs() < 1e-12 && w[2].abs() < 1e-12);
    }

    #[test]
    fn an_imported_grid_of_the_stagnation_flow_reproduces_it() {
        // The inviscid stagnation flow is linear: trilinear interpolation is exact, and the
        // central differences of u·∇u are exact too away from the one-sided edges.
        let a = 50.0;
        let mut csv = String::from("z,y,x,uz,uy,ux,k,epsilon\n");
        for i in 0..11 {
            for j in 0..3 {
                for k in 0..9 {
                    let (x, y, z) = (
                        -1e-3 + 2e-4 * i as f64,
                        -1e-4 + 1e-4 * j as f64,
                        1e-4 * k as f64,
                    );
                    csv.push_str(&format!("{z},{y},{x},{},0,{},0.01,0.02\n", -a * z, a * x));
                }
            }
        }
        let g = Gridded::parse_csv(&csv, "field.csv").unwrap();
        let exact = Stagnation::inviscid(a);
        for p in [
            [1.3e-4, 0.0, 3.3e-4],
            [-7e-4, 5e-5, 1e-4],
            [2e-4, -2e-5, 6.5e-4],
        ] {
            let (s, e) = (g.sample(p, 0.0), exact.sample(p, 0.0));
            for c in 0..3 {
                assert!((s.velocity[c] - e.velocity[c]).abs() < 1e-12, "{p:?}");
                assert!(
                    (s.acceleration[c] - e.acceleration[c]).abs() < 1e-9,
                    "{p:?}: {:?} vs {:?}",
                    s.acceleration,
                    e.acceleration
                );
            }
            assert!(s.vorticity.iter().all(|w| w.abs() < 1e-9));
            assert!((s.k - 0.01).abs() < 1e-15 && (s.epsilon - 0.02).abs() < 1e-15);
        }
        assert_eq!(
            g.sample([0.0, 0.0, 5e-3], 0.0).velocity,
            [0.0; 3],
            "outside: at rest"
        );
    }

    #[test]
    fn bad_imported_fields_name_the_line() {
        for (text, needle) in [
            ("", "empty"),
            ("x,y,z,ux,uy\n", "\"uz\""),
            ("x,y,z,ux,uy,uz\n0,0,0,1,1,x\n", "field.csv:2"),
            (
                "x,y,z,ux,uy,uz\n0,0,0,1,1,1\n1,0,0,1,1,1\n0,1,0,1,1,1\n",
                "at least 2",
            ),
            (
                "x,y,z,ux,uy,uz\n0,0,0,1,1,1\n1,0,0,1,1,1\n0,1,0,1,1,1\n0,0,1,1,1,1\n",
                "rectilinear",
            ),
        ] {
            let e = Gridded::parse_csv(text, "field.csv")
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }
}
