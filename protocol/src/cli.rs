//! Command-line flags every node shares: the transport, the namespace and the zenoh
//! endpoints. Parsed with clap, turned into a [`TransportConfig`].

use std::path::PathBuf;

use crate::topics::{NameError, Topics};
use crate::transport::{TransportConfig, TransportKind};

/// Bus flags (`--transport`, `--ns`, `--zenoh-connect`, `--zenoh-listen`, `--zenoh-config`).
#[derive(Debug, Clone, clap::Args)]
pub struct BusArgs {
    /// Transport: iceoryx2 (shared memory, one host) or zenoh (network).
    #[arg(long, default_value = "iceoryx2", value_parser = parse_kind)]
    pub transport: TransportKind,
    /// Namespace that keeps runs sharing a bus apart.
    #[arg(long, default_value = "default")]
    pub ns: String,
    /// zenoh endpoint to connect to, e.g. tcp/10.0.0.5:7447 (repeatable).
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7448 (repeatable).
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// zenoh JSON5 configuration file used as the base configuration.
    #[arg(long = "zenoh-config", value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

fn parse_kind(s: &str) -> Result<TransportKind, String> {
    s.parse()
}

impl BusArgs {
    /// The transport configuration for a process called `node_name`.
    pub fn transport_config(&self, node_name: &str) -> TransportConfig {
        let mut c = TransportConfig::new(self.transport, node_name);
        c.zenoh.connect = self.zenoh_connect.clone();
        c.zenoh.listen = self.zenoh_listen.clone();
        c.zenoh.config_file = self.zenoh_config.clone();
        c
    }

    /// The topics of the namespace (fails on an invalid namespace).
    pub fn topics(&self) -> Result<Topics, NameError> {
        Topics::new(&self.ns)
    }

    /// The same flags as arguments, to pass on to a child process on this host. A child
    /// cannot listen where its parent does: it connects to the parent's listen endpoints
    /// instead (unspecified addresses replaced by loopback), plus the parent's connects.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec![
            "--transport".into(),
            self.transport.to_string(),
            "--ns".into(),
            self.ns.clone(),
        ];
        let from_listen = self.zenoh_listen.iter().map(|l| {
            l.replace("0.0.0.0", "127.0.0.1")
                .replace("[::]", "127.0.0.1")
        });
        for c in self.zenoh_connect.iter().cloned().chain(from_listen) {
            a.push("--zenoh-connect".into());
            a.push(c.clone());
        }
        if let Some(f) = &self.zenoh_config {
            a.push("--zenoh-config".into());
            a.push(f.display().to_string());
        }
        a
    }
}

/// Default log filter of the binaries: warnings, without zenoh's expected noise (the
/// loopback rendezvous port refusing a second listener, a process meeting itself).
pub const DEFAULT_LOG_FILTER: &str =
    "warn,zenoh::net::runtime::orchestrator=error,zenoh_transport::unicast=off";

/// A flag value the CLI cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgError {
    /// `--fidelity` names no fidelity.
    #[error("unknown fidelity {0:?}: use correlation or fvpm")]
    Fidelity(String),
    /// `--target` names no built-in card.
    #[error("unknown target card {0:?} (built in: {list})", list = crate::cards::BUILTIN_TARGETS.join(", "))]
    Target(String),
    /// `--sediment` names no built-in card.
    #[error("unknown sediment card {0:?} (built in: {list})", list = crate::cards::BUILTIN_SEDIMENTS.join(", "))]
    Sediment(String),
}

/// How a closure is computed (`--fidelity` and the FVPM knobs).
#[derive(Debug, Clone, clap::Args)]
pub struct FidelityArgs {
    /// Fidelity: correlation or fvpm.
    #[arg(long, default_value = "correlation")]
    pub fidelity: String,
    /// FVPM: solid particles per sediment diameter.
    #[arg(long, default_value_t = 16)]
    pub resolution: u32,
    /// FVPM: maximum impacts per campaign.
    #[arg(long, default_value_t = 200)]
    pub impacts: u32,
    /// FVPM: requested relative error of the erosion rate.
    #[arg(long, default_value_t = 0.05)]
    pub tolerance: f64,
    /// FVPM: seed of the impact-point stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl FidelityArgs {
    /// The fidelity these flags name.
    pub fn fidelity(&self) -> Result<crate::Fidelity, ArgError> {
        match self.fidelity.as_str() {
            "correlation" => Ok(crate::Fidelity::Correlation),
            "fvpm" => Ok(crate::Fidelity::Fvpm {
                resolution: self.resolution,
                max_impacts: self.impacts,
                tolerance: self.tolerance,
                seed: self.seed,
            }),
            other => Err(ArgError::Fidelity(other.to_string())),
        }
    }
}

/// The material pair (`--target`, `--sediment`).
#[derive(Debug, Clone, clap::Args)]
pub struct MaterialArgs {
    /// Target material card.
    #[arg(long, default_value = "copper-c1020")]
    pub target: String,
    /// Sediment material card.
    #[arg(long, default_value = "silica")]
    pub sediment: String,
}

impl MaterialArgs {
    /// The built-in cards these flags name.
    pub fn cards(&self) -> Result<(crate::MaterialCard, crate::SedimentCard), ArgError> {
        let t = crate::MaterialCard::builtin(&self.target)
            .ok_or_else(|| ArgError::Target(self.target.clone()))?;
        let s = crate::SedimentCard::builtin(&self.sediment)
            .ok_or_else(|| ArgError::Sediment(self.sediment.clone()))?;
        Ok((t, s))
    }
}

/// One impact condition (`--speed`, `--angle`, `--diameter`).
#[derive(Debug, Clone, clap::Args)]
pub struct ConditionArgs {
    /// Impact speed, m/s.
    #[arg(long, allow_negative_numbers = true)]
    pub speed: f64,
    /// Impact angle from the surface, degrees (90 = normal incidence).
    #[arg(long, allow_negative_numbers = true)]
    pub angle: f64,
    /// Sediment diameter, m.
    #[arg(long, allow_negative_numbers = true)]
    pub diameter: f64,
}

impl ConditionArgs {
    /// The condition, validated.
    pub fn condition(&self) -> Result<crate::ImpactCondition, crate::ValidationError> {
        let c = crate::ImpactCondition {
            speed: self.speed,
            angle: self.angle,
            diameter: self.diameter,
        };
        c.validate()?;
        Ok(c)
    }
}

/// Makes a write to a closed standard output (`| head -1`) end the process quietly with
/// status 141 (128 + SIGPIPE, what a shell shows for a command killed by a closed pipe)
/// instead of a panic message; every other panic is reported as before. (SIGPIPE itself
/// stays ignored: the transports' sockets must see EPIPE as an error, not die of it.)
pub fn quiet_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Whether standard error is a terminal (log colours only there, never in a file).
pub fn stderr_is_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}
