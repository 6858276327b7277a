//! Hertz penalty contact with static–kinetic Coulomb friction (physics.md §4.1, §6.6), for
//! a grain against a wall (particle or plane) or another grain. Translational only (the
//! grains carry no spin).
//!
//! * normal: F_n = (4/3) E* R*^{1/2} δ^{3/2} along n (no damping: the energy an impact
//!   loses is the closure's business, not the penalty's);
//! * tangential: a spring on the accumulated tangential displacement ξ with Mindlin
//!   stiffness k_t = 8 G* (R* δ)^{1/2}; at rest it sticks while |k_t ξ| ≤ µ_s F_n, otherwise
//!   it slips with |F_t| = µ_k F_n against the tangential relative velocity and ξ is reset
//!   to the slip limit; a slipping contact stays kinetic until the spring force falls
//!   under µ_k F_n (without that hysteresis a step-level stick–slip raises the mean
//!   friction towards µ_s).
//!
//! The contact must be resolved in time: [`Hertz::contact_time`] (≈ 0.2 µs for 100 µm
//! quartz on copper at 10 m/s) sets the sub-step while a contact lasts.

use super::forces::norm;

/// A contact law for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    /// Effective modulus E*, Pa.
    pub e_star: f64,
    /// Effective shear modulus G*, Pa.
    pub g_star: f64,
    /// Effective radius R*, m.
    pub r_star: f64,
    /// Static friction coefficient, dimensionless.
    pub mu_static: f64,
    /// Kinetic friction coefficient, dimensionless.
    pub mu_kinetic: f64,
}

/// The tangential spring of one contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Spring {
    /// Accumulated tangential displacement, m.
    pub xi: [f64; 3],
    /// Whether the contact slipped at the last evaluation.
    pub slipping: bool,
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl Hertz {
    /// A law from the two materials' (E, ν) pairs (Pa, dimensionless), the effective radius
    /// (m; the grain's radius against a flat) and friction coefficients.
    pub fn new(
        e1: f64,
        nu1: f64,
        e2: f64,
        nu2: f64,
        r_star: f64,
        mu_static: f64,
        mu_kinetic: f64,
    ) -> Self {
        let e_star = 1.0 / ((1.0 - nu1 * nu1) / e1 + (1.0 - nu2 * nu2) / e2);
        let (g1, g2) = (e1 / (2.0 * (1.0 + nu1)), e2 / (2.0 * (1.0 + nu2)));
        let g_star = 1.0 / ((2.0 - nu1) / g1 + (2.0 - nu2) / g2);
        Self {
            e_star,
            g_star,
            r_star,
            mu_static,
            mu_kinetic,
        }
    }

    /// Normal force magnitude at overlap `delta` (m), N.
    pub fn normal_force(&self, delta: f64) -> f64 {
        if delta <= 0.0 {
            0.0
        } else {
            4.0 / 3.0 * self.e_star * self.r_star.sqrt() * delta.powf(1.5)
        }
    }

    /// Hertz contact time of a mass `m` (kg) arriving at normal speed `v` (m/s), s.
    pub fn contact_time(&self, m: f64, v: f64) -> f64 {
        2.868 * (m * m / (self.r_star * self.e_star * self.e_star * v.max(1e-9))).powf(0.2)
    }

    /// The contact force on the grain (N) at overlap `delta` (m) with unit normal `n`
    /// (pointing from the wall or the other grain towards this grain), relative velocity
    /// `v_rel` (this grain minus the other, m/s), over a step `dt` (s) that updates the
    /// tangential spring.
    pub fn force(
        &self,
        delta: f64,
        n: [f64; 3],
        v_rel: [f64; 3],
        spring: &mut Spring,
        dt: f64,
    ) -> [f64; 3] {
        if delta <= 0.0 {
            *spring = Spring::default();
            return [0.0; 3];
        }
        let fn_ = self.normal_force(delta);
        let vn = dot(v_rel, n);
        let vt = [
            v_rel[0] - vn * n[0],
            v_rel[1] - vn * n[1],
            v_rel[2] - vn * n[2],
        ];
        // Keep ξ in the tangent plane, then accumulate.
        let xn = dot(spring.xi, n);
        for i in 0..3 {
            spring.xi[i] += vt[i] * dt - xn * n[i];
        }
        let kt = 8.0 * self.g_star * (self.r_star * delta).sqrt();
        let mut ft = spring.xi.map(|x| -kt * x);
        let ft_mag = norm(ft);
        // A contact already slipping stays kinetic until the spring force falls back
        // under the kinetic limit (the motion stopped or reversed); one at rest needs the
        // static limit to start slipping.
        let limit = if spring.slipping {
            self.mu_kinetic
        } else {
            self.mu_static
        };
        spring.slipping = ft_mag > limit * fn_;
        if spring.slipping {
            let vt_mag = norm(vt);
            let dir = if vt_mag > 0.0 {
                vt.map(|v| -v / vt_mag)
            } else {
                ft.map(|f| f / ft_mag)
            };
            let slip = self.mu_kinetic * fn_;
            ft = dir.map(|d| slip * d);
            spring.xi = ft.map(|f| -f / kt);
        }
        [fn_ * n[0] + ft[0], fn_ * n[1] + ft[1], fn_ * n[2] + ft[2]]
    }
}

impl Hertz {
    /// The quasi-static limit of the contact for a grain *resting* on a wall, for flow steps
    /// far longer than the contact's own time (t_c ≈ 10–100 ns against Δt ≈ µs): within one
    /// step the penalty spring settles, so its normal impulse is exactly the momentum that
    /// would have carried the grain into the wall (`dvn`, the penetrating normal velocity the
    /// step produced, m/s, per unit mass), and the tangential spring either holds the grain
    /// (stick) or slips at the kinetic limit. `moving` says whether the grain was sliding at
    /// the start of the step (kinetic limit) or at rest (static limit to break loose);
    /// `ut` is the tangential velocity the step produced without the contact (m/s). Returns
    /// the tangential velocity after the contact's friction impulse.
    ///
    /// ```
    /// use macro_node::sediment::contact::Hertz;
    /// let law = Hertz::new(1e9, 0.3, 1e9, 0.3, 1e-4, 0.5, 0.4);
    /// // At rest, pushed tangentially by 0.04 m/s against a normal impulse of 0.1 m/s:
    /// // 0.04 ≤ µ_s 0.1, it sticks.
    /// assert_eq!(law.resting([0.04, 0.0], 0.1, false), [0.0, 0.0]);
    /// // Sliding at 0.1 m/s: braked by µ_k 0.1 = 0.04 m/s.
    /// let u = law.resting([0.1, 0.0], 0.1, true);
    /// assert!((u[0] - 0.06).abs() < 1e-15);
    /// ```
    pub fn resting(&self, ut: [f64; 2], dvn: f64, moving: bool) -> [f64; 2] {
        let mag = ut[0].hypot(ut[1]);
        let dvn = dvn.max(0.0);
        if !moving && mag <= self.mu_static * dvn {
            return [0.0, 0.0];
        }
        let brake = self.mu_kinetic * dvn;
        if mag <= brake {
            [0.0, 0.0]
        } else {
            let k = 1.0 - brake / mag;
            [ut[0] * k, ut[1] * k]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Velocity Verlet of a grain of mass `m` on the plane z = 0 under `g` (m/s² along −z).
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        law: &Hertz,
        m: f64,
        r: f64,
        x: &mut [f64; 3],
        u: &mut [f64; 3],
        g: f64,
        dt: f64,
        steps: usize,
    ) -> (f64, bool) {
        let mut spring = Spring::default();
        let force = |x: &[f64; 3], u: &[f64; 3], s: &mut Spring| {
            let mut f = law.force(r - x[2], [0.0, 0.0, 1.0], *u, s, dt);
            f[2] -= m * g;
            f
        };
        let mut f = force(x, u, &mut spring);
        let mut contact_time = 0.0;
        let mut touched = false;
        for _ in 0..steps {
            for i in 0..3 {
                u[i] += 0.5 * dt * f[i] / m;
                x[i] += dt * u[i];
            }
            f = force(x, u, &mut spring);
            for i in 0..3 {
                u[i] += 0.5 * dt * f[i] / m;
            }
            if x[2] < r {
                contact_time += dt;
                touched = true;
            } else if touched && g == 0.0 {
                break;
            }
        }
        (contact_time, spring.slipping)
    }

    #[test]
    fn an_elastic_bounce_conserves_energy_and_lasts_the_hertz_time() {
        // physics.md §4.1 reference: 100 µm quartz on copper at 10 m/s, E* = 57.4 GPa,
        // t_c = 187 ns.
        let law = Hertz::new(124e9, 0.34, 94.5e9, 0.17, 50e-6, 0.5, 0.4);
        assert!((law.e_star / 57.4e9 - 1.0).abs() < 5e-3, "{}", law.e_star);
        let m = 2650.0 * std::f64::consts::FRAC_PI_6 * 1e-12;
        let tc = law.contact_time(m, 10.0);
        assert!((tc / 187e-9 - 1.0).abs() < 0.01, "{tc}");
        let (mut x, mut u) = ([0.0, 0.0, 50e-6], [0.0, 0.0, -10.0]);
        let (contact, _) = simulate(&law, m, 50e-6, &mut x, &mut u, 0.0, tc / 400.0, 4000);
        // Energy conserved within 1e-4, contact time within 1 %.
        assert!((u[2] / 10.0 - 1.0).abs() < 1e-4, "rebound {}", u[2]);
        assert!((contact / tc - 1.0).abs() < 0.01, "{contact} vs {tc}");
    }

    #[test]
    fn a_friction_only_slide_stops_where_coulomb_says_and_then_sticks() {
        // A soft pair (so the test resolves the contact in few steps) resting at its
        // equilibrium overlap under gravity, launched at 0.1 m/s along x: kinetic
        // friction stops it after v0² / (2 µ_k g); the static law then holds it.
        let (mu_s, mu_k, g, r) = (0.5, 0.4, 9.81, 1e-3);
        let law = Hertz::new(1e6, 0.3, 1e6, 0.3, r, mu_s, mu_k);
        let m = 2650.0 * std::f64::consts::FRAC_PI_6 * (2.0 * r).powi(3);
        let delta_eq = (m * g / (4.0 / 3.0 * law.e_star * r.sqrt())).powf(2.0 / 3.0);
        let (mut x, mut u) = ([0.0, 0.0, r - delta_eq], [0.1, 0.0, 0.0]);
        let t_stop = 0.1 / (mu_k * g);
        let dt = 2e-6;
        simulate(
            &law,
            m,
            r,
            &mut x,
            &mut u,
            g,
            dt,
            (2.0 * t_stop / dt) as usize,
        );
        let want = 0.1 * 0.1 / (2.0 * mu_k * g);
        assert!((x[0] / want - 1.0).abs() < 0.02, "{} vs {want}", x[0]);
        // Then it stays: only the (undamped) tangential spring's µm-scale oscillation.
        let stopped = x[0];
        let (_, slipping) = simulate(&law, m, r, &mut x, &mut u, g, dt, (t_stop / dt) as usize);
        assert!(
            (x[0] - stopped).abs() < 1e-5 && !slipping,
            "{} vs {stopped}",
            x[0]
        );
    }

    #[test]
    fn no_overlap_no_force() {
        let law = Hertz::new(1e9, 0.3, 1e9, 0.3, 1e-4, 0.5, 0.4);
        let mut s = Spring {
            xi: [1e-6, 0.0, 0.0],
            slipping: true,
        };
        assert_eq!(
            law.force(-1e-9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], &mut s, 1e-6),
            [0.0; 3]
        );
        assert_eq!(s, Spring::default());
    }
}
