//! The dispatcher: a registry of live micro-nodes built from their heartbeats, one node
//! per request, re-assignment when a node dies, stops or loses a request, and responses
//! deduplicated by request id.
//!
//! Rules, in the order [`Dispatcher::poll`] applies them:
//! 1. Heartbeats update the registry; a `Stopping` heartbeat removes the node at once.
//! 2. A response to one of our pending requests completes it, unless it is a transient
//!    failure (`Interrupted`), which puts the request back for another node. Responses
//!    to anything else (late, duplicate, other runs) change nothing and are counted.
//! 3. A node silent for [`DispatchOptions::node_timeout`] is dead: its requests go back.
//!    Over zenoh, a node whose liveliness token vanishes (crash, lost link) is dead at once.
//! 4. A request not listed by its node's heartbeats (running or queued) within
//!    [`DispatchOptions::ack_timeout`] is sent again to the same node; the node answers a
//!    request it already finished from its cache, so re-sending is always safe.
//! 5. Unassigned requests go to the least loaded live node, at most
//!    [`DispatchOptions::max_in_flight`] per node (default 1), so that nodes spawned
//!    later get work.
//!
//! Discovery: over zenoh the dispatcher declares a presence token
//! ([`Topics::dispatcher_alive`]); every micro-node that sees one appear sends a
//! heartbeat at once, and the micro-nodes' own tokens (with history) tell the dispatcher
//! which nodes exist before their heartbeats come. For at most
//! [`DispatchOptions::discovery_grace`] after start, nothing is assigned while a node
//! whose token is known has not sent its status yet, so a sweep that starts beside
//! running nodes spreads over all of them instead of going to the first one heard.
//! Over iceoryx2, heartbeats are kept as history and arrive with the subscription.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::{Duration, Instant};

use protocol::envelope::{self, Stamper};
use protocol::transport::{
    PresenceWatcher, Publisher, Subscriber, Token, Transport, TransportError,
};
use protocol::{
    ClosureRequest, ClosureResponse, Fidelity, ImpactCondition, MaterialCard, Message, NodeState,
    NodeStatus, RejectCounts, RunPhase, RunStatus, SedimentCard, Topics,
};

use crate::pool::WorkerPool;

/// Timing and load limits of the dispatcher.
#[derive(Debug, Clone)]
pub struct DispatchOptions {
    /// A node silent this long is dead.
    pub node_timeout: Duration,
    /// A request its node does not acknowledge this long is re-sent.
    pub ack_timeout: Duration,
    /// Requests outstanding per node. 1 (the default) keeps the queue here, so that a
    /// node that frees up or joins later takes the next request; more hides the round
    /// trip between two requests, at the risk of a long request waiting behind another
    /// on a busy node while a newer node idles.
    pub max_in_flight: usize,
    /// Largest payload accepted, bytes.
    pub max_payload: usize,
    /// After start, how long assignment waits for the status of a node whose presence
    /// token is known (zenoh) but whose heartbeat has not arrived yet.
    pub discovery_grace: Duration,
    /// With no worker pool, say (once per outage) when requests have waited this long
    /// with no micro-node known; `None`: the caller says it.
    pub warn_alone_after: Option<Duration>,
}

impl Default for DispatchOptions {
    fn default() -> Self {
        Self {
            node_timeout: Duration::from_millis(3500),
            ack_timeout: Duration::from_millis(3000),
            max_in_flight: 1,
            max_payload: envelope::DEFAULT_MAX_SIZE,
            discovery_grace: Duration::from_millis(250),
            warn_alone_after: Some(Duration::from_secs(5)),
        }
    }
}

/// Counters of what the dispatcher did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct DispatchStats {
    /// Requests submitted.
    pub submitted: u64,
    /// Requests completed (success or permanent failure).
    pub completed: u64,
    /// Requests moved to another node (death, stop, interruption).
    pub reassignments: u64,
    /// Requests sent again to the same node (not acknowledged in time).
    pub resends: u64,
    /// Responses that changed nothing (late, duplicate, or of other runs).
    pub ignored_responses: u64,
    /// Nodes declared dead.
    pub nodes_lost: u64,
    /// Payloads refused.
    pub rejected: RejectCounts,
}

struct NodeEntry {
    last_seen: Instant,
    status: NodeStatus,
    assigned: BTreeSet<u64>,
}

struct Pending {
    request: ClosureRequest,
    assigned: Option<(String, Instant)>,
    excluded: BTreeSet<String>,
}

/// Dispatcher failure.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// Transport failure.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Invalid name.
    #[error(transparent)]
    Name(#[from] protocol::topics::NameError),
    /// Spawning a local micro-node failed.
    #[error("spawning a micro-node: {0}")]
    Spawn(String),
}

/// Sends closure requests to micro-nodes and collects their answers.
pub struct Dispatcher {
    transport: Arc<dyn Transport>,
    topics: Topics,
    run_id: String,
    opts: DispatchOptions,
    responses: Box<dyn Subscriber>,
    statuses: Box<dyn Subscriber>,
    outboxes: BTreeMap<String, (Box<dyn Publisher>, Stamper)>,
    run_status: (Box<dyn Publisher>, Stamper),
    last_run_status: Option<Instant>,
    nodes: BTreeMap<String, NodeEntry>,
    pending: BTreeMap<u64, Pending>,
    id_base: u64,
    next_id: u64,
    stats: DispatchStats,
    pool: Option<WorkerPool>,
    phase: RunPhase,
    presence: Option<Box<dyn PresenceWatcher>>,
    /// Nodes whose presence token is known but whose status has not arrived, and when
    /// the token was seen.
    announced: BTreeMap<String, Instant>,
    started: Instant,
    /// Every node ever registered, with the time from start to its first status.
    joins: BTreeMap<String, Duration>,
    // Our own presence token: micro-nodes heartbeat at once when it appears.
    _token: Option<Box<dyn Token>>,
    /// Since when requests wait with no node known (no pool), and whether it was said.
    alone_since: Option<(Instant, bool)>,
}

impl Dispatcher {
    /// A dispatcher for run `run_id`, with an optional local worker pool.
    pub fn new(
        transport: Arc<dyn Transport>,
        topics: Topics,
        run_id: &str,
        opts: DispatchOptions,
        pool: Option<WorkerPool>,
    ) -> Result<Self, DispatchError> {
        let responses = transport.subscriber(&topics.response())?;
        let statuses = transport.subscriber(&topics.all_status())?;
        let run_status = (
            transport.publisher(&topics.run_status(run_id)?)?,
            Stamper::new(),
        );
        let presence = transport.watch_presence(&topics.all_alive())?;
        // Declared after the status subscription, so the heartbeats it prompts find it.
        let token = transport.declare_presence(&topics.dispatcher_alive(run_id)?)?;
        Ok(Self {
            transport,
            topics,
            run_id: run_id.into(),
            opts,
            responses,
            statuses,
            outboxes: BTreeMap::new(),
            run_status,
            last_run_status: None,
            nodes: BTreeMap::new(),
            pending: BTreeMap::new(),
            // Request ids are unique across runs sharing a namespace: random high bits.
            id_base: envelope::random_u64() & 0xffff_ffff_0000_0000,
            next_id: 1,
            stats: DispatchStats::default(),
            pool,
            phase: RunPhase::Starting,
            presence,
            announced: BTreeMap::new(),
            started: Instant::now(),
            joins: BTreeMap::new(),
            _token: token,
            alone_since: None,
        })
    }

    /// Sets the phase reported in `RunStatus`.
    pub fn set_phase(&mut self, p: RunPhase) {
        self.phase = p;
        self.last_run_status = None;
    }

    /// Queues one request; returns its id.
    pub fn submit(
        &mut self,
        condition: ImpactCondition,
        target: &MaterialCard,
        sediment: &SedimentCard,
        fidelity: Fidelity,
    ) -> u64 {
        let id = self.id_base | self.next_id;
        self.next_id += 1;
        let request = ClosureRequest {
            request_id: id,
            node_id: String::new(),
            run_id: self.run_id.clone(),
            condition,
            target: target.clone(),
            sediment: sediment.clone(),
            fidelity,
        };
        self.pending.insert(
            id,
            Pending {
                request,
                assigned: None,
                excluded: BTreeSet::new(),
            },
        );
        self.stats.submitted += 1;
        id
    }

    /// Requests not answered yet.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Live micro-nodes.
    pub fn nodes_alive(&self) -> usize {
        self.nodes.len()
    }

    /// Nodes whose presence token is known but whose status has not arrived yet.
    pub fn nodes_announced(&self) -> usize {
        self.announced.len()
    }

    /// Every micro-node registered so far, with the time from this dispatcher's start
    /// to its first status: for nodes that were up before the dispatcher, how long
    /// discovery took.
    pub fn joins(&self) -> &BTreeMap<String, Duration> {
        &self.joins
    }

    /// What happened so far.
    pub fn stats(&self) -> &DispatchStats {
        &self.stats
    }

    /// Progress (0-1) of the requests in flight, by node.
    pub fn node_progress(&self) -> Vec<(String, NodeState, f64)> {
        self.nodes
            .iter()
            .map(|(k, n)| (k.clone(), n.status.state, n.status.progress))
            .collect()
    }

    /// Runs the rules once, waiting up to `wait` for responses; returns the requests
    /// completed in this call (successes and permanent failures).
    pub fn poll(&mut self, wait: Duration) -> Result<Vec<ClosureResponse>, DispatchError> {
        let t_end = Instant::now() + wait;
        let mut done = Vec::new();
        loop {
            self.drain_statuses()?;
            let step = t_end
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(20));
            // Bounded, so that a busy response topic (other runs in the namespace) cannot
            // starve heartbeats, expiry and assignment.
            let batch_end = Instant::now() + Duration::from_millis(20);
            while let Some(rx) = self.responses.recv(step)? {
                self.on_response(&rx.payload, &mut done);
                if self.pending.is_empty() || Instant::now() >= batch_end {
                    break;
                }
            }
            self.expire_nodes();
            self.resend_unacknowledged()?;
            self.assign()?;
            self.grow_pool()?;
            self.warn_if_alone();
            self.publish_run_status();
            if !done.is_empty() || Instant::now() >= t_end || self.pending.is_empty() {
                return Ok(done);
            }
        }
    }

    fn drain_presence(&mut self) {
        let mut lost = Vec::new();
        if let Some(w) = &mut self.presence {
            while let Some(p) = w.try_recv() {
                // erosion/<ns>/micro/<node>/alive
                let Some(node) = p.key.split('/').nth(3) else {
                    continue;
                };
                tracing::debug!(
                    "presence token {}: {}",
                    p.key,
                    if p.alive { "alive" } else { "lost" }
                );
                if p.alive {
                    if !self.nodes.contains_key(node) {
                        self.announced.insert(node.to_string(), Instant::now());
                    }
                } else {
                    self.announced.remove(node);
                    lost.push(node.to_string());
                }
            }
        }
        for node in lost {
            self.forget_node(&node, "presence token lost");
        }
    }

    fn drain_statuses(&mut self) -> Result<(), DispatchError> {
        self.drain_presence();
        while let Some(rx) = self.statuses.recv(Duration::ZERO)? {
            let st = match envelope::decode(&rx.payload, self.opts.max_payload) {
                Ok((_, Message::NodeStatus(s))) => s,
                Ok((h, _)) => {
                    self.stats.rejected.other += 1;
                    tracing::warn!("{}: not a NodeStatus ({:?})", rx.topic, h.kind);
                    continue;
                }
                Err(e) => {
                    e.count(&mut self.stats.rejected);
                    tracing::warn!("{}: refused heartbeat: {e}", rx.topic);
                    continue;
                }
            };
            if st.state == NodeState::Stopping {
                self.announced.remove(&st.node_id);
                self.forget_node(&st.node_id.clone(), "stopping");
                continue;
            }
            if let Some(pool) = &mut self.pool {
                pool.seen(&st.node_id);
            }
            self.announced.remove(&st.node_id);
            let since_start = self.started.elapsed();
            self.joins.entry(st.node_id.clone()).or_insert(since_start);
            let entry = self.nodes.entry(st.node_id.clone()).or_insert_with(|| {
                tracing::info!(
                    "micro-node {} joined (host {}, pid {})",
                    st.node_id,
                    st.host,
                    st.pid
                );
                NodeEntry {
                    last_seen: Instant::now(),
                    status: st.clone(),
                    assigned: BTreeSet::new(),
                }
            });
            entry.last_seen = Instant::now();
            entry.status = st;
        }
        Ok(())
    }

    fn on_response(&mut self, payload: &[u8], done: &mut Vec<ClosureResponse>) {
        let r = match envelope::decode(payload, self.opts.max_payload) {
            Ok((_, Message::ClosureResponse(r))) => r,
            Ok(_) => {
                self.stats.rejected.other += 1;
                return;
            }
            Err(e) => {
                e.count(&mut self.stats.rejected);
                tracing::warn!("refused response payload: {e}");
                return;
            }
        };
        if r.run_id != self.run_id || !self.pending.contains_key(&r.request_id) {
            self.stats.ignored_responses += 1;
            if let Some(f) = r.failure.as_ref().filter(|_| r.request_id == 0) {
                tracing::warn!("micro-node {} could not read a request: {f}", r.node_id);
            }
            return;
        }
        if let Some(n) = self.nodes.get_mut(&r.node_id) {
            n.assigned.remove(&r.request_id);
        }
        if let Some(f) = r.failure.as_ref().filter(|f| f.is_transient()) {
            tracing::info!("request {:#x}: {f}; re-assigning", r.request_id);
            if let Some(p) = self.pending.get_mut(&r.request_id) {
                if let Some((node, _)) = p.assigned.take() {
                    p.excluded.insert(node);
                }
                self.stats.reassignments += 1;
            }
            return;
        }
        // An answer from a node other than the assignee (after a re-assignment) is as good.
        if let Some(p) = self.pending.remove(&r.request_id)
            && let Some((node, _)) = p.assigned
            && let Some(n) = self.nodes.get_mut(&node)
        {
            n.assigned.remove(&r.request_id);
        }
        self.stats.completed += 1;
        done.push(r);
    }

    fn forget_node(&mut self, node: &str, why: &str) {
        let Some(entry) = self.nodes.remove(node) else {
            return;
        };
        tracing::info!(
            "micro-node {node} left ({why}); re-assigning {} request(s)",
            entry.assigned.len()
        );
        self.stats.nodes_lost += 1;
        for id in entry.assigned {
            if let Some(p) = self.pending.get_mut(&id) {
                p.assigned = None;
                p.excluded.insert(node.to_string());
                self.stats.reassignments += 1;
            }
        }
        self.outboxes.remove(node);
    }

    fn expire_nodes(&mut self) {
        let dead: Vec<String> = self
            .nodes
            .iter()
            .filter(|(_, n)| n.last_seen.elapsed() > self.opts.node_timeout)
            .map(|(k, _)| k.clone())
            .collect();
        for d in dead {
            self.forget_node(&d, "heartbeat timeout");
        }
    }

    fn send(&mut self, node: &str, req: &ClosureRequest) -> Result<(), DispatchError> {
        if !self.outboxes.contains_key(node) {
            let p = self.transport.publisher(&self.topics.request(node)?)?;
            self.outboxes.insert(node.to_string(), (p, Stamper::new()));
        }
        if let Some((p, stamp)) = self.outboxes.get_mut(node) {
            let bytes = stamp.encode(&Message::ClosureRequest(req.clone()), 0.0);
            p.put(&bytes)?;
        }
        Ok(())
    }

    fn resend_unacknowledged(&mut self) -> Result<(), DispatchError> {
        let mut again = Vec::new();
        for (id, p) in &self.pending {
            let Some((node, at)) = &p.assigned else {
                continue;
            };
            let Some(n) = self.nodes.get(node) else {
                continue;
            };
            let listed = n.status.request_id == Some(*id) || n.status.queued.contains(id);
            if !listed && at.elapsed() > self.opts.ack_timeout {
                again.push((*id, node.clone()));
            }
        }
        for (id, node) in again {
            let req = match self.pending.get_mut(&id) {
                Some(p) => {
                    p.assigned = Some((node.clone(), Instant::now()));
                    p.request.clone()
                }
                None => continue,
            };
            tracing::info!("request {id:#x} not acknowledged by {node}; sending again");
            self.stats.resends += 1;
            self.send(&node, &req)?;
        }
        Ok(())
    }

    fn assign(&mut self) -> Result<(), DispatchError> {
        // A node we know exists but have not heard from yet: wait for it, briefly.
        if self.discovering() {
            return Ok(());
        }
        let unassigned: Vec<u64> = self
            .pending
            .iter()
            .filter(|(_, p)| p.assigned.is_none())
            .map(|(k, _)| *k)
            .collect();
        for id in unassigned {
            let Some(p) = self.pending.get(&id) else {
                continue;
            };
            let fidelity = p.request.fidelity.name().to_string();
            let choice = self
                .nodes
                .iter()
                .filter(|(k, n)| {
                    n.assigned.len() < self.opts.max_in_flight
                        && n.status.capabilities.fidelities.contains(&fidelity)
                        && (!p.excluded.contains(*k) || p.excluded.len() >= self.nodes.len())
                })
                .min_by_key(|(k, n)| (n.assigned.len(), (*k).clone()))
                .map(|(k, _)| k.clone());
            let Some(node) = choice else { continue };
            let mut req = p.request.clone();
            req.node_id = node.clone();
            if let Some(p) = self.pending.get_mut(&id) {
                p.request.node_id = node.clone();
                p.assigned = Some((node.clone(), Instant::now()));
            }
            if let Some(n) = self.nodes.get_mut(&node) {
                n.assigned.insert(id);
            }
            self.send(&node, &req)?;
        }
        Ok(())
    }

    /// Whether assignment is holding back for a node whose token came before its status.
    fn discovering(&self) -> bool {
        !self.announced.is_empty() && self.started.elapsed() < self.opts.discovery_grace
    }

    /// Requests that wait with no micro-node and no pool to start one would wait
    /// silently forever (a mistyped namespace, nodes on another transport, a router
    /// they cannot reach): say so once per such outage, naming where the nodes must be.
    fn warn_if_alone(&mut self) {
        let Some(after) = self.opts.warn_alone_after else {
            return;
        };
        if self.pool.is_some() || self.pending.is_empty() || self.nodes_alive() > 0 {
            self.alone_since = None;
            return;
        }
        let (since, said) = self.alone_since.get_or_insert((Instant::now(), false));
        if !*said && since.elapsed() >= after {
            *said = true;
            tracing::warn!(
                "{} request(s) have waited {:.0} s with no micro-node known on {} ({}): start `micro-node serve` there, or drop --no-spawn; they wait",
                self.pending.len(),
                since.elapsed().as_secs_f64(),
                self.topics.all_status(),
                if !self.joins.is_empty() {
                    "every node known is lost"
                } else if !self.announced.is_empty() {
                    "a node's presence token is known, but no heartbeat came"
                } else {
                    "none has announced itself"
                }
            );
        }
    }

    fn grow_pool(&mut self) -> Result<(), DispatchError> {
        // A node known to exist will take the work: spawning one now would be waste.
        if self.discovering() {
            return Ok(());
        }
        let waiting = self
            .pending
            .values()
            .filter(|p| p.assigned.is_none())
            .count();
        if let Some(pool) = &mut self.pool {
            pool.reap();
            if waiting > 0 {
                pool.spawn_for(waiting).map_err(DispatchError::Spawn)?;
            }
        }
        Ok(())
    }

    fn publish_run_status(&mut self) {
        if self
            .last_run_status
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        self.last_run_status = Some(Instant::now());
        let s = RunStatus {
            run_id: self.run_id.clone(),
            phase: self.phase,
            requests_total: self.stats.submitted,
            requests_done: self.stats.completed,
            requests_pending: self.pending.len() as u64,
            reassignments: self.stats.reassignments,
            nodes_alive: self.nodes.len() as u32,
            sediments: 0,
            impacts: 0,
        };
        let bytes = self.run_status.1.encode(&Message::RunStatus(s), 0.0);
        if let Err(e) = self.run_status.0.put(&bytes) {
            tracing::warn!("run status: {e}");
        }
    }

    /// Stops the local workers (SIGTERM, then SIGKILL after a grace period).
    pub fn shutdown(&mut self) {
        self.last_run_status = None;
        self.publish_run_status();
        if let Some(pool) = &mut self.pool {
            pool.shutdown();
        }
    }
}

impl Drop for Dispatcher {
    fn drop(&mut self) {
        if let Some(pool) = &mut self.pool {
            pool.shutdown();
        }
    }
}
