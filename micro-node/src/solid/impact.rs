//! One sphere impact on a fresh FVPM sample: the first impact of a campaign, and the
//! check users run against Hertz (`micro-node impact`).
//!
//! The sample is a block of copper particles at `resolution` particles per sediment
//! diameter, [`Numerics::sample_size`] sphere radii (2 by default) wide on each side of the
//! impact point and as deep, plus the damping layer; its base is fixed. The sphere starts touching the
//! surface at the requested speed and angle (from the surface) and is followed until it
//! has left the surface, or for forty Hertz contact times at most.

use std::time::Instant;

use fvpm::vec3::{V3, add, dot, norm, scale, sub};
use protocol::{ImpactCondition, SedimentCard};
use serde::Serialize;

use super::solver::{
    ContactLaw, Impact, Numerics, Sample, SolidError, SolidModel, Sphere, impact_sample,
};

/// What one impact gave.
#[derive(Debug, Clone, Serialize)]
pub struct SingleImpact {
    /// Rebound normal speed over impact normal speed, dimensionless.
    pub restitution_normal: f64,
    /// Rebound tangential speed over impact tangential speed (0 for a normal impact),
    /// dimensionless.
    pub restitution_tangential: f64,
    /// Time the sphere was in contact, s.
    pub contact_time: f64,
    /// Largest contact force (step average), N.
    pub peak_force: f64,
    /// Deepest permanent sinking of the surface particles after the impact, m.
    pub crater_depth: f64,
    /// Mass removed by damage, kg.
    pub eroded_mass: f64,
    /// Largest damage δ left in the sample (1 = failed and removed), dimensionless.
    pub max_damage: f64,
    /// Largest equivalent plastic strain in the sample, dimensionless.
    pub max_plastic_strain: f64,
    /// Largest temperature in the solid after the impact (plastic work and friction
    /// heating), K.
    pub max_temperature: f64,
    /// Hertz's contact time for a rigid sphere on the elastic half-space, s.
    pub hertz_contact_time: f64,
    /// Hertz's peak force, N.
    pub hertz_peak_force: f64,
    /// Energy budget at the end over the impact energy: sphere, solid kinetic, solid
    /// elastic, dissipated numerically, absorbed by the damping layer, plastic work.
    pub energy: EnergyBudget,
    /// Solid particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: usize,
    /// Particle-steps per second of wall time, 1/s.
    pub particle_steps_per_second: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
}

/// Where the impact energy went, each over the impact energy.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EnergyBudget {
    /// Kinetic energy the sphere kept.
    pub sphere: f64,
    /// Kinetic energy of the solid.
    pub solid_kinetic: f64,
    /// Elastic energy left in the solid.
    pub solid_elastic: f64,
    /// Taken by the numerical dissipation.
    pub dissipated: f64,
    /// Absorbed by the damping layer.
    pub damped: f64,
    /// Plastic work.
    pub plastic: f64,
    /// Taken by the contact friction (the solid's share η of it heats the sliding
    /// particles, the rest the sediment).
    pub friction: f64,
}

impl EnergyBudget {
    /// The sum (1 when nothing is lost).
    pub fn total(&self) -> f64 {
        self.sphere
            + self.solid_kinetic
            + self.solid_elastic
            + self.dissipated
            + self.damped
            + self.plastic
            + self.friction
    }
}

/// Runs one impact of a `sediment` sphere at `condition` with `resolution` particles per
/// diameter on the
/// `model` of the target (see [`SolidModel::of`], [`SolidModel::elastic`]) with the
/// contact law `contact` (see [`ContactLaw::rigid`]).
pub fn single(
    condition: &ImpactCondition,
    sediment: &SedimentCard,
    resolution: f64,
    model: &SolidModel,
    numerics: Numerics,
    contact: ContactLaw,
) -> Result<SingleImpact, SolidError> {
    protocol::validate_resolution("--resolution", resolution)
        .map_err(|e| SolidError::Parameters(e.to_string()))?;
    let d = condition.diameter;
    let r = 0.5 * d;
    let start = Instant::now();
    let (mut smp, footprint) = impact_sample(model, &numerics, r, resolution, 0.0)?;
    let dx = smp.dx;
    let mass = sediment.density * std::f64::consts::FRAC_PI_6 * d * d * d;
    let (sa, ca) = condition.angle.to_radians().sin_cos();
    let (vn, vt) = (condition.speed * sa, condition.speed * ca);
    let mut sphere = Sphere {
        centre: [
            0.0,
            0.0,
            r + (contact.particle_radius - 0.5) * dx + 1e-6 * dx,
        ],
        velocity: [vt, 0.0, -vn],
        radius: r,
        mass,
        omega: [0.0; 3],
    };
    let (hertz_contact_time, hertz_peak_force) = hertz(contact.e_star, mass, r, vn);
    let run = Impact {
        model,
        numerics,
        contact,
    };
    let e0 = 0.5 * mass * condition.speed * condition.speed;
    let followed = follow(
        &run,
        &mut smp,
        &mut sphere,
        footprint,
        40.0 * hertz_contact_time,
        &|| false,
    )?;
    let Followed {
        contact_time,
        peak_force: peak,
        steps,
        dissipated,
        damped,
        friction,
        ..
    } = followed;
    let wall = start.elapsed().as_secs_f64();
    let crater_depth = smp.crater_depth();
    let v = sphere.velocity;
    let energy = EnergyBudget {
        sphere: sphere.kinetic_energy() / e0,
        solid_kinetic: smp.kinetic_energy() / e0,
        solid_elastic: smp.elastic_energy(model) / e0,
        dissipated: dissipated / e0,
        damped: damped / e0,
        plastic: smp.plastic_work / e0,
        friction: friction / e0,
    };
    Ok(SingleImpact {
        restitution_normal: v[2] / vn,
        restitution_tangential: if vt > 1e-9 * condition.speed {
            v[0] / vt
        } else {
            0.0
        },
        contact_time,
        peak_force: peak,
        crater_depth,
        eroded_mass: smp.eroded_mass,
        max_damage: smp.damage.iter().copied().fold(0.0, f64::max),
        max_plastic_strain: smp.eps_p.iter().copied().fold(0.0, f64::max),
        max_temperature: smp.temperature.iter().copied().fold(0.0, f64::max),
        hertz_contact_time,
        hertz_peak_force,
        energy,
        particles: smp.len(),
        steps,
        particle_steps_per_second: (smp.len() * steps) as f64 / wall,
        wall_time_s: wall,
    })
}

/// Hertz's rigid sphere of `mass` (kg) and `radius` (m) hitting an elastic half-space of
/// effective modulus `e_star` (Pa) at normal speed `vn` (m/s): (contact time s, peak
/// force N), physics.md §4.1.
pub fn hertz(e_star: f64, mass: f64, radius: f64, vn: f64) -> (f64, f64) {
    let dmax = (15.0 * mass * vn * vn / (16.0 * e_star * radius.sqrt())).powf(0.4);
    (
        2.943 * dmax / vn.max(1e-12),
        4.0 / 3.0 * e_star * radius.sqrt() * dmax.powf(1.5),
    )
}

/// What following one sphere from its first touch to its rebound gave.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Followed {
    /// Time in contact, s.
    pub contact_time: f64,
    /// Largest contact force (step average), N.
    pub peak_force: f64,
    /// Steps taken.
    pub steps: usize,
    /// Particles removed by damage.
    pub removed: usize,
    /// Energy taken by the numerical dissipation, J.
    pub dissipated: f64,
    /// Energy absorbed by the damping layer, J.
    pub damped: f64,
    /// Energy taken by the contact friction, J.
    pub friction: f64,
}

/// Steps `smp` and `sphere` until the sphere has touched and moves away from the surface
/// with no particle in contact, or has slid off the sample: out of contact with its centre
/// past `footprint` (m) from the axis in x or y (a grazing sphere skims the surface and
/// leaves through the side; its velocity then is its rebound). Errors: [`SolidError::NoRebound`] past `time_limit` (s),
/// [`SolidError::Cancelled`] when `cancel` says so (asked every step), and whatever
/// the step reports.
pub fn follow(
    run: &Impact,
    smp: &mut Sample,
    sphere: &mut Sphere,
    footprint: f64,
    time_limit: f64,
    cancel: &dyn Fn() -> bool,
) -> Result<Followed, SolidError> {
    let mut out = Followed {
        contact_time: 0.0,
        peak_force: 0.0,
        steps: 0,
        removed: 0,
        dissipated: 0.0,
        damped: 0.0,
        friction: 0.0,
    };
    let (mut time, mut touched) = (0.0, false);
    loop {
        if cancel() {
            return Err(SolidError::Cancelled);
        }
        let rep = run.step(smp, sphere)?;
        time += rep.dt;
        out.steps += 1;
        out.removed += rep.removed;
        out.dissipated += rep.dissipated;
        out.damped += rep.damped;
        out.friction += rep.friction;
        out.peak_force = out.peak_force.max(norm(rep.force));
        if rep.contacts > 0 {
            touched = true;
            out.contact_time += rep.dt;
        } else if touched
            && (sphere.velocity[2] > 0.0
                || sphere.centre[0].abs().max(sphere.centre[1].abs()) > footprint)
        {
            return Ok(out);
        }
        if time > time_limit {
            return Err(SolidError::NoRebound {
                time,
                limit: if touched {
                    "forty Hertz contact times"
                } else {
                    "forty Hertz contact times, and it never touched"
                },
            });
        }
    }
}

/// A sphere of `radius` (m) and `mass` (kg) moving with `velocity` (m/s, downwards),
/// placed where its straight path through the vertical line over `point` (x, y, m)
/// first touches a particle of `smp` (contact radius `particle_radius` × spacing),
/// just short of touching: the launch of every impact of a campaign, on whatever the
/// surface has become.
pub fn launch(
    smp: &Sample,
    particle_radius: f64,
    point: [f64; 2],
    radius: f64,
    mass: f64,
    velocity: V3,
) -> Sphere {
    let speed = norm(velocity);
    let d = scale(velocity, 1.0 / speed.max(f64::MIN_POSITIVE));
    let reach = radius + particle_radius * smp.dx;
    let top = smp.x.iter().map(|x| x[2]).fold(f64::NEG_INFINITY, f64::max);
    // The line through the point over `point` where the sphere would touch the highest
    // particle were it right under it; coming from t = −∞ (high above), the first
    // particle entered (the earlier root of |c0 + d t − x|² = reach², over all t) is
    // the touch, wherever the surface has sunk or piled up.
    let c0 = [point[0], point[1], top + reach];
    let t = smp
        .x
        .iter()
        .filter_map(|x| {
            let w = sub(c0, *x);
            let b = dot(d, w);
            let disc = b * b - (dot(w, w) - reach * reach);
            (disc >= 0.0).then(|| -b - disc.sqrt())
        })
        .fold(f64::INFINITY, f64::min);
    let t = if t.is_finite() { t } else { 0.0 };
    Sphere {
        centre: add(c0, scale(d, t - 1e-6 * smp.dx)),
        velocity,
        radius,
        mass,
        omega: [0.0; 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::MaterialCard;

    fn elastic(resolution: f64) -> SingleImpact {
        // physics.md §4.1 with a rigid sphere: 100 µm quartz on copper, here at 150 m/s
        // so that δ/R = 0.077 and the contact spans several particles.
        single(
            &ImpactCondition {
                speed: 150.0,
                angle: 90.0,
                diameter: 1e-4,
            },
            &SedimentCard::builtin("silica").unwrap(),
            resolution,
            &SolidModel::elastic(&MaterialCard::builtin("copper-c1020").unwrap()),
            Numerics::default(),
            ContactLaw::rigid(
                &MaterialCard::builtin("copper-c1020").unwrap(),
                &SedimentCard::builtin("silica").unwrap(),
            ),
        )
        .unwrap()
    }

    #[test]
    fn an_elastic_impact_at_8_particles_per_diameter_against_hertz() {
        // The current accuracy at 8 particles per diameter (README: the resolution
        // study): contact time within 15 % of Hertz, peak force within 20 %, a rebound
        // (0.45 < e < 1), and an energy budget that closes within 0.5 % (the stress force
        // is the adjoint of the gradient; the friction of the radial slip counted: 1.0007
        // measured, 1.038 with the earlier regularised friction, whose stick overshot).
        let r = elastic(8.0);
        assert!(
            (r.contact_time / r.hertz_contact_time - 1.0).abs() < 0.15,
            "{r:?}"
        );
        assert!(
            (r.peak_force / r.hertz_peak_force - 1.0).abs() < 0.2,
            "{r:?}"
        );
        assert!(
            r.restitution_normal > 0.5 && r.restitution_normal < 1.0,
            "{r:?}"
        );
        assert!((r.energy.total() - 1.0).abs() < 0.005, "{:?}", r.energy);
        assert_eq!((r.eroded_mass, r.energy.plastic), (0.0, 0.0));
    }

    #[test]
    fn a_launched_sphere_is_just_short_of_its_first_touch() {
        // Normal and oblique paths over a lattice point and between points, on a flat
        // surface and on one with a particle pushed down: the nearest particle is at the
        // reach plus at most 1e-6 spacing, none closer.
        let t = MaterialCard::builtin("copper-c1020").unwrap();
        let model = SolidModel::elastic(&t);
        let (mut smp, _) = impact_sample(&model, &Numerics::default(), 50e-6, 4.0, 0.0).unwrap();
        let r = 50e-6;
        let reach = r + 0.5 * smp.dx;
        let check = |smp: &Sample, point: [f64; 2], v: V3| {
            let sp = launch(smp, 0.5, point, r, 1e-9, v);
            let gap = smp
                .x
                .iter()
                .map(|x| norm(sub(sp.centre, *x)) - reach)
                .fold(f64::INFINITY, f64::min);
            assert!(
                gap > 0.0 && gap <= 1.01e-6 * smp.dx,
                "{point:?} {v:?}: {gap:e}"
            );
            sp
        };
        for v in [[0.0, 0.0, -10.0], [17.3, 0.0, -10.0], [99.0, 0.0, -1.7]] {
            for point in [[0.0, 0.0], [3.1e-6, -7.7e-6], [20e-6, 11e-6]] {
                check(&smp, point, v);
            }
        }
        // Push the four surface particles around the axis down: a normal sphere now goes
        // lower.
        let flat = check(&smp, [0.0, 0.0], [0.0, 0.0, -10.0]).centre[2];
        for x in smp.x.iter_mut() {
            if x[0].hypot(x[1]) < 0.75 * smp.dx && x[2] > -smp.dx {
                x[2] -= 0.3 * smp.dx;
            }
        }
        let dented = check(&smp, [0.0, 0.0], [0.0, 0.0, -10.0]).centre[2];
        assert!(dented < flat);
    }

    #[test]
    fn a_coarsened_sample_gives_the_uniform_ones_impact_with_a_third_of_the_particles() {
        // Particles twice as coarse outside a fine box one sphere radius wide and deep
        // (README: the savings): the elastic impact's contact time, peak force and
        // restitution within 2 %, the plastic one's (100 m/s) restitution within 10 % and
        // its crater within 5 %, with fewer than a third of the particles.
        let (t, s) = (
            MaterialCard::builtin("copper-c1020").unwrap(),
            SedimentCard::builtin("silica").unwrap(),
        );
        let run = |v: f64, model: SolidModel, coarsening: usize| {
            single(
                &ImpactCondition {
                    speed: v,
                    angle: 90.0,
                    diameter: 1e-4,
                },
                &s,
                8.0,
                &model,
                Numerics {
                    coarsening,
                    ..Numerics::default()
                },
                ContactLaw::rigid(&t, &s),
            )
            .unwrap()
        };
        let near = |a: f64, b: f64, tol: f64| (a / b - 1.0).abs() < tol;
        let (u, c) = (
            run(150.0, SolidModel::elastic(&t), 1),
            run(150.0, SolidModel::elastic(&t), 2),
        );
        assert!(
            3 * c.particles < u.particles,
            "{} {}",
            c.particles,
            u.particles
        );
        assert!(near(c.contact_time, u.contact_time, 0.02), "{c:?} {u:?}");
        assert!(near(c.peak_force, u.peak_force, 0.02), "{c:?} {u:?}");
        assert!(near(c.restitution_normal, u.restitution_normal, 0.02));
        let (u, c) = (
            run(100.0, SolidModel::of(&t), 1),
            run(100.0, SolidModel::of(&t), 2),
        );
        assert!(
            near(c.restitution_normal, u.restitution_normal, 0.1),
            "{c:?} {u:?}"
        );
        assert!(near(c.crater_depth, u.crater_depth, 0.05), "{c:?} {u:?}");
    }

    #[test]
    fn a_plastic_impact_loses_more_the_faster_it_comes() {
        // Copper with Johnson-Cook strength at 10 and 50 m/s (8 particles per diameter):
        // the restitution falls with speed (Thornton: e ∝ v^-1/4 above yield), the
        // 50 m/s one inside the 0.15–0.4 band of physics.md §4.2 (widened below to what
        // this resolution gives), a permanent crater that deepens with speed, plastic
        // work done, nothing eroded by a single impact.
        let run = |v: f64| {
            let target = MaterialCard::builtin("copper-c1020").unwrap();
            single(
                &ImpactCondition {
                    speed: v,
                    angle: 90.0,
                    diameter: 1e-4,
                },
                &SedimentCard::builtin("silica").unwrap(),
                8.0,
                &SolidModel::of(&target),
                Numerics::default(),
                ContactLaw::rigid(&target, &SedimentCard::builtin("silica").unwrap()),
            )
            .unwrap()
        };
        let (slow, fast) = (run(10.0), run(50.0));
        assert!(
            slow.restitution_normal > fast.restitution_normal,
            "{slow:?} {fast:?}"
        );
        assert!((0.15..0.4).contains(&fast.restitution_normal), "{fast:?}");
        assert!(fast.crater_depth > 4.0 * slow.crater_depth && fast.crater_depth > 5e-7);
        assert!(
            fast.energy.plastic > 0.2 && fast.eroded_mass == 0.0,
            "{:?}",
            fast.energy
        );
        // The energy budget, plastic work and friction included, closes within 3 %
        // (README: the elastic–plastic table; the rest is the small-strain estimate of
        // the elastic energy).
        for r in [&slow, &fast] {
            assert!((r.energy.total() - 1.0).abs() < 0.03, "{:?}", r.energy);
        }
    }

    #[test]
    fn friction_heats_the_solid_by_its_share_of_the_friction_work() {
        // An oblique (30°, 100 m/s) sliding impact on an elastic copper that heats (no
        // yield, so all its heat is friction's): the heat in the solid, Σ m c_p ΔT, is
        // η (eq. 15, 0.90 for quartz on copper) of the friction work to 1e-9, the friction
        // takes a real share of the energy, and the budget with it closes within 2 %.
        let (t, s) = (
            MaterialCard::builtin("copper-c1020").unwrap(),
            SedimentCard::builtin("silica").unwrap(),
        );
        let model = SolidModel {
            heating: Some(t.thermal.taylor_quinney),
            ..SolidModel::elastic(&t)
        };
        let contact = ContactLaw::rigid(&t, &s);
        assert!((contact.heat_share - 0.9035).abs() < 1e-3, "{contact:?}");
        let cond = ImpactCondition {
            speed: 100.0,
            angle: 30.0,
            diameter: 1e-4,
        };
        let (mut smp, footprint) =
            impact_sample(&model, &Numerics::default(), 5e-5, 6.0, 0.0).unwrap();
        let mass = s.density * std::f64::consts::FRAC_PI_6 * 1e-12;
        let (sa, ca) = 30f64.to_radians().sin_cos();
        let velocity = [cond.speed * ca, 0.0, -cond.speed * sa];
        let mut sphere = launch(&smp, 0.5, [0.0, 0.0], 5e-5, mass, velocity);
        let run = Impact {
            model: &model,
            numerics: Numerics::default(),
            contact,
        };
        let out = follow(&run, &mut smp, &mut sphere, footprint, 1e-6, &|| false).unwrap();
        let heat: f64 = smp
            .mass
            .iter()
            .zip(&smp.temperature)
            .map(|(m, t)| m * model.eos.cp * (t - model.eos.t0))
            .sum();
        let e0 = 0.5 * mass * cond.speed * cond.speed;
        assert!(out.friction > 0.05 * e0, "{} of {e0}", out.friction);
        assert!(
            (heat / (contact.heat_share * out.friction) - 1.0).abs() < 1e-9,
            "{heat} against {}",
            contact.heat_share * out.friction
        );
        let r = single(&cond, &s, 6.0, &model, Numerics::default(), contact).unwrap();
        assert!((r.energy.total() - 1.0).abs() < 0.02, "{:?}", r.energy);
        assert!(r.max_temperature > model.eos.t0 + 1.0, "{r:?}");
    }

    #[test]
    fn elastic_impacts_radiate_more_the_faster_they_come() {
        // Hunter's wave radiation (README: the elastic restitution study): the energy the
        // rebounding sphere leaves in the solid's waves (kinetic, elastic and absorbed by
        // the damping layer), at 16 particles per diameter, grows from 50 to 150 m/s as
        // v^(3/5) within 20 % (measured 1.75 against 3^0.6 = 1.93; 1.95 at 24 per
        // diameter), and the restitution falls with it.
        let run = |v: f64| {
            let target = MaterialCard::builtin("copper-c1020").unwrap();
            let sediment = SedimentCard::builtin("silica").unwrap();
            single(
                &ImpactCondition {
                    speed: v,
                    angle: 90.0,
                    diameter: 1e-4,
                },
                &sediment,
                16.0,
                &SolidModel::elastic(&target),
                Numerics::default(),
                ContactLaw::rigid(&target, &sediment),
            )
            .unwrap()
        };
        let waves =
            |r: &SingleImpact| r.energy.solid_kinetic + r.energy.solid_elastic + r.energy.damped;
        let (slow, fast) = (run(50.0), run(150.0));
        let ratio = waves(&fast) / waves(&slow);
        assert!((ratio / 3f64.powf(0.6) - 1.0).abs() < 0.2, "{ratio}");
        assert!(slow.restitution_normal > fast.restitution_normal + 0.05);
    }
}
