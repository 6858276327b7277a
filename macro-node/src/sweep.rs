//! A grid of closure requests run to completion over the dispatcher, with progress.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use closure::table::{ClosureTable, TableError};
use protocol::{ClosureResponse, Fidelity, ImpactCondition, MaterialCard, RunPhase, SedimentCard};

use crate::dispatch::{DispatchError, Dispatcher};

/// The grid of a sweep.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Speeds, m/s.
    pub speeds: Vec<f64>,
    /// Angles from the surface, degrees.
    pub angles: Vec<f64>,
    /// Diameters, m.
    pub diameters: Vec<f64>,
}

impl Grid {
    /// Every condition, speed-major.
    pub fn conditions(&self) -> Vec<ImpactCondition> {
        let mut out = Vec::new();
        for &speed in &self.speeds {
            for &angle in &self.angles {
                for &diameter in &self.diameters {
                    out.push(ImpactCondition {
                        speed,
                        angle,
                        diameter,
                    });
                }
            }
        }
        out
    }
}

/// How a sweep ended.
#[derive(Debug)]
pub struct SweepOutcome {
    /// The table: the base table's samples, then the sweep's new ones in grid order.
    pub table: ClosureTable,
    /// Samples the sweep added.
    pub merged: usize,
    /// Answers for a condition and fidelity the base table already had (kept as they
    /// were).
    pub duplicates: usize,
    /// Whether the table was written (not when no answer could be merged: an existing
    /// file is then left as it was).
    pub written: bool,
    /// Permanent failures.
    pub failures: Vec<ClosureResponse>,
    /// Requests not answered (stopped or timed out).
    pub unanswered: usize,
    /// Wall time, s.
    pub wall_time: f64,
    /// Answers by the micro-node that gave them.
    pub served_by: std::collections::BTreeMap<String, usize>,
    /// Every micro-node the dispatcher registered, with the time from its start to the
    /// node's first status, s.
    pub joins: std::collections::BTreeMap<String, f64>,
}

/// Sweep failure.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Dispatcher failure.
    #[error(transparent)]
    Dispatch(#[from] DispatchError),
    /// Writing the table failed.
    #[error(transparent)]
    Table(#[from] TableError),
}

/// What a sweep reports while it runs.
pub trait Progress {
    /// `done` of `total` answered, with the number of live nodes.
    fn update(&mut self, done: usize, total: usize, nodes: usize);
}

impl Progress for () {
    fn update(&mut self, _: usize, _: usize, _: usize) {}
}

/// Runs `grid` to completion (or until `stop`, or `timeout`), merging the answers into
/// `base` (a table of the same pair: the output's earlier content, or an empty one) and
/// saving it to `out` every second and at the end, so that nothing answered is lost.
/// Nothing is written until a first answer is merged: a sweep that no node answered
/// leaves `out` as it was. The caller checks that `out` is writable beforehand.
#[allow(clippy::too_many_arguments)]
pub fn run_sweep(
    d: &mut Dispatcher,
    grid: &Grid,
    target: &MaterialCard,
    sediment: &SedimentCard,
    fidelity: Fidelity,
    base: ClosureTable,
    out: &Path,
    stop: &Arc<AtomicBool>,
    timeout: Option<Duration>,
    progress: &mut dyn Progress,
) -> Result<SweepOutcome, SweepError> {
    let t0 = Instant::now();
    assert!(
        base.target == target.name && base.sediment == sediment.name,
        "the base table is of the sweep's pair"
    );
    let conditions = grid.conditions();
    d.set_phase(RunPhase::Sweeping);
    let order: Vec<u64> = conditions
        .iter()
        .map(|c| d.submit(*c, target, sediment, fidelity))
        .collect();
    let mut answers: std::collections::BTreeMap<u64, ClosureResponse> = Default::default();
    let mut last_save = Instant::now();
    let mut dirty = false;
    let mut written = false;
    let total = order.len();
    progress.update(0, total, d.nodes_alive());
    while d.pending() > 0
        && !stop.load(Ordering::Relaxed)
        && timeout.is_none_or(|t| t0.elapsed() < t)
    {
        for r in d.poll(Duration::from_millis(200))? {
            // Said once, when it arrives (the table is re-merged every second).
            if let Err(e) = ClosureTable::sample_from(&r) {
                tracing::warn!("request {:#x} not in the table: {e}", r.request_id);
            }
            answers.insert(r.request_id, r);
            dirty = true;
        }
        progress.update(answers.len(), total, d.nodes_alive());
        if dirty && last_save.elapsed() > Duration::from_secs(1) {
            let m = merge(&base, &order, &answers, false);
            if m.merged > 0 {
                m.table.save(out)?;
                written = true;
            }
            last_save = Instant::now();
            dirty = false;
        }
    }
    d.set_phase(if d.pending() == 0 {
        RunPhase::Done
    } else {
        RunPhase::Failed
    });
    // Publishes the final run status; an answer that came with it counts too.
    for r in d.poll(Duration::ZERO)? {
        answers.insert(r.request_id, r);
    }
    let m = merge(&base, &order, &answers, true);
    if m.merged > 0 {
        m.table.save(out)?;
        written = true;
    }
    let mut served_by = std::collections::BTreeMap::new();
    for r in answers.values() {
        *served_by.entry(r.node_id.clone()).or_insert(0) += 1;
    }
    Ok(SweepOutcome {
        served_by,
        joins: d
            .joins()
            .iter()
            .map(|(k, t)| (k.clone(), t.as_secs_f64()))
            .collect(),
        table: m.table,
        merged: m.merged,
        duplicates: m.duplicates,
        written,
        failures: m.failures,
        unanswered: d.pending(),
        wall_time: t0.elapsed().as_secs_f64(),
    })
}

struct Merge {
    table: ClosureTable,
    merged: usize,
    duplicates: usize,
    failures: Vec<ClosureResponse>,
}

/// `base` with the answers' samples added in grid order; `say`: warn of samples the
/// table refused (the last merge only: the table is re-merged every second).
fn merge(
    base: &ClosureTable,
    order: &[u64],
    answers: &std::collections::BTreeMap<u64, ClosureResponse>,
    say: bool,
) -> Merge {
    let mut m = Merge {
        table: base.clone(),
        merged: 0,
        duplicates: 0,
        failures: Vec::new(),
    };
    for id in order {
        let Some(r) = answers.get(id) else { continue };
        match ClosureTable::sample_from(r).and_then(|s| m.table.insert(s)) {
            Ok(true) => m.merged += 1,
            Ok(false) => m.duplicates += 1,
            Err(e) => {
                if say && ClosureTable::sample_from(r).is_ok() {
                    // A sample the table refused (a failed answer was said on arrival).
                    tracing::warn!("request {id:#x} not in the table: {e}");
                }
                m.failures.push(r.clone());
            }
        }
    }
    m
}
