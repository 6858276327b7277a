//! The FVPM solid: a total-Lagrangian finite volume particle discretisation of
//! ρ0 ∂u/∂t = ∇_X·P (P the first Piola–Kirchhoff stress) over a block of copper, hit by a
//! rigid sphere through a Hertz penalty contact.
//!
//! Why total-Lagrangian: the interaction vectors Γ⁰_ij, boundary vectors and volumes of
//! the top-hat kernels ([`fvpm::geometry`], exact) are computed once on the reference
//! positions, and every step only needs sums over them; the deformation lives in the
//! deformation gradient F. They are those of the sample's kernel cloud ([`Sample`]):
//! a removal leaves its kernel as a void and only filters them.
//!
//! Per particle and Runge–Kutta stage (Heun, [`fvpm::rk2`]):
//! * G = ∇_X u, by default the plain FVPM gradient Σ_j ½(u_j − u_i) ⊗ Γ⁰_ij / V_i
//!   ([`Gradient`] for the renormalised ones, exact for linear fields);
//!   Ḟ = G, L = G F⁻¹, D = sym L, W = skew L;
//! * deviator rate ṡ = 2G_s D′ + W s − s W (Hooke with the Jaumann rate), pressure
//!   from Mie-Grüneisen at ρ = ρ0/det F, σ = s − p I, P = det F σ F⁻ᵀ;
//! * m_i u̇_i = Σ_j [½(P_i + P_j) Γ⁰_ij + ½ α ρ0 c |Γ⁰_ij| (u_j − u_i − ū_ij)] plus
//!   f_contact − m_i ζ_i u_i. The stress force is the exact adjoint of the gradient
//!   (the work of the stresses is the stress power Σ V_i P_i : Ḟ_i, so the energy budget
//!   closes; with the renormalised gradient its adjoint V_i P_i g_ij − V_j P_j g_ji,
//!   g_ij = M_i⁻¹ Γ⁰_ij, is used). The local Lax–Friedrichs dissipation, scaled by
//!   `dissipation` α, acts on the velocity jump left after the linear reconstruction
//!   ū_ij, limited to the raw difference (second order; on closing pairs only on
//!   request). The free surface is traction-free; a damping layer ζ along the sides and
//!   base absorbs the waves;
//! * after the step: von Mises radial return with the Johnson-Cook flow stress, plastic
//!   heating, Johnson-Cook damage; particles reaching δ ≥ 1 are removed, with the
//!   fragments they cut loose (their mass is the eroded mass).
//!
//! The sphere is rigid: each solid particle within its reach feels
//! F = (4/3) E* √R*_i δ_i^{3/2} along the line of centres (δ_i the overlap of the
//! sphere with the particle's contact radius Δx/2, R*_i the pair's effective radius),
//! with static–kinetic Coulomb friction on the slip (the force that stops the slip within
//! the step while it is below μ F_n, else μ F_n against it); the sphere feels the sum.
//! The friction work leaves the mechanical energy; its share η (eq. 15) heats the
//! sliding particles (eq. 14) when the model heats. With [`ContactLaw::rotation`] the
//! slip is taken at the sphere's surface and the friction's torque spins it.

use fvpm::gradient::{M3, invert, moments};
use fvpm::vec3::{V3, add, cross, dot, norm, scale, sub};
use fvpm::{Method, Neighbours, geometry};
use protocol::{MaterialCard, SedimentCard};
use rayon::prelude::*;

use super::johnson_cook::{Damage, JohnsonCook};
use super::mie_gruneisen::MieGruneisen;
use super::plasticity::{jaumann_rate, radial_return, von_mises};

/// What can stop the solid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolidError {
    /// The reference geometry could not be built.
    #[error("sample geometry: {0}")]
    Geometry(#[from] fvpm::GeometryError),
    /// A particle's neighbourhood supports no gradient.
    #[error("sample geometry: {0}")]
    Gradient(#[from] fvpm::gradient::Singular),
    /// The step size collapsed or a state went non-finite.
    #[error("time step: {0}")]
    Step(#[from] fvpm::rk2::StepError),
    /// A particle was compressed beyond the equation of state's limit or inverted.
    #[error(
        "particle {i}: det F = {det:.4} (its volume over the reference), below the equation of state's limit {limit:.4} or inverted — the sample is crushed (a smaller --cfl, or a lower speed)"
    )]
    Crushed {
        /// The particle.
        i: usize,
        /// det F.
        det: f64,
        /// The smallest allowed det F (volume ratio).
        limit: f64,
    },
    /// Bad parameters.
    #[error("{0}")]
    Parameters(String),
    /// The computation was asked to stop.
    #[error("cancelled")]
    Cancelled,
    /// The sphere was still on the surface when the impact's time ran out.
    #[error("the sphere had not left the surface after {time:.3e} s ({limit})")]
    NoRebound {
        /// Simulated time, s.
        time: f64,
        /// The limit it ran into.
        limit: &'static str,
    },
}

/// The solid's models, each switchable.
#[derive(Debug, Clone, PartialEq)]
pub struct SolidModel {
    /// Pressure.
    pub eos: MieGruneisen,
    /// Shear modulus, Pa.
    pub shear_modulus: f64,
    /// Flow stress; none = elastic (no yield).
    pub strength: Option<JohnsonCook>,
    /// Damage and removal; none = no damage.
    pub damage: Option<Damage>,
    /// Adiabatic heating by plastic work (Taylor–Quinney fraction, dimensionless);
    /// none = isothermal.
    pub heating: Option<f64>,
}

impl SolidModel {
    /// The full model of a target card.
    pub fn of(card: &MaterialCard) -> Self {
        Self {
            eos: MieGruneisen::of(card),
            shear_modulus: card.shear_modulus,
            strength: Some(JohnsonCook::of(card)),
            damage: Some(Damage::of(card)),
            heating: Some(card.thermal.taylor_quinney),
        }
    }

    /// Elastic only: no yield, no damage, no heating.
    pub fn elastic(card: &MaterialCard) -> Self {
        Self {
            strength: None,
            damage: None,
            heating: None,
            ..Self::of(card)
        }
    }
}

/// How a particle's velocity gradient G_i = Σ_j (u_j − u_i) ⊗ g_ij is formed; the stress
/// force is its exact adjoint, Σ_j (V_i P_i g_ij − V_j P_j g_ji), so the stress power
/// and the work of the forces balance (the energy budget closes) in every mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gradient {
    /// Plain FVPM, g_ij = Γ_ij/(2V_i): its adjoint is the central flux ½(P_i + P_j)Γ_ij.
    /// Exact for linear fields only where M_i = 2V_i I (a full neighbourhood): it reads
    /// the through-thickness derivatives of the top layer at about half of the truth.
    Plain,
    /// Renormalised everywhere, g_ij = M_i⁻¹ Γ_ij (M_i = Σ_j Γ_ij ⊗ (x_j − x_i)): exact for
    /// linear fields at every particle.
    Renormalised,
    /// Renormalised where the moment matrix departs from a full neighbourhood's
    /// (|M_i/(2V_i) − I| above [`SURFACE_DEPARTURE`] in some entry: the free surface, the
    /// walls of a crater, the coarse–fine interface), plain elsewhere.
    Surface,
    /// The plain gradient and central flux on consistent interaction vectors
    /// ([`fvpm::consistent`]): the least antisymmetric change of the Γ_ij that makes the
    /// gradient exact for linear fields at every particle whose neighbourhood spans a
    /// volume, while a uniform stress still pushes no interior particle. A study mode:
    /// the change grows with the sample (26× the largest |Γ_ij| at 12 per diameter), it
    /// steps at [`CONSISTENT_CFL`], and an elastic 150 m/s impact is crushed at that step
    /// (8 per diameter); at a sixth of the default Courant number its peak force is 0.81
    /// (8) and 0.90 (12) of Hertz's, and at 16 it is crushed.
    Consistent,
}

impl Gradient {
    /// The mode's name, as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Plain => "plain",
            Self::Renormalised => "renormalised",
            Self::Surface => "surface",
            Self::Consistent => "consistent",
        }
    }
}

/// What removing a failed particle leaves behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Separation {
    /// A void: the removed kernel stays in the partition of unity, its pairs and the
    /// pairs whose line of centres crosses it are dropped (a traction-free crack), and
    /// the fragments no longer connected to the base are eroded with it.
    Cut,
    /// The geometry recomputed on the survivors as if the void were material (the
    /// neighbours' kernels fill it and bridge a crack): the study of what cutting changes.
    Heal,
}

impl Separation {
    /// The mode's name, as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cut => "cut",
            Self::Heal => "heal",
        }
    }
}

/// Largest departure of M_i/(2V_i) from the identity, in any entry, at which the
/// [`Gradient::Surface`] mode keeps the plain gradient (on the lattice at h/Δx = 1.1 the
/// top layer departs by 0.65, the second by 0.03, a full interior neighbourhood by less
/// than 10⁻³).
pub const SURFACE_DEPARTURE: f64 = 0.02;

/// The share of the Courant number a renormalised gradient steps at: M_i⁻¹ stiffens the
/// particles whose neighbourhood is not full (up to 2× per missing half-space), and a
/// free block shaken at random blows up at CFL 0.4 with it and holds at 0.25 (test).
pub const RENORMALISED_CFL: f64 = 0.5;

/// The share of the Courant number the consistent vectors step at: they grow up to 3×
/// at a block's edges and corners, and a free block shaken at random blows up at CFL
/// 0.4 × 0.5 with them and holds, decaying, at 0.4 × 1/3 (test).
pub const CONSISTENT_CFL: f64 = 1.0 / 3.0;

/// A moment matrix whose determinant is below this fraction of its largest entry cubed
/// is too degenerate to renormalise (a particle hanging on a few neighbours after
/// removals): that particle keeps the plain gradient.
pub const DEGENERATE: f64 = 0.02;

/// Numerical knobs. The defaults come from the elastic impact study in the README: h/Δx
/// 1.1 (33 neighbours; 1.3 and 1.5 take 2.1× and 3.2× the wall time of an impact at 12
/// particles per diameter and rebound lower, e = 0.70 and 0.68 against 0.72), the plain gradient with the central flux (with the
/// renormalised gradient and its adjoint force the peak force of an elastic impact is
/// 17 % low at 8–12 particles per diameter, against 1–3 %), α = 0.2 on every pair (a
/// free block shaken at random blows up with α = 0 and holds from α = 0.05), CFL 0.4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Kernel radius over particle spacing, dimensionless.
    pub kernel_ratio: f64,
    /// Courant number of the step, dimensionless.
    pub cfl: f64,
    /// Lax–Friedrichs dissipation coefficient α, dimensionless (0 = central fluxes).
    pub dissipation: f64,
    /// The velocity gradient and its adjoint stress force ([`Gradient`]).
    pub gradient: Gradient,
    /// What a removal leaves behind ([`Separation`]).
    pub separation: Separation,
    /// Return the second Heun stage's elastic predictor to the yield surface before its
    /// rates are taken (off, the default: the stage-2 stress may overshoot the surface
    /// by ~3G ε̇ Δt; the step's final return is made either way). Measured at 100 m/s, 8
    /// particles per diameter: e 0.151 → 0.153, crater +3 %, but the energy budget no
    /// longer closes (1.003 → 1.063: the plastic work is counted at the final return
    /// only), so it stays a study switch.
    pub stage_return: bool,
    /// A layer of ghost kernels one spacing above the free surface, so that the surface
    /// particles' volumes (and masses) are the interior's, the surface at z = 0; off, the
    /// top layer's union-of-kernels volume is 1.52 Δx³ at h/Δx = 1.1 (the surface
    /// effectively a quarter spacing higher; its density is still ρ0). On: Hertz's peak
    /// force 11 % low at 16 particles per diameter against 8 % off (README).
    pub surface_ghosts: bool,
    /// Apply the dissipation only to pairs closing in (as an artificial viscosity).
    pub compressive_only: bool,
    /// Thickness of the damping layer along the sides and base, particle spacings.
    pub damping_layer: f64,
    /// Sample half-width and depth inside the damping layer, sphere radii (a campaign
    /// widens it by its impact zone).
    pub sample_size: f64,
    /// Coarsening of the sample away from the impact: 1 = uniform; n > 1 = particles n
    /// times coarser outside a fine box `fine_size` sphere radii beyond the impact zone
    /// on each side and as deep.
    pub coarsening: usize,
    /// Half-width (beyond the impact zone) and depth of the fine box of a coarsened
    /// sample, sphere radii.
    pub fine_size: f64,
    /// Smallest step allowed before the run stops, s.
    pub min_step: f64,
}

impl Default for Numerics {
    fn default() -> Self {
        Self {
            kernel_ratio: 1.1,
            cfl: 0.4,
            dissipation: 0.2,
            gradient: Gradient::Plain,
            separation: Separation::Cut,
            stage_return: false,
            surface_ghosts: false,
            compressive_only: false,
            damping_layer: 3.0,
            sample_size: 2.0,
            coarsening: 1,
            fine_size: 1.0,
            min_step: 1e-15,
        }
    }
}

/// A rigid spherical sediment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre, m.
    pub centre: V3,
    /// Velocity, m/s.
    pub velocity: V3,
    /// Radius, m.
    pub radius: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Angular velocity, rad/s (stays zero unless the contact law lets the sphere spin).
    pub omega: V3,
}

impl Sphere {
    /// Moment of inertia of the homogeneous sphere, kg m².
    pub fn inertia(&self) -> f64 {
        0.4 * self.mass * self.radius * self.radius
    }

    /// Kinetic energy, translation and rotation, J.
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * dot(self.velocity, self.velocity)
            + 0.5 * self.inertia() * dot(self.omega, self.omega)
    }
}

/// The contact law between the sphere and the solid particles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Effective modulus of the pair, Pa (rigid sphere: E/(1 − ν²) of the target).
    pub e_star: f64,
    /// Coulomb friction coefficient, dimensionless.
    pub friction: f64,
    /// Penalty stiffness over the Hertz stiffness of a particle pair, dimensionless: the
    /// penalty's own overlap, in series with the solid's deformation, shrinks as its
    /// −2/3 power, the stable step as its −1/2 power.
    pub stiffness: f64,
    /// Contact radius of a solid particle over the particle spacing, dimensionless (0.5:
    /// the particles' spheres touch; larger spreads the contact over more particles).
    pub particle_radius: f64,
    /// Share η of the friction heat that goes into the solid (eq. 15), dimensionless; it
    /// heats the particles that slide under the sphere when the model heats
    /// ([`SolidModel::heating`]), the rest leaves with the sediment.
    pub heat_share: f64,
    /// The sphere may spin: the friction's torque turns it (moment of inertia 2/5 m R²)
    /// and the slip is taken at its surface. Off (the paper's rigid sediment, eq. 2
    /// reduced to Newton's second law): it only translates.
    pub rotation: bool,
}

impl ContactLaw {
    /// A rigid sediment on the target card's solid, with a penalty 10× the pair's Hertz
    /// stiffness (at 12 particles per diameter, 150 m/s: 1× lengthens the contact by
    /// 20 % and rebounds at e = 0.81, 3× by 7 % at 0.76, 10× by 0.8 % at 0.72), and the
    /// friction heat split between the two cards' thermal data by eq. (15).
    pub fn rigid(target: &MaterialCard, sediment: &SedimentCard) -> Self {
        let nu = target.poisson_ratio;
        Self {
            e_star: target.youngs_modulus / (1.0 - nu * nu),
            friction: sediment.friction_coefficient,
            stiffness: 10.0,
            particle_radius: 0.5,
            heat_share: super::heating::friction_share(
                (
                    target.thermal.conductivity,
                    target.thermal.specific_heat,
                    target.density,
                ),
                (
                    sediment.conductivity,
                    sediment.specific_heat,
                    sediment.density,
                ),
            ),
            rotation: false,
        }
    }
}

/// A block of solid particles and its state. It serialises (for checkpoints) without
/// its reference geometry, which [`Sample::restore`] recomputes.
///
/// The reference geometry is that of a fixed *cloud* of kernels: every particle the
/// sample was built with, plus a layer of ghost kernels one spacing above the free
/// surface. Ghosts and removed particles stay in the cloud's partition of unity but carry
/// no material: the interaction vectors between survivors are those of the cloud, and a
/// survivor's vectors towards a ghost or a removed particle are dropped, so that every
/// surface — the original one and the one a removal exposes — is traction-free, with
/// the same particle volumes (one density) on both, and a removal never lets the
/// neighbours' kernels fill the void (no healing across a crack). The cloud's geometry
/// is computed once; a removal only filters it.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Sample {
    /// Particle spacing, m.
    pub dx: f64,
    /// Reference positions of the cloud's kernels (particles, removed particles and
    /// ghosts), m.
    cloud_x0: Vec<V3>,
    /// Kernel radii of the cloud, m.
    cloud_h: Vec<f64>,
    /// Which of the cloud's kernels are surface ghosts (the others are particles, living
    /// or removed).
    cloud_ghost: Vec<bool>,
    /// For each particle, its kernel in the cloud.
    origin: Vec<u32>,
    /// The velocity gradient the sample's vectors were derived for.
    pub gradient: Gradient,
    /// Reference positions, m.
    pub x0: Vec<V3>,
    /// Current positions, m.
    pub x: Vec<V3>,
    /// Velocities, m/s.
    pub u: Vec<V3>,
    /// Masses, kg.
    pub mass: Vec<f64>,
    /// Kernel radii, m.
    pub h: Vec<f64>,
    /// Deformation gradients.
    pub f: Vec<M3>,
    /// Cauchy stress deviators, Pa.
    pub s: Vec<M3>,
    /// Equivalent plastic strain, dimensionless.
    pub eps_p: Vec<f64>,
    /// Damage δ, dimensionless.
    pub damage: Vec<f64>,
    /// Temperature, K.
    pub temperature: Vec<f64>,
    /// Damping rate of the absorbing layer, 1/s.
    pub zeta: Vec<f64>,
    /// Held fixed (the base).
    pub fixed: Vec<bool>,
    /// Mass removed so far (failed particles and the fragments cut loose), kg.
    pub eroded_mass: f64,
    /// The part of `eroded_mass` that was cut loose: fragments no longer connected to the
    /// base through intact material, kg.
    pub detached_mass: f64,
    /// Plastic work dissipated so far (the deviatoric elastic energy the radial returns
    /// removed), J.
    pub plastic_work: f64,
    /// The cloud's geometry (neighbours, Γ, volumes).
    #[serde(skip)]
    cloud: Option<(Neighbours, Vec<V3>, Vec<f64>)>,
    #[serde(skip)]
    nb: Neighbours,
    #[serde(skip)]
    gamma: Vec<V3>,
    /// Per neighbour slot (i, j): (V_i g_ij, V_j g_ji), the gradient vectors g (the plain
    /// Γ_ij/(2V_i) or the renormalised M_i⁻¹ Γ_ij) weighted by the volumes, m² (empty
    /// with the plain gradient everywhere: the rates read ±½Γ_ij).
    #[serde(skip)]
    pair: Vec<[V3; 2]>,
    /// 1 / reference volume, 1/m³.
    #[serde(skip)]
    inv_vol0: Vec<f64>,
    /// Reference volumes, m³.
    #[serde(skip)]
    vol0: Vec<f64>,
    /// Particles whose gradient is renormalised.
    #[serde(skip)]
    pub renormalised_particles: usize,
    /// Particles that would be renormalised but whose neighbourhood is too degenerate to
    /// invert (they keep the plain gradient).
    #[serde(skip)]
    pub degenerate_particles: usize,
    #[serde(skip)]
    scratch: Scratch,
}

fn det(m: &M3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

fn matmul(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn transpose(a: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The sample of an impact (or campaign) of a sphere of radius `r` (m) at `resolution`
/// particles per diameter over an impact zone of `zone` radii: [`Numerics::sample_size`]
/// radii beyond the zone on each side and as deep, plus the damping layer, graded by
/// [`Numerics::coarsening`]. Returns it with its footprint: how far from the axis (m)
/// the surface is fine and undamped (a sphere that slides past it has left the sample).
pub fn impact_sample(
    model: &SolidModel,
    numerics: &Numerics,
    r: f64,
    resolution: f64,
    zone: f64,
) -> Result<(Sample, f64), SolidError> {
    let size = numerics.sample_size;
    if !(size.is_finite() && (0.5..=20.0).contains(&size)) {
        return Err(SolidError::Parameters(format!(
            "sample size {size}: 0.5 to 20 sphere radii"
        )));
    }
    let layer = numerics.damping_layer;
    if !(layer.is_finite() && (0.0..=20.0).contains(&layer) && layer.fract() == 0.0) {
        return Err(SolidError::Parameters(format!(
            "damping layer {layer}: a whole number of spacings, 0 to 20"
        )));
    }
    let c = numerics.coarsening;
    if !(1..=4).contains(&c) {
        return Err(SolidError::Parameters(format!("coarsening {c}: 1 to 4")));
    }
    let fine = numerics.fine_size;
    if !(fine.is_finite() && (0.25..=size).contains(&fine)) {
        return Err(SolidError::Parameters(format!(
            "fine size {fine}: 0.25 to the sample size ({size}) sphere radii"
        )));
    }
    let (dx, outer, inner, footprint) = sample_cells(numerics, r, resolution, zone);
    let smp = Sample::graded(model, numerics, dx, c, outer, inner)?;
    Ok((smp, footprint))
}

/// The cells of [`impact_sample`]: (fine spacing m, outer cells, fine box cells,
/// footprint m), for knobs [`impact_sample`] has checked.
fn sample_cells(
    numerics: &Numerics,
    r: f64,
    resolution: f64,
    zone: f64,
) -> (f64, [usize; 3], [usize; 3], f64) {
    let (size, fine, c) = (
        numerics.sample_size,
        numerics.fine_size,
        numerics.coarsening,
    );
    let dx = 2.0 * r / resolution;
    let big = c as f64 * dx;
    let layer = numerics.damping_layer as usize;
    let cells = |len: f64| (len / big).ceil() as usize;
    let outer = [
        2 * (cells((size + zone) * r) + layer),
        2 * (cells((size + zone) * r) + layer),
        cells(size * r) + layer,
    ];
    if c == 1 {
        (dx, outer, [0; 3], (outer[0] / 2 - layer) as f64 * big)
    } else {
        let half = cells((fine + zone) * r);
        (
            dx,
            outer,
            [2 * half, 2 * half, cells(fine * r)],
            half as f64 * big,
        )
    }
}

/// Particles of the sample [`impact_sample`] would build, counted without building it
/// (coarse cells, less the fine box, plus the fine box's cells split into c³).
pub fn sample_particles(numerics: &Numerics, resolution: f64, zone: f64) -> u64 {
    // The counts scale with r / dx only: any radius gives them.
    let (_, o, f, _) = sample_cells(numerics, 1.0, resolution, zone);
    let c = numerics.coarsening.max(1) as u64;
    let (outer, fine) = (
        o.iter().map(|&v| v as u64).product::<u64>(),
        f.iter().map(|&v| v as u64).product::<u64>(),
    );
    outer - fine + fine * c * c * c
}

/// Resident memory of a campaign per particle, bytes: fitted to the peak resident set of
/// `micro-node run` at 6, 10 and 14 particles per diameter (2040, 5972, 13328 particles:
/// 14.9, 32.1, 62.9 MB; 4.2–4.4 kB a particle over a 6 MB base), rounded up.
pub const BYTES_PER_PARTICLE: u64 = 4608;

/// The process's resident memory besides the particles, bytes (rounded up).
pub const BASE_BYTES: u64 = 16 << 20;

/// Estimated resident memory of a campaign of `particles`, bytes.
pub fn campaign_bytes(particles: u64) -> u64 {
    BASE_BYTES + particles * BYTES_PER_PARTICLE
}

impl Sample {
    /// A block `nx` × `ny` × `nz` particles of spacing `dx` (m), centred on x = y = 0 with
    /// its free surface at z = 0 (the particles' centres at z = −dx/2, −3dx/2, …), the
    /// bottom layer fixed and a damping layer along the sides and base.
    pub fn block(
        model: &SolidModel,
        numerics: &Numerics,
        dx: f64,
        [nx, ny, nz]: [usize; 3],
    ) -> Result<Self, SolidError> {
        Self::graded(model, numerics, dx, 1, [nx, ny, nz], [0, 0, 0])
    }

    /// A graded block: `nx` × `ny` × `nz` coarse cells of side `refine` × `dx` (m), each a
    /// coarse particle, except those of a box `fx` × `fy` × `fz` cells centred on x = y = 0
    /// under the free surface (z = 0), each split into `refine`³ particles of spacing
    /// `dx` — fine where the sphere hits and the material yields, coarse where only the
    /// waves pass. The kernel radius is `kernel_ratio` × the particle's own spacing; the
    /// exact geometry handles the unequal neighbours at the interface. The damping layer
    /// is `damping_layer` coarse spacings thick; the bottom layer is fixed. `dx` (the
    /// fine spacing) sets the contact radius and the crater depth's surface layer. A
    /// layer of ghost kernels one spacing above the surface makes the surface particles'
    /// volumes those of the interior (the surface at z = 0, one density throughout).
    pub fn graded(
        model: &SolidModel,
        numerics: &Numerics,
        dx: f64,
        refine: usize,
        [nx, ny, nz]: [usize; 3],
        [fx, fy, fz]: [usize; 3],
    ) -> Result<Self, SolidError> {
        if !(dx > 0.0 && dx.is_finite()) || nx < 2 || ny < 2 || nz < 2 || refine == 0 {
            return Err(SolidError::Parameters(format!(
                "sample: spacing {dx} m and at least 2 particles per side (got {nx}×{ny}×{nz})"
            )));
        }
        if fx > nx || fy > ny || fz > nz || (nx - fx) % 2 != 0 || (ny - fy) % 2 != 0 {
            return Err(SolidError::Parameters(format!(
                "sample: fine box {fx}×{fy}×{fz} must fit centred in {nx}×{ny}×{nz} cells"
            )));
        }
        let big = refine as f64 * dx;
        let mut x0 = Vec::with_capacity(nx * ny * nz);
        let mut spacing = Vec::with_capacity(nx * ny * nz);
        let mut ghosts = Vec::new();
        let (ix, iy) = ((nx - fx) / 2, (ny - fy) / 2);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let corner = [
                        (i as f64 - 0.5 * nx as f64) * big,
                        (j as f64 - 0.5 * ny as f64) * big,
                        -(k as f64) * big,
                    ];
                    let fine = (ix..ix + fx).contains(&i) && (iy..iy + fy).contains(&j) && k < fz;
                    let (m, d) = if fine { (refine, dx) } else { (1, big) };
                    for c in 0..m {
                        for b in 0..m {
                            for a in 0..m {
                                let p = [
                                    corner[0] + (a as f64 + 0.5) * d,
                                    corner[1] + (b as f64 + 0.5) * d,
                                    corner[2] - (c as f64 + 0.5) * d,
                                ];
                                if numerics.surface_ghosts && k == 0 && c == 0 {
                                    ghosts.push(([p[0], p[1], p[2] + d], d));
                                }
                                x0.push(p);
                                spacing.push(d);
                            }
                        }
                    }
                }
            }
        }
        let (nx, ny, nz) = (
            nx as f64 * big / dx,
            ny as f64 * big / dx,
            nz as f64 * big / dx,
        );
        let n = x0.len();
        let h: Vec<f64> = spacing.iter().map(|d| numerics.kernel_ratio * d).collect();
        let (half_x, half_y, depth) = (0.5 * nx * dx, 0.5 * ny * dx, nz * dx);
        let layer = numerics.damping_layer * big;
        let c = model.eos.a;
        let zeta = x0
            .iter()
            .map(|p| {
                let into = [
                    p[0].abs() - (half_x - layer),
                    p[1].abs() - (half_y - layer),
                    -p[2] - (depth - layer),
                ]
                .into_iter()
                .fold(0.0f64, f64::max);
                if layer > 0.0 && into > 0.0 {
                    (c / layer) * (into / layer).powi(2)
                } else {
                    0.0
                }
            })
            .collect();
        let fixed = x0
            .iter()
            .zip(&spacing)
            .map(|(p, d)| -p[2] > depth - d)
            .collect();
        let mut cloud_x0 = x0.clone();
        cloud_x0.extend(ghosts.iter().map(|g| g.0));
        let mut cloud_h = h.clone();
        cloud_h.extend(ghosts.iter().map(|g| numerics.kernel_ratio * g.1));
        let mut cloud_ghost = vec![false; n];
        cloud_ghost.resize(n + ghosts.len(), true);
        let mut s = Self {
            dx,
            cloud_x0,
            cloud_h,
            cloud_ghost,
            origin: (0..n as u32).collect(),
            gradient: numerics.gradient,
            x: x0.clone(),
            u: vec![[0.0; 3]; n],
            mass: vec![0.0; n],
            h,
            f: vec![IDENTITY; n],
            s: vec![[[0.0; 3]; 3]; n],
            eps_p: vec![0.0; n],
            damage: vec![0.0; n],
            temperature: vec![model.eos.t0; n],
            zeta,
            fixed,
            eroded_mass: 0.0,
            detached_mass: 0.0,
            plastic_work: 0.0,
            cloud: None,
            nb: Neighbours::default(),
            gamma: Vec::new(),
            pair: Vec::new(),
            inv_vol0: Vec::new(),
            vol0: Vec::new(),
            renormalised_particles: 0,
            degenerate_particles: 0,
            scratch: Scratch::default(),
            x0,
        };
        s.rebuild()?;
        s.mass = s.vol0.iter().map(|v| model.eos.rho0 * v).collect();
        Ok(s)
    }

    /// A deserialised sample made whole: its reference geometry recomputed
    /// (deterministically: the same as before it was saved, bit for bit). One whose
    /// arrays disagree in length is refused.
    pub fn restore(mut self) -> Result<Self, SolidError> {
        let n = self.x0.len();
        let lens = [
            self.x.len(),
            self.u.len(),
            self.mass.len(),
            self.h.len(),
            self.f.len(),
            self.s.len(),
            self.eps_p.len(),
            self.damage.len(),
            self.temperature.len(),
            self.zeta.len(),
            self.fixed.len(),
            self.origin.len(),
        ];
        let cloud = self.cloud_x0.len();
        if n < 2
            || lens.iter().any(|&l| l != n)
            || !(self.dx > 0.0 && self.dx.is_finite())
            || self.cloud_h.len() != cloud
            || self.cloud_ghost.len() != cloud
            || self.origin.iter().any(|&o| o as usize >= cloud)
            || self.origin.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(SolidError::Parameters(format!(
                "checkpoint: inconsistent sample ({n} reference positions, arrays of {lens:?}, a cloud of {cloud} kernels, spacing {} m)",
                self.dx
            )));
        }
        self.rebuild()?;
        Ok(self)
    }

    /// The deepest sinking of the surface particles (those whose reference lies within
    /// one spacing of the free surface) below their reference, m.
    pub fn crater_depth(&self) -> f64 {
        self.x0
            .iter()
            .zip(&self.x)
            .filter(|(x0, _)| x0[2] > -self.dx)
            .map(|(x0, x)| x0[2] - x[2])
            .fold(0.0f64, f64::max)
    }

    /// Computes the cloud's geometry, then the particles' own.
    fn rebuild(&mut self) -> Result<(), SolidError> {
        let nb = Neighbours::find(&self.cloud_x0, &self.cloud_h);
        let g = geometry(&self.cloud_x0, &self.cloud_h, &nb, Method::Exact)?;
        self.cloud = Some((nb, g.gamma, g.volume));
        self.derive();
        Ok(())
    }

    /// The particles' neighbours, interaction vectors, volumes and gradient vectors,
    /// from the cloud's: the rows of the living particles, without their pairs towards
    /// ghosts and removed kernels, nor the pairs whose line of centres crosses one
    /// (a crack is a surface, not a bridge of second neighbours).
    fn derive(&mut self) {
        let Some((cnb, cgamma, cvol)) = &self.cloud else {
            unreachable!("the cloud's geometry is computed before it is derived from");
        };
        let n = self.origin.len();
        let mut alive = vec![u32::MAX; self.cloud_x0.len()];
        for (i, &o) in self.origin.iter().enumerate() {
            alive[o as usize] = i as u32;
        }
        let cx = &self.cloud_x0;
        let ch = &self.cloud_h;
        // A dead kernel d hides the pair (a, b) when it lies between them, within a
        // spacing's half (h_d / 2.2 at the default kernel ratio) of their segment.
        let hides = |a: usize, b: usize, d: usize| {
            let (pa, pb, pd) = (cx[a], cx[b], cx[d]);
            let ab = sub(pb, pa);
            let t = dot(sub(pd, pa), ab) / dot(ab, ab);
            if !(0.0..=1.0).contains(&t) {
                return false;
            }
            let off = sub(sub(pd, pa), scale(ab, t));
            dot(off, off) < (0.45 * ch[d]).powi(2)
        };
        let rows: Vec<(Vec<u32>, Vec<V3>)> = self
            .origin
            .par_iter()
            .map(|&o| {
                let o = o as usize;
                let row = cnb.row(o);
                let dead: Vec<usize> = row
                    .iter()
                    .map(|&j| j as usize)
                    .filter(|&j| alive[j] == u32::MAX)
                    .collect();
                let mut index = Vec::with_capacity(row.len());
                let mut gamma = Vec::with_capacity(row.len());
                for (k, &j) in row.iter().enumerate() {
                    let j = j as usize;
                    if alive[j] == u32::MAX {
                        continue;
                    }
                    // The dead kernels of both rows (the decision is the pair's, the
                    // same from either end).
                    let blocked = dead.iter().any(|&d| hides(o, j, d))
                        || cnb
                            .row(j)
                            .iter()
                            .map(|&d| d as usize)
                            .filter(|&d| alive[d] == u32::MAX)
                            .any(|d| hides(o, j, d));
                    if !blocked {
                        index.push(alive[j]);
                        gamma.push(cgamma[cnb.offset[o] + k]);
                    }
                }
                (index, gamma)
            })
            .collect();
        let mut offset = Vec::with_capacity(n + 1);
        offset.push(0);
        let mut index = Vec::new();
        let mut gamma = Vec::new();
        for (r, g) in rows {
            index.extend(r);
            gamma.extend(g);
            offset.push(index.len());
        }
        self.vol0 = self.origin.iter().map(|&o| cvol[o as usize]).collect();
        self.inv_vol0 = self.vol0.iter().map(|v| 1.0 / v).collect();
        self.nb = Neighbours { offset, index };
        self.gamma = gamma;
        // Each particle's gradient vectors, weighted by its volume: plain ½Γ_ij, or
        // V_i M_i⁻¹ Γ_ij where the mode asks for it and the moment matrix inverts.
        let mode = self.gradient;
        if mode == Gradient::Plain {
            // The rates read ½Γ_ij from Γ itself.
            (self.renormalised_particles, self.degenerate_particles) = (0, 0);
            self.pair = Vec::new();
            return;
        }
        let m = moments(&self.x0, &self.nb, &self.gamma);
        if mode == Gradient::Consistent {
            // Exact where the moment matrix inverts; a particle hanging on a few
            // neighbours only keeps its sum. Solved from zero every time (a warm start
            // from the last solution would give other bits after a checkpoint's resume).
            let exact: Vec<bool> = m
                .par_iter()
                .map(|m| invert(m, DEGENERATE).is_some())
                .collect();
            let c = fvpm::consistent::consistent(
                &self.x0,
                &self.vol0,
                &self.nb,
                &self.gamma,
                &exact,
                None,
            );
            self.degenerate_particles = exact.iter().filter(|e| !**e).count();
            self.renormalised_particles = n - self.degenerate_particles;
            self.pair = c
                .gamma
                .iter()
                .map(|g| [scale(*g, 0.5), scale(*g, -0.5)])
                .collect();
            return;
        }
        let per: Vec<(Option<M3>, bool)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let wants = match mode {
                    Gradient::Plain | Gradient::Consistent => false,
                    Gradient::Renormalised => true,
                    Gradient::Surface => {
                        let k = 0.5 * self.inv_vol0[i];
                        (0..3).any(|a| {
                            (0..3).any(|b| {
                                let id = if a == b { 1.0 } else { 0.0 };
                                (k * m[i][a][b] - id).abs() > SURFACE_DEPARTURE
                            })
                        })
                    }
                };
                if !wants {
                    return (None, false);
                }
                match invert(&m[i], DEGENERATE) {
                    Some(minv) => (Some(minv.map(|r| r.map(|v| v * self.vol0[i]))), false),
                    None => (None, true),
                }
            })
            .collect();
        self.renormalised_particles = per.iter().filter(|p| p.0.is_some()).count();
        self.degenerate_particles = per.iter().filter(|p| p.1).count();

        let mut a = Vec::with_capacity(self.gamma.len());
        for (i, (vm, _)) in per.iter().enumerate() {
            for k in self.nb.offset[i]..self.nb.offset[i + 1] {
                let gk = self.gamma[k];
                a.push(match vm {
                    Some(vm) => std::array::from_fn(|b| {
                        vm[b][0] * gk[0] + vm[b][1] * gk[1] + vm[b][2] * gk[2]
                    }),
                    None => scale(gk, 0.5),
                });
            }
        }
        self.pair = (0..n)
            .flat_map(|i| (self.nb.offset[i]..self.nb.offset[i + 1]).map(move |k| (i, k)))
            .map(|(i, k)| {
                let j = self.nb.index[k] as usize;
                let back = self
                    .nb
                    .position(j, i as u32)
                    .expect("neighbour rows are symmetric");
                [a[k], a[back]]
            })
            .collect();
    }

    /// Removes the particles whose damage reached 1 (eq. (12)) and the fragments they cut
    /// loose (particles no longer connected to the base through intact material — to a
    /// fixed particle or, in a sample with none, to its largest piece): their mass joins
    /// the eroded mass (the fragments' also the detached mass), their kernels stay in the
    /// cloud as voids, and the survivors' geometry is filtered anew (with
    /// [`Separation::Heal`], recomputed on the survivors as if the void were material —
    /// the study of what the separation changes). Returns how many were removed.
    pub fn remove_failed(&mut self, separation: Separation) -> Result<usize, SolidError> {
        let keep: Vec<bool> = self.damage.iter().map(|&d| d < 1.0).collect();
        if keep.iter().all(|k| *k) {
            return Ok(0);
        }
        let mut removed = self.drop_particles(&keep);
        if separation == Separation::Heal {
            self.heal()?;
            return Ok(removed);
        }
        self.derive();
        // The fragments the voids cut loose, on the pairs the voids left.
        let loose = self.cut_loose();
        if !loose.is_empty() {
            let mut keep = vec![true; self.len()];
            for &i in &loose {
                keep[i] = false;
                self.detached_mass += self.mass[i];
            }
            removed += self.drop_particles(&keep);
            self.derive();
        }
        Ok(removed)
    }

    /// Drops the particles `keep` does not keep (their mass eroded); returns how many.
    fn drop_particles(&mut self, keep: &[bool]) -> usize {
        self.eroded_mass += self
            .mass
            .iter()
            .zip(keep)
            .filter(|(_, k)| !**k)
            .map(|(m, _)| m)
            .sum::<f64>();
        fn retain<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut it = keep.iter();
            v.retain(|_| *it.next().expect("one flag per particle"));
        }
        let before = self.len();
        retain(&mut self.origin, keep);
        retain(&mut self.x0, keep);
        retain(&mut self.x, keep);
        retain(&mut self.u, keep);
        retain(&mut self.mass, keep);
        retain(&mut self.h, keep);
        retain(&mut self.f, keep);
        retain(&mut self.s, keep);
        retain(&mut self.eps_p, keep);
        retain(&mut self.damage, keep);
        retain(&mut self.temperature, keep);
        retain(&mut self.zeta, keep);
        retain(&mut self.fixed, keep);
        before - self.len()
    }

    /// The void given to the neighbours ([`Separation::Heal`]): the cloud becomes the
    /// survivors and the surface ghosts, its geometry recomputed.
    fn heal(&mut self) -> Result<(), SolidError> {
        let mut alive = vec![false; self.cloud_x0.len()];
        for &o in &self.origin {
            alive[o as usize] = true;
        }
        let mut map = vec![u32::MAX; self.cloud_x0.len()];
        let (mut cx, mut ch, mut cg) = (Vec::new(), Vec::new(), Vec::new());
        for c in 0..self.cloud_x0.len() {
            if alive[c] || self.cloud_ghost[c] {
                map[c] = cx.len() as u32;
                cx.push(self.cloud_x0[c]);
                ch.push(self.cloud_h[c]);
                cg.push(self.cloud_ghost[c]);
            }
        }
        self.origin = self.origin.iter().map(|&o| map[o as usize]).collect();
        (self.cloud_x0, self.cloud_h, self.cloud_ghost) = (cx, ch, cg);
        self.rebuild()
    }

    /// The particles that no path of pairs connects to a fixed particle (or, in a sample
    /// with none, to its largest piece).
    fn cut_loose(&self) -> Vec<usize> {
        let n = self.len();
        let mut label = vec![u32::MAX; n];
        let mut sizes = Vec::new();
        let mut anchored = Vec::new();
        let mut stack = Vec::new();
        for start in 0..n {
            if label[start] != u32::MAX {
                continue;
            }
            let c = sizes.len() as u32;
            let (mut size, mut fixed) = (0usize, false);
            label[start] = c;
            stack.push(start);
            while let Some(i) = stack.pop() {
                size += 1;
                fixed |= self.fixed[i];
                for k in self.nb.offset[i]..self.nb.offset[i + 1] {
                    let j = self.nb.index[k] as usize;
                    if label[j] == u32::MAX {
                        label[j] = c;
                        stack.push(j);
                    }
                }
            }
            sizes.push(size);
            anchored.push(fixed);
        }
        if !anchored.iter().any(|a| *a) {
            // No base: the largest piece is the body.
            if let Some((big, _)) = sizes.iter().enumerate().max_by_key(|(_, s)| **s) {
                anchored[big] = true;
            }
        }
        (0..n).filter(|&i| !anchored[label[i] as usize]).collect()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// No particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Elastic energy stored in the solid, J: Σ V_i (s:s/(4G) + p²/(2K)) with the bulk
    /// modulus K = ρ0 a² (small-strain estimate).
    pub fn elastic_energy(&self, model: &SolidModel) -> f64 {
        let k = model.eos.rho0 * model.eos.a * model.eos.a;
        (0..self.len())
            .map(|i| {
                let j = det(&self.f[i]);
                let v = self.mass[i] / model.eos.rho0 * j;
                let p = model.eos.pressure(model.eos.rho0 / j, self.temperature[i]);
                let ss: f64 = self.s[i].iter().flatten().map(|x| x * x).sum();
                v * (ss / (4.0 * model.shear_modulus) + p * p / (2.0 * k))
            })
            .sum()
    }

    /// Kinetic energy of the solid, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.mass
            .iter()
            .zip(&self.u)
            .map(|(m, u)| 0.5 * m * dot(*u, *u))
            .sum()
    }
}

/// What pass 1 of a stage computes per particle.
#[derive(Clone, Copy)]
struct Local {
    grad: M3,
    ds: M3,
    piola: M3,
    sound: f64,
}

/// The per-particle buffers of a stage.
#[derive(Default)]
struct Work {
    local: Vec<Local>,
    per: Vec<(V3, f64, f64)>,
}

/// The state a stage's rates are computed at, and the step they advance it by (s).
struct Stage<'a> {
    x: &'a [V3],
    u: &'a [V3],
    f: &'a [M3],
    s: &'a [M3],
    dt: f64,
}

/// Buffers a step reuses (no allocation per step once the sample's size is reached).
#[derive(Default)]
struct Scratch {
    work: Work,
    k1: Rates,
    k2: Rates,
    x1: Vec<V3>,
    u1: Vec<V3>,
    f1: Vec<M3>,
    s1: Vec<M3>,
}

/// The rates of one stage.
#[derive(Default)]
struct Rates {
    du: Vec<V3>,
    df: Vec<M3>,
    ds: Vec<M3>,
    /// Force on the sphere, N.
    sphere_force: V3,
    /// Torque on the sphere about its centre, N m.
    sphere_torque: V3,
    /// Power taken by the Lax–Friedrichs dissipation, W.
    dissipation_power: f64,
    /// Power taken by the damping layer, W.
    damping_power: f64,
    /// Power of the contact friction, W (all of it leaves the mechanical energy).
    friction_power: f64,
    /// The friction power each sliding particle receives as heat, (particle, W).
    friction_heat: Vec<(usize, f64)>,
}

/// Runs the solid and the sphere together.
pub struct Impact<'a> {
    /// The models.
    pub model: &'a SolidModel,
    /// The knobs.
    pub numerics: Numerics,
    /// The contact law.
    pub contact: ContactLaw,
}

/// What one step reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The step taken, s.
    pub dt: f64,
    /// Total contact force on the sphere, N.
    pub force: V3,
    /// Particles in contact.
    pub contacts: usize,
    /// Particles removed by damage at the end of the step.
    pub removed: usize,
    /// Energy taken by the Lax–Friedrichs dissipation over the step, J.
    pub dissipated: f64,
    /// Energy taken by the damping layer over the step, J.
    pub damped: f64,
    /// Energy taken by the contact friction over the step, J.
    pub friction: f64,
}

impl Impact<'_> {
    fn pressure(&self, rho: f64, t: f64) -> f64 {
        self.model.eos.pressure(rho, t)
    }

    /// Stress rates, accelerations and the contact force at the given state.
    fn rates(
        &self,
        smp: &Sample,
        st: Stage,
        sphere: &Sphere,
        work: &mut Work,
        out: &mut Rates,
    ) -> Result<(), SolidError> {
        let Stage { x, u, f, s, dt } = st;
        let Work { local, per } = work;
        let n = smp.len();
        let g_s = self.model.shear_modulus;
        let rho0 = self.model.eos.rho0;
        let limit = 1.0 + self.model.eos.compression_limit();
        // The first particle (in index order, whatever the threads) crushed or inverted.
        if let Some(e) = (0..n).into_par_iter().find_map_first(|i| {
            let j_det = det(&f[i]);
            (!(j_det > 1.0 / limit && j_det.is_finite())).then_some(SolidError::Crushed {
                i,
                det: j_det,
                limit: 1.0 / limit,
            })
        }) {
            return Err(e);
        }
        // The plain gradient's vectors are ½Γ_ij and −½Γ_ij: read from Γ, not stored.
        let plain = smp.gradient == Gradient::Plain;
        let consistent = smp.gradient == Gradient::Consistent;
        // Pass 1, per particle: velocity gradient, deviator rate, first Piola–Kirchhoff
        // stress, sound speed.
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut grad = [[0.0; 3]; 3];
                for k in smp.nb.offset[i]..smp.nb.offset[i + 1] {
                    let j = smp.nb.index[k] as usize;
                    let du = sub(u[j], u[i]);
                    let gk = if plain {
                        scale(smp.gamma[k], 0.5)
                    } else {
                        smp.pair[k][0]
                    };
                    for a in 0..3 {
                        for b in 0..3 {
                            grad[a][b] += du[a] * gk[b];
                        }
                    }
                }
                let grad = grad.map(|r| r.map(|v| v * smp.inv_vol0[i]));
                let j_det = det(&f[i]);
                // det F > 0 was checked above: F is invertible.
                let finv = invert(&f[i], 0.0).unwrap_or(IDENTITY);
                let l = matmul(&grad, &finv);
                let d: M3 =
                    std::array::from_fn(|a| std::array::from_fn(|b| 0.5 * (l[a][b] + l[b][a])));
                let w: M3 =
                    std::array::from_fn(|a| std::array::from_fn(|b| 0.5 * (l[a][b] - l[b][a])));
                let rho = rho0 / j_det;
                let p = self.pressure(rho, smp.temperature[i]);
                let sigma: M3 = std::array::from_fn(|a| {
                    std::array::from_fn(|b| s[i][a][b] - if a == b { p } else { 0.0 })
                });
                Local {
                    grad,
                    ds: jaumann_rate(&s[i], &d, &w, g_s),
                    piola: matmul(&sigma, &transpose(&finv)).map(|row| row.map(|v| v * j_det)),
                    sound: (self.model.eos.dp_drho(rho).max(0.0) + 4.0 * g_s / (3.0 * rho)).sqrt(),
                }
            })
            .collect_into_vec(local);
        let local = &local[..];
        // Pass 2, per particle: stress fluxes, dissipation, damping.
        let alpha = self.numerics.dissipation;
        let compressive_only = self.numerics.compressive_only;
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut acc = [0.0; 3];
                let mut llf = [0.0; 3];
                let li = &local[i];
                for k in smp.nb.offset[i]..smp.nb.offset[i + 1] {
                    let j = smp.nb.index[k] as usize;
                    let lj = &local[j];
                    let gk = smp.gamma[k];
                    // The stress force is the adjoint of the gradient (with the plain
                    // gradient V_i g_ij = ½Γ_ij, V_j g_ji = −½Γ_ij: the central flux).
                    let [gi, gj] = if plain {
                        [scale(gk, 0.5), scale(gk, -0.5)]
                    } else {
                        smp.pair[k]
                    };
                    let dx0 = sub(smp.x0[j], smp.x0[i]);
                    let mut jump = [0.0; 3];
                    for a in 0..3 {
                        let mut flux = 0.0;
                        let mut linear = 0.0;
                        for b in 0..3 {
                            flux += li.piola[a][b] * gi[b] - lj.piola[a][b] * gj[b];
                            linear += (li.grad[a][b] + lj.grad[a][b]) * dx0[b];
                        }
                        acc[a] += flux;
                        // The velocity jump left after the linear reconstruction from
                        // both ends (zero for linear fields: second-order dissipation).
                        // Limited so that it never opposes nor exceeds the raw difference:
                        // every pair's dissipation then takes energy, whatever the
                        // gradient (a renormalised one at a surface may extrapolate past
                        // the neighbour's value, and an unlimited jump there feeds the
                        // motion instead).
                        let raw = u[j][a] - u[i][a];
                        let rec = raw - 0.5 * linear;
                        // (Branch-free: the same values as "0 if rec·raw ≤ 0, raw if
                        // |rec| > |raw|, else rec".)
                        jump[a] = rec.max(raw.min(0.0)).min(raw.max(0.0));
                    }
                    // The dissipation acts through the pair's face: Γ̃ with the consistent
                    // vectors (they grow up to 3× at corners and stiffen those pairs).
                    let face = if consistent { scale(gi, 2.0) } else { gk };
                    if alpha > 0.0 && (!compressive_only || dot(jump, face) < 0.0) {
                        let k = 0.25 * alpha * rho0 * (li.sound + lj.sound) * norm(face);
                        for a in 0..3 {
                            llf[a] += k * jump[a];
                        }
                    }
                }
                let du = add(
                    scale(add(acc, llf), 1.0 / smp.mass[i]),
                    scale(u[i], -smp.zeta[i]),
                );
                if smp.fixed[i] {
                    (du, 0.0, 0.0)
                } else {
                    (
                        du,
                        -dot(llf, u[i]),
                        smp.mass[i] * smp.zeta[i] * dot(u[i], u[i]),
                    )
                }
            })
            .collect_into_vec(per);
        let du = &mut out.du;
        du.clear();
        du.extend(per.iter().map(|p| p.0));
        let dissipation_power: f64 = per.iter().map(|p| p.1).sum();
        let damping_power: f64 = per.iter().map(|p| p.2).sum();
        let df = &mut out.df;
        df.clear();
        df.extend(local.iter().map(|l| l.grad));
        out.ds.clear();
        out.ds.extend(local.iter().map(|l| l.ds));
        // Contact with the rigid sphere.
        let r_c = self.contact.particle_radius * smp.dx;
        let mut sphere_force = [0.0; 3];
        let mut sphere_torque = [0.0; 3];
        let mut friction_power = 0.0;
        out.friction_heat.clear();
        for i in 0..n {
            let d = sub(x[i], sphere.centre);
            let dist = norm(d);
            let delta = sphere.radius + r_c - dist;
            if delta <= 0.0 || dist == 0.0 {
                continue;
            }
            let nrm = scale(d, 1.0 / dist);
            let r_star = sphere.radius * r_c / (sphere.radius + r_c);
            let fn_ = self.contact.stiffness * 4.0 / 3.0
                * self.contact.e_star
                * r_star.sqrt()
                * delta.powf(1.5);
            let mut fc = scale(nrm, fn_);
            if self.contact.friction > 0.0 {
                // The sphere's surface point under the particle (its spin, when it may).
                let arm = scale(nrm, sphere.radius);
                let surface = add(sphere.velocity, cross(sphere.omega, arm));
                let rel = sub(u[i], surface);
                let vt = sub(rel, scale(nrm, dot(rel, nrm)));
                let vt_mag = norm(vt);
                // Static–kinetic Coulomb (one coefficient for both): the force that stops
                // the slip within the step (the pair's reduced mass over dt) while that
                // is below μ F_n — sticking —, else μ F_n against the slip.
                let m_sphere = if self.contact.rotation {
                    // The sphere's effective mass for a tangential push at its surface:
                    // translation and spin together, 1/m + R²/I = 3.5/m.
                    sphere.mass / 3.5
                } else {
                    sphere.mass
                };
                let m_red = smp.mass[i] * m_sphere / (smp.mass[i] + m_sphere);
                let ft = (m_red * vt_mag / dt).min(self.contact.friction * fn_);
                if vt_mag > 0.0 {
                    let tangential = scale(vt, -ft / vt_mag);
                    fc = add(fc, tangential);
                    if self.contact.rotation {
                        // The sphere feels −tangential at its surface point.
                        sphere_torque = sub(sphere_torque, cross(arm, tangential));
                    }
                }
                let power = ft * vt_mag;
                friction_power += power;
                if self.model.heating.is_some() && power > 0.0 {
                    out.friction_heat.push((i, self.contact.heat_share * power));
                }
            }
            du[i] = add(du[i], scale(fc, 1.0 / smp.mass[i]));
            sphere_force = sub(sphere_force, fc);
        }
        for i in 0..n {
            if smp.fixed[i] {
                du[i] = [0.0; 3];
                df[i] = [[0.0; 3]; 3];
            }
        }
        out.sphere_force = sphere_force;
        out.sphere_torque = sphere_torque;
        out.dissipation_power = dissipation_power;
        out.damping_power = damping_power;
        out.friction_power = friction_power;
        Ok(())
    }

    /// The rates at a given state, into fresh buffers (tests).
    #[cfg(test)]
    fn rates_fresh(
        &self,
        smp: &Sample,
        x: &[V3],
        u: &[V3],
        f: &[M3],
        s: &[M3],
        sphere: &Sphere,
    ) -> Result<Rates, SolidError> {
        let mut out = Rates::default();
        self.rates(
            smp,
            // No sphere touches in the tests that use this: the step is unused.
            Stage {
                x,
                u,
                f,
                s,
                dt: 1.0,
            },
            sphere,
            &mut Work::default(),
            &mut out,
        )?;
        Ok(out)
    }

    /// The stable step at the current state, s.
    fn step_size(&self, smp: &Sample, sphere: &Sphere) -> Result<f64, SolidError> {
        let rho0 = self.model.eos.rho0;
        let g_s = self.model.shear_modulus;
        let n = smp.len();
        let mut c = Vec::with_capacity(n);
        let mut speed = Vec::with_capacity(n);
        for i in 0..n {
            let rho = rho0 / det(&smp.f[i]);
            c.push((self.model.eos.dp_drho(rho).max(0.0) + 4.0 * g_s / (3.0 * rho)).sqrt());
            speed.push(norm(smp.u[i]).max(norm(sphere.velocity)));
        }
        let cfl = match smp.gradient {
            Gradient::Plain => self.numerics.cfl,
            Gradient::Consistent => CONSISTENT_CFL * self.numerics.cfl,
            Gradient::Surface | Gradient::Renormalised => RENORMALISED_CFL * self.numerics.cfl,
        };
        let mut dt = fvpm::rk2::stable_step(&smp.h, &c, &speed, cfl, self.numerics.min_step)?;
        // The penalty springs: a tenth of a particle's contact period at the overlap it
        // would reach over the step.
        let r_c = self.contact.particle_radius * smp.dx;
        let r_star = sphere.radius * r_c / (sphere.radius + r_c);
        for i in 0..n {
            let dist = norm(sub(smp.x[i], sphere.centre));
            let reach = sphere.radius + r_c - dist + norm(sphere.velocity) * dt;
            if reach > 0.0 {
                let k =
                    2.0 * self.contact.stiffness * self.contact.e_star * (r_star * reach).sqrt();
                dt = dt.min(0.2 * (smp.mass[i] / k).sqrt());
            }
        }
        if dt.is_nan() || dt < self.numerics.min_step {
            return Err(fvpm::rk2::StepError::Collapsed {
                dt,
                floor: self.numerics.min_step,
                i: 0,
            }
            .into());
        }
        Ok(dt)
    }

    /// One Heun step of the solid and the sphere.
    pub fn step(&self, smp: &mut Sample, sphere: &mut Sphere) -> Result<StepReport, SolidError> {
        // The buffers leave the sample for the step (a failed step drops them).
        let mut sc = std::mem::take(&mut smp.scratch);
        let r = self.step_with(smp, sphere, &mut sc);
        smp.scratch = sc;
        r
    }

    fn step_with(
        &self,
        smp: &mut Sample,
        sphere: &mut Sphere,
        sc: &mut Scratch,
    ) -> Result<StepReport, SolidError> {
        let dt = self.step_size(smp, sphere)?;
        let n = smp.len();
        let Scratch {
            work,
            k1,
            k2,
            x1,
            u1,
            f1,
            s1,
        } = sc;
        let st = Stage {
            x: &smp.x,
            u: &smp.u,
            f: &smp.f,
            s: &smp.s,
            dt,
        };
        self.rates(smp, st, sphere, work, k1)?;
        x1.clear();
        x1.extend((0..n).map(|i| add(smp.x[i], scale(smp.u[i], dt))));
        u1.clear();
        u1.extend((0..n).map(|i| add(smp.u[i], scale(k1.du[i], dt))));
        f1.clear();
        f1.extend((0..n).map(|i| madd(&smp.f[i], &k1.df[i], dt)));
        s1.clear();
        s1.extend((0..n).map(|i| madd(&smp.s[i], &k1.ds[i], dt)));
        let a1 = scale(k1.sphere_force, 1.0 / sphere.mass);
        let inertia = sphere.inertia();
        let spin = |t: V3| {
            if self.contact.rotation {
                scale(t, 1.0 / inertia)
            } else {
                [0.0; 3]
            }
        };
        let w1 = spin(k1.sphere_torque);
        let sp1 = Sphere {
            centre: add(sphere.centre, scale(sphere.velocity, dt)),
            velocity: add(sphere.velocity, scale(a1, dt)),
            omega: add(sphere.omega, scale(w1, dt)),
            ..*sphere
        };
        if self.numerics.stage_return {
            // The predictor's stress back on the yield surface before the second stage's
            // rates (the step's final return comes after the update).
            if let Some(jc) = &self.model.strength {
                let g_s = self.model.shear_modulus;
                for (i, s1) in s1.iter_mut().enumerate() {
                    let q = von_mises(s1);
                    let sigma_y = self.flow_stress(jc, smp, i, q, dt);
                    if q > sigma_y {
                        *s1 = radial_return(*s1, sigma_y, g_s).0;
                    }
                }
            }
        }
        let st = Stage {
            x: x1,
            u: u1,
            f: f1,
            s: s1,
            dt,
        };
        self.rates(smp, st, &sp1, work, k2)?;
        let a2 = scale(k2.sphere_force, 1.0 / sphere.mass);
        sphere.centre = add(
            sphere.centre,
            scale(add(sphere.velocity, sp1.velocity), 0.5 * dt),
        );
        sphere.velocity = add(sphere.velocity, scale(add(a1, a2), 0.5 * dt));
        let w2 = spin(k2.sphere_torque);
        sphere.omega = add(sphere.omega, scale(add(w1, w2), 0.5 * dt));
        let contacts = (0..n)
            .filter(|&i| {
                norm(sub(smp.x[i], sphere.centre))
                    < sphere.radius + self.contact.particle_radius * smp.dx
            })
            .count();
        for (i, u1) in u1.iter().enumerate() {
            smp.x[i] = add(smp.x[i], scale(add(smp.u[i], *u1), 0.5 * dt));
            smp.u[i] = add(smp.u[i], scale(add(k1.du[i], k2.du[i]), 0.5 * dt));
            smp.f[i] = madd(&madd(&smp.f[i], &k1.df[i], 0.5 * dt), &k2.df[i], 0.5 * dt);
            smp.s[i] = madd(&madd(&smp.s[i], &k1.ds[i], 0.5 * dt), &k2.ds[i], 0.5 * dt);
        }
        // Friction heating (eq. 14, the solid's share η), over the step.
        for &(i, p) in k1.friction_heat.iter().chain(&k2.friction_heat) {
            smp.temperature[i] += 0.5 * dt * p / (smp.mass[i] * self.model.eos.cp);
        }
        self.plasticity(smp, dt);
        let removed = if self.model.damage.is_some() {
            smp.remove_failed(self.numerics.separation)?
        } else {
            0
        };
        Ok(StepReport {
            dt,
            force: scale(add(k1.sphere_force, k2.sphere_force), -0.5),
            contacts,
            removed,
            dissipated: 0.5 * dt * (k1.dissipation_power + k2.dissipation_power),
            damped: 0.5 * dt * (k1.damping_power + k2.damping_power),
            friction: 0.5 * dt * (k1.friction_power + k2.friction_power),
        })
    }

    /// Lets the waves of the last impact die out before the next one: the temperature
    /// relaxed to the reference (§II.C.1 of the paper), then `time` (s) of steps with no
    /// sphere and an extra uniform damping `zeta` (1/s) on every particle, then every
    /// velocity set to zero (and the little heat the settling made reset). Residual stresses and plastic strain stay. Returns the
    /// steps taken.
    pub fn relax(
        &self,
        smp: &mut Sample,
        time: f64,
        zeta: f64,
        cancel: &dyn Fn() -> bool,
    ) -> Result<usize, SolidError> {
        let mut far = Sphere {
            centre: [0.0, 0.0, 1e30],
            velocity: [0.0; 3],
            radius: 0.0,
            mass: 1.0,
            omega: [0.0; 3],
        };
        // The heat is gone between impacts (conduction over the time between them is
        // far longer than an impact): the temperature returns to the reference first, so
        // that the thermal pressure it leaves is a wave the settling absorbs, not one the
        // next impact meets.
        let t0 = self.model.eos.t0;
        for t in &mut smp.temperature {
            *t = t0;
        }
        let layer = smp.zeta.clone();
        for z in &mut smp.zeta {
            *z += zeta;
        }
        let (mut t, mut steps) = (0.0, 0);
        let result = loop {
            if t >= time {
                break Ok(());
            }
            if cancel() {
                break Err(SolidError::Cancelled);
            }
            match self.step(smp, &mut far) {
                Ok(rep) => {
                    t += rep.dt;
                    steps += 1;
                }
                Err(e) => break Err(e),
            }
        };
        // The removal of failed particles during the settling keeps the arrays aligned
        // with the layer's damping only if nothing was removed: rebuild it from the
        // survivors' own values in that case.
        if smp.zeta.len() == layer.len() {
            smp.zeta = layer;
        } else {
            for z in &mut smp.zeta {
                *z = (*z - zeta).max(0.0);
            }
        }
        result?;
        for u in &mut smp.u {
            *u = [0.0; 3];
        }
        for t in &mut smp.temperature {
            *t = t0;
        }
        Ok(steps)
    }

    /// The flow stress of particle `i` against a trial deviator of von Mises stress `q`
    /// (Pa) over a step of `dt` (s): the static one when the trial is inside it, else the
    /// Johnson-Cook stress at the rate the return implies, Pa.
    fn flow_stress(&self, jc: &JohnsonCook, smp: &Sample, i: usize, q: f64, dt: f64) -> f64 {
        let sigma_y = jc.flow_stress(smp.eps_p[i], 0.0, smp.temperature[i]);
        if q <= sigma_y {
            return sigma_y;
        }
        let rate = (q - sigma_y) / (3.0 * self.model.shear_modulus) / dt;
        jc.flow_stress(smp.eps_p[i], rate, smp.temperature[i])
    }

    /// Radial return, heating and damage after a step of `dt` (s).
    fn plasticity(&self, smp: &mut Sample, dt: f64) {
        let Some(jc) = &self.model.strength else {
            return;
        };
        let g_s = self.model.shear_modulus;
        let rho0 = self.model.eos.rho0;
        for i in 0..smp.len() {
            let q = von_mises(&smp.s[i]);
            let sigma_y = self.flow_stress(jc, smp, i, q, dt);
            if q <= sigma_y {
                continue;
            }
            let (s, d_eps) = radial_return(smp.s[i], sigma_y, g_s);
            // The energy the return takes out of the deviatoric elastic energy s:s/(4G)
            // (the plastic dissipation of this step, between σ_y Δε_p and q* Δε_p).
            let sq = |t: &M3| t.iter().flatten().map(|v| v * v).sum::<f64>();
            let vol = smp.mass[i] / rho0 * det(&smp.f[i]);
            smp.plastic_work += vol * (sq(&smp.s[i]) - sq(&s)) / (4.0 * g_s);
            smp.s[i] = s;
            smp.eps_p[i] += d_eps;
            if let Some(beta) = self.model.heating {
                let rho = rho0 / det(&smp.f[i]);
                smp.temperature[i] +=
                    super::heating::plastic_heating(beta, sigma_y, d_eps, rho, self.model.eos.cp);
            }
            if let Some(dmg) = &self.model.damage {
                let rho = rho0 / det(&smp.f[i]);
                let p = self.pressure(rho, smp.temperature[i]);
                let triax = if sigma_y > 0.0 { -p / sigma_y } else { 0.0 };
                smp.damage[i] =
                    dmg.accumulate(smp.damage[i], d_eps, triax, d_eps / dt, smp.temperature[i]);
            }
        }
    }
}

fn madd(a: &M3, b: &M3, s: f64) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] + s * b[i][j]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere far from the sample (no contact).
    fn far_sphere() -> Sphere {
        Sphere {
            centre: [0.0, 0.0, 1.0],
            velocity: [0.0; 3],
            radius: 1e-5,
            mass: 1.0,
            omega: [0.0; 3],
        }
    }

    fn setup() -> (SolidModel, Numerics, MaterialCard, SedimentCard) {
        let target = MaterialCard::builtin("copper-c1020").unwrap();
        let sed = SedimentCard::builtin("silica").unwrap();
        (
            SolidModel::elastic(&target),
            Numerics::default(),
            target,
            sed,
        )
    }

    #[test]
    fn a_linear_velocity_field_gives_its_gradient_and_a_uniform_stress_no_interior_force() {
        let (model, numerics, target, sed) = setup();
        let g = [[0.0, 0.0, 1e5], [2e4, 0.0, 0.0], [0.0, -3e4, 1e4]];
        // Particles of the 6³ lattice (x fastest, then y, then z from the top): one deep
        // inside, one in the top layer and the one under it, away from the sides.
        let (interior, top, second) = ((2 * 6 + 2) * 6 + 2, 2 * 6 + 2, (6 + 2) * 6 + 2);
        let far = far_sphere();
        let mut ratios = Vec::new();
        for mode in [
            Gradient::Plain,
            Gradient::Surface,
            Gradient::Renormalised,
            Gradient::Consistent,
        ] {
            let numerics = Numerics {
                gradient: mode,
                ..numerics
            };
            let mut smp = Sample::block(&model, &numerics, 1e-5, [6, 6, 6]).unwrap();
            smp.fixed.iter_mut().for_each(|f| *f = false);
            smp.zeta.iter_mut().for_each(|z| *z = 0.0);
            let u: Vec<V3> = smp
                .x0
                .iter()
                .map(|p| std::array::from_fn(|a| (0..3).map(|b| g[a][b] * p[b]).sum()))
                .collect();
            let imp = Impact {
                model: &model,
                numerics,
                contact: ContactLaw::rigid(&target, &sed),
            };
            let r = imp
                .rates_fresh(&smp, &smp.x, &u, &smp.f, &smp.s, &far)
                .unwrap();
            // Every mode is the plain gradient deep inside, within 2 %.
            for (a, row) in g.iter().enumerate() {
                for (b, want) in row.iter().enumerate() {
                    let got = r.df[interior][a][b];
                    assert!(
                        (got - want).abs() < 0.02 * 1e5,
                        "{mode:?} {a}{b}: {got} vs {want}"
                    );
                }
            }
            // ∂u_x/∂z of the top layer and the one under it, over the truth.
            ratios.push((r.df[top][0][2] / g[0][2], r.df[second][0][2] / g[0][2]));
            if mode != Gradient::Plain {
                // Exact wherever renormalised: everywhere, or wherever the moment matrix
                // departs from the interior's (the faces, edges and corners).
                assert!(smp.renormalised_particles > 0 && smp.degenerate_particles == 0);
                for (i, df) in r.df.iter().enumerate() {
                    let everywhere = matches!(mode, Gradient::Renormalised | Gradient::Consistent);
                    let tol = if everywhere || i == top { 1e-6 } else { 0.02 };
                    for a in 0..3 {
                        for b in 0..3 {
                            assert!(
                                (df[a][b] - g[a][b]).abs() < tol * 1e5,
                                "{mode:?} {i} {a}{b}: {df:?}"
                            );
                        }
                    }
                }
            }
            // A uniform deviator: no force on interior particles with the plain gradient
            // (its adjoint is the central flux) and the consistent one (the central flux
            // on vectors whose interior sums are kept); the renormalised adjoint is not
            // consistent for a uniform stress: next to renormalised particles it leaves a
            // spurious force, here 0.09 σ Δx² (surface) — what makes Hertz's peak force
            // 15 % low with it.
            let s = vec![[[1e8, 2e7, 0.0], [2e7, -1e8, 0.0], [0.0, 0.0, 0.0]]; smp.len()];
            let zero = vec![[0.0; 3]; smp.len()];
            let r = imp
                .rates_fresh(&smp, &smp.x, &zero, &smp.f, &s, &far)
                .unwrap();
            let spurious = norm(r.du[interior]) * smp.mass[interior] / (1e8 * 1e-10);
            if matches!(mode, Gradient::Plain | Gradient::Consistent) {
                assert!(spurious < 1e-6, "{mode:?}: {spurious}");
            } else {
                assert!(spurious > 0.01, "{mode:?}: {spurious}");
            }
        }
        // The plain gradient under-reads the top layer (0.346 of the truth: the defect the
        // surface mode mends) and is right within 3 % one layer down.
        assert!((ratios[0].0 - 0.346).abs() < 0.005, "{ratios:?}");
        assert!((ratios[0].1 - 1.0).abs() < 0.03, "{ratios:?}");
        assert!((ratios[1].0 - 1.0).abs() < 1e-9, "{ratios:?}");
    }

    #[test]
    fn a_free_block_shaken_at_random_stays_bounded() {
        // 10³ particles, random velocities of ±0.5 m/s, no base, no damping layer, the
        // default dissipation: after 3000 steps the kinetic energy is what the waves and
        // the drift of the mean momentum leave, never more than the start (central
        // fluxes alone, α = 0, blow up here within a few hundred steps; the surface
        // gradient at the plain gradient's CFL 0.4 blows up within 300, and holds at
        // its own, RENORMALISED_CFL × 0.4; the consistent vectors blow up at 0.4 × 0.5
        // within 1000 steps, and at 0.4 × 1/4 with the dissipation on |Γ_ij| instead of
        // |Γ̃_ij| the energy grows 40×; they hold at CONSISTENT_CFL × 0.4).
        let (model, numerics, target, sed) = setup();
        for mode in [Gradient::Plain, Gradient::Surface, Gradient::Consistent] {
            let numerics = Numerics {
                damping_layer: 0.0,
                gradient: mode,
                ..numerics
            };
            let mut smp = Sample::block(&model, &numerics, 1e-5, [10, 10, 10]).unwrap();
            smp.fixed.iter_mut().for_each(|f| *f = false);
            let mut seed = 5u64;
            for u in smp.u.iter_mut() {
                for c in u.iter_mut() {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    *c = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                }
            }
            let mut far = far_sphere();
            let imp = Impact {
                model: &model,
                numerics,
                contact: ContactLaw::rigid(&target, &sed),
            };
            let e0 = smp.kinetic_energy();
            let mut worst: f64 = 0.0;
            for step in 0..3000 {
                imp.step(&mut smp, &mut far)
                    .unwrap_or_else(|e| panic!("{mode:?} step {step}: {e}"));
                worst = worst.max(smp.kinetic_energy() / e0);
            }
            assert!(
                worst <= 1.0,
                "{mode:?}: kinetic energy grew to {worst} of the start"
            );
            assert!(
                smp.kinetic_energy() / e0 < 0.05,
                "{mode:?}: {}",
                smp.kinetic_energy() / e0
            );
        }
    }

    #[test]
    fn a_failed_layer_cuts_the_layer_above_loose_and_leaves_no_bridge() {
        // A 6³ block whose second layer fails at once: with the cut, the void separates
        // the top layer from the rest (its pairs to the third layer, two spacings away,
        // pass through the void and are dropped), so the top layer is eroded as a
        // fragment, and the survivors keep their volumes. Healed, the third layer's
        // kernels bridge the void to the top layer, which stays.
        let (_, numerics, target, sed) = setup();
        let model = SolidModel::of(&target);
        for separation in [Separation::Cut, Separation::Heal] {
            let numerics = Numerics {
                separation,
                ..numerics
            };
            let mut smp = Sample::block(&model, &numerics, 1e-5, [6, 6, 6]).unwrap();
            let layer = |smp: &Sample, k: f64| -> Vec<usize> {
                (0..smp.len())
                    .filter(|&i| (smp.x0[i][2] + (k + 0.5) * 1e-5).abs() < 1e-9)
                    .collect()
            };
            let (top, second) = (layer(&smp, 0.0), layer(&smp, 1.0));
            let top_mass: f64 = top.iter().map(|&i| smp.mass[i]).sum();
            let second_mass: f64 = second.iter().map(|&i| smp.mass[i]).sum();
            let deep = layer(&smp, 3.0)[14];
            let (x_deep, v_deep) = (smp.x0[deep], smp.vol0[deep]);
            for &i in &second {
                smp.damage[i] = 1.0;
            }
            let n = smp.len();
            let imp = Impact {
                model: &model,
                numerics,
                contact: ContactLaw::rigid(&target, &sed),
            };
            let rep = imp.step(&mut smp, &mut far_sphere()).unwrap();
            match separation {
                Separation::Cut => {
                    assert_eq!(rep.removed, 72);
                    assert!((smp.detached_mass - top_mass).abs() < 1e-12 * top_mass);
                    assert!((smp.eroded_mass - top_mass - second_mass).abs() < 1e-12 * top_mass);
                    // The survivors' geometry is the cloud's, filtered: same volumes.
                    let k = smp.x0.iter().position(|x| *x == x_deep).unwrap();
                    assert_eq!(smp.vol0[k], v_deep);
                    assert!(smp.x0.iter().all(|x| x[2] < -2.0e-5));
                }
                Separation::Heal => {
                    assert_eq!(rep.removed, 36);
                    assert_eq!(smp.detached_mass, 0.0);
                }
            }
            assert_eq!(smp.len(), n - rep.removed);
            for _ in 0..5 {
                imp.step(&mut smp, &mut far_sphere()).unwrap();
            }
        }
    }

    #[test]
    fn a_failed_particle_is_removed_its_mass_eroded_and_the_rest_goes_on() {
        let (_, numerics, target, sed) = setup();
        let model = SolidModel::of(&target);
        let mut smp = Sample::block(&model, &numerics, 1e-5, [6, 6, 6]).unwrap();
        let (n, total) = (smp.len(), smp.mass.iter().sum::<f64>());
        let top = (2 * 6) + 2; // a surface particle (z = −Δx/2)
        let m = smp.mass[top];
        smp.damage[top] = 1.0;
        let mut far = far_sphere();
        let imp = Impact {
            model: &model,
            numerics,
            contact: ContactLaw::rigid(&target, &sed),
        };
        let rep = imp.step(&mut smp, &mut far).unwrap();
        assert_eq!((rep.removed, smp.len()), (1, n - 1));
        assert_eq!(smp.eroded_mass, m);
        assert!((smp.mass.iter().sum::<f64>() + m - total).abs() < 1e-12 * total);
        // The survivors step on, at rest.
        for _ in 0..10 {
            imp.step(&mut smp, &mut far).unwrap();
        }
        assert!(smp.kinetic_energy() < 1e-30, "{}", smp.kinetic_energy());
    }
}
