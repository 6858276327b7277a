//! `macro-node`: the macro-scale node. Jobs so far: the `closure` commands (sweep, query,
//! lookup, show, import, refine, study), `probe settling`, `run` and `figures`.

mod commands;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "macro-node",
    version,
    about = "Macro-scale erosion node: dispatches closure requests to micro-nodes"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

// Parsed once per process: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Cmd {
    /// Closure-table jobs.
    #[command(subcommand)]
    Closure(commands::closure::ClosureCmd),
    /// Single-grain probes (settling).
    #[command(subcommand)]
    Probe(commands::probe::ProbeCmd),
    /// A coupled run of a scene: sediment transport, wall impacts, erosion.
    Run(commands::run::RunArgs),
    /// The impact statistics of finished runs side by side (the paper's Figs. 3–4).
    Figures(commands::figures::FiguresArgs),
}

fn main() {
    protocol::cli::quiet_broken_pipe();
    protocol::cli::init_logging(protocol::cli::DEFAULT_LOG_FILTER);
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Closure(c) => commands::closure::run(c),
        Cmd::Probe(c) => commands::probe::run(c),
        Cmd::Run(a) => commands::run::run_cmd(a),
        Cmd::Figures(a) => commands::figures::figures_cmd(a),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("macro-node: {e:#}");
            std::process::exit(2);
        }
    }
}
