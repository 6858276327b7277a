//! `macro-node closure`: bad input is refused by name before any work starts.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_macro-node"))
        .args(args)
        .output()
        .expect("macro-node runs")
}

fn sweep<'a>(
    speeds: &'a str,
    angles: &'a str,
    diameters: &'a str,
    extra: &[&'a str],
    out: &'a str,
) -> Vec<&'a str> {
    let mut a = vec![
        "closure",
        "sweep",
        "--speeds",
        speeds,
        "--angles",
        angles,
        "--diameters",
        diameters,
    ];
    a.extend_from_slice(extra);
    a.extend(["-o", out]);
    a
}

#[test]
fn bad_sweep_input_is_named() {
    let out_path = std::env::temp_dir().join(format!("never-{}.json", std::process::id()));
    let o = out_path.to_str().unwrap();
    for (args, needle) in [
        (sweep("10,x", "30", "1e-4", &[], o), "--speeds"),
        (sweep("10", "120", "1e-4", &[], o), "angle"),
        (sweep("10", "30", "-1e-4", &[], o), "diameter"),
        (sweep("10", "30", "1e-4", &["--sediment", "mud"], o), "mud"),
        (sweep("10", "30", "1e-4", &["--ns", "a/b"], o), "namespace"),
        (
            sweep("10", "30", "1e-4", &["--transport", "mqtt"], o),
            "mqtt",
        ),
    ] {
        let out = run(&args);
        assert_ne!(out.status.code(), Some(0), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert!(!out_path.exists(), "nothing written on bad input");
}

#[test]
fn sweep_with_no_nodes_times_out_and_keeps_an_empty_table() {
    let dir = std::env::temp_dir().join(format!("macro-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let t = dir.join("t.json");
    let ns = format!("cli-{}", std::process::id());
    let out = run(&[
        "closure",
        "sweep",
        "--no-spawn",
        "--ns",
        &ns,
        "--speeds",
        "10",
        "--angles",
        "30",
        "--diameters",
        "1e-4",
        "--timeout",
        "1",
        "-o",
        t.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 unanswered"));
    let table = closure::table::ClosureTable::load(&t).unwrap();
    assert!(table.samples.is_empty());
}
