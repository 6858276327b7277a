//! zenoh backend: peer mode, multicast scouting off, loopback only by default.
//!
//! Without endpoint flags, processes on one host meet on a loopback rendezvous port
//! ([`ZenohOptions::rendezvous_port`]): every process keeps trying to listen on it (in
//! the background, so the first one wins and a survivor takes over when it dies), and
//! every process connects to it; gossip then meshes the peers through their own
//! ephemeral loopback listeners. With `connect`/`listen` endpoints, exactly those are
//! used (this is how nodes join a `zenohd` router on another host). A config file, when
//! given, is the base that the flags then amend.
//!
//! Publications use reliable, blocking congestion control, so nothing is dropped on a
//! congested link; subscriptions hand samples to a channel from the callback (no work is
//! done on zenoh's receive path).

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::Duration;

use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::{
    Presence, PresenceWatcher, Publisher, Received, Subscriber, TRANSPORT_MAX_PAYLOAD, Token,
    Transport, TransportError, TransportKind,
};

const BACKEND: &str = "zenoh";

/// zenoh session settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Endpoints to connect to, e.g. `tcp/10.0.0.5:7447` (a router).
    pub connect: Vec<String>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// A zenoh JSON5 config file used as the base configuration.
    pub config_file: Option<PathBuf>,
    /// Loopback rendezvous port used when no endpoint is given.
    pub rendezvous_port: u16,
    /// How long a receive polls before it sleeps: speed against CPU, as for iceoryx2.
    pub spin_before_wait: Duration,
    /// Whether this process offers to host the loopback rendezvous: it keeps trying to
    /// listen on its port, so that it takes over when the host dies. Servers (micro-nodes,
    /// the recorder) do; clients that come and go (macro-node commands, a replay) only
    /// join it, which also lets their close finish in milliseconds — zenoh 1.10's close
    /// waits for a pending listen retry (its task is not abortable), so a joining process
    /// that kept one took the whole close bound (300 ms) to exit. A server also waits
    /// for its connect endpoints (a router started after it), where a joining client
    /// fails at once with the endpoint named.
    pub hosts_rendezvous: bool,
    /// Send each publication at once instead of letting zenoh batch it with the next
    /// ones: latency against burst throughput (README, transport table).
    pub express: bool,
}

impl Default for ZenohOptions {
    fn default() -> Self {
        Self {
            connect: Vec::new(),
            listen: Vec::new(),
            config_file: None,
            rendezvous_port: 17447,
            spin_before_wait: Duration::from_micros(50),
            hosts_rendezvous: true,
            express: false,
        }
    }
}

impl ZenohOptions {
    /// Whether processes meet on the loopback rendezvous port (no endpoint, no file).
    pub fn is_rendezvous(&self) -> bool {
        self.connect.is_empty() && self.listen.is_empty() && self.config_file.is_none()
    }

    /// The zenoh configuration these options describe.
    pub fn to_config(&self) -> Result<zenoh::Config, TransportError> {
        let bad = |e: &dyn std::fmt::Display| TransportError::Open {
            backend: BACKEND,
            reason: e.to_string(),
        };
        let mut c = match &self.config_file {
            Some(f) => zenoh::Config::from_file(f).map_err(|e| {
                bad(&format!(
                    "config file {}: {}",
                    f.display(),
                    plain_config_error(&e.to_string())
                ))
            })?,
            None => {
                let mut c = zenoh::Config::default();
                c.insert_json5("mode", r#""peer""#).map_err(|e| bad(&e))?;
                c.insert_json5("scouting/multicast/enabled", "false")
                    .map_err(|e| bad(&e))?;
                // open() in peer mode waits this long for its first links (500 ms by
                // default): the local hub or the given endpoints connect within a few
                // ms, and presence (liveliness with history) catches later ones.
                c.insert_json5("scouting/delay", "50")
                    .map_err(|e| bad(&e))?;
                c
            }
        };
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !self.connect.is_empty() || !self.listen.is_empty() {
            if !self.connect.is_empty() {
                c.insert_json5("connect/endpoints", &json(&self.connect))
                    .map_err(|e| bad(&e))?;
            }
            if !self.listen.is_empty() {
                c.insert_json5("listen/endpoints", &json(&self.listen))
                    .map_err(|e| bad(&e))?;
            } else if self.config_file.is_none() {
                c.insert_json5("listen/endpoints", r#"["tcp/127.0.0.1:0"]"#)
                    .map_err(|e| bad(&e))?;
            }
        } else if self.config_file.is_none() {
            let hub = format!("tcp/127.0.0.1:{}", self.rendezvous_port);
            let mut listen = vec!["tcp/127.0.0.1:0".to_string()];
            if self.hosts_rendezvous {
                listen.push(hub.clone());
            }
            c.insert_json5("listen/endpoints", &json(&listen))
                .map_err(|e| bad(&e))?;
            c.insert_json5("listen/timeout_ms", "-1")
                .map_err(|e| bad(&e))?;
            c.insert_json5("listen/exit_on_failure", "false")
                .map_err(|e| bad(&e))?;
            c.insert_json5(
                "listen/retry",
                r#"{ period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2 }"#,
            )
            .map_err(|e| bad(&e))?;
            c.insert_json5("connect/endpoints", &json(&[hub]))
                .map_err(|e| bad(&e))?;
            c.insert_json5("connect/timeout_ms", "-1")
                .map_err(|e| bad(&e))?;
            c.insert_json5("connect/exit_on_failure", "false")
                .map_err(|e| bad(&e))?;
            c.insert_json5(
                "connect/retry",
                r#"{ period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2 }"#,
            )
            .map_err(|e| bad(&e))?;
        }
        if self.hosts_rendezvous {
            // A server waits for its endpoints: zenoh's client mode gives up at once when
            // the router is not listening yet (its default connect timeout is 0 and
            // exit_on_failure true), so a micro-node started a moment before its router
            // exited (measured on CI: "Unable to connect to any of [tcp/…]" and a run left
            // waiting for nodes). Only keys the user's file leaves unset are changed.
            for (key, value) in [
                ("connect/timeout_ms", "-1"),
                ("connect/exit_on_failure", "false"),
                (
                    "connect/retry",
                    r#"{ period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2 }"#,
                ),
            ] {
                if c.get_json(key).is_ok_and(|v| v == "null") {
                    c.insert_json5(key, value).map_err(|e| bad(&e))?;
                }
            }
        }
        Ok(c)
    }
}

/// zenoh reports a bad configuration value as a Rust debug dump ending in a source path of
/// its own (`JSON error: Message { msg: "unknown variant …", location: Some(Location { line:
/// 1, column: 9 }) } at /…/zenoh-config-…/src/lib.rs:1484.`); this keeps the message and the
/// place in the user's file. Other errors pass unchanged.
pub(crate) fn plain_config_error(raw: &str) -> String {
    let mut s = raw.trim();
    if let Some(i) = s.rfind(" at /")
        && s[i..].contains(".rs:")
    {
        s = &s[..i];
    }
    let number_after = |key: &str| -> Option<u64> {
        let rest = &s[s.find(key)? + key.len()..];
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().ok()
    };
    if let Some(a) = s.find("msg: \"") {
        let rest = &s[a + 6..];
        if let Some(b) = rest.find("\", location").or_else(|| rest.find("\" }")) {
            let msg = rest[..b].replace("\\\"", "\"");
            return match (number_after("line: "), number_after("column: ")) {
                (Some(l), Some(c)) => format!("{msg} (line {l}, column {c})"),
                _ => msg,
            };
        }
    }
    s.to_string()
}

/// Network transport.
pub struct ZenohTransport {
    session: zenoh::Session,
    spin: Duration,
    express: bool,
    // Owns the multi-thread runtime zenoh runs on; dropped last.
    _rt: tokio::runtime::Runtime,
}

impl ZenohTransport {
    /// Opens a zenoh session with `opts`.
    pub fn open(opts: &ZenohOptions) -> Result<Self, TransportError> {
        let cfg = opts.to_config()?;
        if opts.hosts_rendezvous && !opts.connect.is_empty() {
            tracing::info!(
                "connecting to {} (a server waits until one answers)",
                opts.connect.join(", ")
            );
        }
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .thread_name("zenoh-app")
            .build()
            .map_err(|e| TransportError::Open {
                backend: BACKEND,
                reason: e.to_string(),
            })?;
        let session =
            rt.block_on(async { zenoh::open(cfg).await })
                .map_err(|e| TransportError::Open {
                    backend: BACKEND,
                    reason: e.to_string(),
                })?;
        Ok(Self {
            session,
            spin: opts.spin_before_wait,
            express: opts.express,
            _rt: rt,
        })
    }
}

/// How long a transport's drop waits for zenoh's close (which can hang for seconds
/// while a connect retry is pending, e.g. the hub's connection to itself): the peers
/// see the links drop when the process exits anyway.
const CLOSE_WAIT: Duration = Duration::from_millis(300);

static CLOSING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether this process has begun closing a zenoh session (see
/// [`crate::cli::ZenohCloseNoise`]).
pub fn zenoh_session_closing() -> bool {
    CLOSING.load(std::sync::atomic::Ordering::Relaxed)
}

impl Drop for ZenohTransport {
    fn drop(&mut self) {
        CLOSING.store(true, std::sync::atomic::Ordering::Relaxed);
        // close() can hang on a lossy link (zenoh#2675): bound it.
        tracing::debug!("closing the zenoh session");
        let s = self.session.clone();
        let h = std::thread::spawn(move || {
            let _ = s.close().wait();
        });
        let t0 = std::time::Instant::now();
        while !h.is_finished() && t0.elapsed() < CLOSE_WAIT {
            std::thread::sleep(Duration::from_millis(5));
        }
        tracing::debug!(
            "zenoh close: {:?} (finished: {})",
            t0.elapsed(),
            h.is_finished()
        );
    }
}

/// Puts through the session with the full key (no declared publisher): a declared
/// publisher's key-expression id can reach a peer over a mesh link before its
/// declaration does, and zenoh 1.10 then drops the sample ("Remote resource not found").
struct ZPublisher {
    topic: String,
    express: bool,
    key: zenoh::key_expr::KeyExpr<'static>,
    session: zenoh::Session,
}

impl Publisher for ZPublisher {
    fn put(&mut self, payload: &[u8]) -> Result<(), TransportError> {
        if payload.len() > TRANSPORT_MAX_PAYLOAD {
            return Err(TransportError::TooLarge {
                backend: BACKEND,
                len: payload.len(),
                limit: TRANSPORT_MAX_PAYLOAD,
            });
        }
        self.session
            .put(&self.key, payload.to_vec())
            .congestion_control(CongestionControl::Block)
            .express(self.express)
            .wait()
            .map_err(|e| TransportError::Send {
                backend: BACKEND,
                topic: self.topic.clone(),
                reason: e.to_string(),
            })
    }
    fn topic(&self) -> &str {
        &self.topic
    }
}

struct ZSubscriber {
    pattern: String,
    spin: Duration,
    rx: Receiver<Received>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Subscriber for ZSubscriber {
    fn recv(&mut self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        // Poll briefly before sleeping: a sample that arrives within the window skips a
        // thread wake-up (see `ZenohOptions::spin_before_wait`).
        let spin_end = std::time::Instant::now() + self.spin.min(timeout);
        loop {
            match self.rx.try_recv() {
                Ok(r) => return Ok(Some(r)),
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    return Err(TransportError::Receive {
                        backend: BACKEND,
                        reason: "subscription closed".into(),
                    });
                }
                Err(std::sync::mpsc::TryRecvError::Empty)
                    if std::time::Instant::now() < spin_end =>
                {
                    std::hint::spin_loop()
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
            }
        }
        match self.rx.recv_timeout(timeout.saturating_sub(self.spin)) {
            Ok(r) => Ok(Some(r)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Err(TransportError::Receive {
                backend: BACKEND,
                reason: "subscription closed".into(),
            }),
        }
    }
    fn pattern(&self) -> &str {
        &self.pattern
    }
}

/// A port failure on `topic`, from any displayable zenoh error.
fn port_err<E: std::fmt::Display>(topic: &str) -> impl FnOnce(E) -> TransportError + '_ {
    move |e| TransportError::Port {
        backend: BACKEND,
        topic: topic.into(),
        reason: e.to_string(),
    }
}

struct ZToken(#[allow(dead_code)] zenoh::liveliness::LivelinessToken);
impl Token for ZToken {}

struct ZWatcher {
    rx: Receiver<Presence>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl PresenceWatcher for ZWatcher {
    fn try_recv(&mut self) -> Option<Presence> {
        self.rx.try_recv().ok()
    }
}

impl Transport for ZenohTransport {
    fn kind(&self) -> TransportKind {
        TransportKind::Zenoh
    }

    fn publisher(&self, topic: &str) -> Result<Box<dyn Publisher>, TransportError> {
        let ke = zenoh::key_expr::KeyExpr::try_from(topic.to_string()).map_err(|e| {
            TransportError::Topic {
                backend: BACKEND,
                topic: topic.into(),
                reason: e.to_string(),
            }
        })?;
        Ok(Box::new(ZPublisher {
            topic: topic.to_string(),
            express: self.express,
            key: ke,
            session: self.session.clone(),
        }))
    }

    fn subscriber(&self, pattern: &str) -> Result<Box<dyn Subscriber>, TransportError> {
        let ke = zenoh::key_expr::KeyExpr::try_from(pattern.to_string()).map_err(|e| {
            TransportError::Topic {
                backend: BACKEND,
                topic: pattern.into(),
                reason: e.to_string(),
            }
        })?;
        let (tx, rx) = channel();
        let sub = self
            .session
            .declare_subscriber(ke)
            .callback(move |s| {
                let _ = tx.send(Received {
                    topic: s.key_expr().as_str().to_string(),
                    payload: s.payload().to_bytes().into_owned(),
                });
            })
            .wait()
            .map_err(port_err(pattern))?;
        Ok(Box::new(ZSubscriber {
            pattern: pattern.to_string(),
            spin: self.spin,
            rx,
            _sub: sub,
        }))
    }

    fn declare_presence(&self, key: &str) -> Result<Option<Box<dyn Token>>, TransportError> {
        let t = self
            .session
            .liveliness()
            .declare_token(key.to_string())
            .wait()
            .map_err(port_err(key))?;
        Ok(Some(Box::new(ZToken(t))))
    }

    fn watch_presence(
        &self,
        pattern: &str,
    ) -> Result<Option<Box<dyn PresenceWatcher>>, TransportError> {
        let (tx, rx) = channel();
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(pattern.to_string())
            .history(true)
            .callback(move |s| {
                let _ = tx.send(Presence {
                    key: s.key_expr().as_str().to_string(),
                    alive: s.kind() == zenoh::sample::SampleKind::Put,
                });
            })
            .wait()
            .map_err(port_err(pattern))?;
        Ok(Some(Box::new(ZWatcher { rx, _sub: sub })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_close_noise_is_filtered_and_only_once_closing() {
        let line =
            "Received Data for unknown key_expr: Remote resource 2 not found at /x/session.rs:299.";
        // A session opened (a port of its own, so it meets nobody) and closed.
        let t = ZenohTransport::open(&ZenohOptions {
            rendezvous_port: 17_990,
            ..Default::default()
        })
        .unwrap();
        drop(t);
        assert!(zenoh_session_closing());
        use crate::cli::ZenohCloseNoise as N;
        assert!(N::is_noise("zenoh::api::session", line));
        assert!(!N::is_noise(
            "zenoh::api::session",
            "Received Data for unknown expr_id: 2"
        ));
        assert!(!N::is_noise("zenoh::net::routing", line));
    }

    #[test]
    fn a_server_waits_for_a_router_started_after_it() {
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            l.local_addr().unwrap().port()
        };
        let dir = std::env::temp_dir().join(format!("zwait-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let client = dir.join("client.json5");
        std::fs::write(
            &client,
            r#"{ mode: "client", scouting: { multicast: { enabled: false } } }"#,
        )
        .unwrap();
        let opts = |server: bool| ZenohOptions {
            config_file: Some(client.clone()),
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            hosts_rendezvous: server,
            ..Default::default()
        };
        // A joining client fails at once and names the endpoint.
        let e = ZenohTransport::open(&opts(false))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(&port.to_string()), "{e}");
        // A server waits; the router comes 600 ms later.
        let t0 = std::time::Instant::now();
        let o = opts(true);
        let server = std::thread::spawn(move || ZenohTransport::open(&o).map(|_| t0.elapsed()));
        std::thread::sleep(Duration::from_millis(600));
        assert!(
            !server.is_finished(),
            "the server gave up before the router came"
        );
        let router = dir.join("router.json5");
        std::fs::write(
            &router,
            format!(
                r#"{{ mode: "router", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},
                     scouting: {{ multicast: {{ enabled: false }} }} }}"#
            ),
        )
        .unwrap();
        let _r = ZenohTransport::open(&ZenohOptions {
            config_file: Some(router),
            ..Default::default()
        })
        .unwrap();
        let waited = server.join().unwrap().unwrap();
        // Retries every 200 ms to 1 s: connected within 2 s of the router.
        assert!(waited < Duration::from_millis(2600), "{waited:?}");
    }

    #[test]
    fn a_bad_config_file_reads_without_zenoh_internals() {
        let dir = std::env::temp_dir().join(format!("zcfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("bad.json5");
        std::fs::write(&f, "{ mode: \"peerx\" }").unwrap();
        let opts = ZenohOptions {
            config_file: Some(f.clone()),
            ..Default::default()
        };
        let e = match opts.to_config() {
            Ok(_) => panic!("a bad mode is refused"),
            Err(e) => e,
        }
        .to_string();
        assert!(e.contains("unknown variant `peerx`"), "{e}");
        assert!(e.contains("(line 1, column 9)"), "{e}");
        assert!(!e.contains("Message {") && !e.contains(".rs:"), "{e}");
        assert!(e.contains(&f.display().to_string()), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
        // Anything not in that shape passes unchanged.
        assert_eq!(plain_config_error("plain words"), "plain words");
    }
}
