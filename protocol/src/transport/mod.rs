//! Transports: one trait, three backends chosen at run time.
//!
//! * [`iceoryx2`](Iceoryx2Transport): shared memory on one host (the local default),
//! * [`zenoh`](ZenohTransport): network, peer mode, many hosts through a router,
//! * [`memory`](MemoryBus): in-process, for unit tests.
//!
//! Publishing is `put(bytes)` on a topic; subscribing takes a key-expression pattern
//! (`*` one chunk, `**` any number) and yields `(topic, bytes)`. Payloads are opaque:
//! the envelope is applied above this layer, so the recorder sees exactly what was sent.
//!
//! ```
//! use protocol::transport::{MemoryBus, Transport};
//! use std::time::Duration;
//! let bus = MemoryBus::new();
//! let mut sub = bus.subscriber("erosion/a/**").unwrap();
//! let mut publ = bus.publisher("erosion/a/closure/response").unwrap();
//! publ.put(b"hi").unwrap();
//! let got = sub.recv(Duration::from_millis(10)).unwrap().unwrap();
//! assert_eq!((got.topic.as_str(), got.payload.as_slice()), ("erosion/a/closure/response", &b"hi"[..]));
//! ```

mod iceoryx2;
mod memory;
mod zenoh;

use std::sync::Arc;
use std::time::Duration;

pub use self::iceoryx2::{Iceoryx2Qos, Iceoryx2Transport};
pub use self::memory::MemoryBus;
pub use self::zenoh::{ZenohOptions, ZenohTransport, zenoh_session_closing};

/// Which backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// Shared memory, one host.
    Iceoryx2,
    /// Network.
    Zenoh,
    /// In-process (tests).
    Memory,
}

impl std::str::FromStr for TransportKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(Self::Iceoryx2),
            "zenoh" => Ok(Self::Zenoh),
            _ => Err(format!("unknown transport {s:?}: use iceoryx2 or zenoh")),
        }
    }
}

impl std::fmt::Display for TransportKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::Zenoh => "zenoh",
            Self::Memory => "memory",
        })
    }
}

/// A transport operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The session or node could not be opened.
    #[error("{backend}: cannot open: {reason}")]
    Open {
        /// Backend name.
        backend: &'static str,
        /// Underlying error.
        reason: String,
    },
    /// A topic or pattern the backend refuses.
    #[error("{backend}: invalid topic {topic:?}: {reason}")]
    Topic {
        /// Backend name.
        backend: &'static str,
        /// The topic.
        topic: String,
        /// Underlying error.
        reason: String,
    },
    /// Creating a publisher or subscriber failed.
    #[error("{backend}: cannot create a port on {topic:?}: {reason}")]
    Port {
        /// Backend name.
        backend: &'static str,
        /// The topic.
        topic: String,
        /// Underlying error.
        reason: String,
    },
    /// Sending failed.
    #[error("{backend}: send on {topic:?} failed: {reason}")]
    Send {
        /// Backend name.
        backend: &'static str,
        /// The topic.
        topic: String,
        /// Underlying error.
        reason: String,
    },
    /// Receiving failed.
    #[error("{backend}: receive failed: {reason}")]
    Receive {
        /// Backend name.
        backend: &'static str,
        /// Underlying error.
        reason: String,
    },
    /// The payload exceeds what this transport carries.
    #[error("{backend}: payload of {len} bytes exceeds the transport limit of {limit}")]
    TooLarge {
        /// Backend name.
        backend: &'static str,
        /// Payload size.
        len: usize,
        /// Limit.
        limit: usize,
    },
}

/// One received payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Received {
    /// Topic it was published on.
    pub topic: String,
    /// The bytes.
    pub payload: Vec<u8>,
}

/// Sends payloads on one topic.
pub trait Publisher: Send {
    /// Publishes one payload.
    fn put(&mut self, payload: &[u8]) -> Result<(), TransportError>;
    /// The topic.
    fn topic(&self) -> &str;
}

/// Receives payloads from every topic matching a pattern.
pub trait Subscriber: Send {
    /// Waits up to `timeout` for the next payload; `Ok(None)` on timeout.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Received>, TransportError>;
    /// The pattern subscribed to.
    fn pattern(&self) -> &str;
}

/// Keeps a presence token declared until dropped.
pub trait Token: Send {}

/// A presence change: the token `key` appeared (`alive`) or vanished.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Presence {
    /// The token's key.
    pub key: String,
    /// Whether it appeared (true) or vanished (false).
    pub alive: bool,
}

/// Receives presence changes.
pub trait PresenceWatcher: Send {
    /// The next change, if one is waiting.
    fn try_recv(&mut self) -> Option<Presence>;
}

/// A message bus.
pub trait Transport: Send + Sync {
    /// Which backend this is.
    fn kind(&self) -> TransportKind;
    /// A publisher on `topic` (no wildcards).
    fn publisher(&self, topic: &str) -> Result<Box<dyn Publisher>, TransportError>;
    /// A subscriber on `pattern`; topics that appear later are picked up too.
    fn subscriber(&self, pattern: &str) -> Result<Box<dyn Subscriber>, TransportError>;
    /// Declares this process present under `key` until the token is dropped (or the
    /// process dies). `None` where the backend has no presence mechanism: heartbeats
    /// then carry liveness alone.
    fn declare_presence(&self, _key: &str) -> Result<Option<Box<dyn Token>>, TransportError> {
        Ok(None)
    }
    /// Watches presence tokens under `pattern` (current ones are reported first).
    fn watch_presence(
        &self,
        _pattern: &str,
    ) -> Result<Option<Box<dyn PresenceWatcher>>, TransportError> {
        Ok(None)
    }
}

/// Largest payload any backend accepts, bytes (so a 2 MiB garbage payload still travels
/// and is refused by the receiver's envelope limit, which is where it gets counted).
pub const TRANSPORT_MAX_PAYLOAD: usize = 16 << 20;

/// Everything needed to open a transport.
#[derive(Debug, Clone)]
pub struct TransportConfig {
    /// Backend.
    pub kind: TransportKind,
    /// Name of this process on the bus (iceoryx2 node name).
    pub node_name: String,
    /// zenoh settings (ignored by iceoryx2).
    pub zenoh: ZenohOptions,
    /// iceoryx2 settings (ignored by zenoh).
    pub iceoryx2: Iceoryx2Qos,
}

impl TransportConfig {
    /// Defaults for `kind`.
    pub fn new(kind: TransportKind, node_name: &str) -> Self {
        Self {
            kind,
            node_name: node_name.to_string(),
            zenoh: ZenohOptions::default(),
            iceoryx2: Iceoryx2Qos::default(),
        }
    }
}

/// Opens the configured backend.
pub fn open(cfg: &TransportConfig) -> Result<Arc<dyn Transport>, TransportError> {
    Ok(match cfg.kind {
        TransportKind::Iceoryx2 => Arc::new(Iceoryx2Transport::open(
            &cfg.node_name,
            cfg.iceoryx2.clone(),
        )?),
        TransportKind::Zenoh => Arc::new(ZenohTransport::open(&cfg.zenoh)?),
        TransportKind::Memory => Arc::new(MemoryBus::new()),
    })
}

fn has_wildcard(pattern: &str) -> bool {
    pattern.split('/').any(|c| c == "*" || c == "**")
}
