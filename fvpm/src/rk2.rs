//! Second-order explicit Runge–Kutta (Heun's method) with a stability-limited step
//! checked every step.
//!
//! y' = f(t, y): k1 = f(t, y), k2 = f(t + Δt, y + Δt k1), y ← y + Δt (k1 + k2)/2.
//! The step for a particle method carrying waves: Δt = CFL · min_i h_i / (c_i + |u_i|)
//! (kernel radius, sound speed, particle speed), see [`stable_step`].

/// Why a step was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A sound speed, particle speed or kernel radius is not finite (the solution blew
    /// up or the input is bad).
    #[error("particle {i}: wave speed or kernel radius not finite ({what})")]
    NonFinite {
        /// The particle.
        i: usize,
        /// Which quantity.
        what: &'static str,
    },
    /// The stable step fell below the floor the caller allows.
    #[error("stable step {dt:e} s below the floor {floor:e} s (particle {i})")]
    Collapsed {
        /// The stable step, s.
        dt: f64,
        /// The floor, s.
        floor: f64,
        /// The particle that limits it.
        i: usize,
    },
}

/// The largest stable step, s: `cfl` · min_i h_i / (c_i + |u_i|) over kernel radii `h`
/// (m), sound speeds `c` (m/s) and particle speeds `speed` (m/s), refused below `floor`
/// (s). With no wave speed anywhere the step is unlimited (infinite).
///
/// ```
/// use fvpm::rk2::stable_step;
/// // 10 µm kernels in copper (3940 m/s) moving at 100 m/s, CFL 0.5.
/// let dt = stable_step(&[1e-5], &[3940.0], &[100.0], 0.5, 0.0).unwrap();
/// assert!((dt - 0.5 * 1e-5 / 4040.0).abs() < 1e-20);
/// ```
pub fn stable_step(
    h: &[f64],
    c: &[f64],
    speed: &[f64],
    cfl: f64,
    floor: f64,
) -> Result<f64, StepError> {
    let mut best = (f64::INFINITY, 0usize);
    for i in 0..h.len() {
        if !(h[i].is_finite() && h[i] > 0.0) {
            return Err(StepError::NonFinite {
                i,
                what: "kernel radius",
            });
        }
        if !c[i].is_finite() {
            return Err(StepError::NonFinite {
                i,
                what: "sound speed",
            });
        }
        if !speed[i].is_finite() {
            return Err(StepError::NonFinite {
                i,
                what: "particle speed",
            });
        }
        let w = c[i].abs() + speed[i].abs();
        if w > 0.0 {
            let dt = cfl * h[i] / w;
            if dt < best.0 {
                best = (dt, i);
            }
        }
    }
    if best.0 < floor {
        return Err(StepError::Collapsed {
            dt: best.0,
            floor,
            i: best.1,
        });
    }
    Ok(best.0)
}

/// One Heun step of y' = f(t, y) over `dt`, in place; `f` writes the derivative of its
/// second argument into its third. `k1`, `k2` and `stage` are scratch (resized here).
pub fn heun(t: f64, dt: f64, y: &mut [f64], f: &mut Derivative<'_>, scratch: &mut Scratch) {
    let n = y.len();
    scratch.k1.resize(n, 0.0);
    scratch.k2.resize(n, 0.0);
    scratch.stage.resize(n, 0.0);
    f(t, y, &mut scratch.k1);
    for ((s, y), k) in scratch.stage.iter_mut().zip(y.iter()).zip(&scratch.k1) {
        *s = y + dt * k;
    }
    f(t + dt, &scratch.stage, &mut scratch.k2);
    for ((y, a), b) in y.iter_mut().zip(&scratch.k1).zip(&scratch.k2) {
        *y += 0.5 * dt * (a + b);
    }
}

/// A right-hand side: writes dy/dt at (t, y) into its third argument.
pub type Derivative<'a> = dyn FnMut(f64, &[f64], &mut [f64]) + 'a;

/// Scratch storage for [`heun`].
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    k1: Vec<f64>,
    k2: Vec<f64>,
    stage: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error at t = 1 of y'' = −y (as a first-order system) from y = (1, 0).
    fn oscillator_error(steps: usize) -> f64 {
        let dt = 1.0 / steps as f64;
        let mut y = vec![1.0, 0.0];
        let mut s = Scratch::default();
        let mut f = |_t: f64, y: &[f64], d: &mut [f64]| {
            d[0] = y[1];
            d[1] = -y[0];
        };
        for k in 0..steps {
            heun(k as f64 * dt, dt, &mut y, &mut f, &mut s);
        }
        ((y[0] - 1f64.cos()).powi(2) + (y[1] + 1f64.sin()).powi(2)).sqrt()
    }

    #[test]
    fn heun_is_second_order() {
        // Halving the step divides the error by 4 (within 5 %).
        let (e1, e2) = (oscillator_error(100), oscillator_error(200));
        assert!((e1 / e2 / 4.0 - 1.0).abs() < 0.05, "{e1} {e2}");
    }

    #[test]
    fn the_step_is_refused_when_it_collapses_or_goes_non_finite() {
        assert_eq!(
            stable_step(&[1e-5, 1e-5], &[4000.0, f64::NAN], &[0.0, 0.0], 0.5, 0.0),
            Err(StepError::NonFinite {
                i: 1,
                what: "sound speed"
            })
        );
        let e = stable_step(&[1e-5, 1e-5], &[4000.0, 4000.0], &[0.0, 1e12], 0.5, 1e-12);
        assert!(matches!(e, Err(StepError::Collapsed { i: 1, .. })), "{e:?}");
        assert_eq!(
            stable_step(&[1e-5], &[0.0], &[0.0], 0.5, 0.0),
            Ok(f64::INFINITY)
        );
    }
}
