//! Transport benchmark: round trip (median, p99) and one-way throughput for 64 B,
//! 4 KiB and 256 KiB payloads, iceoryx2 against zenoh, between two processes on this
//! host (loopback). Run: `cargo bench -p protocol --bench transport`.
//!
//! The bench re-executes itself as the echo process (`--echo KIND NS`).

use std::sync::Arc;
use std::time::{Duration, Instant};

use protocol::transport::{self, Transport, TransportConfig, TransportKind};

const SIZES: [usize; 3] = [64, 4096, 256 << 10];

fn open(kind: TransportKind, name: &str) -> Arc<dyn Transport> {
    transport::open(&TransportConfig::new(kind, name)).expect("open transport")
}

fn echo(kind: TransportKind, ns: &str) {
    let t = open(kind, &format!("bench-echo-{}", std::process::id()));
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

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn bench(kind: TransportKind) {
    let ns = format!("bench-{}-{kind}", std::process::id());
    let exe = std::env::current_exe().expect("exe");
    let mut child = std::process::Command::new(exe)
        .args(["--echo", &kind.to_string(), &ns])
        .spawn()
        .expect("echo process");
    let t = open(kind, &format!("bench-main-{}", std::process::id()));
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
            "{kind:<9} {size:>7} B  round trip median {median:>8.1} µs  p99 {p99:>8.1} µs  |  burst {:>9.0} msg/s {:>8.1} MB/s  ({received}/{sent} delivered)",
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
        echo(kind, &args[i + 2]);
        return;
    }
    if args.iter().any(|a| a == "--list") {
        return;
    }
    println!("transport round trip and throughput, two processes on this host");
    let only: Option<TransportKind> = args.iter().skip(1).find_map(|a| a.parse().ok());
    for kind in [TransportKind::Iceoryx2, TransportKind::Zenoh]
        .into_iter()
        .filter(|k| only.is_none_or(|o| o == *k))
    {
        bench(kind);
    }
}
