//! A time-averaged axisymmetric flow on a regular (r, z) grid, for the sediment
//! transport and for ParaView: the particles' velocity and pressure averaged over the
//! steps of a window at the grid's nodes, and the fraction of those steps a node was in
//! the water.
//!
//! At a node the water's value is the mean over the fluid (and inlet) particles whose
//! kernel covers it — the top-hat partition of unity ψ_j = W_j/σ evaluated there — and a
//! node no particle covers is outside the water (the free surface is the cloud's edge,
//! as the solver sees it). Averaged over steps, the velocity and the pressure are means
//! over the steps the node was covered; the liquid fraction is the share of steps it was.
//! The nodes on the plate (z = 0) take the no-slip wall's velocity, 0, and the wall's
//! own pressure (the fluid's force on each column of wall particles over the column's
//! ring, which integrates to the plate force; the particles next to the wall read about
//! 0.65 of it on the jet), and those on the axis no radial velocity (symmetry).
//!
//! [`AxisymField::write_vtk`] writes a legacy VTK unstructured grid of the field revolved
//! by a small angle about the axis — a wedge, as OpenFOAM writes axisymmetric cases,
//! hexahedra and prisms on the axis — with point arrays `U` (m/s), `p` (Pa),
//! `alpha.water` and, when turbulent, `k` (m²/s²) and `epsilon` (m²/s³), the file's axis y from the plate into the water, the plate at y = 0:
//! the macro-node reads it as an imported axisymmetric field (`[fluid] model =
//! "imported"`, `axisymmetric = true`, `axis = [0, 1, 0]`, `volume_fraction =
//! "alpha.water"`).
//!
//! ```
//! use fluid::axisym::field::AxisymField;
//! // A 3 × 2 grid: r = 0, 1, 2 mm and z = 0, 1 mm, water falling at 1 m/s everywhere.
//! let f = AxisymField::uniform(vec![0.0, 1e-3, 2e-3], vec![0.0, 1e-3], [0.0, -1.0], 0.0);
//! let mut vtk = Vec::new();
//! f.write_vtk(&mut vtk, 2.5).unwrap();
//! let text = String::from_utf8(vtk).unwrap();
//! assert!(text.contains("CELLS 2 "), "one prism and one hexahedron per z interval");
//! ```

use std::io::Write;

use super::geometry::{Frame, P2};
use super::solver::{Cloud, Fields, Kind};

/// A time-averaged flow on a regular grid in the meridional plane; node (i, j) at
/// (`r[i]`, `z[j]`), stored with r fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisymField {
    /// Node radii, increasing from 0, m.
    pub r: Vec<f64>,
    /// Node heights above the plate, increasing, m.
    pub z: Vec<f64>,
    /// Velocity (u_r, u_z) per node, m/s (0 where the node was never in the water).
    pub velocity: Vec<P2>,
    /// Gauge pressure per node, Pa (0 where the node was never in the water).
    pub pressure: Vec<f64>,
    /// Share of the averaged steps the node was in the water, 0–1.
    pub liquid_fraction: Vec<f64>,
    /// Turbulent kinetic energy k and its dissipation ε per node, m²/s² and m²/s³ (none:
    /// laminar).
    pub turbulence: Option<Vec<[f64; 2]>>,
}

impl AxisymField {
    /// A field with one velocity and pressure at every node, all in the water.
    pub fn uniform(r: Vec<f64>, z: Vec<f64>, velocity: P2, pressure: f64) -> Self {
        let n = r.len() * z.len();
        Self {
            r,
            z,
            velocity: vec![velocity; n],
            pressure: vec![pressure; n],
            liquid_fraction: vec![1.0; n],
            turbulence: None,
        }
    }

    /// The radial velocity gradient ∂u_r/∂r at the axis on row `j`, 1/s: the least-squares
    /// slope through the origin of u_r against r over the nodes with 0 < r ≤ `r_max`
    /// (None with no such node in the water).
    pub fn radial_gradient(&self, j: usize, r_max: f64) -> Option<f64> {
        let (mut ru, mut rr) = (0.0, 0.0);
        for (i, &r) in self.r.iter().enumerate() {
            let k = self.index(i, j);
            if r > 0.0 && r <= r_max && self.liquid_fraction[k] > 0.0 {
                ru += r * self.velocity[k][0];
                rr += r * r;
            }
        }
        (rr > 0.0).then(|| ru / rr)
    }

    /// The node index of (`i`, `j`).
    pub fn index(&self, i: usize, j: usize) -> usize {
        j * self.r.len() + i
    }

    /// Writes the field revolved by ±`half_angle_deg` degrees about the axis as a legacy
    /// ASCII VTK unstructured grid (module docs). The first radius must be 0 (the axis):
    /// the cells next to it are prisms.
    pub fn write_vtk(&self, out: &mut impl Write, half_angle_deg: f64) -> std::io::Result<()> {
        let (nr, nz) = (self.r.len(), self.z.len());
        let invalid = |what: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, what);
        if nr < 2 || nz < 2 || self.r[0] != 0.0 {
            return Err(invalid(format!(
                "a {nr} × {nz} grid whose first radius is {:?}: need at least 2 × 2 nodes from r = 0",
                self.r.first()
            )));
        }
        if !(half_angle_deg > 0.0 && half_angle_deg < 45.0) {
            return Err(invalid(format!(
                "wedge half-angle {half_angle_deg}°: the range is (0, 45)"
            )));
        }
        let (s, c) = half_angle_deg.to_radians().sin_cos();
        // Points: the axis nodes once, then each off-axis node at −θ and +θ.
        // Axis node j: j; off-axis node (i ≥ 1, j) at side k (0: −θ, 1: +θ):
        // nz + 2 ((j (nr − 1) + i − 1)) + k.
        let axis = |j: usize| j;
        let off = |i: usize, j: usize, k: usize| nz + 2 * (j * (nr - 1) + i - 1) + k;
        let points = nz + 2 * nz * (nr - 1);
        writeln!(out, "# vtk DataFile Version 3.0")?;
        writeln!(
            out,
            "FVPM axisymmetric fluid, time-averaged, wedge of ±{half_angle_deg}° (y: axis from the plate into the water)"
        )?;
        writeln!(out, "ASCII")?;
        writeln!(out, "DATASET UNSTRUCTURED_GRID")?;
        writeln!(out, "POINTS {points} double")?;
        for &z in &self.z {
            writeln!(out, "0 {z:e} 0")?;
        }
        for &z in &self.z {
            for &r in &self.r[1..] {
                writeln!(out, "{:e} {z:e} {:e}", r * c, -r * s)?;
                writeln!(out, "{:e} {z:e} {:e}", r * c, r * s)?;
            }
        }
        let cells = (nr - 1) * (nz - 1);
        let prisms = nz - 1;
        let size = prisms * 7 + (cells - prisms) * 9;
        writeln!(out, "CELLS {cells} {size}")?;
        for j in 0..nz - 1 {
            // The prism on the axis: the triangle (axis, −θ, +θ) at z_j, then at z_{j+1}.
            writeln!(
                out,
                "6 {} {} {} {} {} {}",
                axis(j),
                off(1, j, 0),
                off(1, j, 1),
                axis(j + 1),
                off(1, j + 1, 0),
                off(1, j + 1, 1)
            )?;
            for i in 1..nr - 1 {
                writeln!(
                    out,
                    "8 {} {} {} {} {} {} {} {}",
                    off(i, j, 0),
                    off(i + 1, j, 0),
                    off(i + 1, j, 1),
                    off(i, j, 1),
                    off(i, j + 1, 0),
                    off(i + 1, j + 1, 0),
                    off(i + 1, j + 1, 1),
                    off(i, j + 1, 1)
                )?;
            }
        }
        writeln!(out, "CELL_TYPES {cells}")?;
        for _ in 0..nz - 1 {
            writeln!(out, "13")?;
            for _ in 1..nr - 1 {
                writeln!(out, "12")?;
            }
        }
        // Point data in the points' order; a radial velocity turned to its side's plane.
        let mut order = Vec::with_capacity(points);
        for j in 0..nz {
            order.push((self.index(0, j), 0.0));
        }
        for j in 0..nz {
            for i in 1..nr {
                order.push((self.index(i, j), -1.0));
                order.push((self.index(i, j), 1.0));
            }
        }
        writeln!(out, "POINT_DATA {points}")?;
        writeln!(out, "VECTORS U double")?;
        for &(n, side) in &order {
            let [ur, uz] = self.velocity[n];
            writeln!(out, "{:e} {uz:e} {:e}", ur * c, side * ur * s)?;
        }
        writeln!(out, "SCALARS p double 1")?;
        writeln!(out, "LOOKUP_TABLE default")?;
        for &(n, _) in &order {
            writeln!(out, "{:e}", self.pressure[n])?;
        }
        writeln!(out, "SCALARS alpha.water double 1")?;
        writeln!(out, "LOOKUP_TABLE default")?;
        for &(n, _) in &order {
            writeln!(out, "{:e}", self.liquid_fraction[n])?;
        }
        if let Some(t) = &self.turbulence {
            for (name, c) in [("k", 0), ("epsilon", 1)] {
                writeln!(out, "SCALARS {name} double 1")?;
                writeln!(out, "LOOKUP_TABLE default")?;
                for &(n, _) in &order {
                    writeln!(out, "{:e}", t[n][c])?;
                }
            }
        }
        Ok(())
    }

    /// Writes the nodes as CSV: `r_m,z_m,u_r_m_s,u_z_m_s,p_pa,liquid_fraction` and, when
    /// turbulent, `k_m2_s2,epsilon_m2_s3`.
    pub fn write_csv(&self, out: &mut impl Write) -> std::io::Result<()> {
        write!(out, "r_m,z_m,u_r_m_s,u_z_m_s,p_pa,liquid_fraction")?;
        if self.turbulence.is_some() {
            write!(out, ",k_m2_s2,epsilon_m2_s3")?;
        }
        writeln!(out)?;
        for j in 0..self.z.len() {
            for i in 0..self.r.len() {
                let n = self.index(i, j);
                write!(
                    out,
                    "{:e},{:e},{:e},{:e},{:e},{:e}",
                    self.r[i],
                    self.z[j],
                    self.velocity[n][0],
                    self.velocity[n][1],
                    self.pressure[n],
                    self.liquid_fraction[n]
                )?;
                if let Some(t) = &self.turbulence {
                    write!(out, ",{:e},{:e}", t[n][0], t[n][1])?;
                }
                writeln!(out)?;
            }
        }
        Ok(())
    }
}

/// A water particle as the averager sees it, in the meridional plane.
struct Sample {
    /// Radius and height, m.
    r: f64,
    z: f64,
    /// Kernel radius, m.
    h: f64,
    /// (u_r, u_z), m/s.
    u: P2,
    /// Pressure, Pa.
    p: f64,
    /// k and ε, m²/s² and m²/s³ (0 when laminar).
    turbulence: [f64; 2],
    /// Its weight in a node's mean: 1 for a ring; 1/r for a 3-D particle, so that the
    /// 2πr/Δx particles of a ring count as one.
    weight: f64,
}

/// Sums the particles' values at the grid's nodes over steps ([`Averager::add`]) into an
/// [`AxisymField`] ([`Averager::field`]).
#[derive(Debug, Clone)]
pub struct Averager {
    r: Vec<f64>,
    z: Vec<f64>,
    velocity: Vec<P2>,
    pressure: Vec<f64>,
    turbulence: Vec<[f64; 2]>,
    turbulent: bool,
    covered: Vec<u64>,
    steps: u64,
}

impl Averager {
    /// Nodes at every `spacing` (m) from r = 0 to at least `r_max` and from z = 0 to at
    /// least `z_max`.
    pub fn new(spacing: f64, r_max: f64, z_max: f64) -> Self {
        let axis = |max: f64| -> Vec<f64> {
            let n = (max / spacing).ceil() as usize + 1;
            (0..n).map(|k| k as f64 * spacing).collect()
        };
        let (r, z) = (axis(r_max), axis(z_max));
        let n = r.len() * z.len();
        Self {
            r,
            z,
            velocity: vec![[0.0; 2]; n],
            pressure: vec![0.0; n],
            turbulence: vec![[0.0; 2]; n],
            turbulent: false,
            covered: vec![0; n],
            steps: 0,
        }
    }

    /// Adds one step: at each node the mean velocity and pressure of the fluid and inlet
    /// particles whose kernel covers it; on the plate's row (z = 0) the pressure is the
    /// wall's own ([`Cloud::plate_pressure`]: the wall particles are taken as a plate's
    /// columns under z = 0, as the jet's are). An axisymmetric cloud's (the grid is the
    /// meridional half-plane r ≥ 0).
    pub fn add(&mut self, cloud: &Cloud, f: &Fields) {
        assert_eq!(
            cloud.geometry.frame,
            Frame::Axisymmetric,
            "the averaged field is axisymmetric"
        );
        let water: Vec<Sample> = (0..cloud.x.len())
            .filter(|&i| cloud.kind[i] != Kind::Wall)
            .map(|i| Sample {
                r: cloud.x[i][0],
                z: cloud.x[i][1],
                h: cloud.h[i],
                u: f.u[i],
                p: f.p[i],
                turbulence: [cloud.k[i], cloud.epsilon[i]],
                weight: 1.0,
            })
            .collect();
        self.add_samples(&water, &cloud.plate_pressure(), cloud.turbulence.is_some());
    }

    /// Adds one step of a 3-D cloud ([`crate::three`]) azimuthally averaged (k and ε too
    /// when it is turbulent):
    /// each fluid or inlet particle at its (r, z) with its velocity's radial and axial
    /// parts, covering the nodes within its kernel radius in the meridional plane (its
    /// kernel's section there), weighted by 1/r (a ring holds 2πr/Δx particles: unweighted,
    /// a node would read f + (h²/4r) ∂f/∂r, a stagnation flow's u_r = ar 30 % high one
    /// spacing from the axis). A node counts as in the water when a particle at any
    /// azimuth covers it, so the liquid fraction reads high where the surface is not
    /// axisymmetric. The plate's row takes the wall's pressure averaged over
    /// rings one spacing wide ([`crate::three::jet::plate_pressure`]). The 3-D cloud's
    /// axis is z, its plate at z = 0.
    pub fn add_3d(
        &mut self,
        cloud: &crate::three::solver::Cloud,
        f: &crate::three::solver::Fields,
    ) {
        let spacing = self.r.get(1).map_or(1.0, |r1| r1 - self.r[0]);
        let water: Vec<Sample> = (0..cloud.x.len())
            .filter(|&i| cloud.kind[i] != Kind::Wall)
            .map(|i| {
                let [x, y, z] = cloud.x[i];
                let r = x.hypot(y);
                let u = f.u[i];
                let radial = if r > 0.0 {
                    (u[0] * x + u[1] * y) / r
                } else {
                    0.0
                };
                Sample {
                    r,
                    z,
                    h: cloud.h[i],
                    u: [radial, u[2]],
                    p: f.p[i],
                    turbulence: [cloud.k[i], cloud.epsilon[i]],
                    weight: 1.0 / r.max(1e-3 * cloud.h[i]),
                }
            })
            .collect();
        let plate = crate::three::jet::plate_pressure(cloud, spacing);
        self.add_samples(&water, &plate, cloud.turbulence.is_some());
    }

    /// Adds one step of water samples, the plate's pressure `plate` ((r, p) rising in r)
    /// on the row z = 0.
    fn add_samples(&mut self, water: &[Sample], plate: &[(f64, f64)], turbulent: bool) {
        self.steps += 1;
        self.turbulent |= turbulent;
        let Some(reach) = water.iter().map(|s| s.h).reduce(f64::max) else {
            return;
        };
        // Bins of the largest kernel radius over the grid's extent.
        let (nr, nz) = (self.r.len(), self.z.len());
        let (r_end, z_end) = (self.r[nr - 1], self.z[nz - 1]);
        let (br, bz) = (
            (r_end / reach).floor() as usize + 1,
            (z_end / reach).floor() as usize + 1,
        );
        let mut bins: Vec<Vec<usize>> = vec![Vec::new(); br * bz];
        for (i, s) in water.iter().enumerate() {
            let (kr, kz) = ((s.r / reach).floor(), (s.z / reach).floor());
            if kr >= -1.0 && kz >= -1.0 && kr <= br as f64 && kz <= bz as f64 {
                // A particle just outside the grid can still cover its edge nodes.
                let kr = (kr.max(0.0) as usize).min(br - 1);
                let kz = (kz.max(0.0) as usize).min(bz - 1);
                bins[kz * br + kr].push(i);
            }
        }
        // The plate's own pressure: the fluid's force toward the plate on each column of
        // wall particles (its layers together) over the column's ring, interpolated
        // linearly in r (held at the ends), so that it integrates to the plate force. The
        // particles next to the wall read less (about 0.65 of it on the jet): the
        // interface pressure adds the fluid's push toward the wall.
        let plate_pressure = |r: f64| -> Option<f64> {
            let (first, last) = (plate.first()?, plate.last()?);
            if r <= first.0 {
                return Some(first.1);
            }
            if r >= last.0 {
                return Some(last.1);
            }
            let k = plate.partition_point(|q| q.0 <= r);
            let (a, b) = (plate[k - 1], plate[k]);
            Some(a.1 + (b.1 - a.1) * (r - a.0) / (b.0 - a.0))
        };
        for j in 0..nz {
            for i in 0..nr {
                let (r, z) = (self.r[i], self.z[j]);
                let (kr, kz) = (
                    ((r / reach).floor() as usize).min(br - 1),
                    ((z / reach).floor() as usize).min(bz - 1),
                );
                let (mut u, mut p, mut t, mut n) = ([0.0; 2], 0.0, [0.0; 2], 0.0);
                for bz_ in kz.saturating_sub(1)..(kz + 2).min(bz) {
                    for br_ in kr.saturating_sub(1)..(kr + 2).min(br) {
                        for &q in &bins[bz_ * br + br_] {
                            let s = &water[q];
                            if (s.r - r).hypot(s.z - z) < s.h {
                                let w = s.weight;
                                u[0] += w * s.u[0];
                                u[1] += w * s.u[1];
                                p += w * s.p;
                                t[0] += w * s.turbulence[0];
                                t[1] += w * s.turbulence[1];
                                n += w;
                            }
                        }
                    }
                }
                if n > 0.0 {
                    if j == 0
                        && let Some(pw) = plate_pressure(r)
                    {
                        p = pw * n;
                    }
                    let k = self.index(i, j);
                    let w = 1.0 / n;
                    self.velocity[k][0] += u[0] * w;
                    self.velocity[k][1] += u[1] * w;
                    self.pressure[k] += p * w;
                    self.turbulence[k][0] += t[0] * w;
                    self.turbulence[k][1] += t[1] * w;
                    self.covered[k] += 1;
                }
            }
        }
    }

    fn index(&self, i: usize, j: usize) -> usize {
        j * self.r.len() + i
    }

    /// Steps added so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The average so far.
    pub fn field(&self) -> AxisymField {
        let n = self.covered.len();
        let mut out = AxisymField {
            r: self.r.clone(),
            z: self.z.clone(),
            velocity: vec![[0.0; 2]; n],
            pressure: vec![0.0; n],
            liquid_fraction: vec![0.0; n],
            turbulence: self.turbulent.then(|| vec![[0.0; 2]; n]),
        };
        for k in 0..n {
            let c = self.covered[k];
            if c > 0 {
                out.velocity[k] = [
                    self.velocity[k][0] / c as f64,
                    self.velocity[k][1] / c as f64,
                ];
                out.pressure[k] = self.pressure[k] / c as f64;
                if let Some(t) = &mut out.turbulence {
                    t[k] = [
                        self.turbulence[k][0] / c as f64,
                        self.turbulence[k][1] / c as f64,
                    ];
                }
            }
            out.liquid_fraction[k] = c as f64 / self.steps.max(1) as f64;
        }
        // The plate (z = 0) is a no-slip wall; on the axis the radial velocity vanishes.
        for i in 0..self.r.len() {
            out.velocity[i] = [0.0; 2];
        }
        for j in 0..self.z.len() {
            out.velocity[self.index(0, j)][0] = 0.0;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_radial_gradient_of_a_stagnation_flow_is_its_strain_rate() {
        // u_r = a r, u_z = −2 a z (axisymmetric stagnation flow, a = 4000 1/s) on a
        // 0.1 mm grid: the slope over r ≤ 0.5 mm on any row is a to round-off; nodes out
        // of the water or beyond r_max do not count, and a row with none gives None.
        let a = 4000.0;
        let r: Vec<f64> = (0..11).map(|k| k as f64 * 1e-4).collect();
        let z: Vec<f64> = (0..4).map(|k| k as f64 * 1e-4).collect();
        let mut f = AxisymField::uniform(r.clone(), z.clone(), [0.0; 2], 0.0);
        for (j, zj) in z.iter().enumerate() {
            for (i, ri) in r.iter().enumerate() {
                let k = f.index(i, j);
                f.velocity[k] = [a * ri, -2.0 * a * zj];
            }
        }
        // Beyond r_max the flow turns: it must not count.
        let far = f.index(8, 1);
        f.velocity[far][0] = -1.0;
        let g = f.radial_gradient(1, 5.05e-4).unwrap();
        assert!((g / a - 1.0).abs() < 1e-12, "{g}");
        for i in 0..r.len() {
            let k = f.index(i, 2);
            f.liquid_fraction[k] = 0.0;
        }
        assert_eq!(f.radial_gradient(2, 5e-4), None);
    }
}
