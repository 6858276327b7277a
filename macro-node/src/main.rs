//! `macro-node`: the macro-scale node. Jobs so far: `closure sweep` and `closure query`.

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

#[derive(Subcommand)]
enum Cmd {
    /// Closure-table jobs.
    #[command(subcommand)]
    Closure(commands::closure::ClosureCmd),
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| protocol::cli::DEFAULT_LOG_FILTER.into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Closure(c) => commands::closure::run(c),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("macro-node: {e:#}");
            std::process::exit(2);
        }
    }
}
