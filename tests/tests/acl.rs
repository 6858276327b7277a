//! The deployment of `deploy/`: a zenoh router with TLS (the test-only certificate of
//! tests/fixtures/tls), user/password authentication and the role ACL of
//! `deploy/router.json5`, run by the test (in-process, the same zenoh as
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

fn fixture(name: &str) -> String {
    let f = repo().join("tests/fixtures/tls").join(name);
    format!("{:?}", f.canonicalize().unwrap().display().to_string())
}

/// deploy/router.json5 on a loopback port, its dictionary and the test-only certificate
/// (tests/fixtures/tls) found from anywhere.
fn router_config(dir: &Path, port: u16) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("deploy/router.json5")).unwrap();
    for key in [
        "tls/0.0.0.0:7447",
        "\"deploy/users.txt\"",
        "\"deploy/certs/router.pem\"",
        "\"deploy/certs/router-key.pem\"",
    ] {
        assert!(text.contains(key), "deploy/router.json5 has no {key}");
    }
    let users = repo().join("deploy/users.txt").canonicalize().unwrap();
    let text = text
        .replace("tls/0.0.0.0:7447", &format!("tls/127.0.0.1:{port}"))
        .replace(
            "\"deploy/users.txt\"",
            &format!("{:?}", users.display().to_string()),
        )
        .replace("\"deploy/certs/router.pem\"", &fixture("router.pem"))
        .replace(
            "\"deploy/certs/router-key.pem\"",
            &fixture("router-key.pem"),
        );
    let f = dir.join("router.json5");
    std::fs::write(&f, text).unwrap();
    f
}

/// A TLS client trusting the test CA, with no credentials at all.
fn stranger_config(dir: &Path) -> PathBuf {
    let f = dir.join("stranger.json5");
    std::fs::write(
        &f,
        format!(
            r#"{{ mode: "client", scouting: {{ multicast: {{ enabled: false }} }},
                 transport: {{ link: {{ tls: {{ root_ca_certificate: {} }} }} }} }}"#,
            fixture("ca.pem")
        ),
    )
    .unwrap();
    f
}

/// deploy/NAME.json5, trusting the test CA instead of deploy/certs/ca.pem.
fn role(name: &str) -> PathBuf {
    let text = std::fs::read_to_string(repo().join(format!("deploy/{name}.json5"))).unwrap();
    assert!(
        text.contains("\"deploy/certs/ca.pem\""),
        "deploy/{name}.json5"
    );
    // A folder of this process's own (a pid may be reused: the first use clears it).
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let dir = DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("erosion-acl-roles-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    });
    let f = dir.join(format!("{name}.json5"));
    // Written once per role and process, before any child reads it.
    if !f.exists() {
        let tmp = dir.join(format!("{name}.json5.tmp"));
        std::fs::write(
            &tmp,
            text.replace("\"deploy/certs/ca.pem\"", &fixture("ca.pem")),
        )
        .unwrap();
        std::fs::rename(&tmp, &f).unwrap();
    }
    f
}

fn endpoint(port: u16) -> String {
    format!("tls/127.0.0.1:{port}")
}

fn try_client_at(
    config: &Path,
    at: String,
) -> Result<ZenohTransport, protocol::transport::TransportError> {
    ZenohTransport::open(&ZenohOptions {
        config_file: Some(config.to_path_buf()),
        connect: vec![at],
        // A one-shot client: it fails at once instead of waiting for the router.
        hosts_rendezvous: false,
        ..Default::default()
    })
}

fn try_client(
    config: &Path,
    port: u16,
) -> Result<ZenohTransport, protocol::transport::TransportError> {
    try_client_at(config, endpoint(port))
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

/// The micro role's config trusting another CA than the one that signed the router.
fn other_ca(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(role("micro")).unwrap();
    let f = dir.join("other-ca.json5");
    std::fs::write(
        &f,
        text.replace(&fixture("ca.pem"), &fixture("other-ca.pem")),
    )
    .unwrap();
    f
}

/// A TCP relay on a port of its own to `port`, keeping every byte both ways: what a
/// listener on the network between client and router would see.
fn wiretap(port: u16) -> (u16, std::sync::Arc<std::sync::Mutex<Vec<u8>>>) {
    use std::io::{Read, Write};
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let tap_port = l.local_addr().unwrap().port();
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let s2 = seen.clone();
    std::thread::spawn(move || {
        for c in l.incoming() {
            let Ok(a) = c else { return };
            let Ok(b) = std::net::TcpStream::connect(("127.0.0.1", port)) else {
                return;
            };
            for (mut from, mut to) in [(a.try_clone().unwrap(), b.try_clone().unwrap()), (b, a)] {
                let seen = s2.clone();
                std::thread::spawn(move || {
                    let mut buf = [0u8; 16 * 1024];
                    while let Ok(n) = from.read(&mut buf) {
                        if n == 0 || to.write_all(&buf[..n]).is_err() {
                            break;
                        }
                        seen.lock().unwrap().extend_from_slice(&buf[..n]);
                    }
                    let _ = to.shutdown(std::net::Shutdown::Both);
                });
            }
        }
    });
    (tap_port, seen)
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
        &endpoint(port),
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

    // Without credentials, or with a wrong password, the router refuses the session; a
    // client that does not trust the router's CA refuses the router; plain TCP to the
    // TLS port gets nowhere.
    for (who, f, at) in [
        ("no credentials", stranger_config(&dir), endpoint(port)),
        ("a wrong password", wrong_password(&dir), endpoint(port)),
        ("another CA", other_ca(&dir), endpoint(port)),
        ("plain TCP", role("micro"), format!("tcp/127.0.0.1:{port}")),
    ] {
        match try_client_at(&f, at) {
            Ok(_) => panic!("a client with {who} joined the router"),
            Err(e) => assert!(e.to_string().contains("Unable to connect"), "{who}: {e}"),
        }
    }
    // On the wire: a session through a relay that keeps every byte carries neither the
    // password nor a key expression in the clear.
    let (tap, seen) = wiretap(port);
    {
        let c = client(&role("micro"), tap);
        let mut p = c.publisher(&topics.status("m9").unwrap()).unwrap();
        p.put(b"on the wire").unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    let bytes = seen.lock().unwrap().clone();
    assert!(bytes.len() > 1000, "the relay saw {} bytes", bytes.len());
    let has = |needle: &[u8]| bytes.windows(needle.len()).any(|w| w == needle);
    for secret in [
        &b"change-me-micro"[..],
        b"micro",
        b"erosion/",
        b"on the wire",
    ] {
        assert!(
            !has(secret),
            "{:?} crossed the wire in the clear",
            String::from_utf8_lossy(secret)
        );
    }
    eprintln!(
        "{} bytes on the wire, none of them in the clear",
        bytes.len()
    );
    // The control: the same traffic over plain TCP to a router without TLS (nor
    // authentication) is seen.
    let plain_port = free_port();
    let plain = dir.join("plain-router.json5");
    std::fs::write(
        &plain,
        format!(
            r#"{{ mode: "router", listen: {{ endpoints: ["tcp/127.0.0.1:{plain_port}"] }},
                 scouting: {{ multicast: {{ enabled: false }} }} }}"#
        ),
    )
    .unwrap();
    let _plain_router = ZenohTransport::open(&ZenohOptions {
        config_file: Some(plain),
        ..Default::default()
    })
    .unwrap();
    let (tap, seen) = wiretap(plain_port);
    {
        let c = try_client_at(&stranger_config(&dir), format!("tcp/127.0.0.1:{tap}")).unwrap();
        let mut p = c.publisher(&topics.status("m9").unwrap()).unwrap();
        p.put(b"on the wire").unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    let clear = seen.lock().unwrap().clone();
    let has = |needle: &[u8]| clear.windows(needle.len()).any(|w| w == needle);
    assert!(
        has(b"on the wire") && has(b"erosion/"),
        "the relay cannot see plain traffic ({} bytes)",
        clear.len()
    );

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
