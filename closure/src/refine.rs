//! Coverage and adaptive refinement: where the table should be sampled next, given the
//! impacts a scene has seen.
//!
//! * [`estimate`]: the total eroded mass Σ mᵢ E(xᵢ) of a ledger of impacts and its
//!   estimated error Σ mᵢ E(xᵢ) (exp(rᵢ) − 1), rᵢ the answer's relative error
//!   (interpolation, extrapolation and statistics, added as if fully correlated: an upper
//!   bound, no cancellation assumed).
//! * [`Lattice`]: the sparse set of points new samples snap to, dyadic (Clenshaw–Curtis
//!   order) in (ln v, α, ln d) over a domain that covers the scene's impacts. Uncovered
//!   impacts are grouped by the basis function of the sample whose support they lie in;
//!   they never become requests of their own, so there is no flood of near-duplicates.
//! * [`Refiner::plan`]: the next candidates, ranked by benefit over cost. The benefit of
//!   refining sample k along axis d is the part of the total's estimated error it
//!   addresses, Σᵢ mᵢ E(xᵢ) ε_{k,d} Φₖ(xᵢ) (erodent mass arriving in its support times the
//!   local uncertainty there); the cost of a micro run at speed v is (v_max / v)^p
//!   ([`RefineOptions::cost_exponent`], default 1: a campaign's impacts are capped
//!   (100–300), and each takes a simulated time that grows as 1/v, the sphere approaching
//!   and indenting more slowly; p = 2 or more models campaigns that instead run until the
//!   slower, smaller erosion is resolved). Slow impacts are therefore served by
//!   extrapolating the power law fitted on faster samples whenever that is cheaper for the
//!   same reduction of the error.
//!
//! A candidate whose ancestors on another axis are missing is replaced by the missing
//! ancestor (the sparse grid stays admissible).

use std::collections::{HashMap, HashSet};

use protocol::ImpactCondition;
use serde::{Deserialize, Serialize};

use crate::interp::{
    Answer, Extrapolation, Interpolator, LookupCounter, QueryError, UNKNOWN_ERROR, coords,
};
use crate::table::ClosureTable;

/// One wall impact of the ledger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Impact {
    /// Where it hit (speed m/s, angle degrees, diameter m).
    pub condition: ImpactCondition,
    /// Erodent mass of the impact, kg.
    pub mass: f64,
}

/// Total eroded mass of a ledger and its estimated error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Σ mᵢ E(xᵢ), kg.
    pub eroded_mass: f64,
    /// Estimated error of `eroded_mass`, kg.
    pub error: f64,
    /// `error / eroded_mass`, dimensionless.
    pub relative_error: f64,
    /// Lookups, extrapolations and uncovered impacts.
    pub counts: LookupCounter,
}

/// The ledger's total eroded mass from the table.
pub fn estimate(
    interp: &Interpolator,
    impacts: &[Impact],
    policy: Extrapolation,
    tolerance: f64,
) -> Result<Estimate, QueryError> {
    let mut counts = LookupCounter::default();
    let (mut total, mut err) = (0.0, 0.0);
    for i in impacts {
        let a = interp.lookup(&i.condition, policy, tolerance)?;
        counts.record(&a);
        total += i.mass * a.erosion_rate;
        err += i.mass * a.erosion_rate * a.relative_error.exp_m1();
    }
    Ok(Estimate {
        eroded_mass: total,
        error: err,
        relative_error: if total > 0.0 { err / total } else { 0.0 },
        counts,
    })
}

/// Lattice coordinate on one axis: level and index (level 0: the middle; level 1: index
/// 0 the low end, 1 the high end; level l ≥ 2: t = (2i + 1) / 2^l).
pub type Node1 = (u8, u32);

/// The dyadic lattice new samples snap to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    /// Lower corner in (ln v, α, ln d).
    pub lo: [f64; 3],
    /// Upper corner in (ln v, α, ln d).
    pub hi: [f64; 3],
    /// Finest level per axis.
    pub max_level: [u8; 3],
}

/// Why a lattice cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LatticeError {
    /// No impacts to cover.
    #[error("no impacts: nothing to refine for")]
    NoImpacts,
    /// An impact or bound is not a valid condition.
    #[error("invalid impact: {0}")]
    Invalid(#[from] protocol::ValidationError),
    /// Bounds in the wrong order.
    #[error("{axis}: lower bound {lo} above upper bound {hi}")]
    Bounds {
        /// Axis.
        axis: &'static str,
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
    },
}

impl Lattice {
    /// A lattice between two corners (speed m/s, angle degrees, diameter m).
    pub fn new(
        lo: ImpactCondition,
        hi: ImpactCondition,
        max_level: [u8; 3],
    ) -> Result<Self, LatticeError> {
        lo.validate()?;
        hi.validate()?;
        let (l, h) = (coords(&lo), coords(&hi));
        for d in 0..3 {
            if l[d] > h[d] {
                return Err(LatticeError::Bounds {
                    axis: crate::interp::AXES[d],
                    lo: [lo.speed, lo.angle, lo.diameter][d],
                    hi: [hi.speed, hi.angle, hi.diameter][d],
                });
            }
        }
        Ok(Self {
            lo: l,
            hi: h,
            max_level,
        })
    }

    /// The box of `impacts`, with speeds below `min_sample_speed` (m/s) left to power-law
    /// extrapolation.
    pub fn covering(
        impacts: &[Impact],
        min_sample_speed: Option<f64>,
        max_level: [u8; 3],
    ) -> Result<Self, LatticeError> {
        let first = impacts.first().ok_or(LatticeError::NoImpacts)?.condition;
        let (mut lo, mut hi) = (first, first);
        for i in impacts {
            i.condition.validate()?;
            let c = i.condition;
            lo.speed = lo.speed.min(c.speed);
            lo.angle = lo.angle.min(c.angle);
            lo.diameter = lo.diameter.min(c.diameter);
            hi.speed = hi.speed.max(c.speed);
            hi.angle = hi.angle.max(c.angle);
            hi.diameter = hi.diameter.max(c.diameter);
        }
        if let Some(v) = min_sample_speed {
            lo.speed = lo.speed.max(v).min(hi.speed);
        }
        Self::new(lo, hi, max_level)
    }

    /// Coordinate of a lattice node on axis `d`.
    pub fn coord(&self, d: usize, n: Node1) -> f64 {
        let t = match n {
            (0, _) => 0.5,
            (1, i) => i as f64,
            (l, i) => (2 * i + 1) as f64 / (1u64 << l) as f64,
        };
        self.lo[d] + t * (self.hi[d] - self.lo[d])
    }

    /// The lattice node at coordinate `u` on axis `d`, if it is one.
    pub fn locate(&self, d: usize, u: f64) -> Option<Node1> {
        let w = self.hi[d] - self.lo[d];
        let tol = 1e-9 * (1.0 + u.abs());
        if w <= 0.0 {
            return ((u - self.lo[d]).abs() < tol).then_some((0, 0));
        }
        let t = (u - self.lo[d]) / w;
        let ttol = tol / w;
        if (t - 0.5).abs() < ttol {
            return Some((0, 0));
        }
        if t.abs() < ttol {
            return Some((1, 0));
        }
        if (t - 1.0).abs() < ttol {
            return Some((1, 1));
        }
        for l in 2..=self.max_level[d].min(40) {
            let s = t * (1u64 << l) as f64;
            let k = s.round();
            if (s - k).abs() < ttol * (1u64 << l) as f64 && k as u64 % 2 == 1 {
                return Some((l, (k as u64 / 2) as u32));
            }
        }
        None
    }

    /// Children of a node on axis `d` (none on a degenerate axis or at the finest level).
    pub fn children(&self, d: usize, n: Node1) -> Vec<Node1> {
        if self.hi[d] <= self.lo[d] || n.0.saturating_add(1) > self.max_level[d] {
            return Vec::new();
        }
        match n {
            (0, _) => vec![(1, 0), (1, 1)],
            (1, i) => vec![(2, i)],
            (l, i) => vec![(l + 1, 2 * i), (l + 1, 2 * i + 1)],
        }
    }

    /// Parent of a node on axis `d` (None for the middle).
    pub fn parent(n: Node1) -> Option<Node1> {
        match n {
            (0, _) => None,
            (1, _) => Some((0, 0)),
            (2, i) => Some((1, i)),
            (l, i) => Some((l - 1, i / 2)),
        }
    }

    /// The condition at a lattice point.
    pub fn condition(&self, p: [Node1; 3]) -> ImpactCondition {
        ImpactCondition {
            speed: self.coord(0, p[0]).exp(),
            angle: self.coord(1, p[1]).clamp(f64::MIN_POSITIVE, 90.0),
            diameter: self.coord(2, p[2]).exp(),
        }
    }

    /// The middle of the box.
    pub fn center(&self) -> [Node1; 3] {
        [(0, 0); 3]
    }

    fn point_of(&self, u: &[f64; 3]) -> Option<[Node1; 3]> {
        Some([
            self.locate(0, u[0])?,
            self.locate(1, u[1])?,
            self.locate(2, u[2])?,
        ])
    }
}

/// Refinement settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RefineOptions {
    /// Target relative error of the total eroded mass, dimensionless.
    pub tolerance: f64,
    /// Micro runs at most (samples requested by the refinement).
    pub budget: usize,
    /// Candidates per planning step (requests in flight at once).
    pub batch: usize,
    /// Exponent p of the run-cost model (v_max / v)^p, dimensionless.
    pub cost_exponent: f64,
    /// Extrapolation policy of the estimate.
    pub policy: Extrapolation,
    /// Stop when this many merged samples in a row improved the estimated error of the
    /// total by less than 2 % of its best value (a failed region that no neighbour can
    /// make up for, or a lattice refined to its finest level where it matters).
    pub stall_after: usize,
    /// When answers are merged and the next samples planned: speed against
    /// reproducibility.
    #[serde(default)]
    pub merge: MergeOrder,
}

/// When the refinement merges answers and plans its next samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MergeOrder {
    /// In rounds: a batch is planned, every answer of it awaited, and the answers merged
    /// in the order they were requested before the next batch is planned. The samples
    /// chosen, the table and the run's result depend only on the conditions, never on
    /// which micro-node answered first (an outage, a slow node or a restart changes
    /// nothing) — but a round waits for its slowest sample while the other nodes idle.
    #[default]
    Rounds,
    /// As they arrive: every answer is merged at once and its freed slot planned anew,
    /// which keeps every node busy; the samples chosen then depend on arrival order
    /// (measured: 51 samples against 50 after a router outage, rate 1.38877 against
    /// 1.38926 mg/kg).
    Arrival,
}

impl std::str::FromStr for MergeOrder {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rounds" => Ok(Self::Rounds),
            "arrival" => Ok(Self::Arrival),
            _ => Err(format!("unknown merge order {s:?} (rounds or arrival)")),
        }
    }
}

impl Default for RefineOptions {
    fn default() -> Self {
        Self {
            tolerance: 0.05,
            budget: 500,
            batch: 4,
            cost_exponent: 1.0,
            policy: Extrapolation::PowerLaw,
            stall_after: 24,
            merge: MergeOrder::Rounds,
        }
    }
}

/// A sample the refinement asks for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Where.
    pub condition: ImpactCondition,
    /// Estimated error of the total it addresses, kg.
    pub benefit: f64,
    /// Relative cost of the micro run, dimensionless (1 at the fastest sampled speed).
    pub cost: f64,
}

/// Plans refinement steps over a [`Lattice`].
#[derive(Debug, Clone)]
pub struct Refiner {
    /// The lattice.
    pub lattice: Lattice,
    /// Settings.
    pub options: RefineOptions,
}

fn key(c: &ImpactCondition) -> [u64; 3] {
    // Conditions are compared after rounding to 1e-9 relative in transformed coordinates.
    let u = coords(c);
    std::array::from_fn(|d| (u[d] * 1e9).round() as i64 as u64)
}

impl Refiner {
    /// A refiner.
    pub fn new(lattice: Lattice, options: RefineOptions) -> Self {
        Self { lattice, options }
    }

    /// Relative cost of a micro run at `speed`, m/s.
    pub fn cost(&self, speed: f64) -> f64 {
        (self.lattice.hi[0].exp() / speed)
            .max(1.0)
            .powf(self.options.cost_exponent)
    }

    /// The next candidates (at most `batch`, best first), none of them already in the
    /// table or in `pending`. Empty when nothing is left to refine on the lattice.
    pub fn plan(
        &self,
        table: &ClosureTable,
        interp: Option<&Interpolator>,
        impacts: &[Impact],
        pending: &[ImpactCondition],
    ) -> Vec<Candidate> {
        let mut have: HashSet<[u64; 3]> = table.samples.iter().map(|s| key(&s.condition)).collect();
        have.extend(pending.iter().map(key));
        let lat = &self.lattice;
        // The initial design first: the middle of the box and both ends of every axis, so
        // that the table's knot hierarchy is the lattice's from the start.
        let initial: Vec<Candidate> = self
            .initial_design()
            .into_iter()
            .map(|c| Candidate {
                condition: c,
                benefit: f64::INFINITY,
                cost: self.cost(c.speed),
            })
            .filter(|c| !have.contains(&key(&c.condition)))
            .collect();
        let interp = match interp {
            Some(i) if initial.is_empty() => i,
            _ => {
                let mut initial = initial;
                initial.truncate(self.options.batch.max(1));
                return initial;
            }
        };
        // Erosion arriving at each impact, from the current table.
        let weights: Vec<([f64; 3], f64)> = impacts
            .iter()
            .map(|i| {
                let e = interp
                    .lookup(&i.condition, self.options.policy, self.options.tolerance)
                    .map(|a: Answer| a.erosion_rate)
                    .unwrap_or(0.0);
                (coords(&i.condition), i.mass * e)
            })
            .collect();
        let knots = interp.knots();
        let single: [bool; 3] = std::array::from_fn(|d| knots[d].len() == 1);
        let mut best: HashMap<[u64; 3], Candidate> = HashMap::new();
        for (k, p) in interp.points().iter().enumerate() {
            let Some(node) = lat.point_of(&p.u) else {
                continue;
            };
            if !(0..3).any(|d| p.missing[d] || single[d]) {
                continue;
            }
            let mass_err: f64 = weights.iter().map(|(u, w)| w * interp.basis(k, u)).sum();
            for d in 0..3 {
                // An axis the table has a single knot on: nothing known beyond it.
                let indicator = if single[d] {
                    UNKNOWN_ERROR
                } else if p.missing[d] {
                    p.axis_indicator[d]
                } else {
                    continue;
                };
                if indicator <= 0.0 {
                    continue;
                }
                let benefit = mass_err * indicator;
                for ch in lat.children(d, node[d]) {
                    let mut q = node;
                    q[d] = ch;
                    let Some(q) = self.admissible(q, &have) else {
                        continue;
                    };
                    let c = lat.condition(q);
                    let kk = key(&c);
                    if have.contains(&kk) {
                        continue;
                    }
                    let cand = Candidate {
                        condition: c,
                        benefit,
                        cost: self.cost(c.speed),
                    };
                    best.entry(kk)
                        .and_modify(|o| {
                            if cand.benefit > o.benefit {
                                *o = cand
                            }
                        })
                        .or_insert(cand);
                }
            }
        }
        let mut v: Vec<Candidate> = best.into_values().collect();
        v.sort_by(|a, b| {
            (b.benefit / b.cost)
                .total_cmp(&(a.benefit / a.cost))
                .then(a.condition.speed.total_cmp(&b.condition.speed))
                .then(a.condition.angle.total_cmp(&b.condition.angle))
                .then(a.condition.diameter.total_cmp(&b.condition.diameter))
        });
        v.truncate(self.options.batch.max(1));
        v
    }

    /// The middle of the box and the two ends of each axis that has extent.
    pub fn initial_design(&self) -> Vec<ImpactCondition> {
        let lat = &self.lattice;
        let mut v = vec![lat.condition(lat.center())];
        for d in 0..3 {
            for ch in lat.children(d, (0, 0)) {
                let mut q = lat.center();
                q[d] = ch;
                v.push(lat.condition(q));
            }
        }
        v
    }

    /// `q` when its parents on every axis exist, else its coarsest missing ancestor.
    fn admissible(&self, q: [Node1; 3], have: &HashSet<[u64; 3]>) -> Option<[Node1; 3]> {
        let mut cur = q;
        'outer: for _ in 0..256 {
            for d in 0..3 {
                if let Some(par) = Lattice::parent(cur[d]) {
                    let mut p = cur;
                    p[d] = par;
                    if !have.contains(&key(&self.lattice.condition(p))) {
                        cur = p;
                        continue 'outer;
                    }
                }
            }
            return Some(cur);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice() -> Lattice {
        Lattice::new(
            ImpactCondition {
                speed: 1.0,
                angle: 10.0,
                diameter: 1e-5,
            },
            ImpactCondition {
                speed: 16.0,
                angle: 90.0,
                diameter: 1e-3,
            },
            [6, 8, 6],
        )
        .unwrap()
    }

    #[test]
    fn lattice_nodes_round_trip_and_nest() {
        let l = lattice();
        for d in 0..3 {
            let mut frontier = vec![(0u8, 0u32)];
            let mut seen = HashSet::new();
            while let Some(n) = frontier.pop() {
                assert!(seen.insert(n), "{n:?} reached twice");
                let u = l.coord(d, n);
                assert_eq!(l.locate(d, u), Some(n), "axis {d} node {n:?}");
                for c in l.children(d, n) {
                    assert_eq!(Lattice::parent(c), Some(n));
                    frontier.push(c);
                }
            }
            // 2^L + 1 nodes up to level L.
            assert_eq!(seen.len(), (1usize << l.max_level[d]) + 1);
        }
        assert_eq!(l.locate(1, 33.3), None);
    }

    #[test]
    fn empty_table_plans_the_initial_design_first() {
        let r = Refiner::new(
            lattice(),
            RefineOptions {
                batch: 10,
                ..RefineOptions::default()
            },
        );
        let t = ClosureTable::new("a", "b");
        let p = r.plan(&t, None, &[], &[]);
        assert_eq!(p.len(), 7);
        let c = p[0].condition;
        assert!((c.speed - 4.0).abs() < 1e-9, "{c:?}");
        assert!((c.angle - 50.0).abs() < 1e-9);
        assert!((c.diameter - 1e-4).abs() < 1e-12);
        for q in &p[1..] {
            let moved = [
                q.condition.speed != 4.0,
                q.condition.angle != 50.0,
                (q.condition.diameter / 1e-4 - 1.0).abs() > 1e-9,
            ];
            assert_eq!(moved.iter().filter(|&&m| m).count(), 1, "{q:?}");
        }
        // Pending: nothing new.
        let pending: Vec<_> = p.iter().map(|c| c.condition).collect();
        assert!(r.plan(&t, None, &[], &pending).is_empty());
    }

    #[test]
    fn slow_runs_cost_more() {
        let r = Refiner::new(lattice(), RefineOptions::default());
        assert!((r.cost(16.0) - 1.0).abs() < 1e-12);
        assert!((r.cost(4.0) - 4.0).abs() < 1e-9);
        assert!((r.cost(32.0) - 1.0).abs() < 1e-12);
    }
}
