//! `macro-node run SCENE -o DIR` killed with SIGKILL mid-transport, then
//! `macro-node run --resume DIR`: the CSVs and tracks equal an uninterrupted run's byte
//! for byte, and summary.json differs only in its timings. With independent tracks (the
//! finished-sediment log) and with collisions (the whole state's snapshots).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_macro-node");

fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("resume-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Starts a run, kills it once `ready` holds for its folder, and returns whether it was
/// killed before finishing.
fn kill_when(args: &[&str], out: &Path, ready: impl Fn(&Path) -> bool) -> bool {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success());
            return false;
        }
        if ready(out) {
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            return true;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "no checkpoint in 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn same_results(a: &Path, b: &Path) {
    for f in [
        "ledger.csv",
        "profile.csv",
        "wall.csv",
        "wall.vtk",
        "tracks.vtk",
    ] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let sa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    let sb: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    let timing = [
        "wall_time_s",
        "transport_wall_time_s",
        "sediment_steps_per_second",
    ];
    for (k, v) in sa.as_object().unwrap() {
        if !timing.contains(&k.as_str()) {
            assert_eq!(Some(v), sb.get(k), "summary.json {k}");
        }
    }
    // The checkpoints are spent once the run is complete.
    assert!(
        std::fs::read_dir(b).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("checkpoint")),
        "checkpoint files left in {}",
        b.display()
    );
}

fn scene(d: &Path, collisions: bool) -> PathBuf {
    let text = include_str!("../../scenes/jet_analytic.toml")
        .replace("collisions = true ", &format!("collisions = {collisions} "));
    let p = d.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_killed_run_of_independent_tracks_resumes_to_the_same_result() {
    let d = dir("independent");
    let s = scene(&d, false);
    let (whole, cut) = (d.join("whole"), d.join("cut"));
    let sv = s.to_str().unwrap();
    run(&[
        "run",
        sv,
        "-o",
        whole.to_str().unwrap(),
        "--sediments",
        "12000",
        "--threads",
        "2",
    ]);
    let killed = kill_when(
        &[
            "run",
            sv,
            "-o",
            cut.to_str().unwrap(),
            "--sediments",
            "12000",
            "--threads",
            "2",
        ],
        &cut,
        |o| std::fs::metadata(o.join("checkpoint-transport.log")).is_ok_and(|m| m.len() > 200_000),
    );
    assert!(killed, "the run finished before it could be killed");
    run(&["run", "--resume", cut.to_str().unwrap()]);
    same_results(&whole, &cut);
    // A complete run has nothing to resume.
    let out = Command::new(BIN)
        .args(["run", "--resume", cut.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("nothing to resume"));
}

#[test]
fn a_killed_colliding_run_resumes_from_its_snapshot_to_the_same_result() {
    // 15,000 sediments: 6.0 s on this machine idle, three snapshot periods (5,000 took
    // 1.8 s, under one, and finished before its first snapshot could be killed).
    let d = dir("together");
    let s = scene(&d, true);
    let (whole, cut) = (d.join("whole"), d.join("cut"));
    let sv = s.to_str().unwrap();
    run(&[
        "run",
        sv,
        "-o",
        whole.to_str().unwrap(),
        "--sediments",
        "15000",
    ]);
    let killed = kill_when(
        &[
            "run",
            sv,
            "-o",
            cut.to_str().unwrap(),
            "--sediments",
            "15000",
        ],
        &cut,
        |o| o.join("checkpoint-transport.bin").exists(),
    );
    assert!(killed, "the run finished before it could be killed");
    run(&["run", "--resume", cut.to_str().unwrap()]);
    same_results(&whole, &cut);
}

#[test]
fn resume_refuses_what_it_cannot_use() {
    let d = dir("refuse");
    // Not a run folder.
    let out = Command::new(BIN)
        .args(["run", "--resume", d.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no run record"));
    // A scene changed under a killed run.
    let s = scene(&d, false);
    let cut = d.join("cut");
    let killed = kill_when(
        &[
            "run",
            s.to_str().unwrap(),
            "-o",
            cut.to_str().unwrap(),
            "--sediments",
            "12000",
        ],
        &cut,
        |o| o.join("checkpoint-transport.log").exists(),
    );
    assert!(killed);
    let text = std::fs::read_to_string(&s)
        .unwrap()
        .replace("speed = 10.0", "speed = 11.0");
    std::fs::write(&s, text).unwrap();
    let out = Command::new(BIN)
        .args(["run", "--resume", cut.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("changed since the run began"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
