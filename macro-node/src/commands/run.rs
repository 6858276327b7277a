//! `macro-node run SCENE -o DIR`: the coupled run and its outputs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use closure::interp::{Extrapolation, Interpolator};
use closure::table::ClosureTable;
use indicatif::{ProgressBar, ProgressStyle};
use macro_node::run::{
    Closure, LedgerEntry, RadialBin, Setup, WallStats, radial_profile, run_checkpointed, wall_stats,
};
use macro_node::scene::Scene;

#[derive(clap::Args)]
pub struct RunArgs {
    /// Scene file (TOML).
    #[arg(required_unless_present = "resume")]
    scene: Option<PathBuf>,
    /// Output folder: new or empty (one run per folder). The run checkpoints into it as
    /// it goes.
    #[arg(
        short = 'o',
        long = "output",
        value_name = "DIR",
        required_unless_present = "resume"
    )]
    output: Option<PathBuf>,
    /// Finish the run that was checkpointing into DIR (killed or stopped): the same
    /// arguments, the same result as an uninterrupted run.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "output", "force", "closure", "threads", "seed", "sediments", "passes", "tracks"])]
    resume: Option<PathBuf>,
    /// Replace the files of an earlier run in the output folder (a folder holding other
    /// files is still refused).
    #[arg(long)]
    force: bool,
    /// Closure source, overriding the scene's: correlation, table:FILE, adaptive or
    /// mcap:FILE (the closures recorded by an earlier adaptive run); FILE relative to the
    /// working directory (inside a scene file, to the scene's folder).
    #[arg(long, value_name = "SOURCE")]
    closure: Option<String>,
    /// Tracking threads (results do not depend on it).
    #[arg(long, default_value_t = 1, value_name = "N")]
    threads: usize,
    /// Seed of the sediments' random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sediments to inject, overriding the scene's count.
    #[arg(long, value_name = "N")]
    sediments: Option<usize>,
    /// Transport passes with an adaptive or recorded closure: 1 re-evaluates the erosion
    /// of the first pass's ledger with the refined table; 2 also re-runs transport with it.
    #[arg(long, default_value_t = 1, value_name = "1|2")]
    passes: u8,
    /// Sediment tracks written to `DIR/tracks.vtk` (the first N sediments).
    #[arg(long, default_value_t = 100, value_name = "N")]
    tracks: usize,
    /// Give the adaptive refinement at most this many seconds (the answers so far are
    /// used).
    #[arg(
        long = "closure-timeout",
        value_name = "SECS",
        allow_negative_numbers = true
    )]
    closure_timeout: Option<f64>,
    /// Do not record the traffic of an adaptive run to `DIR/traffic.mcap`.
    #[arg(long = "no-record")]
    no_record: bool,
    #[command(flatten)]
    nodes: super::closure::NodeArgs,
}

/// `summary.json`.
#[derive(serde::Serialize)]
struct Summary {
    scene: String,
    closure_source: String,
    seed: u64,
    threads: usize,
    sediments_injected: usize,
    sediment_mass_kg: f64,
    impacts: usize,
    eroded_mass_kg: f64,
    global_erosion_rate_mg_per_kg: f64,
    closure_samples_requested: u64,
    closure_samples: usize,
    refinement: Option<macro_node::refine::DriveOutcome>,
    /// An adaptive run: what the dispatcher did (re-assignments, re-sends, nodes lost) —
    /// the faults it rode through.
    dispatch: Option<macro_node::dispatch::DispatchStats>,
    passes: u8,
    provisional_rebounds: usize,
    run_id: Option<String>,
    extrapolated_impacts: u64,
    sediment_collisions: u64,
    /// Steps taken, summed over the sediments (the last pass).
    sediment_steps: u64,
    /// Wall time spent tracking sediments, all passes, s.
    transport_wall_time_s: f64,
    /// Sediment steps of all passes over the tracking time, 1/s.
    sediment_steps_per_second: f64,
    fates: std::collections::BTreeMap<String, usize>,
    /// Sediment steps of the last pass by the fate of the sediment that took them.
    steps_by_fate: std::collections::BTreeMap<String, u64>,
    /// An imported field: what was read.
    flow_import: Option<String>,
    /// `[fluid] model = "fvpm"`: what the FVPM fluid computed (also `flow.json`).
    fluid_fvpm: Option<macro_node::flow::fvpm::FluidReport>,
    /// An imported field with a pressure: its load on the plate.
    plate_load: Option<macro_node::flow::PlateLoad>,
    /// The flow's turbulence: `k-epsilon`, `k-omega` (converted to ε), `laminar` (an
    /// imported field with no k: no eddies), or `model` (the analytic jet's intensity).
    turbulence: String,
    simulated_time_s: f64,
    time_step_s: f64,
    wall_time_s: f64,
}

/// Where the closure of a run comes from.
enum Source {
    /// Fixed for the whole run.
    Fixed(Closure, Option<ClosureTable>),
    /// Refined by micro-nodes for the first pass's impacts.
    Adaptive,
    /// The closure responses of a recording.
    Recorded(PathBuf),
}

fn resolve(p: &str, scene_dir: &Path) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        scene_dir.join(p)
    }
}

fn table_closure(
    t: ClosureTable,
    origin: &str,
    tolerance: f64,
) -> Result<(Closure, Option<ClosureTable>)> {
    let interp = Interpolator::new(&t).with_context(|| origin.to_string())?;
    Ok((
        Closure::Table {
            interp: Box::new(interp),
            policy: Extrapolation::PowerLaw,
            tolerance,
        },
        Some(t),
    ))
}

fn source_of(
    source: &str,
    scene_dir: &Path,
    tolerance: f64,
    target: &str,
    sediment: &str,
) -> Result<Source> {
    if source == "correlation" {
        return Ok(Source::Fixed(Closure::Correlation, None));
    }
    if source == "adaptive" {
        return Ok(Source::Adaptive);
    }
    if let Some(f) = source.strip_prefix("mcap:") {
        return Ok(Source::Recorded(resolve(f, scene_dir)));
    }
    if let Some(f) = source.strip_prefix("table:") {
        let p = resolve(f, scene_dir);
        let t = ClosureTable::load(&p)?;
        if t.target != target || t.sediment != sediment {
            bail!(
                "{}: a table for {} on {}, the scene has {} on {}",
                p.display(),
                t.sediment,
                t.target,
                sediment,
                target
            );
        }
        let (c, t) = table_closure(t, &p.display().to_string(), tolerance)?;
        return Ok(Source::Fixed(c, t));
    }
    bail!("closure source {source:?}: expected correlation, table:FILE, adaptive or mcap:FILE")
}

/// The successful closure responses of the last run recorded in `path` for the pair;
/// for a run's `traffic.mcap` followed by `traffic-resumed-K.mcap` parts (a killed and
/// resumed adaptive run), the union over the parts, whose run ids are joined with `+`
/// (a closure is a function of its condition: a sample asked again after the resume
/// has the same values).
fn recorded_table(path: &Path, target: &str, sediment: &str) -> Result<(ClosureTable, String)> {
    let (mut table, mut id) = recorded_part(path, target, sediment)?;
    if path.file_name().is_some_and(|n| n == "traffic.mcap") {
        let dir = path.parent().unwrap_or(Path::new("."));
        let parts: Vec<PathBuf> = (1..=9)
            .map(|k| dir.join(format!("traffic-resumed-{k}.mcap")))
            .take_while(|p| p.exists())
            .collect();
        if !parts.is_empty() {
            println!(
                "run: {} is the recording of a resumed run: reading it with its {} later part(s)",
                path.display(),
                parts.len()
            );
        }
        for p in parts {
            let (t, i) = recorded_part(&p, target, sediment)?;
            for s in t.samples {
                table.insert(s)?;
            }
            id = format!("{id}+{i}");
        }
    }
    Ok((table, id))
}

/// [`recorded_table`] of one file.
fn recorded_part(path: &Path, target: &str, sediment: &str) -> Result<(ClosureTable, String)> {
    let rec =
        recorder::reader::read(path).with_context(|| format!("reading {}", path.display()))?;
    if let Some(d) = rec.damage() {
        bail!(
            "{}: {d}; a run from a damaged recording would not be the recorded run",
            path.display()
        );
    }
    let mut responses = Vec::new();
    for m in rec
        .messages
        .iter()
        .filter(|m| m.topic.ends_with("/closure/response"))
    {
        if let Ok((_, protocol::Message::ClosureResponse(r))) =
            protocol::envelope::decode(&m.data, protocol::envelope::DEFAULT_MAX_SIZE)
            && r.target == target
            && r.sediment == sediment
        {
            responses.push(r);
        }
    }
    let Some(run_id) = responses.last().map(|r| r.run_id.clone()) else {
        bail!(
            "{}: no closure responses for {sediment} on {target}",
            path.display()
        );
    };
    let mut t = ClosureTable::new(target, sediment);
    for r in responses
        .iter()
        .filter(|r| r.run_id == run_id && r.failure.is_none())
    {
        t.insert(ClosureTable::sample_from(r)?)?;
    }
    Ok((t, run_id))
}

/// The files a run writes in its folder (what `--force` replaces).
const RUN_FILES: &[&str] = &[
    "scene.toml",
    macro_node::flow::fvpm::FIELD_FILE,
    macro_node::flow::fvpm::FIELD_CSV,
    macro_node::flow::fvpm::REPORT_FILE,
    "run.json",
    "closure-table.json",
    "closure-table.tmp-write",
    "traffic.mcap",
    // A resumed adaptive run records what it exchanges after the resume on its own,
    // keeping what was recorded before.
    "traffic-resumed-1.mcap",
    "traffic-resumed-2.mcap",
    "traffic-resumed-3.mcap",
    "traffic-resumed-4.mcap",
    "traffic-resumed-5.mcap",
    "traffic-resumed-6.mcap",
    "traffic-resumed-7.mcap",
    "traffic-resumed-8.mcap",
    "traffic-resumed-9.mcap",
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
    "summary.json",
];

/// `--closure-timeout` as a duration.
fn closure_limit(t: Option<f64>) -> Result<Option<std::time::Duration>> {
    match t {
        Some(t) if t.is_finite() && t > 0.0 => Ok(Some(std::time::Duration::from_secs_f64(t))),
        Some(t) => bail!("--closure-timeout {t}: must be > 0 seconds"),
        None => Ok(None),
    }
}

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// What `--resume` needs to redo a run: its arguments (`DIR/run.json`).
#[derive(serde::Serialize, serde::Deserialize)]
struct RunRecord {
    /// The scene as given, and as an absolute path.
    scene: String,
    scene_path: PathBuf,
    closure: Option<String>,
    threads: usize,
    seed: u64,
    sediments: Option<usize>,
    passes: u8,
    tracks: usize,
    /// The bus and micro-node flags (a resume without any reuses them).
    #[serde(default)]
    nodes: Option<Vec<String>>,
}

impl RunArgs {
    fn out(&self) -> &Path {
        self.output.as_deref().expect("set before the run")
    }

    fn scene_path(&self) -> &Path {
        self.scene.as_deref().expect("set before the run")
    }
}

/// Fills `a` from the record of the run in `dir`: the scene as first given, or `None`
/// when that run is complete.
fn resume_args(a: &mut RunArgs, dir: &Path) -> Result<Option<String>> {
    let path = dir.join("run.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "--resume {}: no run record {} (not a run folder, or a run older than checkpointing)",
            dir.display(),
            path.display()
        )
    })?;
    let r: RunRecord = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a run record", path.display()))?;
    if dir.join("summary.json").exists() && !has_checkpoint(dir) {
        return Ok(None);
    }
    a.scene = Some(r.scene_path);
    a.output = Some(dir.to_path_buf());
    a.closure = r.closure;
    a.threads = r.threads;
    a.seed = r.seed;
    a.sediments = r.sediments;
    a.passes = r.passes;
    a.tracks = r.tracks;
    a.force = false;
    // Where the samples are computed: as the killed run said, unless this command line
    // says otherwise.
    let given = std::env::args().any(|x| {
        super::closure::NodeArgs::FLAGS
            .iter()
            .any(|f| x == *f || x.starts_with(&format!("{f}=")))
    });
    if let (false, Some(n)) = (given, &r.nodes) {
        a.nodes = super::closure::NodeArgs::from_args(n)
            .with_context(|| format!("{}: its bus flags", path.display()))?;
        println!(
            "run: resuming with the killed run's bus flags: {}",
            n.join(" ")
        );
    }
    Ok(Some(r.scene))
}

/// The checkpoint files of the passes.
const CHECKPOINTS: &[&str] = &[
    "checkpoint-transport.log",
    "checkpoint-transport.bin",
    "checkpoint-transport.tmp",
    "checkpoint-pass1.log",
    "checkpoint-pass1.bin",
    "checkpoint-pass1.tmp",
    "checkpoint-pass2.log",
    "checkpoint-pass2.bin",
    "checkpoint-pass2.tmp",
    "checkpoint-refine.json",
    "checkpoint-refine.tmp",
];

fn has_checkpoint(dir: &Path) -> bool {
    CHECKPOINTS.iter().any(|f| dir.join(f).exists())
}

/// Removes the passes' checkpoint files from `dir` (a fresh run, or a complete one).
fn remove_checkpoints(dir: &Path) -> Result<()> {
    for f in CHECKPOINTS {
        let p = dir.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
        }
    }
    Ok(())
}

/// Every file a run may write in its folder: its outputs and its checkpoints.
fn own_files() -> Vec<&'static str> {
    RUN_FILES.iter().chain(CHECKPOINTS).copied().collect()
}

pub fn run_cmd(mut a: RunArgs) -> Result<i32> {
    let t0 = Instant::now();
    let (resuming, shown_scene) = match a.resume.clone() {
        Some(dir) => match resume_args(&mut a, &dir)? {
            Some(shown) => (true, shown),
            None => {
                println!(
                    "run: {} is complete (summary.json); nothing to resume",
                    dir.display()
                );
                return Ok(0);
            }
        },
        None => (false, a.scene_path().display().to_string()),
    };
    // Absolute, so that a resumed run (from any working directory) resolves the scene's
    // files as this one did.
    a.scene = Some(
        std::path::absolute(a.scene_path())
            .with_context(|| format!("{shown_scene}: its absolute path"))?,
    );
    let mut scene = Scene::load(a.scene_path())?;
    if let Some(n) = a.sediments {
        if n == 0 {
            bail!("--sediments 0: at least one sediment");
        }
        scene.sediment.count = n;
    }
    if let Some(c) = &a.closure {
        // A path on the command line is the working directory's.
        scene.closure.source = match c.split_once(':') {
            Some((kind @ ("table" | "mcap"), f)) if Path::new(f).is_relative() => {
                let cwd = std::env::current_dir().context("the working directory")?;
                format!("{kind}:{}", cwd.join(f).display())
            }
            _ => c.clone(),
        };
    }
    if a.threads == 0 {
        bail!("--threads 0: at least one thread");
    }
    let scene_dir = a
        .scene_path()
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    if let Some(f) = &scene.fluid.file {
        scene.fluid.file = Some(resolve(f, &scene_dir).display().to_string());
    }
    if !(a.passes == 1 || a.passes == 2) {
        bail!("--passes {}: 1 or 2", a.passes);
    }
    let source = source_of(
        &scene.closure.source,
        &scene_dir,
        scene.closure.tolerance,
        &scene.target.material,
        &scene.sediment.material,
    )?;
    if let Source::Recorded(p) = &source
        && !p.exists()
    {
        bail!("{}: no such recording", p.display());
    }
    // Every flag and file is checked before anything is written.
    closure_limit(a.closure_timeout)?;
    let mut inputs: Vec<(&str, PathBuf)> = vec![("SCENE", a.scene_path().to_path_buf())];
    if let Some(f) = &scene.fluid.file {
        inputs.push(("fluid.file", PathBuf::from(f)));
    }
    match (&source, scene.closure.source.split_once(':')) {
        (Source::Recorded(p), _) => inputs.push(("mcap:", p.clone())),
        (_, Some(("table", f))) => inputs.push(("table:", resolve(f, &scene_dir))),
        _ => {}
    }
    for own in own_files() {
        for (flag, input) in &inputs {
            protocol::files::distinct(flag, input, "-o", &a.out().join(own))?;
        }
    }
    if resuming {
        // The run folder holds its own files; the scene must be the one it ran.
        if toml::to_string(&scene).ok() != std::fs::read_to_string(a.out().join("scene.toml")).ok()
        {
            bail!(
                "--resume {}: the scene {} changed since the run began (DIR/scene.toml differs)",
                a.out().display(),
                shown_scene
            );
        }
    } else {
        protocol::files::run_folder(a.out(), &own_files(), a.force)?;
        std::fs::create_dir_all(a.out())
            .with_context(|| format!("creating {}", a.out().display()))?;
        remove_checkpoints(a.out())?;
        let record = RunRecord {
            scene: shown_scene.clone(),
            scene_path: a.scene_path().to_path_buf(),
            closure: a.closure.as_ref().map(|_| scene.closure.source.clone()),
            threads: a.threads,
            seed: a.seed,
            sediments: a.sediments,
            passes: a.passes,
            tracks: a.tracks,
            nodes: Some(a.nodes.to_args()),
        };
        write(
            &a.out().join("run.json"),
            &serde_json::to_string_pretty(&record)?,
        )?;
    }
    write(
        &a.out().join("scene.toml"),
        &toml::to_string(&scene).context("serialising the scene")?,
    )?;
    // The FVPM fluid first (reused when a resumed run computed it), read back as its
    // axisymmetric field.
    let fluid_report = if scene.fluid.model == "fvpm" {
        let spec = macro_node::flow::fvpm::spec_of(&scene);
        eprintln!(
            "fluid: the FVPM jet at {} particles per jet diameter, until its plate force is steady",
            spec.per_diameter
        );
        let (path, report) = macro_node::flow::fvpm::field_in(&scene, a.out(), resuming, |w| {
            eprintln!(
                "fluid: t = {:.2} ms, {} particles, plate force {:.4} N (change {:.1} %), {:.0} s, {} steps (dt {:.2e}–{:.2e} s)",
                w.time_s * 1e3,
                w.particles,
                w.plate_force_n,
                100.0 * w.change,
                w.wall_s,
                w.steps,
                w.step_range_s[0],
                w.step_range_s[1]
            )
        })?;
        eprintln!(
            "fluid: steady at {:.2} ms, plate force {:.3} ρQC0, {:.0} s; the field: {}",
            report.steady_at_s * 1e3,
            report.plate_force_over_rho_q_c0,
            report.fluid_wall_time_s,
            path.display()
        );
        scene.fluid.file = Some(path.display().to_string());
        Some(report)
    } else {
        None
    };
    let count = scene.sediment.count as u32;
    let bar = ProgressBar::new(count as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:40}] {pos}/{len} sediments ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Wall time spent tracking sediments (all passes), s.
    let transport_time = std::cell::Cell::new(0.0);
    let transport_steps = std::cell::Cell::new(0u64);
    let scene_text = toml::to_string(&scene).context("serialising the scene")?;
    // What else a pass's result depends on: the refined table, for the pass after a
    // refinement (a checkpoint of a pass run with another table is not resumed).
    let pass_key = std::cell::RefCell::new(Vec::<u8>::new());
    let transport = |closure: Closure, pass: &str, label: &str| {
        bar.reset();
        bar.set_message(pass.to_string());
        let table_bytes = match scene.closure.source.split_once(':') {
            Some(("table", f)) => std::fs::read(resolve(f, &scene_dir)).unwrap_or_default(),
            _ => Vec::new(),
        };
        let key = macro_node::resume::key(&[
            scene_text.as_bytes(),
            &a.seed.to_le_bytes(),
            &count.to_le_bytes(),
            &(a.tracks as u64).to_le_bytes(),
            label.as_bytes(),
            &table_bytes,
            &pass_key.borrow(),
        ]);
        let ck = macro_node::resume::Checkpointer::new(a.out(), label, key);
        let setup = Setup::new(scene.clone(), closure, a.seed)?;
        let start = Instant::now();
        let r = run_checkpointed(
            &setup,
            count,
            a.threads,
            a.tracks,
            &|done| bar.set_position(done),
            Some(&ck),
        )?;
        transport_time.set(transport_time.get() + start.elapsed().as_secs_f64());
        transport_steps.set(transport_steps.get() + r.sediment_steps);
        anyhow::Ok((setup, r))
    };
    let (mut refinement, mut run_id, mut provisional) = (None, None, 0usize);
    let mut dispatch = None;
    // (set in the dynamic branch below)
    let (setup, result, table) = match source {
        Source::Fixed(closure, table) => {
            let (s, r) = transport(closure, "transport", "transport")?;
            (s, r, table)
        }
        dynamic => {
            // Pass 1 with the prior (the correlation), then the table for its impacts.
            let (s1, r1) = transport(Closure::Correlation, "pass 1 (correlation prior)", "pass1")?;
            let table = match dynamic {
                Source::Recorded(p) => {
                    let (t, id) =
                        recorded_table(&p, &scene.target.material, &scene.sediment.material)?;
                    run_id = Some(id);
                    t
                }
                _ => {
                    bar.set_message("refining the closure");
                    let (t, outcome, id, stats) = refine_for(&scene, &r1.ledger, &a)?;
                    refinement = Some(outcome);
                    dispatch = Some(stats);
                    run_id = Some(id);
                    t
                }
            };
            // One canonical order, whatever order the answers arrived in.
            let mut table = table;
            table.samples.sort_by(|x, y| {
                let (c, d) = (&x.condition, &y.condition);
                c.speed
                    .total_cmp(&d.speed)
                    .then(c.angle.total_cmp(&d.angle))
                    .then(c.diameter.total_cmp(&d.diameter))
            });
            table.save(&a.out().join("closure-table.json"))?;
            *pass_key.borrow_mut() =
                serde_json::to_vec(&table.samples).context("serialising the table")?;
            let (closure, table) =
                table_closure(table, "the refined closure table", scene.closure.tolerance)?;
            if a.passes == 2 {
                let (s2, r2) = transport(closure, "pass 2 (refined table)", "pass2")?;
                (s2, r2, table)
            } else {
                // Re-evaluate the erosion of pass 1's ledger with the table; its rebounds
                // used the provisional closure.
                let mut r1 = r1;
                let s1 = Setup { closure, ..s1 };
                for e in &mut r1.ledger {
                    let (_, _, rate, extrapolated) = s1.answer(&protocol::ImpactCondition {
                        speed: e.speed,
                        angle: e.angle,
                        diameter: e.diameter,
                    });
                    e.erosion_rate = rate;
                    e.extrapolated = extrapolated;
                }
                provisional = r1.ledger.len();
                (s1, r1, table)
            }
        }
    };
    bar.finish_and_clear();
    if let (Some(t), false) = (&table, a.out().join("closure-table.json").exists()) {
        t.save(&a.out().join("closure-table.json"))?;
    }
    let span = result.injection_interval * count as f64;
    let sediment_mass: f64 = result
        .sediments
        .iter()
        .map(|(d, _)| setup.sediment.density * std::f64::consts::FRAC_PI_6 * d.powi(3))
        .sum();
    let eroded: f64 = result.ledger.iter().map(|e| e.mass * e.erosion_rate).sum();
    write(&a.out().join("ledger.csv"), &ledger_csv(&result.ledger))?;
    let r_max = std::f64::consts::SQRT_2 * 0.5 * scene.target.plate;
    let bins = radial_profile(
        &result.ledger,
        scene.target.wall_spacing,
        r_max,
        span,
        setup.target.density,
    );
    write(&a.out().join("profile.csv"), &profile_csv(&bins))?;
    let walls = wall_stats(
        &result.ledger,
        scene.target.plate,
        scene.target.wall_spacing,
        span,
        setup.target.density,
    );
    write(&a.out().join("wall.csv"), &wall_csv(&walls))?;
    write(&a.out().join("wall.vtk"), &wall_vtk(&walls))?;
    write(&a.out().join("tracks.vtk"), &tracks_vtk(&result.tracks))?;
    write(
        &a.out().join("profile.svg"),
        &profile_svg(&bins, scene.fluid.radius.max(scene.target.wall_spacing)),
    )?;
    // The paper's Figs. 3–4 of this run (`macro-node figures` overlays runs).
    let impacts: Vec<macro_node::figures::Impact> = result.ledger.iter().map(Into::into).collect();
    // A figure that cannot be drawn is reported; the run's results stand.
    let drawn = macro_node::figures::series(
        &impacts,
        macro_node::figures::RunScales {
            label: Path::new(&shown_scene)
                .file_stem()
                .map_or_else(|| "this run".into(), |s| s.to_string_lossy().into_owned()),
            radius: scene.fluid.radius,
            speed: scene.fluid.speed,
            plate: scene.target.plate,
            sediment_mass,
            span,
        },
        0.25,
    )
    .and_then(|stats| {
        macro_node::figures::fig3(a.out(), std::slice::from_ref(&stats))?;
        macro_node::figures::fig4(a.out(), std::slice::from_ref(&stats))
    });
    if let Err(e) = drawn {
        eprintln!("run: the figures were not drawn: {e}");
    }
    let mut fates = std::collections::BTreeMap::new();
    let mut steps_by_fate = std::collections::BTreeMap::new();
    for ((_, f), n) in result.sediments.iter().zip(&result.steps) {
        *fates.entry(f.name().to_string()).or_insert(0) += 1;
        *steps_by_fate.entry(f.name().to_string()).or_insert(0) += n;
    }
    let summary = Summary {
        scene: shown_scene.clone(),
        closure_source: scene.closure.source.clone(),
        seed: a.seed,
        threads: a.threads,
        sediments_injected: result.sediments.len(),
        sediment_mass_kg: sediment_mass,
        impacts: result.ledger.len(),
        eroded_mass_kg: eroded,
        global_erosion_rate_mg_per_kg: eroded / sediment_mass * 1e6,
        closure_samples_requested: refinement.as_ref().map_or(0, |o| o.runs as u64),
        closure_samples: table.as_ref().map_or(0, |t| t.samples.len()),
        refinement,
        dispatch,
        passes: a.passes,
        provisional_rebounds: provisional,
        run_id,
        extrapolated_impacts: result.ledger.iter().filter(|e| e.extrapolated).count() as u64,
        sediment_collisions: result.collisions,
        sediment_steps: result.sediment_steps,
        transport_wall_time_s: transport_time.get(),
        sediment_steps_per_second: transport_steps.get() as f64 / transport_time.get().max(1e-9),
        fates,
        steps_by_fate,
        flow_import: setup.import.as_ref().map(|(d, _)| d.clone()),
        fluid_fvpm: fluid_report.clone(),
        plate_load: setup.import.as_ref().and_then(|_| {
            macro_node::flow::plate_load(
                setup.flow.as_ref(),
                scene.target.plate,
                400,
                setup.fluid.density,
                scene.fluid.speed,
                scene.fluid.radius,
            )
        }),
        turbulence: match &setup.import {
            Some((_, t)) => t.name().into(),
            None if scene.fluid.intensity > 0.0 => "model".into(),
            None => "laminar".into(),
        },
        simulated_time_s: span,
        time_step_s: setup.dt,
        wall_time_s: t0.elapsed().as_secs_f64(),
    };
    write(
        &a.out().join("summary.json"),
        &serde_json::to_string_pretty(&summary)?,
    )?;
    // Complete: the checkpoints are spent.
    remove_checkpoints(a.out())?;
    println!(
        "run: {} sediments, {} impacts, global erosion rate {:.4} mg/kg ({}), {:.1} s; outputs in {}",
        summary.sediments_injected,
        summary.impacts,
        summary.global_erosion_rate_mg_per_kg,
        summary.closure_source,
        summary.wall_time_s,
        a.out().display()
    );
    Ok(0)
}

fn ledger_csv(l: &[LedgerEntry]) -> String {
    let mut s = String::from(
        "sediment,impact,time_s,wall,x_m,y_m,speed_m_per_s,angle_deg,diameter_m,mass_kg,erosion_rate_kg_per_kg,restitution_normal,restitution_tangential,extrapolated\n",
    );
    for e in l {
        let _ = writeln!(
            s,
            "{},{},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            e.sediment,
            e.impact,
            e.time,
            e.wall,
            e.x,
            e.y,
            e.speed,
            e.angle,
            e.diameter,
            e.mass,
            e.erosion_rate,
            e.restitution_normal,
            e.restitution_tangential,
            e.extrapolated as u8
        );
    }
    s
}

fn profile_csv(bins: &[RadialBin]) -> String {
    let mut s = String::from(
        "r_inner_m,r_outer_m,impacts,erodent_mass_kg,erodent_flux_kg_per_m2_s,mean_speed_m_per_s,std_speed_m_per_s,mean_angle_deg,std_angle_deg,mean_diameter_m,std_diameter_m,eroded_mass_kg,depth_rate_m_per_s,extrapolated\n",
    );
    for b in bins {
        let _ = writeln!(
            s,
            "{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            b.r_inner,
            b.r_outer,
            b.stats.impacts,
            b.stats.erodent_mass,
            b.stats.erodent_flux,
            b.stats.mean_speed,
            b.stats.std_speed,
            b.stats.mean_angle,
            b.stats.std_angle,
            b.stats.mean_diameter,
            b.stats.std_diameter,
            b.stats.eroded_mass,
            b.stats.depth_rate,
            b.stats.extrapolated
        );
    }
    s
}

/// Erosion depth rate (µm/h) against r/r0.
fn profile_svg(bins: &[RadialBin], r0: f64) -> String {
    let (w, h, ml, mb, mt, mr) = (720.0, 420.0, 70.0, 50.0, 30.0, 20.0);
    let rate = |b: &RadialBin| b.stats.depth_rate * 1e6 * 3600.0;
    let xmax = bins.last().map_or(1.0, |b| b.r_outer / r0);
    let ymax = bins.iter().map(rate).fold(0.0f64, f64::max).max(1e-12);
    let px = |x: f64| ml + x / xmax * (w - ml - mr);
    let py = |y: f64| h - mb - y / ymax * (h - mb - mt);
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12"><rect width="{w}" height="{h}" fill="white"/>"#
    );
    let pts: Vec<String> = bins
        .iter()
        .map(|b| {
            format!(
                "{:.1},{:.1}",
                px(0.5 * (b.r_inner + b.r_outer) / r0),
                py(rate(b))
            )
        })
        .collect();
    let _ = write!(
        s,
        r##"<rect x="{ml}" y="{mt}" width="{}" height="{}" fill="none" stroke="#333"/><polyline fill="none" stroke="#b03020" stroke-width="1.6" points="{}"/>"##,
        w - ml - mr,
        h - mb - mt,
        pts.join(" ")
    );
    let _ = write!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">r / r0</text><text x="16" y="{}" transform="rotate(-90 16 {})" text-anchor="middle">erosion depth rate, µm/h (max {:.3})</text><text x="{ml}" y="20">azimuthally averaged erosion depth rate</text></svg>"#,
        (w + ml - mr) / 2.0,
        h - 12.0,
        (h - mb + mt) / 2.0,
        (h - mb + mt) / 2.0,
        ymax
    );
    s.push('\n');
    s
}

/// Shallowest angle sampled by the adaptive closure, degrees.
const MIN_SAMPLE_ANGLE: f64 = 1.0;

/// Refines a closure table for the impacts of `ledger` over the micro-node pool,
/// recording the traffic to `DIR/traffic.mcap` unless `--no-record`.
fn refine_for(
    scene: &Scene,
    ledger: &[LedgerEntry],
    a: &RunArgs,
) -> Result<(
    ClosureTable,
    macro_node::refine::DriveOutcome,
    String,
    macro_node::dispatch::DispatchStats,
)> {
    use closure::refine::{Impact, Lattice, RefineOptions, Refiner};
    let impacts: Vec<Impact> = ledger
        .iter()
        .map(|e| Impact {
            condition: protocol::ImpactCondition {
                speed: e.speed,
                angle: e.angle,
                diameter: e.diameter,
            },
            mass: e.mass,
        })
        .collect();
    if impacts.is_empty() {
        bail!("the first pass made no wall impact: nothing to refine a closure for");
    }
    let target = protocol::MaterialCard::builtin(&scene.target.material).context("target card")?;
    let sediment =
        protocol::SedimentCard::builtin(&scene.sediment.material).context("sediment card")?;
    let fidelity = match scene.closure.fidelity.as_str() {
        "correlation" => protocol::Fidelity::Correlation,
        _ => protocol::cli::FidelityArgs {
            fidelity: "fvpm".into(),
            resolution: 16,
            impacts: 200,
            tolerance: scene.closure.tolerance,
            seed: a.seed,
        }
        .fidelity()?,
    };
    let mut lattice = Lattice::covering(&impacts, scene.closure.min_sample_speed, [5, 7, 5])?;
    // Grazing film impacts reach angles near 0°, where ln E falls without bound: samples
    // start at MIN_SAMPLE_ANGLE and shallower impacts are served clamped (and flagged).
    lattice.lo[1] = lattice.lo[1].max(MIN_SAMPLE_ANGLE).min(lattice.hi[1]);
    // The refinement resumes from its last merge (a whole round) after a kill: the run of
    // this scene, seed and sediment count whose first pass made this very ledger.
    let key = macro_node::resume::key(&[
        toml::to_string(scene)
            .context("serialising the scene")?
            .as_bytes(),
        &a.seed.to_le_bytes(),
        &(scene.sediment.count as u64).to_le_bytes(),
        ledger_csv(ledger).as_bytes(),
        b"refine",
    ]);
    let ck_path = a.out().join("checkpoint-refine.json");
    let resumed = super::closure::RefineCheckpoint::load(&ck_path, key)?;
    let mut table = match &resumed {
        Some(c) => {
            if c.done.is_none() {
                println!(
                    "run: the refinement resumes after {} merged sample(s) ({} requested)",
                    c.state.merged, c.state.runs
                );
            }
            c.table.clone()
        }
        None => ClosureTable::new(&target.name, &sediment.name),
    };
    let refiner = Refiner::new(
        lattice,
        match &resumed {
            // As the killed run planned, whatever the flags or cores would choose now.
            Some(c) => c.options,
            None => RefineOptions {
                tolerance: scene.closure.tolerance,
                budget: scene.closure.budget,
                batch: super::closure::default_batch(&a.nodes),
                merge: scene.closure.merge,
                ..RefineOptions::default()
            },
        },
    );
    if let Some(c) = &resumed
        && let Some((outcome, run_id)) = &c.done
    {
        // Killed in its last pass: the refinement is over.
        println!(
            "run: the refinement ended before the kill ({} sample(s)); not refining again",
            c.table.samples.len()
        );
        return Ok((
            c.table.clone(),
            outcome.clone(),
            run_id.clone(),
            macro_node::dispatch::DispatchStats::default(),
        ));
    }
    // A resumed run keeps the recording of the run before it and records on in the
    // first traffic-resumed-K.mcap free (K ≤ 9; past that, not at all).
    let recording = if a.no_record {
        None
    } else if a.resume.is_none() || !a.out().join("traffic.mcap").exists() {
        Some(a.out().join("traffic.mcap"))
    } else {
        let free = (1..=9)
            .map(|k| a.out().join(format!("traffic-resumed-{k}.mcap")))
            .find(|p| !p.exists());
        if free.is_none() {
            eprintln!("macro-node: resumed 9 times already: this part of the run is not recorded");
        }
        free
    };
    let recorder = recording
        .map(|f| super::closure::RecorderChild::start(&a.nodes.bus, &f))
        .transpose()?;
    let limit = closure_limit(a.closure_timeout)?;
    let (outcome, run_id, dispatch) = super::closure::refine_over_pool(
        &a.nodes,
        "run",
        &refiner,
        &mut table,
        &impacts,
        (target, sediment, fidelity),
        limit,
        &a.out().join("closure-table.json"),
        Some((&ck_path, key, resumed.as_ref().map(|c| &c.state))),
        &mut |_, _| {},
    )?;
    drop(recorder);
    // Marked done, so that a kill in the last pass does not refine again.
    if let Some(mut c) = super::closure::RefineCheckpoint::load(&ck_path, key)? {
        c.table = table.clone();
        c.done = Some((outcome.clone(), run_id.clone()));
        c.save(&ck_path)?;
    }
    if table.samples.is_empty() {
        bail!(
            "refinement {run_id} ended {:?} without a single closure sample (no micro-node answered; see --no-spawn, --closure-timeout)",
            outcome.stopped
        );
    }
    Ok((table, outcome, run_id, dispatch))
}

fn wall_csv(w: &[WallStats]) -> String {
    let mut s = String::from(
        "wall,x_m,y_m,impacts,erodent_mass_kg,erodent_flux_kg_per_m2_s,mean_speed_m_per_s,std_speed_m_per_s,mean_angle_deg,std_angle_deg,mean_diameter_m,std_diameter_m,eroded_mass_kg,depth_m,extrapolated\n",
    );
    for p in w {
        let _ = writeln!(
            s,
            "{},{:e},{:e},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            p.wall,
            p.x,
            p.y,
            p.stats.impacts,
            p.stats.erodent_mass,
            p.stats.erodent_flux,
            p.stats.mean_speed,
            p.stats.std_speed,
            p.stats.mean_angle,
            p.stats.std_angle,
            p.stats.mean_diameter,
            p.stats.std_diameter,
            p.stats.eroded_mass,
            p.stats.depth,
            p.stats.extrapolated
        );
    }
    s
}

/// The wall particles that were hit, as VTK legacy polydata points with their fields
/// (ParaView: open `wall.vtk`, glyph or colour by `eroded_mass`).
fn wall_vtk(w: &[WallStats]) -> String {
    let mut s = format!(
        "# vtk DataFile Version 3.0\nerosion wall particles\nASCII\nDATASET POLYDATA\nPOINTS {} double\n",
        w.len()
    );
    for p in w {
        let _ = writeln!(s, "{:e} {:e} 0", p.x, p.y);
    }
    let _ = writeln!(s, "VERTICES {} {}", w.len(), 2 * w.len());
    for i in 0..w.len() {
        let _ = writeln!(s, "1 {i}");
    }
    let _ = writeln!(s, "POINT_DATA {}", w.len());
    type Field = (&'static str, fn(&WallStats) -> f64);
    let fields: [Field; 6] = [
        ("impacts", |p| p.stats.impacts as f64),
        ("erodent_mass_kg", |p| p.stats.erodent_mass),
        ("mean_speed_m_per_s", |p| p.stats.mean_speed),
        ("mean_angle_deg", |p| p.stats.mean_angle),
        ("eroded_mass_kg", |p| p.stats.eroded_mass),
        ("depth_m", |p| p.stats.depth),
    ];
    for (name, f) in fields {
        let _ = writeln!(s, "SCALARS {name} double 1\nLOOKUP_TABLE default");
        for p in w {
            let _ = writeln!(s, "{:e}", f(p));
        }
    }
    s
}

/// Sediment tracks as VTK legacy polylines (ParaView: open `tracks.vtk`).
fn tracks_vtk(tracks: &[Vec<[f64; 3]>]) -> String {
    let n: usize = tracks.iter().map(Vec::len).sum();
    let mut s = format!(
        "# vtk DataFile Version 3.0\nerosion sediment tracks\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n"
    );
    for p in tracks.iter().flatten() {
        let _ = writeln!(s, "{:e} {:e} {:e}", p[0], p[1], p[2]);
    }
    let _ = writeln!(s, "LINES {} {}", tracks.len(), n + tracks.len());
    let mut k = 0;
    for t in tracks {
        let ids: Vec<String> = (k..k + t.len()).map(|i| i.to_string()).collect();
        let _ = writeln!(s, "{} {}", t.len(), ids.join(" "));
        k += t.len();
    }
    s
}
