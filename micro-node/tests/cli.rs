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

fn json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{e}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn fvpm(speed: &str, extra: &[&str]) -> std::process::Output {
    let mut a = vec![
        "run",
        "--speed",
        speed,
        "--angle",
        "90",
        "--diameter",
        "1e-4",
        "--fidelity",
        "fvpm",
        "--json",
    ];
    a.extend(extra);
    run(&a)
}

#[test]
fn an_elastic_fvpm_campaign_gives_the_fields_the_checks_read() {
    // 150 m/s, 100 µm quartz on copper at 6 particles per diameter: the first impact
    // against Hertz (rigid sphere t_c = 76.0 ns, F = 10.08 N) within the accuracy of
    // this coarse resolution (README: 2 % at 8 per diameter), no erosion, a rebound.
    let out = fvpm("150", &["--resolution", "6", "--impacts", "2", "--elastic"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    let f = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    assert!((f("contact_time") / 7.60e-8 - 1.0).abs() < 0.15, "{v}");
    assert!((f("peak_force") / 10.08 - 1.0).abs() < 0.25, "{v}");
    assert!((f("hertz_contact_time") / 7.60e-8 - 1.0).abs() < 0.01);
    assert!(f("restitution_normal") > 0.4 && f("restitution_normal") < 1.0);
    assert_eq!(f("restitution_tangential"), 0.0);
    assert_eq!((f("erosion_rate"), f("erosion_rate_stderr")), (0.0, 0.0));
    assert_eq!(f("incubation_mass"), 0.0);
    assert!(f("crater_depth") >= 0.0 && f("crater_depth") < 1e-6);
    assert_eq!(v["impacts"].as_u64(), Some(2));
    assert_eq!(v["records"].as_array().unwrap().len(), 2);
}

#[test]
fn a_campaign_still_incubating_says_so_and_resumes_from_its_checkpoint() {
    let dir = std::env::temp_dir().join(format!("micro-cli-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ck = dir.join("c.ckpt");
    let ck_s = ck.to_str().unwrap();
    let base = ["--resolution", "4", "--checkpoint", ck_s];
    let first = fvpm("100", &[&base[..], &["--impacts", "2"]].concat());
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let a = json(&first);
    // Nothing failed yet: a detection limit (one particle's mass over the erodent mass),
    // an upper bound (three particles: never a 0 that passes for a rate) and the erodent
    // mass so far as the incubation, flagged.
    assert_eq!(a["steady_state"].as_bool(), Some(false));
    assert_eq!(a["erosion_begun"].as_bool(), Some(false));
    let bound = a["erosion_rate_upper_bound"].as_f64().unwrap();
    assert_eq!(a["erosion_rate"].as_f64(), Some(bound));
    assert!(
        (bound / a["erosion_rate_stderr"].as_f64().unwrap() - 3.0).abs() < 1e-9,
        "{bound}"
    );
    assert!(
        a["solver"]
            .as_str()
            .unwrap()
            .starts_with("fvpm gradient=plain")
    );
    let sphere = 2650.0 * std::f64::consts::FRAC_PI_6 * 1e-12;
    let inc = a["incubation_mass"].as_f64().unwrap();
    assert!((inc / (2.0 * sphere) - 1.0).abs() < 1e-9, "{inc}");
    let limit = a["erosion_rate_stderr"].as_f64().unwrap();
    // A 25 µm copper particle (surface particles a little more) over two spheres.
    let particle = 8960.0 * 25e-6f64.powi(3);
    assert!(limit > particle / (2.0 * sphere) && limit < 3.0 * particle / (2.0 * sphere));
    assert!(
        a["warning"]
            .as_str()
            .unwrap()
            .contains("incubation not over")
    );
    assert!(String::from_utf8_lossy(&first.stderr).contains("impact 2/2"));
    // Extending the campaign resumes it: the first two impacts are the same.
    let more = fvpm("100", &[&base[..], &["--impacts", "3"]].concat());
    assert!(more.status.success());
    let b = json(&more);
    assert_eq!(b["resumed_impacts"].as_u64(), Some(2));
    assert_eq!(b["impacts"].as_u64(), Some(3));
    for i in 0..2 {
        for k in ["restitution_normal", "eroded_mass", "crater_depth", "point"] {
            assert_eq!(a["records"][i][k], b["records"][i][k], "{k}");
        }
    }
    // Another condition's campaign refuses the file, naming it.
    let other = fvpm("50", &[&base[..], &["--impacts", "3"]].concat());
    assert_eq!(other.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&other.stderr).contains("c.ckpt"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_fvpm_knobs_are_named_failures() {
    for (extra, needle) in [
        (vec!["--resolution", "0"], "resolution"),
        (vec!["--resolution", "100"], "resolution"),
        (vec!["--impacts", "0"], "impacts"),
        (vec!["--tolerance", "0"], "tolerance"),
        (vec!["--zone-radius", "9"], "zone radius"),
    ] {
        let out = fvpm("100", &extra);
        assert_eq!(out.status.code(), Some(3), "{extra:?}");
        let v = json(&out);
        assert!(
            v["failure"]["invalid_request"]["reason"]
                .as_str()
                .unwrap()
                .contains(needle),
            "{extra:?}: {v}"
        );
        assert!(v["erosion_rate"].is_null());
    }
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
