//! The weakly compressible FVPM fluid in three dimensions: mass and momentum of every
//! particle (paper eqs. 1–2 with the Tait pressure, eq. 4, and the Newtonian stress,
//! eqs. 5–6), AUSM+-up fluxes, Heun's RK2, on sphere- or cube-supported top-hat kernels
//! ([`Kernel`]) whose geometry ([`fvpm::geometry`], [`fvpm::cube::geometry`]) is
//! recomputed at every stage. With m_i = V_i ρ_i and q_i = m_i u_i:
//!
//!   dm_i/dt = −Σ_j |Γ_ij| ṁ(i→j),
//!   dq_i/dt = −Σ_j |Γ_ij| f(i→j) + Σ_j ½(s_i + s_j)·Γ_ij + m_i g,
//!
//! ṁ and f the AUSM+-up mass and momentum fluxes along Γ_ij/|Γ_ij| through an interface
//! moving at ½(ẋ_i + ẋ_j). With the geometry's identity Σ_j Γ_ij + Γ_i^b = 0 a uniform
//! pressure exerts no force. Velocity gradients are
//! ∇u_i = [Σ_j ½(u_i + u_j) ⊗ Γ_ij + u_i ⊗ Γ_i^b]/V_i, exact for a uniform field.
//!
//! The axisymmetric solver's options ([`crate::axisym::solver`]) with the same meaning,
//! as far as they are built here: the wall as particles or as a mirror with its
//! two-point no-slip traction ([`WallFlux`]), the wall stop, the particle-velocity
//! correction (away from every neighbour), the velocity diffusion on the raw or the
//! reconstructed jump ([`VelocityJump`]), the stress or two-point viscous operator
//! ([`Viscous`]). Symmetry planes x_d = 0 ([`Cloud::symmetry`]): the particles within two
//! kernel sizes of a plane are mirrored across it at every stage ([`Images`]), their
//! images' states the particles' reflected, so a quarter of a symmetric flow moves as
//! the whole (test). Periodic cells [0, L_d) ([`Cloud::period`]): the particles within
//! two kernel sizes of one end are moved by a cell to the other as images, so the
//! cell's geometry is the middle of tiled copies' (test), and particles may move along
//! one axis only ([`Motion::Along`]; the fully developed channel,
//! [`super::channel`]). Turbulence: the standard k–ε with wall functions
//! ([`Cloud::turbulence`], [`super::turbulence`]), μ + μ_t in the stress and the wall's
//! μ + μ_w in a mirror wall's traction. The interfaces move at the mean of their
//! particles' velocities or at the volumes' exact rate ([`Cloud::interface_velocity`]);
//! the velocity diffusion acts on the raw, the reconstructed or the consistent jump
//! ([`VelocityJump`]). Not built in 3-D, a typed [`StepError::NotSupported`]: fixed
//! particles.

// Component loops over (x, y, z) read as the formulas do.
#![allow(clippy::needless_range_loop)]

use fvpm::vec3::{V3, dot, norm, reflect, sub};
use fvpm::{Geometry, GeometryError, Method, Neighbours, cube, geometry};
use rayon::prelude::*;

use super::turbulence::{self, Eddies, KEpsilon};
use crate::ausm_plus::{Flux, State, flux_up_jump, flux_up_with, limited_jump};
pub use crate::axisym::solver::{InterfaceVelocity, Kind, Motion, VelocityJump, Viscous, WallFlux};
use crate::tait::Tait;

/// The fluid's physics in 3-D.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// Equation of state.
    pub eos: Tait,
    /// Dynamic viscosity μ, Pa s (0: inviscid).
    pub viscosity: f64,
    /// Gravity (x, y, z), m/s².
    pub gravity: V3,
    /// AUSM+-up's reference Mach number for the low-Mach scaling (0–1]; 1: unscaled.
    pub mach_ref: f64,
    /// The lowest gauge pressure the water takes, Pa (−∞: none;
    /// [`crate::axisym::solver::Physics::pressure_floor`]).
    pub pressure_floor: f64,
    /// AUSM+-up's velocity-diffusion coefficient K_u.
    pub velocity_diffusion: f64,
    /// What the velocity diffusion acts on (raw, reconstructed, or reconstructed from
    /// the kernels' centroids with a mirror wall's velocity extended: consistent).
    pub velocity_jump: VelocityJump,
    /// The reconstructed jump limited by the raw one (minmod: none where the two differ
    /// in sign, else the smaller): a reconstruction across a curved profile (the log
    /// law's by a wall) can turn the jump against the velocities' own difference, and the
    /// velocity diffusion then carries momentum up the gradient (the 3-D channel, README).
    /// Off by default (the jet's numbers were made without it).
    pub limit_jump: bool,
    /// How the viscous force is discretised.
    pub viscous: Viscous,
}

impl Default for Physics {
    /// Water (μ = 1.0e-3 Pa s, ρ₀ = 998.2 kg/m³) with a0 = 100 m/s, gravity −9.81 m/s² on z.
    fn default() -> Self {
        Self {
            eos: Tait::water(100.0),
            viscosity: 1.0e-3,
            gravity: [0.0, 0.0, -9.81],
            mach_ref: 1.0,
            pressure_floor: f64::NEG_INFINITY,
            velocity_diffusion: crate::ausm_plus::K_U,
            velocity_jump: VelocityJump::Reconstructed,
            limit_jump: false,
            viscous: Viscous::Stress,
        }
    }
}

/// The kernels' support and how their geometry is computed (the accuracy and cost knob).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kernel {
    /// Spheres of radius h ([`fvpm::geometry`]: exact, or a surface quadrature).
    Sphere(Method),
    /// Axis-aligned cubes of half-width h ([`fvpm::cube::geometry`], exact; the
    /// rectangular kernel of Jahanbakhsh et al. 2016): about 20× cheaper than the exact
    /// spheres at the same volume (`cargo bench -p fvpm --bench geometry`), 16× on the
    /// jet (README).
    Cube,
}

impl From<Method> for Kernel {
    fn from(method: Method) -> Self {
        Self::Sphere(method)
    }
}

impl Kernel {
    /// The size h of this kernel with the volume of a sphere of radius `radius` (m): the
    /// radius itself, or the cube's half-width (π/6)^⅓ radius.
    pub fn of_sphere(self, radius: f64) -> f64 {
        match self {
            Self::Sphere(_) => radius,
            Self::Cube => radius * (std::f64::consts::PI / 6.0).cbrt(),
        }
    }
}

/// Images of the particles near the cloud's symmetry planes ([`Cloud::symmetry`]) and
/// its periodic cell's ends ([`Cloud::period`]), numbered after the particles in the
/// neighbours and the geometry: image k is particle `source[k]` reflected on the axes
/// `flip[k]` and then moved by `shift[k]`, its state the source's mirrored (a move
/// changes no vector).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Images {
    /// The particle each image mirrors.
    pub source: Vec<usize>,
    /// The axes each image is reflected on.
    pub flip: Vec<[bool; 3]>,
    /// Each image's move after its reflection (whole periodic cells), m.
    pub shift: Vec<V3>,
}

impl Images {
    /// The images of the particles at `x` (kernel sizes `h`) across the planes x_d = 0 of
    /// the axes in `symmetry` and across the ends of the periodic cells [0, L_d) of the
    /// axes with a `period` L_d: every particle within 2 max h of a plane or an end, and
    /// of two or three of them for the image across all (all the kernels that can reach
    /// a particle's). Only symmetry planes: the images in the order of their reflections'
    /// masks Σ 2^d, as before periodic cells were built.
    fn of(x: &[V3], h: &[f64], symmetry: [bool; 3], period: [Option<f64>; 3]) -> Self {
        let mut out = Self::default();
        if !symmetry.contains(&true) && period.iter().all(Option::is_none) {
            return out;
        }
        let reach = 2.0 * h.iter().fold(0.0_f64, |m, &v| m.max(v));
        // Per axis: 0 as it is; 1 reflected (a symmetry plane) or moved up a cell; 2
        // moved down a cell. The codes Σ c_d 3^d in ascending order.
        let option = |p: &V3, d: usize, c: u32| -> Option<(bool, f64)> {
            match (c, period[d]) {
                (0, _) => Some((false, 0.0)),
                (1, None) => (symmetry[d] && p[d] < reach).then_some((true, 0.0)),
                (1, Some(l)) => (p[d] < reach).then_some((false, l)),
                (2, Some(l)) => (p[d] >= l - reach).then_some((false, -l)),
                _ => None,
            }
        };
        for (i, p) in x.iter().enumerate() {
            for code in 1..27u32 {
                let c = [code % 3, code / 3 % 3, code / 9];
                let mut flip = [false; 3];
                let mut shift = [0.0; 3];
                let all = (0..3).all(|d| match option(p, d, c[d]) {
                    Some((f, s)) => {
                        (flip[d], shift[d]) = (f, s);
                        true
                    }
                    None => false,
                });
                if all {
                    out.source.push(i);
                    out.flip.push(flip);
                    out.shift.push(shift);
                }
            }
        }
        out
    }

    /// The positions `x` (m, one per particle) followed by their images'.
    pub(crate) fn place(&self, x: &[V3]) -> Vec<V3> {
        self.extend_moved(x, |p, f, t| {
            let r = reflect(p, f);
            std::array::from_fn(|d| r[d] + t[d])
        })
    }

    /// Number of images.
    pub fn len(&self) -> usize {
        self.source.len()
    }

    /// No images.
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    /// `v` (one entry per particle) followed by its images' entries, `mirror` mapping a
    /// source's entry to its image's.
    pub(crate) fn extend<T: Copy>(&self, v: &[T], mirror: impl Fn(T, [bool; 3]) -> T) -> Vec<T> {
        self.extend_moved(v, |e, f, _| mirror(e, f))
    }

    /// [`Images::extend`] with each image's move too: `mirror(entry, flip, shift)`.
    fn extend_moved<T: Copy>(&self, v: &[T], mirror: impl Fn(T, [bool; 3], V3) -> T) -> Vec<T> {
        let mut out = Vec::with_capacity(v.len() + self.len());
        out.extend_from_slice(v);
        out.extend(
            self.source
                .iter()
                .zip(&self.flip)
                .zip(&self.shift)
                .map(|((&s, &f), &t)| mirror(v[s], f, t)),
        );
        out
    }
}

/// Why a step cannot be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The geometry failed (coincident kernels, or a value not finite).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// Symmetry planes and periodic cells that do not make a cell.
    #[error("the cell: {0}")]
    Cell(String),
    /// A combination the 3-D solver does not build.
    #[error("not supported in 3-D: {0}")]
    NotSupported(&'static str),
    /// A particle lost its volume or its state is not finite.
    #[error("particle {i} at ({:.4e}, {:.4e}, {:.4e}) m: {what}", x[0], x[1], x[2])]
    Broken {
        /// The particle.
        i: usize,
        /// Where it is, m.
        x: V3,
        /// What went wrong.
        what: &'static str,
    },
}

/// A 3-D particle cloud and its state.
#[derive(Debug, Clone)]
pub struct Cloud {
    /// Positions (x, y, z), m.
    pub x: Vec<V3>,
    /// Kernel sizes (a sphere's radius, a cube's half-width), m.
    pub h: Vec<f64>,
    /// What each particle is.
    pub kind: Vec<Kind>,
    /// The kernels' support and how their geometry is computed.
    pub kernel: Kernel,
    /// Symmetry planes x_d = 0 (per axis; the cloud lies on their positive side): the
    /// particles near them are mirrored across them ([`Images`]). Set by
    /// [`Cloud::at_rest_symmetric`].
    pub symmetry: [bool; 3],
    /// Periodic cells [0, L_d) (per axis, the length L_d in m; none: not periodic): what
    /// leaves one end comes back at the other, and the particles near one end are the
    /// neighbours of those near the other ([`Images`]), a flow uniform along the axis (a
    /// fully developed channel). Set by [`Cloud::at_rest_in`].
    pub period: [Option<f64>; 3],
    /// How the fluid particles move: with the fluid ([`Motion::Fluid`]) or with its
    /// velocity along one axis only ([`Motion::Along`], 0 x, 1 y, 2 z: a fully developed
    /// flow along a periodic axis keeps its rows of particles at their distances from the
    /// wall); [`Motion::Fixed`] is not built in 3-D.
    pub motion: Motion,
    /// The interfaces' velocity between moving particles: the mean ½(ẋ_i + ẋ_j) (default)
    /// or the exact rate of the volumes ([`InterfaceVelocity::Exact`]: the normal speed
    /// (A_ij·ẋ_i − A_ji·ẋ_j)/|Γ_ij| of the parts of Γ_ij, [`Geometry::parts`]).
    pub interface_velocity: InterfaceVelocity,
    /// The images at `x`, numbered after the particles in `neighbours` and
    /// `geometry` (their rows and volumes are partial; only the particles' are used).
    pub images: Images,
    /// The neighbours at `x`, images included.
    pub neighbours: Neighbours,
    /// The geometry at `x`, images included.
    pub geometry: Geometry,
    /// Masses m_i = V_i ρ_i, kg.
    pub mass: Vec<f64>,
    /// Momenta, kg m/s.
    pub momentum: Vec<V3>,
    /// Simulated time, s.
    pub time: f64,
    /// The fluid's force on the walls over the last step, N.
    pub wall_force: V3,
    /// Speed of the particle-velocity correction, m/s (0: particles move with the fluid;
    /// [`crate::axisym::solver::Cloud::shift`]).
    pub shift: f64,
    /// How fluid and wall particles exchange fluxes.
    pub wall_flux: WallFlux,
    /// Fluid particles within 0.4 (h_i + h_j) of a wall particle do not move toward the
    /// wall ([`crate::axisym::solver::Cloud::wall_stop`]).
    pub wall_stop: bool,
    /// The wall particles' spacing, m (the distance to a mirror wall's surface is the
    /// nearest wall particle's less half of it).
    pub wall_spacing: f64,
    /// The walls' unit normal (into them) when they are one plane, or none. A fluid
    /// particle's wall normal is then the plane's, not Σ Γ_ij over its wall neighbours,
    /// which tilts as the particle slides past the wall particles' lattice: a tilted
    /// normal gives a particle sliding along the wall an approach speed, and the mirror
    /// wall's Riemann problem turns it into a drag (README, the 3-D channel).
    pub wall_plane: Option<V3>,
    /// The fluid's force on each wall particle over the last step, N (0 for the others).
    pub wall_load: Vec<V3>,
    /// The turbulence model (none: laminar, and nothing is paid for it).
    pub turbulence: Option<KEpsilon>,
    /// Turbulent kinetic energy per particle, m²/s² (0 when laminar).
    pub k: Vec<f64>,
    /// Its dissipation rate per particle, m²/s³ (0 when laminar).
    pub epsilon: Vec<f64>,
}

/// Densities, pressures, velocities and sound speeds, per particle.
#[derive(Debug, Clone, Default)]
pub struct Fields {
    /// Density, kg/m³.
    pub rho: Vec<f64>,
    /// Pressure, Pa.
    pub p: Vec<f64>,
    /// Velocity, m/s.
    pub u: Vec<V3>,
    /// Sound speed, m/s.
    pub a: Vec<f64>,
}

/// The particle that sets the stable step ([`Cloud::limiting_step`]), as it was then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limiter {
    /// Its index in the cloud.
    pub index: usize,
    /// What it is.
    pub kind: Kind,
    /// Where it is, m.
    pub position_m: V3,
    /// Its density over ρ0.
    pub density_ratio: f64,
    /// Its speed, m/s.
    pub speed_m_s: f64,
    /// Whether the viscous limit set the step (otherwise the acoustic one).
    pub viscous: bool,
}

impl Physics {
    /// The options this solver does not build (none now: every velocity jump is built).
    pub fn check(&self) -> Result<(), StepError> {
        Ok(())
    }
}

impl Cloud {
    /// Particles at `x` with kernel sizes `h`, at rest with the densities `rho` (kg/m³):
    /// their masses come from the volumes of `kernel`'s geometry.
    pub fn at_rest(
        x: Vec<V3>,
        h: Vec<f64>,
        kind: Vec<Kind>,
        rho: &[f64],
        kernel: impl Into<Kernel>,
    ) -> Result<Self, StepError> {
        Self::at_rest_symmetric(x, h, kind, rho, kernel, [false; 3])
    }

    /// [`Cloud::at_rest`] with the symmetry planes x_d = 0 of the axes in `symmetry` (the
    /// particles on their positive side).
    pub fn at_rest_symmetric(
        x: Vec<V3>,
        h: Vec<f64>,
        kind: Vec<Kind>,
        rho: &[f64],
        kernel: impl Into<Kernel>,
        symmetry: [bool; 3],
    ) -> Result<Self, StepError> {
        Self::at_rest_in(x, h, kind, rho, kernel, symmetry, [None; 3])
    }

    /// [`Cloud::at_rest_symmetric`] with periodic cells [0, L_d) along the axes with a
    /// `period` L_d (m; at least four of the largest kernel sizes, so that a kernel meets
    /// one copy of each particle; not along an axis with a symmetry plane), the particles
    /// inside them.
    pub fn at_rest_in(
        x: Vec<V3>,
        h: Vec<f64>,
        kind: Vec<Kind>,
        rho: &[f64],
        kernel: impl Into<Kernel>,
        symmetry: [bool; 3],
        period: [Option<f64>; 3],
    ) -> Result<Self, StepError> {
        let kernel = kernel.into();
        let largest = h.iter().fold(0.0_f64, |m, &v| m.max(v));
        for d in 0..3 {
            if let Some(l) = period[d] {
                if symmetry[d] {
                    return Err(StepError::Cell(format!(
                        "axis {d} is both periodic and a symmetry plane"
                    )));
                }
                if !(l.is_finite() && l >= 4.0 * largest) {
                    return Err(StepError::Cell(format!(
                        "the period {l:e} m along axis {d} is not at least four kernel sizes \
                         ({:e} m)",
                        4.0 * largest
                    )));
                }
            }
        }
        if let Some(i) = (0..x.len()).find(|&i| {
            (0..3).any(|d| {
                symmetry[d] && x[i][d].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
            })
        }) {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "not on the positive side of a symmetry plane",
            });
        }
        if let Some(i) = (0..x.len())
            .find(|&i| (0..3).any(|d| period[d].is_some_and(|l| !(0.0..l).contains(&x[i][d]))))
        {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "outside its periodic cell",
            });
        }
        let (images, neighbours, g) = geometry_at(&x, &h, kernel, symmetry, period)?;
        let mass = g.volume.iter().zip(rho).map(|(v, r)| v * r).collect();
        let n = x.len();
        Ok(Self {
            x,
            h,
            kind,
            kernel,
            symmetry,
            period,
            motion: Motion::Fluid,
            interface_velocity: InterfaceVelocity::Mean,
            images,
            neighbours,
            geometry: g,
            mass,
            momentum: vec![[0.0; 3]; n],
            time: 0.0,
            wall_force: [0.0; 3],
            shift: 0.0,
            wall_flux: WallFlux::Particle,
            wall_stop: false,
            wall_spacing: 0.0,
            wall_plane: None,
            wall_load: vec![[0.0; 3]; n],
            turbulence: None,
            k: vec![0.0; n],
            epsilon: vec![0.0; n],
        })
    }

    /// Densities, pressures, velocities and sound speeds now.
    pub fn fields(&self, physics: &Physics) -> Result<Fields, StepError> {
        fields_at(
            &self.x,
            &self.geometry,
            &self.kind,
            &self.mass,
            &self.momentum,
            physics,
        )
    }

    /// The particles then their images at the cloud's state: positions, kinds, kernels,
    /// fields and wall sides ([`extended`]).
    pub(crate) fn state(&self, physics: &Physics) -> Result<Extended, StepError> {
        let own = self.fields(physics)?;
        Ok(extended(
            &self.images,
            (&self.x, &self.kind, &self.h),
            &own,
            (&self.neighbours, &self.geometry),
            self.turbulence.is_some().then_some(self.wall_plane),
        ))
    }

    /// One Heun step of `dt` (s): the geometry at the predictor's positions and at the
    /// step's end, then k and ε at the step's end ([`Cloud::advance_turbulence`]).
    pub fn step(&mut self, dt: f64, physics: &Physics) -> Result<(), StepError> {
        self.step_deferring_geometry(dt, physics)?;
        self.rebuild()?;
        self.advance_turbulence(dt, physics)
    }

    /// k and ε of the fluid particles advanced over the step `dt` (s) just taken, at the
    /// cloud's state ([`super::turbulence`]); nothing when laminar.
    pub fn advance_turbulence(&mut self, dt: f64, physics: &Physics) -> Result<(), StepError> {
        match self.turbulence {
            Some(model) => turbulence::advance(&model, self, dt, physics),
            None => Ok(()),
        }
    }

    /// [`Cloud::step`] without the geometry at the step's end: [`Cloud::rebuild`] and
    /// then [`Cloud::advance_turbulence`] must follow before the cloud is used (after the
    /// caller has added or removed particles, so that one geometry serves).
    pub(crate) fn step_deferring_geometry(
        &mut self,
        dt: f64,
        physics: &Physics,
    ) -> Result<(), StepError> {
        physics.check()?;
        match self.motion {
            Motion::Fluid => {}
            Motion::Along(a) if a < 3 => {}
            Motion::Along(_) => return Err(StepError::NotSupported("motion along an axis past z")),
            Motion::Fixed => return Err(StepError::NotSupported("fixed particles")),
        }
        let k1 = derivative(
            &self.x,
            &self.images,
            &self.neighbours,
            &self.geometry,
            self,
            &self.mass,
            &self.momentum,
            physics,
        )?;
        let n = self.x.len();
        let (mut x1, mut m1, mut q1) = (self.x.clone(), self.mass.clone(), self.momentum.clone());
        for i in 0..n {
            for d in 0..3 {
                x1[i][d] += dt * k1.dx[i][d];
                q1[i][d] += dt * k1.dq[i][d];
            }
            m1[i] += dt * k1.dm[i];
        }
        let crossed = self.stay_positive(&mut x1, &mut q1);
        let (images1, nb1, g1) =
            geometry_at(&x1, &self.h, self.kernel, self.symmetry, self.period)?;
        let mut k2 = derivative(&x1, &images1, &nb1, &g1, self, &m1, &q1, physics)?;
        // A particle the predictor took across a plane had its rates taken reflected:
        // back in the step's frame.
        for (i, d) in crossed {
            k2.dx[i][d] = -k2.dx[i][d];
            k2.dq[i][d] = -k2.dq[i][d];
        }
        for i in 0..n {
            for d in 0..3 {
                self.x[i][d] += 0.5 * dt * (k1.dx[i][d] + k2.dx[i][d]);
                self.momentum[i][d] += 0.5 * dt * (k1.dq[i][d] + k2.dq[i][d]);
            }
            self.mass[i] += 0.5 * dt * (k1.dm[i] + k2.dm[i]);
        }
        let (mut x, mut q) = (
            std::mem::take(&mut self.x),
            std::mem::take(&mut self.momentum),
        );
        self.stay_positive(&mut x, &mut q);
        (self.x, self.momentum) = (x, q);
        self.wall_force = std::array::from_fn(|d| 0.5 * (k1.wall_force[d] + k2.wall_force[d]));
        self.wall_load = k1
            .wall_load
            .iter()
            .zip(&k2.wall_load)
            .map(|(a, b)| std::array::from_fn(|d| 0.5 * (a[d] + b[d])))
            .collect();
        self.time += dt;
        Ok(())
    }

    /// Adds a particle at `x` with kernel size `h`, mass `mass` (kg), velocity `u`
    /// (m/s) and turbulence (k, ε) (m²/s², m²/s³; zeros when laminar); the geometry is
    /// rebuilt by [`Cloud::rebuild`].
    pub fn push(&mut self, x: V3, h: f64, kind: Kind, mass: f64, u: V3, turbulence: [f64; 2]) {
        self.x.push(x);
        self.h.push(h);
        self.kind.push(kind);
        self.mass.push(mass);
        self.momentum.push(u.map(|c| mass * c));
        self.wall_load.push([0.0; 3]);
        self.k.push(turbulence[0]);
        self.epsilon.push(turbulence[1]);
    }

    /// Keeps the particles whose `keep` entry is true (the geometry is rebuilt by
    /// [`Cloud::rebuild`]).
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.x.len(), "one entry per particle");
        fn by<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| k.next().copied().unwrap_or(false));
        }
        by(&mut self.x, keep);
        by(&mut self.h, keep);
        by(&mut self.kind, keep);
        by(&mut self.mass, keep);
        by(&mut self.momentum, keep);
        by(&mut self.wall_load, keep);
        by(&mut self.k, keep);
        by(&mut self.epsilon, keep);
    }

    /// Recomputes the images, the neighbours and the geometry at the particles'
    /// positions.
    pub fn rebuild(&mut self) -> Result<(), StepError> {
        (self.images, self.neighbours, self.geometry) =
            geometry_at(&self.x, &self.h, self.kernel, self.symmetry, self.period)?;
        Ok(())
    }

    /// A particle that crossed a symmetry plane is its image: reflected back, with its
    /// momentum (one on the plane, which would be its own image, a millionth of its
    /// kernel off it). One that left its periodic cell comes back at the other end (by
    /// whole cells). Returns the (particle, axis) reflected.
    fn stay_positive(&self, x: &mut [V3], q: &mut [V3]) -> Vec<(usize, usize)> {
        for d in 0..3 {
            if let Some(l) = self.period[d] {
                for p in x.iter_mut() {
                    if !(0.0..l).contains(&p[d]) {
                        let s = p[d].rem_euclid(l);
                        p[d] = if s >= l { 0.0 } else { s };
                    }
                }
            }
        }
        let mut crossed = Vec::new();
        for d in (0..3).filter(|&d| self.symmetry[d]) {
            for (i, (p, m)) in x.iter_mut().zip(q.iter_mut()).enumerate() {
                if p[d] < 0.0 {
                    p[d] = -p[d];
                    m[d] = -m[d];
                    crossed.push((i, d));
                }
                if p[d] == 0.0 {
                    p[d] = 1e-6 * self.h[i];
                }
            }
        }
        crossed
    }

    /// The largest stable step (s) at CFL number `cfl` and the particle that sets it:
    /// acoustic h/(a + |u|) and viscous ρh²/(2(μ + μ_t)) limits (mirror walls left out).
    pub fn limiting_step(
        &self,
        physics: &Physics,
        cfl: f64,
    ) -> Result<(f64, Option<Limiter>), StepError> {
        let f = self.fields(physics)?;
        let mu_t = turbulence::viscosity_now(self, physics)?;
        let mut dt = f64::INFINITY;
        let mut by: Option<(usize, bool)> = None;
        for i in 0..self.x.len() {
            if self.wall_flux == WallFlux::Mirror && self.kind[i] == Kind::Wall {
                continue;
            }
            let acoustic = cfl * self.h[i] / (f.a[i] + norm(f.u[i]));
            if acoustic < dt {
                (dt, by) = (acoustic, Some((i, false)));
            }
            let mu = physics.viscosity + mu_t[i];
            if mu > 0.0 {
                let viscous = cfl * 0.5 * f.rho[i] * self.h[i] * self.h[i] / mu;
                if viscous < dt {
                    (dt, by) = (viscous, Some((i, true)));
                }
            }
        }
        Ok((
            dt,
            by.map(|(i, viscous)| Limiter {
                index: i,
                kind: self.kind[i],
                position_m: self.x[i],
                density_ratio: f.rho[i] / physics.eos.rho0,
                speed_m_s: norm(f.u[i]),
                viscous,
            }),
        ))
    }
}

/// The images across the planes of `symmetry` and the ends of the cells of `period`, and
/// the neighbours and geometry of the particles at `x` with kernel sizes `h` and their
/// images.
pub(crate) fn geometry_at(
    x: &[V3],
    h: &[f64],
    kernel: Kernel,
    symmetry: [bool; 3],
    period: [Option<f64>; 3],
) -> Result<(Images, Neighbours, Geometry), StepError> {
    let images = Images::of(x, h, symmetry, period);
    if images.is_empty() {
        let (nb, g) = plain_geometry(x, h, kernel)?;
        return Ok((images, nb, g));
    }
    let (xe, he) = (images.place(x), images.extend(h, |v, _| v));
    // An error names the particles, not their images.
    let named = |k: usize| {
        if k < x.len() {
            k
        } else {
            images.source[k - x.len()]
        }
    };
    let found = match kernel {
        // The images' rows are their sources' reflected (and moved), at no geometry cost
        // of their own.
        Kernel::Cube => {
            let nb = Neighbours::find_cubes(&xe, &he);
            let mirrors = cube::Mirrors {
                real: x.len(),
                source: &images.source,
                flip: &images.flip,
                shift: &images.shift,
            };
            cube::geometry_mirrored(&xe, &he, &nb, mirrors)
                .map(|g| (nb, g))
                .map_err(StepError::from)
        }
        _ => plain_geometry(&xe, &he, kernel),
    };
    let (nb, g) = found.map_err(|e| match e {
        StepError::Geometry(GeometryError::Coincident { i, j }) => {
            StepError::Geometry(GeometryError::Coincident {
                i: named(i),
                j: named(j),
            })
        }
        StepError::Geometry(GeometryError::Invalid { i }) => {
            StepError::Geometry(GeometryError::Invalid { i: named(i) })
        }
        other => other,
    })?;
    Ok((images, nb, g))
}

/// The neighbours and geometry of particles at `x` with kernel sizes `h`.
fn plain_geometry(
    x: &[V3],
    h: &[f64],
    kernel: Kernel,
) -> Result<(Neighbours, Geometry), StepError> {
    Ok(match kernel {
        Kernel::Sphere(method) => {
            let nb = Neighbours::find(x, h);
            let g = geometry(x, h, &nb, method)?;
            (nb, g)
        }
        Kernel::Cube => {
            let nb = Neighbours::find_cubes(x, h);
            let g = cube::geometry(x, h, &nb)?;
            (nb, g)
        }
    })
}

fn fields_at(
    x: &[V3],
    geometry: &Geometry,
    kind: &[Kind],
    mass: &[f64],
    momentum: &[V3],
    physics: &Physics,
) -> Result<Fields, StepError> {
    let n = x.len();
    let (mut rho, mut p, mut u, mut a) =
        (vec![0.0; n], vec![0.0; n], vec![[0.0; 3]; n], vec![0.0; n]);
    for i in 0..n {
        let v = geometry.volume[i];
        if !(v > 0.0 && mass[i] > 0.0 && mass[i].is_finite()) {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "no volume or mass left",
            });
        }
        // An inlet is a free jet's water: reference density, no gauge pressure.
        rho[i] = if kind[i] == Kind::Inlet {
            physics.eos.rho0
        } else {
            mass[i] / v
        };
        p[i] = physics.eos.pressure(rho[i]).max(physics.pressure_floor);
        a[i] = physics.eos.sound_speed(rho[i]);
        if kind[i] != Kind::Wall {
            u[i] = momentum[i].map(|q| q / mass[i]);
        }
        if !(p[i].is_finite() && u[i].iter().all(|c| c.is_finite())) {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "pressure or velocity not finite",
            });
        }
    }
    Ok(Fields { rho, p, u, a })
}

struct Derivative {
    wall_force: V3,
    wall_load: Vec<V3>,
    dx: Vec<V3>,
    dm: Vec<f64>,
    dq: Vec<V3>,
}

/// A fluid particle next to a mirror wall: the wall's unit normal (into the wall) and
/// the distance to its surface, m.
struct MirrorWall {
    normal: V3,
    distance: f64,
}

/// What a particle sees of the wall particles among its neighbours ([`wall_side`]): the
/// wall's unit normal (into the wall), the distance to the nearest wall particle, and to
/// the nearest within 0.4 (h_i + h_j) (∞ if none is that near), m.
pub(crate) type Side = (V3, f64, f64);

/// The distance from a particle to the wall's surface (m), the nearest wall particle
/// `nearest` (m) away: half the wall particles' `spacing` less (half the distance without
/// a spacing), at least a twentieth of it.
pub(crate) fn wall_distance(nearest: f64, spacing: f64) -> f64 {
    let distance = if spacing > 0.0 {
        nearest - 0.5 * spacing
    } else {
        0.5 * nearest
    };
    distance.max(0.05 * nearest)
}

/// What particle `i` sees of the wall particles among its neighbours ([`Side`]); none
/// without a wall neighbour. The normal is `plane`'s when the walls are one plane
/// ([`Cloud::wall_plane`]), else Σ Γ_ij over the wall neighbours.
fn wall_side(
    i: usize,
    (kind, h): (&[Kind], &[f64]),
    x: &[V3],
    (nb, g): (&Neighbours, &Geometry),
    plane: Option<V3>,
) -> Option<Side> {
    let (mut nearest, mut close, mut normal) = (f64::INFINITY, f64::INFINITY, [0.0; 3]);
    let gam = &g.gamma[nb.offset[i]..nb.offset[i + 1]];
    for (&j, gij) in nb.row(i).iter().zip(gam) {
        let j = j as usize;
        if kind[j] != Kind::Wall {
            continue;
        }
        for d in 0..3 {
            normal[d] += gij[d];
        }
        let dist = norm(sub(x[j], x[i]));
        nearest = nearest.min(dist);
        if dist < 0.4 * (h[i] + h[j]) {
            close = close.min(dist);
        }
    }
    let len = norm(normal);
    let normal = plane.unwrap_or_else(|| normal.map(|v| v / len));
    (nearest.is_finite() && len > 0.0).then_some((normal, nearest, close))
}

/// The particles then their images at one state.
pub(crate) struct Extended {
    /// Positions, m (the images' reflected).
    pub x: Vec<V3>,
    /// Kinds.
    pub kind: Vec<Kind>,
    /// Kernel sizes, m.
    pub h: Vec<f64>,
    /// Fields, the images' their sources' mirrored.
    pub f: Fields,
    /// Wall sides of the particles that are not walls (the images' reflected), when
    /// asked for; empty otherwise.
    pub sides: Vec<Option<Side>>,
}

/// The particles at `x` (kinds, kernels), their fields `own`, then their `images`'; with
/// `sides` (the walls' plane, if one: [`Cloud::wall_plane`]), what each non-wall particle
/// sees of the walls at neighbours and geometry `(nb, g)` (an image's own geometry row is
/// partial and not read: its side is its source's reflected).
pub(crate) fn extended(
    images: &Images,
    (x, kind, h): (&[V3], &[Kind], &[f64]),
    own: &Fields,
    (nb, g): (&Neighbours, &Geometry),
    sides: Option<Option<V3>>,
) -> Extended {
    let n = x.len();
    let f = Fields {
        rho: images.extend(&own.rho, |v, _| v),
        p: images.extend(&own.p, |v, _| v),
        u: images.extend(&own.u, reflect),
        a: images.extend(&own.a, |v, _| v),
    };
    let x = images.place(x);
    let kind = images.extend(kind, |v, _| v);
    let h = images.extend(h, |v, _| v);
    let sides = if let Some(plane) = sides {
        let own: Vec<Option<Side>> = (0..n)
            .into_par_iter()
            .map(|i| {
                (kind[i] != Kind::Wall)
                    .then(|| wall_side(i, (&kind, &h), &x, (nb, g), plane))
                    .flatten()
            })
            .collect();
        images.extend(&own, |side, flip| {
            side.map(|(normal, nearest, close)| (reflect(normal, flip), nearest, close))
        })
    } else {
        Vec::new()
    };
    Extended {
        x,
        kind,
        h,
        f,
        sides,
    }
}

/// The velocity gradient of particle `i`, grad[c][d] = ∂u_c/∂x_d.
pub(crate) fn velocity_gradient(
    i: usize,
    nb: &Neighbours,
    g: &Geometry,
    u: &[V3],
) -> [[f64; 3]; 3] {
    gradient_with(i, nb, g, u[i], |j| u[j])
}

/// The velocity gradient of particle `i` (velocity `ui`) with its neighbours' velocities
/// `u_of(j)`.
fn gradient_with(
    i: usize,
    nb: &Neighbours,
    g: &Geometry,
    ui: V3,
    u_of: impl Fn(usize) -> V3,
) -> [[f64; 3]; 3] {
    let mut grad = [[0.0; 3]; 3];
    let gam = &g.gamma[nb.offset[i]..nb.offset[i + 1]];
    for (&j, gij) in nb.row(i).iter().zip(gam) {
        let uj = u_of(j as usize);
        for c in 0..3 {
            for d in 0..3 {
                grad[c][d] += 0.5 * (ui[c] + uj[c]) * gij[d];
            }
        }
    }
    let v = g.volume[i];
    for c in 0..3 {
        for d in 0..3 {
            grad[c][d] = (grad[c][d] + ui[c] * g.boundary[i][d]) / v;
        }
    }
    grad
}

/// Each particle's kernel centroid offset δ_i (m) and velocity gradient for the consistent
/// reconstruction ([`VelocityJump::Consistent`]), particles then images.
type Reconstruction = (Vec<V3>, Vec<[[f64; 3]; 3]>);

/// The consistent reconstruction of the `n` particles at `x` (images after them, with
/// kinds `kind`, neighbours `nb`, geometry `g`, velocities `u`), extended to the images:
/// the kernel's centroid offset δ_i = Σ_j ¼|d_ij|² Γ_ij/V_i and the velocity gradient with
/// a mirror wall's particles (`walls[i]`; none for particle walls) as the extension of
/// the particle's own velocity, as the axisymmetric solver's
/// ([`crate::axisym::solver::VelocityJump::Consistent`]): the approach through zero at
/// the wall's surface, the velocity along the wall with the slope that carries the
/// wall's stress, τ_w/(μ + μ_t) — `slope(i)` is (μ + μ_w)/(μ + μ_t), 1 when laminar (the
/// no-slip line). The distance to the wall's surface is read along its normal, half the
/// wall `spacing` short of the nearest wall particle's projection. A particle without a
/// mirror wall keeps its plain gradient, `plain[i]` ([`velocity_gradient`]'s).
#[allow(clippy::too_many_arguments)]
fn consistent_reconstruction(
    n: usize,
    images: &Images,
    (x, kind): (&[V3], &[Kind]),
    (nb, g): (&Neighbours, &Geometry),
    (u, plain): (&[V3], &[[[f64; 3]; 3]]),
    walls: &[Option<MirrorWall>],
    slope: impl Fn(usize) -> f64 + Sync,
    spacing: f64,
) -> Reconstruction {
    let (delta, grads): (Vec<V3>, Vec<[[f64; 3]; 3]>) = (0..n)
        .into_par_iter()
        .map(|i| {
            let gam = &g.gamma[nb.offset[i]..nb.offset[i + 1]];
            let mut delta = [0.0; 3];
            for (&j, gij) in nb.row(i).iter().zip(gam) {
                let d = sub(x[j as usize], x[i]);
                let q = 0.25 * dot(d, d) / g.volume[i];
                for k in 0..3 {
                    delta[k] += q * gij[k];
                }
            }
            let ui = u[i];
            let grad = match walls.get(i).and_then(Option::as_ref) {
                Some(w) if kind[i] != Kind::Wall => {
                    let (nw, slope) = (w.normal, slope(i));
                    let along = dot(ui, nw);
                    let un = nw.map(|v| along * v);
                    let ut: V3 = std::array::from_fn(|k| ui[k] - un[k]);
                    let depth = |j: usize| dot(sub(x[j], x[i]), nw);
                    let y = if spacing > 0.0 {
                        let nearest = nb
                            .row(i)
                            .iter()
                            .map(|&j| j as usize)
                            .filter(|&j| kind[j] == Kind::Wall)
                            .map(depth)
                            .fold(f64::INFINITY, f64::min);
                        (nearest - 0.5 * spacing).max(0.05 * spacing)
                    } else {
                        w.distance
                    };
                    gradient_with(i, nb, g, ui, |j| {
                        if kind[j] != Kind::Wall {
                            return u[j];
                        }
                        let beyond = (depth(j) - y).max(0.0);
                        let (sn, st) = (-beyond / y, 1.0 - slope * (y + beyond) / y);
                        std::array::from_fn(|k| sn * un[k] + st * ut[k])
                    })
                }
                _ => plain[i],
            };
            (delta, grad)
        })
        .unzip();
    (
        images.extend(&delta, reflect),
        images.extend(&grads, mirrored_gradient),
    )
}

/// A gradient ∂u_a/∂x_b reflected on the axes `flip`: its sign changes with each of a and
/// b reflected.
fn mirrored_gradient(gr: [[f64; 3]; 3], flip: [bool; 3]) -> [[f64; 3]; 3] {
    let s = |d: usize| if flip[d] { -1.0 } else { 1.0 };
    std::array::from_fn(|a| std::array::from_fn(|b| s(a) * s(b) * gr[a][b]))
}

/// u_j − ½ ∇u_j d − (u_i + ½ ∇u_i d) along `n`, d = x_j − x_i.
fn reconstructed_jump(ui: V3, uj: V3, gi: &[[f64; 3]; 3], gj: &[[f64; 3]; 3], d: V3, n: V3) -> f64 {
    (0..3)
        .map(|k| {
            let slope = |gr: &[[f64; 3]; 3]| dot(gr[k], d);
            (uj[k] - ui[k] - 0.5 * (slope(gi) + slope(gj))) * n[k]
        })
        .sum()
}

/// The rates at positions `x` with neighbours `nb` and geometry `g` (the cloud gives
/// kinds, kernels and options).
#[allow(clippy::too_many_arguments)]
fn derivative(
    x: &[V3],
    images: &Images,
    nb: &Neighbours,
    g: &Geometry,
    c: &Cloud,
    mass: &[f64],
    momentum: &[V3],
    physics: &Physics,
) -> Result<Derivative, StepError> {
    let n = x.len();
    // The particles then their images: positions and kernels reflected, fields the
    // sources' mirrored (an image's own geometry row is partial and not read).
    let own = fields_at(x, g, &c.kind, mass, momentum, physics)?;
    let mirror = c.wall_flux == WallFlux::Mirror;
    let Extended {
        x,
        kind,
        h,
        f,
        sides,
    } = extended(
        images,
        (x, &c.kind, &c.h),
        &own,
        (nb, g),
        (mirror || c.wall_stop || c.turbulence.is_some()).then_some(c.wall_plane),
    );
    let (x, kind, h) = (&x[..], &kind[..], &h[..]);
    let walls: Vec<Option<MirrorWall>> = if mirror {
        sides
            .iter()
            .map(|side| {
                side.map(|(normal, nearest, _)| MirrorWall {
                    normal,
                    distance: wall_distance(nearest, c.wall_spacing),
                })
            })
            .collect()
    } else {
        Vec::new()
    };
    // k–ε's eddy viscosities: μ + μ_t in the stress, μ + μ_w in a mirror wall's traction.
    let eddies: Option<Eddies> = c.turbulence.as_ref().map(|model| {
        turbulence::eddies(
            model,
            images,
            kind,
            nb,
            &f,
            (&c.k, &c.epsilon),
            &sides,
            c.wall_spacing,
            physics,
        )
    });
    let mu0 = physics.viscosity;
    let mu = |i: usize| mu0 + eddies.as_ref().map_or(0.0, |e| e.mu_t[i]);
    let mu_wall = |i: usize| eddies.as_ref().map_or(mu0, |e| e.at_wall(i, mu0));
    let viscous = mu0 > 0.0 || eddies.is_some();
    let reconstruct =
        physics.velocity_jump != VelocityJump::Raw && physics.velocity_diffusion > 0.0;
    let grads: Option<Vec<[[f64; 3]; 3]>> = (viscous || reconstruct).then(|| {
        let own: Vec<[[f64; 3]; 3]> = (0..n)
            .into_par_iter()
            .map(|i| velocity_gradient(i, nb, g, &f.u))
            .collect();
        images.extend(&own, mirrored_gradient)
    });
    let centred: Option<Reconstruction> = grads
        .as_deref()
        .filter(|_| reconstruct && physics.velocity_jump == VelocityJump::Consistent)
        .map(|plain| {
            let slope = |i: usize| {
                let m = mu(i);
                if m > 0.0 { mu_wall(i) / m } else { 1.0 }
            };
            consistent_reconstruction(
                n,
                images,
                (x, kind),
                (nb, g),
                (&f.u, &plain[..n]),
                &walls,
                slope,
                c.wall_spacing,
            )
        });
    let laplacian = physics.viscous == Viscous::Laplacian;
    // Deviatoric stress (μ + μ_t)(∇u + ∇uᵀ − ⅔ ∇·u I).
    let s: Option<Vec<[[f64; 3]; 3]>> =
        grads.as_ref().filter(|_| viscous && !laplacian).map(|gr| {
            gr.par_iter()
                .enumerate()
                .map(|(i, g)| {
                    let div = g[0][0] + g[1][1] + g[2][2];
                    let m = mu(i);
                    std::array::from_fn(|a| {
                        std::array::from_fn(|b| {
                            let iso = if a == b { 2.0 * div / 3.0 } else { 0.0 };
                            m * (g[a][b] + g[b][a] - iso)
                        })
                    })
                })
                .collect()
        });
    // The velocity `v` of particle i with the particle-velocity correction added: away
    // from every neighbour.
    let corrected = |i: usize, mut v: V3| -> V3 {
        if c.shift > 0.0 {
            for &j in nb.row(i) {
                let j = j as usize;
                let o = sub(x[i], x[j]);
                let d = norm(o);
                let q = 1.0 - d / (h[i] + h[j]);
                if d > 0.0 && q > 0.0 {
                    let w = c.shift * q * q / d;
                    for k in 0..3 {
                        v[k] += w * o[k];
                    }
                }
            }
        }
        v
    };
    // Along one axis: the fluid's velocity and the correction's along it.
    let along = match c.motion {
        Motion::Along(a) => Some(a),
        _ => None,
    };
    let xdot: Vec<V3> = (0..n)
        .into_par_iter()
        .map(|i| match (kind[i], along) {
            (Kind::Wall, _) => [0.0; 3],
            (Kind::Inlet, _) => f.u[i],
            (Kind::Fluid, Some(a)) => {
                let mut v = [0.0; 3];
                v[a] = corrected(i, f.u[i])[a];
                v
            }
            (Kind::Fluid, None) => {
                let mut v = corrected(i, f.u[i]);
                if c.wall_stop
                    && let Some((e, _, close)) = sides[i]
                    && close.is_finite()
                {
                    let toward = dot(v, e);
                    if toward > 0.0 {
                        for k in 0..3 {
                            v[k] -= toward * e[k];
                        }
                    }
                }
                v
            }
        })
        .collect();
    let xdot = images.extend(&xdot, reflect);
    let state = |i: usize| State {
        rho: f.rho[i],
        u: f.u[i],
        p: f.p[i],
        a: f.a[i],
    };
    // The flux from fluid particle `i` into its wall image across the unit normal `n`,
    // the interface at rest ([`crate::axisym::solver`]'s mirror wall): the Riemann
    // problem sees only the approach along the wall's normal, reconstructed at the
    // wall's surface and limited by the particle's own.
    let wall_flux = |i: usize, j: usize, n: V3| {
        let mut me = state(i);
        if let Some(w) = &walls[i] {
            let nw = w.normal;
            let mut approach = dot(me.u, nw);
            if let (Some(grads), true) = (&grads, reconstruct) {
                let gr = &grads[i];
                let at_wall: f64 = (0..3)
                    .map(|k| (me.u[k] + w.distance * dot(gr[k], nw)) * nw[k])
                    .sum();
                approach = if approach * at_wall > 0.0 {
                    approach.signum() * approach.abs().min(at_wall.abs())
                } else {
                    0.0
                };
            }
            me.u = nw.map(|v| approach * v);
        }
        let hydro = f.rho[i] * dot(physics.gravity, sub(x[j], x[i]));
        let image = State {
            u: me.u.map(|v| -v),
            p: me.p + hydro,
            ..me
        };
        flux_up_with(
            &me,
            &image,
            n,
            [0.0; 3],
            hydro,
            physics.mach_ref,
            physics.velocity_diffusion,
        )
    };
    let rows: Vec<(f64, V3)> = (0..n)
        .into_par_iter()
        .map(|i| {
            let me = state(i);
            let (mut dm, mut dq) = (0.0, [0.0; 3]);
            let span = nb.offset[i]..nb.offset[i + 1];
            let parts = &g.parts[span.clone()];
            for (e, (&j, gij)) in nb.row(i).iter().zip(&g.gamma[span]).enumerate() {
                let j = j as usize;
                let len = norm(*gij);
                if len == 0.0 {
                    continue;
                }
                let n = gij.map(|v| v / len);
                let (wall_i, wall_j) = (kind[i] == Kind::Wall, kind[j] == Kind::Wall);
                let fl: Flux<3> = if mirror && wall_i && wall_j {
                    continue;
                } else if mirror && wall_j {
                    wall_flux(i, j, n)
                } else if mirror && wall_i {
                    let back = wall_flux(j, i, n.map(|v| -v));
                    Flux {
                        mass: -back.mass,
                        momentum: back.momentum.map(|v| -v),
                    }
                } else {
                    let other = state(j);
                    let w: V3 = match c.interface_velocity {
                        InterfaceVelocity::Mean => {
                            std::array::from_fn(|k| 0.5 * (xdot[i][k] + xdot[j][k]))
                        }
                        InterfaceVelocity::Exact => {
                            let [a, b] = parts[e];
                            let swept = dot(a, xdot[i]) - dot(b, xdot[j]);
                            n.map(|v| v * swept / len)
                        }
                    };
                    let d = sub(x[j], x[i]);
                    let rho = 0.5 * (f.rho[i] + f.rho[j]);
                    let hydro = rho * dot(physics.gravity, d);
                    let jump = grads
                        .as_ref()
                        .filter(|_| reconstruct && !wall_i && !wall_j)
                        .map(|gr| match &centred {
                            // From the kernels' centroids x + δ.
                            Some((delta, cg)) => {
                                let dc: V3 =
                                    std::array::from_fn(|k| d[k] + delta[j][k] - delta[i][k]);
                                reconstructed_jump(f.u[i], f.u[j], &cg[i], &cg[j], dc, n)
                            }
                            None => reconstructed_jump(f.u[i], f.u[j], &gr[i], &gr[j], d, n),
                        })
                        .map(|jump| match physics.limit_jump {
                            true => limited_jump(jump, dot(sub(f.u[j], f.u[i]), n)),
                            false => jump,
                        });
                    flux_up_jump(
                        &me,
                        &other,
                        n,
                        w,
                        hydro,
                        physics.mach_ref,
                        physics.velocity_diffusion,
                        jump,
                    )
                };
                dm -= len * fl.mass;
                for k in 0..3 {
                    dq[k] -= len * fl.momentum[k];
                }
                if mirror && (wall_i || wall_j) {
                    // The wall's no-slip traction on the fluid particle (its reaction on
                    // the wall particle): −μ u_t / y over the face's share Γ_ij · n_w.
                    let (fl_i, sign) = if wall_j { (i, 1.0) } else { (j, -1.0) };
                    if let (true, Some(w)) = (viscous, &walls[fl_i]) {
                        let u = f.u[fl_i];
                        let along = dot(u, w.normal);
                        let share = sign * dot(*gij, w.normal);
                        let k = mu_wall(fl_i) / w.distance * share;
                        for d in 0..3 {
                            dq[d] -= sign * k * (u[d] - along * w.normal[d]);
                        }
                    }
                } else if viscous && laplacian {
                    let k = 0.5 * (mu(i) + mu(j)) * len / norm(sub(x[j], x[i]));
                    for d in 0..3 {
                        dq[d] += k * (f.u[j][d] - f.u[i][d]);
                    }
                } else if let Some(s) = &s {
                    for a in 0..3 {
                        for b in 0..3 {
                            dq[a] += 0.5 * (s[i][a][b] + s[j][a][b]) * gij[b];
                        }
                    }
                }
            }
            for k in 0..3 {
                dq[k] += mass[i] * physics.gravity[k];
            }
            (dm, dq)
        })
        .collect();
    let mut d = Derivative {
        wall_force: [0.0; 3],
        wall_load: vec![[0.0; 3]; n],
        dx: vec![[0.0; 3]; n],
        dm: vec![0.0; n],
        dq: vec![[0.0; 3]; n],
    };
    for (i, (dm, dq)) in rows.into_iter().enumerate() {
        match kind[i] {
            Kind::Fluid => {
                d.dm[i] = dm;
                d.dx[i] = xdot[i];
                d.dq[i] = dq;
            }
            Kind::Wall => {
                d.dm[i] = dm;
                // What the fluid gives it, less its own weight.
                let force: V3 = std::array::from_fn(|k| dq[k] - mass[i] * physics.gravity[k]);
                for k in 0..3 {
                    d.wall_force[k] += force[k];
                }
                d.wall_load[i] = force;
            }
            Kind::Inlet => d.dx[i] = xdot[i],
        }
    }
    Ok(d)
}

#[cfg(test)]
mod tests;
