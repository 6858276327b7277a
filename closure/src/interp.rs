//! Interpolation of a closure table, with an uncertainty on every answer.
//!
//! # Coordinates and values
//! A sample sits at u = (ln v, α, ln d): log speed, angle from the surface in degrees, log
//! diameter. The interpolated quantities are q₀ = ln(E + E₀) (E the erosion rate in kg/kg,
//! E₀ = [`EROSION_FLOOR`], so that a measured zero erosion rate stays finite), the normal
//! and the tangential restitution. A power law E ∝ vⁿ is a straight line in (ln v, q₀).
//!
//! # The interpolant
//! The distinct sample coordinates on each axis are the *knots* of that axis. Each axis
//! gets a nested hierarchy of its knots (Clenshaw–Curtis order): the knot nearest the
//! middle is level 0 (a constant basis function), the two ends are level 1, then each
//! interval is split at the knot nearest its middle (level 2, 3, …), each with a hat
//! function that is zero at the two enclosing coarser knots. A sample's basis function is
//! the product of its three 1-D functions; the interpolant is Σ αₖ Φₖ(u), with the
//! *hierarchical surplus* αₖ = fₖ − (interpolant of the coarser samples at uₖ). This is
//! the piecewise-multilinear sparse-grid interpolant (Ma & Zabaras 2009, adaptive
//! hierarchical sparse-grid collocation). It reproduces every sample; on a full-factorial
//! table it is plain multilinear interpolation; on a sparse table (the adaptive
//! refinement's) a function that is separable in the three coordinates is reproduced from
//! a few lines of samples. The interpolant is piecewise multilinear on the product grid of
//! the knots, so it is evaluated once on that grid and a lookup is a trilinear blend of 8
//! nodes (about 50–100 ns).
//!
//! # The uncertainty
//! * statistical: the samples' standard errors, interpolated the same way (the errors
//!   are added as if fully correlated, an upper bound);
//! * interpolation: αₖ is the error of predicting sample k from the coarser samples (a
//!   leave-one-out residual against the coarser level). Where sample k still lacks a
//!   child on some axis, the child's surplus — the present error at the child's place —
//!   is predicted from k's own decay against its parent (at least [`DECAY_FLOOR`], the
//!   smooth rate 1/4, and never below the parent's surplus decayed over two levels, since
//!   a surplus can vanish by accident when a peak lies between a point and its parent);
//!   at an end of an axis, from the second difference with the opposite end (no decay
//!   assumed at the coarsest level); along an axis k has not varied on yet, from the
//!   mixing ratio observed between that axis and k's own ([`MIXING_PRIOR`] until one is
//!   observed). The error field Σ [`CHILD_HAT`] εₖ Φₖ(u) (a child sits where its
//!   parent's hat is 1/2) is evaluated on the product grid like the values, in ln units
//!   for the erosion rate (relative errors) and absolute units for restitution. An axis
//!   with two knots only has no curvature information: its terms are [`UNKNOWN_ERROR`].
//!   (The rules in full: the private `indicators` function.) Tested: the estimate bounds the actual error of a
//!   resolved peak and shrinks with refinement; the closure study measures how often it
//!   bounds the error of a whole ledger's total (every trial so far).
//! * extrapolation: beyond the sampled speeds the erosion rate continues as the power law
//!   fitted at the query's (angle, diameter) ([`PowerLawFit`]), with an error that grows
//!   as the fitted exponent's uncertainty times the distance in ln v; beyond the sampled
//!   diameters likewise with the boundary slope; beyond the sampled angles (and for
//!   restitution on every axis) the value is clamped, with the boundary slope times the
//!   distance as its error. Every such answer is flagged [`Answer::extrapolated`].
//!
//! ```
//! use closure::interp::{Extrapolation, Interpolator};
//! use closure::table::{ClosureTable, Provenance, Sample};
//! use protocol::{ClosureValues, Fidelity, ImpactCondition};
//! let mut t = ClosureTable::new("copper-c1020", "silica");
//! for (i, v) in [10.0f64, 20.0, 40.0].into_iter().enumerate() {
//!     for a in [20.0, 90.0] {
//!         let values = ClosureValues { restitution_normal: 0.5, restitution_tangential: 0.8,
//!             erosion_rate: 1e-6 * (v / 10.0).powf(2.3), restitution_normal_stderr: 0.0,
//!             restitution_tangential_stderr: 0.0, erosion_rate_stderr: 0.0,
//!             incubation_mass: 0.0, impacts_simulated: 0 };
//!         let provenance = Provenance { fidelity: Fidelity::Correlation, node_id: "doc".into(),
//!             request_id: i as u64, wall_time: 0.0, protocol_version: protocol::PROTOCOL_VERSION,
//!             solver: String::new() };
//!         t.insert(Sample { condition: ImpactCondition { speed: v, angle: a, diameter: 1e-4 },
//!             values, provenance }).unwrap();
//!     }
//! }
//! let interp = Interpolator::new(&t).unwrap();
//! // 5 m/s is below the sampled speeds: served by the fitted power law, and flagged.
//! let a = interp.lookup(&ImpactCondition { speed: 5.0, angle: 45.0, diameter: 1e-4 },
//!     Extrapolation::PowerLaw, 0.05).unwrap();
//! assert!((a.erosion_rate / (1e-6 * 0.5f64.powf(2.3)) - 1.0).abs() < 1e-5);
//! assert!((a.speed_exponent - 2.3).abs() < 1e-5);
//! assert!(a.extrapolated && !a.covered);
//! ```

// Loops over the three quantities index several arrays at once; indices read better.
#![allow(clippy::needless_range_loop)]

use std::collections::HashMap;

use protocol::{Fidelity, ImpactCondition};
use serde::{Deserialize, Serialize};

use crate::table::{ClosureTable, Sample};

/// Added to the erosion rate before taking its logarithm, kg/kg (1e-12: six orders of
/// magnitude below the mg/kg rates measured on copper, so it only matters for samples that
/// measured no erosion at all).
pub const EROSION_FLOOR: f64 = 1e-12;
/// Smallest surplus decay ratio assumed along an axis, however fast the observed decay
/// (a smooth function's surpluses shrink by 4 per level).
pub const DECAY_FLOOR: f64 = 0.25;
/// Largest decay ratio (a newly found peak can make children larger than parents).
pub const DECAY_CAP: f64 = 2.0;
/// Factor on a predicted child surplus in the error field: the child sits where its
/// parent's hat function is 1/2.
pub const CHILD_HAT: f64 = 2.0;
/// Mixing ratio assumed along an axis before any mixed sample has been seen.
pub const MIXING_PRIOR: f64 = 0.25;
/// Smallest mixing ratio, however separable the samples look.
pub const MIXING_FLOOR: f64 = 0.02;
/// Error (ln units for the erosion rate) of a value carried to a query off the single
/// knot of an axis: nothing is known about the variation there, so a factor e.
pub const UNKNOWN_ERROR: f64 = 1.0;
/// Surpluses below this (in the quantity's units) are treated as zero when ratios are
/// observed.
const TINY: f64 = 1e-6;
/// Names of the three axes, in coordinate order.
pub const AXES: [&str; 3] = ["speed", "angle", "diameter"];

/// What to do with a query outside the sampled box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Extrapolation {
    /// Erosion rate continued as a power law in speed (fitted exponent) and diameter
    /// (boundary slope); angle and restitution clamped. Flagged on the answer.
    #[default]
    PowerLaw,
    /// Every value clamped to the sampled box. Flagged on the answer.
    Clamp,
    /// A query outside the sampled box is an error.
    Refuse,
}

impl std::str::FromStr for Extrapolation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "power-law" => Ok(Self::PowerLaw),
            "clamp" => Ok(Self::Clamp),
            "refuse" => Ok(Self::Refuse),
            _ => Err(format!(
                "extrapolation policy {s:?}: expected power-law, clamp or refuse"
            )),
        }
    }
}

impl std::fmt::Display for Extrapolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::PowerLaw => "power-law",
            Self::Clamp => "clamp",
            Self::Refuse => "refuse",
        })
    }
}

/// Why a lookup failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// The query itself is invalid (negative speed, angle outside (0, 90], zero diameter…).
    #[error("invalid query: {0}")]
    Invalid(#[from] protocol::ValidationError),
    /// Outside the sampled box under [`Extrapolation::Refuse`].
    #[error(
        "{axis} {value} lies outside the sampled range [{lo}, {hi}] and extrapolation is refused"
    )]
    OutsideTable {
        /// Axis name.
        axis: &'static str,
        /// Query value (m/s, degrees or m).
        value: f64,
        /// Lowest sampled value.
        lo: f64,
        /// Highest sampled value.
        hi: f64,
    },
}

/// Why a table cannot be interpolated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InterpError {
    /// No samples at all.
    #[error("the closure table has no samples")]
    Empty,
    /// Too many product-grid nodes (knots per axis multiplied).
    #[error(
        "{nodes} grid nodes ({speeds} speeds × {angles} angles × {diameters} diameters): more than the {max} this build interpolates"
    )]
    TooLarge {
        /// Product of the knot counts.
        nodes: usize,
        /// Distinct speeds.
        speeds: usize,
        /// Distinct angles.
        angles: usize,
        /// Distinct diameters.
        diameters: usize,
        /// Limit.
        max: usize,
    },
}

/// Largest product grid (4 M nodes, 288 MB).
pub const MAX_NODES: usize = 4_000_000;

/// One answer of the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// Erosion rate, kg of target per kg of erodent.
    pub erosion_rate: f64,
    /// Total uncertainty of `erosion_rate` (statistical and interpolation/extrapolation
    /// added in quadrature), kg/kg.
    pub erosion_rate_stderr: f64,
    /// Statistical part (the samples' standard errors propagated), kg/kg.
    pub erosion_rate_stat_stderr: f64,
    /// Estimated interpolation (and extrapolation) error, kg/kg.
    pub erosion_rate_interp_error: f64,
    /// Estimated relative error of `erosion_rate` (statistical plus interpolation, summed,
    /// in ln units: 0.05 is about 5 %), dimensionless.
    pub relative_error: f64,
    /// Normal restitution coefficient, dimensionless.
    pub restitution_normal: f64,
    /// Its uncertainty (statistical plus interpolation), dimensionless.
    pub restitution_normal_stderr: f64,
    /// Tangential restitution coefficient, dimensionless.
    pub restitution_tangential: f64,
    /// Its uncertainty, dimensionless.
    pub restitution_tangential_stderr: f64,
    /// Local speed exponent n of E ∝ vⁿ (the fitted one where the speed is extrapolated),
    /// dimensionless; NaN when the table has a single speed.
    pub speed_exponent: f64,
    /// Uncertainty of `speed_exponent`, dimensionless.
    pub speed_exponent_stderr: f64,
    /// Inside the sampled box and `relative_error` under the tolerance asked for.
    pub covered: bool,
    /// Outside the sampled box on at least one axis.
    pub extrapolated: bool,
    /// Outside the sampled speeds.
    pub extrapolated_speed: bool,
    /// Outside the sampled angles.
    pub extrapolated_angle: bool,
    /// Outside the sampled diameters.
    pub extrapolated_diameter: bool,
}

/// A power law E = E(v₀) (v / v₀)ⁿ fitted over the speeds at one (angle, diameter) knot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Exponent n, dimensionless (NaN with a single speed).
    pub exponent: f64,
    /// Its uncertainty: least-squares residual scatter plus the samples' statistical errors
    /// and the speed-axis part of the interpolation error at the ends of the speed range,
    /// dimensionless.
    pub exponent_stderr: f64,
    /// Speeds in the fit.
    pub points: usize,
}

/// Number of interpolated quantities: ln(E + E₀), e_n, e_t.
const Q: usize = 3;

#[derive(Debug, Clone, Copy, Default)]
struct Node {
    /// Values.
    q: [f64; Q],
    /// Interpolation error estimates.
    err: [f64; Q],
    /// Statistical errors.
    stat: [f64; Q],
    /// The part of `err[0]` that refining the speed axis would address (the uncertainty of
    /// the speed dependence, which sets the exponent's).
    err_v: f64,
}

/// 1-D hierarchy of one axis's knots.
#[derive(Debug, Clone)]
struct Axis {
    x: Vec<f64>,
    level: Vec<u8>,
    /// Lower support end of each knot's basis function (None: constant to the left).
    lo: Vec<Option<f64>>,
    /// Upper support end (None: constant to the right).
    hi: Vec<Option<f64>>,
    /// Children (knot indices) in the hierarchy.
    children: Vec<Vec<usize>>,
    /// Number of children a knot could have (virtual ones included).
    potential: Vec<u8>,
    /// Parent knot in the hierarchy (None for the root).
    parent: Vec<Option<usize>>,
    /// The level-0 knot.
    root: usize,
}

impl Axis {
    fn new(x: Vec<f64>) -> Self {
        let n = x.len();
        let mut a = Axis {
            level: vec![0; n],
            lo: vec![None; n],
            hi: vec![None; n],
            children: vec![Vec::new(); n],
            potential: vec![0; n],
            parent: vec![None; n],
            root: 0,
            x,
        };
        if n == 1 {
            return a;
        }
        let mid = 0.5 * (a.x[0] + a.x[n - 1]);
        let r = nearest(&a.x, 0, n - 1, mid);
        a.root = r;
        a.potential[r] = 2;
        for end in [0, n - 1] {
            if end == r {
                continue;
            }
            a.level[end] = 1;
            a.children[r].push(end);
            a.parent[end] = Some(r);
            a.potential[end] = 1;
            if end == 0 {
                a.hi[0] = Some(a.x[r]);
            } else {
                a.lo[end] = Some(a.x[r]);
            }
        }
        if r == 0 || r == n - 1 {
            // Only one end: the root can have one child.
            a.potential[r] = 1;
        }
        // Bisection of (0, r) and (r, n-1).
        let mut stack: Vec<(usize, usize, u8, usize)> = Vec::new();
        if r > 0 {
            stack.push((0, r, 2, 0));
        }
        if r < n - 1 {
            stack.push((r, n - 1, 2, n - 1));
        }
        while let Some((ia, ib, lvl, parent)) = stack.pop() {
            if ib <= ia + 1 {
                continue;
            }
            let m = nearest(&a.x, ia + 1, ib - 1, 0.5 * (a.x[ia] + a.x[ib]));
            a.level[m] = lvl;
            a.lo[m] = Some(a.x[ia]);
            a.hi[m] = Some(a.x[ib]);
            a.children[parent].push(m);
            a.parent[m] = Some(parent);
            a.potential[m] = 2;
            stack.push((ia, m, lvl.saturating_add(1), m));
            stack.push((m, ib, lvl.saturating_add(1), m));
        }
        a
    }

    /// Basis function of knot `j` at coordinate `u`.
    #[inline]
    fn phi(&self, j: usize, u: f64) -> f64 {
        let xj = self.x[j];
        if u <= xj {
            match self.lo[j] {
                None => 1.0,
                Some(a) if u > a => (u - a) / (xj - a),
                Some(_) => 0.0,
            }
        } else {
            match self.hi[j] {
                None => 1.0,
                Some(b) if u < b => (b - u) / (b - xj),
                Some(_) => 0.0,
            }
        }
    }

    /// Cell index and fraction for `u`, and the signed distance outside the knots.
    #[inline]
    fn locate(&self, u: f64) -> (usize, f64, f64) {
        let n = self.x.len();
        if n == 1 {
            return (0, 0.0, u - self.x[0]);
        }
        let (x0, xn) = (self.x[0], self.x[n - 1]);
        if u <= x0 {
            return (0, 0.0, u - x0);
        }
        if u >= xn {
            return (n - 2, 1.0, u - xn);
        }
        let i = self
            .x
            .partition_point(|&k| k <= u)
            .saturating_sub(1)
            .min(n - 2);
        (i, (u - self.x[i]) / (self.x[i + 1] - self.x[i]), 0.0)
    }
}

/// The knot of `x[from..=to]` nearest `target` (the lower one on a tie).
fn nearest(x: &[f64], from: usize, to: usize, target: f64) -> usize {
    let tie = 1e-12 * (1.0 + target.abs());
    (from..=to).fold(from, |best, i| {
        if (x[i] - target).abs() < (x[best] - target).abs() - tie {
            i
        } else {
            best
        }
    })
}

/// The interpolating table (built once from a [`ClosureTable`], then looked up).
#[derive(Debug, Clone)]
pub struct Interpolator {
    axes: [Axis; 3],
    strides: [usize; 3],
    nodes: Vec<Node>,
    /// Power-law fits per (angle knot, diameter knot), index ia * n_d + id.
    fits: Vec<PowerLawFit>,
    /// The samples used, by knot index.
    points: Vec<Point>,
    /// Sample count of the source table.
    table_samples: usize,
}

/// One sample as the interpolator sees it.
#[derive(Debug, Clone)]
pub struct Point {
    /// Knot index per axis.
    pub knot: [usize; 3],
    /// Coordinates (ln v, α, ln d).
    pub u: [f64; 3],
    /// Hierarchical surpluses of the three quantities.
    pub surplus: [f64; Q],
    /// Interpolation-error indicator per quantity (0 when every child exists).
    pub indicator: [f64; Q],
    /// Axes along which a child is missing.
    pub missing: [bool; 3],
    /// Per-axis indicator of the erosion quantity (what refining that axis would address).
    pub axis_indicator: [f64; 3],
}

type Indicators = ([bool; 3], [f64; 3], [f64; Q]);

/// The own-axis magnitude of a point's surplus on axis `d`: |α| at level ≥ 2, the second
/// difference with the opposite end at level 1 (|α| when that end is not sampled at this
/// point's other coordinates; None on a two-knot axis), None at level 0.
fn own(
    axes: &[Axis; 3],
    points: &[Point],
    index: &HashMap<[usize; 3], usize>,
    i: usize,
    d: usize,
    m: usize,
) -> Option<f64> {
    let a = &axes[d];
    let k = points[i].knot;
    match a.level[k[d]] {
        0 => None,
        1 => {
            let other = if k[d] == 0 { a.x.len() - 1 } else { 0 };
            if a.level[other] != 1 {
                // Two knots only: no curvature can be known along this axis.
                return None;
            }
            let mut kk = k;
            kk[d] = other;
            let Some(&o) = index.get(&kk) else {
                // The opposite end is not sampled here: its surplus is taken as large as
                // this one's, which bounds the second difference.
                return Some(points[i].surplus[m].abs());
            };
            let hl = a.x[a.root] - a.x[0];
            let hr = a.x[a.x.len() - 1] - a.x[a.root];
            let (al, ar) = if k[d] == 0 {
                (points[i].surplus[m], points[o].surplus[m])
            } else {
                (points[o].surplus[m], points[i].surplus[m])
            };
            Some((hr * al + hl * ar).abs() / (hl + hr))
        }
        _ => Some(points[i].surplus[m].abs()),
    }
}

/// Error indicators of every point (see the module documentation): which axes lack
/// children, the erosion indicator per axis, and the indicator per quantity.
///
/// * A point at level ≥ 2 on axis d predicts its missing children's surplus from its own
///   decay: own · clamp(own / own(parent), [`DECAY_FLOOR`], [`DECAY_CAP`]), and at least
///   own(parent) · DECAY_FLOOR² (the parent's surplus decayed over two smooth levels: a
///   point's surplus can vanish by accident when a peak lies between it and its parent).
/// * A point at level 1 (an end) that lacks its first interior child predicts it as large
///   as its second difference (no decay assumed at the coarsest level: the interior of a
///   half-axis may hold a peak), or larger where level-2 samples elsewhere on the axis
///   were larger than their parents' second difference; an axis with no level-2 sample
///   yet is not verified and its terms are [`UNKNOWN_ERROR`].
/// * A point at level 0 on d (no variation along d explored from it) uses the mixing
///   ratio observed between axis d and the axes it varies on: pairs (child at level 1 on
///   d, parent at level 0 on d), the largest |α_child| / |α_parent|, at least
///   [`MIXING_FLOOR`], [`MIXING_PRIOR`] while unobserved.
fn indicators(
    axes: &[Axis; 3],
    points: &[Point],
    index: &HashMap<[usize; 3], usize>,
) -> Vec<Indicators> {
    let ratio = |child: f64, base: f64, cap: f64| -> f64 {
        if base > TINY {
            child / base
        } else if child > TINY {
            cap
        } else {
            0.0
        }
    };
    let parent_of = |i: usize, d: usize| -> Option<usize> {
        let k = points[i].knot;
        let mut kp = k;
        kp[d] = axes[d].parent[k[d]]?;
        index.get(&kp).copied()
    };
    let mut decay1: [[Option<f64>; Q]; 3] = [[None; Q]; 3];
    let mut mixing: [[[Option<f64>; Q]; 3]; 3] = [[[None; Q]; 3]; 3];
    let max_in = |slot: &mut Option<f64>, r: f64| *slot = Some(slot.map_or(r, |x| x.max(r)));
    for i in 0..points.len() {
        let k = points[i].knot;
        for d in 0..3 {
            let Some(j) = parent_of(i, d) else {
                continue;
            };
            let lvl = axes[d].level[k[d]];
            for m in 0..Q {
                let child = points[i].surplus[m].abs();
                if lvl == 2 && axes[d].level[points[j].knot[d]] == 1 {
                    if let Some(base) = own(axes, points, index, j, d, m) {
                        let r = ratio(child, base, DECAY_CAP).clamp(DECAY_FLOOR, DECAY_CAP);
                        max_in(&mut decay1[d][m], r);
                    }
                } else if lvl == 1 {
                    let r = ratio(child, points[j].surplus[m].abs(), 1.0).clamp(MIXING_FLOOR, 1.0);
                    for e in (0..3).filter(|&e| e != d && axes[e].level[k[e]] > 0) {
                        max_in(&mut mixing[d][e][m], r);
                    }
                }
            }
        }
    }
    (0..points.len())
        .map(|i| {
            let k = points[i].knot;
            let center = (0..3).all(|e| axes[e].level[k[e]] == 0);
            let mut missing = [false; 3];
            let mut axis_ind = [0.0; 3];
            let mut qind = [0.0f64; Q];
            for d in 0..3 {
                let a = &axes[d];
                let present = a.children[k[d]]
                    .iter()
                    .filter(|&&c| {
                        let mut kk = k;
                        kk[d] = c;
                        index.contains_key(&kk)
                    })
                    .count();
                if present >= a.potential[k[d]] as usize {
                    continue;
                }
                missing[d] = true;
                for m in 0..Q {
                    let s = points[i].surplus[m].abs();
                    let t = if center {
                        UNKNOWN_ERROR
                    } else {
                        match a.level[k[d]] {
                            0 => {
                                let mu = (0..3)
                                    .filter(|&e| e != d && axes[e].level[k[e]] > 0)
                                    .map(|e| mixing[d][e][m].unwrap_or(MIXING_PRIOR))
                                    .fold(0.0f64, f64::max);
                                mu * s
                            }
                            1 => match (own(axes, points, index, i, d, m), decay1[d][m]) {
                                (Some(o), r) => r.unwrap_or(1.0).max(1.0) * o,
                                _ => UNKNOWN_ERROR.max(s),
                            },
                            _ => {
                                let base =
                                    parent_of(i, d).and_then(|j| own(axes, points, index, j, d, m));
                                match (base, decay1[d][m]) {
                                    // Own decay, and never below the parent's surplus
                                    // decayed by two smooth levels (a surplus can vanish
                                    // by accident: a peak between a point and its parent).
                                    (Some(b), _) => (s * ratio(s, b, DECAY_CAP)
                                        .clamp(DECAY_FLOOR, DECAY_CAP))
                                    .max(DECAY_FLOOR * DECAY_FLOOR * b),
                                    (None, Some(r)) => r * s,
                                    (None, None) => UNKNOWN_ERROR.max(s),
                                }
                            }
                        }
                    };
                    // A missing child sits where this point's hat is 1/2: the field
                    // Σ εₖ Φₖ must equal the predicted surplus there.
                    let t = CHILD_HAT * t;
                    if m == 0 {
                        axis_ind[d] = t;
                    }
                    qind[m] = qind[m].max(t);
                }
            }
            (missing, axis_ind, qind)
        })
        .collect()
}

/// Transformed coordinates of a condition.
#[inline]
pub fn coords(c: &ImpactCondition) -> [f64; 3] {
    [c.speed.ln(), c.angle, c.diameter.ln()]
}

fn fidelity_rank(f: &Fidelity) -> (u8, u32, u32) {
    match f {
        Fidelity::Correlation => (0, 0, 0),
        Fidelity::Fvpm {
            resolution,
            max_impacts,
            ..
        } => (1, *resolution, *max_impacts),
    }
}

fn values_of(s: &Sample) -> ([f64; Q], [f64; Q]) {
    let v = &s.values;
    let e = v.erosion_rate.max(0.0);
    let q = [
        (e + EROSION_FLOOR).ln(),
        v.restitution_normal,
        v.restitution_tangential,
    ];
    let st = [
        (v.erosion_rate_stderr / (e + EROSION_FLOOR)).min(10.0),
        v.restitution_normal_stderr,
        v.restitution_tangential_stderr,
    ];
    (q, st)
}

fn knots(mut x: Vec<f64>) -> Vec<f64> {
    x.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::with_capacity(x.len());
    for v in x {
        if out
            .last()
            .is_none_or(|&l| (v - l).abs() > 1e-9 * (1.0 + l.abs()))
        {
            out.push(v);
        }
    }
    out
}

fn knot_index(axis: &[f64], v: f64) -> usize {
    let i = axis.partition_point(|&k| k < v - 1e-9 * (1.0 + v.abs()));
    i.min(axis.len() - 1)
}

impl Interpolator {
    /// Builds the interpolant of `table`. Where several samples share a condition, the one
    /// of highest fidelity (FVPM over correlation, then finer resolution) is used.
    pub fn new(table: &ClosureTable) -> Result<Self, InterpError> {
        if table.samples.is_empty() {
            return Err(InterpError::Empty);
        }
        let us: Vec<[f64; 3]> = table.samples.iter().map(|s| coords(&s.condition)).collect();
        let axes: [Axis; 3] =
            std::array::from_fn(|d| Axis::new(knots(us.iter().map(|u| u[d]).collect())));
        let n = [axes[0].x.len(), axes[1].x.len(), axes[2].x.len()];
        let total = n[0] * n[1] * n[2];
        if total > MAX_NODES {
            return Err(InterpError::TooLarge {
                nodes: total,
                speeds: n[0],
                angles: n[1],
                diameters: n[2],
                max: MAX_NODES,
            });
        }
        // One point per knot triple, highest fidelity first.
        let mut by_key: HashMap<[usize; 3], usize> = HashMap::new();
        for (i, s) in table.samples.iter().enumerate() {
            let key = std::array::from_fn(|d| knot_index(&axes[d].x, us[i][d]));
            match by_key.get(&key) {
                Some(&j)
                    if fidelity_rank(&table.samples[j].provenance.fidelity)
                        >= fidelity_rank(&s.provenance.fidelity) => {}
                _ => {
                    by_key.insert(key, i);
                }
            }
        }
        let mut order: Vec<([usize; 3], usize)> = by_key.iter().map(|(k, &i)| (*k, i)).collect();
        let lvl = |k: &[usize; 3]| -> u32 { (0..3).map(|d| axes[d].level[k[d]] as u32).sum() };
        order.sort_by_key(|(k, _)| (lvl(k), *k));
        // 1-D basis matrices B[d][j][i] = φ_j(x_i).
        let basis: [Vec<Vec<f64>>; 3] = std::array::from_fn(|d| {
            let a = &axes[d];
            (0..a.x.len())
                .map(|j| a.x.iter().map(|&u| a.phi(j, u)).collect())
                .collect()
        });
        let phi_at = |j: &[usize; 3], i: &[usize; 3]| -> f64 {
            basis[0][j[0]][i[0]] * basis[1][j[1]][i[1]] * basis[2][j[2]][i[2]]
        };
        // Hierarchization of values and statistical errors.
        let mut points: Vec<Point> = Vec::with_capacity(order.len());
        let mut stat_surplus: Vec<[f64; Q]> = Vec::with_capacity(order.len());
        for (key, si) in &order {
            let (mut q, mut st) = values_of(&table.samples[*si]);
            for (p, ss) in points.iter().zip(&stat_surplus) {
                let w = phi_at(&p.knot, key);
                if w != 0.0 {
                    for m in 0..Q {
                        q[m] -= p.surplus[m] * w;
                        st[m] -= ss[m] * w;
                    }
                }
            }
            points.push(Point {
                knot: *key,
                u: std::array::from_fn(|d| axes[d].x[key[d]]),
                surplus: q,
                indicator: [0.0; Q],
                missing: [false; 3],
                axis_indicator: [0.0; 3],
            });
            stat_surplus.push(st);
        }
        let index: HashMap<[usize; 3], usize> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (p.knot, i))
            .collect();
        // Error indicators.
        let ind = indicators(&axes, &points, &index);
        for (p, (missing, axis_ind, qind)) in points.iter_mut().zip(ind) {
            p.missing = missing;
            p.axis_indicator = axis_ind;
            p.indicator = qind;
        }
        // Evaluation on the product grid.
        let strides = [n[1] * n[2], n[2], 1];
        let mut nodes = vec![Node::default(); total];
        for (p, ss) in points.iter().zip(&stat_surplus) {
            let nz: [Vec<(usize, f64)>; 3] = std::array::from_fn(|d| {
                basis[d][p.knot[d]]
                    .iter()
                    .enumerate()
                    .filter(|(_, w)| **w != 0.0)
                    .map(|(i, w)| (i, *w))
                    .collect()
            });
            for &(i0, w0) in &nz[0] {
                for &(i1, w1) in &nz[1] {
                    for &(i2, w2) in &nz[2] {
                        let w = w0 * w1 * w2;
                        let node = &mut nodes[i0 * strides[0] + i1 * strides[1] + i2];
                        for m in 0..Q {
                            node.q[m] += p.surplus[m] * w;
                            node.stat[m] += ss[m] * w;
                            node.err[m] += p.indicator[m] * w;
                        }
                        node.err_v += p.axis_indicator[0] * w;
                    }
                }
            }
        }
        // Restitution without overshoot: filled nodes stay within the samples' range.
        let mut range = [[f64::INFINITY, f64::NEG_INFINITY]; Q];
        for (_, si) in &order {
            let (q, _) = values_of(&table.samples[*si]);
            for m in 0..Q {
                range[m][0] = range[m][0].min(q[m]);
                range[m][1] = range[m][1].max(q[m]);
            }
        }
        for node in &mut nodes {
            for m in 1..Q {
                node.q[m] = node.q[m].clamp(range[m][0].max(0.0), range[m][1].min(1.0));
            }
            for m in 0..Q {
                node.stat[m] = node.stat[m].max(0.0);
                node.err[m] = node.err[m].max(0.0);
            }
            node.err_v = node.err_v.max(0.0);
        }
        let mut me = Interpolator {
            axes,
            strides,
            nodes,
            fits: Vec::new(),
            points,
            table_samples: table.samples.len(),
        };
        me.fits = (0..n[1])
            .flat_map(|ia| (0..n[2]).map(move |id| (ia, id)))
            .map(|(ia, id)| me.fit_at(ia, id))
            .collect();
        Ok(me)
    }

    fn node(&self, i: [usize; 3]) -> &Node {
        &self.nodes[i[0] * self.strides[0] + i[1] * self.strides[1] + i[2]]
    }

    fn fit_at(&self, ia: usize, id: usize) -> PowerLawFit {
        let xs = &self.axes[0].x;
        let m = xs.len();
        if m < 2 {
            return PowerLawFit {
                exponent: f64::NAN,
                exponent_stderr: f64::NAN,
                points: m,
            };
        }
        let ys: Vec<f64> = (0..m).map(|i| self.node([i, ia, id]).q[0]).collect();
        let mx = xs.iter().sum::<f64>() / m as f64;
        let my = ys.iter().sum::<f64>() / m as f64;
        let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let n = sxy / sxx;
        let resid = if m > 2 {
            let ss: f64 = xs
                .iter()
                .zip(&ys)
                .map(|(x, y)| (y - my - n * (x - mx)).powi(2))
                .sum();
            (ss / (m - 2) as f64 / sxx).sqrt()
        } else {
            0.0
        };
        let (a, b) = (self.node([0, ia, id]), self.node([m - 1, ia, id]));
        let ends = (a.stat[0] + b.stat[0] + a.err_v + b.err_v) / (xs[m - 1] - xs[0]);
        PowerLawFit {
            exponent: n,
            exponent_stderr: resid + ends,
            points: m,
        }
    }

    /// Distinct speeds (m/s), angles (degrees) and diameters (m) of the samples.
    pub fn knots(&self) -> [Vec<f64>; 3] {
        [
            self.axes[0].x.iter().map(|u| u.exp()).collect(),
            self.axes[1].x.clone(),
            self.axes[2].x.iter().map(|u| u.exp()).collect(),
        ]
    }

    /// Samples used (one per distinct condition), with their surpluses and indicators.
    pub fn points(&self) -> &[Point] {
        &self.points
    }

    /// Samples in the source table (duplicates of lower fidelity included).
    pub fn table_samples(&self) -> usize {
        self.table_samples
    }

    /// The power law fitted over speed at the angle and diameter knots `ia`, `id`.
    pub fn power_law_fit(&self, ia: usize, id: usize) -> PowerLawFit {
        self.fits[ia * self.axes[2].x.len() + id]
    }

    /// Basis function of point `k` (index into [`points`](Self::points)) at `u`.
    #[inline]
    pub fn basis(&self, k: usize, u: &[f64; 3]) -> f64 {
        let p = &self.points[k];
        let mut w = 1.0;
        for (d, uu) in u.iter().enumerate() {
            w *= self.axes[d].phi(p.knot[d], *uu);
            if w == 0.0 {
                return 0.0;
            }
        }
        w
    }

    /// Looks a condition up. `tolerance` (relative, e.g. 0.05) decides [`Answer::covered`].
    #[inline]
    pub fn lookup(
        &self,
        c: &ImpactCondition,
        policy: Extrapolation,
        tolerance: f64,
    ) -> Result<Answer, QueryError> {
        c.validate()?;
        let u = coords(c);
        let loc: [(usize, f64, f64); 3] = std::array::from_fn(|d| self.axes[d].locate(u[d]));
        let out = [loc[0].2 != 0.0, loc[1].2 != 0.0, loc[2].2 != 0.0];
        if policy == Extrapolation::Refuse
            && let Some(d) = (0..3).find(|&d| out[d])
        {
            let k = self.knots();
            return Err(QueryError::OutsideTable {
                axis: AXES[d],
                value: [c.speed, c.angle, c.diameter][d],
                lo: k[d][0],
                hi: k[d][k[d].len() - 1],
            });
        }
        let n = [
            self.axes[0].x.len(),
            self.axes[1].x.len(),
            self.axes[2].x.len(),
        ];
        // Per axis: (low index, high index, weights, derivative weights).
        let ax: [([usize; 2], [f64; 2], [f64; 2]); 3] = std::array::from_fn(|d| {
            if n[d] == 1 {
                ([0, 0], [1.0, 0.0], [0.0, 0.0])
            } else {
                let (i, t, _) = loc[d];
                let h = self.axes[d].x[i + 1] - self.axes[d].x[i];
                ([i, i + 1], [1.0 - t, t], [-1.0 / h, 1.0 / h])
            }
        });
        // Trilinear blend of values and errors, and the speed slope of ln E.
        let mut val = [0.0f64; Q];
        let mut err = [0.0f64; Q];
        let mut stat = [0.0f64; Q];
        let (mut exponent, mut exponent_stderr) = (0.0, 0.0);
        for corner in 0..8usize {
            let b = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let w12 = ax[1].1[b[1]] * ax[2].1[b[2]];
            if w12 == 0.0 {
                continue;
            }
            let node = self.node([ax[0].0[b[0]], ax[1].0[b[1]], ax[2].0[b[2]]]);
            let w = ax[0].1[b[0]] * w12;
            for m in 0..Q {
                val[m] += w * node.q[m];
                err[m] += w * node.err[m];
                stat[m] += w * node.stat[m];
            }
            let dw = ax[0].2[b[0]] * w12;
            exponent += dw * node.q[0];
            exponent_stderr += dw.abs() * (node.err_v + node.stat[0]);
        }
        if n[0] == 1 {
            (exponent, exponent_stderr) = (f64::NAN, f64::NAN);
        }
        // Slopes along every axis, only for extrapolated answers.
        let slope = if out.iter().any(|&o| o) {
            self.slopes(&ax)
        } else {
            [[0.0; Q]; 3]
        };
        let mut extra = [0.0f64; Q];
        // Speed.
        if out[0] {
            let dist = loc[0].2;
            if policy == Extrapolation::PowerLaw && n[0] > 1 {
                let f = self.fit_blend(loc[1], loc[2], n);
                exponent = f.exponent;
                exponent_stderr = f.exponent_stderr;
                val[0] += f.exponent * dist;
                extra[0] += f.exponent_stderr * dist.abs();
            } else {
                extra[0] += UNKNOWN_ERROR;
            }
            for m in 1..Q {
                extra[m] += (slope[0][m] * dist).abs();
            }
        }
        // Angle: always clamped.
        if out[1] {
            let dist = loc[1].2;
            for m in 0..Q {
                extra[m] += if n[1] > 1 {
                    (slope[1][m] * dist).abs()
                } else {
                    UNKNOWN_ERROR
                };
            }
        }
        // Diameter: power law (boundary slope) under PowerLaw, else clamped.
        if out[2] {
            let dist = loc[2].2;
            if n[2] > 1 {
                let h = self.axes[2].x[loc[2].0 + 1] - self.axes[2].x[loc[2].0];
                if policy == Extrapolation::PowerLaw {
                    val[0] += slope[2][0] * dist;
                    extra[0] += (err[0] + stat[0]) * 2.0 / h * dist.abs();
                } else {
                    extra[0] += (slope[2][0] * dist).abs();
                }
            } else {
                extra[0] += UNKNOWN_ERROR;
            }
            for m in 1..Q {
                extra[m] += (slope[2][m] * dist).abs();
            }
        }
        let e = (val[0].exp() - EROSION_FLOOR).max(0.0);
        let interp_rel = err[0] + extra[0];
        let relative_error = interp_rel + stat[0];
        let e_interp = e * interp_rel.exp_m1();
        let e_stat = e * stat[0];
        let extrapolated = out[0] || out[1] || out[2];
        let en = val[1].clamp(0.0, 1.0);
        let et = val[2].clamp(0.0, 1.0);
        Ok(Answer {
            erosion_rate: e,
            erosion_rate_stderr: (e_stat * e_stat + e_interp * e_interp).sqrt(),
            erosion_rate_stat_stderr: e_stat,
            erosion_rate_interp_error: e_interp,
            relative_error,
            restitution_normal: en,
            restitution_normal_stderr: stat[1] + err[1] + extra[1],
            restitution_tangential: et,
            restitution_tangential_stderr: stat[2] + err[2] + extra[2],
            speed_exponent: exponent,
            speed_exponent_stderr: exponent_stderr,
            covered: !extrapolated && relative_error <= tolerance,
            extrapolated,
            extrapolated_speed: out[0],
            extrapolated_angle: out[1],
            extrapolated_diameter: out[2],
        })
    }

    /// Slopes of every quantity along every axis in the cell (cold path).
    #[cold]
    fn slopes(&self, ax: &[([usize; 2], [f64; 2], [f64; 2]); 3]) -> [[f64; Q]; 3] {
        let mut slope = [[0.0f64; Q]; 3];
        for corner in 0..8usize {
            let b = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
            let node = self.node([ax[0].0[b[0]], ax[1].0[b[1]], ax[2].0[b[2]]]);
            for (d, sd) in slope.iter_mut().enumerate() {
                let mut ws = ax[d].2[b[d]];
                for e in (0..3).filter(|&e| e != d) {
                    ws *= ax[e].1[b[e]];
                }
                for m in 0..Q {
                    sd[m] += ws * node.q[m];
                }
            }
        }
        slope
    }

    fn fit_blend(
        &self,
        la: (usize, f64, f64),
        ld: (usize, f64, f64),
        n: [usize; 3],
    ) -> PowerLawFit {
        let mut ex = 0.0;
        let mut sd = 0.0;
        for (ia, wa) in pair(la, n[1]) {
            for (id, wd) in pair(ld, n[2]) {
                let f = self.fits[ia * n[2] + id];
                ex += wa * wd * f.exponent;
                sd += wa * wd * f.exponent_stderr;
            }
        }
        PowerLawFit {
            exponent: ex,
            exponent_stderr: sd,
            points: n[0],
        }
    }
}

fn pair(l: (usize, f64, f64), n: usize) -> impl Iterator<Item = (usize, f64)> {
    let (i, t, _) = l;
    let v = if n == 1 {
        [(0, 1.0), (0, 0.0)]
    } else {
        [(i, 1.0 - t), (i + 1, t)]
    };
    v.into_iter().filter(|(_, w)| *w != 0.0)
}

/// Counts of a run's lookups: how many were answered, extrapolated and uncovered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LookupCounter {
    /// Lookups answered.
    pub lookups: u64,
    /// Of which outside the sampled box.
    pub extrapolated: u64,
    /// Of which outside the sampled speeds.
    pub extrapolated_speed: u64,
    /// Of which not covered (extrapolated or above tolerance).
    pub uncovered: u64,
}

impl LookupCounter {
    /// Counts one answer.
    #[inline]
    pub fn record(&mut self, a: &Answer) {
        self.lookups += 1;
        self.extrapolated += a.extrapolated as u64;
        self.extrapolated_speed += a.extrapolated_speed as u64;
        self.uncovered += (!a.covered) as u64;
    }
}

#[cfg(test)]
mod tests;
