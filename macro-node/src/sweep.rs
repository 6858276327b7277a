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
    /// The table (successful samples, grid order).
    pub table: ClosureTable,
    /// Permanent failures.
    pub failures: Vec<ClosureResponse>,
    /// Requests not answered (stopped or timed out).
    pub unanswered: usize,
    /// Wall time, s.
    pub wall_time: f64,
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

/// Runs `grid` to completion (or until `stop`, or `timeout`), saving the table to `out`
/// every second and at the end, so that nothing answered is lost.
#[allow(clippy::too_many_arguments)]
pub fn run_sweep(
    d: &mut Dispatcher,
    grid: &Grid,
    target: &MaterialCard,
    sediment: &SedimentCard,
    fidelity: Fidelity,
    out: &Path,
    stop: &Arc<AtomicBool>,
    timeout: Option<Duration>,
    progress: &mut dyn Progress,
) -> Result<SweepOutcome, SweepError> {
    let t0 = Instant::now();
    // Fail on an unwritable output before any work is done.
    ClosureTable::new(&target.name, &sediment.name).save(out)?;
    let conditions = grid.conditions();
    d.set_phase(RunPhase::Sweeping);
    let order: Vec<u64> = conditions
        .iter()
        .map(|c| d.submit(*c, target, sediment, fidelity))
        .collect();
    let mut answers: std::collections::BTreeMap<u64, ClosureResponse> = Default::default();
    let mut last_save = Instant::now();
    let mut dirty = false;
    let total = order.len();
    progress.update(0, total, d.nodes_alive());
    while d.pending() > 0
        && !stop.load(Ordering::Relaxed)
        && timeout.is_none_or(|t| t0.elapsed() < t)
    {
        for r in d.poll(Duration::from_millis(200))? {
            answers.insert(r.request_id, r);
            dirty = true;
        }
        progress.update(answers.len(), total, d.nodes_alive());
        if dirty && last_save.elapsed() > Duration::from_secs(1) {
            table_of(&order, &answers, target, sediment).0.save(out)?;
            last_save = Instant::now();
            dirty = false;
        }
    }
    d.set_phase(if d.pending() == 0 {
        RunPhase::Done
    } else {
        RunPhase::Failed
    });
    let _ = d.poll(Duration::ZERO)?;
    let (table, failures) = table_of(&order, &answers, target, sediment);
    table.save(out)?;
    Ok(SweepOutcome {
        table,
        failures,
        unanswered: d.pending(),
        wall_time: t0.elapsed().as_secs_f64(),
    })
}

fn table_of(
    order: &[u64],
    answers: &std::collections::BTreeMap<u64, ClosureResponse>,
    target: &MaterialCard,
    sediment: &SedimentCard,
) -> (ClosureTable, Vec<ClosureResponse>) {
    let mut t = ClosureTable::new(&target.name, &sediment.name);
    let mut failures = Vec::new();
    for id in order {
        let Some(r) = answers.get(id) else { continue };
        match ClosureTable::sample_from(r).and_then(|s| t.insert(s)) {
            Ok(_) => {}
            Err(e) => {
                tracing::warn!("request {id:#x} not in the table: {e}");
                failures.push(r.clone());
            }
        }
    }
    (t, failures)
}
