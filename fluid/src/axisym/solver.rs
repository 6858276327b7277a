//! The axisymmetric weakly compressible FVPM fluid: mass and momentum of every particle
//! (paper eqs. 1–2 with the Tait pressure, eq. 4, and the Newtonian stress, eqs. 5–6 with
//! μ_t = 0), AUSM+ fluxes, Heun's RK2, on one of two kernels ([`Kernel`]):
//!
//! * squares ([`super::geometry`]) on fixed particles (the Eulerian limit of FVPM's ALE):
//!   cheap and exact, but their interaction vectors jump when two parallel edges cross,
//!   and a lattice whose edges are misaligned by round-off already carries hydrostatic
//!   force errors of 13–29 % of a particle's weight in some rows (measured on a 1 mm
//!   lattice; none on a lattice of exactly representable positions), so they cannot move;
//! * discs ([`super::disc`]), whose Γ_ij vary continuously, on particles that move with
//!   the fluid (Lagrangian ALE), the geometry recomputed at every stage.
//!
//! Per radian of azimuth, with m_i = V_i ρ_i and q_i = m_i u_i:
//!
//!   dm_i/dt = −Σ_j |Γ_ij| ṁ(i→j),
//!   dq_i/dt = −Σ_j |Γ_ij| f(i→j) + Σ_j ½(s_i + s_j)·Γ_ij + (p_i − s_θθ,i, 0) A_i + m_i g,
//!
//! ṁ and f the AUSM+ mass and momentum fluxes along Γ_ij/|Γ_ij| through an interface
//! moving at ½(ẋ_i + ẋ_j) (or at the exact rate of the volumes, [`InterfaceVelocity`]).
//! The (p − s_θθ)A term is the hoop source of the r equation; with the geometry's
//! identity Σ_j Γ_ij + Γ_i^b = (A_i, 0) a uniform pressure exerts no force. In the planar
//! frame ([`Frame::Planar`]) everything is per metre of depth and A_i = 0.
//! Velocity gradients are ∇u_i = [Σ_j ½(u_i + u_j) ⊗ Γ_ij + u_i ⊗ Γ_i^b − (u_i ⊗ e_r) A_i]/V_i,
//! exact for a uniform field; the hoop strain is u_r/r.
//!
//! Boundaries: the cloud's edge carries no flux (zero gauge pressure, zero traction); wall
//! particles are at rest (no slip) and keep their mass balance, so their pressure holds the
//! fluid up. The paper uses one layer of wall particles (§II.C.2); with the central pressure
//! flux the fluid layer next to a one-layer wall misses 12.5 % of its weight's support at
//! rest (the first-order error next to the cloud's edge), two layers leave under 0.05 %
//! (tests).

// Component loops over (r, z) read as the formulas do.
#![allow(clippy::needless_range_loop)]

use rayon::prelude::*;

use super::disc::{DiscError, disc_geometry_periodic};
use super::geometry::{Frame, Geometry, GeometryError, P2, Periodic, geometry};
use super::turbulence::KEpsilon;
use crate::ausm_plus::{State, flux, flux_up_jump, flux_up_with, limited_jump};
use crate::tait::Tait;

/// What a particle is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Water.
    Fluid,
    /// A wall particle at rest.
    Wall,
    /// An inlet particle: water moving at its given velocity and reference density, a
    /// source for the fluid it touches (its own state does not change).
    Inlet,
}

/// The fluid's physics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// Equation of state.
    pub eos: Tait,
    /// Dynamic viscosity μ, Pa s (0: inviscid).
    pub viscosity: f64,
    /// Gravity (r, z), m/s² (the r part must be 0 on an axisymmetric scene).
    pub gravity: P2,
    /// AUSM+-up's reference Mach number for the low-Mach scaling (0–1]; 1: unscaled
    /// ([`crate::ausm_plus::flux_up`]).
    pub mach_ref: f64,
    /// The lowest gauge pressure the water takes, Pa (−∞: the Tait pressure whatever its
    /// sign). A free-surface flow whose pressure is nowhere below the ambient (an
    /// impinging jet: p = ½ρ(C0² − |u|²) ≥ 0) can set 0, so that the tension a surface
    /// particle's kernel volume reads when it is exposed (a thin film is all surface)
    /// does not pull the water together.
    pub pressure_floor: f64,
    /// AUSM+-up's velocity-diffusion coefficient K_u (default [`crate::ausm_plus::K_U`],
    /// 0.75). On the raw jump ([`VelocityJump::Raw`]) it is a viscosity of order
    /// K_u f_a a h that the pipe's start measures (README); on the reconstructed one it
    /// damps the particle-scale noise only.
    pub velocity_diffusion: f64,
    /// What the velocity diffusion acts on between two fluid particles ([`VelocityJump`]).
    pub velocity_jump: VelocityJump,
    /// The reconstructed jump limited by the raw one (minmod; off by default: the
    /// numbers in the README were made without it; [`crate::three::solver::Physics::limit_jump`]).
    pub limit_jump: bool,
    /// How the viscous (and eddy-viscous) force is discretised ([`Viscous`]).
    pub viscous: Viscous,
}

/// The viscous force's discretisation between particles (a mirror wall's traction is
/// two-point in both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Viscous {
    /// The divergence of the Newtonian stress, Σ_j ½(s_i + s_j)·Γ_ij with s from each
    /// particle's velocity gradient (eqs. 5–6, the full stress with a varying μ_t): a
    /// stencil two neighbours wide, which next to a mirror wall reads the wall particles'
    /// rest in the first two rows' gradients. On the exact Poiseuille parabola of a
    /// periodic pipe (test, K_u = 0) its force is 1.42 times the right one in the axis row
    /// and 0.93, 0.49, 0.31, 1.93 times it in the last four rows at 16 per radius (0.95,
    /// 0.70, 0.57, 1.37 at 8): errors that do not shrink with the spacing. The jet and the
    /// dam break were validated on it.
    #[default]
    Stress,
    /// Two-point, Σ_j μ̄_ij (u_j − u_i) |Γ_ij|/d_ij over the pairs (μ̄ the pair's mean
    /// μ + μ_t), with the axisymmetric hoop term −μ u_r/r² V_i: μ∇²u. On the pipe's
    /// parabola it is exact inside; the axis row gets 0.927 of its force, the next 0.983,
    /// the last two 0.97 and 0.83 (the wall's two-point traction, first order) at every
    /// resolution (test). It leaves out the stress's ∇·(μ_t ∇uᵀ) and (μ/3)∇(∇·u), which
    /// vanish in a fully developed pipe and, for incompressible flow, where the eddy
    /// viscosity is uniform.
    Laplacian,
}

/// The velocity jump AUSM+-up's velocity diffusion damps between fluid particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VelocityJump {
    /// The particles' own velocities' difference along the pair's normal. On the many
    /// faces oblique to a shear flow this is the shear's, and the diffusion a viscosity of
    /// order K_u a h (sound, not flow, speed): the pipe's start lagged by 0.126 of
    /// gR²/4ν with sound at 20 m/s and 0.243 at 40 m/s, and the jet's film was 3.5–8
    /// times the inviscid thickness (README).
    Raw,
    /// The jump between the velocities reconstructed to the interface's midpoint from
    /// each side's gradient (zero for a linear field): the diffusion damps the
    /// particle-scale noise and leaves a smooth flow to the fluid's own viscosity.
    #[default]
    Reconstructed,
    /// [`VelocityJump::Reconstructed`] from each kernel's weighted centroid x_i + δ_i,
    /// δ_i = Σ_j ¼|d_ij|² Γ_ij/V_i (where a quadratic field's gradient is read: off x_i
    /// by ~h²/4r in the axisymmetric frame and toward the cloud's edge), with the wall
    /// particles of a mirror wall in the gradient as the extension of the particle's own
    /// velocity: the approach through zero at the wall's surface, −u_n y_j/y_i, the
    /// velocity along the wall with the slope that carries the wall's stress (y the
    /// distances to the wall's surface along its normal; at rest the wall particles bend
    /// the first two rows' gradients). On a sheared pipe lattice holding
    /// the Poiseuille parabola the largest reconstructed jump over cΔ² falls from ~1
    /// to 0.4–0.5 in the axis rows, from 0.1–0.25 to 0.03–0.08 inside, and from 2.7 / 5.2
    /// (8 / 16 per radius: first order) to 0.23 / 0.15 in the wall's rows (test). The
    /// periodic pipe's default; on the jet at 8 per diameter it reads 1.118 ½ρC0² at the
    /// stagnation point (1.007 on [`VelocityJump::Reconstructed`]), so the jet keeps that.
    Consistent,
}

impl Default for Physics {
    /// Water (μ = 1.0e-3 Pa s, ρ₀ = 998.2 kg/m³) with a0 = 100 m/s, gravity −9.81 m/s² on z.
    fn default() -> Self {
        Self {
            eos: Tait::water(100.0),
            viscosity: 1.0e-3,
            gravity: [0.0, -9.81],
            mach_ref: 1.0,
            pressure_floor: f64::NEG_INFINITY,
            velocity_diffusion: crate::ausm_plus::K_U,
            velocity_jump: VelocityJump::default(),
            limit_jump: false,
            viscous: Viscous::default(),
        }
    }
}

/// The kernel, and with it how particles move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// Squares, particles fixed.
    #[default]
    Square,
    /// Discs, particles moving with the fluid.
    Disc,
}

impl Kernel {
    fn geometry(
        self,
        frame: Frame,
        period: Option<Periodic>,
        x: &[P2],
        h: &[f64],
    ) -> Result<Geometry, StepError> {
        Ok(match (self, frame) {
            (Kernel::Square, _) if period.is_some() => {
                return Err(StepError::NotSupported(
                    "square kernels on a periodic cell (discs only)",
                ));
            }
            (Kernel::Square, Frame::Axisymmetric) => geometry(x, h)?,
            (Kernel::Square, Frame::Planar) => {
                return Err(StepError::NotSupported(
                    "square kernels in the planar frame (discs only)",
                ));
            }
            (Kernel::Disc, frame) => disc_geometry_periodic(frame, period, x, h)?,
        })
    }
}

/// The interface flux.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Riemann {
    /// AUSM+ (the paper's): central at the Mach numbers of a weakly compressible fluid
    /// (M ≈ 10⁻⁴ in a tank at rest), so it damps no acoustic mode; an open tank of moving
    /// particles breaks up within 0.04 s (README).
    AusmPlus,
    /// AUSM+-up, well balanced under gravity ([`crate::ausm_plus::flux_up`]): the same
    /// open tank stays at rest.
    #[default]
    AusmPlusUp,
}

/// Why a step cannot be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The geometry failed (a particle left r ≥ 0, or a value is not finite).
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The disc geometry failed.
    #[error(transparent)]
    Disc(#[from] DiscError),
    /// A combination this solver does not build.
    #[error("not supported: {0}")]
    NotSupported(&'static str),
    /// A particle lost its volume or its state is not finite.
    #[error("particle {i} at ({:.4e}, {:.4e}) m: {what}", x[0], x[1])]
    Broken {
        /// The particle.
        i: usize,
        /// Where it is, m.
        x: P2,
        /// What went wrong.
        what: &'static str,
    },
}

/// A particle cloud and its state.
#[derive(Debug, Clone)]
pub struct Cloud {
    /// Positions (r, z), m.
    pub x: Vec<P2>,
    /// Kernel half-widths, m.
    pub h: Vec<f64>,
    /// What each particle is.
    pub kind: Vec<Kind>,
    /// The kernel (and whether particles move).
    pub kernel: Kernel,
    /// The interface flux.
    pub riemann: Riemann,
    /// The particles' geometry at `x`.
    pub geometry: Geometry,
    /// Mass per radian m_i = V_i ρ_i, kg (planar: per metre of depth).
    pub mass: Vec<f64>,
    /// Momentum per radian, kg m/s.
    pub momentum: Vec<P2>,
    /// Simulated time, s.
    pub time: f64,
    /// The fluid's force on the walls over the last step (r, z), N per radian (planar:
    /// (x, y), N per metre of depth).
    pub wall_force: P2,
    /// Speed of the particle-velocity correction, m/s (0: particles move with the fluid).
    /// Fluid particles move at u_i + δ_i, δ_i = `shift` Σ_j (1 − d_ij/(h_i + h_j))²
    /// (x_i − x_j)/d_ij over their neighbours (fluid, wall and inlet): away from crowding,
    /// so that kernels cannot collapse onto each other (coincident kernels have no
    /// interaction vector to resist it); the fluxes see the particles' motion (ALE).
    pub shift: f64,
    /// What the correction does at the free surface ([`SurfaceShift`]).
    pub surface_shift: SurfaceShift,
    /// How fluid and wall particles exchange fluxes ([`WallFlux`]).
    pub wall_flux: WallFlux,
    /// The interfaces' velocity between moving particles ([`InterfaceVelocity`]).
    pub interface_velocity: InterfaceVelocity,
    /// How the fluid particles move on disc kernels ([`Motion`]; squares never move).
    pub motion: Motion,
    /// Fluid particles within 0.4 (h_i + h_j) of a wall particle (a spacing at 1.2
    /// spacings per kernel radius) do not move toward the wall: the particle's velocity
    /// loses its component along Σ_j Γ_ij over its wall neighbours (the wall's normal as
    /// the particle sees it) when that component approaches (ALE: the fluid's velocity is
    /// unchanged, its flux through the particle's moving faces carries the difference).
    /// Without it nothing keeps fluid particles that move with the fluid out of the
    /// wall's layers.
    pub wall_stop: bool,
    /// The turbulence model (none: laminar, and nothing is paid for it).
    pub turbulence: Option<KEpsilon>,
    /// Turbulent kinetic energy per particle, m²/s² (0 when laminar).
    pub k: Vec<f64>,
    /// Its dissipation rate per particle, m²/s³ (0 when laminar).
    pub epsilon: Vec<f64>,
    /// The wall particles' spacing, m: a fluid particle's distance to the wall surface
    /// is its distance to the nearest wall particle less half of it (the wall function).
    pub wall_spacing: f64,
    /// The walls' unit normal (into them) when they are one line of the (r, z) plane
    /// (a pipe's wall, a plate), or none: a fluid particle's wall normal is then the
    /// line's, not Σ Γ_ij over its wall neighbours, which tilts as the particle slides
    /// past the wall's particles (off by default; [`crate::three::solver::Cloud::wall_plane`]).
    pub wall_plane: Option<P2>,
    /// The fluid's pressure on each wall particle over the last step, Pa (0 for the other
    /// kinds): the normal part of the fluid's force on it (along Σ_j Γ_ij over its fluid
    /// neighbours) over its wetted area Σ_j |Γ_ij|.
    pub wall_pressure: Vec<f64>,
    /// The fluid's force on each wall particle over the last step (r, z), N per radian
    /// (0 for the other kinds); their sum is [`Cloud::wall_force`].
    pub wall_load: Vec<P2>,
}

/// The flux between a fluid (or inlet) particle and a wall particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WallFlux {
    /// The wall is a particle like the others with its own mass balance: fluid flows into
    /// its kernel through an interface moving at half the fluid particle's velocity, and
    /// its density, read from its mass and volume, is the pressure that holds the fluid
    /// up.
    #[default]
    Particle,
    /// The wall is a mirror at rest: the flux is AUSM+'s between the fluid particle and its
    /// image (density and sound speed its own, pressure its own plus the hydrostatic
    /// difference ρ g·(x_wall − x_i), velocity its approach along the wall's normal n_w =
    /// Σ Γ_ij over its wall neighbours, reversed — reconstructed at the wall's surface and
    /// limited by the particle's own when the velocity diffusion acts on the reconstructed
    /// jump) through an interface at rest. No mass crosses it, whatever the fluid
    /// particle's motion; the wall's own mass and density stay as they were (wall–wall
    /// pairs exchange nothing). No slip: the wall's traction on the fluid particle is
    /// −(μ + μ_t) u_t / y over each wall face's share Γ_ij · n_w of the wall (u_t its
    /// velocity along the wall, y its distance to the wall's surface, [`Cloud::wall_spacing`]).
    Mirror,
}
/// The velocity of the interface between two particles that move (ALE), through which
/// the relative flux ρ(u − w)·n passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InterfaceVelocity {
    /// ½(ẋ_i + ẋ_j): the volumes do not change at the rate the fluxes assume (the
    /// geometric conservation law fails by 25–100 % of dV_i/dt on a jittered cloud with
    /// random particle velocities, test), so moving particles make density, hence
    /// pressure, errors of their own. The default: the jet and the dam break were
    /// validated on it, and [`InterfaceVelocity::Exact`] gains nothing measured on them
    /// (README).
    #[default]
    Mean,
    /// The normal speed (A_ij·ẋ_i − A_ji·ẋ_j)/|Γ_ij| of the parts of Γ_ij each particle's
    /// kernel edge carries ([`Geometry::parts`]): between moving particles the volumes
    /// change exactly as the fluxes assume. Not at the cloud's edge, which carries no
    /// flux but moves with the particle (a correction or a wall stop that makes ẋ_i ≠ u_i
    /// there changes the volume alone), nor at a mirror wall's faces, whose interface is
    /// at rest. Measured: the dam break's front moves by under 1.6 % at 20 across; the jet
    /// at 8 / 16 per diameter reads 0.984 / 0.985 ρQC0 and 0.980 / 1.023 ½ρC0² (0.985 /
    /// 0.984 and 1.007 / 1.012 on the mean), its film at 16 1.18–1.19 of inviscid (1.19–1.20),
    /// its momentum balance closing within 0.87 / 0.48 % of the plate force (0.12 % on the
    /// mean; the inlet's exchange with the water under it is the balance's unmeasured
    /// term).
    Exact,
}

/// How fluid particles on disc kernels move (ALE: whatever they do, the fluxes through
/// their moving faces carry the fluid's motion relative to them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Motion {
    /// With the fluid (Lagrangian), plus the correction ([`Cloud::shift`]) and the wall
    /// stop ([`Cloud::wall_stop`]).
    #[default]
    Fluid,
    /// With the fluid's velocity along one axis only (0: r or x, 1: z or y), neither
    /// corrected nor stopped (in 3-D, [`crate::three::solver::Cloud::motion`]: any axis,
    /// with the correction's component along it): a fully developed flow along a periodic
    /// axis keeps its rows of particles at their distances from the wall. Moving with the
    /// fluid, a sustained
    /// shear drifts the rows off their radii (0.05 spacings over 50 R/U in a laminar pipe)
    /// until, at ~55 R/U, the arrangement collapses onto the wall (measured, README).
    Along(usize),
    /// At rest (Eulerian): the geometry is computed once; k and ε are not carried (the
    /// particles' motion is their advection), so only a flow without advection of k and
    /// ε, such as a fully developed one, is modelled right.
    Fixed,
}

/// The particle-velocity correction at the cloud's edge (the free surface).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SurfaceShift {
    /// Away from every neighbour, the surface's normal included.
    #[default]
    Full,
    /// Along the surface only: a particle whose kernel reaches the cloud's edge (its
    /// boundary vector Γ_i^b above 5 % of V_i/h_i) loses the correction's component along
    /// Γ_i^b, the outward normal (Lind et al.'s free-surface treatment of shifting). A
    /// surface particle has neighbours on one side only, so the full correction pushes it
    /// out of the water, the cloud's edge with it. Measured on the jet (README): it does
    /// not keep the film together any longer than [`SurfaceShift::Full`].
    Tangential,
}

/// What one evaluation of the right-hand side saw, per particle.
#[derive(Debug, Clone, Default)]
pub struct Fields {
    /// Density, kg/m³.
    pub rho: Vec<f64>,
    /// Pressure, Pa.
    pub p: Vec<f64>,
    /// Velocity, m/s.
    pub u: Vec<P2>,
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
    /// Where it is (r, z or x, y), m.
    pub position_m: P2,
    /// Its density over the reference density ρ0.
    pub density_ratio: f64,
    /// Its speed, m/s.
    pub speed_m_s: f64,
    /// Its sound speed, m/s.
    pub sound_m_s: f64,
    /// Whether the viscous limit ρh²/(2(μ + μ_t)) set the step (otherwise h/(a + |u|)).
    pub viscous: bool,
}

impl Cloud {
    /// Particles at `x` with half-widths `h`, at rest with the densities `rho` (kg/m³):
    /// their masses come from the exact volumes (axisymmetric).
    pub fn at_rest(
        x: Vec<P2>,
        h: Vec<f64>,
        kind: Vec<Kind>,
        rho: &[f64],
        kernel: Kernel,
    ) -> Result<Self, StepError> {
        Self::at_rest_in(Frame::Axisymmetric, x, h, kind, rho, kernel)
    }

    /// [`Cloud::at_rest`] in `frame`: in the planar one masses and momenta are per metre
    /// of depth, and nothing is mirrored at x = 0.
    pub fn at_rest_in(
        frame: Frame,
        x: Vec<P2>,
        h: Vec<f64>,
        kind: Vec<Kind>,
        rho: &[f64],
        kernel: Kernel,
    ) -> Result<Self, StepError> {
        let g = kernel.geometry(frame, None, &x, &h)?;
        let mass = g.volume.iter().zip(rho).map(|(v, r)| v * r).collect();
        let n = x.len();
        Ok(Self {
            x,
            h,
            kind,
            kernel,
            riemann: Riemann::default(),
            geometry: g,
            mass,
            momentum: vec![[0.0; 2]; n],
            time: 0.0,
            wall_force: [0.0; 2],
            shift: 0.0,
            surface_shift: SurfaceShift::default(),
            wall_flux: WallFlux::default(),
            interface_velocity: InterfaceVelocity::default(),
            motion: Motion::default(),
            wall_stop: false,
            turbulence: None,
            k: vec![0.0; n],
            epsilon: vec![0.0; n],
            wall_spacing: 0.0,
            wall_plane: None,
            wall_pressure: vec![0.0; n],
            wall_load: vec![[0.0; 2]; n],
        })
    }

    /// The cloud on a cell periodic along `period` (discs only): the particles, which
    /// must lie in the cell, keep their densities and velocities, their masses and momenta
    /// follow their volumes on the closed cell (an end particle's kernel no longer reaches
    /// the cloud's edge there).
    pub fn with_period(mut self, period: Periodic) -> Result<Self, StepError> {
        let g = self
            .kernel
            .geometry(self.geometry.frame, Some(period), &self.x, &self.h)?;
        for i in 0..self.x.len() {
            let scale = g.volume[i] / self.geometry.volume[i];
            self.mass[i] *= scale;
            self.momentum[i] = [self.momentum[i][0] * scale, self.momentum[i][1] * scale];
        }
        self.geometry = g;
        Ok(self)
    }

    /// Densities, pressures, velocities and sound speeds at positions `x`.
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

    /// One Heun step of `dt` (s): the geometry at the predictor's positions and, for
    /// moving kernels, at the step's end, then k and ε at the step's end
    /// ([`Cloud::advance_turbulence`]).
    pub fn step(&mut self, dt: f64, physics: &Physics) -> Result<(), StepError> {
        if self.step_deferring_geometry(dt, physics)? {
            self.rebuild()?;
        }
        self.advance_turbulence(dt, physics)
    }

    /// k and ε of the fluid particles advanced over the step `dt` (s) just taken, at the
    /// cloud's state; nothing when laminar.
    pub fn advance_turbulence(&mut self, dt: f64, physics: &Physics) -> Result<(), StepError> {
        match self.turbulence {
            Some(model) => model.advance(self, dt, physics),
            None => Ok(()),
        }
    }

    /// [`Cloud::step`] without the geometry at the step's end and k–ε's advance on it:
    /// returns whether [`Cloud::rebuild`] must follow (moving kernels), and then
    /// [`Cloud::advance_turbulence`] must, before the cloud is used — after the caller has
    /// added or removed particles, so that one geometry serves (the jet's inlet and
    /// outlet change the particles on a quarter of its steps at 32 per diameter) and k–ε
    /// advances on the particles that stay, as in the 3-D solver.
    pub(crate) fn step_deferring_geometry(
        &mut self,
        dt: f64,
        physics: &Physics,
    ) -> Result<bool, StepError> {
        let k1 = derivative(
            &self.x,
            &self.geometry,
            self,
            &self.mass,
            &self.momentum,
            physics,
        )?;
        let n = self.x.len();
        let (mut x1, mut m1, mut q1) = (self.x.clone(), self.mass.clone(), self.momentum.clone());
        for i in 0..n {
            for d in 0..2 {
                x1[i][d] += dt * k1.dx[i][d];
                q1[i][d] += dt * k1.dq[i][d];
            }
            m1[i] += dt * k1.dm[i];
        }
        let (frame, period) = (self.geometry.frame, self.geometry.period);
        if frame == Frame::Axisymmetric {
            reflect_at_axis(&mut x1, &mut q1);
        }
        if let Some(p) = period {
            x1.iter_mut().for_each(|x| *x = p.wrap(*x));
        }
        let moving = self.kernel == Kernel::Disc && self.motion != Motion::Fixed;
        let g1 = if moving {
            self.kernel.geometry(frame, period, &x1, &self.h)?
        } else {
            self.geometry.clone()
        };
        let k2 = derivative(&x1, &g1, self, &m1, &q1, physics)?;
        for i in 0..n {
            for d in 0..2 {
                self.x[i][d] += 0.5 * dt * (k1.dx[i][d] + k2.dx[i][d]);
                self.momentum[i][d] += 0.5 * dt * (k1.dq[i][d] + k2.dq[i][d]);
            }
            self.mass[i] += 0.5 * dt * (k1.dm[i] + k2.dm[i]);
        }
        if frame == Frame::Axisymmetric {
            reflect_at_axis(&mut self.x, &mut self.momentum);
        }
        if let Some(p) = period {
            self.x.iter_mut().for_each(|x| *x = p.wrap(*x));
        }
        self.wall_force = [
            0.5 * (k1.wall_force[0] + k2.wall_force[0]),
            0.5 * (k1.wall_force[1] + k2.wall_force[1]),
        ];
        self.wall_pressure = k1
            .wall_pressure
            .iter()
            .zip(&k2.wall_pressure)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        self.wall_load = k1
            .wall_load
            .iter()
            .zip(&k2.wall_load)
            .map(|(a, b)| [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
            .collect();
        self.time += dt;
        Ok(moving)
    }

    /// Adds a particle at `x` with kernel radius `h`, mass `mass` (kg per radian),
    /// velocity `u` and turbulence (k, ε) (m²/s², m²/s³; zeros when laminar); the
    /// geometry is rebuilt by [`Cloud::rebuild`].
    pub fn push(&mut self, x: P2, h: f64, kind: Kind, mass: f64, u: P2, turbulence: [f64; 2]) {
        self.x.push(x);
        self.h.push(h);
        self.kind.push(kind);
        self.mass.push(mass);
        self.momentum.push([mass * u[0], mass * u[1]]);
        self.k.push(turbulence[0]);
        self.epsilon.push(turbulence[1]);
        self.wall_pressure.push(0.0);
        self.wall_load.push([0.0; 2]);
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
        by(&mut self.wall_pressure, keep);
        by(&mut self.wall_load, keep);
        by(&mut self.k, keep);
        by(&mut self.epsilon, keep);
    }

    /// The pressure on a wall of particle columns (the jet's plate): per column of wall
    /// particles at one r, sorted by r, the fluid's force toward the wall (−z) on all its
    /// layers over the column's ring (between the midpoints to its neighbours; the first
    /// from the axis), Pa — so that 2π Σ p ring = the wall's load along −z (planar: over
    /// the column's length, the first from x = 0, which assumes a plate from there). The
    /// fluid particles next to the wall read less than this (the interface pressure adds
    /// their push toward the wall).
    pub fn plate_pressure(&self) -> Vec<(f64, f64)> {
        let mut walls: Vec<(f64, f64)> = (0..self.x.len())
            .filter(|&i| self.kind[i] == Kind::Wall)
            .map(|i| (self.x[i][0], -self.wall_load[i][1]))
            .collect();
        walls.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut columns: Vec<(f64, f64)> = Vec::new();
        for (r, f) in walls {
            match columns.last_mut() {
                Some(c) if c.0 == r => c.1 += f,
                _ => columns.push((r, f)),
            }
        }
        (0..columns.len())
            .map(|k| {
                let r = columns[k].0;
                let inner = if k == 0 {
                    0.0
                } else {
                    0.5 * (columns[k - 1].0 + r)
                };
                let outer = match columns.get(k + 1) {
                    Some(c) => 0.5 * (r + c.0),
                    None => 2.0 * r - inner,
                };
                let span = match self.geometry.frame {
                    Frame::Axisymmetric => 0.5 * (outer * outer - inner * inner),
                    Frame::Planar => outer - inner,
                };
                (r, columns[k].1 / span)
            })
            .collect()
    }

    /// Recomputes the geometry after particles were added or removed (the geometry depends
    /// on positions and radii only, not on kinds).
    pub fn rebuild(&mut self) -> Result<(), StepError> {
        self.geometry =
            self.kernel
                .geometry(self.geometry.frame, self.geometry.period, &self.x, &self.h)?;
        Ok(())
    }

    /// The largest stable step (s) at CFL number `cfl`: acoustic h/(a + |u|) and viscous
    /// ρ h²/(μ + μ_t) limits (mirror walls left out: their state is not used).
    pub fn stable_step(&self, physics: &Physics, cfl: f64) -> Result<f64, StepError> {
        Ok(self.limiting_step(physics, cfl)?.0)
    }

    /// [`Cloud::stable_step`] and the particle that sets it, as it is now (none in an
    /// empty cloud).
    pub fn limiting_step(
        &self,
        physics: &Physics,
        cfl: f64,
    ) -> Result<(f64, Option<Limiter>), StepError> {
        let f = self.fields(physics)?;
        let mu_t = match &self.turbulence {
            Some(m) => m.viscosity(self, &self.x, &self.geometry, &f, physics),
            None => vec![0.0; self.x.len()],
        };
        let mut dt = f64::INFINITY;
        let mut by: Option<(usize, bool)> = None;
        for i in 0..self.x.len() {
            // A mirror wall's own state takes no part in the fluxes.
            if self.wall_flux == WallFlux::Mirror && self.kind[i] == Kind::Wall {
                continue;
            }
            let speed = f.u[i][0].hypot(f.u[i][1]);
            let acoustic = cfl * self.h[i] / (f.a[i] + speed);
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
        let limiter = by.map(|(i, viscous)| Limiter {
            index: i,
            kind: self.kind[i],
            position_m: self.x[i],
            density_ratio: f.rho[i] / physics.eos.rho0,
            speed_m_s: f.u[i][0].hypot(f.u[i][1]),
            sound_m_s: f.a[i],
            viscous,
        });
        Ok((dt, limiter))
    }
}

fn fields_at(
    x: &[P2],
    geometry: &Geometry,
    kind: &[Kind],
    mass: &[f64],
    momentum: &[P2],
    physics: &Physics,
) -> Result<Fields, StepError> {
    let n = x.len();
    let (mut rho, mut p, mut u, mut a) =
        (vec![0.0; n], vec![0.0; n], vec![[0.0; 2]; n], vec![0.0; n]);
    for i in 0..n {
        let v = geometry.volume[i];
        if !(v > 0.0 && mass[i] > 0.0 && mass[i].is_finite()) {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "no volume or mass left",
            });
        }
        // An inlet is a free jet's water: reference density, no gauge pressure (its own
        // kernel volume, at the cloud's edge, would read it in tension).
        rho[i] = if kind[i] == Kind::Inlet {
            physics.eos.rho0
        } else {
            mass[i] / v
        };
        p[i] = physics.eos.pressure(rho[i]).max(physics.pressure_floor);
        a[i] = physics.eos.sound_speed(rho[i]);
        if kind[i] != Kind::Wall {
            u[i] = [momentum[i][0] / mass[i], momentum[i][1] / mass[i]];
        }
        if !(p[i].is_finite() && u[i][0].is_finite() && u[i][1].is_finite()) {
            return Err(StepError::Broken {
                i,
                x: x[i],
                what: "pressure or velocity not finite",
            });
        }
    }
    Ok(Fields { rho, p, u, a })
}

/// The symmetry axis: a particle carried across r = 0 is its own mirror image, at −r
/// with the radial momentum reversed.
fn reflect_at_axis(x: &mut [P2], q: &mut [P2]) {
    for (p, m) in x.iter_mut().zip(q.iter_mut()) {
        if p[0] < 0.0 {
            p[0] = -p[0];
            m[0] = -m[0];
        }
    }
}

struct Derivative {
    /// The fluid's force on the wall particles (r, z), N per radian.
    wall_force: P2,
    /// The fluid's pressure on each wall particle, Pa ([`Cloud::wall_pressure`]).
    wall_pressure: Vec<f64>,
    /// The fluid's force on each wall particle, N per radian ([`Cloud::wall_load`]).
    wall_load: Vec<P2>,
    dx: Vec<P2>,
    dm: Vec<f64>,
    dq: Vec<P2>,
}

/// A fluid particle next to a mirror wall.
struct MirrorWall {
    /// The wall's unit normal, into the wall: Σ Γ_ij over the wall neighbours.
    normal: P2,
    /// The distance to the wall's surface, m: to the nearest wall particle less half the
    /// wall spacing ([`Cloud::wall_spacing`]; half the distance when that is unset, the
    /// mirror's own surface halfway to its image), at least 5 % of that distance.
    distance: f64,
}

/// What particle `i` sees of the wall particles among its neighbours: the wall's unit
/// normal (into the wall, Σ Γ_ij over them), the distance to the nearest, and to the
/// nearest within 0.4 (h_i + h_j) (∞ if none is that near); none without a wall
/// neighbour.
pub(crate) fn wall_side(i: usize, c: &Cloud, x: &[P2], g: &Geometry) -> Option<(P2, f64, f64)> {
    let (mut nearest, mut close, mut normal) = (f64::INFINITY, f64::INFINITY, [0.0; 2]);
    let gam = &g.gamma[g.neighbours.offset[i]..g.neighbours.offset[i + 1]];
    for (&j, gij) in g.neighbours.row(i).iter().zip(gam) {
        let j = j as usize;
        if c.kind[j] != Kind::Wall {
            continue;
        }
        normal[0] += gij[0];
        normal[1] += gij[1];
        let o = g.offset(x, i, j);
        let d = o[0].hypot(o[1]);
        nearest = nearest.min(d);
        if d < 0.4 * (c.h[i] + c.h[j]) {
            close = close.min(d);
        }
    }
    let len = normal[0].hypot(normal[1]);
    let normal = c
        .wall_plane
        .unwrap_or_else(|| [normal[0] / len, normal[1] / len]);
    (nearest.is_finite() && len > 0.0).then_some((normal, nearest, close))
}

fn mirror_wall(c: &Cloud, side: Option<(P2, f64, f64)>) -> Option<MirrorWall> {
    side.map(|(normal, nearest, _)| {
        let distance = if c.wall_spacing > 0.0 {
            nearest - 0.5 * c.wall_spacing
        } else {
            0.5 * nearest
        };
        MirrorWall {
            normal,
            distance: distance.max(0.05 * nearest),
        }
    })
}

/// The velocity gradient of particle `i`, grad[c][d] = ∂u_c/∂x_d, and its hoop strain
/// u_r/r (0 in the planar frame, where A_i = 0 too):
/// ∇u_i = [Σ_j ½(u_i + u_j) ⊗ Γ_ij + u_i ⊗ Γ_i^b − (u_i ⊗ e_r) A_i]/V_i (exact for a uniform
/// field).
pub(crate) fn velocity_gradient(
    i: usize,
    x: &[P2],
    h: &[f64],
    g: &Geometry,
    u: &[P2],
) -> ([[f64; 2]; 2], f64) {
    gradient_with(i, x, h, g, u[i], |j| u[j])
}

/// [`velocity_gradient`] with the neighbours' velocities from `u_of` (particle `i`'s own
/// `ui`).
fn gradient_with(
    i: usize,
    x: &[P2],
    h: &[f64],
    g: &Geometry,
    ui: P2,
    u_of: impl Fn(usize) -> P2,
) -> ([[f64; 2]; 2], f64) {
    let mut grad = [[0.0; 2]; 2];
    let row = g.neighbours.row(i);
    let gam = &g.gamma[g.neighbours.offset[i]..g.neighbours.offset[i + 1]];
    for (&j, gij) in row.iter().zip(gam) {
        let uj = u_of(j as usize);
        for c in 0..2 {
            for d in 0..2 {
                grad[c][d] += 0.5 * (ui[c] + uj[c]) * gij[d];
            }
        }
    }
    for c in 0..2 {
        for d in 0..2 {
            grad[c][d] += ui[c] * g.boundary[i][d];
        }
        grad[c][0] -= ui[c] * g.area[i];
    }
    let v = g.volume[i];
    for row in &mut grad {
        for e in row.iter_mut() {
            *e /= v;
        }
    }
    let hoop = match g.frame {
        Frame::Axisymmetric => ui[0] / x[i][0].max(0.5 * h[i]),
        Frame::Planar => 0.0,
    };
    (grad, hoop)
}

/// The velocity jump along `n` between particles i and j reconstructed to the midpoint of
/// `d` (from i's point to j's) with their gradients `grads`:
/// u_j − ½ ∇u_j d − (u_i + ½ ∇u_i d) (unlimited: a minmod with the raw jump doubled the
/// pipe's start's error and did not hold the tank any better).
fn reconstructed_jump(ui: P2, uj: P2, grads: ([[f64; 2]; 2], [[f64; 2]; 2]), d: P2, n: P2) -> f64 {
    let (gi, gj) = grads;
    (0..2)
        .map(|k| {
            let slope = |gr: [[f64; 2]; 2]| gr[k][0] * d[0] + gr[k][1] * d[1];
            (uj[k] - ui[k] - 0.5 * (slope(gi) + slope(gj))) * n[k]
        })
        .sum()
}

/// Each particle's centroid offset (m) and velocity gradient for the consistent
/// reconstruction.
type Reconstruction = (Vec<P2>, Vec<[[f64; 2]; 2]>);

/// A particle's velocity gradient and hoop strain ([`velocity_gradient`]).
type GradientHoop = ([[f64; 2]; 2], f64);

/// The consistent reconstruction ([`VelocityJump::Consistent`]) of every particle: its
/// kernel's centroid offset δ_i = Σ_j ¼|d_ij|² Γ_ij/V_i (m) and its velocity gradient with
/// a mirror wall's particles (`walls[i]`, empty for particle walls) as the extension of
/// its own velocity `u[i]`: the approach through zero at the wall's surface, the velocity
/// along the wall with the slope that carries the wall's stress, τ_w/(μ + μ_t) =
/// (u_t/y)(μ + μ_w)/(μ + μ_t) (`mu` the particles' μ + μ_t, `mu_wall` the wall's μ + μ_w
/// under k–ε; laminar: the no-slip line). A particle without a mirror wall keeps its
/// plain gradient, `plain[i]` ([`velocity_gradient`]'s).
fn consistent_reconstruction(
    c: &Cloud,
    x: &[P2],
    g: &Geometry,
    (u, plain): (&[P2], &[GradientHoop]),
    walls: &[Option<MirrorWall>],
    mu: Option<&[f64]>,
    mu_wall: Option<&[f64]>,
) -> Reconstruction {
    let kind = &c.kind;
    (0..x.len())
        .into_par_iter()
        .map(|i| {
            let gam = &g.gamma[g.neighbours.offset[i]..g.neighbours.offset[i + 1]];
            let mut delta = [0.0; 2];
            for (&j, gij) in g.neighbours.row(i).iter().zip(gam) {
                let d = g.offset(x, i, j as usize);
                let q = 0.25 * (d[0] * d[0] + d[1] * d[1]) / g.volume[i];
                delta[0] += q * gij[0];
                delta[1] += q * gij[1];
            }
            let ui = u[i];
            let grad = match walls.get(i).and_then(Option::as_ref) {
                Some(w) if kind[i] != Kind::Wall => {
                    let slope = match (mu_wall, mu) {
                        (Some(mw), Some(m)) if m[i] > 0.0 => mw[i] / m[i],
                        _ => 1.0,
                    };
                    let nw = w.normal;
                    let along = ui[0] * nw[0] + ui[1] * nw[1];
                    let un = [along * nw[0], along * nw[1]];
                    let ut = [ui[0] - un[0], ui[1] - un[1]];
                    // Distances along the wall's normal: to its surface, half a wall
                    // spacing short of the nearest wall particle's projection (the
                    // distance to that particle itself grows by up to 24 % as the particle
                    // slides past it), and each wall particle's beyond the surface.
                    let depth = |j: usize| {
                        let o = g.offset(x, i, j);
                        o[0] * nw[0] + o[1] * nw[1]
                    };
                    let y = if c.wall_spacing > 0.0 {
                        let nearest = g
                            .neighbours
                            .row(i)
                            .iter()
                            .map(|&j| j as usize)
                            .filter(|&j| kind[j] == Kind::Wall)
                            .map(depth)
                            .fold(f64::INFINITY, f64::min);
                        (nearest - 0.5 * c.wall_spacing).max(0.05 * c.wall_spacing)
                    } else {
                        w.distance
                    };
                    gradient_with(i, x, &c.h, g, ui, |j| {
                        if kind[j] != Kind::Wall {
                            return u[j];
                        }
                        let beyond = (depth(j) - y).max(0.0);
                        let sn = -beyond / y;
                        let st = 1.0 - slope * (y + beyond) / y;
                        [sn * un[0] + st * ut[0], sn * un[1] + st * ut[1]]
                    })
                    .0
                }
                _ => plain[i].0,
            };
            (delta, grad)
        })
        .unzip()
}

/// Deviatoric stress (s_rr, s_rz, s_zz, s_θθ) of every particle, Pa, from its velocity
/// gradient and hoop strain ([`velocity_gradient`]) and its dynamic viscosity `mu[i]`
/// (molecular plus eddy, Pa s).
fn stresses(grads: &[([[f64; 2]; 2], f64)], mu: &[f64]) -> Vec<[f64; 4]> {
    grads
        .par_iter()
        .zip(mu)
        .map(|(&(grad, hoop), &mu)| {
            let div = grad[0][0] + grad[1][1] + hoop;
            [
                2.0 * mu * (grad[0][0] - div / 3.0),
                mu * (grad[0][1] + grad[1][0]),
                2.0 * mu * (grad[1][1] - div / 3.0),
                2.0 * mu * (hoop - div / 3.0),
            ]
        })
        .collect()
}

/// The rates at positions `x` with geometry `g` (the cloud gives kinds and kernels).
fn derivative(
    x: &[P2],
    g: &Geometry,
    c: &Cloud,
    mass: &[f64],
    momentum: &[P2],
    physics: &Physics,
) -> Result<Derivative, StepError> {
    let kind = &c.kind;
    let moving = c.kernel == Kernel::Disc && c.motion != Motion::Fixed;
    let f = fields_at(x, g, kind, mass, momentum, physics)?;
    let mirror = c.wall_flux == WallFlux::Mirror;
    // What each fluid (or inlet) particle sees of the walls, read once for the wall stop
    // and the mirror wall.
    let sides: Vec<Option<(P2, f64, f64)>> = if mirror || c.wall_stop {
        (0..x.len())
            .into_par_iter()
            .map(|i| {
                (kind[i] != Kind::Wall)
                    .then(|| wall_side(i, c, x, g))
                    .flatten()
            })
            .collect()
    } else {
        Vec::new()
    };
    // Next to a mirror wall: the wall's normal and the distance to its surface.
    let walls: Vec<Option<MirrorWall>> = if mirror {
        sides.iter().map(|&side| mirror_wall(c, side)).collect()
    } else {
        Vec::new()
    };
    // μ + μ_t of every particle and, next to a mirror wall where k–ε runs, the wall's
    // μ + μ_w for its two-point traction (the wall function's τ_w; none: μ + μ_t).
    let (mu, mu_wall): (Option<Vec<f64>>, Option<Vec<f64>>) = match &c.turbulence {
        Some(model) => {
            let (mu_t, mu_w) = model.viscosities(c, x, g, &f, physics);
            let mu: Vec<f64> = mu_t.iter().map(|m| physics.viscosity + m).collect();
            let wall = mirror.then(|| {
                mu_w.iter()
                    .zip(&mu)
                    .map(|(w, &m)| w.map_or(m, |w| physics.viscosity + w))
                    .collect()
            });
            (Some(mu), wall)
        }
        None => (
            (physics.viscosity > 0.0).then(|| vec![physics.viscosity; x.len()]),
            None,
        ),
    };
    let reconstruct = physics.velocity_jump != VelocityJump::Raw
        && c.riemann == Riemann::AusmPlusUp
        && physics.velocity_diffusion > 0.0;
    let consistent = reconstruct && physics.velocity_jump == VelocityJump::Consistent;
    let grads: Option<Vec<([[f64; 2]; 2], f64)>> = (mu.is_some() || reconstruct).then(|| {
        (0..x.len())
            .into_par_iter()
            .map(|i| velocity_gradient(i, x, &c.h, g, &f.u))
            .collect()
    });
    let centred: Option<Reconstruction> = grads.as_deref().filter(|_| consistent).map(|plain| {
        consistent_reconstruction(
            c,
            x,
            g,
            (&f.u, plain),
            &walls,
            mu.as_deref(),
            mu_wall.as_deref(),
        )
    });
    let laplacian = physics.viscous == Viscous::Laplacian;
    let s = mu
        .as_ref()
        .zip(grads.as_ref())
        .filter(|_| !laplacian)
        .map(|(mu, grads)| stresses(grads, mu));
    // The particles' velocities: the fluid's, corrected away from crowding (or its part
    // along one axis, or none).
    let along = match c.motion {
        Motion::Along(a) => Some(a),
        _ => None,
    };
    let xdot: Vec<P2> = (0..x.len())
        .into_par_iter()
        .map(|i| match kind[i] {
            Kind::Wall => [0.0; 2],
            Kind::Inlet => f.u[i],
            Kind::Fluid if !moving => [0.0; 2],
            Kind::Fluid if along.is_some() => {
                let mut v = [0.0; 2];
                if let Some(a) = along {
                    v[a] = f.u[i][a];
                }
                v
            }
            Kind::Fluid => {
                let mut v = f.u[i];
                if c.shift > 0.0 {
                    let mut delta = [0.0; 2];
                    for &j in g.neighbours.row(i) {
                        let j = j as usize;
                        let o = g.offset(x, i, j);
                        let (dr, dz) = (-o[0], -o[1]);
                        let d = (dr * dr + dz * dz).sqrt();
                        let q = 1.0 - d / (c.h[i] + c.h[j]);
                        if d > 0.0 && q > 0.0 {
                            let w = c.shift * q * q / d;
                            delta[0] += w * dr;
                            delta[1] += w * dz;
                        }
                    }
                    let b = g.boundary[i];
                    let nb = b[0].hypot(b[1]);
                    if c.surface_shift == SurfaceShift::Tangential
                        && nb > 0.05 * g.volume[i] / c.h[i]
                    {
                        let n = [b[0] / nb, b[1] / nb];
                        let along = delta[0] * n[0] + delta[1] * n[1];
                        delta[0] -= along * n[0];
                        delta[1] -= along * n[1];
                    }
                    v[0] += delta[0];
                    v[1] += delta[1];
                }
                if c.wall_stop {
                    // Within a spacing of a wall particle: no approach along the wall's
                    // normal as the particle sees it, Σ Γ_ij over its wall neighbours
                    // (the fluid's own velocity is unchanged; the fluxes see the
                    // difference, ALE).
                    if let Some((e, _, close)) = sides[i]
                        && close.is_finite()
                    {
                        let toward = v[0] * e[0] + v[1] * e[1];
                        if toward > 0.0 {
                            v[0] -= toward * e[0];
                            v[1] -= toward * e[1];
                        }
                    }
                }
                v
            }
        })
        .collect();
    let state = |i: usize| State {
        rho: f.rho[i],
        u: f.u[i],
        p: f.p[i],
        a: f.a[i],
    };
    // The flux from fluid particle `i` into its wall image across the unit normal `n`
    // (toward the wall particle `j`), the interface at rest. The Riemann problem sees
    // only the fluid's approach to the wall, along the wall's normal: the velocity along
    // the wall is the viscous traction's (below), not a jump for the scheme's velocity
    // diffusion to damp — on a face that is not parallel to the wall, the no-slip image's
    // reversed velocity along the wall read as an approach and dragged the water at
    // ~K_u ρ a |u| (the pipe's start: a wall friction growing with the sound speed).
    let wall_flux = |i: usize, j: usize, n: P2| {
        let mut me = state(i);
        if let Some(w) = &walls[i] {
            let nw = w.normal;
            let mut approach = me.u[0] * nw[0] + me.u[1] * nw[1];
            if let (Some(grads), true) = (&grads, reconstruct) {
                // The approach reconstructed at the wall's surface, x_i + y n_w: zero for
                // a smooth flow that meets the wall (a stagnation point's u_n = −s y),
                // which the raw velocity read as a penetration resisted at ρ a u_n.
                // Limited (minmod with the particle's own): at the cloud's edge the
                // gradient is one-sided and must not make an approach the particle does
                // not have (on the jet at 8 per diameter the limit changed nothing).
                let gr = grads[i].0;
                let at_wall: f64 = (0..2)
                    .map(|k| {
                        let uk = me.u[k] + w.distance * (gr[k][0] * nw[0] + gr[k][1] * nw[1]);
                        uk * nw[k]
                    })
                    .sum();
                approach = if approach * at_wall > 0.0 {
                    approach.signum() * approach.abs().min(at_wall.abs())
                } else {
                    0.0
                };
            }
            me.u = [approach * nw[0], approach * nw[1]];
        }
        let (gr, o) = (physics.gravity, g.offset(x, i, j));
        let hydro = f.rho[i] * (gr[0] * o[0] + gr[1] * o[1]);
        let image = State {
            u: [-me.u[0], -me.u[1]],
            p: me.p + hydro,
            ..me
        };
        if c.riemann == Riemann::AusmPlusUp {
            flux_up_with(
                &me,
                &image,
                n,
                [0.0; 2],
                hydro,
                physics.mach_ref,
                physics.velocity_diffusion,
            )
        } else {
            flux(&me, &image, n, [0.0; 2])
        }
    };
    let rows: Vec<(f64, P2, P2, f64)> = (0..x.len())
        .into_par_iter()
        .map(|i| {
            let me = state(i);
            let (mut dm, mut dq) = (0.0, [0.0; 2]);
            // A wall particle's fluid faces: Σ Γ_ij and Σ |Γ_ij|.
            let (mut wet_dir, mut wet) = ([0.0; 2], 0.0);
            let row = g.neighbours.row(i);
            let span = g.neighbours.offset[i]..g.neighbours.offset[i + 1];
            let (gam, parts) = (&g.gamma[span.clone()], &g.parts[span]);
            for (e, (&j, gij)) in row.iter().zip(gam).enumerate() {
                let j = j as usize;
                let len = gij[0].hypot(gij[1]);
                if len == 0.0 {
                    continue;
                }
                let n = [gij[0] / len, gij[1] / len];
                let (wall_i, wall_j) = (kind[i] == Kind::Wall, kind[j] == Kind::Wall);
                if wall_i && !wall_j {
                    wet += len;
                    wet_dir[0] += gij[0];
                    wet_dir[1] += gij[1];
                }
                let fl = if mirror && wall_i && wall_j {
                    continue;
                } else if mirror && wall_j {
                    wall_flux(i, j, n)
                } else if mirror && wall_i {
                    let back = wall_flux(j, i, [-n[0], -n[1]]);
                    crate::ausm_plus::Flux {
                        mass: -back.mass,
                        momentum: [-back.momentum[0], -back.momentum[1]],
                    }
                } else {
                    let other = state(j);
                    // Fluid particles move with the fluid when the kernel allows; walls
                    // never. The interface's normal speed.
                    let w = match c.interface_velocity {
                        InterfaceVelocity::Mean => [
                            0.5 * (xdot[i][0] + xdot[j][0]),
                            0.5 * (xdot[i][1] + xdot[j][1]),
                        ],
                        InterfaceVelocity::Exact => {
                            let [a, b] = parts[e];
                            let swept = a[0] * xdot[i][0] + a[1] * xdot[i][1]
                                - b[0] * xdot[j][0]
                                - b[1] * xdot[j][1];
                            [n[0] * swept / len, n[1] * swept / len]
                        }
                    };
                    if c.riemann == Riemann::AusmPlusUp {
                        let rho = 0.5 * (f.rho[i] + f.rho[j]);
                        let (gr, d) = (physics.gravity, g.offset(x, i, j));
                        let hydro = rho * (gr[0] * d[0] + gr[1] * d[1]);
                        let jump = grads
                            .as_ref()
                            .filter(|_| reconstruct && !wall_i && !wall_j)
                            .map(|grads| {
                                // u_j − ½ ∇u_j d − (u_i + ½ ∇u_i d), d = x_j − x_i, along n
                                // (unlimited: a minmod with the raw jump doubled the pipe's
                                // error and did not hold the tank any better).
                                match &centred {
                                    Some((delta, cg)) => reconstructed_jump(
                                        f.u[i],
                                        f.u[j],
                                        (cg[i], cg[j]),
                                        [
                                            d[0] + delta[j][0] - delta[i][0],
                                            d[1] + delta[j][1] - delta[i][1],
                                        ],
                                        n,
                                    ),
                                    None => reconstructed_jump(
                                        f.u[i],
                                        f.u[j],
                                        (grads[i].0, grads[j].0),
                                        d,
                                        n,
                                    ),
                                }
                            })
                            .map(|jump| match physics.limit_jump {
                                true => limited_jump(
                                    jump,
                                    (f.u[j][0] - f.u[i][0]) * n[0] + (f.u[j][1] - f.u[i][1]) * n[1],
                                ),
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
                    } else {
                        flux(&me, &other, n, w)
                    }
                };
                dm -= len * fl.mass;
                dq[0] -= len * fl.momentum[0];
                dq[1] -= len * fl.momentum[1];
                if mirror && (wall_i || wall_j) {
                    // The wall's traction on the fluid particle next to it (or, on the wall
                    // particle, its reaction): no slip at the wall's surface, two-point,
                    // τ = −μ u_t / y over the face's share of the wall, Γ_ij · n_w (exact
                    // for a linear profile at any distance; the wall function's μ + μ_t
                    // makes it τ_w).
                    let (fl_i, sign) = if wall_j { (i, 1.0) } else { (j, -1.0) };
                    if let (Some(mu), Some(w)) = (mu_wall.as_ref().or(mu.as_ref()), &walls[fl_i]) {
                        let u = f.u[fl_i];
                        let along = u[0] * w.normal[0] + u[1] * w.normal[1];
                        let ut = [u[0] - along * w.normal[0], u[1] - along * w.normal[1]];
                        let share = sign * (gij[0] * w.normal[0] + gij[1] * w.normal[1]);
                        let k = mu[fl_i] / w.distance * share;
                        dq[0] -= sign * k * ut[0];
                        dq[1] -= sign * k * ut[1];
                    }
                } else if let (true, Some(mu)) = (laplacian, &mu) {
                    // Two-point: the pair's mean viscosity over their distance.
                    let d = g.offset(x, i, j);
                    let k = 0.5 * (mu[i] + mu[j]) * len / d[0].hypot(d[1]);
                    dq[0] += k * (f.u[j][0] - f.u[i][0]);
                    dq[1] += k * (f.u[j][1] - f.u[i][1]);
                } else if let Some(s) = &s {
                    let (a, b) = (s[i], s[j]);
                    let srr = 0.5 * (a[0] + b[0]);
                    let srz = 0.5 * (a[1] + b[1]);
                    let szz = 0.5 * (a[2] + b[2]);
                    dq[0] += srr * gij[0] + srz * gij[1];
                    dq[1] += srz * gij[0] + szz * gij[1];
                }
            }
            let hoop_stress = s.as_ref().map_or(0.0, |s| s[i][3]);
            dq[0] += (f.p[i] - hoop_stress) * g.area[i];
            if let (true, Some(mu), Frame::Axisymmetric) = (laplacian, &mu, g.frame) {
                let r = x[i][0].max(0.5 * c.h[i]);
                dq[0] -= mu[i] * f.u[i][0] / (r * r) * g.volume[i];
            }
            dq[0] += mass[i] * physics.gravity[0];
            dq[1] += mass[i] * physics.gravity[1];
            (dm, dq, wet_dir, wet)
        })
        .collect();
    let mut d = Derivative {
        wall_force: [0.0; 2],
        wall_pressure: vec![0.0; x.len()],
        wall_load: vec![[0.0; 2]; x.len()],
        dx: vec![[0.0; 2]; x.len()],
        dm: Vec::with_capacity(x.len()),
        dq: vec![[0.0; 2]; x.len()],
    };
    for (i, (dm, dq, wet_dir, wet)) in rows.into_iter().enumerate() {
        match kind[i] {
            Kind::Fluid => {
                d.dm.push(dm);
                d.dx[i] = xdot[i];
                d.dq[i] = dq;
            }
            Kind::Wall => {
                d.dm.push(dm);
                // What the fluid gives it, less its own weight and hoop term.
                let force = [
                    dq[0] - mass[i] * physics.gravity[0] - f.p[i] * g.area[i],
                    dq[1] - mass[i] * physics.gravity[1],
                ];
                d.wall_force[0] += force[0];
                d.wall_force[1] += force[1];
                d.wall_load[i] = force;
                let nd = wet_dir[0].hypot(wet_dir[1]);
                if wet > 0.0 && nd > 0.0 {
                    d.wall_pressure[i] =
                        -(force[0] * wet_dir[0] + force[1] * wet_dir[1]) / (nd * wet);
                }
            }
            Kind::Inlet => {
                d.dm.push(0.0);
                d.dx[i] = xdot[i];
            }
        }
    }
    Ok(d)
}

#[cfg(test)]
mod tests;
