//! Transport benchmark: round trip (median, p99) and one-way throughput for 64 B,
//! 4 KiB and 256 KiB payloads, iceoryx2 against zenoh, between two processes on this
//! host (loopback). Run: `cargo bench -p protocol --bench transport`.
//!
//! Rows: iceoryx2, zenoh (batched, the default), zenoh-x (express puts), zenoh-raw
//! (zenoh's own z_ping/z_pong pattern without this crate: the host's floor).
//! `BENCH_SPIN_US=N` sets the receive's spin window of both sides.
//!
//! The bench re-executes itself as the echo process (`--echo KIND NS EXPRESS`, or
//! `--raw-pong NS`).

use std::sync::Arc;
use std::time::{Duration, Instant};

use protocol::transport::{self, Transport, TransportConfig, TransportKind};

const SIZES: [usize; 3] = [64, 4096, 256 << 10];

fn open(kind: TransportKind, name: &str, express: bool) -> Arc<dyn Transport> {
    let mut c = TransportConfig::new(kind, name);
    c.zenoh.express = express;
    // `BENCH_SPIN_US`: the receive's spin window (both sides), µs, to measure its effect.
    if let Some(us) = std::env::var("BENCH_SPIN_US")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        c.zenoh.spin_before_wait = Duration::from_micros(us);
        c.iceoryx2.spin_before_wait = Duration::from_micros(us);
    }
    transport::open(&c).expect("open transport")
}

fn echo(kind: TransportKind, ns: &str, express: bool) {
    let t = open(kind, &format!("bench-echo-{}", std::process::id()), express);
    let mut ping = t
        .subscriber(&format!("erosion/{ns}/bench/ping"))
        .expect("sub");
    let mut stream = t
        .subscriber(&format!("erosion/{ns}/bench/stream"))
        .expect("sub");
    let mut pong = t
        .publisher(&format!("erosion/{ns}/bench/pong"))
        .expect("pub");
    let mut count: u64 = 0;
    loop {
        let mut streamed = false;
        while let Some(m) = stream.recv(Duration::ZERO).expect("recv") {
            streamed = true;
            if m.payload.len() == 1 {
                pong.put(&count.to_le_bytes()).expect("put");
                count = 0;
            } else {
                count += 1;
            }
        }
        // Block on the ping topic only when the stream is idle (a wake-up on either ends the wait).
        let wait = if streamed {
            Duration::ZERO
        } else {
            Duration::from_millis(1)
        };
        if let Some(m) = ping.recv(wait).expect("recv") {
            if m.payload == b"quit" {
                return;
            }
            pong.put(&m.payload).expect("put");
        }
    }
}

/// zenoh's own ping/pong, as its `z_ping`/`z_pong` examples do it (declared publishers,
/// express, the pong answering inside the subscriber callback, the ping receiving from
/// zenoh's channel handler), with none of this crate's layers: the floor this host gives.
fn raw_zenoh_config() -> zenoh::Config {
    protocol::transport::ZenohOptions::default()
        .to_config()
        .expect("config")
}

fn raw_pong(ns: &str) {
    use zenoh::Wait;
    let s = zenoh::open(raw_zenoh_config()).wait().expect("open");
    let publ = s
        .declare_publisher(format!("erosion/{ns}/raw/pong"))
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .expect("pub");
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let _sub = s
        .declare_subscriber(format!("erosion/{ns}/raw/ping"))
        .callback(move |sample| {
            if sample.payload().len() == 4 && sample.payload().to_bytes().as_ref() == b"quit" {
                let _ = tx.send(());
                return;
            }
            let _ = publ.put(sample.payload().clone()).wait();
        })
        .wait()
        .expect("sub");
    let _ = rx.recv();
}

fn raw_ping() {
    use zenoh::Wait;
    let ns = format!("bench-{}-raw", std::process::id());
    let exe = std::env::current_exe().expect("exe");
    let mut child = std::process::Command::new(exe)
        .args(["--raw-pong", &ns])
        .spawn()
        .expect("pong process");
    let s = zenoh::open(raw_zenoh_config()).wait().expect("open");
    let sub = s
        .declare_subscriber(format!("erosion/{ns}/raw/pong"))
        .wait()
        .expect("sub");
    let publ = s
        .declare_publisher(format!("erosion/{ns}/raw/ping"))
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .expect("pub");
    let t0 = Instant::now();
    loop {
        publ.put(vec![1u8; 8]).wait().expect("put");
        if sub
            .recv_timeout(Duration::from_millis(100))
            .ok()
            .flatten()
            .is_some()
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "pong never answered"
        );
    }
    while sub
        .recv_timeout(Duration::from_millis(200))
        .ok()
        .flatten()
        .is_some()
    {}
    for size in [64usize, 4096] {
        let payload = vec![7u8; size];
        let mut rtt = Vec::new();
        for i in 0..3100 {
            let t = Instant::now();
            publ.put(payload.clone()).wait().expect("put");
            let _ = sub.recv().expect("pong");
            if i >= 100 {
                rtt.push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        rtt.sort_by(|a, b| a.total_cmp(b));
        println!(
            "zenoh-raw {size:>7} B  round trip median {:>8.1} µs  p99 {:>8.1} µs  (zenoh's z_ping/z_pong pattern, no crate layers)",
            percentile(&rtt, 0.5),
            percentile(&rtt, 0.99)
        );
    }
    publ.put(b"quit".to_vec()).wait().expect("put");
    let _ = child.wait();
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn bench(kind: TransportKind, express: bool) {
    let ns = format!("bench-{}-{kind}-{express}", std::process::id());
    let exe = std::env::current_exe().expect("exe");
    let mut child = std::process::Command::new(exe)
        .args(["--echo", &kind.to_string(), &ns, &express.to_string()])
        .spawn()
        .expect("echo process");
    let t = open(kind, &format!("bench-main-{}", std::process::id()), express);
    let label = if express {
        format!("{kind}-x")
    } else {
        kind.to_string()
    };
    let mut ping = t
        .publisher(&format!("erosion/{ns}/bench/ping"))
        .expect("pub");
    let mut stream = t
        .publisher(&format!("erosion/{ns}/bench/stream"))
        .expect("pub");
    let mut pong = t
        .subscriber(&format!("erosion/{ns}/bench/pong"))
        .expect("sub");
    // Wait until the echo answers.
    let t0 = Instant::now();
    loop {
        ping.put(b"hello").expect("put");
        if pong
            .recv(Duration::from_millis(100))
            .expect("recv")
            .is_some()
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "echo never answered"
        );
    }
    while pong
        .recv(Duration::from_millis(200))
        .expect("recv")
        .is_some()
    {}
    // Round trips first, for every size: an overload (the throughput bursts below) leaves
    // iceoryx2 wake-ups slower for the rest of the process (see the README).
    let mut lat = Vec::new();
    for &size in &SIZES {
        let payload = vec![7u8; size];
        let n = if size > 100_000 { 500 } else { 3000 };
        let mut rtt = Vec::with_capacity(n);
        for i in 0..n + 100 {
            let s = Instant::now();
            ping.put(&payload).expect("put");
            let r = pong
                .recv(Duration::from_secs(5))
                .expect("recv")
                .expect("echo reply");
            assert_eq!(r.payload.len(), size);
            if i >= 100 {
                rtt.push(s.elapsed().as_secs_f64() * 1e6);
            }
        }
        rtt.sort_by(|a, b| a.total_cmp(b));
        lat.push((percentile(&rtt, 0.5), percentile(&rtt, 0.99)));
    }
    for (&size, (median, p99)) in SIZES.iter().zip(lat) {
        let payload = vec![7u8; size];
        // Throughput: a burst one way, counted by the echo process.
        let burst = if size > 100_000 { 400 } else { 20_000 };
        let s = Instant::now();
        let mut sent = 0u64;
        for _ in 0..burst {
            stream.put(&payload).expect("put");
            sent += 1;
        }
        stream.put(&[0xff]).expect("put");
        let got = pong
            .recv(Duration::from_secs(30))
            .expect("recv")
            .expect("count");
        let secs = s.elapsed().as_secs_f64();
        let received = u64::from_le_bytes(got.payload[..8].try_into().expect("count bytes"));
        println!(
            "{label:<9} {size:>7} B  round trip median {median:>8.1} µs  p99 {p99:>8.1} µs  |  burst {:>9.0} msg/s {:>8.1} MB/s  ({received}/{sent} delivered)",
            received as f64 / secs,
            received as f64 * size as f64 / secs / 1e6,
        );
    }
    ping.put(b"quit").expect("put");
    let _ = child.wait();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--echo") {
        let kind: TransportKind = args[i + 1].parse().expect("kind");
        echo(kind, &args[i + 2], args[i + 3] == "true");
        return;
    }
    if let Some(i) = args.iter().position(|a| a == "--raw-pong") {
        raw_pong(&args[i + 1]);
        return;
    }
    if args.iter().any(|a| a == "--list") {
        return;
    }
    println!("transport round trip and throughput, two processes on this host");
    let only: Option<TransportKind> = args.iter().skip(1).find_map(|a| a.parse().ok());
    // zenoh twice: batched (the default) and express (each put sent at once).
    for (kind, express) in [
        (TransportKind::Iceoryx2, false),
        (TransportKind::Zenoh, false),
        (TransportKind::Zenoh, true),
    ]
    .into_iter()
    .filter(|(k, _)| only.is_none_or(|o| o == *k))
    {
        bench(kind, express);
    }
    if only.is_none_or(|o| o == TransportKind::Zenoh) {
        raw_ping();
    }
}
