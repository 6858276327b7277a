//! The refinement driver: plans samples with [`closure::refine::Refiner`], submits them
//! to a [`Sampler`] (the dispatcher and its micro-nodes, or an in-process truth in the
//! study), merges answers in rounds or as they arrive ([`MergeOrder`]; idempotent: a
//! duplicate or late answer changes nothing), re-evaluates the ledger's total, and stops
//! when its estimated error is under the tolerance, the budget of micro runs is spent, or
//! the lattice has nothing left.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use closure::interp::{InterpError, Interpolator, QueryError};
use closure::refine::{Estimate, Impact, MergeOrder, Refiner, estimate};
use closure::table::{ClosureTable, Sample, TableError};
use protocol::{Fidelity, ImpactCondition, MaterialCard, RunPhase, SedimentCard};
use serde::Serialize;

use crate::dispatch::{DispatchError, Dispatcher};

/// An answer from a sampler: a sample, or the condition and why it failed.
pub type Answered = Result<Sample, (ImpactCondition, String)>;

/// Where samples come from.
pub trait Sampler {
    /// Asks for one sample.
    fn submit(&mut self, c: ImpactCondition) -> Result<(), RefineError>;
    /// Answers that arrived within `wait`.
    fn poll(&mut self, wait: Duration) -> Result<Vec<Answered>, RefineError>;
}

/// Refinement failure.
#[derive(Debug, thiserror::Error)]
pub enum RefineError {
    /// The dispatcher failed.
    #[error(transparent)]
    Dispatch(#[from] DispatchError),
    /// The table could not be saved.
    #[error(transparent)]
    Table(#[from] TableError),
    /// A ledger impact is not a valid query.
    #[error(transparent)]
    Query(#[from] QueryError),
    /// The table cannot be interpolated.
    #[error(transparent)]
    Interp(#[from] InterpError),
    /// The ledger's impacts do not make a lattice.
    #[error(transparent)]
    Lattice(#[from] closure::refine::LatticeError),
}

/// Why the driver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Estimated error of the total under the tolerance.
    Tolerance,
    /// Budget of micro runs spent.
    Budget,
    /// Nothing left to refine on the lattice (finest level everywhere it matters).
    Exhausted,
    /// The estimate stopped improving ([`closure::refine::RefineOptions::stall_after`]).
    Stalled,
    /// Interrupted.
    Stopped,
    /// Ran past its time limit.
    Timeout,
}

/// How a refinement ended.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct DriveOutcome {
    /// Samples requested.
    pub runs: usize,
    /// Of which answered with a sample merged into the table.
    pub merged: usize,
    /// Of which failed (never merged).
    pub failures: usize,
    /// Requested but unanswered when the driver stopped.
    pub abandoned: usize,
    /// Relative cost of the runs requested (sum of [`Refiner::cost`]).
    pub cost: f64,
    /// Final estimate of the ledger's total.
    pub estimate: Option<Estimate>,
    /// Why it stopped.
    pub stopped: StopReason,
    /// (runs answered, estimated relative error) after each merge.
    pub history: Vec<(usize, f64)>,
}

/// Called after every merge with the table, the new estimate of the total, and the
/// driver's state (what a resumed refinement needs besides the table).
pub type OnMerge<'a> =
    dyn FnMut(&ClosureTable, Option<&Estimate>, &DriveState) -> Result<(), RefineError> + 'a;

/// The driver's counters after a merge, without the requests still in flight: with the
/// table of the same moment, `drive` resumed from it continues as the uninterrupted
/// driver would (in rounds, exactly: a merge ends a round).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct DriveState {
    /// Samples requested and answered (merged or failed).
    pub runs: usize,
    /// Of which merged.
    pub merged: usize,
    /// Of which failed.
    pub failures: usize,
    /// Conditions that failed (never asked again).
    pub failed: Vec<ImpactCondition>,
    /// Relative cost of the answered runs.
    pub cost: f64,
    /// (runs merged, estimated relative error) after each merge.
    pub history: Vec<(usize, f64)>,
    /// Best estimated relative error so far (the stall rule; none before a first
    /// estimate).
    pub best: Option<f64>,
    /// Samples merged when `best` was reached.
    pub merged_at_best: usize,
}

/// Runs the refinement loop on `table` for the ledger `impacts`. `on_merge` is called
/// after every batch of merged answers (to save the table, show progress). With `drain`,
/// the answers still on their way when the loop stops are waited for (up to
/// [`DRAIN_LIMIT`]) and merged too — unless it stopped on its time limit or a signal.
#[allow(clippy::too_many_arguments)]
pub fn drive(
    refiner: &Refiner,
    table: &mut ClosureTable,
    impacts: &[Impact],
    sampler: &mut dyn Sampler,
    stop: &AtomicBool,
    timeout: Option<Duration>,
    drain: bool,
    resume: Option<&DriveState>,
    on_merge: &mut OnMerge<'_>,
) -> Result<DriveOutcome, RefineError> {
    let t0 = Instant::now();
    let opts = refiner.options;
    let mut pending: Vec<ImpactCondition> = Vec::new();
    // Σ cost of the requests in `pending`.
    let mut pending_cost: Vec<f64> = Vec::new();
    let mut failed: Vec<ImpactCondition> = resume.map(|r| r.failed.clone()).unwrap_or_default();
    let mut out = DriveOutcome {
        runs: resume.map_or(0, |r| r.runs),
        merged: resume.map_or(0, |r| r.merged),
        failures: resume.map_or(0, |r| r.failures),
        abandoned: 0,
        cost: resume.map_or(0.0, |r| r.cost),
        estimate: None,
        stopped: StopReason::Exhausted,
        history: resume.map(|r| r.history.clone()).unwrap_or_default(),
    };
    // Resumed: the estimate of this table is already in the history.
    let mut resumed = resume.is_some();
    let mut dirty = true;
    // Rounds: the batch in flight in request order, and its answers held until whole.
    let (mut round, mut held): (Vec<ImpactCondition>, Vec<Answered>) = (Vec::new(), Vec::new());
    let mut interp: Option<Interpolator> = None;
    let (mut best, mut merged_at_best) = resume.map_or((f64::INFINITY, 0), |r| {
        (r.best.unwrap_or(f64::INFINITY), r.merged_at_best)
    });
    // A round that only failed changes no estimate but must be saved (its failures are
    // never asked again).
    let mut save = false;
    let mut since_best = out.merged - merged_at_best.min(out.merged);
    let state_of = |out: &DriveOutcome,
                    pending: &[ImpactCondition],
                    pending_cost: &[f64],
                    failed: &[ImpactCondition],
                    best: f64,
                    merged_at_best: usize| DriveState {
        runs: out.runs - pending.len(),
        merged: out.merged,
        failures: out.failures,
        failed: failed.to_vec(),
        cost: out.cost - pending_cost.iter().sum::<f64>(),
        history: out.history.clone(),
        best: best.is_finite().then_some(best),
        merged_at_best,
    };
    loop {
        if save && !dirty {
            let state = state_of(&out, &pending, &pending_cost, &failed, best, merged_at_best);
            on_merge(table, out.estimate.as_ref(), &state)?;
        }
        save = false;
        if dirty {
            interp = if table.samples.is_empty() {
                None
            } else {
                Some(Interpolator::new(table)?)
            };
            out.estimate = interp
                .as_ref()
                .map(|i| estimate(i, impacts, opts.policy, opts.tolerance))
                .transpose()?;
            if let Some(e) = &out.estimate
                && !resumed
            {
                out.history.push((out.merged, e.relative_error));
                if e.relative_error < 0.98 * best {
                    best = e.relative_error;
                    merged_at_best = out.merged;
                }
                since_best = out.merged - merged_at_best;
            }
            resumed = false;
            let state = state_of(&out, &pending, &pending_cost, &failed, best, merged_at_best);
            on_merge(table, out.estimate.as_ref(), &state)?;
            dirty = false;
        }
        if out
            .estimate
            .is_some_and(|e| e.relative_error <= opts.tolerance)
        {
            out.stopped = StopReason::Tolerance;
            break;
        }
        if stop.load(Ordering::Relaxed) {
            out.stopped = StopReason::Stopped;
            break;
        }
        if since_best >= opts.stall_after.max(1) {
            out.stopped = StopReason::Stalled;
            break;
        }
        if timeout.is_some_and(|t| t0.elapsed() > t) {
            out.stopped = StopReason::Timeout;
            break;
        }
        let room = opts
            .batch
            .max(1)
            .saturating_sub(pending.len())
            .min(opts.budget.saturating_sub(out.runs));
        // In rounds, the next batch is planned only once the last one is merged whole.
        let between_rounds = opts.merge == MergeOrder::Arrival || pending.is_empty();
        if room > 0 && between_rounds {
            round.clear();
            let mut skip = pending.clone();
            skip.extend(failed.iter().copied());
            let plan = refiner.plan(table, interp.as_ref(), impacts, &skip);
            for c in plan.into_iter().take(room) {
                sampler.submit(c.condition)?;
                pending.push(c.condition);
                pending_cost.push(c.cost);
                round.push(c.condition);
                out.runs += 1;
                out.cost += c.cost;
            }
        }
        if pending.is_empty() {
            out.stopped = if out.runs >= opts.budget {
                StopReason::Budget
            } else {
                StopReason::Exhausted
            };
            break;
        }
        let answers = sampler.poll(Duration::from_millis(200))?;
        let failures_before = out.failures;
        match opts.merge {
            MergeOrder::Arrival => {
                dirty |= merge(
                    answers,
                    &mut pending,
                    &mut pending_cost,
                    &mut failed,
                    table,
                    &mut out,
                );
            }
            MergeOrder::Rounds => {
                held.extend(answers);
                let answered = |c: &ImpactCondition| held.iter().any(|a| condition(a) == *c);
                if pending.iter().all(answered) {
                    // The round is whole: merge it in the order it was requested (a
                    // duplicate or late answer sorts last and is skipped).
                    let rank = |a: &Answered| {
                        round
                            .iter()
                            .position(|c| *c == condition(a))
                            .unwrap_or(usize::MAX)
                    };
                    let mut batch = std::mem::take(&mut held);
                    batch.sort_by_key(rank);
                    dirty |= merge(
                        batch,
                        &mut pending,
                        &mut pending_cost,
                        &mut failed,
                        table,
                        &mut out,
                    );
                }
            }
        }
        save |= out.failures != failures_before;
    }
    let (merged_before, failures_before) = (out.merged, out.failures);
    if !held.is_empty() {
        // Stopped inside a round (a timeout or a signal): its answers so far count.
        held.sort_by_key(|a| round.iter().position(|c| *c == condition(a)));
        merge(
            held,
            &mut pending,
            &mut pending_cost,
            &mut failed,
            table,
            &mut out,
        );
    }
    if drain && !matches!(out.stopped, StopReason::Timeout | StopReason::Stopped) {
        // Answers still on their way are merged too, so that the table holds every answer
        // of the run (what a recording of it replays).
        let t1 = Instant::now();
        // (In rounds nothing is pending here: every stop but a timeout or a signal comes
        // between rounds.)
        while !pending.is_empty() && !stop.load(Ordering::Relaxed) && t1.elapsed() < DRAIN_LIMIT {
            merge(
                sampler.poll(Duration::from_millis(200))?,
                &mut pending,
                &mut pending_cost,
                &mut failed,
                table,
                &mut out,
            );
        }
    }
    if (out.merged, out.failures) != (merged_before, failures_before) {
        // Answers merged after the loop (a partial round, the drain): the estimate of
        // the table as it is, and the table saved with it.
        if let Some(i) = (out.merged > 0)
            .then(|| Interpolator::new(table))
            .transpose()?
        {
            out.estimate = Some(estimate(&i, impacts, opts.policy, opts.tolerance)?);
        }
        let state = state_of(&out, &pending, &pending_cost, &failed, best, merged_at_best);
        on_merge(table, out.estimate.as_ref(), &state)?;
    }
    out.abandoned = pending.len();
    Ok(out)
}

/// Longest wait for answers still on their way when draining.
pub const DRAIN_LIMIT: Duration = Duration::from_secs(30);

/// The condition an answer is for.
fn condition(a: &Answered) -> ImpactCondition {
    match a {
        Ok(s) => s.condition,
        Err((c, _)) => *c,
    }
}

/// Merges answers into the table; true when something was merged.
fn merge(
    answers: Vec<Answered>,
    pending: &mut Vec<ImpactCondition>,
    pending_cost: &mut Vec<f64>,
    failed: &mut Vec<ImpactCondition>,
    table: &mut ClosureTable,
    out: &mut DriveOutcome,
) -> bool {
    let mut dirty = false;
    for a in answers {
        let c = condition(&a);
        let Some(pos) = pending.iter().position(|p| *p == c) else {
            continue; // late or duplicated answer
        };
        pending.swap_remove(pos);
        pending_cost.swap_remove(pos);
        match a
            .map_err(|(_, e)| e)
            .and_then(|s| table.insert(s).map_err(|e| e.to_string()))
        {
            Ok(_) => {
                out.merged += 1;
                dirty = true;
            }
            Err(e) => {
                tracing::warn!("sample at {c} not merged: {e}");
                out.failures += 1;
                failed.push(c);
            }
        }
    }
    dirty
}

/// A [`Sampler`] over the dispatcher: every candidate becomes a closure request to a
/// micro-node.
pub struct DispatchSampler<'a> {
    /// The dispatcher.
    pub dispatcher: &'a mut Dispatcher,
    /// Target card.
    pub target: MaterialCard,
    /// Sediment card.
    pub sediment: SedimentCard,
    /// Fidelity asked for.
    pub fidelity: Fidelity,
}

impl Sampler for DispatchSampler<'_> {
    fn submit(&mut self, c: ImpactCondition) -> Result<(), RefineError> {
        self.dispatcher.set_phase(RunPhase::Refining);
        self.dispatcher
            .submit(c, &self.target, &self.sediment, self.fidelity);
        Ok(())
    }

    fn poll(&mut self, wait: Duration) -> Result<Vec<Answered>, RefineError> {
        Ok(self
            .dispatcher
            .poll(wait)?
            .into_iter()
            .map(|r| ClosureTable::sample_from(&r).map_err(|e| (r.condition, e.to_string())))
            .collect())
    }
}
