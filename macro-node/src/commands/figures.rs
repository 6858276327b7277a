//! `macro-node figures DIR... -o OUT`: the impact statistics of finished runs side by side
//! (the paper's Figs. 3–4; [`macro_node::figures`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use macro_node::figures::{RunScales, Series, fig3, fig4, read_ledger, series};
use macro_node::scene::Scene;

#[derive(clap::Args)]
pub struct FiguresArgs {
    /// Run folders of `macro-node run` (each with scene.toml, summary.json, ledger.csv).
    #[arg(required = true, value_name = "DIR")]
    runs: Vec<PathBuf>,
    /// Output folder for fig3/fig4 .png, .svg and .csv (created if missing).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    output: PathBuf,
    /// Legend label of each run, in order (default: the folder's name).
    #[arg(long = "label", value_name = "NAME")]
    labels: Vec<String>,
    /// Ring width, in jet radii r0.
    #[arg(long, default_value_t = 0.25, value_name = "W")]
    ring: f64,
}

/// The statistics of one run folder.
pub fn run_series(dir: &Path, label: String, ring: f64) -> Result<Series> {
    let scene = Scene::load(&dir.join("scene.toml"))
        .with_context(|| format!("{}: not a finished run folder", dir.display()))?;
    let summary_path = dir.join("summary.json");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&summary_path)
            .with_context(|| format!("{}: the run has not finished", summary_path.display()))?,
    )
    .with_context(|| format!("{}: not JSON", summary_path.display()))?;
    let number = |key: &str| -> Result<f64> {
        summary[key]
            .as_f64()
            .with_context(|| format!("{}: no number {key:?}", summary_path.display()))
    };
    let ledger_path = dir.join("ledger.csv");
    let text = std::fs::read_to_string(&ledger_path)
        .with_context(|| format!("reading {}", ledger_path.display()))?;
    let impacts = read_ledger(&text, &ledger_path.display().to_string())?;
    Ok(series(
        &impacts,
        RunScales {
            label,
            radius: scene.fluid.radius,
            speed: scene.fluid.speed,
            plate: scene.target.plate,
            sediment_mass: number("sediment_mass_kg")?,
            span: number("simulated_time_s")?,
        },
        ring,
    )?)
}

pub fn figures_cmd(a: FiguresArgs) -> Result<i32> {
    if !a.labels.is_empty() && a.labels.len() != a.runs.len() {
        bail!(
            "--label given {} times for {} run folders: once per folder, or not at all",
            a.labels.len(),
            a.runs.len()
        );
    }
    let runs: Vec<Series> = a
        .runs
        .iter()
        .enumerate()
        .map(|(k, dir)| {
            let label = a.labels.get(k).cloned().unwrap_or_else(|| {
                dir.file_name()
                    .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into())
            });
            run_series(dir, label, a.ring)
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    fig3(&a.output, &runs)?;
    fig4(&a.output, &runs)?;
    println!(
        "figures: fig3 and fig4 (.png, .svg, .csv) of {} run(s) in {}",
        runs.len(),
        a.output.display()
    );
    Ok(0)
}
