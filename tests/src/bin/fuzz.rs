//! Mutation fuzzing on stable Rust of every decoder that reads bytes a user or a peer
//! hands the project: the envelope (every message kind), the scene parser, the closure
//! table loader, the MCAP reader, the FVPM campaign checkpoint, the macro run's
//! checkpoint log, and the VTK flow importer.
//!
//! Each target starts from valid inputs (seeds) and mutates them (bit flips, interesting
//! bytes, truncation, deletion, duplication, insertion, splicing two seeds; for framed
//! formats, half the mutants get their checksum recomputed so that the decoder behind it
//! is reached). A panic is caught, counted, and its input written to
//! `fuzz-crash-TARGET-N.bin`; an input taking over a second is counted as a hang and
//! written too. Exit status 1 when any target panicked or hung.
//!
//! `cargo run --release -p erosion-tests --bin fuzz -- [--per-target N] [--seed S] [--only NAME]`
//! (N: mutants of the envelope, default 100000; the scene, table and MCAP targets get
//! N / 5, the campaign checkpoint and the VTK targets N / 20, the run checkpoint log
//! N / 100).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use protocol::rng::Rng;

#[path = "../../../protocol/tests/common/mod.rs"]
mod common;

/// A decoder under test: any result is fine, a panic or a hang is not.
type Decoder = Box<dyn Fn(&[u8])>;

struct Target {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    /// Recompute a trailing CRC-32 over `bytes[from..len - 4]` for half the mutants.
    crc_tail: Option<usize>,
    /// Inputs per mutant count unit (file-based targets are slower).
    share: f64,
    run: Decoder,
}

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>]) -> Vec<u8> {
    let mut b = seeds[(rng.next_u64() % seeds.len() as u64) as usize].clone();
    let rounds = 1 + rng.next_u64() % 4;
    for _ in 0..rounds {
        let n = b.len().max(1);
        let at = (rng.next_u64() % n as u64) as usize;
        match rng.next_u64() % 8 {
            0 | 1 => {
                if !b.is_empty() {
                    b[at] ^= 1 << (rng.next_u64() % 8);
                }
            }
            2 => {
                if !b.is_empty() {
                    const HOT: [u8; 8] = [0, 0xff, 0x7f, 0x80, 0xfe, 1, b'0', b'-'];
                    b[at] = HOT[(rng.next_u64() % 8) as usize];
                }
            }
            3 => b.truncate(at),
            4 => {
                let len = (rng.next_u64() % 16) as usize;
                let end = (at + len).min(b.len());
                b.drain(at..end);
            }
            5 => {
                let len = (rng.next_u64() % 64) as usize;
                let end = (at + len).min(b.len());
                let chunk = b[at.min(b.len())..end].to_vec();
                let to = (rng.next_u64() % (b.len() as u64 + 1)) as usize;
                b.splice(to..to, chunk);
            }
            6 => {
                let len = 1 + (rng.next_u64() % 8) as usize;
                let to = at.min(b.len());
                let junk: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
                b.splice(to..to, junk);
            }
            _ => {
                let other = &seeds[(rng.next_u64() % seeds.len() as u64) as usize];
                let cut = (rng.next_u64() % (other.len() as u64 + 1)) as usize;
                b.truncate(at);
                b.extend_from_slice(&other[cut..]);
            }
        }
    }
    b
}

fn write_tmp(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("temporary input");
    p
}

fn seeds_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temporary dir");
    d
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn targets(dir: &Path) -> Vec<Target> {
    let mut out = Vec::new();
    // Envelope: every message kind.
    let mut st = protocol::envelope::Stamper::new();
    let env: Vec<Vec<u8>> = common::all().iter().map(|m| st.encode(m, 1.5)).collect();
    out.push(Target {
        name: "envelope",
        seeds: env.clone(),
        crc_tail: None,
        share: 1.0,
        run: Box::new(|b| {
            let _ = protocol::envelope::decode(b, protocol::envelope::DEFAULT_MAX_SIZE);
        }),
    });
    // Scenes.
    let scenes: Vec<Vec<u8>> = ["scenes/jet_analytic.toml", "scenes/jet_openfoam/jet.toml"]
        .iter()
        .map(|p| std::fs::read(root().join(p)).expect("shipped scene"))
        .collect();
    out.push(Target {
        name: "scene",
        seeds: scenes,
        crc_tail: None,
        share: 0.2,
        run: Box::new(|b| {
            let _ = macro_node::scene::Scene::parse(&String::from_utf8_lossy(b), "fuzz.toml");
        }),
    });
    // Closure tables.
    let r0 = common::response();
    let mut t = closure::table::ClosureTable::new(&r0.target, &r0.sediment);
    let mut r = common::response();
    for (i, s) in [5.0, 10.0, 20.0].iter().enumerate() {
        r.condition.speed = *s;
        r.request_id = i as u64;
        if let Ok(smp) = closure::table::ClosureTable::sample_from(&r) {
            let _ = t.insert(smp);
        }
    }
    let tp = dir.join("table.json");
    t.save(&tp).expect("seed table");
    out.push(Target {
        name: "closure-table",
        seeds: vec![std::fs::read(&tp).expect("seed table")],
        crc_tail: None,
        share: 0.2,
        run: Box::new(|b| {
            let _ = closure::table::ClosureTable::from_bytes(b, "fuzz.json");
        }),
    });
    // MCAP recordings.
    let mp = dir.join("seed.mcap");
    let mut rec = recorder::writer::McapRecorder::create(&mp, "fuzz", "memory").expect("mcap");
    for (i, e) in env.iter().enumerate() {
        rec.record("erosion/fuzz/closure/request", e, 1000 + i as u64)
            .expect("record");
    }
    rec.finish(0).expect("finish");
    out.push(Target {
        name: "mcap",
        seeds: vec![std::fs::read(&mp).expect("seed mcap")],
        crc_tail: None,
        share: 0.2,
        run: Box::new(|b| {
            let _ = recorder::reader::read_bytes(b);
        }),
    });
    // FVPM campaign checkpoints (framed by a magic and a trailing CRC).
    let cp = dir.join("campaign.ckpt");
    let mut req = common::request();
    req.fidelity = protocol::Fidelity::Fvpm {
        resolution: 4,
        max_impacts: 1,
        tolerance: 0.05,
        seed: 1,
    };
    req.condition = protocol::ImpactCondition {
        speed: 50.0,
        angle: 90.0,
        diameter: 1e-4,
    };
    let _ = micro_node::compute::fvpm_campaign(
        &req,
        &micro_node::compute::CampaignOptions::default(),
        Some(cp.clone()),
        &micro_node::compute::Control::default(),
        &|_| {},
    );
    out.push(Target {
        name: "campaign-checkpoint",
        seeds: vec![std::fs::read(&cp).expect("seed checkpoint")],
        crc_tail: Some(8),
        share: 0.05,
        run: Box::new(|b| {
            let _ = micro_node::solid::campaign::check_checkpoint(b);
        }),
    });
    // Macro run checkpoint logs.
    let scene = macro_node::scene::Scene::parse(
        &String::from_utf8_lossy(
            &std::fs::read(root().join("scenes/jet_analytic.toml")).expect("scene"),
        )
        .replace("collisions = true ", "collisions = false "),
        "jet.toml",
    )
    .expect("scene");
    let setup = macro_node::run::Setup::new(scene, macro_node::run::Closure::Correlation, 1)
        .expect("setup");
    let rd = dir.join("run");
    std::fs::create_dir_all(&rd).expect("dir");
    let ck = macro_node::resume::Checkpointer::new(&rd, "transport", 9);
    macro_node::run::run_checkpointed(&setup, 4, 1, 1, &|_| {}, Some(&ck)).expect("seed run");
    let log = std::fs::read(ck.log_path()).expect("seed log");
    let rd2 = dir.join("run-fuzz");
    std::fs::create_dir_all(&rd2).expect("dir");
    out.push(Target {
        name: "run-checkpoint",
        seeds: vec![log],
        crc_tail: None,
        share: 0.01,
        run: Box::new(move |b| {
            let ck = macro_node::resume::Checkpointer::new(&rd2, "transport", 9);
            std::fs::write(ck.log_path(), b).expect("input");
            let _ = ck.resume_log();
        }),
    });
    // VTK flow files.
    let vtu = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n<Piece NumberOfPoints=\"5\" NumberOfCells=\"2\">\n<PointData>\n<DataArray type=\"Float64\" Name=\"U\" NumberOfComponents=\"3\" format=\"ascii\">0 0 -1 0 0 -1 1 0 0 0 1 0 0 0 -2</DataArray>\n<DataArray type=\"Float64\" Name=\"k\" NumberOfComponents=\"1\" format=\"ascii\">0.1 0.1 0.1 0.1 0.1</DataArray>\n<DataArray type=\"Float64\" Name=\"epsilon\" NumberOfComponents=\"1\" format=\"ascii\">1 1 1 1 1</DataArray>\n</PointData>\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">0 0 0 1 0 0 0 1 0 0 0 1 1 1 1</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">0 1 2 3 1 2 3 4</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">4 8</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">10 10</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
    let legacy = "# vtk DataFile Version 3.0\nf\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0\n1 0 0\n0 1 0\n0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 4\nVECTORS U double\n0 0 -1\n0 0 -1\n1 0 0\n0 1 0\n";
    let vd = dir.join("vtk");
    std::fs::create_dir_all(&vd).expect("dir");
    let names = macro_node::flow::mesh::FieldNames {
        velocity: "U".into(),
        volume_fraction: None,
        pressure: "p".into(),
    };
    for (ext, seed) in [("vtu", vtu), ("vtk", legacy)] {
        let vd = vd.clone();
        let names = names.clone();
        out.push(Target {
            name: if ext == "vtu" {
                "vtk-xml"
            } else {
                "vtk-legacy"
            },
            seeds: vec![seed.as_bytes().to_vec()],
            crc_tail: None,
            share: 0.05,
            run: Box::new(move |b| {
                let p = write_tmp(&vd, &format!("in.{ext}"), b);
                if let Ok(imp) = macro_node::flow::vtk::load(&p, &names) {
                    let _ = imp.field.sample([0.2, 0.2, 0.2], 0.0);
                }
            }),
        });
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let get = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let per: u64 = get("--per-target")
        .map(|v| v.parse().expect("--per-target N"))
        .unwrap_or(100_000);
    let seed: u64 = get("--seed")
        .map(|v| v.parse().expect("--seed S"))
        .unwrap_or(1);
    let only = get("--only");
    let dir = seeds_dir();
    std::panic::set_hook(Box::new(|_| {}));
    let mut bad = false;
    let mut total = 0u64;
    println!(
        "{:<22} {:>10} {:>8} {:>6} {:>10} {:>9}",
        "target", "inputs", "panics", "hangs", "slowest s", "wall s"
    );
    for t in targets(&dir) {
        if only.as_deref().is_some_and(|o| o != t.name) {
            continue;
        }
        let n = ((per as f64 * t.share) as u64).max(1);
        let mut rng = Rng::new(seed ^ protocol::rng::Rng::new(t.name.len() as u64).next_u64());
        let (mut panics, mut hangs, mut slowest) = (0u64, 0u64, 0.0f64);
        let start = Instant::now();
        for i in 0..n {
            let mut input = mutate(&mut rng, &t.seeds);
            if let Some(from) = t.crc_tail
                && i % 2 == 0
                && input.len() >= from + 4
            {
                let end = input.len() - 4;
                let crc = crc32fast::hash(&input[from..end]);
                input[end..].copy_from_slice(&crc.to_le_bytes());
            }
            let t0 = Instant::now();
            let ok = catch_unwind(AssertUnwindSafe(|| (t.run)(&input))).is_ok();
            let took = t0.elapsed();
            slowest = slowest.max(took.as_secs_f64());
            if !ok || took > Duration::from_secs(1) {
                if ok {
                    hangs += 1;
                } else {
                    panics += 1;
                }
                let f = format!("fuzz-crash-{}-{i}.bin", t.name);
                let _ = std::fs::write(&f, &input);
                eprintln!(
                    "{}: input {i} {} ({} bytes) → {f}",
                    t.name,
                    if ok { "hung" } else { "panicked" },
                    input.len()
                );
            }
        }
        total += n;
        bad |= panics + hangs > 0;
        println!(
            "{:<22} {n:>10} {panics:>8} {hangs:>6} {slowest:>10.4} {:>9.1}",
            t.name,
            start.elapsed().as_secs_f64()
        );
    }
    println!("total inputs: {total}");
    let _ = std::fs::remove_dir_all(&dir);
    std::process::exit(i32::from(bad));
}
