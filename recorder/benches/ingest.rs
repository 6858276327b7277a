//! Recorder ingest benchmark: a `recorder record` process records small messages
//! published at a fixed rate by this process; the file is then read back and every
//! message counted (the recorder also counts sequence gaps). Run:
//! `cargo bench -p recorder --bench ingest` (rates: `-- 100000 200000`; messages per run:
//! `--total N`, default 2 s at the rate).

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use protocol::envelope::Stamper;
use protocol::transport::{self, TransportConfig, TransportKind};
use protocol::{Message, RunPhase, RunStatus};

fn run(kind: TransportKind, rate: f64, total: u64) {
    let ns = format!("ingest-{}-{kind}-{rate}", std::process::id());
    let dir = std::env::temp_dir().join(&ns);
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("ingest.mcap");
    let topics = protocol::Topics::new(&ns).expect("ns");
    let t = transport::open(&TransportConfig::new(
        kind,
        &format!("ingest-pub-{}", std::process::id()),
    ))
    .expect("open");
    let mut publisher = t
        .publisher(&topics.run_status("bench").expect("topic"))
        .expect("publisher");
    let mut rec = Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args([
            "record",
            "--transport",
            &kind.to_string(),
            "--ns",
            &ns,
            "-o",
        ])
        .arg(&file)
        .stderr(Stdio::null())
        .spawn()
        .expect("recorder");
    while !file.exists() {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(1000));
    let mut stamp = Stamper::new();
    let msg = Message::RunStatus(RunStatus {
        run_id: "bench".into(),
        phase: RunPhase::Transport,
        requests_total: 1,
        requests_done: 1,
        requests_pending: 0,
        reassignments: 0,
        nodes_alive: 1,
        sediments: 1000,
        impacts: 1000,
    });
    let size = stamp.encode(&msg, 0.0).len();
    let t0 = Instant::now();
    for i in 0..total {
        // Pace: message i is due at i / rate; sleep (not spin) until then, so the
        // publisher leaves the CPU to the recorder as a real node would.
        let due = Duration::from_secs_f64(i as f64 / rate);
        if let Some(wait) = due.checked_sub(t0.elapsed()) {
            std::thread::sleep(wait.max(Duration::from_micros(200)));
        }
        publisher.put(&stamp.encode(&msg, i as f64)).expect("put");
    }
    let sent_in = t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(1500));
    let _ = Command::new("kill")
        .args(["-TERM", &rec.id().to_string()])
        .status();
    let _ = rec.wait();
    let r = recorder::reader::read(&file).expect("read");
    let got = r.messages.len() as u64;
    let lost = r
        .metadata
        .iter()
        .find(|(n, _)| n == "recorder.stats")
        .and_then(|(_, m)| m.get("lost").cloned())
        .unwrap_or_default();
    let bytes = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
    println!(
        "{kind:<9} offered {:>8.0} msg/s ({size} B)  recorded {got}/{total} ({:.3} % lost; recorder counted {lost} lost)  file {:.1} B/msg",
        total as f64 / sent_in,
        100.0 * (total - got.min(total)) as f64 / total as f64,
        bytes as f64 / got.max(1) as f64
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let total: Option<u64> = args
        .iter()
        .position(|a| a == "--total")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok());
    let rates: Vec<f64> = args
        .iter()
        .enumerate()
        .filter(|(i, _)| !(*i > 0 && args[i - 1] == "--total"))
        .filter_map(|(_, a)| a.parse().ok())
        .collect();
    let rates = if rates.is_empty() {
        vec![100_000.0, 200_000.0]
    } else {
        rates
    };
    println!("recorder ingest: small messages published at a fixed rate, counted in the file");
    for kind in [TransportKind::Iceoryx2, TransportKind::Zenoh] {
        for &rate in &rates {
            run(kind, rate, total.unwrap_or((rate * 2.0) as u64));
        }
    }
}
