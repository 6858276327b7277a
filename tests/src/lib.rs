//! Harness for the cross-process tests: the project's binaries, child processes that
//! die with the test, a watchdog, unique namespaces, and bus helpers.

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use protocol::transport::{self, Transport, TransportConfig, TransportKind};

static PIDS: Mutex<Vec<u32>> = Mutex::new(Vec::new());
static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Path of a workspace binary (built by `cargo test --workspace`, next to the test's deps dir).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(|d| d.parent()).expect("target dir");
    let p = dir.join(name);
    assert!(
        p.exists(),
        "{} not built; run `cargo test --workspace --release`",
        p.display()
    );
    p
}

/// A namespace no other test uses.
pub fn ns(tag: &str) -> String {
    format!(
        "t{}-{}-{tag}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    )
}

/// Bus flags for a transport.
pub fn bus(kind: TransportKind, ns: &str) -> Vec<String> {
    vec![
        "--transport".into(),
        kind.to_string(),
        "--ns".into(),
        ns.into(),
    ]
}

/// A child process killed when dropped (and by the watchdog).
pub struct Proc {
    /// The child.
    pub child: Child,
    /// What it is, for messages.
    pub name: String,
}

impl Proc {
    /// Starts `bin` with `args`; stdout is captured, stderr inherited.
    pub fn start(bin_name: &str, args: &[String]) -> Proc {
        Self::spawn(bin_name, args, Stdio::inherit())
    }

    /// Starts `bin` with `args`, its stderr written to `log` (stdout captured).
    pub fn start_logged(bin_name: &str, args: &[String], log: &std::path::Path) -> Proc {
        let file = std::fs::File::create(log)
            .unwrap_or_else(|e| panic!("creating {}: {e}", log.display()));
        Self::spawn(bin_name, args, file.into())
    }

    fn spawn(bin_name: &str, args: &[String], stderr: Stdio) -> Proc {
        let child = Command::new(bin(bin_name))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {bin_name}: {e}"));
        PIDS.lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(child.id());
        Proc {
            child,
            name: format!("{bin_name} {}", args.join(" ")),
        }
    }

    /// Sends SIGTERM.
    pub fn term(&self) {
        signal(self.child.id(), nix::sys::signal::Signal::SIGTERM);
    }

    /// Sends SIGKILL and reaps.
    pub fn kill9(&mut self) {
        signal(self.child.id(), nix::sys::signal::Signal::SIGKILL);
        let _ = self.child.wait();
    }

    /// Waits up to `limit` for exit; returns the exit code (None: killed by a signal).
    pub fn wait_exit(&mut self, limit: Duration) -> Option<i32> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                return s.code();
            }
            assert!(
                t0.elapsed() < limit,
                "{} did not exit within {limit:?}",
                self.name
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Whether it is still running.
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.alive() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn signal(pid: u32, s: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), s);
}

/// Runs a binary to completion (under `limit`), returning its output (stderr is inherited).
pub fn run(bin_name: &str, args: &[String], limit: Duration) -> Output {
    use std::io::Read;
    let mut p = Proc::start(bin_name, args);
    let mut out = p.child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out.read_to_end(&mut s);
        s
    });
    p.wait_exit(limit);
    let stdout = reader.join().unwrap_or_default();
    let status = p.child.wait().expect("wait");
    Output {
        status,
        stdout,
        stderr: Vec::new(),
    }
}

/// Kills every child and exits the test process if `f` takes longer than `limit`.
pub fn watchdog<T>(limit: Duration, name: &str, f: impl FnOnce() -> T) -> T {
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let d = done.clone();
    let name = name.to_string();
    std::thread::spawn(move || {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if d.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        eprintln!("watchdog: {name} exceeded {limit:?}; killing children and aborting");
        for pid in PIDS.lock().unwrap_or_else(|p| p.into_inner()).iter() {
            signal(*pid, nix::sys::signal::Signal::SIGKILL);
        }
        std::process::exit(101);
    });
    let r = f();
    done.store(true, Ordering::Relaxed);
    r
}

/// An in-test bus endpoint.
pub fn endpoint(kind: TransportKind) -> std::sync::Arc<dyn Transport> {
    let name = format!(
        "test-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    );
    transport::open(&TransportConfig::new(kind, &name)).expect("open transport")
}

/// Waits until `path` exists (a recorder creates its file once subscribed), then a
/// moment more for subscriptions to propagate.
pub fn wait_for_file(path: &std::path::Path, limit: Duration) {
    let t0 = Instant::now();
    while !path.exists() {
        assert!(t0.elapsed() < limit, "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(700));
}

/// A fresh temporary directory.
pub fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("erosion-test-{}", ns(tag)));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tempdir");
    d
}

/// Both real transports.
pub const TRANSPORTS: [TransportKind; 2] = [TransportKind::Iceoryx2, TransportKind::Zenoh];

/// Waits up to `limit` until `count` micro-nodes heartbeat on `bus` (namespace of
/// `topics`).
pub fn wait_until_serving(
    bus: &dyn Transport,
    topics: &protocol::Topics,
    count: usize,
    limit: Duration,
) {
    use protocol::{Message, envelope};
    let mut beats = bus
        .subscriber(&topics.all_status())
        .expect("status subscriber");
    let mut up = std::collections::BTreeSet::new();
    let t0 = Instant::now();
    while up.len() < count {
        assert!(t0.elapsed() < limit, "nodes never came up: {up:?}");
        if let Some(rx) = beats.recv(Duration::from_millis(100)).expect("recv")
            && let Ok((_, Message::NodeStatus(st))) = envelope::decode(&rx.payload, 1 << 20)
        {
            up.insert(st.node_id);
        }
    }
}

/// A loopback TCP port free at the time of the call.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// Waits until something accepts connections on loopback `port` (a router process just
/// started: a client that joins before it listens fails at once, as it should).
pub fn wait_listening(port: u16, limit: Duration) {
    let t0 = std::time::Instant::now();
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    while std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(100)).is_err() {
        assert!(
            t0.elapsed() < limit,
            "nothing listens on port {port} after {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A sweep's `served by: …; micro-nodes known: …` line, from its stdout.
pub fn served_line(stdout: &str) -> &str {
    stdout
        .lines()
        .find(|l| l.starts_with("served by: "))
        .unwrap_or_else(|| panic!("no served-by line: {stdout}"))
}

/// From a [`served_line`]: when `node` became known, ms after the dispatcher started.
pub fn known_after_ms(line: &str, node: &str) -> f64 {
    line.split(&format!("{node} at "))
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no join time of {node}: {line}"))
}
