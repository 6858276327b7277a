//! `macro-node closure lookup|show|import|study`: the table's user-facing commands.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use closure::interp::{Extrapolation, Interpolator};
use closure::refine::RefineOptions;
use closure::table::ClosureTable;
use macro_node::study::{self, StudyReport, TruthKind};

#[derive(clap::Args)]
pub struct LookupArgs {
    /// Closure table (JSON).
    table: PathBuf,
    #[command(flatten)]
    condition: protocol::cli::ConditionArgs,
    /// Extrapolation policy outside the sampled box: power-law, clamp or refuse.
    #[arg(long, default_value = "power-law", value_name = "POLICY")]
    extrapolation: Extrapolation,
    /// Relative error under which an answer is covered.
    #[arg(
        long,
        default_value_t = 0.05,
        value_name = "REL",
        allow_negative_numbers = true
    )]
    tolerance: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// Closure table (JSON).
    table: PathBuf,
    /// Relative error under which a sample's neighbourhood counts as covered.
    #[arg(
        long,
        default_value_t = 0.05,
        value_name = "REL",
        allow_negative_numbers = true
    )]
    tolerance: f64,
    /// Plot file (default: beside the table, `<table stem>.erosion-angle.svg`).
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
pub struct ImportArgs {
    /// MCAP recording (from `recorder record` or `--record`).
    recording: PathBuf,
    /// Closure table to write; samples are merged into it when it exists.
    #[arg(short = 'o', long = "output", value_name = "TABLE")]
    output: PathBuf,
}

#[derive(clap::Args)]
pub struct StudyArgs {
    /// Ground truth: correlation or synthetic-peak.
    #[arg(long, value_name = "TRUTH")]
    truth: TruthKind,
    /// Tolerance on the relative error of the total eroded mass.
    #[arg(
        long,
        default_value_t = 0.05,
        value_name = "REL",
        allow_negative_numbers = true
    )]
    tolerance: f64,
    /// Impacts per ledger.
    #[arg(long, default_value_t = 20_000, value_name = "N")]
    impacts: usize,
    /// Repeated trials (other impact samples) for the bound rate.
    #[arg(long, default_value_t = 20, value_name = "N")]
    trials: usize,
    /// Seed of the first trial's impacts.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    knobs: RefineKnobs,
    /// Skip the uniform-grid search (bound rate only).
    #[arg(long = "no-uniform")]
    no_uniform: bool,
    /// Write the first trial's adaptive table here.
    #[arg(long = "table-out", value_name = "TABLE")]
    table_out: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// The refinement's knobs, shared by `closure study` and `closure refine`.
#[derive(clap::Args)]
pub struct RefineKnobs {
    /// Speeds below this are served by the fitted power law, not sampled, m/s (default:
    /// 2 m/s in the study; the slowest impact of the ledger in `refine`).
    #[arg(
        long = "min-sample-speed",
        value_name = "M/S",
        allow_negative_numbers = true
    )]
    pub min_sample_speed: Option<f64>,
    /// Micro runs at most.
    #[arg(long, default_value_t = 500, value_name = "N")]
    pub budget: usize,
    /// Samples requested per planning step (default: 4; in `refine`, 4 per local
    /// micro-node allowed).
    #[arg(long, value_name = "N")]
    pub batch: Option<usize>,
    /// Exponent p of the micro-run cost model (v_max / v)^p.
    #[arg(
        long = "cost-exponent",
        default_value_t = 1.0,
        value_name = "P",
        allow_negative_numbers = true
    )]
    pub cost_exponent: f64,
    /// When answers are merged and the next samples planned: `rounds` (a batch at a time,
    /// merged in request order: reproducible whoever answers first) or `arrival` (each
    /// answer at once: every node kept busy, the samples depend on arrival order).
    #[arg(long, default_value = "rounds", value_name = "ORDER")]
    pub merge: closure::refine::MergeOrder,
}

impl RefineKnobs {
    /// The refinement options at `tolerance`, validated.
    pub fn options(
        &self,
        flag: &str,
        tolerance: f64,
        default_batch: usize,
    ) -> Result<RefineOptions> {
        check_tolerance(flag, tolerance)?;
        if let Some(v) = self.min_sample_speed
            && !(v.is_finite() && v > 0.0)
        {
            bail!("--min-sample-speed {v}: must be > 0 m/s");
        }
        if !(self.cost_exponent.is_finite() && self.cost_exponent >= 0.0) {
            bail!("--cost-exponent {}: must be >= 0", self.cost_exponent);
        }
        if self.budget == 0 {
            bail!("--budget 0: at least one micro run");
        }
        if self.batch == Some(0) {
            bail!("--batch 0: at least one sample per planning step");
        }
        Ok(RefineOptions {
            tolerance,
            budget: self.budget,
            batch: self.batch.unwrap_or(default_batch).max(1),
            cost_exponent: self.cost_exponent,
            merge: self.merge,
            ..RefineOptions::default()
        })
    }
}

fn load(p: &Path) -> Result<(ClosureTable, Interpolator)> {
    let t = ClosureTable::load(p)?;
    let i = Interpolator::new(&t).with_context(|| p.display().to_string())?;
    Ok((t, i))
}

pub fn check_tolerance(flag: &str, t: f64) -> Result<()> {
    if !(t.is_finite() && t > 0.0) {
        bail!("{flag} {t}: must be a finite number > 0");
    }
    Ok(())
}

pub fn lookup(a: LookupArgs) -> Result<i32> {
    check_tolerance("--tolerance", a.tolerance)?;
    let c = a
        .condition
        .condition()
        .context("invalid impact condition")?;
    let (_, interp) = load(&a.table)?;
    let ans = interp
        .lookup(&c, a.extrapolation, a.tolerance)
        .context("lookup")?;
    if a.json {
        let mut v = serde_json::to_value(ans)?;
        v["speed"] = c.speed.into();
        v["angle"] = c.angle.into();
        v["diameter"] = c.diameter.into();
        v["extrapolation_policy"] = a.extrapolation.to_string().into();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{:.4} m/s, {:.3}°, {:.4e} m: erosion rate {:.4e} ± {:.2e} kg/kg (stat {:.2e}, interpolation {:.2e}), speed exponent {:.3} ± {:.3}",
            c.speed,
            c.angle,
            c.diameter,
            ans.erosion_rate,
            ans.erosion_rate_stderr,
            ans.erosion_rate_stat_stderr,
            ans.erosion_rate_interp_error,
            ans.speed_exponent,
            ans.speed_exponent_stderr
        );
        println!(
            "  restitution normal {:.4} ± {:.4}, tangential {:.4} ± {:.4}; {}{}",
            ans.restitution_normal,
            ans.restitution_normal_stderr,
            ans.restitution_tangential,
            ans.restitution_tangential_stderr,
            if ans.covered {
                "covered"
            } else {
                "not covered"
            },
            if ans.extrapolated {
                format!(" (extrapolated, {})", a.extrapolation)
            } else {
                String::new()
            }
        );
    }
    Ok(0)
}

pub fn import(a: ImportArgs) -> Result<i32> {
    protocol::files::distinct("RECORDING", &a.recording, "-o", &a.output)?;
    let mut table = super::closure::table_at_output(&a.output)?;
    let rec = recorder::reader::read(&a.recording)
        .with_context(|| format!("reading {}", a.recording.display()))?;
    let (mut merged, mut duplicates, mut refused, mut failed, mut other_pair, mut undecodable) =
        (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    for m in &rec.messages {
        if !m.topic.ends_with("/closure/response") {
            continue;
        }
        let r = match protocol::envelope::decode(&m.data, protocol::envelope::DEFAULT_MAX_SIZE) {
            Ok((_, protocol::Message::ClosureResponse(r))) => r,
            Ok(_) => continue,
            Err(e) => {
                tracing::warn!("{}: message {} not decodable: {e}", m.topic, m.sequence);
                undecodable += 1;
                continue;
            }
        };
        let t = table.get_or_insert_with(|| ClosureTable::new(&r.target, &r.sediment));
        if r.target != t.target || r.sediment != t.sediment {
            other_pair += 1;
            continue;
        }
        if r.failure.is_some() {
            failed += 1;
            continue;
        }
        match ClosureTable::sample_from(&r).and_then(|s| t.insert(s)) {
            Ok(true) => merged += 1,
            Ok(false) => duplicates += 1,
            Err(e) => {
                eprintln!("macro-node: request {:#x} refused: {e}", r.request_id);
                refused += 1;
            }
        }
    }
    let Some(table) = table else {
        bail!(
            "{}: no closure responses in the recording ({} messages)",
            a.recording.display(),
            rec.messages.len()
        );
    };
    // Nothing merged: the file (if any) stays as it was.
    if merged > 0 {
        table.save(&a.output)?;
    }
    let damage = rec.damage();
    if let Some(d) = &damage {
        eprintln!("macro-node: warning: {}: {d}", a.recording.display());
    }
    println!(
        "{}: {merged} sample(s) merged into {} ({} in all); {duplicates} duplicate(s), {failed} failed response(s), {refused} refused, {other_pair} of another material pair, {undecodable} undecodable{}{}",
        a.recording.display(),
        a.output.display(),
        table.samples.len(),
        match &rec.truncated {
            Some(why) => format!("; the recording is truncated ({why})"),
            None => String::new(),
        },
        if damage.is_some() {
            "; damaged chunks of the recording were skipped"
        } else {
            ""
        }
    );
    Ok(if refused + undecodable > 0 || damage.is_some() {
        1
    } else {
        0
    })
}

pub fn study(a: StudyArgs) -> Result<i32> {
    if a.impacts == 0 {
        bail!("--impacts 0: need at least one impact");
    }
    let refine = a.knobs.options("--tolerance", a.tolerance, 4)?;
    let mut o = study::default_options(a.truth, a.tolerance);
    o.impacts = a.impacts;
    if a.trials == 0 {
        bail!("--trials 0: at least one trial");
    }
    o.trials = a.trials;
    o.seed = a.seed;
    o.min_sample_speed = a.knobs.min_sample_speed.unwrap_or(o.min_sample_speed);
    o.skip_uniform = a.no_uniform;
    o.refine = refine;
    let r = study::run(&o)?;
    if let Some(p) = &a.table_out {
        let imp = study::sample_impacts(o.impacts, o.seed, o.truth.sediment.density);
        let (t, _, _, _) = study::adaptive(&o, &imp, o.seed)?;
        t.save(p)?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print_study(&r, a.no_uniform);
    }
    Ok(0)
}

fn pct(x: f64) -> String {
    if x > 10.0 {
        "> 1000 %".into()
    } else {
        format!("{:.2} %", 100.0 * x)
    }
}

/// The study's table (`no_uniform`: the uniform grids were not searched).
fn print_study(r: &StudyReport, no_uniform: bool) {
    println!(
        "closure study: truth {:?}, tolerance {} on the total eroded mass, {} impacts; sampled speeds {:.2}–{:.2} m/s (slower impacts: power-law extrapolation)",
        r.truth,
        pct(r.tolerance),
        r.impacts,
        r.sampled_speeds[0],
        r.sampled_speeds[1]
    );
    println!(
        "  {:<28} {:>6} {:>10} {:>13} {:>16}",
        "", "runs", "cost", "actual error", "estimated error"
    );
    println!(
        "  {:<28} {:>6} {:>10.1} {:>13} {:>16}",
        "adaptive",
        r.adaptive_runs,
        r.adaptive_cost,
        pct(r.adaptive_error),
        pct(r.adaptive_estimated_error)
    );
    for (name, u) in [
        ("uniform (estimated ≤ tol)", &r.uniform),
        ("uniform (oracle: actual ≤ tol)", &r.uniform_oracle),
    ] {
        match u {
            Some(u) => println!(
                "  {:<28} {:>6} {:>10.1} {:>13} {:>16}   grid {}×{}×{}",
                name,
                u.runs,
                u.cost,
                pct(u.error),
                pct(u.estimated_error),
                u.grid[0],
                u.grid[1],
                u.grid[2]
            ),
            None if no_uniform => println!("  {name:<28} not searched (--no-uniform)"),
            None => println!("  {name:<28} none up to 33 per axis"),
        }
    }
    if let Some(x) = r.run_ratio {
        println!("  adaptive / uniform runs: {x:.3}");
    }
    if let Some(x) = r.oracle_run_ratio {
        println!("  adaptive / uniform (oracle) runs: {x:.3}");
    }
    println!(
        "  estimated error ≥ actual error in {} of {} trials ({}); mean adaptive runs {:.1}; {} impacts extrapolated; {:.1} s",
        r.trials.iter().filter(|t| t.bounded).count(),
        r.trials.len(),
        pct(r.bound_rate),
        r.mean_adaptive_runs,
        r.adaptive_extrapolated,
        r.wall_time
    );
}

/// `show`: coverage summary and the erosion-rate plot.
pub fn show(a: ShowArgs) -> Result<i32> {
    check_tolerance("--tolerance", a.tolerance)?;
    let (table, interp) = load(&a.table)?;
    let summary = crate::commands::plot::summary(&table, &interp, a.tolerance);
    let plot = a.plot.clone().unwrap_or_else(|| {
        let stem = a
            .table
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "table".into());
        a.table.with_file_name(format!("{stem}.erosion-angle.svg"))
    });
    let svg = crate::commands::plot::erosion_angle_svg(&table, &interp);
    // The summary is printed even where the plot cannot be written (a read-only folder):
    // the command then names the failure and exits 1.
    let written = std::fs::write(&plot, svg)
        .map_err(|e| {
            eprintln!(
                "macro-node: writing the plot {}: {e} (see --plot)",
                plot.display()
            )
        })
        .is_ok();
    if a.json {
        let mut v = serde_json::to_value(&summary)?;
        v["plot"] = if written {
            plot.display().to_string().into()
        } else {
            serde_json::Value::Null
        };
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        crate::commands::plot::print_summary(&a.table, &summary);
        if written {
            println!("plot: {}", plot.display());
        } else {
            println!("plot: not written");
        }
    }
    Ok(if written { 0 } else { 1 })
}
