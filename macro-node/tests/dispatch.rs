//! Dispatcher rules over the in-memory bus, with nodes played by the test: duplicate and
//! late answers change nothing, an interrupted answer or a stopping node sends the request
//! to another node, a silent node is declared dead.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::sync::Arc;
use std::time::{Duration, Instant};

use macro_node::dispatch::{DispatchOptions, Dispatcher};
use protocol::envelope::{self, Stamper};
use protocol::transport::{MemoryBus, Publisher, Subscriber, Transport};
use protocol::*;

struct FakeNode {
    id: String,
    status: Box<dyn Publisher>,
    requests: Box<dyn Subscriber>,
    responses: Box<dyn Publisher>,
    stamp: Stamper,
}

impl FakeNode {
    fn new(bus: &MemoryBus, t: &Topics, id: &str) -> Self {
        FakeNode {
            id: id.into(),
            status: bus.publisher(&t.status(id).unwrap()).unwrap(),
            requests: bus.subscriber(&t.request(id).unwrap()).unwrap(),
            responses: bus.publisher(&t.response()).unwrap(),
            stamp: Stamper::new(),
        }
    }
    fn beat(&mut self, state: NodeState, current: Option<u64>) {
        let m = Message::NodeStatus(NodeStatus {
            node_id: self.id.clone(),
            host: "test".into(),
            pid: 1,
            state,
            request_id: current,
            progress: 0.0,
            queued: vec![],
            served: 0,
            rejected: RejectCounts::default(),
            capabilities: Capabilities {
                fidelities: vec!["correlation".into()],
                protocol_version: PROTOCOL_VERSION,
            },
        });
        let b = self.stamp.encode(&m, 0.0);
        self.status.put(&b).unwrap();
    }
    fn take_request(&mut self) -> Option<ClosureRequest> {
        let r = self.requests.recv(Duration::from_millis(50)).unwrap()?;
        match envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
            .unwrap()
            .1
        {
            Message::ClosureRequest(q) => Some(q),
            _ => None,
        }
    }
    fn answer(&mut self, req: &ClosureRequest, failure: Option<ClosureFailure>) {
        let r = match failure {
            None => {
                let v = closure::correlation::evaluate(&req.condition, &req.target, &req.sediment)
                    .unwrap();
                ClosureResponse::success(req, &self.id, v, 0.0)
            }
            Some(f) => ClosureResponse::failed(req, &self.id, f, 0.0),
        };
        let b = self.stamp.encode(&Message::ClosureResponse(r), 0.0);
        self.responses.put(&b).unwrap();
    }
}

fn setup(opts: DispatchOptions) -> (MemoryBus, Topics, Dispatcher, u64) {
    let bus = MemoryBus::new();
    let t = Topics::new("disp").unwrap();
    let mut d = Dispatcher::new(
        Arc::new(bus.clone()) as Arc<dyn Transport>,
        t.clone(),
        "run",
        opts,
        None,
    )
    .unwrap();
    let id = d.submit(
        ImpactCondition {
            speed: 10.0,
            angle: 30.0,
            diameter: 1e-4,
        },
        &MaterialCard::builtin("copper-c1020").unwrap(),
        &SedimentCard::builtin("silica").unwrap(),
        Fidelity::Correlation,
    );
    (bus, t, d, id)
}

/// Polls until `f` holds or 5 s pass.
fn until(
    d: &mut Dispatcher,
    done: &mut Vec<ClosureResponse>,
    mut f: impl FnMut(&Dispatcher, &[ClosureResponse]) -> bool,
) {
    let t0 = Instant::now();
    while !f(d, done) {
        assert!(t0.elapsed() < Duration::from_secs(5), "condition never met");
        done.extend(d.poll(Duration::from_millis(10)).unwrap());
    }
}

/// Polls until `node` has received a request, and returns it.
fn next_request(
    d: &mut Dispatcher,
    done: &mut Vec<ClosureResponse>,
    node: &mut FakeNode,
) -> ClosureRequest {
    let mut got = None;
    until(d, done, |_, _| {
        got = got.take().or_else(|| node.take_request());
        got.is_some()
    });
    got.unwrap()
}

#[test]
fn duplicate_and_late_answers_change_nothing() {
    let (bus, t, mut d, id) = setup(DispatchOptions::default());
    let mut a = FakeNode::new(&bus, &t, "a");
    a.beat(NodeState::Idle, None);
    let mut done = Vec::new();
    let req = next_request(&mut d, &mut done, &mut a);
    assert_eq!(req.request_id, id);
    a.answer(&req, None);
    a.answer(&req, None);
    until(&mut d, &mut done, |d, _| {
        d.pending() == 0 && d.stats().ignored_responses >= 1
    });
    a.answer(&req, None); // late
    for _ in 0..5 {
        done.extend(d.poll(Duration::from_millis(10)).unwrap());
    }
    assert_eq!(done.len(), 1, "one completion for one request");
    assert_eq!(d.stats().completed, 1);
    assert_eq!(d.stats().ignored_responses, 2);
}

#[test]
fn interrupted_answer_goes_to_another_node() {
    let (bus, t, mut d, _) = setup(DispatchOptions::default());
    let mut a = FakeNode::new(&bus, &t, "a");
    let mut b = FakeNode::new(&bus, &t, "b");
    a.beat(NodeState::Idle, None);
    let mut done = Vec::new();
    let req = next_request(&mut d, &mut done, &mut a);
    b.beat(NodeState::Idle, None);
    a.answer(
        &req,
        Some(ClosureFailure::Interrupted {
            node_id: "a".into(),
        }),
    );
    let again = next_request(&mut d, &mut done, &mut b);
    assert_eq!(again.request_id, req.request_id);
    b.answer(&again, None);
    until(&mut d, &mut done, |d, _| d.pending() == 0);
    assert_eq!(done.len(), 1);
    assert!(done[0].failure.is_none() && done[0].node_id == "b");
    assert!(d.stats().reassignments >= 1);
}

#[test]
fn stopping_or_silent_nodes_lose_their_requests() {
    let opts = DispatchOptions {
        node_timeout: Duration::from_millis(300),
        ..DispatchOptions::default()
    };
    let (bus, t, mut d, _) = setup(opts);
    let mut a = FakeNode::new(&bus, &t, "a");
    let mut b = FakeNode::new(&bus, &t, "b");
    a.beat(NodeState::Idle, None);
    let mut done = Vec::new();
    next_request(&mut d, &mut done, &mut a);
    // a goes silent; b arrives and keeps beating: after the timeout, b gets the request.
    let t0 = Instant::now();
    let mut again = None;
    while again.is_none() {
        assert!(t0.elapsed() < Duration::from_secs(5));
        b.beat(NodeState::Idle, None);
        done.extend(d.poll(Duration::from_millis(20)).unwrap());
        again = b.take_request();
    }
    assert!(
        t0.elapsed() >= Duration::from_millis(250),
        "not before the timeout"
    );
    assert_eq!(d.stats().nodes_lost, 1);
    // b says it is stopping: the request is free again at once.
    b.beat(NodeState::Stopping, None);
    until(&mut d, &mut done, |d, _| d.stats().nodes_lost == 2);
    assert_eq!(d.nodes_alive(), 0);
    assert_eq!(d.pending(), 1);
}
