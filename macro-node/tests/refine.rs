//! The refinement driver over the dispatcher and the in-memory bus, with a micro-node
//! played by a thread that answers every request twice (a duplicate must change nothing)
//! and fails one of them (a failure is never merged nor asked again); and the closure
//! study's goals on both truths.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use closure::refine::{Lattice, RefineOptions, Refiner};
use closure::table::ClosureTable;
use macro_node::dispatch::{DispatchOptions, Dispatcher};
use macro_node::refine::{DispatchSampler, DriveOutcome, StopReason, drive};
use macro_node::study::{self, TruthKind};
use protocol::envelope::{self, Stamper};
use protocol::transport::{MemoryBus, Transport};
use protocol::*;

/// A node that answers with the correlation, twice, and fails its `fail_nth` request.
fn spawn_node(
    bus: MemoryBus,
    t: Topics,
    stop: Arc<AtomicBool>,
    fail_nth: usize,
) -> std::thread::JoinHandle<usize> {
    std::thread::spawn(move || {
        let id = "refine-node";
        let mut status = bus.publisher(&t.status(id).unwrap()).unwrap();
        let mut requests = bus.subscriber(&t.request(id).unwrap()).unwrap();
        let mut responses = bus.publisher(&t.response()).unwrap();
        let mut stamp = Stamper::new();
        let mut served = 0usize;
        let mut last_beat = std::time::Instant::now() - Duration::from_secs(1);
        while !stop.load(Ordering::Relaxed) {
            if last_beat.elapsed() > Duration::from_millis(100) {
                let m = Message::NodeStatus(NodeStatus {
                    node_id: id.into(),
                    host: "test".into(),
                    pid: 1,
                    state: NodeState::Idle,
                    request_id: None,
                    progress: 0.0,
                    queued: vec![],
                    served: served as u64,
                    rejected: RejectCounts::default(),
                    capabilities: Capabilities {
                        fidelities: vec!["correlation".into()],
                        protocol_version: PROTOCOL_VERSION,
                    },
                });
                status.put(&stamp.encode(&m, 0.0)).unwrap();
                last_beat = std::time::Instant::now();
            }
            let Some(r) = requests.recv(Duration::from_millis(20)).unwrap() else {
                continue;
            };
            let Message::ClosureRequest(q) =
                envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
                    .unwrap()
                    .1
            else {
                continue;
            };
            served += 1;
            let resp = if served == fail_nth {
                ClosureResponse::failed(
                    &q,
                    id,
                    ClosureFailure::Unsupported {
                        what: "test failure".into(),
                    },
                    0.0,
                )
            } else {
                let v =
                    closure::correlation::evaluate(&q.condition, &q.target, &q.sediment).unwrap();
                ClosureResponse::success(&q, id, v, 0.0)
            };
            let b = stamp.encode(&Message::ClosureResponse(resp), 0.0);
            responses.put(&b).unwrap();
            responses.put(&b).unwrap();
        }
        served
    })
}

fn refine_over_bus(ns: &str, fail_nth: usize) -> (DriveOutcome, ClosureTable, usize, f64, usize) {
    let bus = MemoryBus::new();
    let t = Topics::new(ns).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let node = spawn_node(bus.clone(), t.clone(), stop.clone(), fail_nth);
    let mut d = Dispatcher::new(
        Arc::new(bus.clone()) as Arc<dyn Transport>,
        t.clone(),
        "refine-run",
        DispatchOptions::default(),
        None,
    )
    .unwrap();
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    let sand = SedimentCard::builtin("silica").unwrap();
    let impacts = study::sample_impacts(4000, 3, sand.density);
    let lattice = Lattice::covering(&impacts, Some(2.0), [5, 7, 5]).unwrap();
    let refiner = Refiner::new(lattice, RefineOptions::default());
    let mut table = ClosureTable::new(&cu.name, &sand.name);
    let mut merges = 0usize;
    let never = AtomicBool::new(false);
    let out = {
        let mut sampler = DispatchSampler {
            dispatcher: &mut d,
            target: cu.clone(),
            sediment: sand.clone(),
            fidelity: Fidelity::Correlation,
        };
        drive(
            &refiner,
            &mut table,
            &impacts,
            &mut sampler,
            &never,
            Some(Duration::from_secs(60)),
            false,
            None,
            &mut |_, _, _| {
                merges += 1;
                Ok(())
            },
        )
        .unwrap()
    };
    stop.store(true, Ordering::Relaxed);
    let served = node.join().unwrap();
    let truth: f64 = impacts
        .iter()
        .map(|i| {
            i.mass
                * closure::oka::erosion_rate(
                    &cu,
                    i.condition.speed,
                    i.condition.angle,
                    i.condition.diameter,
                )
        })
        .sum();
    (out, table, served, truth, merges)
}

#[test]
fn refinement_over_the_dispatcher_reaches_the_tolerance() {
    let (out, table, served, truth, merges) = refine_over_bus("refine-ok", usize::MAX);
    assert_eq!(out.stopped, StopReason::Tolerance, "{out:?}");
    assert_eq!(out.failures, 0, "{out:?}");
    assert_eq!(out.merged, table.samples.len());
    assert_eq!(out.runs, out.merged + out.failures + out.abandoned);
    assert!(served >= out.runs - out.abandoned);
    assert!(merges > 1);
    let est = out.estimate.unwrap();
    assert!(est.relative_error <= 0.05);
    // The actual error against the correlation (what the node answered) is within the
    // estimate.
    let actual = (est.eroded_mass - truth).abs() / truth;
    assert!(
        actual <= est.relative_error,
        "actual {actual} estimated {}",
        est.relative_error
    );
    // Every sample is unique and the history of the estimate ends under the tolerance.
    let mut conds: Vec<_> = table
        .samples
        .iter()
        .map(|s| format!("{:?}", s.condition))
        .collect();
    conds.sort();
    conds.dedup();
    assert_eq!(conds.len(), table.samples.len());
    assert!(out.history.last().unwrap().1 <= 0.05);
}

#[test]
fn a_failed_sample_is_never_merged_nor_asked_again() {
    // The 10th request fails: its region stays uncertain; the loop stops (on the
    // tolerance, or when the estimate stalls) without spending the whole budget.
    let (out, table, served, _, _) = refine_over_bus("refine-fail", 10);
    assert_eq!(out.failures, 1, "{out:?}");
    assert!(
        matches!(out.stopped, StopReason::Tolerance | StopReason::Stalled),
        "{out:?}"
    );
    assert!(out.runs < RefineOptions::default().budget, "{out:?}");
    assert_eq!(out.merged, table.samples.len());
    assert!(
        served <= out.runs,
        "{served} served for {} runs: a condition was asked twice",
        out.runs
    );
}

#[test]
fn the_study_meets_its_goals_on_both_truths() {
    for kind in [TruthKind::Correlation, TruthKind::SyntheticPeak] {
        let mut o = study::default_options(kind, 0.05);
        o.trials = 5;
        let r = study::run(&o).unwrap();
        let ratio = r.run_ratio.unwrap();
        assert!(
            ratio <= 1.0 / 3.0,
            "{kind:?}: adaptive {} uniform {:?}",
            r.adaptive_runs,
            r.uniform_runs
        );
        assert!(r.bound_rate >= 0.9, "{kind:?}: bound rate {}", r.bound_rate);
        assert!(
            r.adaptive_error <= 0.05 && r.adaptive_estimated_error <= 0.05,
            "{r:?}"
        );
        assert!(r.uniform_error.unwrap() <= 0.05);
        for t in &r.trials {
            assert_eq!(t.stopped, StopReason::Tolerance, "{kind:?} {t:?}");
        }
    }
}

/// A sampler whose answers arrive in a random order: each poll releases a random part
/// of what it holds, shuffled (seeded).
struct Shuffled<'a> {
    inner: study::TruthSampler<'a>,
    held: Vec<macro_node::refine::Answered>,
    state: u64,
}

impl Shuffled<'_> {
    fn next(&mut self) -> u64 {
        // SplitMix64.
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

impl macro_node::refine::Sampler for Shuffled<'_> {
    fn submit(&mut self, c: ImpactCondition) -> Result<(), macro_node::refine::RefineError> {
        self.inner.submit(c)
    }
    fn poll(
        &mut self,
        wait: Duration,
    ) -> Result<Vec<macro_node::refine::Answered>, macro_node::refine::RefineError> {
        let mut fresh = self.inner.poll(wait)?;
        self.held.append(&mut fresh);
        let n = self.held.len();
        if n == 0 {
            return Ok(vec![]);
        }
        let take = 1 + (self.next() % n as u64) as usize;
        let mut out = Vec::with_capacity(take);
        for _ in 0..take {
            let i = (self.next() % self.held.len() as u64) as usize;
            out.push(self.held.swap_remove(i));
        }
        Ok(out)
    }
}

/// (condition, values) of every sample, in table order; and the outcome's counts.
fn refine_shuffled(
    merge: closure::refine::MergeOrder,
    seed: u64,
) -> (Vec<String>, usize, StopReason) {
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    let sand = SedimentCard::builtin("silica").unwrap();
    let truth = study::Truth {
        kind: TruthKind::SyntheticPeak,
        target: cu.clone(),
        sediment: sand.clone(),
    };
    let impacts = study::sample_impacts(4000, 3, sand.density);
    let lattice = Lattice::covering(&impacts, Some(2.0), [5, 7, 5]).unwrap();
    let refiner = Refiner::new(
        lattice,
        RefineOptions {
            batch: 6,
            merge,
            ..RefineOptions::default()
        },
    );
    let mut table = ClosureTable::new(&cu.name, &sand.name);
    let mut sampler = Shuffled {
        inner: study::TruthSampler::new(&truth),
        held: vec![],
        state: seed,
    };
    let never = AtomicBool::new(false);
    let out = drive(
        &refiner,
        &mut table,
        &impacts,
        &mut sampler,
        &never,
        None,
        false,
        None,
        &mut |_, _, state| {
            // Every state a checkpoint would hold reads back as written (the first,
            // before any estimate, included).
            let text = serde_json::to_string(state).unwrap();
            let back: macro_node::refine::DriveState = serde_json::from_str(&text).unwrap();
            assert_eq!(&back, state);
            Ok(())
        },
    )
    .unwrap();
    let samples = table
        .samples
        .iter()
        .map(|s| format!("{:?} {:?}", s.condition, s.values))
        .collect();
    (samples, out.runs, out.stopped)
}

#[test]
fn in_rounds_the_samples_do_not_depend_on_the_order_answers_arrive() {
    use closure::refine::MergeOrder;
    let first = refine_shuffled(MergeOrder::Rounds, 1);
    assert_eq!(first.2, StopReason::Tolerance, "{first:?}");
    for seed in 2..6 {
        let other = refine_shuffled(MergeOrder::Rounds, seed);
        assert_eq!(other, first, "answer order {seed} changed the refinement");
    }
    // As they arrive, the order decides (this is what `rounds` fixes); how much is
    // reported, not asserted — any order may happen to give the same samples.
    let differ = (1..6)
        .filter(|&s| refine_shuffled(MergeOrder::Arrival, s).0 != first.0)
        .count();
    eprintln!("arrival order: {differ} of 5 orders chose other samples than the rounds");
}
