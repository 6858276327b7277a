//! Faults during real work: over zenoh through a router, a micro-node, then the router
//! and the run's recorder are SIGKILLed while a coupled adaptive run waits on micro-node
//! answers, the router and the node restarted, and the run finishes with the physics of the
//! fault-free run, bit for bit, its recording recovered up to the last flush; a micro-node is
//! SIGKILLed in the middle of an FVPM campaign, and another resumes it from the shared
//! checkpoint directory to the uninterrupted campaign's records, bit for bit.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::time::Duration;

use erosion_tests::*;

const LIMIT: Duration = Duration::from_secs(240);

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

const SCENE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/jet_analytic.toml");

/// `macro-node run` of the analytic jet (300 sediments, two passes) with `closure`,
/// into `out`.
fn jet_run(closure: &str, out: &Path) -> Vec<String> {
    let mut a = s(&[
        "run",
        SCENE,
        "--closure",
        closure,
        "--sediments",
        "300",
        "--passes",
        "2",
        "-o",
    ]);
    a.push(out.display().to_string());
    a
}

fn json(d: &Path, f: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(d.join(f)).unwrap()).unwrap()
}

/// A run's closure table without its provenance (node ids, wall times, request ids).
fn table_values(d: &Path) -> Vec<serde_json::Value> {
    json(d, "closure-table.json")["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| serde_json::json!([x["condition"], x["values"]]))
        .collect()
}

/// Samples merged by the refinement checkpoint at `ck` (0 while there is none).
fn refine_merged(ck: &Path) -> u64 {
    std::fs::read(ck)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|v| v["state"]["merged"].as_u64())
        .unwrap_or(0)
}

fn router_config(dir: &Path, port: u16) -> PathBuf {
    let f = dir.join("router.json5");
    std::fs::write(
        &f,
        format!(
            r#"{{ mode: "router", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }},
                 scouting: {{ multicast: {{ enabled: false }} }} }}"#
        ),
    )
    .unwrap();
    f
}

/// The pid of `parent`'s child process called `name`.
fn child_named(parent: u32, name: &str) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let pid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // pid (comm) state ppid …
        let (comm, rest) = stat.split_once(") ")?;
        let ppid: u32 = rest.split_whitespace().nth(1)?.parse().ok()?;
        (ppid == parent && comm.ends_with(&format!("({name}"))).then_some(pid)
    })
}

fn start_router(config: &Path, port: u16) -> Proc {
    let r = Proc::start("router", &[config.display().to_string()]);
    // The micro-nodes would wait for it (servers retry), but the macro run is a client
    // and fails at once: start nothing before it listens (CI once started the nodes
    // first, and client-mode servers then gave up — fixed in the transport too).
    wait_listening(port, LIMIT);
    r
}

/// Client mode, as `deploy/`'s roles: every message goes through the router (in peer
/// mode the processes mesh directly once the router has introduced them, and its death
/// changes nothing — measured: 0 re-sends, 0 nodes lost).
fn bus(ns: &str, port: u16, client: &Path) -> Vec<String> {
    s(&[
        "--transport",
        "zenoh",
        "--ns",
        ns,
        "--zenoh-config",
        &client.display().to_string(),
        "--zenoh-connect",
        &format!("tcp/127.0.0.1:{port}"),
    ])
}

/// One adaptive run through the router at `port` with two hand-launched micro-nodes
/// (each answer held 300 ms, so that the run waits on the bus); `fault` runs beside it.
fn adaptive_run(
    dir: &Path,
    tag: &str,
    port: u16,
    fault: impl FnOnce(&mut Proc, &mut Proc, &mut [Proc], &dyn Fn(&str) -> Proc) -> Vec<Proc>,
) -> PathBuf {
    let config = router_config(dir, port);
    let mut router = start_router(&config, port);
    let n = ns(tag);
    // Written once, before any process reads it (rewriting it while a process starts
    // lets that process read an empty file).
    let client = dir.join(format!("client-{tag}.json5"));
    std::fs::write(
        &client,
        r#"{ mode: "client", scouting: { multicast: { enabled: false } } }"#,
    )
    .unwrap();
    let node = |id: &str| {
        let mut a = s(&["serve", "--node-id", id, "--test-delay-ms", "300"]);
        a.extend(bus(&n, port, &client));
        Proc::start("micro-node", &a)
    };
    let mut nodes: Vec<Proc> = ["m1", "m2"].iter().map(|id| node(id)).collect();
    let out = dir.join(tag);
    let mut args = jet_run("adaptive", &out);
    args.push("--no-spawn".into());
    args.extend(bus(&n, port, &client));
    let mut run = Proc::start_logged("macro-node", &args, &dir.join(format!("{tag}-run.log")));
    let restarted = fault(&mut router, &mut run, &mut nodes, &node);
    assert_eq!(
        run.wait_exit(LIMIT),
        Some(0),
        "the {tag} run finishes with status 0"
    );
    drop(nodes);
    drop(restarted);
    out
}

fn router_killed_and_restarted() {
    let dir = tempdir("faults");
    let clean = adaptive_run(&dir, "clean", free_port(), |_, _, _, _| vec![]);
    let port = free_port();
    let config = router_config(&dir, port);
    let faulty_dir = dir.join("faulty");
    let faulty = adaptive_run(&dir, "faulty", port, |router, run, nodes, node| {
        // Into the refinement (its first round merged, and the recorder past a flush), a
        // micro-node dies while it holds a request (each answer takes it 300 ms) ...
        let t0 = std::time::Instant::now();
        let ck = faulty_dir.join("checkpoint-refine.json");
        let recorder = loop {
            let merged = refine_merged(&ck);
            if let Some(r) = child_named(run.child.id(), "recorder").filter(|_| merged > 0) {
                break r;
            }
            assert!(run.alive(), "the run ended before its first round");
            assert!(t0.elapsed() < LIMIT, "no refinement round in {LIMIT:?}");
            std::thread::sleep(Duration::from_millis(20));
        };
        std::thread::sleep(Duration::from_millis(600));
        nodes[0].kill9();
        // ... then the router and the run's recorder, hard.
        std::thread::sleep(Duration::from_millis(300));
        assert!(run.alive(), "the run is still going when the router dies");
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(recorder as i32),
            nix::sys::signal::Signal::SIGKILL,
        )
        .unwrap();
        router.kill9();
        std::thread::sleep(Duration::from_millis(1500));
        let router = start_router(&config, port);
        // The killed node comes back under its name.
        std::thread::sleep(Duration::from_millis(500));
        vec![router, node("m1")]
    });
    let (a, b) = (json(&clean, "summary.json"), json(&faulty, "summary.json"));
    // The recording: the run says its recorder died, and the file recovers with what
    // was flushed before.
    let log = std::fs::read_to_string(dir.join("faulty-run.log")).unwrap();
    assert!(
        log.contains("the recorder exited before the end of the run"),
        "{log}"
    );
    let fixed = dir.join("fixed.mcap");
    let rec = |args: &[&str]| run("recorder", &s(args), LIMIT);
    let broken = faulty.join("traffic.mcap").display().to_string();
    let out = rec(&["recover", &broken, "-o", &fixed.display().to_string()]);
    assert!(
        out.status.success(),
        "recover: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let count = |f: &str| -> u64 {
        let out = rec(&["info", f, "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["messages"].as_u64().unwrap()
    };
    let (kept, whole) = (
        count(&fixed.display().to_string()),
        count(&clean.join("traffic.mcap").display().to_string()),
    );
    assert!(
        kept > 0 && kept < whole,
        "recovered {kept} of {whole} messages"
    );
    eprintln!("recorder killed: {kept} messages recovered (the fault-free run recorded {whole})");
    // The outage was felt: requests re-sent or moved, or nodes lost and found again.
    let d = &b["dispatch"];
    let felt = ["reassignments", "resends", "nodes_lost"]
        .iter()
        .map(|k| d[*k].as_u64().unwrap())
        .sum::<u64>();
    assert!(felt > 0, "the router's death changed nothing: {d}");
    eprintln!("clean: {}\nfaulty: {d}", a["dispatch"]);
    let (ta, tb) = (table_values(&clean), table_values(&faulty));
    // Every sample both runs asked for has the same values (a closure is a pure
    // function of its condition, whoever computed it and however late).
    for x in &tb {
        if let Some(y) = ta.iter().find(|y| y[0] == x[0]) {
            assert_eq!(x, y, "a sample's values differ after the router was killed");
        }
    }
    // The refinement merges in rounds (the default): the same samples, in the same order,
    // and the same physics, bit for bit.
    assert_eq!(
        ta.len(),
        tb.len(),
        "other samples were chosen after the outage"
    );
    assert_eq!(ta, tb, "the tables differ after the router was killed");
    for f in ["ledger.csv", "profile.csv"] {
        assert_eq!(
            std::fs::read(clean.join(f)).unwrap(),
            std::fs::read(faulty.join(f)).unwrap(),
            "{f} differs after the router was killed"
        );
    }
    for k in [
        "global_erosion_rate_mg_per_kg",
        "eroded_mass_kg",
        "impacts",
        "closure_samples",
        "closure_samples_requested",
        "extrapolated_impacts",
    ] {
        assert_eq!(a[k], b[k], "summary {k}: {} against {}", a[k], b[k]);
    }
}

#[test]
fn router_killed_during_an_adaptive_run() {
    watchdog(
        LIMIT * 3,
        "router_killed_during_an_adaptive_run",
        router_killed_and_restarted,
    );
}

/// FVPM over the bus: the micro-node running a campaign is SIGKILLed mid-campaign; a
/// second node sharing its checkpoint directory takes the request over and resumes from
/// the checkpoint; the answer is the uninterrupted campaign's, and the campaign's every
/// impact record equals the uninterrupted one's bit for bit. (A draft campaign, 4 per
/// diameter and 30 impacts, answers the typed failure of an incubation not over: no
/// draft FVPM campaign erodes within seconds — measured, largest damage 0.17 after 30
/// impacts at 80 m/s — so a coupled adaptive run with FVPM samples is out of a test's
/// reach.)
fn fvpm_node_killed_mid_campaign() {
    use protocol::transport::TransportKind;
    let kind = TransportKind::Iceoryx2;
    let dir = tempdir("fvpm-kill");
    let ck = dir.join("checkpoints");
    let n = ns("fvpm-kill");
    let node = |id: &str| {
        let mut a = s(&["serve", "--node-id", id, "--checkpoint-dir"]);
        a.push(ck.display().to_string());
        a.extend(erosion_tests::bus(kind, &n));
        Proc::start_logged("micro-node", &a, &dir.join(format!("{id}.log")))
    };
    let job = s(&[
        "--speed",
        "100",
        "--angle",
        "90",
        "--diameter",
        "1e-4",
        "--fidelity",
        "fvpm",
        "--resolution",
        "4",
        "--impacts",
        "30",
        "--json",
    ]);
    let mut first = node("f1");
    wait_until_serving(
        endpoint(kind).as_ref(),
        &protocol::Topics::new(&n).unwrap(),
        1,
        LIMIT,
    );
    let mut q = s(&["closure", "query", "--no-spawn"]);
    q.extend(erosion_tests::bus(kind, &n));
    q.extend(job.iter().cloned());
    let query = std::thread::spawn(move || run("macro-node", &q, LIMIT));
    // Killed a few impacts in (the checkpoint is rewritten after every impact).
    let t0 = std::time::Instant::now();
    let file = loop {
        let found = std::fs::read_dir(&ck)
            .ok()
            .and_then(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).next());
        if let Some(f) = found.filter(|f| f.extension().is_some_and(|x| x == "ckpt")) {
            break f;
        }
        assert!(t0.elapsed() < LIMIT, "no checkpoint in {}", ck.display());
        std::thread::sleep(Duration::from_millis(20));
    };
    // Killed once the checkpoint has been rewritten twice more (two impacts past it).
    let stamp = |f: &Path| std::fs::metadata(f).and_then(|m| m.modified()).ok();
    let mut seen = vec![stamp(&file)];
    while seen.len() < 3 {
        let now = stamp(&file);
        if now.is_some() && !seen.contains(&now) {
            seen.push(now);
        }
        assert!(t0.elapsed() < LIMIT, "the checkpoint is not rewritten");
        std::thread::sleep(Duration::from_millis(5));
    }
    first.kill9();
    let _second = node("f2");
    let out = query.join().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)));
    assert_eq!(v["node_id"], "f2", "the second node answered: {v}");
    let reason = v["failure"]["solver_failed"]["reason"]
        .as_str()
        .unwrap_or_else(|| panic!("{v}"))
        .to_string();
    let log = std::fs::read_to_string(dir.join("f2.log")).unwrap();
    let after: u32 = log
        .split("after impact ")
        .nth(1)
        .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|k| k.parse().ok())
        .unwrap_or_else(|| panic!("f2 did not resume: {log}"));
    assert!((1..30).contains(&after), "resumed after impact {after}");
    // The uninterrupted campaign, here.
    let mut local = s(&["run"]);
    local.extend(job.iter().cloned());
    let h: serde_json::Value =
        serde_json::from_slice(&run("micro-node", &local, LIMIT).stdout).unwrap();
    assert_eq!(
        h["warning"].as_str().unwrap(),
        format!("solver failed: {reason}"),
        "the resumed campaign answers what the uninterrupted one says"
    );
    // Its records, from the checkpoint the resumed campaign finished.
    local.extend(s(&["--checkpoint", &file.display().to_string()]));
    let r: serde_json::Value =
        serde_json::from_slice(&run("micro-node", &local, LIMIT).stdout).unwrap();
    assert_eq!(r["resumed_impacts"], 30);
    let physics = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        v["records"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| {
                let mut x = x.clone();
                x.as_object_mut().unwrap().remove("wall_time_s");
                x
            })
            .collect()
    };
    assert_eq!(physics(&r), physics(&h), "the resumed campaign's records");
    eprintln!("f1 killed, f2 resumed after impact {after} of 30: {reason}");
}

#[test]
fn fvpm_node_killed_mid_campaign_resumes_on_another() {
    watchdog(
        LIMIT * 2,
        "fvpm_node_killed_mid_campaign_resumes_on_another",
        fvpm_node_killed_mid_campaign,
    );
}

/// An adaptive run SIGKILLed in the middle of its refinement, then `macro-node run
/// --resume DIR`: the refinement goes on from its last merged round
/// (`checkpoint-refine.json`), and the CSVs, the closure table and summary.json's numbers
/// equal the uninterrupted run's; the killed run's recorder finished its file (it stops
/// with its parent), and the resumed part is recorded beside it.
fn adaptive_run_killed_and_resumed() {
    use protocol::transport::TransportKind;
    let kind = TransportKind::Iceoryx2;
    let dir = tempdir("adaptive-resume");
    let n = ns("adaptive-resume");
    let _nodes: Vec<Proc> = ["m1", "m2"]
        .iter()
        .map(|id| {
            let mut a = s(&["serve", "--node-id", id, "--test-delay-ms", "300"]);
            a.extend(erosion_tests::bus(kind, &n));
            Proc::start("micro-node", &a)
        })
        .collect();
    wait_until_serving(
        endpoint(kind).as_ref(),
        &protocol::Topics::new(&n).unwrap(),
        2,
        LIMIT,
    );
    let args = |out: &Path| {
        let mut a = jet_run("adaptive", out);
        a.push("--no-spawn".into());
        a.extend(erosion_tests::bus(kind, &n));
        a
    };
    let clean = dir.join("clean");
    assert!(run("macro-node", &args(&clean), LIMIT).status.success());
    // Killed once two rounds are merged (of about a dozen).
    let cut = dir.join("cut");
    let mut p = Proc::start("macro-node", &args(&cut));
    let ck = cut.join("checkpoint-refine.json");
    let t0 = std::time::Instant::now();
    while refine_merged(&ck) < 8 {
        assert!(p.alive(), "the run ended before its second round");
        assert!(t0.elapsed() < LIMIT, "no refinement checkpoint");
        std::thread::sleep(Duration::from_millis(20));
    }
    let recorder = child_named(p.child.id(), "recorder").expect("the run records");
    p.kill9();
    let at_kill = refine_merged(&ck);
    // Its recorder stops with it and finishes the file.
    let t1 = std::time::Instant::now();
    // Gone, or a zombie nobody reaps yet (state Z).
    let running = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .ok()
            .and_then(|st| st.rsplit_once(") ").map(|(_, r)| !r.starts_with('Z')))
            .unwrap_or(false)
    };
    while running(recorder) {
        assert!(t1.elapsed() < LIMIT, "the recorder outlived the killed run");
        std::thread::sleep(Duration::from_millis(20));
    }
    let info = |f: &Path| -> serde_json::Value {
        let out = run(
            "recorder",
            &s(&["info", &f.display().to_string(), "--json"]),
            LIMIT,
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    assert_eq!(info(&cut.join("traffic.mcap"))["finished"], true);
    // Bare: the bus flags (iceoryx2, the namespace, --no-spawn) come from DIR/run.json.
    let r = s(&["run", "--resume", &cut.display().to_string()]);
    let out = run("macro-node", &r, LIMIT);
    let said = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "resume: {said}");
    assert!(
        said.contains(&format!(
            "resuming with the killed run's bus flags: --transport iceoryx2 --ns {n}"
        )) && said.contains("--no-spawn"),
        "{said}"
    );
    assert!(
        said.contains(&format!(
            "the refinement resumes after {at_kill} merged sample(s)"
        )),
        "{said}"
    );
    assert!(
        info(&cut.join("traffic-resumed-1.mcap"))["messages"]
            .as_u64()
            .unwrap()
            > 0
    );
    for f in ["ledger.csv", "profile.csv", "wall.csv"] {
        assert_eq!(
            std::fs::read(clean.join(f)).unwrap(),
            std::fs::read(cut.join(f)).unwrap(),
            "{f} differs after the resume"
        );
    }
    assert_eq!(
        table_values(&clean),
        table_values(&cut),
        "the closure tables"
    );
    let (a, b) = (json(&clean, "summary.json"), json(&cut, "summary.json"));
    let skip = [
        "wall_time_s",
        "transport_wall_time_s",
        "sediment_steps_per_second",
        "dispatch",
        "run_id",
    ];
    for (k, v) in a.as_object().unwrap() {
        if !skip.contains(&k.as_str()) {
            assert_eq!(Some(v), b.get(k), "summary.json {k}");
        }
    }
    assert!(!ck.exists(), "the refinement checkpoint is spent");
    // Its recording, in two parts, replays the run.
    let again = dir.join("again");
    let replay = jet_run(
        &format!("mcap:{}", cut.join("traffic.mcap").display()),
        &again,
    );
    let out = run("macro-node", &replay, LIMIT);
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("reading it with its 1 later part(s)"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(out.status.success());
    for f in ["ledger.csv", "profile.csv"] {
        assert_eq!(
            std::fs::read(clean.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f} differs when replayed from the two recordings"
        );
    }
    eprintln!(
        "killed after {at_kill} merged samples; resumed to {} samples, {} mg/kg, as the uninterrupted run",
        b["closure_samples"], b["global_erosion_rate_mg_per_kg"]
    );
}

#[test]
fn an_adaptive_run_killed_mid_refinement_resumes_to_the_same_result() {
    watchdog(
        LIMIT * 2,
        "an_adaptive_run_killed_mid_refinement_resumes_to_the_same_result",
        adaptive_run_killed_and_resumed,
    );
}
