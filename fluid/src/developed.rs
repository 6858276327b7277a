//! What the fully developed flows on periodic cells share — the axisymmetric pipe
//! ([`crate::axisym::pipe`]) and the 3-D channel ([`crate::three::channel`]): their
//! specifications' common checks and the steady test over averaging windows.

/// The checks a fully developed flow's specification shares: each of `positive` (name,
/// value) finite and positive, the kernel size 1–2 spacings, AUSM+-up's K_u 0–1, the CFL
/// number in (0, 1] and the steady test's tolerance in (0, 1). The error names what is
/// out of range.
pub(crate) fn check_shared(
    positive: &[(&str, f64)],
    kernel_ratio: f64,
    velocity_diffusion: f64,
    cfl: f64,
    tolerance: f64,
) -> Result<(), String> {
    for &(what, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{what} {v}: must be positive"));
        }
    }
    if !(1.0..=2.0).contains(&kernel_ratio) {
        return Err(format!(
            "kernel ratio {kernel_ratio}: the range is 1–2 spacings"
        ));
    }
    if !(0.0..=1.0).contains(&velocity_diffusion) {
        return Err(format!(
            "velocity diffusion {velocity_diffusion}: the range is 0–1 (AUSM+-up's K_u: 0.75)"
        ));
    }
    if !(cfl > 0.0 && cfl <= 1.0) {
        return Err(format!("CFL {cfl}: the range is (0, 1]"));
    }
    if !(tolerance > 0.0 && tolerance < 1.0) {
        return Err(format!("tolerance {tolerance}: the range is (0, 1)"));
    }
    Ok(())
}

/// The steady test over averaging windows: steady once a window's mean has changed by
/// less than the tolerance from the previous window's, twice running.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Steady {
    tolerance: f64,
    calm: u32,
    previous: Option<f64>,
}

impl Steady {
    /// A test at the relative `tolerance`, no window seen.
    pub(crate) fn new(tolerance: f64) -> Self {
        Self {
            tolerance,
            calm: 0,
            previous: None,
        }
    }

    /// Takes a closed window's `mean`; whether the flow is steady now.
    pub(crate) fn close(&mut self, mean: f64) -> bool {
        let change = self
            .previous
            .map_or(f64::INFINITY, |p| (mean / p - 1.0).abs());
        self.calm = if change < self.tolerance {
            self.calm + 1
        } else {
            0
        };
        self.previous = Some(mean);
        self.calm >= 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_takes_two_calm_windows_running() {
        let mut s = Steady::new(0.01);
        // 100 → 150 (50 %), → 151 (0.7 %: calm once), → 170 (12 %: again), → 170.5, → 171.
        let steady: Vec<bool> = [100.0, 150.0, 151.0, 170.0, 170.5, 171.0]
            .into_iter()
            .map(|m| s.close(m))
            .collect();
        assert_eq!(steady, [false, false, false, false, false, true]);
    }

    #[test]
    fn a_shared_check_names_what_is_out_of_range() {
        let ok = || check_shared(&[("radius", 1e-3)], 1.2, 0.75, 0.25, 5e-3);
        assert_eq!(ok(), Ok(()));
        let cases = [
            (
                check_shared(&[("radius", -1.0)], 1.2, 0.75, 0.25, 5e-3),
                "radius -1",
            ),
            (
                check_shared(&[("radius", f64::NAN)], 1.2, 0.75, 0.25, 5e-3),
                "radius NaN",
            ),
            (check_shared(&[], 2.5, 0.75, 0.25, 5e-3), "kernel ratio 2.5"),
            (
                check_shared(&[], 1.2, 1.5, 0.25, 5e-3),
                "velocity diffusion 1.5",
            ),
            (check_shared(&[], 1.2, 0.75, 0.0, 5e-3), "CFL 0"),
            (check_shared(&[], 1.2, 0.75, 0.25, 1.0), "tolerance 1"),
        ];
        for (e, what) in cases {
            assert!(
                e.as_ref().is_err_and(|m| m.starts_with(what)),
                "{e:?}: {what}"
            );
        }
    }
}
