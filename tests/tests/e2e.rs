//! Cross-process tests over both real transports (iceoryx2 and zenoh): micro-nodes,
//! macro-node sweeps, the recorder, faults. Every test runs under a watchdog.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use erosion_tests::*;
use protocol::envelope::{self, Stamper};
use protocol::transport::TransportKind;
use protocol::{Message, MessageKind};
use serde_json::Value;

const SPEEDS: &str = "5,20,80";
const ANGLES: &str = "10,30,90";
const DIAMETERS: &str = "5e-05,0.0002";
const LIMIT: Duration = Duration::from_secs(120);

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn micro(kind: TransportKind, ns: &str, id: &str, extra: &[&str]) -> Proc {
    let mut a = s(&["serve"]);
    a.extend(bus(kind, ns));
    a.extend(s(&["--node-id", id]));
    a.extend(s(extra));
    Proc::start("micro-node", &a)
}

fn recorder(kind: TransportKind, ns: &str, out: &Path) -> Proc {
    let mut a = s(&["record"]);
    a.extend(bus(kind, ns));
    a.extend(s(&["-o", &out.display().to_string()]));
    let p = Proc::start("recorder", &a);
    wait_for_file(out, Duration::from_secs(30));
    p
}

/// `macro-node closure sweep` arguments over a grid, writing `table`.
fn sweep_args(
    kind: TransportKind,
    ns: &str,
    grid: [&str; 3],
    table: &Path,
    extra: &[&str],
) -> Vec<String> {
    let mut a = s(&["closure", "sweep"]);
    a.extend(bus(kind, ns));
    a.extend(s(&[
        "--speeds",
        grid[0],
        "--angles",
        grid[1],
        "--diameters",
        grid[2],
        "--fidelity",
        "correlation",
        "-o",
    ]));
    a.push(table.display().to_string());
    a.extend(s(extra));
    a
}

fn sweep(kind: TransportKind, ns: &str, table: &Path, extra: &[&str]) -> std::process::Output {
    run(
        "macro-node",
        &sweep_args(kind, ns, [SPEEDS, ANGLES, DIAMETERS], table, extra),
        LIMIT,
    )
}

/// The in-process answer of `micro-node run` at a condition.
fn local_run(speed: f64, angle: f64, diameter: f64) -> Value {
    let out = run(
        "micro-node",
        &s(&[
            "run",
            "--speed",
            &speed.to_string(),
            "--angle",
            &angle.to_string(),
            "--diameter",
            &diameter.to_string(),
            "--fidelity",
            "correlation",
            "--json",
        ]),
        Duration::from_secs(30),
    );
    assert!(out.status.success());
    serde_json::from_slice(&out.stdout).expect("run --json prints JSON")
}

/// Every sample of the table equals `micro-node run` at its condition, bit for bit.
fn assert_table_matches_run(table: &Path, expected_samples: usize) {
    let t: Value = serde_json::from_slice(&std::fs::read(table).expect("table written"))
        .expect("table is JSON");
    let samples = t["samples"].as_array().expect("samples");
    assert_eq!(samples.len(), expected_samples, "one sample per grid point");
    for smp in samples {
        let c = &smp["condition"];
        let want = local_run(
            c["speed"].as_f64().unwrap(),
            c["angle"].as_f64().unwrap(),
            c["diameter"].as_f64().unwrap(),
        );
        for f in [
            "restitution_normal",
            "restitution_tangential",
            "erosion_rate",
            "erosion_rate_stderr",
        ] {
            assert_eq!(smp["values"][f].as_f64(), want[f].as_f64(), "{f} at {c}");
        }
    }
}

fn recorded(file: &Path) -> recorder::reader::Recording {
    recorder::reader::read(file).expect("recording readable")
}

/// Request ids in requests and in responses of a recording.
fn ids(rec: &recorder::reader::Recording) -> (BTreeSet<u64>, BTreeSet<u64>, usize) {
    let (mut req, mut resp, mut bad) = (BTreeSet::new(), BTreeSet::new(), 0);
    for m in &rec.messages {
        match envelope::decode(&m.data, usize::MAX) {
            Ok((_, Message::ClosureRequest(r))) => {
                req.insert(r.request_id);
            }
            Ok((_, Message::ClosureResponse(r))) => {
                resp.insert(r.request_id);
            }
            Ok(_) => {}
            Err(_) => bad += 1,
        }
    }
    (req, resp, bad)
}

fn sweep_with_hand_launched_nodes_and_recording(kind: TransportKind) {
    let n = ns("sweep");
    let dir = tempdir("sweep");
    let mcap = dir.join("traffic.mcap");
    let mut rec = recorder(kind, &n, &mcap);
    let _m1 = micro(kind, &n, "m1", &[]);
    let _m2 = micro(kind, &n, "m2", &[]);
    let table = dir.join("table.json");
    let out = sweep(kind, &n, &table, &["--no-spawn"]);
    assert!(
        out.status.success(),
        "sweep failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_table_matches_run(&table, 18);
    std::thread::sleep(Duration::from_millis(500));
    rec.term();
    assert_eq!(
        rec.wait_exit(Duration::from_secs(20)),
        Some(0),
        "recorder exits 0 after SIGTERM"
    );
    let r = recorded(&mcap);
    assert!(
        r.finished && r.truncated.is_none(),
        "finished file: {:?}",
        r.truncated
    );
    let (req, resp, bad) = ids(&r);
    assert_eq!(bad, 0);
    assert_eq!(
        req.len(),
        18,
        "every request recorded; responses recorded: {}",
        resp.len()
    );
    assert_eq!(
        resp, req,
        "every response recorded, for exactly the requests"
    );
    // The JSON export parses and keeps the Rust field names.
    let json = dir.join("export.json");
    let out = run(
        "recorder",
        &s(&[
            "export",
            &mcap.display().to_string(),
            "-o",
            &json.display().to_string(),
            "--format",
            "json",
        ]),
        LIMIT,
    );
    assert!(out.status.success());
    let doc: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).expect("export parses");
    let responses: Vec<&Value> = doc["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["schema"] == "ClosureResponse")
        .collect();
    assert_eq!(responses.len(), 18);
    for m in responses {
        for f in [
            "restitution_normal",
            "restitution_tangential",
            "erosion_rate",
            "erosion_rate_stderr",
        ] {
            assert!(m["message"][f].is_f64(), "{f} in {m}");
        }
    }
    let csv = dir.join("csv");
    let out = run(
        "recorder",
        &s(&[
            "export",
            &mcap.display().to_string(),
            "-o",
            &csv.display().to_string(),
            "--format",
            "csv",
        ]),
        LIMIT,
    );
    assert!(out.status.success());
    let resp_csv =
        std::fs::read_to_string(csv.join(format!("erosion__{n}__closure__response.csv")))
            .expect("response csv");
    assert_eq!(resp_csv.lines().count(), 19, "header + 18 rows");
    assert!(resp_csv.lines().next().unwrap().contains("erosion_rate"));
    // The Foxglove export: json channels with jsonschema schemas named after the types.
    let fox = dir.join("foxglove.mcap");
    let out = run(
        "recorder",
        &s(&[
            "export",
            &mcap.display().to_string(),
            "-o",
            &fox.display().to_string(),
            "--format",
            "json",
        ]),
        LIMIT,
    );
    assert!(out.status.success());
    let f = recorded(&fox);
    assert!(f.finished);
    assert!(f.channels.values().all(|c| c.message_encoding == "json"));
    assert!(f.schemas.values().all(|x| x.encoding == "jsonschema"));
    assert!(f.schemas.values().any(|x| x.name == "ClosureResponse"));
    assert_eq!(f.messages.len(), r.messages.len());
    for m in &f.messages {
        let v: Value = serde_json::from_slice(&m.data).expect("json message");
        assert!(v.is_object());
    }
}

fn sweep_spawns_workers_on_demand(kind: TransportKind) {
    let n = ns("spawn");
    let dir = tempdir("spawn");
    let table = dir.join("table.json");
    let mcap = dir.join("traffic.mcap");
    let out = sweep(
        kind,
        &n,
        &table,
        &[
            "--max-local-micro",
            "2",
            "--record",
            &mcap.display().to_string(),
        ],
    );
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "sweep failed: {text}");
    assert_table_matches_run(&table, 18);
    let (req, resp, _) = ids(&recorded(&mcap));
    assert_eq!(resp, req);
    assert_eq!(resp.len(), 18);
    // The recording feeds a table: the same 18 samples; importing again merges nothing.
    let imported = dir.join("imported.json");
    for merged in ["18 sample(s) merged", "0 sample(s) merged"] {
        let o = Command::new(bin("macro-node"))
            .args(["closure", "import"])
            .arg(&mcap)
            .arg("-o")
            .arg(&imported)
            .output()
            .expect("import runs");
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success() && text.contains(merged), "{text}");
    }
    assert_table_matches_run(&imported, 18);
    let a: Value = serde_json::from_slice(&std::fs::read(&table).unwrap()).unwrap();
    let b: Value = serde_json::from_slice(&std::fs::read(&imported).unwrap()).unwrap();
    let conds = |v: &Value| -> BTreeSet<String> {
        v["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["condition"].to_string())
            .collect()
    };
    assert_eq!(conds(&a), conds(&b));
    // A second sweep into the table merges: one new speed adds its 6 samples and keeps
    // the 18 byte for byte; the recording it names again is refused, not replaced.
    let before = std::fs::read(&mcap).unwrap();
    let again = sweep_args(
        kind,
        &n,
        ["20,40", ANGLES, DIAMETERS],
        &table,
        &[
            "--max-local-micro",
            "2",
            "--record",
            &mcap.display().to_string(),
        ],
    );
    let o = run("macro-node", &again, LIMIT);
    // (`run` keeps stdout only; the message is checked in macro-node's cli tests.)
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read(&mcap).unwrap(), before);
    let o = run("macro-node", &again[..again.len() - 2], LIMIT);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success()
            && text.contains("6 sample(s) merged")
            && text.contains("18 before, 24 in all; 6 duplicate(s)"),
        "{text}"
    );
    let merged: Value = serde_json::from_slice(&std::fs::read(&table).unwrap()).unwrap();
    let kept: Vec<&Value> = merged["samples"]
        .as_array()
        .unwrap()
        .iter()
        .take(18)
        .collect();
    let first: Vec<&Value> = a["samples"].as_array().unwrap().iter().collect();
    assert_eq!(kept, first, "the earlier samples are kept as they were");
    assert_eq!(merged["samples"].as_array().unwrap().len(), 24);
}

/// Two nodes up before the sweep starts share its requests: the dispatcher knows both
/// before it assigns the first (the defect: over zenoh one node got all 24 of a sweep,
/// the other being learnt of only at its next 1 Hz heartbeat).
fn sweep_spreads_over_nodes_already_running(kind: TransportKind) {
    let n = ns("spread");
    let dir = tempdir("spread");
    let topics = protocol::Topics::new(&n).unwrap();
    let _m1 = micro(kind, &n, "m1", &[]);
    let _m2 = micro(kind, &n, "m2", &[]);
    // Both serving, then a period more, so that the sweep starts between two heartbeats.
    wait_until_serving(endpoint(kind).as_ref(), &topics, 2, LIMIT);
    std::thread::sleep(Duration::from_millis(1300));
    let table = dir.join("table.json");
    let out = sweep(kind, &n, &table, &["--no-spawn"]);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "sweep failed: {stdout}");
    let line = served_line(&stdout);
    let count = |node: &str| -> usize {
        line.split([':', ',', ';'])
            .map(str::trim)
            .find_map(|w| w.strip_prefix(&format!("{node} ")))
            .and_then(|k| k.parse().ok())
            .unwrap_or(0)
    };
    // Least-loaded assignment, one request in flight per node: 9 each when both are
    // known from the start; at least 6 each leaves room for a node that answers slower.
    assert!(count("m1") >= 6 && count("m2") >= 6, "{line}");
    assert_eq!(count("m1") + count("m2"), 18, "{line}");
    // Both known before their next periodic heartbeat (1 s) could have told it.
    for node in ["m1", "m2"] {
        let ms = known_after_ms(line, node);
        assert!(ms < 900.0, "{node} known only after {ms} ms: {line}");
    }
    assert_table_matches_run(&table, 18);
}

/// 1,000 queued requests over eight micro-nodes: each answered once, the work spread,
/// the dispatcher's memory bounded (it holds the requests and answers, ~6 kB each).
fn thousand_requests_over_eight_nodes(kind: TransportKind) {
    let n = ns("load");
    let dir = tempdir("load");
    let nodes: Vec<Proc> = (1..=8)
        .map(|i| micro(kind, &n, &format!("n{i}"), &[]))
        .collect();
    wait_until_serving(
        endpoint(kind).as_ref(),
        &protocol::Topics::new(&n).unwrap(),
        8,
        LIMIT,
    );
    let list = |a: f64, b: f64| -> String {
        (0..10)
            .map(|i| format!("{:.4e}", a + (b - a) * i as f64 / 9.0))
            .collect::<Vec<_>>()
            .join(",")
    };
    let (speeds, angles, diameters) = (list(2.0, 100.0), list(5.0, 90.0), list(2e-5, 5e-4));
    let table = dir.join("table.json");
    let out = run(
        "macro-node",
        &sweep_args(
            kind,
            &n,
            [&speeds, &angles, &diameters],
            &table,
            &["--no-spawn"],
        ),
        LIMIT,
    );
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "sweep failed: {stdout}");
    assert!(
        stdout.contains("1000 sample(s) merged") && stdout.contains("0 duplicate(s)"),
        "{stdout}"
    );
    assert!(stdout.contains("0 failure(s), 0 unanswered"), "{stdout}");
    let t: Value = serde_json::from_slice(&std::fs::read(&table).unwrap()).unwrap();
    let samples = t["samples"].as_array().unwrap();
    let conditions: BTreeSet<String> = samples.iter().map(|x| x["condition"].to_string()).collect();
    assert_eq!(conditions.len(), 1000, "one sample per request");
    let mut by_node: BTreeMap<String, usize> = BTreeMap::new();
    for x in samples {
        *by_node
            .entry(x["provenance"]["node_id"].as_str().unwrap().to_string())
            .or_insert(0) += 1;
    }
    // A fair share is 125 (measured 124–126); a node that answers slower gets fewer.
    assert_eq!(by_node.len(), 8, "every node served: {by_node:?}");
    assert!(by_node.values().all(|&k| k >= 60), "{by_node:?}");
    let mib: f64 = stdout
        .split("peak memory ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("no peak memory: {stdout}"));
    // Measured 21.6 MiB (zenoh) and 88.9 MiB (iceoryx2, its shared-memory segments).
    assert!(mib < 256.0, "dispatcher peak memory {mib} MiB");
    drop(nodes);
}

fn killed_node_request_is_reassigned(kind: TransportKind) {
    let n = ns("kill");
    let dir = tempdir("kill");
    let table = dir.join("table.json");
    // A slow node takes the first requests; it is killed while it holds them.
    let mut slow = micro(kind, &n, "slow", &["--test-delay-ms", "60000"]);
    let a = sweep_args(
        kind,
        &n,
        ["10,40", "20,90", "1e-4"],
        &table,
        &["--no-spawn"],
    );
    let mut sweep = Proc::start("macro-node", &a);
    std::thread::sleep(Duration::from_secs(4));
    assert!(
        sweep.alive(),
        "sweep cannot finish while the only node is stuck"
    );
    slow.kill9();
    let _fast = micro(kind, &n, "fast", &[]);
    assert_eq!(
        sweep.wait_exit(LIMIT),
        Some(0),
        "sweep completes after re-assignment"
    );
    let mut stdout = String::new();
    use std::io::Read;
    sweep
        .child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    let words: Vec<&str> = stdout.split_whitespace().collect();
    let reassigned: u32 = words
        .iter()
        .position(|w| w.starts_with("re-assignment(s)"))
        .and_then(|i| words.get(i.wrapping_sub(1)))
        .and_then(|x| x.parse().ok())
        .unwrap_or(0);
    assert!(
        reassigned >= 1,
        "at least one request re-assigned: {stdout}"
    );
    assert_table_matches_run(&table, 4);
}

fn bad_payloads_are_counted_and_the_node_keeps_serving(kind: TransportKind) {
    let n = ns("bad");
    let topics = protocol::Topics::new(&n).unwrap();
    let bus_ep = endpoint(kind);
    let mut statuses = bus_ep.subscriber(&topics.status("m1").unwrap()).unwrap();
    let mut responses = bus_ep.subscriber(&topics.response()).unwrap();
    let mut req_pub = bus_ep.publisher(&topics.request("m1").unwrap()).unwrap();
    let mut node = micro(kind, &n, "m1", &[]);
    let t0 = Instant::now();
    while statuses.recv(Duration::from_millis(200)).unwrap().is_none() {
        assert!(t0.elapsed() < Duration::from_secs(30), "no heartbeat");
    }
    std::thread::sleep(Duration::from_millis(500));
    let mut stamp = Stamper::new();
    let mut good = protocol::ClosureRequest {
        request_id: 77,
        node_id: "m1".into(),
        run_id: "bad".into(),
        condition: protocol::ImpactCondition {
            speed: 20.0,
            angle: 30.0,
            diameter: 1e-4,
        },
        target: protocol::MaterialCard::builtin("copper-c1020").unwrap(),
        sediment: protocol::SedimentCard::builtin("silica").unwrap(),
        fidelity: protocol::Fidelity::Correlation,
    };
    let valid = stamp.encode(&Message::ClosureRequest(good.clone()), 0.0);
    let mut wrong_version = valid.clone();
    wrong_version[4] = 9;
    let payloads: Vec<Vec<u8>> = vec![
        Vec::new(),
        b"garbage, not an envelope".to_vec(),
        valid[..valid.len() / 2].to_vec(),
        vec![0u8; 2 << 20],
        wrong_version,
    ];
    for p in &payloads {
        req_pub.put(p).unwrap();
    }
    good.request_id = 78;
    req_pub
        .put(&stamp.encode(&Message::ClosureRequest(good), 0.0))
        .unwrap();
    // The valid request after the garbage is answered, and the version mismatch is answered with a typed failure.
    let (mut answered, mut mismatch) = (false, false);
    let t0 = Instant::now();
    while !(answered && mismatch) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "answered={answered} mismatch={mismatch}"
        );
        if let Some(r) = responses.recv(Duration::from_millis(200)).unwrap()
            && let Ok((_, Message::ClosureResponse(r))) =
                envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
        {
            answered |= r.request_id == 78 && r.failure.is_none();
            mismatch |= matches!(
                r.failure,
                Some(protocol::ClosureFailure::VersionMismatch { got: 9, .. })
            );
        }
    }
    let t0 = Instant::now();
    let rejected = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no heartbeat with the counts"
        );
        if let Some(r) = statuses.recv(Duration::from_millis(200)).unwrap()
            && let Ok((_, Message::NodeStatus(st))) =
                envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
            && st.served >= 1
        {
            break st.rejected;
        }
    };
    assert_eq!(rejected.empty, 1, "{rejected:?}");
    assert_eq!(rejected.bad_magic, 1, "{rejected:?}");
    assert_eq!(rejected.truncated, 1, "{rejected:?}");
    assert_eq!(rejected.oversize, 1, "{rejected:?}");
    assert_eq!(rejected.version_mismatch, 1, "{rejected:?}");
    assert!(node.alive(), "the node survived");
    node.term();
    assert_eq!(node.wait_exit(Duration::from_secs(20)), Some(0));
}

fn killed_recorder_is_recovered(kind: TransportKind) {
    let n = ns("recover");
    let dir = tempdir("recover");
    let mcap = dir.join("killed.mcap");
    let topics = protocol::Topics::new(&n).unwrap();
    let ep = endpoint(kind);
    let mut p = ep.publisher(&topics.run_status("r1").unwrap()).unwrap();
    let mut rec = recorder(kind, &n, &mcap);
    let mut stamp = Stamper::new();
    const N: u64 = 300;
    for i in 0..N {
        let m = Message::RunStatus(protocol::RunStatus {
            run_id: "r1".into(),
            phase: protocol::RunPhase::Sweeping,
            requests_total: i,
            requests_done: i,
            requests_pending: 0,
            reassignments: 0,
            nodes_alive: 1,
            sediments: 0,
            impacts: 0,
        });
        p.put(&stamp.encode(&m, i as f64)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    // Past the flush period, everything sent is on disk; then the recorder dies hard.
    std::thread::sleep(Duration::from_millis(1500));
    rec.kill9();
    let broken = recorded(&mcap);
    assert!(!broken.finished);
    let fixed = dir.join("fixed.mcap");
    let out = run(
        "recorder",
        &s(&[
            "recover",
            &mcap.display().to_string(),
            "-o",
            &fixed.display().to_string(),
        ]),
        LIMIT,
    );
    assert!(out.status.success());
    let r = recorded(&fixed);
    assert!(r.finished && r.truncated.is_none());
    let seqs: Vec<u64> = r
        .messages
        .iter()
        .filter_map(|m| envelope::decode(&m.data, usize::MAX).ok())
        .filter(|(h, _)| h.kind == MessageKind::RunStatus)
        .map(|(h, _)| h.sequence)
        .collect();
    assert_eq!(
        seqs,
        (0..N).collect::<Vec<_>>(),
        "every message up to the last flush, in order"
    );
    assert!(
        r.metadata
            .iter()
            .any(|(name, m)| name == "recorder" && m.contains_key("protocol_version"))
    );
    let out = run(
        "recorder",
        &s(&["info", &fixed.display().to_string(), "--json"]),
        LIMIT,
    );
    let info: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["messages"].as_u64(), Some(N));
}

fn replay_into_second_recorder_gives_same_sequence(kind: TransportKind) {
    let n = ns("replay");
    let dir = tempdir("replay");
    let first = dir.join("first.mcap");
    let mut rec = recorder(kind, &n, &first);
    let _m1 = micro(kind, &n, "m1", &[]);
    let table = dir.join("t.json");
    assert!(sweep(kind, &n, &table, &["--no-spawn"]).status.success());
    std::thread::sleep(Duration::from_millis(500));
    rec.term();
    assert_eq!(rec.wait_exit(Duration::from_secs(20)), Some(0));
    drop(_m1);
    // Only what the macro and micro nodes said (heartbeats are periodic, so their count depends on timing).
    let key = |r: &recorder::reader::Recording| -> BTreeMap<String, Vec<Vec<u8>>> {
        let mut m: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
        for x in &r.messages {
            m.entry(x.topic.clone()).or_default().push(x.data.clone());
        }
        m
    };
    let a = key(&recorded(&first));
    let second = dir.join("second.mcap");
    let mut rec2 = recorder(kind, &n, &second);
    let out = run(
        "recorder",
        &s(&[
            "replay",
            &first.display().to_string(),
            "--transport",
            &kind.to_string(),
            "--ns",
            &n,
            "--rate",
            "4",
        ]),
        LIMIT,
    );
    assert!(out.status.success());
    std::thread::sleep(Duration::from_millis(500));
    rec2.term();
    assert_eq!(rec2.wait_exit(Duration::from_secs(20)), Some(0));
    let b = key(&recorded(&second));
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "same topics"
    );
    for (topic, msgs) in &a {
        assert_eq!(
            &b[topic], msgs,
            "same messages in the same order on {topic}"
        );
    }
}

fn terminated_node_answers_interrupted_and_exits_0(kind: TransportKind) {
    let n = ns("term");
    let dir = tempdir("term");
    let table = dir.join("table.json");
    let topics = protocol::Topics::new(&n).unwrap();
    let ep = endpoint(kind);
    let mut responses = ep.subscriber(&topics.response()).unwrap();
    let mut slow = micro(kind, &n, "slow", &["--test-delay-ms", "60000"]);
    let a = sweep_args(kind, &n, ["15", "45", "1e-4"], &table, &["--no-spawn"]);
    let mut sweep = Proc::start("macro-node", &a);
    std::thread::sleep(Duration::from_secs(3));
    slow.term();
    // Read while the node lingers: over shared memory its last answer lives in its memory.
    let t0 = Instant::now();
    let interrupted = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no interrupted answer"
        );
        if let Some(r) = responses.recv(Duration::from_millis(200)).unwrap()
            && let Ok((_, Message::ClosureResponse(r))) =
                envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
        {
            break r;
        }
    };
    assert!(
        matches!(interrupted.failure, Some(protocol::ClosureFailure::Interrupted { ref node_id }) if node_id == "slow"),
        "{:?}",
        interrupted.failure
    );
    assert_eq!(
        slow.wait_exit(Duration::from_secs(10)),
        Some(0),
        "SIGTERM: exit 0"
    );
    let _fast = micro(kind, &n, "fast", &[]);
    assert_eq!(
        sweep.wait_exit(LIMIT),
        Some(0),
        "the request went to the other node"
    );
    assert_table_matches_run(&table, 1);
}

/// A second node under an id that a live node serves is refused (exit 2, the holder's pid
/// named) before it publishes anything; once the holder has stopped, the id is free again.
fn duplicate_node_id_is_refused(kind: TransportKind) {
    let n = ns("dup");
    let topics = protocol::Topics::new(&n).unwrap();
    let ep = endpoint(kind);
    let mut beats = ep.subscriber(&topics.status("dup").unwrap()).unwrap();
    let mut first = micro(kind, &n, "dup", &[]);
    let t0 = Instant::now();
    let holder = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no heartbeat from the first node"
        );
        if let Some(r) = beats.recv(Duration::from_millis(200)).unwrap()
            && let Ok((_, Message::NodeStatus(s))) =
                envelope::decode(&r.payload, envelope::DEFAULT_MAX_SIZE)
        {
            break s.pid;
        }
    };
    let second = |idle: &str| {
        let mut a = s(&["serve"]);
        a.extend(bus(kind, &n));
        a.extend(s(&["--node-id", "dup", "--idle-exit", idle]));
        Command::new(bin("micro-node")).args(&a).output().unwrap()
    };
    let out = second("5");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("\"dup\" is already served by pid") && err.contains(&holder.to_string()),
        "{err}"
    );
    assert!(first.alive(), "the holder keeps serving");
    first.term();
    assert_eq!(first.wait_exit(Duration::from_secs(10)), Some(0));
    let out = second("1");
    assert_eq!(
        out.status.code(),
        Some(0),
        "a stopped node frees its id: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `closure refine` spawns workers on demand and refines a table for a ledger until the
/// estimated error of its total is under the tolerance; every sample is the micro-node's
/// answer; a second run on the same table has nothing to do.
fn refine_reaches_the_tolerance_for_a_ledger(kind: TransportKind) {
    let n = ns("refine");
    let dir = tempdir("refine");
    let table = dir.join("table.json");
    let ledger = dir.join("ledger.csv");
    let mut csv = String::from("speed,angle,diameter,mass\n");
    for i in 0..400 {
        let f = i as f64 / 400.0;
        let speed = 2.0 * (7.0f64).powf((f * 7.3) % 1.0);
        let angle = 10.0 + 80.0 * ((f * 13.7) % 1.0);
        let diameter = 5e-5 * (4.0f64).powf((f * 3.1) % 1.0);
        csv.push_str(&format!(
            "{speed},{angle},{diameter},{}\n",
            2650.0 * std::f64::consts::FRAC_PI_6 * diameter.powi(3)
        ));
    }
    std::fs::write(&ledger, csv).unwrap();
    let mut args = s(&["closure", "refine"]);
    args.extend(bus(kind, &n));
    args.extend(s(&[
        "--ledger",
        &ledger.display().to_string(),
        "-o",
        &table.display().to_string(),
        "--max-local-micro",
        "2",
        "--json",
    ]));
    let out = run("macro-node", &args, LIMIT);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "refine failed: {text} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_str(&text).expect("json outcome");
    assert_eq!(v["stopped"], "tolerance", "{v}");
    assert!(v["estimate"]["relative_error"].as_f64().unwrap() <= 0.05);
    let merged = v["merged"].as_u64().unwrap() as usize;
    assert!(merged >= 7, "{v}");
    assert_table_matches_run(&table, merged);
    let again = run("macro-node", &args, LIMIT);
    let v2: Value = serde_json::from_slice(&again.stdout).expect("json outcome");
    assert_eq!(v2["runs"], 0, "{v2}");
    assert_eq!(v2["samples"].as_u64().unwrap() as usize, merged);
}

/// `macro-node run --closure adaptive` refines the closure for the scene's impacts with
/// spawned micro-nodes and records the traffic; `--closure mcap:traffic.mcap` re-runs the
/// scene from that recording and reproduces its outputs bit for bit.
fn adaptive_run_is_reproduced_from_its_recording(kind: TransportKind) {
    let n = ns("adaptive");
    let dir = tempdir("adaptive");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/jet_analytic.toml");
    let first = dir.join("first");
    let mut args = s(&[
        "run",
        scene,
        "--closure",
        "adaptive",
        "--sediments",
        "300",
        "--passes",
        "2",
        "--max-local-micro",
        "2",
        "-o",
    ]);
    args.push(first.display().to_string());
    args.extend(bus(kind, &n));
    let out = run("macro-node", &args, LIMIT);
    assert!(
        out.status.success(),
        "adaptive run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: Value =
        serde_json::from_slice(&std::fs::read(first.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["refinement"]["stopped"], "tolerance", "{summary}");
    let requested = summary["closure_samples_requested"].as_u64().unwrap();
    assert!(requested >= 7, "{summary}");
    assert_eq!(
        summary["closure_samples"].as_u64().unwrap(),
        requested,
        "every answer merged (drained)"
    );
    let again = dir.join("again");
    let mcap = format!("mcap:{}", first.join("traffic.mcap").display());
    let args = s(&[
        "run",
        scene,
        "--closure",
        &mcap,
        "--sediments",
        "300",
        "--passes",
        "2",
        "-o",
        &again.display().to_string(),
    ]);
    let out = run("macro-node", &args, LIMIT);
    assert!(
        out.status.success(),
        "mcap run failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["ledger.csv", "profile.csv", "closure-table.json"] {
        assert_eq!(
            std::fs::read(first.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f} differs"
        );
    }
}

/// An FVPM closure over the bus: a hand-launched node with a checkpoint directory runs
/// the campaign (coarse: 4 particles per diameter, 2 impacts), writes its checkpoint
/// there, and answers what `micro-node run` says of the same campaign — here the typed
/// failure of an incubation that is not over, never a number.
fn fvpm_campaign_over_the_bus(kind: TransportKind) {
    let n = ns("fvpm");
    let dir = tempdir("fvpm");
    let ck = dir.join("checkpoints");
    let _node = micro(
        kind,
        &n,
        "f1",
        &["--checkpoint-dir", &ck.display().to_string()],
    );
    let cond = ["--speed", "100", "--angle", "90", "--diameter", "1e-4"];
    let knobs = [
        "--fidelity",
        "fvpm",
        "--resolution",
        "4",
        "--impacts",
        "2",
        "--json",
    ];
    let mut a = s(&["closure", "query", "--no-spawn"]);
    a.extend(bus(kind, &n));
    a.extend(s(&cond));
    a.extend(s(&knobs));
    let out = run("macro-node", &a, LIMIT);
    let v: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stderr)));
    let reason = v["failure"]["solver_failed"]["reason"]
        .as_str()
        .unwrap_or_else(|| panic!("{v}"));
    assert!(reason.contains("incubation not over"), "{reason}");
    assert!(v["erosion_rate"].is_null());
    let mut local = s(&["run"]);
    local.extend(s(&cond));
    local.extend(s(&knobs));
    let here = run("micro-node", &local, LIMIT);
    let h: Value = serde_json::from_slice(&here.stdout).unwrap();
    assert_eq!(
        h["warning"].as_str().unwrap(),
        format!("solver failed: {reason}"),
        "the bus answers what the local run says"
    );
    let files: Vec<_> = std::fs::read_dir(&ck)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        files.len() == 1 && files[0].starts_with("campaign-") && files[0].ends_with(".ckpt"),
        "{files:?}"
    );
}

macro_rules! over_both_transports {
    ($($name:ident),*) => {
        mod iceoryx2 {
            $(#[test] fn $name() { erosion_tests::watchdog(super::LIMIT * 2, stringify!($name), || super::$name(protocol::transport::TransportKind::Iceoryx2)) })*
        }
        mod zenoh {
            $(#[test] fn $name() { erosion_tests::watchdog(super::LIMIT * 2, stringify!($name), || super::$name(protocol::transport::TransportKind::Zenoh)) })*
        }
    };
}

over_both_transports!(
    sweep_with_hand_launched_nodes_and_recording,
    sweep_spawns_workers_on_demand,
    sweep_spreads_over_nodes_already_running,
    thousand_requests_over_eight_nodes,
    killed_node_request_is_reassigned,
    terminated_node_answers_interrupted_and_exits_0,
    duplicate_node_id_is_refused,
    bad_payloads_are_counted_and_the_node_keeps_serving,
    killed_recorder_is_recovered,
    replay_into_second_recorder_gives_same_sequence,
    refine_reaches_the_tolerance_for_a_ledger,
    adaptive_run_is_reproduced_from_its_recording,
    fvpm_campaign_over_the_bus
);
