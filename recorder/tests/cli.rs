//! `recorder` on bad files: a clear error naming the file, never a panic.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_recorder"))
        .args(args)
        .output()
        .expect("recorder runs")
}

#[test]
fn garbage_and_missing_files_are_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("rec-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all").unwrap();
    for args in [
        vec!["info", junk.to_str().unwrap()],
        vec!["info", "/nonexistent/x.mcap"],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(args[1]), "{err}");
    }
}

#[test]
fn truncated_file_is_readable_up_to_its_last_chunk_and_recoverable() {
    let dir = std::env::temp_dir().join(format!("rec-cli-trunc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("full.mcap");
    let mut r = recorder::writer::McapRecorder::create(&f, "cli", "memory").unwrap();
    let mut stamp = protocol::envelope::Stamper::new();
    for i in 0..10u64 {
        let m = protocol::Message::ImpactBatch(protocol::ImpactBatch {
            run_id: "r".into(),
            impacts: vec![],
        });
        r.record(
            "erosion/cli/macro/r/impacts",
            &stamp.encode(&m, i as f64),
            i,
        )
        .unwrap();
    }
    r.finish(0).unwrap();
    let bytes = std::fs::read(&f).unwrap();
    // Cut the file inside its summary: the data section is intact.
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() - 60]).unwrap();
    let out = run(&["info", cut.to_str().unwrap(), "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["messages"], 10);
    assert_eq!(v["finished"], false);
    let fixed = dir.join("fixed.mcap");
    assert!(
        run(&[
            "recover",
            cut.to_str().unwrap(),
            "-o",
            fixed.to_str().unwrap()
        ])
        .status
        .success()
    );
    let rec = recorder::reader::read(&fixed).unwrap();
    assert!(rec.finished);
    assert_eq!(rec.messages.len(), 10);
}

#[test]
fn an_output_that_is_the_input_or_an_earlier_recording_is_refused_and_kept() {
    let dir = std::env::temp_dir().join(format!("rec-cli-same-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("A.mcap");
    let mut r = recorder::writer::McapRecorder::create(&f, "cli", "memory").unwrap();
    let mut stamp = protocol::envelope::Stamper::new();
    let m = protocol::Message::ImpactBatch(protocol::ImpactBatch {
        run_id: "r".into(),
        impacts: vec![],
    });
    r.record("erosion/cli/macro/r/impacts", &stamp.encode(&m, 0.0), 0)
        .unwrap();
    r.finish(0).unwrap();
    let before = std::fs::read(&f).unwrap();
    std::os::unix::fs::symlink(&f, dir.join("link.mcap")).unwrap();
    let fs = f.to_str().unwrap();
    let dotted = format!("{}/./A.mcap", dir.display());
    let link = dir.join("link.mcap").display().to_string();
    for args in [
        vec!["export", fs, "-o", fs, "--format", "json"],
        vec!["export", fs, "-o", &dotted, "--format", "json"],
        vec!["export", fs, "-o", &link, "--format", "json"],
        vec!["recover", fs, "-o", &dotted],
        vec!["recover", &link, "-o", fs],
    ] {
        let out = run(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("the same file as FILE"), "{args:?}: {err}");
        assert_eq!(std::fs::read(&f).unwrap(), before, "{args:?}");
    }
    // `record` onto an existing file: refused unless --force.
    let out = run(&["record", "--transport", "zenoh", "-o", fs]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("already exists") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(&f).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}
