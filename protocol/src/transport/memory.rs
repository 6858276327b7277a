//! In-process bus for unit tests: every publisher fans out to matching subscribers.

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::{Publisher, Received, Subscriber, Transport, TransportError, TransportKind};
use crate::topics::matches;

type Subs = Arc<Mutex<Vec<(String, Sender<Received>)>>>;

/// An in-process bus. Clones share the same bus.
#[derive(Debug, Clone, Default)]
pub struct MemoryBus {
    subs: Subs,
}

impl MemoryBus {
    /// A new, empty bus.
    pub fn new() -> Self {
        Self::default()
    }
}

struct MemPublisher {
    topic: String,
    subs: Subs,
}

impl Publisher for MemPublisher {
    fn put(&mut self, payload: &[u8]) -> Result<(), TransportError> {
        let mut subs = self.subs.lock().map_err(|_| TransportError::Send {
            backend: "memory",
            topic: self.topic.clone(),
            reason: "bus lock poisoned".into(),
        })?;
        subs.retain(|(pattern, tx)| {
            !matches(pattern, &self.topic)
                || tx
                    .send(Received {
                        topic: self.topic.clone(),
                        payload: payload.to_vec(),
                    })
                    .is_ok()
        });
        Ok(())
    }
    fn topic(&self) -> &str {
        &self.topic
    }
}

struct MemSubscriber {
    pattern: String,
    rx: Receiver<Received>,
}

impl Subscriber for MemSubscriber {
    fn recv(&mut self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        match self.rx.recv_timeout(timeout) {
            Ok(r) => Ok(Some(r)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Ok(None),
        }
    }
    fn pattern(&self) -> &str {
        &self.pattern
    }
}

impl Transport for MemoryBus {
    fn kind(&self) -> TransportKind {
        TransportKind::Memory
    }
    fn publisher(&self, topic: &str) -> Result<Box<dyn Publisher>, TransportError> {
        Ok(Box::new(MemPublisher {
            topic: topic.to_string(),
            subs: self.subs.clone(),
        }))
    }
    fn subscriber(&self, pattern: &str) -> Result<Box<dyn Subscriber>, TransportError> {
        let (tx, rx) = channel();
        self.subs
            .lock()
            .map_err(|_| TransportError::Port {
                backend: "memory",
                topic: pattern.to_string(),
                reason: "bus lock poisoned".into(),
            })?
            .push((pattern.to_string(), tx));
        Ok(Box::new(MemSubscriber {
            pattern: pattern.to_string(),
            rx,
        }))
    }
}
