//! A zenoh router for the fault tests: one zenoh 1.10.2 session opened from a config
//! file (mode `router`), held until the process is killed — zenohd without its plugins,
//! so the tests can kill and restart a router where zenohd is not installed.
//!
//! `cargo run --release -p erosion-tests --bin router -- CONFIG.json5`

use std::time::Duration;

use anyhow::{Context, Result};
use protocol::transport::{ZenohOptions, ZenohTransport};

fn main() -> Result<()> {
    let config = std::env::args()
        .nth(1)
        .context("usage: router CONFIG.json5 (a zenoh config with mode \"router\")")?;
    let _session = ZenohTransport::open(&ZenohOptions {
        config_file: Some(config.clone().into()),
        ..Default::default()
    })
    .with_context(|| format!("opening the router of {config}"))?;
    println!("router up");
    loop {
        std::thread::sleep(Duration::from_secs(3600));
    }
}
