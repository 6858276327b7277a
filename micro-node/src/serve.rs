//! The serving loop of `micro-node serve`.
//!
//! * Subscribes to `erosion/<ns>/micro/<id>/request`; requests addressed to another node
//!   are ignored, malformed payloads are counted by reason and logged, never fatal.
//! * Requests are queued and computed one at a time by a worker thread, which publishes
//!   each response on `erosion/<ns>/closure/response`.
//! * A request already queued or running is not queued twice; one already answered gets
//!   its cached response again (so a re-sent request is harmless).
//! * Heartbeats (`NodeStatus`) at a fixed period and on every state change.
//! * Stop (SIGINT/SIGTERM): the running request and every queued one are answered with
//!   `Interrupted`, a last `Stopping` heartbeat goes out, and the loop returns.
//! * `idle_exit`: returns after that long with nothing to do.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use protocol::envelope::{self, DecodeError, Stamper};
use protocol::transport::{Publisher, Transport, TransportError};
use protocol::{
    ClosureFailure, ClosureRequest, ClosureResponse, Message, NodeState, NodeStatus, RejectCounts,
    Topics,
};

use crate::compute::{Control, capabilities, compute};

/// Settings of the serving loop.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// This node's id.
    pub node_id: String,
    /// Exit after this long idle.
    pub idle_exit: Option<Duration>,
    /// Heartbeat period.
    pub heartbeat: Duration,
    /// How long the node listens for another node's heartbeats under its id before it
    /// serves (zero: it does not; the pool's workers carry the run's random id).
    pub claim_wait: Duration,
    /// Largest payload accepted, bytes.
    pub max_payload: usize,
    /// Artificial delay per request, ms (tests only).
    pub test_delay_ms: u64,
    /// How long the node stays on the bus after its last message before it exits.
    pub linger: Duration,
    /// Directory of the FVPM campaigns' checkpoints (none: no checkpoints).
    pub checkpoint_dir: Option<std::path::PathBuf>,
    /// The knobs of the FVPM campaigns that requests do not carry.
    pub campaign: crate::compute::CampaignOptions,
}

impl ServeOptions {
    /// Defaults for node `id`: 1 Hz heartbeats, a 2 s claim of the id, 1 MiB payloads, no
    /// idle exit.
    pub fn new(id: &str) -> Self {
        Self {
            node_id: id.into(),
            idle_exit: None,
            heartbeat: Duration::from_secs(1),
            claim_wait: Duration::from_secs(2),
            max_payload: envelope::DEFAULT_MAX_SIZE,
            test_delay_ms: 0,
            linger: Duration::from_millis(300),
            checkpoint_dir: None,
            campaign: crate::compute::CampaignOptions::default(),
        }
    }
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// Stop flag (signal).
    Signal,
    /// Idle for `idle_exit`.
    Idle,
}

impl StopReason {
    /// In words, for the log.
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::Signal => "signal",
            StopReason::Idle => "idle",
        }
    }
}

/// What the loop did.
#[derive(Debug, Clone)]
pub struct ServeReport {
    /// Why it ended.
    pub reason: StopReason,
    /// Requests answered.
    pub served: u64,
    /// Payloads refused.
    pub rejected: RejectCounts,
}

/// A serving loop failure (only the transport can fail it).
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Transport failure.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Invalid node id.
    #[error(transparent)]
    Name(#[from] protocol::topics::NameError),
    /// Another live node already serves under this id.
    #[error(
        "node id {node_id:?} is already served by pid {pid} on host {host} (its heartbeats \
         arrive on this bus); stop that node or choose another --node-id"
    )]
    Duplicate {
        /// The contested id.
        node_id: String,
        /// Host of the node that holds it.
        host: String,
        /// Its process id.
        pid: u32,
    },
}

/// The first heartbeat on `beats`, within `wait`, of a live node other than this process
/// serving under `node`.
fn other_holder(
    beats: &mut dyn protocol::transport::Subscriber,
    node: &str,
    host: &str,
    wait: Duration,
) -> Result<Option<NodeStatus>, TransportError> {
    let until = Instant::now() + wait;
    loop {
        let left = until.saturating_duration_since(Instant::now());
        let Some(rx) = beats.recv(left)? else {
            if left.is_zero() {
                return Ok(None);
            }
            continue;
        };
        if let Ok((_, Message::NodeStatus(s))) =
            envelope::decode(&rx.payload, envelope::DEFAULT_MAX_SIZE)
            && s.node_id == node
            && s.state != NodeState::Stopping
            && (s.host != host || s.pid != std::process::id())
        {
            return Ok(Some(s));
        }
        if left.is_zero() {
            return Ok(None);
        }
    }
}

#[derive(Default)]
struct State {
    queue: VecDeque<ClosureRequest>,
    current: Option<u64>,
    done: VecDeque<ClosureResponse>,
    served: u64,
    stopping: bool,
    idle_since: Option<Instant>,
    changed: bool,
}

const DONE_CACHE: usize = 1024;

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
    ctl: Control,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A poisoned lock only means a worker panicked mid-update; the state stays usable.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

struct Outbox {
    publisher: Box<dyn Publisher>,
    stamp: Stamper,
}

impl Outbox {
    fn send(&mut self, m: &Message) {
        let bytes = self.stamp.encode(m, 0.0);
        if let Err(e) = self.publisher.put(&bytes) {
            tracing::error!("publish on {} failed: {e}", self.publisher.topic());
        }
    }
}

/// Computes queued requests until stopped; hands its publisher back, because with shared
/// memory the last answer lives in that publisher's memory until subscribers read it.
fn worker(shared: Arc<Shared>, mut out: Outbox, node_id: String) -> Outbox {
    loop {
        let req = {
            let mut st = shared.lock();
            loop {
                if st.stopping {
                    return out;
                }
                if let Some(r) = st.queue.pop_front() {
                    st.current = Some(r.request_id);
                    st.changed = true;
                    break r;
                }
                st = shared.wake.wait(st).unwrap_or_else(|p| p.into_inner());
            }
        };
        let resp = compute(&req, &node_id, &shared.ctl);
        out.send(&Message::ClosureResponse(resp.clone()));
        let mut st = shared.lock();
        st.current = None;
        st.served += 1;
        st.changed = true;
        if st.queue.is_empty() {
            st.idle_since = Some(Instant::now());
        }
        st.done.push_back(resp);
        if st.done.len() > DONE_CACHE {
            st.done.pop_front();
        }
    }
}

/// Serves requests until `stop` is set or the node has been idle for `idle_exit`.
pub fn serve(
    transport: Arc<dyn Transport>,
    topics: &Topics,
    opts: &ServeOptions,
    stop: Arc<AtomicBool>,
) -> Result<ServeReport, ServeError> {
    let node = opts.node_id.as_str();
    let host = hostname();
    // An id is claimed before anything is published under it: a second node with the same
    // id would take the same requests, and its Stopping heartbeat would unregister the first.
    let mut beats = transport.subscriber(&topics.status(node)?)?;
    if !opts.claim_wait.is_zero()
        && let Some(s) = other_holder(beats.as_mut(), node, &host, opts.claim_wait)?
    {
        return Err(ServeError::Duplicate {
            node_id: node.into(),
            host: s.host,
            pid: s.pid,
        });
    }
    let mut requests = transport.subscriber(&topics.request(node)?)?;
    // Where the transport has presence tokens (zenoh), a crash is seen by the dispatcher
    // at once instead of after the heartbeat timeout.
    let presence = transport.declare_presence(&topics.alive(node)?)?;
    // A dispatcher that appears gets a heartbeat at once, not at the next period.
    let mut dispatchers = transport.watch_presence(&topics.all_dispatchers_alive())?;
    let mut status = Outbox {
        publisher: transport.publisher(&topics.status(node)?)?,
        stamp: Stamper::new(),
    };
    let mut replies = Outbox {
        publisher: transport.publisher(&topics.response())?,
        stamp: Stamper::new(),
    };
    let worker_out = Outbox {
        publisher: transport.publisher(&topics.response())?,
        stamp: Stamper::new(),
    };
    let shared = Arc::new(Shared {
        state: Mutex::new(State {
            idle_since: Some(Instant::now()),
            ..Default::default()
        }),
        wake: Condvar::new(),
        ctl: Control {
            checkpoint_dir: opts.checkpoint_dir.clone(),
            campaign: opts.campaign,
            ..Control::default()
        },
    });
    shared
        .ctl
        .test_delay_ms
        .store(opts.test_delay_ms, Ordering::Relaxed);
    let handle = {
        let (s, id) = (shared.clone(), opts.node_id.clone());
        std::thread::Builder::new()
            .name("closure-worker".into())
            .spawn(move || worker(s, worker_out, id))
            .map_err(|e| TransportError::Open {
                backend: "thread",
                reason: e.to_string(),
            })?
    };
    let mut rejected = RejectCounts::default();
    let mut warned_twin = false;
    let mut last_beat: Option<Instant> = None;
    let heartbeat =
        |st: &State, rejected: RejectCounts, state: NodeState, out: &mut Outbox, ctl: &Control| {
            out.send(&Message::NodeStatus(NodeStatus {
                node_id: opts.node_id.clone(),
                host: host.clone(),
                pid: std::process::id(),
                state,
                request_id: st.current,
                progress: if st.current.is_some() {
                    ctl.progress()
                } else {
                    0.0
                },
                queued: st.queue.iter().map(|r| r.request_id).collect(),
                served: st.served,
                rejected,
                capabilities: capabilities(),
            }));
        };
    tracing::info!(
        "micro-node {node} serving on {} ({})",
        topics.request(node)?,
        transport.kind()
    );
    let reason = loop {
        if stop.load(Ordering::Relaxed) {
            break StopReason::Signal;
        }
        {
            let mut st = shared.lock();
            let busy = st.current.is_some() || !st.queue.is_empty();
            if let (Some(limit), Some(since), false) = (opts.idle_exit, st.idle_since, busy)
                && since.elapsed() >= limit
            {
                break StopReason::Idle;
            }
            let mut greet = false;
            if let Some(w) = &mut dispatchers {
                while let Some(p) = w.try_recv() {
                    greet |= p.alive;
                }
            }
            if greet || st.changed || last_beat.is_none_or(|t| t.elapsed() >= opts.heartbeat) {
                st.changed = false;
                let state = if busy {
                    NodeState::Busy
                } else {
                    NodeState::Idle
                };
                heartbeat(&st, rejected, state, &mut status, &shared.ctl);
                last_beat = Some(Instant::now());
            }
        }
        // Two nodes that started within one claim of each other both serve: say so.
        if let Some(s) = other_holder(beats.as_mut(), node, &host, Duration::ZERO)?
            && !warned_twin
        {
            tracing::error!(
                "node id {node} is also served by pid {} on host {}: requests to it are computed twice; stop one of them",
                s.pid,
                s.host
            );
            warned_twin = true;
        }
        // 20 ms: the longest a heartbeat that a new dispatcher asks for waits.
        let Some(rx) = requests.recv(Duration::from_millis(20))? else {
            continue;
        };
        let req = match envelope::decode(&rx.payload, opts.max_payload) {
            Ok((_, Message::ClosureRequest(r))) => r,
            Ok((h, _)) => {
                let e = DecodeError::WrongKind {
                    expected: protocol::MessageKind::ClosureRequest,
                    got: h.kind,
                };
                e.count(&mut rejected);
                tracing::warn!("{}: refused payload: {e}", rx.topic);
                continue;
            }
            Err(e) => {
                e.count(&mut rejected);
                tracing::warn!(
                    "{}: refused {}-byte payload: {e}",
                    rx.topic,
                    rx.payload.len()
                );
                if let DecodeError::VersionMismatch { got, expected } = e {
                    // Answer in our version, so the sender learns why it gets no result.
                    let r = ClosureResponse::unanswerable(
                        node,
                        ClosureFailure::VersionMismatch { got, expected },
                    );
                    replies.send(&Message::ClosureResponse(r));
                }
                shared.lock().changed = true;
                continue;
            }
        };
        if req.node_id != opts.node_id {
            tracing::debug!(
                "ignoring request {} addressed to {}",
                req.request_id,
                req.node_id
            );
            continue;
        }
        let mut st = shared.lock();
        if st.current == Some(req.request_id)
            || st.queue.iter().any(|q| q.request_id == req.request_id)
        {
            continue;
        }
        if let Some(done) = st.done.iter().find(|d| d.request_id == req.request_id) {
            let again = Message::ClosureResponse(done.clone());
            drop(st);
            replies.send(&again);
            continue;
        }
        st.queue.push_back(req);
        st.idle_since = None;
        st.changed = true;
        shared.wake.notify_one();
    };
    // Stop: interrupt the running request, answer the queued ones, say goodbye.
    shared.ctl.cancel.store(true, Ordering::Relaxed);
    let queued: Vec<ClosureRequest> = {
        let mut st = shared.lock();
        st.stopping = true;
        st.queue.drain(..).collect()
    };
    shared.wake.notify_all();
    let worker_out = handle.join().ok();
    for q in &queued {
        replies.send(&Message::ClosureResponse(ClosureResponse::failed(
            q,
            node,
            ClosureFailure::Interrupted {
                node_id: node.into(),
            },
            0.0,
        )));
    }
    let st = shared.lock();
    heartbeat(&st, rejected, NodeState::Stopping, &mut status, &shared.ctl);
    tracing::info!(
        "micro-node {node} stopping ({}): served {}, refused {rejected}",
        reason.describe(),
        st.served
    );
    // With shared memory a sample lives in its publisher's memory: stay a moment so that
    // subscribers take the last answers and heartbeat before this process unmaps them.
    std::thread::sleep(opts.linger);
    // The token goes last, after the final heartbeat and answers.
    drop(worker_out);
    drop(presence);
    Ok(ServeReport {
        reason,
        served: st.served,
        rejected,
    })
}

/// This host's name (for status messages).
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}
