//! The fuzzer (`src/bin/fuzz.rs`) over every decoder, briefly: no panic, no hang (the
//! README gives the long run's count).
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

#[test]
fn a_short_fuzz_of_every_decoder_finds_no_panic_or_hang() {
    let dir = std::env::temp_dir().join(format!("fuzz-smoke-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = std::process::Command::new(erosion_tests::bin("fuzz"))
        .args(["--per-target", "20000", "--seed", "7"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for t in [
        "envelope",
        "scene",
        "closure-table",
        "mcap",
        "campaign-checkpoint",
        "run-checkpoint",
        "vtk-xml",
        "vtk-legacy",
    ] {
        assert!(
            text.lines().any(|l| l.starts_with(t)),
            "{t} did not run:\n{text}"
        );
    }
}
