//! Liou's AUSM+ interface flux (J. Comput. Phys. 129 (1996) 364; physics.md §7.4) for the
//! isothermal, weakly compressible equations (no energy row), with the interface moving at
//! `w` (ALE, Luo, Baum & Löhner 2004: the convected part uses (u − w)·n, the pressure part
//! does not change).
//!
//! With a½ = ½(a_L + a_R) and M_L,R = (u_L,R − w)·n / a½:
//!
//! * M±(M) = ½(M ± |M|) for |M| ≥ 1, ±¼(M ± 1)² ± β(M² − 1)² otherwise, β = 1/8;
//! * P±(M) = ½(1 ± sign M) for |M| ≥ 1, ¼(M ± 1)²(2 ∓ M) ± αM(M² − 1)² otherwise, α = 3/16;
//! * m½ = M⁺(M_L) + M⁻(M_R), p½ = P⁺(M_L) p_L + P⁻(M_R) p_R;
//! * mass flux a½ [m½⁺ ρ_L + m½⁻ ρ_R], momentum flux a½ [m½⁺ ρ_L u_L + m½⁻ ρ_R u_R] + p½ n,
//!   m½± = ½(m½ ± |m½|).
//!
//! For equal states it is the exact flux ρ(u − w)·n, ρu (u − w)·n + p n.
//!
//! ```
//! use fluid::ausm_plus::{State, flux};
//! // Water at rest on both sides at 1 and 3 kPa: no mass flux, the mean pressure.
//! let l = State { rho: 1000.0, u: [0.0, 0.0], p: 1e3, a: 100.0 };
//! let r = State { p: 3e3, ..l };
//! let f = flux(&l, &r, [1.0, 0.0], [0.0, 0.0]);
//! assert_eq!(f.mass, 0.0);
//! assert!((f.momentum[0] - 2e3).abs() < 1e-9);
//! ```

/// One side of an interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const D: usize> {
    /// Density, kg/m³.
    pub rho: f64,
    /// Velocity, m/s.
    pub u: [f64; D],
    /// Pressure, Pa.
    pub p: f64,
    /// Speed of sound, m/s.
    pub a: f64,
}

/// Flux per unit interface area.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Flux<const D: usize> {
    /// Mass, kg/(m² s).
    pub mass: f64,
    /// Momentum, Pa.
    pub momentum: [f64; D],
}

const ALPHA: f64 = 3.0 / 16.0;
const BETA: f64 = 1.0 / 8.0;

fn m_plus(m: f64) -> f64 {
    if m.abs() >= 1.0 {
        0.5 * (m + m.abs())
    } else {
        0.25 * (m + 1.0).powi(2) + BETA * (m * m - 1.0).powi(2)
    }
}

fn m_minus(m: f64) -> f64 {
    if m.abs() >= 1.0 {
        0.5 * (m - m.abs())
    } else {
        -0.25 * (m - 1.0).powi(2) - BETA * (m * m - 1.0).powi(2)
    }
}

fn p_plus(m: f64, alpha: f64) -> f64 {
    if m.abs() >= 1.0 {
        if m > 0.0 { 1.0 } else { 0.0 }
    } else {
        0.25 * (m + 1.0).powi(2) * (2.0 - m) + alpha * m * (m * m - 1.0).powi(2)
    }
}

fn p_minus(m: f64, alpha: f64) -> f64 {
    if m.abs() >= 1.0 {
        if m < 0.0 { 1.0 } else { 0.0 }
    } else {
        0.25 * (m - 1.0).powi(2) * (2.0 + m) - alpha * m * (m * m - 1.0).powi(2)
    }
}

fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The AUSM+ flux from `l` to `r` through an interface of unit normal `n` (pointing from
/// `l` to `r`) moving at `w` (m/s).
pub fn flux<const D: usize>(l: &State<D>, r: &State<D>, n: [f64; D], w: [f64; D]) -> Flux<D> {
    flux_with(l, r, n, w, Diffusion::NONE)
}

/// AUSM+-up's low-Mach terms (Liou, J. Comput. Phys. 214 (2006) 137, without
/// preconditioning, f_a = 1): a pressure diffusion in the mass flux,
/// M_p = −K_p max(1 − M̄², 0)(p_R − p_L)/(ρ½ a½²), and a velocity diffusion in the
/// pressure, p_u = −K_u P⁺(M_L) P⁻(M_R)(ρ_L + ρ_R) a½ (u_R − u_L)·n, with M̄² the mean of
/// M_L² and M_R² and ρ½ the mean density. AUSM+ itself is central at the Mach numbers of
/// a weakly compressible fluid (M ≈ 10⁻⁴ in a tank at rest) and damps no acoustic mode.
pub const K_P: f64 = 0.25;
/// AUSM+-up's velocity-diffusion coefficient (see [`K_P`]).
pub const K_U: f64 = 0.75;

/// AUSM+-up: [`flux`] with the low-Mach terms of [`K_P`] and [`K_U`]. The pressure
/// diffusion acts on p_R − p_L − `hydrostatic` (Pa; ρ½ g·(x_R − x_L) under gravity), so a
/// fluid at rest in hydrostatic balance has no mass flux (well balanced).
///
/// `mach_ref` (0–1] is Liou's reference Mach number M_∞ of the all-speed scaling: with
/// M_o² = min(1, max(M̄², M_∞²)) and f_a = M_o(2 − M_o), the velocity diffusion is
/// multiplied by f_a, the pressure diffusion divided by it, and α = (3/16)(−4 + 5f_a²).
/// 1 leaves the scheme unscaled (f_a = 1, α = 3/16).
pub fn flux_up<const D: usize>(
    l: &State<D>,
    r: &State<D>,
    n: [f64; D],
    w: [f64; D],
    hydrostatic: f64,
    mach_ref: f64,
) -> Flux<D> {
    flux_up_with(l, r, n, w, hydrostatic, mach_ref, K_U)
}

/// [`flux_up`] with the velocity-diffusion coefficient `ku` in place of [`K_U`] (0: no
/// velocity diffusion).
pub fn flux_up_with<const D: usize>(
    l: &State<D>,
    r: &State<D>,
    n: [f64; D],
    w: [f64; D],
    hydrostatic: f64,
    mach_ref: f64,
    ku: f64,
) -> Flux<D> {
    flux_up_jump(l, r, n, w, hydrostatic, mach_ref, ku, None)
}

/// A reconstructed velocity jump (m/s) limited by the raw one, `raw` = (u_R − u_L)·n:
/// minmod — none where the two differ in sign, else the smaller (a reconstruction across
/// a curved profile can turn the jump against the velocities' own difference, and the
/// velocity diffusion then carries momentum up the gradient).
pub fn limited_jump(jump: f64, raw: f64) -> f64 {
    if jump * raw <= 0.0 {
        0.0
    } else {
        jump.signum() * jump.abs().min(raw.abs())
    }
}

/// [`flux_up_with`] whose velocity diffusion acts on `jump` (m/s; none: the states'
/// (u_R − u_L)·n): the jump of the velocities reconstructed to the interface from each
/// side's gradient, which vanishes for a linear field, so that the diffusion damps the
/// particle-scale noise it is there for and not a smooth shear (on a face oblique to a
/// shear flow the raw jump is the shear's, and K_u f_a a h its viscosity).
#[allow(clippy::too_many_arguments)]
pub fn flux_up_jump<const D: usize>(
    l: &State<D>,
    r: &State<D>,
    n: [f64; D],
    w: [f64; D],
    hydrostatic: f64,
    mach_ref: f64,
    ku: f64,
    jump: Option<f64>,
) -> Flux<D> {
    flux_with(
        l,
        r,
        n,
        w,
        Diffusion {
            kp: K_P,
            ku,
            hydrostatic,
            mach_ref,
            jump,
        },
    )
}

/// AUSM+-up's low-Mach terms: coefficients, the hydrostatic part left out of the pressure
/// diffusion (Pa) and the reference Mach number.
#[derive(Clone, Copy)]
struct Diffusion {
    kp: f64,
    ku: f64,
    hydrostatic: f64,
    mach_ref: f64,
    /// The normal velocity jump the velocity diffusion acts on (none: the states').
    jump: Option<f64>,
}

impl Diffusion {
    /// Plain AUSM+.
    const NONE: Self = Self {
        kp: 0.0,
        ku: 0.0,
        hydrostatic: 0.0,
        mach_ref: 1.0,
        jump: None,
    };
}

fn flux_with<const D: usize>(
    l: &State<D>,
    r: &State<D>,
    n: [f64; D],
    w: [f64; D],
    d: Diffusion,
) -> Flux<D> {
    let Diffusion {
        kp,
        ku,
        hydrostatic,
        mach_ref,
        jump,
    } = d;
    let a = 0.5 * (l.a + r.a);
    let ml = (dot(&l.u, &n) - dot(&w, &n)) / a;
    let mr = (dot(&r.u, &n) - dot(&w, &n)) / a;
    let mean_m2 = 0.5 * (ml * ml + mr * mr);
    let (fa, alpha) = if mach_ref >= 1.0 {
        (1.0, ALPHA)
    } else {
        let mo = mean_m2.max(mach_ref * mach_ref).min(1.0).sqrt();
        let fa = mo * (2.0 - mo);
        (fa, 3.0 / 16.0 * (-4.0 + 5.0 * fa * fa))
    };
    let rho = 0.5 * (l.rho + r.rho);
    let mp = -kp / fa * (1.0 - mean_m2).max(0.0) * (r.p - l.p - hydrostatic) / (rho * a * a);
    let m = m_plus(ml) + m_minus(mr) + mp;
    let (pl, pr) = (p_plus(ml, alpha), p_minus(mr, alpha));
    let du = jump.unwrap_or((mr - ml) * a);
    let pu = -ku * pl * pr * (l.rho + r.rho) * fa * a * du;
    let p = pl * l.p + pr * r.p + pu;
    let (up, down) = (0.5 * (m + m.abs()) * a, 0.5 * (m - m.abs()) * a);
    Flux {
        mass: up * l.rho + down * r.rho,
        momentum: std::array::from_fn(|d| up * l.rho * l.u[d] + down * r.rho * r.u[d] + p * n[d]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(rho: f64, u: [f64; 2], p: f64) -> State<2> {
        State { rho, u, p, a: 50.0 }
    }

    #[test]
    fn equal_states_give_the_exact_flux_moving_or_not() {
        let n = [0.6, 0.8];
        for (u, w) in [
            ([3.0, -2.0], [0.0, 0.0]),
            ([3.0, -2.0], [1.0, 4.0]),
            ([80.0, 0.0], [0.0, 0.0]),
        ] {
            let s = state(1001.0, u, 2.5e3);
            let f = flux(&s, &s, n, w);
            let un = dot(&u, &n) - dot(&w, &n);
            assert!(
                (f.mass - s.rho * un).abs() < 1e-9 * s.rho * 80.0,
                "{u:?} {w:?}: {f:?}"
            );
            for d in 0..2 {
                let exact = s.rho * u[d] * un + s.p * n[d];
                assert!(
                    (f.momentum[d] - exact).abs() < 1e-9 * exact.abs().max(1.0),
                    "{u:?} {w:?}: {f:?}"
                );
            }
        }
    }

    #[test]
    fn the_flux_is_conservative_and_upwind_when_supersonic() {
        let (l, r) = (
            state(1000.0, [20.0, 5.0], 4e3),
            state(1003.0, [-7.0, 1.0], 9e3),
        );
        let n = [0.0, 1.0];
        let a = flux(&l, &r, n, [0.0, 0.0]);
        let b = flux(&r, &l, [0.0, -1.0], [0.0, 0.0]);
        assert!((a.mass + b.mass).abs() < 1e-9);
        for d in 0..2 {
            assert!((a.momentum[d] + b.momentum[d]).abs() < 1e-9);
        }
        // Both sides moving across at Mach 2: the left state alone.
        let (l, r) = (
            state(1000.0, [100.0, 0.0], 4e3),
            state(990.0, [100.0, 0.0], 1e3),
        );
        let f = flux(&l, &r, [1.0, 0.0], [0.0, 0.0]);
        assert!((f.mass - 1000.0 * 100.0).abs() < 1e-6);
        assert!((f.momentum[0] - (1000.0 * 100.0 * 100.0 + 4e3)).abs() < 1e-6);
    }

    #[test]
    fn ausm_plus_up_diffuses_pressure_but_not_a_hydrostatic_column() {
        // Two particles at rest, 1 mm apart vertically, pressures ρ g Δz = 9.79 Pa apart.
        let weight = 998.2 * 9.81 * 1e-3;
        let (l, r) = (
            state(998.2, [0.0, 0.0], 100.0 + weight),
            state(998.2, [0.0, 0.0], 100.0),
        );
        let n = [0.0, 1.0];
        assert_eq!(flux(&l, &r, n, [0.0; 2]).mass, 0.0);
        // Without the hydrostatic part, mass flows toward the lower pressure: upward.
        let f = flux_up(&l, &r, n, [0.0; 2], 0.0, 1.0);
        let want = K_P * weight / 50.0; // −K_p Δp/(ρ a²) · a · ρ
        assert!((f.mass - want).abs() < 1e-12, "{}", f.mass);
        // ρ g Δz = 998.2 · (−9.81) · 1e-3 = −9.79 Pa: in balance, no mass moves.
        let f = flux_up(&l, &r, n, [0.0; 2], 998.2 * -9.81 * 1e-3, 1.0);
        assert!(f.mass.abs() < 1e-4 * want, "{}", f.mass);
    }

    #[test]
    fn the_velocity_diffusion_acts_on_the_jump_it_is_given() {
        // The states' own jump gives AUSM+-up's flux; no jump leaves the pressure without
        // its velocity diffusion (a compression at zero pressure: none at all).
        let (l, r) = (
            state(1000.0, [0.5, 0.3], 0.0),
            state(1000.0, [-0.5, 0.3], 0.0),
        );
        let n = [1.0, 0.0];
        let up = flux_up_with(&l, &r, n, [0.0; 2], 0.0, 1.0, K_U);
        let same = flux_up_jump(&l, &r, n, [0.0; 2], 0.0, 1.0, K_U, Some(-1.0));
        assert!((up.momentum[0] - same.momentum[0]).abs() < 1e-9 * up.momentum[0].abs());
        assert!(up.momentum[0] > 0.0);
        let none = flux_up_jump(&l, &r, n, [0.0; 2], 0.0, 1.0, K_U, Some(0.0));
        let plain = flux_up_with(&l, &r, n, [0.0; 2], 0.0, 1.0, 0.0);
        assert_eq!(none, plain);
    }

    #[test]
    fn the_polynomials_split_mach_number_and_pressure() {
        // M⁺ + M⁻ = M and P⁺ + P⁻ = 1 for every M; both are continuous at |M| = 1.
        for k in -30..=30 {
            let m = k as f64 / 10.0;
            assert!((m_plus(m) + m_minus(m) - m).abs() < 1e-14, "M = {m}");
            assert!(
                (p_plus(m, ALPHA) + p_minus(m, ALPHA) - 1.0).abs() < 1e-14,
                "M = {m}"
            );
        }
        for m in [1.0 - 1e-12, -1.0 + 1e-12] {
            assert!((m_plus(m) - 0.5 * (m + m.abs())).abs() < 1e-9);
            assert!((p_plus(m, ALPHA) - if m > 0.0 { 1.0 } else { 0.0 }).abs() < 1e-9);
        }
    }

    #[test]
    fn the_low_mach_scaling_moves_diffusion_from_velocity_to_pressure() {
        // Equal states: the exact flux, scaled or not.
        let n = [0.6, 0.8];
        let s = state(1001.0, [3.0, -2.0], 2.5e3);
        for mach_ref in [1.0, 0.1, 0.01] {
            let f = flux_up(&s, &s, n, [0.0; 2], 0.0, mach_ref);
            let un = dot(&s.u, &n);
            assert!(
                (f.mass - s.rho * un).abs() < 1e-9 * s.rho,
                "{mach_ref}: {f:?}"
            );
        }
        // A compression at zero pressure: the pressure is the velocity diffusion alone,
        // p_u = −K_u P⁺P⁻ 2ρ f_a a (u_R − u_L)·n; M̄ = 0.01 < M_∞ = 0.1 (a = 50 m/s), so M_o = 0.1,
        // f_a = 0.19 and α = (3/16)(−4 + 5 · 0.19²).
        let (l, r) = (
            state(1000.0, [0.5, 0.0], 0.0),
            state(1000.0, [-0.5, 0.0], 0.0),
        );
        let pu = |mach_ref: f64| flux_up(&l, &r, [1.0, 0.0], [0.0; 2], 0.0, mach_ref).momentum[0];
        let (fa, alpha) = (0.19, 3.0 / 16.0 * (-4.0 + 5.0 * 0.19 * 0.19));
        let want = |fa: f64, alpha: f64| {
            K_U * p_plus(0.01, alpha) * p_minus(-0.01, alpha) * 2000.0 * fa * 50.0 * 1.0
        };
        assert!(
            (pu(1.0) - want(1.0, ALPHA)).abs() < 1e-9 * want(1.0, ALPHA),
            "{}",
            pu(1.0)
        );
        assert!(
            (pu(0.1) - want(fa, alpha)).abs() < 1e-9 * want(fa, alpha),
            "{}",
            pu(0.1)
        );
        assert!(pu(0.1) < 0.2 * pu(1.0));
        // A pressure jump at rest: the pressure diffusion grows by 1/f_a.
        let (l, r) = (state(1000.0, [0.0; 2], 2e3), state(1000.0, [0.0; 2], 1e3));
        let m = |mach_ref: f64| flux_up(&l, &r, [1.0, 0.0], [0.0; 2], 0.0, mach_ref).mass;
        assert!(
            (m(0.1) / m(1.0) - 1.0 / fa).abs() < 1e-9,
            "{}",
            m(0.1) / m(1.0)
        );
    }
}
