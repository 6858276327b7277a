//! `closure show`: the coverage summary and the SVG plot of erosion rate against angle.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use closure::interp::{Extrapolation, Interpolator, PowerLawFit};
use closure::table::ClosureTable;
use protocol::ImpactCondition;
use serde::Serialize;

/// What `show` reports.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Target card.
    pub target: String,
    /// Sediment card.
    pub sediment: String,
    /// Samples in the file.
    pub samples: usize,
    /// Distinct conditions interpolated.
    pub distinct_conditions: usize,
    /// Samples per fidelity.
    pub fidelities: BTreeMap<String, usize>,
    /// Sampled speeds, m/s.
    pub speeds: Vec<f64>,
    /// Sampled angles, degrees.
    pub angles: Vec<f64>,
    /// Sampled diameters, m.
    pub diameters: Vec<f64>,
    /// Power law in speed fitted at each sampled (angle, diameter).
    pub power_laws: Vec<Fit>,
    /// Tolerance the coverage is judged at.
    pub tolerance: f64,
    /// Probe points inside the sampled box (uniform in ln v, α, ln d).
    pub probes: usize,
    /// Fraction of them covered (estimated relative error under the tolerance).
    pub covered_fraction: f64,
    /// Largest estimated relative error of the erosion rate in the box.
    pub max_relative_error: f64,
    /// Where it is.
    pub max_error_at: ImpactCondition,
}

/// One power-law fit.
#[derive(Debug, Serialize)]
pub struct Fit {
    /// Angle, degrees.
    pub angle: f64,
    /// Diameter, m.
    pub diameter: f64,
    /// The fit.
    #[serde(flatten)]
    pub fit: PowerLawFit,
}

/// Probes per axis for the coverage figure.
const PROBES: [usize; 3] = [9, 19, 9];

/// Builds the summary.
pub fn summary(t: &ClosureTable, interp: &Interpolator, tolerance: f64) -> Summary {
    let [speeds, angles, diameters] = interp.knots();
    let mut fidelities = BTreeMap::new();
    for s in &t.samples {
        *fidelities
            .entry(s.provenance.fidelity.name().to_string())
            .or_insert(0) += 1;
    }
    let mut power_laws = Vec::new();
    for (ia, &angle) in angles.iter().enumerate() {
        for (id, &diameter) in diameters.iter().enumerate() {
            power_laws.push(Fit {
                angle,
                diameter,
                fit: interp.power_law_fit(ia, id),
            });
        }
    }
    let axis = |k: &[f64], n: usize, log: bool| -> Vec<f64> {
        let (lo, hi) = (k[0], k[k.len() - 1]);
        let n = if k.len() == 1 { 1 } else { n };
        (0..n)
            .map(|i| {
                let f = if n == 1 {
                    0.0
                } else {
                    i as f64 / (n - 1) as f64
                };
                if log {
                    (lo.ln() + f * (hi.ln() - lo.ln())).exp()
                } else {
                    lo + f * (hi - lo)
                }
            })
            .collect()
    };
    let (pv, pa, pd) = (
        axis(&speeds, PROBES[0], true),
        axis(&angles, PROBES[1], false),
        axis(&diameters, PROBES[2], true),
    );
    let (mut covered, mut n, mut worst, mut at) = (
        0usize,
        0usize,
        0.0f64,
        ImpactCondition {
            speed: pv[0],
            angle: pa[0],
            diameter: pd[0],
        },
    );
    for &speed in &pv {
        for &angle in &pa {
            for &diameter in &pd {
                let c = ImpactCondition {
                    speed,
                    angle,
                    diameter,
                };
                let Ok(a) = interp.lookup(&c, Extrapolation::Clamp, tolerance) else {
                    continue;
                };
                n += 1;
                covered += (a.relative_error <= tolerance) as usize;
                if a.relative_error > worst {
                    worst = a.relative_error;
                    at = c;
                }
            }
        }
    }
    Summary {
        target: t.target.clone(),
        sediment: t.sediment.clone(),
        samples: t.samples.len(),
        distinct_conditions: interp.points().len(),
        fidelities,
        speeds,
        angles,
        diameters,
        power_laws,
        tolerance,
        probes: n,
        covered_fraction: if n > 0 {
            covered as f64 / n as f64
        } else {
            0.0
        },
        max_relative_error: worst,
        max_error_at: at,
    }
}

fn list(v: &[f64], unit: f64, fmt: fn(f64) -> String) -> String {
    let s: Vec<String> = v.iter().map(|x| fmt(x / unit)).collect();
    if s.len() > 12 {
        format!(
            "{} … {} ({} values)",
            s[..6].join(", "),
            s[s.len() - 3..].join(", "),
            s.len()
        )
    } else {
        s.join(", ")
    }
}

/// Prints the summary for people.
pub fn print_summary(path: &Path, s: &Summary) {
    println!(
        "{}: {} on {}, {} sample(s) ({} distinct conditions; {})",
        path.display(),
        s.sediment,
        s.target,
        s.samples,
        s.distinct_conditions,
        s.fidelities
            .iter()
            .map(|(k, v)| format!("{v} {k}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  speeds, m/s:    {}",
        list(&s.speeds, 1.0, |x| format!("{x:.3}"))
    );
    println!(
        "  angles, °:      {}",
        list(&s.angles, 1.0, |x| format!("{x:.2}"))
    );
    println!(
        "  diameters, µm:  {}",
        list(&s.diameters, 1e-6, |x| format!("{x:.1}"))
    );
    println!(
        "  coverage at {:.1} %: {:.1} % of {} probes inside the sampled box; largest estimated error {:.2} % at {:.3} m/s, {:.2}°, {:.1} µm",
        100.0 * s.tolerance,
        100.0 * s.covered_fraction,
        s.probes,
        100.0 * s.max_relative_error,
        s.max_error_at.speed,
        s.max_error_at.angle,
        s.max_error_at.diameter * 1e6
    );
    let fits: Vec<&Fit> = s
        .power_laws
        .iter()
        .filter(|f| f.fit.exponent.is_finite())
        .collect();
    if fits.is_empty() {
        println!("  power law in speed: not fitted (a single sampled speed)");
    } else {
        let (lo, hi) = fits
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), f| {
                (l.min(f.fit.exponent), h.max(f.fit.exponent))
            });
        let worst = fits
            .iter()
            .map(|f| f.fit.exponent_stderr)
            .fold(0.0f64, f64::max);
        println!(
            "  power law in speed over {} speeds: exponent {lo:.3} to {hi:.3} over the {} (angle, diameter) knots, uncertainty up to ±{worst:.3}",
            s.speeds.len(),
            fits.len()
        );
    }
}

/// Most curves in the plot.
const MAX_CURVES: usize = 24;

/// The plot: erosion rate (log scale) against angle, one curve per sampled speed and
/// diameter (the interpolant), with the samples on it as dots.
pub fn erosion_angle_svg(t: &ClosureTable, interp: &Interpolator) -> String {
    let [speeds, angles, diameters] = interp.knots();
    let (w, h, ml, mr, mt, mb) = (900.0, 560.0, 80.0, 230.0, 40.0, 60.0);
    let (a_lo, a_hi) = (0.0f64, 90.0f64);
    let mut combos: Vec<(f64, f64)> = Vec::new();
    for &v in &speeds {
        for &d in &diameters {
            combos.push((v, d));
        }
    }
    let step = combos.len().div_ceil(MAX_CURVES).max(1);
    let shown: Vec<(usize, (f64, f64))> =
        combos.iter().copied().enumerate().step_by(step).collect();
    let a_min = angles[0];
    let a_max = angles[angles.len() - 1];
    let n_pts = 181usize;
    let mut curves: Vec<Vec<(f64, f64)>> = Vec::new();
    let (mut e_lo, mut e_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, (v, d)) in &shown {
        let mut c = Vec::new();
        for i in 0..n_pts {
            let a = a_min + (a_max - a_min) * i as f64 / (n_pts - 1) as f64;
            let q = ImpactCondition {
                speed: *v,
                angle: a.max(1e-3),
                diameter: *d,
            };
            if let Ok(ans) = interp.lookup(&q, Extrapolation::Clamp, 1.0)
                && ans.erosion_rate > 0.0
            {
                e_lo = e_lo.min(ans.erosion_rate);
                e_hi = e_hi.max(ans.erosion_rate);
                c.push((a, ans.erosion_rate));
            }
        }
        curves.push(c);
    }
    if !e_lo.is_finite() {
        (e_lo, e_hi) = (1e-9, 1e-6);
    }
    let (y_lo, y_hi) = (
        e_lo.log10().floor(),
        e_hi.log10().ceil().max(e_lo.log10().floor() + 1.0),
    );
    let px = |a: f64| ml + (a - a_lo) / (a_hi - a_lo) * (w - ml - mr);
    let py = |e: f64| mt + (y_hi - e.max(1e-300).log10()) / (y_hi - y_lo) * (h - mt - mb);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">Erosion rate against impact angle: {} on {} ({} samples)</text>"#,
        (w - mr + ml) / 2.0,
        esc(&t.sediment),
        esc(&t.target),
        t.samples.len()
    );
    // Axes and grid.
    let _ = writeln!(
        s,
        r##"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
        w - ml - mr,
        h - mt - mb
    );
    for a in (0..=90).step_by(15) {
        let x = px(a as f64);
        let _ = writeln!(
            s,
            r##"<line x1="{x}" y1="{mt}" x2="{x}" y2="{}" stroke="#ddd"/><text x="{x}" y="{}" text-anchor="middle">{a}</text>"##,
            h - mb,
            h - mb + 18.0
        );
    }
    let mut y = y_lo;
    while y <= y_hi + 1e-9 {
        let yy = py(10f64.powf(y));
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{yy}" x2="{}" y2="{yy}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">1e{}</text>"##,
            w - mr,
            ml - 6.0,
            yy + 4.0,
            y as i64
        );
        y += 1.0;
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">impact angle from the surface, degrees</text>"#,
        (w - mr + ml) / 2.0,
        h - 18.0
    );
    let _ = writeln!(
        s,
        r#"<text x="20" y="{}" text-anchor="middle" transform="rotate(-90 20 {})">erosion rate, kg/kg</text>"#,
        (h - mb + mt) / 2.0,
        (h - mb + mt) / 2.0
    );
    for (k, ((_, (v, d)), c)) in shown.iter().zip(&curves).enumerate() {
        let iv = speeds.iter().position(|x| x == v).unwrap_or(0);
        let id = diameters.iter().position(|x| x == d).unwrap_or(0);
        let hue = if speeds.len() > 1 {
            240.0 * iv as f64 / (speeds.len() - 1) as f64
        } else {
            0.0
        };
        let dash = ["", "6,3", "2,2", "8,3,2,3", "1,3"][id % 5];
        let pts: Vec<String> = c
            .iter()
            .map(|(a, e)| format!("{:.1},{:.1}", px(*a), py(*e)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="hsl({hue:.0},75%,42%)" stroke-width="1.6" stroke-dasharray="{dash}" points="{}"/>"#,
            pts.join(" ")
        );
        for smp in &t.samples {
            let sc = smp.condition;
            if (sc.speed / v - 1.0).abs() < 1e-9
                && (sc.diameter / d - 1.0).abs() < 1e-9
                && smp.values.erosion_rate > 0.0
            {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="3" fill="hsl({hue:.0},75%,42%)"/>"#,
                    px(sc.angle),
                    py(smp.values.erosion_rate)
                );
            }
        }
        let ly = mt + 8.0 + 16.0 * k as f64;
        let lx = w - mr + 12.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="hsl({hue:.0},75%,42%)" stroke-width="2" stroke-dasharray="{dash}"/><text x="{}" y="{}">{:.2} m/s, {:.0} µm</text>"#,
            lx + 26.0,
            lx + 32.0,
            ly + 4.0,
            v,
            d * 1e6
        );
    }
    if shown.len() < combos.len() {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}">({} of {} curves shown)</text>"#,
            w - mr + 12.0,
            mt + 16.0 * shown.len() as f64 + 20.0,
            shown.len(),
            combos.len()
        );
    }
    s.push_str("</svg>\n");
    s
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
