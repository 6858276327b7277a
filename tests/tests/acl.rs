//! The deployment of `deploy/`: a zenoh router with user/password authentication and
//! the role ACL of `deploy/router.json5`, run by the test (in-process, the same zenoh as
//! `zenohd` 1.10.2), with micro-nodes, a sweep and hostile clients joining it through the
//! role configs of `deploy/`. Each refusal is checked beside the same action by the role
//! allowed to do it, so the test fails if the ACL let everything through or nothing.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use erosion_tests::*;
use protocol::envelope::{self, Stamper};
use protocol::transport::{Subscriber, Transport, ZenohOptions, ZenohTransport};
use protocol::{
    ClosureRequest, ClosureResponse, Fidelity, ImpactCondition, MaterialCard, Message,
    SedimentCard, Topics,
};

const LIMIT: Duration = Duration::from_secs(120);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// deploy/router.json5 on a loopback port, its dictionary found from anywhere.
fn router_config(dir: &Path, port: u16) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("deploy/router.json5")).unwrap();
    assert!(text.contains("tcp/0.0.0.0:7447") && text.contains("\"deploy/users.txt\""));
    let users = repo().join("deploy/users.txt").canonicalize().unwrap();
    let text = text
        .replace("tcp/0.0.0.0:7447", &format!("tcp/127.0.0.1:{port}"))
        .replace(
            "\"deploy/users.txt\"",
            &format!("{:?}", users.display().to_string()),
        );
    let f = dir.join("router.json5");
    std::fs::write(&f, text).unwrap();
    f
}

/// A config of a client with no credentials at all.
fn stranger_config(dir: &Path) -> PathBuf {
    let f = dir.join("stranger.json5");
    std::fs::write(
        &f,
        r#"{ mode: "client", scouting: { multicast: { enabled: false } } }"#,
    )
    .unwrap();
    f
}

fn role(name: &str) -> PathBuf {
    repo().join(format!("deploy/{name}.json5"))
}

fn try_client(
    config: &Path,
    port: u16,
) -> Result<ZenohTransport, protocol::transport::TransportError> {
    ZenohTransport::open(&ZenohOptions {
        config_file: Some(config.to_path_buf()),
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    })
}

fn client(config: &Path, port: u16) -> ZenohTransport {
    try_client(config, port).unwrap()
}

/// The micro role's config with another password.
fn wrong_password(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(role("micro")).unwrap();
    assert!(text.contains("change-me-micro"));
    let f = dir.join("wrong.json5");
    std::fs::write(&f, text.replace("change-me-micro", "guess")).unwrap();
    f
}

fn bus_args(ns: &str, config: &Path, port: u16) -> Vec<String> {
    [
        "--transport",
        "zenoh",
        "--ns",
        ns,
        "--zenoh-config",
        &config.display().to_string(),
        "--zenoh-connect",
        &format!("tcp/127.0.0.1:{port}"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn request(run: &str, id: u64, node: &str) -> ClosureRequest {
    ClosureRequest {
        request_id: id,
        node_id: node.into(),
        run_id: run.into(),
        condition: ImpactCondition {
            speed: 20.0,
            angle: 30.0,
            diameter: 1e-4,
        },
        target: MaterialCard::builtin("copper-c1020").unwrap(),
        sediment: SedimentCard::builtin("silica").unwrap(),
        fidelity: Fidelity::Correlation,
    }
}

/// Responses of run `run` heard on `sub` within `wait`.
fn responses_of(sub: &mut dyn Subscriber, run: &str, wait: Duration) -> Vec<ClosureResponse> {
    let t0 = Instant::now();
    let mut got = Vec::new();
    while t0.elapsed() < wait {
        if let Some(rx) = sub.recv(Duration::from_millis(50)).unwrap()
            && let Ok((_, Message::ClosureResponse(r))) = envelope::decode(&rx.payload, 1 << 20)
            && r.run_id == run
        {
            got.push(r);
        }
    }
    got
}

fn deployment() {
    let dir = tempdir("acl");
    let port = free_port();
    let n = ns("acl");
    let topics = Topics::new(&n).unwrap();
    let _router = ZenohTransport::open(&ZenohOptions {
        config_file: Some(router_config(&dir, port)),
        ..Default::default()
    })
    .unwrap();
    let nodes: Vec<Proc> = ["m1", "m2"]
        .iter()
        .map(|id| {
            let mut a = vec!["serve".to_string()];
            a.extend(bus_args(&n, &role("micro"), port));
            a.extend(["--node-id".to_string(), id.to_string()]);
            Proc::start("micro-node", &a)
        })
        .collect();
    // Both serving (their heartbeats reach the recorder's role), then past a heartbeat.
    wait_until_serving(&client(&role("recorder"), port), &topics, 2, LIMIT);
    std::thread::sleep(Duration::from_millis(1300));

    // The macro role works end to end: a sweep through the router.
    let table = dir.join("table.json");
    let mut a = vec!["closure".to_string(), "sweep".to_string()];
    a.extend(bus_args(&n, &role("macro"), port));
    a.extend(
        [
            "--speeds",
            "10,40",
            "--angles",
            "30,90",
            "--diameters",
            "1e-4",
            "--fidelity",
            "correlation",
            "--no-spawn",
            "-o",
        ]
        .iter()
        .map(|s| s.to_string()),
    );
    a.push(table.display().to_string());
    let out = run("macro-node", &a, LIMIT);
    assert!(
        out.status.success(),
        "sweep through the router: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let t: serde_json::Value = serde_json::from_slice(&std::fs::read(&table).unwrap()).unwrap();
    assert_eq!(t["samples"].as_array().unwrap().len(), 4);
    // Discovery through the router: both nodes known before a periodic heartbeat, so
    // the four requests went to both.
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let line = served_line(&stdout);
    assert!(line.contains("m1 2") && line.contains("m2 2"), "{line}");
    for node in ["m1", "m2"] {
        let ms = known_after_ms(line, node);
        assert!(ms < 900.0, "{node} known after {ms} ms: {line}");
    }
    eprintln!("through the router: {line}");

    // Without credentials, or with a wrong password, the router refuses the session.
    for (who, f) in [
        ("no credentials", stranger_config(&dir)),
        ("a wrong password", wrong_password(&dir)),
    ] {
        match try_client(&f, port) {
            Ok(_) => panic!("a client with {who} joined the router"),
            Err(e) => assert!(e.to_string().contains("Unable to connect"), "{who}: {e}"),
        }
    }
    // The recorder's role hears the responses.
    let recorder = client(&role("recorder"), port);
    let mut heard = recorder.subscriber(&topics.response()).unwrap();
    let macro_role = client(&role("macro"), port);
    let micro_role = client(&role("micro"), port);
    std::thread::sleep(Duration::from_millis(500));

    // 1. A request from the macro role is answered (the control) ...
    let mut stamp = Stamper::new();
    let mut to_m1 = macro_role
        .publisher(&topics.request("m1").unwrap())
        .unwrap();
    to_m1
        .put(&stamp.encode(&Message::ClosureRequest(request("ok", 1, "m1")), 0.0))
        .unwrap();
    let ok = responses_of(heard.as_mut(), "ok", Duration::from_secs(3));
    assert_eq!(ok.len(), 1, "the macro role's request is answered");
    // ... the same from a micro-node's credentials is never delivered.
    let mut p = micro_role
        .publisher(&topics.request("m1").unwrap())
        .unwrap();
    p.put(&stamp.encode(&Message::ClosureRequest(request("forged", 2, "m1")), 0.0))
        .unwrap();
    let got = responses_of(heard.as_mut(), "forged", Duration::from_secs(2));
    assert!(
        got.is_empty(),
        "a request published as micro was served: {got:?}"
    );

    // 2. Responses: the micro role may publish them (the control); the macro role,
    //    whose credentials a dispatcher holds, may not forge one into another's table.
    let forged = |run: &str| {
        let mut r = ClosureResponse::failed(
            &request(run, 3, "m1"),
            "m1",
            protocol::ClosureFailure::Interrupted {
                node_id: "m1".into(),
            },
            0.0,
        );
        r.failure = None;
        r.erosion_rate = 1.0;
        Message::ClosureResponse(r)
    };
    for (who, t, delivered) in [("micro", &micro_role, 1), ("macro", &macro_role, 0)] {
        let run = format!("response-from-{who}");
        let mut p = t.publisher(&topics.response()).unwrap();
        p.put(&stamp.encode(&forged(&run), 0.0)).unwrap();
        assert_eq!(
            responses_of(heard.as_mut(), &run, Duration::from_secs(2)).len(),
            delivered,
            "a response published as {who}"
        );
    }
    drop(nodes);
}

#[test]
fn router_with_credentials_and_role_acl() {
    watchdog(
        LIMIT * 2,
        "router_with_credentials_and_role_acl",
        deployment,
    );
}
