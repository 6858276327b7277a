//! `macro-node closure`: bad input is refused by name before any work starts; `lookup`,
//! `show`, `study` and `import` print the fields the checks use, plot, and refuse bad
//! tables, queries and ledgers with a typed, named error.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::Command;

use closure::table::{ClosureTable, Provenance, Sample};
use protocol::{Fidelity, ImpactCondition, MaterialCard, SedimentCard};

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
fn a_sweep_no_node_answers_writes_nothing_and_keeps_what_was_there() {
    let d = dir("unanswered");
    let ns = format!("cli-{}", std::process::id());
    let no_node = |t: &Path| {
        run(&[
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
        ])
    };
    // No table before: none after.
    let t = d.join("t.json");
    let out = no_node(&t);
    assert_eq!(out.status.code(), Some(1));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("1 unanswered") && text.contains("nothing written"),
        "{text}"
    );
    assert!(!t.exists());
    // A 72-sample table: byte for byte as it was.
    let full = d.join("full.json");
    write_table(&full);
    let before = std::fs::read(&full).unwrap();
    let out = no_node(&full);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("left as it was (72 sample(s)"));
    assert_eq!(std::fs::read(&full).unwrap(), before);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_without_nodes_says_where_it_waits() {
    // --no-spawn on a namespace nobody serves: after 5 s the waiting is said, with the
    // key expression the nodes must use; within the first second it is not.
    let d = dir("alone");
    let ns = format!("alone-{}", std::process::id());
    let t = d.join("t.json");
    let sweep_for = |secs: &str| {
        run(&sweep(
            "10,20",
            "30",
            "1e-4",
            &["--no-spawn", "--ns", &ns, "--timeout", secs],
            t.to_str().unwrap(),
        ))
    };
    let said = |o: &std::process::Output| {
        String::from_utf8_lossy(&o.stderr).contains(&format!(
            "2 request(s) have waited 5 s with no micro-node known on erosion/{ns}/micro/*/status (none has announced itself)"
        ))
    };
    let long = sweep_for("6");
    assert_eq!(long.status.code(), Some(1));
    assert!(said(&long), "{}", String::from_utf8_lossy(&long.stderr));
    let short = sweep_for("1");
    assert!(!said(&short), "{}", String::from_utf8_lossy(&short.stderr));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_sweep_refuses_an_output_it_would_destroy() {
    let d = dir("refuse");
    let sweep_to = |out: &Path, extra: &[&str]| {
        let mut a = sweep("10", "30", "1e-4", extra, out.to_str().unwrap());
        a.extend(["--no-spawn", "--timeout", "1"]);
        run(&a)
    };
    // Another file (not a table), a table of another pair, the recording as the table.
    let notes = d.join("notes.json");
    std::fs::write(&notes, br#"{"mine": true}"#).unwrap();
    let other = d.join("other.json");
    write_table(&other);
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&other).unwrap()).unwrap();
    v["target"] = "steel-316".into();
    closure::table::stamp(&mut v);
    std::fs::write(&other, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    let rec = d.join("r.mcap");
    std::fs::write(&rec, b"an earlier recording").unwrap();
    let fresh = d.join("fresh.json");
    let fresh_s = fresh.to_str().unwrap().to_string();
    let rec_s = rec.to_str().unwrap().to_string();
    for (out, extra, needle) in [
        (&notes, vec![], "not a closure table"),
        (&other, vec![], "merging would mix material pairs"),
        (
            &fresh,
            vec!["--record", fresh_s.as_str()],
            "the same file as -o",
        ),
        (&fresh, vec!["--record", rec_s.as_str()], "already exists"),
    ] {
        let before = std::fs::read(out).ok();
        let o = sweep_to(out, &extra);
        assert_eq!(o.status.code(), Some(2), "{out:?} {extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{out:?} {extra:?}: {err}");
        assert_eq!(std::fs::read(out).ok(), before, "{out:?} unchanged");
    }
    assert_eq!(std::fs::read(&rec).unwrap(), b"an earlier recording");
    let _ = std::fs::remove_dir_all(&d);
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("table-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A correlation table over a full grid, written to `p`.
fn write_table(p: &Path) -> ClosureTable {
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    let sand = SedimentCard::builtin("silica").unwrap();
    let mut t = ClosureTable::new(&cu.name, &sand.name);
    let mut id = 0;
    for speed in [2.0, 4.0, 8.0, 16.0] {
        for angle in [10.0, 20.0, 30.0, 45.0, 60.0, 90.0] {
            for diameter in [5e-5, 1e-4, 2e-4] {
                let c = ImpactCondition {
                    speed,
                    angle,
                    diameter,
                };
                id += 1;
                t.insert(Sample {
                    condition: c,
                    values: closure::correlation::evaluate(&c, &cu, &sand).unwrap(),
                    provenance: Provenance {
                        fidelity: Fidelity::Correlation,
                        node_id: "test".into(),
                        request_id: id,
                        wall_time: 0.0,
                        protocol_version: protocol::PROTOCOL_VERSION,
                        solver: String::new(),
                    },
                })
                .unwrap();
            }
        }
    }
    t.save(p).unwrap();
    t
}

fn lookup_json(
    table: &str,
    speed: &str,
    angle: &str,
    diameter: &str,
    extra: &[&str],
) -> serde_json::Value {
    let mut a = vec![
        "closure",
        "lookup",
        table,
        "--speed",
        speed,
        "--angle",
        angle,
        "--diameter",
        diameter,
        "--json",
    ];
    a.extend_from_slice(extra);
    let o = run(&a);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn lookup_prints_the_fields_the_checks_use() {
    let d = dir("lookup");
    let p = d.join("t.json");
    write_table(&p);
    let ps = p.to_str().unwrap();
    let cu = MaterialCard::builtin("copper-c1020").unwrap();
    // At a sample: the correlation itself.
    let v = lookup_json(ps, "8", "30", "1e-4", &[]);
    for k in [
        "erosion_rate",
        "restitution_normal",
        "restitution_tangential",
        "erosion_rate_stderr",
        "covered",
        "extrapolated",
    ] {
        assert!(v.get(k).is_some(), "{k} missing: {v}");
    }
    let e = closure::oka::erosion_rate(&cu, 8.0, 30.0, 1e-4);
    assert!(
        (v["erosion_rate"].as_f64().unwrap() / e - 1.0).abs() < 1e-5,
        "{v}"
    );
    assert_eq!(v["extrapolated"], false);
    // Below the sampled speeds: the power law, flagged, not covered.
    let v = lookup_json(ps, "1", "30", "1e-4", &[]);
    let e = closure::oka::erosion_rate(&cu, 1.0, 30.0, 1e-4);
    assert!(
        (v["erosion_rate"].as_f64().unwrap() / e - 1.0).abs() < 1e-4,
        "{v}"
    );
    assert_eq!(v["extrapolated"], true);
    assert_eq!(v["covered"], false);
    assert!(v["erosion_rate_stderr"].as_f64().unwrap() >= 0.0);
    let k2 = closure::oka::speed_exponent(cu.vickers_hardness / 1e9);
    assert!(
        (v["speed_exponent"].as_f64().unwrap() - k2).abs() < 1e-4,
        "{v}"
    );
    // Clamp: the value at 2 m/s.
    let v = lookup_json(ps, "1", "30", "1e-4", &["--extrapolation", "clamp"]);
    let e = closure::oka::erosion_rate(&cu, 2.0, 30.0, 1e-4);
    assert!(
        (v["erosion_rate"].as_f64().unwrap() / e - 1.0).abs() < 1e-5,
        "{v}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_queries_and_bad_tables_are_named() {
    let d = dir("bad");
    let p = d.join("t.json");
    write_table(&p);
    let ps = p.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--speed", "-3", "--angle", "30", "--diameter", "1e-4"],
            "speed",
        ),
        (
            vec!["--speed", "3", "--angle", "95", "--diameter", "1e-4"],
            "angle",
        ),
        (
            vec!["--speed", "3", "--angle", "-1", "--diameter", "1e-4"],
            "angle",
        ),
        (
            vec!["--speed", "3", "--angle", "30", "--diameter", "0"],
            "diameter",
        ),
        (
            vec![
                "--speed",
                "1",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
                "--extrapolation",
                "refuse",
            ],
            "outside the sampled range",
        ),
        (
            vec![
                "--speed",
                "3",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
                "--extrapolation",
                "spline",
            ],
            "spline",
        ),
    ] {
        let mut a = vec!["closure", "lookup", ps];
        a.extend(args.iter().copied());
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{a:?}: {err}");
    }
    // Tables: another format version, another protocol version, corrupted, a NaN or a
    // negative value in a sample.
    let good: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let bad = d.join("bad.json");
    let bs = bad.to_str().unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|v| v["format_version"] = 9.into()), "version 9"),
        (
            Box::new(|v| v["protocol_version"] = 7.into()),
            "protocol version 7",
        ),
        (
            Box::new(|v| v["samples"][3]["values"]["erosion_rate"] = (-1.0).into()),
            "erosion_rate",
        ),
        (
            Box::new(|v| v["samples"][3]["values"]["restitution_normal"] = "NaN".into()),
            "not a closure table",
        ),
        (
            Box::new(|v| v["samples"][3]["condition"]["speed"] = (-2.0).into()),
            "speed",
        ),
    ];
    for (edit, needle) in cases {
        let mut v = good.clone();
        edit(&mut v);
        // A deliberate edit, stamped (unstamped it is refused as damage: below).
        closure::table::stamp(&mut v);
        std::fs::write(&bad, v.to_string()).unwrap();
        let o = run(&[
            "closure",
            "lookup",
            bs,
            "--speed",
            "3",
            "--angle",
            "30",
            "--diameter",
            "1e-4",
        ]);
        assert_eq!(o.status.code(), Some(2));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(needle) && err.contains("bad.json"),
            "{needle}: {err}"
        );
    }
    std::fs::write(&bad, &std::fs::read(&p).unwrap()[..500]).unwrap();
    let o = run(&["closure", "show", bs]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a closure table"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn show_summarises_and_plots_beside_the_table() {
    let d = dir("show");
    let p = d.join("sweep.json");
    write_table(&p);
    let o = run(&["closure", "show", p.to_str().unwrap(), "--json"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["samples"], 72);
    assert_eq!(v["speeds"].as_array().unwrap().len(), 4);
    assert_eq!(v["angles"].as_array().unwrap().len(), 6);
    let cf = v["covered_fraction"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&cf));
    // The correlation is an exact power law: every fitted exponent is Oka's k2.
    let k2 = closure::oka::speed_exponent(0.5);
    for f in v["power_laws"].as_array().unwrap() {
        assert!((f["exponent"].as_f64().unwrap() - k2).abs() < 1e-4, "{f}");
    }
    let svg = std::fs::read_to_string(d.join("sweep.erosion-angle.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert_eq!(
        svg.matches("<polyline").count(),
        12,
        "one curve per speed and diameter"
    );
    assert_eq!(svg.matches("<circle").count(), 72, "one dot per sample");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn study_json_has_the_fields_the_checks_use() {
    let o = run(&[
        "closure",
        "study",
        "--truth",
        "correlation",
        "--tolerance",
        "0.05",
        "--json",
        "--impacts",
        "3000",
        "--trials",
        "3",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "adaptive_runs",
        "uniform_runs",
        "adaptive_error",
        "uniform_error",
        "adaptive_estimated_error",
        "bound_rate",
    ] {
        assert!(v[k].is_number(), "{k}: {v}");
    }
    assert!(
        v["adaptive_error"].as_f64().unwrap() <= v["adaptive_estimated_error"].as_f64().unwrap()
    );
    assert!(v["adaptive_estimated_error"].as_f64().unwrap() <= 0.05);
    let o = run(&["closure", "study", "--truth", "exact", "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("exact"));
    let o = run(&[
        "closure",
        "study",
        "--truth",
        "correlation",
        "--tolerance",
        "-1",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--tolerance"));
}

#[test]
fn import_refuses_what_is_not_a_recording() {
    let d = dir("import");
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"this is not an MCAP file").unwrap();
    let out = d.join("t.json");
    let o = run(&[
        "closure",
        "import",
        junk.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("junk.mcap"), "{err}");
    assert!(!out.exists(), "nothing written");
    // An existing table is never damaged by a failed import.
    let p = d.join("keep.json");
    let t = write_table(&p);
    let o = run(&[
        "closure",
        "import",
        junk.to_str().unwrap(),
        "-o",
        p.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(ClosureTable::load(&p).unwrap(), t);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_ledgers_are_named_by_line() {
    let d = dir("ledger");
    let table = d.join("t.json");
    let ledger = d.join("ledger.csv");
    for (text, needle) in [
        ("", "empty ledger"),
        ("speed,angle,mass\n1,2,3\n", "no column \"diameter\""),
        ("speed,angle,diameter,mass\n", "no impacts"),
        (
            "speed,angle,diameter,mass\n5,30,1e-4,1e-9\n5,x,1e-4,1e-9\n",
            "ledger.csv:3: angle \"x\"",
        ),
        (
            "speed,angle,diameter,mass\n-5,30,1e-4,1e-9\n",
            "ledger.csv:2",
        ),
        ("speed,angle,diameter,mass\n5,30,1e-4,0\n", "mass 0"),
        // A run's own ledger.csv is read by its unit-suffixed columns (here up to the
        // zero mass of its one row).
        (
            "sediment,impact,time_s,wall,x_m,y_m,speed_m_per_s,angle_deg,diameter_m,mass_kg,erosion_rate_kg_per_kg\n1,1,0,0,0,0,5,30,1e-4,0,0\n",
            "mass 0",
        ),
    ] {
        std::fs::write(&ledger, text).unwrap();
        let o = run(&[
            "closure",
            "refine",
            "--ledger",
            ledger.to_str().unwrap(),
            "-o",
            table.to_str().unwrap(),
            "--no-spawn",
        ]);
        assert_eq!(o.status.code(), Some(2), "{text:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{text:?}: {err}");
        assert!(!table.exists());
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn probe_settling_prints_the_terminal_velocity() {
    let o = run(&[
        "probe",
        "settling",
        "--diameter",
        "1e-4",
        "--sphericity",
        "1",
        "--json",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = v["terminal_velocity"].as_f64().unwrap();
    // 100 µm quartz in water: 7.78 mm/s from the Haider–Levenspiel balance.
    assert!(
        (w / v["terminal_velocity_balance"].as_f64().unwrap() - 1.0).abs() < 1e-6,
        "{v}"
    );
    assert!((w - 7.784e-3).abs() < 1e-5, "{v}");
    for (args, needle) in [
        (vec!["--diameter", "0"], "diameter"),
        (
            vec!["--diameter", "1e-4", "--sphericity", "1.2"],
            "sphericity",
        ),
        (vec!["--diameter", "1e-4", "--sediment", "mud"], "mud"),
        (vec!["--diameter", "1e-4", "--fluid", "oil"], "oil"),
    ] {
        let mut a = vec!["probe", "settling"];
        a.extend(args.iter().copied());
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(needle), "{a:?}");
    }
}

#[test]
fn run_writes_the_outputs_and_refuses_bad_scenes() {
    let d = dir("run");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/jet_analytic.toml");
    let out = d.join("out");
    let o = run(&[
        "run",
        scene,
        "-o",
        out.to_str().unwrap(),
        "--sediments",
        "200",
        "--threads",
        "2",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    for k in [
        "global_erosion_rate_mg_per_kg",
        "sediments_injected",
        "impacts",
        "closure_samples_requested",
        "extrapolated_impacts",
        "wall_time_s",
    ] {
        assert!(v[k].is_number(), "{k}: {v}");
    }
    assert_eq!(v["sediments_injected"], 200);
    let g = v["global_erosion_rate_mg_per_kg"].as_f64().unwrap();
    assert!(g > 0.1 && g < 30.0, "{g} mg/kg");
    for f in [
        "scene.toml",
        "ledger.csv",
        "profile.csv",
        "profile.svg",
        "fig3.png",
        "fig3.svg",
        "fig3.csv",
        "fig4.png",
        "fig4.svg",
        "fig4.csv",
        "wall.csv",
        "wall.vtk",
        "tracks.vtk",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The scene as run parses back.
    macro_node::scene::Scene::load(&out.join("scene.toml")).unwrap();
    let bad = d.join("bad.toml");
    let text = std::fs::read_to_string(scene).unwrap();
    std::fs::write(
        &bad,
        text.replacen("plate = 10e-3", "plate = 10e-3\nthickness = 1", 1),
    )
    .unwrap();
    let o = run(&[
        "run",
        bad.to_str().unwrap(),
        "-o",
        d.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("thickness") && err.contains("bad.toml"),
        "{err}"
    );
    assert!(!d.join("x").exists(), "nothing written for a bad scene");
    let o = run(&[
        "run",
        scene,
        "-o",
        d.join("y").to_str().unwrap(),
        "--closure",
        "mcap:no-such-recording.mcap",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such recording"));
    for (flag, value, needle) in [
        ("--closure", "oracle", "oracle"),
        ("--passes", "3", "--passes 3"),
        ("--threads", "0", "--threads 0"),
    ] {
        let o = run(&[
            "run",
            scene,
            "-o",
            d.join("z").to_str().unwrap(),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{flag} {value}: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn figures_overlay_finished_runs_and_name_what_is_missing() {
    let d = dir("figures");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/jet_analytic.toml");
    for seed in ["1", "2"] {
        let out = d.join(format!("seed{seed}"));
        let o = run(&[
            "run",
            scene,
            "-o",
            out.to_str().unwrap(),
            "--sediments",
            "200",
            "--seed",
            seed,
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let (a, b, fig) = (d.join("seed1"), d.join("seed2"), d.join("fig"));
    let figures = |labels: &[&str]| {
        let mut args = vec![
            "figures",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "-o",
            fig.to_str().unwrap(),
        ];
        for l in labels {
            args.extend(["--label", l]);
        }
        run(&args)
    };
    let o = figures(&["seed 1", "seed 2"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["fig3.png", "fig3.svg", "fig4.png", "fig4.svg"] {
        assert!(std::fs::metadata(fig.join(f)).unwrap().len() > 1000, "{f}");
    }
    // The scene's 10 mm plate: rings of 0.25 r0 (1.5 mm) out to 5 mm, 13 per run.
    let csv = std::fs::read_to_string(fig.join("fig3.csv")).unwrap();
    assert_eq!(csv.lines().filter(|l| l.starts_with("seed 1,")).count(), 13);
    assert_eq!(csv.lines().filter(|l| l.starts_with("seed 2,")).count(), 13);
    // The flux against the plate holds the impacts' mass on the rings.
    let ledger = std::fs::read_to_string(a.join("ledger.csv")).unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
    let span = summary["simulated_time_s"].as_f64().unwrap();
    let r0 = 1.5e-3;
    let header: Vec<&str> = ledger.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (cx, cy, cm) = (col("x_m"), col("y_m"), col("mass_kg"));
    let on_rings: f64 = ledger
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| {
            let (x, y): (f64, f64) = (c[cx].parse().unwrap(), c[cy].parse().unwrap());
            x.hypot(y) < 13.0 * 0.25 * r0
        })
        .map(|c| c[cm].parse::<f64>().unwrap())
        .sum();
    let from_rings: f64 = csv
        .lines()
        .filter(|l| l.starts_with("seed 1,"))
        .map(|l| {
            let c: Vec<f64> = l.split(',').skip(1).map(|v| v.parse().unwrap()).collect();
            let area = std::f64::consts::PI * r0 * r0 * (c[1] * c[1] - c[0] * c[0]);
            c[3] * area * span
        })
        .sum();
    assert!(
        on_rings > 0.0 && (from_rings / on_rings - 1.0).abs() < 1e-9,
        "{from_rings} / {on_rings}"
    );
    // One label for two runs, and a folder that is not a run, are named.
    let o = figures(&["x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--label given 1 times for 2"));
    let o = run(&["figures", d.to_str().unwrap(), "-o", fig.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a finished run folder"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Every file of a folder, name → bytes.
fn snapshot(d: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_run_folder_holds_one_run_and_nothing_is_written_before_every_flag_is_checked() {
    let d = dir("folder");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/jet_analytic.toml");
    let out = d.join("out");
    let o_s = out.to_str().unwrap();
    let go = |extra: &[&str]| {
        let mut a = vec!["run", scene, "-o", o_s];
        a.extend_from_slice(extra);
        run(&a)
    };
    let o = go(&[]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A fake recording where an adaptive run keeps its traffic.
    std::fs::write(out.join("traffic.mcap"), b"an earlier adaptive run").unwrap();
    let before = snapshot(&out);
    let timeout = ["--closure", "adaptive", "--closure-timeout", "-1"];
    let forced_timeout = [
        "--force",
        "--closure",
        "adaptive",
        "--closure-timeout",
        "-1",
    ];
    let recorded = format!("mcap:{}", out.join("traffic.mcap").display());
    let from_own = ["--force", "--closure", recorded.as_str()];
    for (extra, needle) in [
        (&[][..], "the folder is not empty (fig3.csv, fig3.png"),
        (&timeout[..], "--closure-timeout -1"),
        (&forced_timeout[..], "--closure-timeout -1"),
        (&from_own[..], "the same file as mcap:"),
    ] {
        let o = go(extra);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{extra:?}: {err}");
        assert_eq!(
            snapshot(&out),
            before,
            "{extra:?}: the earlier run is untouched"
        );
    }
    // --force replaces a run's own files, never others.
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let o = go(&["--force"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("also holds notes.txt"));
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let o = go(&["--force", "--sediments", "60"]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let after = snapshot(&out);
    assert!(
        !after.contains_key("traffic.mcap"),
        "the earlier run's recording is not left behind"
    );
    let v: serde_json::Value = serde_json::from_slice(&after["summary.json"]).unwrap();
    assert_eq!(v["sediments_injected"], 60);
    // A table named on the command line is the working directory's, not the scene's.
    let t = d.join("t.json");
    write_table(&t);
    let o = Command::new(env!("CARGO_BIN_EXE_macro-node"))
        .current_dir(&d)
        .args([
            "run",
            scene,
            "-o",
            "from-cwd",
            "--sediments",
            "20",
            "--closure",
            "table:t.json",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn impossible_knobs_are_refused_by_their_own_name() {
    for (args, needle) in [
        (
            vec![
                "closure",
                "study",
                "--truth",
                "correlation",
                "--budget",
                "0",
            ],
            "--budget 0",
        ),
        (
            vec![
                "closure",
                "study",
                "--truth",
                "correlation",
                "--trials",
                "0",
            ],
            "--trials 0",
        ),
        (
            vec![
                "closure",
                "refine",
                "--ledger",
                "no-such.csv",
                "-o",
                "never.json",
                "--closure-tolerance=-1",
            ],
            "--closure-tolerance -1",
        ),
        (
            vec![
                "closure",
                "lookup",
                "t.json",
                "--speed",
                "1e9",
                "--angle",
                "30",
                "--diameter",
                "1e-4",
            ],
            "at most 1000 m/s",
        ),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn show_prints_its_summary_where_the_plot_cannot_be_written() {
    let d = dir("show-ro");
    let p = d.join("t.json");
    write_table(&p);
    let o = run(&[
        "closure",
        "show",
        p.to_str().unwrap(),
        "--json",
        "--plot",
        "/nonexistent-folder/t.svg",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["samples"], 72);
    assert!(v["plot"].is_null());
    assert!(String::from_utf8_lossy(&o.stderr).contains("writing the plot"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_study_without_uniform_grids_says_it_did_not_search_them() {
    let o = run(&[
        "closure",
        "study",
        "--truth",
        "correlation",
        "--no-uniform",
        "--trials",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("not searched (--no-uniform)"), "{text}");
    assert!(!text.contains("none up to 33 per axis"), "{text}");
}

#[test]
fn an_fvpm_fluid_runs_first_then_the_sediments_fly_through_its_field() {
    // `[fluid] model = "fvpm"` at 8 particles per jet diameter with k–ε (the fluid about
    // 30 s on one thread): the plate force the fluid reports is ρQC0 within 3 %, its field read
    // back as an imported wedge loads the plate with ρQV within 5 % (an independent
    // integral of its pressure over the scene's plate), the field's files are in the run
    // folder, its k and ε reach the eddy model, and the sediments fly (most leave the
    // plate). A resumed run reuses the
    // field: the report is the same file, nothing recomputed.
    let d = dir("fvpm");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/jet_fvpm.toml"
    ))
    .unwrap()
    .replacen(
        "particles_per_diameter = 32",
        "particles_per_diameter = 8",
        1,
    );
    let scene = d.join("fvpm8.toml");
    std::fs::write(&scene, text).unwrap();
    let out = d.join("out");
    let o = run(&[
        "run",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sediments",
        "150",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "fluid-field.vtk",
        "fluid-field.csv",
        "flow.json",
        "summary.json",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let fluid = &v["fluid_fvpm"];
    let force = fluid["plate_force_over_rho_q_c0"].as_f64().unwrap();
    assert!((force - 1.0).abs() < 0.03, "fluid plate force {force} ρQC0");
    let load = v["plate_load"]["plate_force_over_rho_q_v"]
        .as_f64()
        .unwrap();
    assert!((load - 1.0).abs() < 0.05, "imported plate load {load} ρQV");
    assert_eq!(v["turbulence"], "k-epsilon");
    let left = v["fates"]["left"].as_u64().unwrap_or(0);
    assert!(left > 100, "{}", v["fates"]);
    let g = v["global_erosion_rate_mg_per_kg"].as_f64().unwrap();
    assert!(g.is_finite() && g > 0.0, "{g}");
    let report = std::fs::read(out.join("flow.json")).unwrap();
    // The fields the checks read, in SI units.
    let flow: serde_json::Value = serde_json::from_slice(&report).unwrap();
    let f_n = flow["plate_force_n"].as_f64().unwrap();
    assert!((f_n / flow["momentum_flux_n"].as_f64().unwrap() - force).abs() < 1e-12);
    let p0 = flow["stagnation_pressure_pa"].as_f64().unwrap();
    // On the plate (its load on the innermost wall column): measured 1.025 ½ρC0² at 8 per
    // diameter with k–ε (1.033 before the wall-function fix; laminar 1.003); the field's plate row carries the same load to
    // the transport.
    let half = 0.5 * 998.2 * 100.0;
    assert!((p0 / half - 1.0).abs() < 0.05, "{p0} Pa");
    let p_field = v["plate_load"]["stagnation_pressure_pa"].as_f64().unwrap();
    assert!(
        (p_field / p0 - 1.0).abs() < 0.05,
        "{p_field} Pa against {p0} Pa"
    );
    let film = flow["film_thickness_m"].as_array().unwrap();
    assert!(film.len() > 3, "{film:?}");
    for pair in film {
        let (r, h) = (pair[0].as_f64().unwrap(), pair[1].as_f64().unwrap());
        assert!(
            (1.5e-3..0.02).contains(&r) && h > 0.0 && h < 5e-3,
            "{r} m, {h} m"
        );
    }
    let steady = flow["steady_at_s"].as_f64().unwrap();
    assert!(steady > 0.0 && steady < 0.02, "{steady} s");
    assert!(flow["fluid_wall_time_s"].as_f64().unwrap() > 0.0);
    // The fluid is reused when the same folder's run is resumed.
    let rep = macro_node::flow::fvpm::field_in(
        &macro_node::scene::Scene::load(&scene).unwrap(),
        &out,
        true,
        |_| panic!("recomputed"),
    )
    .unwrap();
    assert_eq!(std::fs::read(out.join("flow.json")).unwrap(), report);
    assert_eq!(rep.1.plate_force_over_rho_q_c0, force);
    let _ = std::fs::remove_dir_all(&d);
}
