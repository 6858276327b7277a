//! The flow the sediments move in: one interface giving, at a point and time, the fluid
//! velocity, its material derivative Du_f/Dt (without the hydrostatic part: buoyancy is
//! its own force), the vorticity, and the turbulence k and ε. Implemented: still fluid,
//! uniform flow, the planar stagnation-point flow (inviscid or Hiemenz), the analytic
//! impinging jet, and frozen fields imported from CSV or legacy VTK grids; the FVPM fluid
//! will plug into the same trait.

use serde::Serialize;

/// The flow at one point.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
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
}

/// A flow field.
pub trait FlowField: Send + Sync {
    /// The flow at position `x` (m) and time `t` (s).
    fn sample(&self, x: [f64; 3], t: f64) -> FlowSample;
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

/// A frozen flow imported from points on a rectilinear grid (every combination of the
/// distinct x, y and z values present once), interpolated trilinearly. CSV: a header with
/// `x,y,z,ux,uy,uz` and optionally `k,epsilon` (m, m/s, m²/s², m²/s³), any column order.
/// Du_f/Dt = (u·∇)u and the vorticity are computed at the grid nodes by central
/// differences (one-sided at the edges) and interpolated the same way. Outside the grid the
/// fluid is at rest.
#[derive(Debug, Clone)]
pub struct Gridded {
    axes: [Vec<f64>; 3],
    /// Per node: velocity, acceleration, vorticity, k, ε.
    nodes: Vec<[f64; 11]>,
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
        let mut nodes = vec![[f64::NAN; 11]; pts.len()];
        for (x, v) in &pts {
            let i = (at(0, x[0]) * n[1] + at(1, x[1])) * n[2] + at(2, x[2]);
            if !nodes[i][0].is_nan() {
                return Err(bad(0, format!("point {x:?} given twice")));
            }
            nodes[i] = [v[0], v[1], v[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, v[3], v[4]];
        }
        let mut g = Gridded { axes, nodes };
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

    /// Reads a legacy ASCII VTK file: `DATASET RECTILINEAR_GRID` (X/Y/Z_COORDINATES) or
    /// `STRUCTURED_POINTS` (ORIGIN, SPACING), with `POINT_DATA` holding a `VECTORS` array
    /// (named `velocity` or `U`, else the first one) and optionally `SCALARS k` and
    /// `SCALARS epsilon` (x varies fastest, as VTK orders points).
    pub fn from_vtk(path: &std::path::Path) -> Result<Self, FieldError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| FieldError::Io {
            path: p.clone(),
            cause: e,
        })?;
        Self::parse_vtk(&text, &p)
    }

    /// Parses legacy ASCII VTK text; `origin` names it in errors.
    pub fn parse_vtk(text: &str, origin: &str) -> Result<Self, FieldError> {
        let bad = |reason: String| FieldError::Bad {
            path: origin.into(),
            line: 0,
            reason,
        };
        let mut lines = text.lines();
        let head = lines.next().unwrap_or("");
        if !head.starts_with("# vtk DataFile") {
            return Err(bad(
                "not a legacy VTK file (no \"# vtk DataFile\" header)".into()
            ));
        }
        let _title = lines.next();
        if lines.next().map(str::trim) != Some("ASCII") {
            return Err(bad("only ASCII legacy VTK files are read".into()));
        }
        let toks: Vec<&str> = lines.flat_map(str::split_whitespace).collect();
        let mut i = 0usize;
        let next = |i: &mut usize| -> Result<&str, FieldError> {
            let t = toks
                .get(*i)
                .copied()
                .ok_or_else(|| bad("unexpected end of file".into()))?;
            *i += 1;
            Ok(t)
        };
        let num = |i: &mut usize| -> Result<f64, FieldError> {
            let t = next(i)?;
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("{t:?} is not a finite number")))
        };
        let count = |i: &mut usize| -> Result<usize, FieldError> {
            let t = next(i)?;
            t.parse::<usize>()
                .map_err(|_| bad(format!("{t:?} is not a count")))
        };
        if next(&mut i)? != "DATASET" {
            return Err(bad("expected DATASET".into()));
        }
        let kind = next(&mut i)?.to_string();
        let mut dims = [0usize; 3];
        let mut axes: [Vec<f64>; 3] = Default::default();
        let (mut origin_p, mut spacing) = ([0.0f64; 3], [1.0f64; 3]);
        let mut n_points = 0usize;
        let mut vectors: Option<Vec<f64>> = None;
        let mut scalars: std::collections::HashMap<String, Vec<f64>> = Default::default();
        while i < toks.len() {
            match next(&mut i)? {
                "DIMENSIONS" => {
                    for d in &mut dims {
                        *d = count(&mut i)?;
                    }
                }
                c @ ("X_COORDINATES" | "Y_COORDINATES" | "Z_COORDINATES") => {
                    let d = (c.as_bytes()[0] - b'X') as usize;
                    let n = count(&mut i)?;
                    next(&mut i)?; // type
                    axes[d] = (0..n).map(|_| num(&mut i)).collect::<Result<_, _>>()?;
                }
                "ORIGIN" => origin_p = [num(&mut i)?, num(&mut i)?, num(&mut i)?],
                "SPACING" | "ASPECT_RATIO" => spacing = [num(&mut i)?, num(&mut i)?, num(&mut i)?],
                "POINT_DATA" => n_points = count(&mut i)?,
                "VECTORS" => {
                    let name = next(&mut i)?.to_string();
                    next(&mut i)?;
                    let v: Vec<f64> = (0..3 * n_points)
                        .map(|_| num(&mut i))
                        .collect::<Result<_, _>>()?;
                    if vectors.is_none() || name == "velocity" || name == "U" {
                        vectors = Some(v);
                    }
                }
                "SCALARS" => {
                    let name = next(&mut i)?.to_string();
                    next(&mut i)?;
                    // Optional component count, then LOOKUP_TABLE name.
                    let mut t = next(&mut i)?;
                    if t.parse::<usize>().is_ok() {
                        t = next(&mut i)?;
                    }
                    if t != "LOOKUP_TABLE" {
                        return Err(bad(format!(
                            "SCALARS {name}: expected LOOKUP_TABLE, found {t:?}"
                        )));
                    }
                    next(&mut i)?;
                    let v: Vec<f64> = (0..n_points)
                        .map(|_| num(&mut i))
                        .collect::<Result<_, _>>()?;
                    scalars.insert(name, v);
                }
                other => return Err(bad(format!("unsupported VTK keyword {other:?}"))),
            }
        }
        match kind.as_str() {
            "RECTILINEAR_GRID" => {}
            "STRUCTURED_POINTS" => {
                for d in 0..3 {
                    axes[d] = (0..dims[d])
                        .map(|k| origin_p[d] + k as f64 * spacing[d])
                        .collect();
                }
            }
            k => {
                return Err(bad(format!(
                    "DATASET {k}: only RECTILINEAR_GRID and STRUCTURED_POINTS"
                )));
            }
        }
        for d in 0..3 {
            if axes[d].len() != dims[d] || dims[d] < 2 {
                return Err(bad(format!(
                    "axis {d}: {} coordinates for dimension {} (at least 2 needed)",
                    axes[d].len(),
                    dims[d]
                )));
            }
            if axes[d].windows(2).any(|w| w[1] <= w[0]) {
                return Err(bad(format!("axis {d}: coordinates not increasing")));
            }
        }
        let n = dims[0] * dims[1] * dims[2];
        if n_points != n {
            return Err(bad(format!(
                "POINT_DATA {n_points}, the grid has {n} points"
            )));
        }
        let v = vectors.ok_or_else(|| bad("no VECTORS (the velocity)".into()))?;
        let k = scalars.get("k");
        let e = scalars.get("epsilon");
        let mut nodes = vec![[0.0f64; 11]; n];
        for iz in 0..dims[2] {
            for iy in 0..dims[1] {
                for ix in 0..dims[0] {
                    let src = (iz * dims[1] + iy) * dims[0] + ix;
                    let dst = (ix * dims[1] + iy) * dims[2] + iz;
                    let node = &mut nodes[dst];
                    node[..3].copy_from_slice(&v[3 * src..3 * src + 3]);
                    node[9] = k.map_or(0.0, |k| k[src]);
                    node[10] = e.map_or(0.0, |e| e[src]);
                }
            }
        }
        let mut g = Gridded { axes, nodes };
        g.derivatives();
        Ok(g)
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
                    let u = &self.nodes[self.index(i)];
                    let o = &mut out[self.index(i)];
                    for c in 0..3 {
                        o[3 + c] = u[0] * g[c][0] + u[1] * g[c][1] + u[2] * g[c][2];
                    }
                    o[6] = g[2][1] - g[1][2];
                    o[7] = g[0][2] - g[2][0];
                    o[8] = g[1][0] - g[0][1];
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
        let mut v = [0.0f64; 11];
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
        FlowSample {
            velocity: [v[0], v[1], v[2]],
            acceleration: [v[3], v[4], v[5]],
            vorticity: [v[6], v[7], v[8]],
            k: v[9],
            epsilon: v[10],
        }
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

    #[test]
    fn a_vtk_grid_reads_like_the_csv_one() {
        let a = 50.0;
        let (nx, ny, nz) = (6usize, 3usize, 5usize);
        let mut vtk = format!(
            "# vtk DataFile Version 3.0\nstagnation\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS {nx} {ny} {nz}\nORIGIN -1e-3 -1e-4 0\nSPACING 4e-4 1e-4 2e-4\nPOINT_DATA {}\nVECTORS velocity double\n",
            nx * ny * nz
        );
        for iz in 0..nz {
            for _iy in 0..ny {
                for ix in 0..nx {
                    let (x, z) = (-1e-3 + 4e-4 * ix as f64, 2e-4 * iz as f64);
                    vtk.push_str(&format!("{} 0 {}\n", a * x, -a * z));
                }
            }
        }
        vtk.push_str("SCALARS k double 1\nLOOKUP_TABLE default\n");
        for _ in 0..nx * ny * nz {
            vtk.push_str("0.01\n");
        }
        let g = Gridded::parse_vtk(&vtk, "field.vtk").unwrap();
        let exact = Stagnation::inviscid(a);
        for p in [[1.3e-4, 0.0, 3.3e-4], [-7e-4, 5e-5, 1e-4]] {
            let (s, e) = (g.sample(p, 0.0), exact.sample(p, 0.0));
            for c in 0..3 {
                assert!((s.velocity[c] - e.velocity[c]).abs() < 1e-12, "{p:?}");
                assert!((s.acceleration[c] - e.acceleration[c]).abs() < 1e-9);
            }
            assert!((s.k - 0.01).abs() < 1e-15);
        }
        for (text, needle) in [
            ("solid\n", "legacy VTK"),
            ("# vtk DataFile Version 3.0\nx\nBINARY\n", "ASCII"),
            (
                "# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\n",
                "UNSTRUCTURED_GRID",
            ),
        ] {
            let e = Gridded::parse_vtk(text, "f.vtk").unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
    }
}
