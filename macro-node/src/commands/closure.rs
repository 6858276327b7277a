//! `macro-node closure sweep` and `macro-node closure query`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use closure::table::ClosureTable;
use indicatif::{ProgressBar, ProgressStyle};
use macro_node::dispatch::{DispatchOptions, Dispatcher};
use macro_node::pool::{PoolOptions, WorkerPool};
use macro_node::sweep::{Grid, Progress, run_sweep};
use protocol::cli::BusArgs;

#[derive(Subcommand)]
pub enum ClosureCmd {
    /// Fill a closure table over a grid of conditions, with the micro-node pool.
    Sweep(SweepArgs),
    /// One closure request over the pool, printed.
    Query(QueryArgs),
    /// Look a condition up in a closure table (interpolated, with its uncertainty).
    Lookup(super::table::LookupArgs),
    /// Coverage summary of a closure table, and a plot of erosion rate against angle.
    Show(super::table::ShowArgs),
    /// Merge the closure responses of an MCAP recording into a table.
    Import(super::table::ImportArgs),
    /// Adaptive refinement against uniform grids on a known ground truth.
    Study(super::table::StudyArgs),
    /// Refine a table for a ledger of wall impacts (CSV), with the micro-node pool.
    Refine(RefineArgs),
}

/// Where micro-nodes come from and how requests reach them.
#[derive(clap::Args)]
pub struct NodeArgs {
    #[command(flatten)]
    pub(crate) bus: BusArgs,
    /// Use only micro-nodes launched by hand (on this host or others); spawn none.
    #[arg(long = "no-spawn")]
    pub(crate) no_spawn: bool,
    /// Local micro-nodes to spawn at most (default: number of cores).
    #[arg(long = "max-local-micro", value_name = "N")]
    pub(crate) max_local_micro: Option<usize>,
    /// The micro-node executable (default: the one next to this executable).
    #[arg(long = "micro-bin", value_name = "PATH")]
    pub(crate) micro_bin: Option<PathBuf>,
    /// Spawned micro-nodes exit after this many idle seconds.
    #[arg(long = "worker-idle-exit", default_value_t = 10.0, value_name = "SECS")]
    pub(crate) worker_idle_exit: f64,
    /// Requests outstanding per micro-node (1: the dispatcher keeps the queue).
    #[arg(long = "max-in-flight", default_value_t = 1, value_name = "N")]
    pub(crate) max_in_flight: usize,
    /// Run id (default: random).
    #[arg(long = "run-id")]
    pub(crate) run_id: Option<String>,
    /// Extra arguments for spawned micro-nodes (tests).
    #[arg(long = "worker-arg", hide = true, allow_hyphen_values = true)]
    pub(crate) worker_args: Vec<String>,
}

impl NodeArgs {
    /// These flags as a command line (the run id left out): what a resumed run reuses.
    /// Not `BusArgs::to_args`, which turns listen endpoints into connects (for the
    /// children of this process); a resumed run must listen where the killed one did.
    pub(crate) fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "--transport".to_string(),
            self.bus.transport.to_string(),
            "--ns".into(),
            self.bus.ns.clone(),
        ];
        let mut flag = |f: &str, v: String| {
            a.push(f.into());
            a.push(v);
        };
        for c in &self.bus.zenoh_connect {
            flag("--zenoh-connect", c.clone());
        }
        for l in &self.bus.zenoh_listen {
            flag("--zenoh-listen", l.clone());
        }
        if let Some(f) = &self.bus.zenoh_config {
            let f = std::path::absolute(f).unwrap_or_else(|_| f.clone());
            flag("--zenoh-config", f.display().to_string());
        }
        if let Some(n) = self.max_local_micro {
            flag("--max-local-micro", n.to_string());
        }
        if let Some(b) = &self.micro_bin {
            let b = std::path::absolute(b).unwrap_or_else(|_| b.clone());
            flag("--micro-bin", b.display().to_string());
        }
        flag("--worker-idle-exit", self.worker_idle_exit.to_string());
        flag("--max-in-flight", self.max_in_flight.to_string());
        for w in &self.worker_args {
            flag("--worker-arg", w.clone());
        }
        if self.no_spawn {
            a.push("--no-spawn".into());
        }
        a
    }

    /// Parses flags written by [`NodeArgs::to_args`].
    pub(crate) fn from_args(args: &[String]) -> Result<Self> {
        #[derive(clap::Parser)]
        struct Only {
            #[command(flatten)]
            nodes: NodeArgs,
        }
        use clap::Parser;
        Ok(
            Only::try_parse_from(std::iter::once("resume".to_string()).chain(args.iter().cloned()))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .nodes,
        )
    }

    /// The long flags of these arguments (to tell whether a command line gave any).
    pub(crate) const FLAGS: &'static [&'static str] = &[
        "--transport",
        "--ns",
        "--zenoh-connect",
        "--zenoh-listen",
        "--zenoh-config",
        "--no-spawn",
        "--max-local-micro",
        "--micro-bin",
        "--worker-idle-exit",
        "--max-in-flight",
        "--run-id",
        "--worker-arg",
    ];
}

#[derive(clap::Args)]
pub struct PoolArgs {
    #[command(flatten)]
    nodes: NodeArgs,
    #[command(flatten)]
    materials: protocol::cli::MaterialArgs,
    #[command(flatten)]
    fidelity: protocol::cli::FidelityArgs,
    /// Give up after this many seconds (answers so far are kept).
    #[arg(long, value_name = "SECS", allow_negative_numbers = true)]
    timeout: Option<f64>,
    /// Record every message of the namespace to this MCAP file (spawns `recorder record`;
    /// an existing file is refused unless --force).
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Replace an existing --record file.
    #[arg(long)]
    force: bool,
}

impl PoolArgs {
    /// Checks `--record` against the command's other files (`files`: flag and path of
    /// each input and output), before anything is started or written.
    fn check_record(&self, files: &[(&str, &Path)]) -> Result<()> {
        if let Some(r) = &self.record {
            for (flag, f) in files {
                protocol::files::distinct(flag, f, "--record", r)?;
            }
            protocol::files::fresh("--record", r, self.force)?;
            protocol::files::writable("--record", r)?;
        }
        Ok(())
    }
}

/// The table already at the output `path` (a command merges into it), or none when the
/// file does not exist yet; refuses a file that is not a closure table this build reads
/// (a write would destroy it) and an output that cannot be written.
pub(crate) fn table_at_output(path: &Path) -> Result<Option<ClosureTable>> {
    if std::fs::symlink_metadata(path).is_err() {
        protocol::files::writable("-o", path)?;
        return Ok(None);
    }
    let t = ClosureTable::load(path).with_context(|| {
        format!(
            "-o {}: the file exists and is not a closure table this build reads; it is left as it is (choose another output)",
            path.display()
        )
    })?;
    protocol::files::writable("-o", path)?;
    Ok(Some(t))
}

/// [`table_at_output`] for a pair: an empty table of it when there is none, and a table
/// of another pair refused.
pub(crate) fn existing_table(
    path: &Path,
    target: &protocol::MaterialCard,
    sediment: &protocol::SedimentCard,
) -> Result<ClosureTable> {
    let Some(t) = table_at_output(path)? else {
        return Ok(ClosureTable::new(&target.name, &sediment.name));
    };
    if t.target != target.name || t.sediment != sediment.name {
        bail!(
            "-o {}: a table of {} on {}, and this is {} on {}: merging would mix material pairs; choose another output",
            path.display(),
            t.sediment,
            t.target,
            sediment.name,
            target.name
        );
    }
    Ok(t)
}

#[derive(clap::Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pool: PoolArgs,
    /// Speeds, m/s, comma-separated.
    #[arg(long, value_name = "LIST")]
    speeds: String,
    /// Angles from the surface, degrees, comma-separated.
    #[arg(long, value_name = "LIST")]
    angles: String,
    /// Diameters, m, comma-separated.
    #[arg(long, value_name = "LIST")]
    diameters: String,
    /// Closure table to write (exactly this path).
    #[arg(short = 'o', long = "output", value_name = "TABLE")]
    output: PathBuf,
}

#[derive(clap::Args)]
pub struct RefineArgs {
    #[command(flatten)]
    pool: PoolArgs,
    /// Ledger of wall impacts: CSV with a header `speed,angle,diameter,mass` (m/s,
    /// degrees from the surface, m, kg), any column order; a run's `ledger.csv`
    /// (`speed_m_per_s,angle_deg,diameter_m,mass_kg`) is read as it is.
    #[arg(long, value_name = "FILE.csv")]
    ledger: PathBuf,
    /// Closure table to refine (created when missing; exactly this path).
    #[arg(short = 'o', long = "output", value_name = "TABLE")]
    output: PathBuf,
    /// Target relative error of the ledger's total eroded mass (`--tolerance` is the FVPM
    /// campaign's own).
    #[arg(
        long = "closure-tolerance",
        default_value_t = 0.05,
        value_name = "REL",
        allow_negative_numbers = true
    )]
    closure_tolerance: f64,
    #[command(flatten)]
    knobs: super::table::RefineKnobs,
    /// Print the outcome as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct QueryArgs {
    #[command(flatten)]
    pool: PoolArgs,
    #[command(flatten)]
    condition: protocol::cli::ConditionArgs,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: ClosureCmd) -> Result<i32> {
    match cmd {
        ClosureCmd::Sweep(a) => sweep(a),
        ClosureCmd::Query(a) => query(a),
        ClosureCmd::Lookup(a) => super::table::lookup(a),
        ClosureCmd::Show(a) => super::table::show(a),
        ClosureCmd::Import(a) => super::table::import(a),
        ClosureCmd::Study(a) => super::table::study(a),
        ClosureCmd::Refine(a) => refine(a),
    }
}

fn parse_list(flag: &str, s: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .with_context(|| format!("--{flag}: {x:?} is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.is_empty() {
        bail!("--{flag}: empty list");
    }
    Ok(v)
}

/// A `recorder record` child, stopped (and its file finished) on drop.
pub(crate) struct RecorderChild(Child, std::path::PathBuf);

impl RecorderChild {
    /// Starts one when `--record` was given.
    fn start_if_asked(a: &PoolArgs) -> Result<Option<Self>> {
        a.record
            .as_ref()
            .map(|f| Self::start(&a.nodes.bus, f))
            .transpose()
    }

    /// Starts `recorder record -o out`, replacing `out`: the caller has checked it
    /// (`protocol::files`) with every other flag before anything is written.
    pub(crate) fn start(bus: &BusArgs, out: &Path) -> Result<Self> {
        let exe = std::env::current_exe()?.with_file_name("recorder");
        let _ = std::fs::remove_file(out);
        let child = Command::new(&exe)
            .arg("record")
            .args(bus.to_args())
            .arg("--exit-with-parent")
            .arg("--force")
            .arg("-o")
            .arg(out)
            .stdin(Stdio::null())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        let mut rc = RecorderChild(child, out.to_path_buf());
        let t0 = Instant::now();
        while !out.exists() {
            if let Some(s) = rc.0.try_wait()? {
                bail!("recorder exited early: {s}");
            }
            if t0.elapsed() > Duration::from_secs(20) {
                bail!("recorder did not start within 20 s");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // Let its subscriptions reach the other peers before traffic starts.
        std::thread::sleep(Duration::from_millis(500));
        Ok(rc)
    }
}

impl Drop for RecorderChild {
    fn drop(&mut self) {
        if let Ok(Some(status)) = self.0.try_wait() {
            // Killed or crashed during the run: the run's results stand; the file holds
            // what the recorder had flushed, in chunks a reader can recover.
            eprintln!(
                "macro-node: the recorder exited before the end of the run ({status}): {} holds what it had written; `recorder recover {} -o FIXED.mcap` rewrites it readable",
                self.1.display(),
                self.1.display()
            );
            return;
        }
        let pid = nix::unistd::Pid::from_raw(self.0.id() as i32);
        // Give late messages time to arrive, then ask for a clean finish.
        std::thread::sleep(Duration::from_millis(500));
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

pub(crate) fn dispatcher(
    a: &NodeArgs,
    prefix: &str,
) -> Result<(Dispatcher, String, Arc<AtomicBool>)> {
    let run_id = match &a.run_id {
        Some(r) => r.clone(),
        None => format!("{prefix}-{:08x}", protocol::envelope::random_u64() as u32),
    };
    protocol::topics::check_name("run id", &run_id)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    let transport = protocol::transport::open(&a.bus.client_config(&format!("macro-{run_id}")))
        .with_context(|| format!("opening the {} transport", a.bus.transport))?;
    let pool = if a.no_spawn {
        None
    } else {
        let micro_bin = match &a.micro_bin {
            Some(p) => p.clone(),
            None => WorkerPool::sibling_binary().context(
                "no micro-node executable next to macro-node; pass --micro-bin or --no-spawn",
            )?,
        };
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        Some(WorkerPool::new(PoolOptions {
            max_local: a.max_local_micro.unwrap_or(cores).max(1),
            micro_bin,
            bus_args: a.bus.to_args(),
            idle_exit: a.worker_idle_exit,
            id_prefix: run_id.clone(),
            extra_args: a.worker_args.clone(),
        }))
    };
    if a.max_in_flight == 0 {
        bail!("--max-in-flight 0: must be at least 1");
    }
    let opts = DispatchOptions {
        max_in_flight: a.max_in_flight,
        // A query says it itself, sooner, and gives up (NODE_WAIT).
        warn_alone_after: if prefix == "query" {
            None
        } else {
            DispatchOptions::default().warn_alone_after
        },
        ..DispatchOptions::default()
    };
    let d = Dispatcher::new(transport, a.bus.topics()?, &run_id, opts, pool)?;
    Ok((d, run_id, stop))
}

struct Bar(ProgressBar);

impl Progress for Bar {
    fn update(&mut self, done: usize, total: usize, nodes: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
        self.0.set_message(format!("{nodes} micro-node(s)"));
    }
}

fn timeout(a: &PoolArgs) -> Result<Option<Duration>> {
    a.timeout
        .map(|t| {
            if t.is_finite() && t > 0.0 {
                Ok(Duration::from_secs_f64(t))
            } else {
                bail!("--timeout {t}: must be > 0 seconds")
            }
        })
        .transpose()
}

fn sweep(a: SweepArgs) -> Result<i32> {
    let grid = Grid {
        speeds: parse_list("speeds", &a.speeds)?,
        angles: parse_list("angles", &a.angles)?,
        diameters: parse_list("diameters", &a.diameters)?,
    };
    for c in grid.conditions() {
        c.validate().context("invalid grid point")?;
    }
    let (target, sediment) = a.pool.materials.cards()?;
    let fid = a.pool.fidelity.fidelity()?;
    let limit = timeout(&a.pool)?;
    a.pool.check_record(&[("-o", &a.output)])?;
    let base = existing_table(&a.output, &target, &sediment)?;
    let before = base.samples.len();
    let recorder = RecorderChild::start_if_asked(&a.pool)?;
    let (mut d, run_id, stop) = dispatcher(&a.pool.nodes, "sweep")?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{spinner} sweep [{bar:40}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut prog = Bar(bar);
    let outcome = run_sweep(
        &mut d, &grid, &target, &sediment, fid, base, &a.output, &stop, limit, &mut prog,
    )
    .with_context(|| format!("sweep {run_id}"))?;
    prog.0.finish_and_clear();
    d.shutdown();
    let stats = d.stats().clone();
    drop(d);
    drop(recorder);
    let kept = if outcome.written {
        format!(
            "{} sample(s) merged into {} ({} before, {} in all; {} duplicate(s) kept as they were)",
            outcome.merged,
            a.output.display(),
            before,
            outcome.table.samples.len(),
            outcome.duplicates
        )
    } else if before > 0 {
        format!(
            "nothing merged: {} left as it was ({before} sample(s); {} duplicate(s))",
            a.output.display(),
            outcome.duplicates
        )
    } else {
        format!(
            "no sample: nothing written to {} ({} duplicate(s))",
            a.output.display(),
            outcome.duplicates
        )
    };
    println!(
        "sweep {run_id}: {kept} in {:.2} s; {} failure(s), {} unanswered; {} re-assignment(s), {} re-send(s), {} ignored response(s)",
        outcome.wall_time,
        outcome.failures.len(),
        outcome.unanswered,
        stats.reassignments,
        stats.resends,
        stats.ignored_responses
    );
    let by: Vec<String> = outcome
        .served_by
        .iter()
        .map(|(n, k)| format!("{n} {k}"))
        .collect();
    let joins: Vec<String> = outcome
        .joins
        .iter()
        .map(|(n, t)| format!("{n} at {:.1} ms", 1e3 * t))
        .collect();
    println!(
        "served by: {}; micro-nodes known: {}; peak memory {}",
        if by.is_empty() {
            "none".into()
        } else {
            by.join(", ")
        },
        if joins.is_empty() {
            "none".into()
        } else {
            joins.join(", ")
        },
        match peak_resident_bytes() {
            Some(b) => format!("{:.1} MiB", b as f64 / (1u64 << 20) as f64),
            None => "unknown".into(),
        }
    );
    for f in &outcome.failures {
        if let Some(e) = &f.failure {
            eprintln!("  {}: {e}", f.condition);
        }
    }
    Ok(if outcome.failures.is_empty() && outcome.unanswered == 0 {
        0
    } else {
        1
    })
}

/// This process's peak resident memory (Linux `VmHWM`), bytes; `None` elsewhere.
fn peak_resident_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// How long a query waits for a first micro-node to appear (once one serves, it waits for
/// the answer, however long the campaign; `--timeout` bounds both).
const NODE_WAIT: Duration = Duration::from_secs(30);

fn query(a: QueryArgs) -> Result<i32> {
    let (target, sediment) = a.pool.materials.cards()?;
    let c = a
        .condition
        .condition()
        .context("invalid impact condition")?;
    let fid = a.pool.fidelity.fidelity()?;
    let limit = timeout(&a.pool)?.unwrap_or(Duration::from_secs(3600 * 24 * 365));
    let recorder = RecorderChild::start_if_asked(&a.pool)?;
    let (mut d, _run, stop) = dispatcher(&a.pool.nodes, "query")?;
    d.submit(c, &target, &sediment, fid);
    let t0 = Instant::now();
    let mut answer = None;
    let (mut told, mut seen) = (false, false);
    let bus = &a.pool.nodes.bus;
    let hint = if a.pool.nodes.no_spawn {
        " (--no-spawn: launch `micro-node serve` on this namespace)"
    } else {
        ""
    };
    while answer.is_none()
        && !stop.load(std::sync::atomic::Ordering::Relaxed)
        && t0.elapsed() < limit
    {
        answer = d.poll(Duration::from_millis(200))?.into_iter().next();
        seen |= d.nodes_alive() > 0;
        if !seen && !told && t0.elapsed() > Duration::from_secs(2) {
            eprintln!(
                "macro-node: waiting for a micro-node on namespace {:?} over {}: none has announced itself{hint}; giving up after {} s without one",
                bus.ns,
                bus.transport,
                NODE_WAIT.as_secs()
            );
            told = true;
        }
        if !seen && t0.elapsed() > NODE_WAIT {
            d.shutdown();
            bail!(
                "no micro-node appeared on namespace {:?} over {} within {} s{hint}",
                bus.ns,
                bus.transport,
                NODE_WAIT.as_secs()
            );
        }
    }
    d.shutdown();
    drop(d);
    drop(recorder);
    let Some(r) = answer else {
        bail!(
            "no answer (stopped or timed out after {:.1} s)",
            t0.elapsed().as_secs_f64()
        )
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else if let Some(f) = &r.failure {
        eprintln!("macro-node: {f}");
    } else {
        println!(
            "{} from {}: restitution normal {:.4}, tangential {:.4}, erosion rate {:.4e} kg/kg",
            r.condition, r.node_id, r.restitution_normal, r.restitution_tangential, r.erosion_rate
        );
    }
    Ok(if r.failure.is_some() { 3 } else { 0 })
}

/// Reads a ledger CSV (`speed,angle,diameter,mass`, header first, any column order).
fn read_ledger(path: &Path) -> Result<Vec<closure::refine::Impact>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        bail!("{}: empty ledger", path.display());
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    // A ledger written for refinement, or the `ledger.csv` of a run (unit-suffixed
    // columns).
    let col = |name: &str, unit: &str| {
        let suffixed = format!("{name}_{unit}");
        cols.iter()
            .position(|c| *c == name || *c == suffixed)
            .with_context(|| {
                format!(
                    "{}: header {header:?} has no column {name:?} (nor {suffixed:?})",
                    path.display()
                )
            })
    };
    let (iv, ia, id, im) = (
        col("speed", "m_per_s")?,
        col("angle", "deg")?,
        col("diameter", "m")?,
        col("mass", "kg")?,
    );
    let mut out = Vec::new();
    for (n, line) in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize, name: &str| -> Result<f64> {
            let s = f
                .get(i)
                .with_context(|| format!("{}:{}: no {name} column", path.display(), n + 1))?;
            s.parse::<f64>().with_context(|| {
                format!("{}:{}: {name} {s:?} is not a number", path.display(), n + 1)
            })
        };
        let condition = protocol::ImpactCondition {
            speed: num(iv, "speed")?,
            angle: num(ia, "angle")?,
            diameter: num(id, "diameter")?,
        };
        condition
            .validate()
            .with_context(|| format!("{}:{}", path.display(), n + 1))?;
        let mass = num(im, "mass")?;
        if !(mass.is_finite() && mass > 0.0) {
            bail!(
                "{}:{}: mass {mass}: must be finite and > 0 kg",
                path.display(),
                n + 1
            );
        }
        out.push(closure::refine::Impact { condition, mass });
    }
    if out.is_empty() {
        bail!("{}: no impacts after the header", path.display());
    }
    Ok(out)
}

fn refine(a: RefineArgs) -> Result<i32> {
    use closure::refine::{Lattice, Refiner};
    use macro_node::refine::StopReason;
    let options = a.knobs.options(
        "--closure-tolerance",
        a.closure_tolerance,
        default_batch(&a.pool.nodes),
    )?;
    let impacts = read_ledger(&a.ledger)?;
    let (target, sediment) = a.pool.materials.cards()?;
    let fid = a.pool.fidelity.fidelity()?;
    protocol::files::distinct("--ledger", &a.ledger, "-o", &a.output)?;
    a.pool
        .check_record(&[("-o", &a.output), ("--ledger", &a.ledger)])?;
    let mut table: ClosureTable = existing_table(&a.output, &target, &sediment)?;
    let limit = timeout(&a.pool)?;
    let lattice = Lattice::covering(&impacts, a.knobs.min_sample_speed, [5, 7, 5])?;
    let refiner = Refiner::new(lattice, options);
    let recorder = RecorderChild::start_if_asked(&a.pool)?;
    let bar = ProgressBar::new(options.budget as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} refine [{bar:40}] {pos}/{len} runs {msg} ({elapsed})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let (outcome, run_id, _) = refine_over_pool(
        &a.pool.nodes,
        "refine",
        &refiner,
        &mut table,
        &impacts,
        (target, sediment, fid),
        limit,
        &a.output,
        None,
        &mut |t, e| {
            bar.set_position(t.samples.len() as u64);
            if let Some(e) = e {
                bar.set_message(format!("estimated error {:.2} %", 100.0 * e.relative_error));
            }
        },
    )?;
    bar.finish_and_clear();
    table.save(&a.output)?;
    drop(recorder);
    if a.json {
        let mut v = serde_json::to_value(&outcome)?;
        v["table"] = a.output.display().to_string().into();
        v["samples"] = table.samples.len().into();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let est = outcome.estimate;
        println!(
            "refine {run_id}: {:?} after {} run(s) ({} merged, {} failed, {} abandoned); table {} has {} sample(s)",
            outcome.stopped,
            outcome.runs,
            outcome.merged,
            outcome.failures,
            outcome.abandoned,
            a.output.display(),
            table.samples.len()
        );
        if let Some(e) = est {
            println!(
                "  {} impacts: eroded mass {:.4e} kg ± {:.2} % (estimated); {} extrapolated, {} not covered",
                impacts.len(),
                e.eroded_mass,
                100.0 * e.relative_error,
                e.counts.extrapolated,
                e.counts.uncovered
            );
        }
    }
    Ok(if outcome.stopped == StopReason::Tolerance {
        0
    } else {
        1
    })
}

/// Requests in flight by default: 4 per local micro-node allowed (cores when unset).
pub(crate) fn default_batch(nodes: &NodeArgs) -> usize {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    4 * nodes.max_local_micro.unwrap_or(cores).max(1)
}

/// What a killed adaptive run needs to resume its refinement: the table and the
/// driver's state after the last merge (a whole round), for the run of `key`.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct RefineCheckpoint {
    /// Format of this file.
    pub format: u32,
    /// The run it belongs to (scene, seed, sediments, the first pass's ledger).
    pub key: u64,
    /// The table after the last merge.
    pub table: closure::table::ClosureTable,
    /// The driver's counters then.
    pub state: macro_node::refine::DriveState,
    /// The refinement's settings (a resume plans with these, whatever its flags or
    /// cores would choose now).
    pub options: closure::refine::RefineOptions,
    /// Set once the refinement has ended: how, and its run id (a run killed after it,
    /// in its last pass, does not refine again).
    pub done: Option<(macro_node::refine::DriveOutcome, String)>,
}

impl RefineCheckpoint {
    pub(crate) const FORMAT: u32 = 1;

    /// Writes it through a temporary file and a rename (a kill mid-write leaves the
    /// previous one whole).
    pub(crate) fn save(&self, path: &Path) -> Result<(), macro_node::refine::RefineError> {
        let io = |e: std::io::Error| {
            macro_node::refine::RefineError::Table(closure::table::TableError::Io {
                path: path.display().to_string(),
                cause: e,
            })
        };
        let bytes = serde_json::to_vec(self).map_err(|e| io(std::io::Error::other(e)))?;
        protocol::files::replace_atomically(path, &path.with_extension("tmp"), &bytes).map_err(io)
    }

    /// The checkpoint at `path` if there is one for the run of `key`; one of another run
    /// or one that cannot be read is an error naming the file.
    pub(crate) fn load(path: &Path, key: u64) -> Result<Option<Self>> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        let c: Self = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not a refinement checkpoint", path.display()))?;
        if c.format != Self::FORMAT || c.key != key {
            bail!(
                "{}: the refinement checkpoint of another run (format {}, key {:016x}; this run's {:016x})",
                path.display(),
                c.format,
                c.key,
                key
            );
        }
        Ok(Some(c))
    }
}

/// Runs the refinement driver over the micro-node pool (answers in flight drained),
/// saving the table to `save_to` after the first merge and then at most once a second;
/// `progress` sees every merge. Returns the outcome and the run id.
#[allow(clippy::too_many_arguments)]
pub(crate) fn refine_over_pool(
    nodes: &NodeArgs,
    prefix: &str,
    refiner: &closure::refine::Refiner,
    table: &mut closure::table::ClosureTable,
    impacts: &[closure::refine::Impact],
    (target, sediment, fidelity): (
        protocol::MaterialCard,
        protocol::SedimentCard,
        protocol::Fidelity,
    ),
    limit: Option<Duration>,
    save_to: &Path,
    checkpoint: Option<(&Path, u64, Option<&macro_node::refine::DriveState>)>,
    progress: &mut dyn FnMut(&closure::table::ClosureTable, Option<&closure::refine::Estimate>),
) -> Result<(
    macro_node::refine::DriveOutcome,
    String,
    macro_node::dispatch::DispatchStats,
)> {
    use macro_node::refine::{DispatchSampler, drive};
    let (mut d, run_id, stop) = dispatcher(nodes, prefix)?;
    let resume = checkpoint.and_then(|(_, _, r)| r);
    let mut last_save: Option<Instant> = None;
    let outcome = {
        let mut sampler = DispatchSampler {
            dispatcher: &mut d,
            target,
            sediment,
            fidelity,
        };
        drive(
            refiner,
            table,
            impacts,
            &mut sampler,
            &stop,
            limit,
            true,
            resume,
            &mut |t, e, state| {
                progress(t, e);
                if let Some((path, key, _)) = checkpoint {
                    RefineCheckpoint {
                        format: RefineCheckpoint::FORMAT,
                        key,
                        table: t.clone(),
                        state: state.clone(),
                        options: refiner.options,
                        done: None,
                    }
                    .save(path)?;
                }
                if last_save.is_none_or(|l| l.elapsed() > Duration::from_secs(1)) {
                    t.save(save_to)?;
                    last_save = Some(Instant::now());
                }
                Ok(())
            },
        )
        .with_context(|| format!("refining the closure ({run_id})"))?
    };
    d.shutdown();
    Ok((outcome, run_id, d.stats().clone()))
}
