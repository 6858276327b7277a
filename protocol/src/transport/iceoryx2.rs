//! iceoryx2 backend: one publish-subscribe service of `[u8]` slices per topic, plus one
//! event service (`erosion/wake`) that every publisher notifies after each send, so that
//! subscribers sleep in the kernel instead of spinning.
//!
//! * Service limits are raised above the iceoryx2 defaults (2 publishers, buffer 2).
//! * No silent overwrite: a publisher facing a full subscriber buffer retries for up to
//!   [`Iceoryx2Qos::max_block`], then drops the sample for that subscriber only.
//! * Slices grow on demand (power-of-two allocation), up to [`TRANSPORT_MAX_PAYLOAD`].
//! * Dead nodes left by crashed processes are cleaned up when a transport opens.
//! * Pattern subscribers discover new services under their pattern every
//!   [`Iceoryx2Qos::discovery_period`] (and on every wake-up that brought nothing).
//! * Late subscribers (a recorder discovering a new topic) still get what was sent
//!   before they connected: each service keeps a history of [`Iceoryx2Qos::history`]
//!   samples, and a maintenance thread connects every publisher to new subscribers every
//!   [`Iceoryx2Qos::connection_period`], which is when iceoryx2 delivers that history.

use std::collections::HashSet;
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPub;
use iceoryx2::port::subscriber::Subscriber as IoxSub;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use super::{
    Publisher, Received, Subscriber, TRANSPORT_MAX_PAYLOAD, Transport, TransportError,
    TransportKind, has_wildcard,
};
use crate::topics::matches;

type Svc = ipc_threadsafe::Service;
const BACKEND: &str = "iceoryx2";
const WAKE_SERVICE: &str = "erosion/wake";

/// Service limits and buffer sizes.
#[derive(Debug, Clone)]
pub struct Iceoryx2Qos {
    /// Publishers per topic.
    pub max_publishers: usize,
    /// Subscribers per topic.
    pub max_subscribers: usize,
    /// Samples a subscriber buffers before the oldest is overwritten.
    pub buffer_size: usize,
    /// Initial slice length of a publisher, bytes (grows on demand).
    pub initial_slice_len: usize,
    /// How often a pattern subscriber looks for new services.
    pub discovery_period: Duration,
    /// Samples kept per publisher for subscribers that connect late.
    pub history: usize,
    /// How often publishers connect to new subscribers (and deliver their history).
    pub connection_period: Duration,
    /// How long a receive polls before it sleeps on the wake-up event. Speed against
    /// CPU: a reply that arrives within this window skips a kernel wake-up, which costs
    /// 10-80 µs on this VM (more when the peer runs on the other core); each receive
    /// that finds nothing burns this much CPU before sleeping.
    pub spin_before_wait: Duration,
    /// How long a publisher waits for a subscriber whose buffer is full before that
    /// subscriber loses the sample. A busy recorder slows publishers down by at most this
    /// much per message instead of losing data; a stuck one cannot stall the simulation
    /// for longer. Receivers count what was lost from sequence gaps.
    pub max_block: Duration,
}

impl Default for Iceoryx2Qos {
    fn default() -> Self {
        Self {
            max_publishers: 64,
            max_subscribers: 8,
            buffer_size: 256,
            initial_slice_len: 4096,
            discovery_period: Duration::from_millis(100),
            history: 32,
            connection_period: Duration::from_millis(50),
            spin_before_wait: Duration::from_micros(50),
            max_block: Duration::from_millis(20),
        }
    }
}

/// Shared-memory transport for processes on one host.
pub struct Iceoryx2Transport {
    node: Arc<Node<Svc>>,
    qos: Iceoryx2Qos,
    notifier: Arc<Notifier<Svc>>,
    wake: iceoryx2::service::port_factory::event::PortFactory<Svc>,
    publishers: Arc<Registry>,
    maintenance: Mutex<Option<std::thread::JoinHandle<()>>>,
}

type Registry = Mutex<Vec<Weak<IoxPub<Svc, [u8], ()>>>>;

/// Connects live publishers to new subscribers until the transport is dropped.
fn maintain(
    registry: Weak<Registry>,
    node: Weak<Node<Svc>>,
    notifier: Arc<Notifier<Svc>>,
    period: Duration,
) {
    let mut last_cleanup = Instant::now();
    while let Some(reg) = registry.upgrade() {
        if last_cleanup.elapsed() >= Duration::from_secs(1) {
            // Ports of crashed processes would otherwise hold samples (and make
            // publishers wait on their full buffers) until someone else cleans up.
            if let Some(n) = node.upgrade() {
                let _ = n.try_cleanup_dead_nodes();
            }
            last_cleanup = Instant::now();
        }
        {
            let mut list = reg.lock().unwrap_or_else(|p| p.into_inner());
            list.retain(|w| w.strong_count() > 0);
            for p in list.iter().filter_map(Weak::upgrade) {
                let _ = p.update_connections();
            }
        }
        drop(reg);
        let _ = notifier.notify();
        std::thread::sleep(period);
    }
}

fn err_open(e: impl std::fmt::Debug) -> TransportError {
    TransportError::Open {
        backend: BACKEND,
        reason: format!("{e:?}"),
    }
}

/// A port failure on `topic`, from any iceoryx2 error.
fn port_err<E: std::fmt::Debug>(topic: &str) -> impl FnOnce(E) -> TransportError + '_ {
    move |e| TransportError::Port {
        backend: BACKEND,
        topic: topic.into(),
        reason: format!("{e:?}"),
    }
}

fn service_name(topic: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(topic).map_err(|e| TransportError::Topic {
        backend: BACKEND,
        topic: topic.to_string(),
        reason: format!("{e:?}"),
    })
}

impl Iceoryx2Transport {
    /// Creates the iceoryx2 node `name` and removes what dead nodes left behind.
    pub fn open(name: &str, qos: Iceoryx2Qos) -> Result<Self, TransportError> {
        // iceoryx2 warns on stdout that no config file exists; defaults are what we want.
        if std::env::var_os("IOX2_LOG_LEVEL").is_none() {
            set_log_level(LogLevel::Error);
        }
        let node_name = NodeName::new(name).map_err(err_open)?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Svc>()
            .map_err(err_open)?;
        let _ = node.try_cleanup_dead_nodes();
        let wake = node
            .service_builder(&service_name(WAKE_SERVICE)?)
            .event()
            .max_listeners(512)
            .max_notifiers(512)
            .max_nodes(512)
            .open_or_create()
            .map_err(err_open)?;
        let notifier = wake.notifier_builder().create().map_err(err_open)?;
        Ok(Self {
            node: Arc::new(node),
            qos,
            notifier: Arc::new(notifier),
            wake,
            publishers: Arc::new(Mutex::new(Vec::new())),
            maintenance: Mutex::new(None),
        })
    }

    fn pubsub(&self, topic: &str) -> Result<PubSubFactory<Svc, [u8], ()>, TransportError> {
        Self::pubsub_with(&self.node, &self.qos, topic)
    }
}

struct IoxPublisher {
    topic: String,
    port: Arc<IoxPub<Svc, [u8], ()>>,
    notifier: Arc<Notifier<Svc>>,
    _service: PubSubFactory<Svc, [u8], ()>,
}

impl Publisher for IoxPublisher {
    fn put(&mut self, payload: &[u8]) -> Result<(), TransportError> {
        if payload.len() > TRANSPORT_MAX_PAYLOAD {
            return Err(TransportError::TooLarge {
                backend: BACKEND,
                len: payload.len(),
                limit: TRANSPORT_MAX_PAYLOAD,
            });
        }
        let send_err = |e: &dyn std::fmt::Debug| TransportError::Send {
            backend: BACKEND,
            topic: self.topic.clone(),
            reason: format!("{e:?}"),
        };
        let sample = self
            .port
            .loan_slice_uninit(payload.len())
            .map_err(|e| send_err(&e))?;
        let sample = sample.write_from_slice(payload);
        sample.send().map_err(|e| send_err(&e))?;
        self.notifier.notify().map_err(|e| send_err(&e))?;
        Ok(())
    }
    fn topic(&self) -> &str {
        &self.topic
    }
}

struct Port {
    topic: String,
    sub: IoxSub<Svc, [u8], ()>,
    _service: PubSubFactory<Svc, [u8], ()>,
}

struct IoxSubscriber {
    pattern: String,
    wildcard: bool,
    ports: Vec<Port>,
    known: HashSet<String>,
    failed: HashSet<String>,
    next: usize,
    last_discovery: Option<Instant>,
    listener: Listener<Svc>,
    transport: Arc<Iceoryx2TransportShared>,
}

/// What a subscriber needs of its transport to open services later.
struct Iceoryx2TransportShared {
    node: Arc<Node<Svc>>,
    qos: Iceoryx2Qos,
}

impl Iceoryx2TransportShared {
    fn open_port(&self, topic: &str) -> Result<Port, TransportError> {
        let t = Iceoryx2Transport::pubsub_with(&self.node, &self.qos, topic)?;
        let sub = t
            .subscriber_builder()
            .buffer_size(self.qos.buffer_size)
            .create()
            .map_err(port_err(topic))?;
        Ok(Port {
            topic: topic.to_string(),
            sub,
            _service: t,
        })
    }
}

impl Iceoryx2Transport {
    fn pubsub_with(
        node: &Node<Svc>,
        qos: &Iceoryx2Qos,
        topic: &str,
    ) -> Result<PubSubFactory<Svc, [u8], ()>, TransportError> {
        node.service_builder(&service_name(topic)?)
            .publish_subscribe::<[u8]>()
            .max_publishers(qos.max_publishers)
            .max_subscribers(qos.max_subscribers)
            .subscriber_max_buffer_size(qos.buffer_size)
            .max_nodes(256)
            .history_size(qos.history)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(port_err(topic))
    }
}

impl IoxSubscriber {
    fn discover(&mut self) {
        self.last_discovery = Some(Instant::now());
        let mut found = Vec::new();
        let pattern = &self.pattern;
        let known = &self.known;
        let failed = &self.failed;
        let _ = Svc::list(self.transport.node.config(), |details| {
            if matches!(
                details.static_details.messaging_pattern(),
                iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(_)
            ) {
                let name = details.static_details.name().to_string();
                if matches(pattern, &name) && !known.contains(&name) && !failed.contains(&name) {
                    found.push(name);
                }
            }
            CallbackProgression::Continue
        });
        for name in found {
            match self.transport.open_port(&name) {
                Ok(p) => {
                    self.known.insert(name);
                    self.ports.push(p);
                }
                Err(e) => {
                    tracing::warn!("iceoryx2: not subscribing to {name}: {e}");
                    self.failed.insert(name);
                }
            }
        }
    }

    fn try_take(&mut self) -> Result<Option<Received>, TransportError> {
        let n = self.ports.len();
        for i in 0..n {
            let idx = (self.next + i) % n;
            let port = &self.ports[idx];
            match port.sub.receive() {
                Ok(Some(sample)) => {
                    self.next = (idx + 1) % n;
                    return Ok(Some(Received {
                        topic: port.topic.clone(),
                        payload: sample.payload().to_vec(),
                    }));
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(TransportError::Receive {
                        backend: BACKEND,
                        reason: format!("{e:?}"),
                    });
                }
            }
        }
        Ok(None)
    }
}

impl Subscriber for IoxSubscriber {
    fn recv(&mut self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            if self.wildcard
                && self
                    .last_discovery
                    .is_none_or(|t| t.elapsed() >= self.transport.qos.discovery_period)
            {
                self.discover();
            }
            // Data waiting: take it without a system call.
            if let Some(r) = self.try_take()? {
                return Ok(Some(r));
            }
            // Drain pending wake-ups before looking again, so that none sent after this
            // look is lost (stale ones only cause a spurious wake-up later).
            let _ = self.listener.try_wait(|_| {});
            if let Some(r) = self.try_take()? {
                return Ok(Some(r));
            }
            let spin_end = Instant::now()
                + self
                    .transport
                    .qos
                    .spin_before_wait
                    .min(deadline.saturating_duration_since(Instant::now()));
            while Instant::now() < spin_end {
                std::hint::spin_loop();
                if let Some(r) = self.try_take()? {
                    return Ok(Some(r));
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let mut wait = deadline - now;
            if self.wildcard {
                wait = wait.min(self.transport.qos.discovery_period);
            }
            match self.listener.timed_wait(|_| {}, wait) {
                Ok(_) => {}
                // A signal (SIGINT/SIGTERM) ends the wait early: let the caller look at its stop flag.
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                    return self.try_take();
                }
                Err(e) => {
                    return Err(TransportError::Receive {
                        backend: BACKEND,
                        reason: format!("{e:?}"),
                    });
                }
            }
            if let Some(r) = self.try_take()? {
                return Ok(Some(r));
            }
        }
    }
    fn pattern(&self) -> &str {
        &self.pattern
    }
}

impl Transport for Iceoryx2Transport {
    fn kind(&self) -> TransportKind {
        TransportKind::Iceoryx2
    }

    fn publisher(&self, topic: &str) -> Result<Box<dyn Publisher>, TransportError> {
        if has_wildcard(topic) {
            return Err(TransportError::Topic {
                backend: BACKEND,
                topic: topic.into(),
                reason: "wildcards only in subscriptions".into(),
            });
        }
        let service = self.pubsub(topic)?;
        let max_block = self.qos.max_block;
        let stuck: Mutex<std::collections::HashMap<u128, Instant>> = Mutex::new(Default::default());
        let port = service
            .publisher_builder()
            .initial_max_slice_len(self.qos.initial_slice_len)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                // A subscriber that already made us wait in vain within the last second
                // (stopped, or dead and not yet cleaned up) loses samples at once.
                let mut gave_up = stuck.lock().unwrap_or_else(|p| p.into_inner());
                let recent = gave_up
                    .get(&info.receiver_port_id)
                    .is_some_and(|t| t.elapsed() < Duration::from_secs(1));
                if !recent && info.elapsed_time < max_block {
                    iceoryx2::port::BackpressureAction::Retry
                } else {
                    gave_up.retain(|_, t| t.elapsed() < Duration::from_secs(1));
                    gave_up.insert(info.receiver_port_id, Instant::now());
                    iceoryx2::port::BackpressureAction::DiscardData
                }
            })
            .create()
            .map_err(port_err(topic))?;
        let port = Arc::new(port);
        self.publishers
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(Arc::downgrade(&port));
        let mut m = self.maintenance.lock().unwrap_or_else(|p| p.into_inner());
        if m.is_none() {
            let (reg, node, n, period) = (
                Arc::downgrade(&self.publishers),
                Arc::downgrade(&self.node),
                self.notifier.clone(),
                self.qos.connection_period,
            );
            *m = std::thread::Builder::new()
                .name("iox2-connect".into())
                .spawn(move || maintain(reg, node, n, period))
                .ok();
        }
        Ok(Box::new(IoxPublisher {
            topic: topic.to_string(),
            port,
            notifier: self.notifier.clone(),
            _service: service,
        }))
    }

    fn subscriber(&self, pattern: &str) -> Result<Box<dyn Subscriber>, TransportError> {
        let listener = self
            .wake
            .listener_builder()
            .create()
            .map_err(port_err(WAKE_SERVICE))?;
        let shared = Arc::new(Iceoryx2TransportShared {
            node: self.node.clone(),
            qos: self.qos.clone(),
        });
        let wildcard = has_wildcard(pattern);
        let mut s = IoxSubscriber {
            pattern: pattern.to_string(),
            wildcard,
            ports: Vec::new(),
            known: HashSet::new(),
            failed: HashSet::new(),
            next: 0,
            last_discovery: None,
            listener,
            transport: shared,
        };
        if wildcard {
            s.discover();
        } else {
            let p = s.transport.open_port(pattern)?;
            s.known.insert(pattern.to_string());
            s.ports.push(p);
        }
        Ok(Box::new(s))
    }
}
