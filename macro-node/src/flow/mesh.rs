//! A frozen flow on an unstructured mesh, as CFD codes write it: every cell split into
//! tetrahedra, the point data interpolated linearly (barycentric coordinates) inside the
//! tetrahedron holding the query point, found through a uniform grid of bins over the
//! tetrahedra's bounding boxes.
//!
//! * Cells: tetrahedra (VTK 10), voxels (11), hexahedra (12), wedges/prisms (13) and
//!   pyramids (14), split into 1, 6, 6, 3 and 2 tetrahedra (hexahedra around their 0–6
//!   diagonal). Other cells are refused by name: polyhedra (42; write them decomposed,
//!   e.g. `foamToVTK -poly-decomp`), quadratic cells, and 2-D cells (a planar slice; write
//!   the 3-D wedge instead). Degenerate tetrahedra (collapsed wedge faces on an axis) are
//!   dropped.
//! * Data: point data is used as it is; a quantity given only as cell data is
//!   reconstructed at the points as the volume-weighted mean of the cells around each
//!   point (first order: a cell value stands for the whole cell).
//! * Derived at import, once: the velocity gradient ∇u per tetrahedron (constant in it),
//!   averaged at each point weighted by volume; then Du/Dt = (∇u)·u and ω = ∇ × u at the
//!   points, interpolated like the data. A steady field: ∂u/∂t = 0.
//! * Outside the mesh the fluid is at rest and liquid (as the gridded import).
//!
//! The gaps that non-matching splits of non-planar neighbouring faces leave (of the
//! order of the faces' warp) are closed by accepting the candidate tetrahedron whose
//! worst barycentric coordinate is least negative when it is above −[`GAP_TOLERANCE`].

use super::{FieldError, FlowSample, POINT_VALUES as NV, derive, sample_of};

/// Barycentric coordinate below which a point is outside a tetrahedron even as the
/// closest candidate (a gap between non-matching face splits).
pub const GAP_TOLERANCE: f64 = 1e-3;

/// Barycentric coordinate above which a point is inside (round-off on shared faces).
const INSIDE: f64 = -1e-10;

/// A named array of point or cell values with `components` values per entity.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    /// Name in the file.
    pub name: String,
    /// Components per point or cell.
    pub components: usize,
    /// Values, entity-major.
    pub values: Vec<f64>,
}

/// A mesh as read from a file, in the file's frame and units (m, m/s, m²/s², m²/s³, 1/s).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshData {
    /// Point coordinates, m.
    pub points: Vec<[f64; 3]>,
    /// VTK cell type of each cell.
    pub cell_types: Vec<u8>,
    /// Each cell's point indices (cell `c`: `connectivity[offsets[c]..offsets[c + 1]]`).
    pub connectivity: Vec<usize>,
    /// Start of each cell in `connectivity`, with the end as the last entry.
    pub offsets: Vec<usize>,
    /// Point data.
    pub point_data: Vec<Array>,
    /// Cell data.
    pub cell_data: Vec<Array>,
}

impl MeshData {
    /// Appends another piece (a `.pvtu` or `.vtm` part), renumbering its points. Arrays
    /// are kept where both pieces have them.
    pub fn append(&mut self, other: MeshData) {
        let base = self.points.len();
        let first = self.cell_types.is_empty() && self.points.is_empty();
        self.points.extend(other.points);
        let conn0 = self.connectivity.len();
        self.connectivity
            .extend(other.connectivity.iter().map(|&i| i + base));
        if self.offsets.is_empty() {
            self.offsets.push(0);
        }
        self.offsets
            .extend(other.offsets.iter().skip(1).map(|&o| o + conn0));
        self.cell_types.extend(other.cell_types);
        let merge = |mine: &mut Vec<Array>, theirs: Vec<Array>| {
            if first {
                *mine = theirs;
                return;
            }
            mine.retain(|a| {
                theirs
                    .iter()
                    .any(|b| b.name == a.name && b.components == a.components)
            });
            for a in mine.iter_mut() {
                let b = theirs
                    .iter()
                    .find(|b| b.name == a.name && b.components == a.components)
                    .expect("kept above");
                a.values.extend_from_slice(&b.values);
            }
        };
        merge(&mut self.point_data, other.point_data);
        merge(&mut self.cell_data, other.cell_data);
    }
}

/// Which arrays carry what.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldNames {
    /// Velocity (3 components), m/s; empty: `U`, else `velocity`, else the file's only
    /// 3-component array.
    pub velocity: String,
    /// Liquid volume fraction (VOF), dimensionless; none: single phase.
    pub volume_fraction: Option<String>,
    /// Static pressure above the ambient, Pa (optional: carried for the plate-load check).
    pub pressure: String,
}

impl Turbulence {
    /// What the file's `k`, `epsilon` and `omega` arrays (point values) give: the kind and
    /// ε (from ω: ε = β* k ω, β* = 0.09); k without either is refused.
    pub fn of(
        k: Option<&[f64]>,
        epsilon: Option<&[f64]>,
        omega: Option<&[f64]>,
    ) -> Result<(Self, Option<Vec<f64>>), String> {
        match (k, epsilon, omega) {
            (None, _, _) => Ok((Turbulence::Laminar, None)),
            (Some(_), Some(e), _) => Ok((Turbulence::KEpsilon, Some(e.to_vec()))),
            (Some(k), None, Some(w)) => Ok((
                Turbulence::KOmega,
                Some(k.iter().zip(w).map(|(k, w)| 0.09 * k * w).collect()),
            )),
            (Some(_), None, None) => Err("a k array but neither epsilon nor omega".into()),
        }
    }

    /// Its name in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Turbulence::KEpsilon => "k-epsilon",
            Turbulence::KOmega => "k-omega",
            Turbulence::Laminar => "laminar",
        }
    }
}

/// Turbulence the imported field carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Turbulence {
    /// `k` and `epsilon` arrays.
    KEpsilon,
    /// `k` and `omega` arrays, ε = C_µ k ω (C_µ = β* = 0.09).
    KOmega,
    /// No `k` array: a laminar field (no eddies).
    Laminar,
}

#[derive(Debug, Clone, Copy)]
struct Tet {
    v: [u32; 4],
    /// Inverse of the edge matrix [x1 − x0, x2 − x0, x3 − x0]: λ_{1..3} = inv · (x − x0).
    inv: [[f64; 3]; 3],
}

/// Bins over the mesh's bounding box, each listing the tetrahedra whose bounding box
/// overlaps it (compressed rows).
#[derive(Debug, Clone)]
struct Bins {
    lo: [f64; 3],
    size: [f64; 3],
    n: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Bins {
    fn coord(&self, x: [f64; 3]) -> Option<[usize; 3]> {
        let mut c = [0usize; 3];
        for d in 0..3 {
            let f = (x[d] - self.lo[d]) / self.size[d];
            if f.is_nan() || f < 0.0 || f > self.n[d] as f64 {
                return None;
            }
            c[d] = (f as usize).min(self.n[d] - 1);
        }
        Some(c)
    }

    fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.n[1] + c[1]) * self.n[2] + c[2]
    }

    fn build(points: &[[f64; 3]], tets: &[Tet]) -> Self {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in tets {
            for &v in &t.v {
                for d in 0..3 {
                    lo[d] = lo[d].min(points[v as usize][d]);
                    hi[d] = hi[d].max(points[v as usize][d]);
                }
            }
        }
        let ext: [f64; 3] = std::array::from_fn(|d| (hi[d] - lo[d]).max(0.0));
        let largest = ext.iter().cloned().fold(0.0, f64::max).max(1e-300);
        // About eight bins per tetrahedron over the box (thin directions get one bin):
        // fewer candidates per lookup (the cost of a lookup falls ~1.5× from one per bin).
        let flat: [f64; 3] = std::array::from_fn(|d| ext[d].max(1e-9 * largest));
        let h = (flat[0] * flat[1] * flat[2] / (8 * tets.len().max(1)) as f64).cbrt();
        let n: [usize; 3] = std::array::from_fn(|d| ((ext[d] / h).ceil() as usize).clamp(1, 4096));
        let size: [f64; 3] = std::array::from_fn(|d| {
            if ext[d] > 0.0 {
                ext[d] / n[d] as f64
            } else {
                1.0
            }
        });
        let mut bins = Bins {
            lo,
            size,
            n,
            start: vec![0; n[0] * n[1] * n[2] + 1],
            items: Vec::new(),
        };
        let range = |b: &Bins, t: &Tet| -> ([usize; 3], [usize; 3]) {
            let mut a = [usize::MAX; 3];
            let mut z = [0usize; 3];
            for &v in &t.v {
                let p = points[v as usize];
                for d in 0..3 {
                    let f = ((p[d] - b.lo[d]) / b.size[d]).max(0.0);
                    let c = (f as usize).min(b.n[d] - 1);
                    a[d] = a[d].min(c);
                    z[d] = z[d].max(c);
                }
            }
            (a, z)
        };
        let each = |b: &Bins, visit: &mut dyn FnMut(usize, u32)| {
            for (k, t) in tets.iter().enumerate() {
                let (a, z) = range(b, t);
                for i in a[0]..=z[0] {
                    for j in a[1]..=z[1] {
                        for l in a[2]..=z[2] {
                            visit(b.index([i, j, l]), k as u32);
                        }
                    }
                }
            }
        };
        let mut counts = vec![0u32; bins.start.len()];
        each(&bins, &mut |b, _| counts[b + 1] += 1);
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        bins.start = counts.clone();
        let mut items = vec![0u32; *counts.last().unwrap_or(&0) as usize];
        let mut fill = counts;
        each(&bins, &mut |b, k| {
            items[fill[b] as usize] = k;
            fill[b] += 1;
        });
        bins.items = items;
        bins
    }
}

/// A frozen field on an unstructured mesh (see the module doc).
#[derive(Debug, Clone)]
pub struct Unstructured {
    points: Vec<[f64; 3]>,
    values: Vec<[f64; NV]>,
    tets: Vec<Tet>,
    bins: Bins,
    turbulence: Turbulence,
    smallest_cell: f64,
    /// Pressure at the points, Pa, when the file has the array.
    pressure: Option<Vec<f64>>,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn det(m: [[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// The tetrahedra of one cell (local vertex numbers), or why it is refused.
fn split(kind: u8, n: usize) -> Result<&'static [[usize; 4]], String> {
    const TETRA: [[usize; 4]; 1] = [[0, 1, 2, 3]];
    const HEXA: [[usize; 4]; 6] = [
        [0, 1, 2, 6],
        [0, 2, 3, 6],
        [0, 3, 7, 6],
        [0, 7, 4, 6],
        [0, 4, 5, 6],
        [0, 5, 1, 6],
    ];
    // A voxel numbers its corners by (x, y, z) bits: hexahedron corner k is voxel
    // corner [0, 1, 3, 2, 4, 5, 7, 6][k].
    const VOXEL: [[usize; 4]; 6] = [
        [0, 1, 3, 7],
        [0, 3, 2, 7],
        [0, 2, 6, 7],
        [0, 6, 4, 7],
        [0, 4, 5, 7],
        [0, 5, 1, 7],
    ];
    const WEDGE: [[usize; 4]; 3] = [[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]];
    const PYRAMID: [[usize; 4]; 2] = [[0, 1, 2, 4], [0, 2, 3, 4]];
    let (tets, points): (&'static [[usize; 4]], usize) = match kind {
        10 => (&TETRA, 4),
        11 => (&VOXEL, 8),
        12 => (&HEXA, 8),
        13 => (&WEDGE, 6),
        14 => (&PYRAMID, 5),
        42 => {
            return Err("polyhedral cells (VTK type 42) are not read: write them \
                 decomposed into primitive cells (OpenFOAM: foamToVTK -poly-decomp)"
                .into());
        }
        1..=9 => {
            return Err(format!(
                "2-D or lower cells (VTK type {kind}) are not read: the field must be a \
                 3-D mesh (for an axisymmetric case, the wedge's cells, not an r–z slice)"
            ));
        }
        k => {
            return Err(format!(
                "VTK cell type {k} is not read (linear 3-D cells only: 10–14)"
            ));
        }
    };
    if n != points {
        return Err(format!(
            "VTK cell type {kind} with {n} points (expected {points})"
        ));
    }
    Ok(tets)
}

impl Unstructured {
    /// Builds the field from a mesh; `origin` names the file in errors.
    pub fn new(mesh: MeshData, names: &FieldNames, origin: &str) -> Result<Self, FieldError> {
        let bad = |reason: String| FieldError::Bad {
            path: origin.into(),
            line: 0,
            reason,
        };
        let np = mesh.points.len();
        let nc = mesh.cell_types.len();
        if nc == 0 || np == 0 {
            return Err(bad("no cells".into()));
        }
        if mesh.offsets.len() != nc + 1 {
            return Err(bad(format!(
                "{} cell offsets for {nc} cells",
                mesh.offsets.len()
            )));
        }
        if let Some(p) = mesh
            .points
            .iter()
            .find(|p| !p.iter().all(|v| v.is_finite()))
        {
            return Err(bad(format!("point {p:?} is not finite")));
        }
        // Tetrahedra, with the cell each came from.
        let mut tets = Vec::new();
        let mut tet_cell = Vec::new();
        let mut smallest = f64::INFINITY;
        for c in 0..nc {
            let (a, b) = (mesh.offsets[c], mesh.offsets[c + 1]);
            if a > b || b > mesh.connectivity.len() {
                return Err(bad(format!("cell {c}: offsets {a}..{b} out of range")));
            }
            let verts = &mesh.connectivity[a..b];
            if let Some(&v) = verts.iter().find(|&&v| v >= np) {
                return Err(bad(format!("cell {c}: point {v} of {np}")));
            }
            let local = split(mesh.cell_types[c], verts.len())
                .map_err(|e| bad(format!("cell {c}: {e}")))?;
            for l in local {
                let v: [u32; 4] = std::array::from_fn(|i| verts[l[i]] as u32);
                let x: [[f64; 3]; 4] = std::array::from_fn(|i| mesh.points[v[i] as usize]);
                let e = [sub(x[1], x[0]), sub(x[2], x[0]), sub(x[3], x[0])];
                // Columns are the edges: m[r][c] = e[c][r].
                let m: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| e[k][r]));
                let d = det(m);
                let scale = e
                    .iter()
                    .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                    .fold(0.0, f64::max);
                if d.abs() <= 1e-9 * scale.powi(3) {
                    continue; // degenerate (a face collapsed onto an axis)
                }
                smallest = smallest.min((d.abs() / 6.0).cbrt());
                let inv: [[f64; 3]; 3] = std::array::from_fn(|r| {
                    std::array::from_fn(|k| {
                        let (r1, r2) = ((k + 1) % 3, (k + 2) % 3);
                        let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
                        (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / d
                    })
                });
                tets.push(Tet { v, inv });
                tet_cell.push(c);
            }
        }
        if tets.is_empty() {
            return Err(bad("every cell is degenerate (zero volume)".into()));
        }
        let volumes: Vec<f64> = tets
            .iter()
            .map(|t| 1.0 / (6.0 * det(t.inv).abs()))
            .collect();
        // Values at the points: point data as given, else cell data averaged by volume.
        let find = |name: &str, comps: usize| -> Result<Option<Vec<f64>>, FieldError> {
            if let Some(a) = mesh.point_data.iter().find(|a| a.name == name) {
                if a.components != comps || a.values.len() != comps * np {
                    return Err(bad(format!(
                        "point array {name:?}: {} components × {} values, expected {comps} × {np}",
                        a.components,
                        a.values.len() / a.components.max(1)
                    )));
                }
                return Ok(Some(a.values.clone()));
            }
            let Some(a) = mesh.cell_data.iter().find(|a| a.name == name) else {
                return Ok(None);
            };
            if a.components != comps || a.values.len() != comps * nc {
                return Err(bad(format!(
                    "cell array {name:?}: {} components × {} values, expected {comps} × {nc}",
                    a.components,
                    a.values.len() / a.components.max(1)
                )));
            }
            let mut sum = vec![0.0; comps * np];
            let mut w = vec![0.0; np];
            for ((t, &c), &vol) in tets.iter().zip(&tet_cell).zip(&volumes) {
                for &v in &t.v {
                    w[v as usize] += vol;
                    for k in 0..comps {
                        sum[comps * v as usize + k] += vol * a.values[comps * c + k];
                    }
                }
            }
            for (i, s) in sum.iter_mut().enumerate() {
                let wi = w[i / comps];
                if wi > 0.0 {
                    *s /= wi;
                }
            }
            Ok(Some(sum))
        };
        let listing = || {
            let mut n: Vec<String> = mesh
                .point_data
                .iter()
                .map(|a| format!("{} (point, {})", a.name, a.components))
                .chain(
                    mesh.cell_data
                        .iter()
                        .map(|a| format!("{} (cell, {})", a.name, a.components)),
                )
                .collect();
            n.dedup();
            if n.is_empty() {
                "none".to_string()
            } else {
                n.join(", ")
            }
        };
        let u = find(&names.velocity, 3)?.ok_or_else(|| {
            bad(format!(
                "no velocity array {:?} (3 components); the file has: {}",
                names.velocity,
                listing()
            ))
        })?;
        let alpha = match &names.volume_fraction {
            Some(n) => Some(find(n, 1)?.ok_or_else(|| {
                bad(format!(
                    "no volume-fraction array {n:?}; the file has: {}",
                    listing()
                ))
            })?),
            None => None,
        };
        let pressure = find(&names.pressure, 1)?;
        let k = find("k", 1)?;
        let (turbulence, eps) = Turbulence::of(
            k.as_deref(),
            find("epsilon", 1)?.as_deref(),
            find("omega", 1)?.as_deref(),
        )
        .map_err(bad)?;
        let mut values = vec![[0.0f64; NV]; np];
        for (i, v) in values.iter_mut().enumerate() {
            v[..3].copy_from_slice(&u[3 * i..3 * i + 3]);
            v[9] = k.as_ref().map_or(0.0, |k| k[i].max(0.0));
            v[10] = eps.as_ref().map_or(0.0, |e: &Vec<f64>| e[i].max(0.0));
            v[11] = alpha.as_ref().map_or(1.0, |a| a[i].clamp(0.0, 1.0));
            if !v.iter().all(|x| x.is_finite()) {
                return Err(bad(format!("point {i}: a non-finite value")));
            }
        }
        // ∇u per tetrahedron, averaged at the points by volume.
        let mut grad = vec![[[0.0f64; 3]; 3]; np];
        let mut w = vec![0.0f64; np];
        for (t, &vol) in tets.iter().zip(&volumes) {
            let u0 = &values[t.v[0] as usize];
            let du: [[f64; 3]; 3] = std::array::from_fn(|i| {
                let ui = &values[t.v[i + 1] as usize];
                [ui[0] - u0[0], ui[1] - u0[1], ui[2] - u0[2]]
            });
            // G[c][d] = Σ_i du_i[c] inv[i][d].
            let g: [[f64; 3]; 3] = std::array::from_fn(|c| {
                std::array::from_fn(|d| (0..3).map(|i| du[i][c] * t.inv[i][d]).sum())
            });
            for &v in &t.v {
                w[v as usize] += vol;
                for c in 0..3 {
                    for d in 0..3 {
                        grad[v as usize][c][d] += vol * g[c][d];
                    }
                }
            }
        }
        for (i, v) in values.iter_mut().enumerate() {
            if w[i] == 0.0 {
                continue;
            }
            let g: [[f64; 3]; 3] =
                std::array::from_fn(|c| std::array::from_fn(|d| grad[i][c][d] / w[i]));
            derive(v, &g);
        }
        let bins = Bins::build(&mesh.points, &tets);
        Ok(Self {
            points: mesh.points,
            values,
            tets,
            bins,
            turbulence,
            smallest_cell: smallest,
            pressure,
        })
    }

    /// The turbulence the field carries.
    pub fn turbulence(&self) -> Turbulence {
        self.turbulence
    }

    /// Tetrahedra the cells were split into.
    pub fn tetrahedra(&self) -> usize {
        self.tets.len()
    }

    /// The points of the mesh, m.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// Edge of a cube of the smallest tetrahedron's volume, m.
    pub fn smallest_cell(&self) -> f64 {
        self.smallest_cell
    }

    fn barycentric(&self, t: &Tet, x: [f64; 3]) -> [f64; 4] {
        let r = sub(x, self.points[t.v[0] as usize]);
        let l: [f64; 3] =
            std::array::from_fn(|i| t.inv[i][0] * r[0] + t.inv[i][1] * r[1] + t.inv[i][2] * r[2]);
        [1.0 - l[0] - l[1] - l[2], l[0], l[1], l[2]]
    }

    /// The tetrahedron holding `x` and its barycentric coordinates.
    fn locate(&self, x: [f64; 3]) -> Option<(usize, [f64; 4])> {
        let b = self.bins.coord(x)?;
        let i = self.bins.index(b);
        let (s, e) = (self.bins.start[i] as usize, self.bins.start[i + 1] as usize);
        let mut best: Option<(usize, [f64; 4], f64)> = None;
        for &k in &self.bins.items[s..e] {
            let l = self.barycentric(&self.tets[k as usize], x);
            let worst = l.iter().cloned().fold(f64::INFINITY, f64::min);
            if worst >= INSIDE {
                return Some((k as usize, l));
            }
            if best.is_none_or(|(_, _, w)| worst > w) {
                best = Some((k as usize, l, worst));
            }
        }
        let (k, l, worst) = best?;
        if worst < -GAP_TOLERANCE {
            return None;
        }
        let c = l.map(|v| v.max(0.0));
        let s: f64 = c.iter().sum();
        Some((k, c.map(|v| v / s)))
    }
}

impl super::FlowField for Unstructured {
    fn pressure(&self, x: [f64; 3]) -> Option<f64> {
        let p = self.pressure.as_ref()?;
        let (k, l) = self.locate(x)?;
        Some(
            l.iter()
                .zip(&self.tets[k].v)
                .map(|(c, &v)| c * p[v as usize])
                .sum(),
        )
    }

    fn sample(&self, x: [f64; 3], _t: f64) -> FlowSample {
        let Some((k, l)) = self.locate(x) else {
            return FlowSample::default();
        };
        let t = &self.tets[k];
        let mut v = [0.0f64; NV];
        for (c, &p) in l.iter().zip(&t.v) {
            for (vi, pi) in v.iter_mut().zip(&self.values[p as usize]) {
                *vi += c * pi;
            }
        }
        sample_of(&v)
    }
}
