//! `micro-node run`: the printed JSON is the library's value; bad input is refused by name.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_micro-node"))
        .args(args)
        .output()
        .expect("micro-node runs")
}

#[test]
fn run_json_equals_the_correlation() {
    let out = run(&[
        "run",
        "--speed",
        "50",
        "--angle",
        "30",
        "--diameter",
        "1e-4",
        "--fidelity",
        "correlation",
        "--json",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let want = closure::correlation::evaluate(
        &protocol::ImpactCondition {
            speed: 50.0,
            angle: 30.0,
            diameter: 1e-4,
        },
        &protocol::MaterialCard::builtin("copper-c1020").unwrap(),
        &protocol::SedimentCard::builtin("silica").unwrap(),
    )
    .unwrap();
    assert_eq!(
        v["restitution_normal"].as_f64(),
        Some(want.restitution_normal)
    );
    assert_eq!(
        v["restitution_tangential"].as_f64(),
        Some(want.restitution_tangential)
    );
    assert_eq!(v["erosion_rate"].as_f64(), Some(want.erosion_rate));
    assert_eq!(v["erosion_rate_stderr"].as_f64(), Some(0.0));
}

#[test]
fn fvpm_is_a_typed_unsupported_failure_not_a_number() {
    let out = run(&[
        "run",
        "--speed",
        "50",
        "--angle",
        "30",
        "--diameter",
        "1e-4",
        "--fidelity",
        "fvpm",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        v["failure"]["unsupported"]["what"]
            .as_str()
            .unwrap()
            .contains("fvpm")
    );
    assert!(v["erosion_rate"].is_null());
}

#[test]
fn bad_input_is_named() {
    for (args, needle) in [
        (
            vec![
                "run",
                "--speed",
                "-5",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
            ],
            "speed",
        ),
        (
            vec!["run", "--speed", "5", "--angle", "95", "--diameter", "1e-4"],
            "angle",
        ),
        (
            vec!["run", "--speed", "5", "--angle", "30", "--diameter", "0"],
            "diameter",
        ),
        (
            vec![
                "run",
                "--speed",
                "5",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
                "--target",
                "brass",
            ],
            "brass",
        ),
        (
            vec![
                "run",
                "--speed",
                "5",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
                "--fidelity",
                "magic",
            ],
            "magic",
        ),
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
