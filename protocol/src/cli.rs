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

    /// [`Self::transport_config`] for a process that comes and goes (a macro-node
    /// command, a replay): over zenoh it joins the loopback rendezvous without offering
    /// to host it ([`ZenohOptions::hosts_rendezvous`]).
    ///
    /// [`ZenohOptions::hosts_rendezvous`]: crate::transport::ZenohOptions::hosts_rendezvous
    pub fn client_config(&self, node_name: &str) -> TransportConfig {
        let mut c = self.transport_config(node_name);
        c.zenoh.hosts_rendezvous = false;
        c
    }

    /// The topics of the namespace, after checking every bus flag: an invalid namespace,
    /// zenoh flags given to the iceoryx2 transport (they would be ignored), or an
    /// endpoint zenoh cannot use.
    pub fn topics(&self) -> Result<Topics, BusError> {
        if self.transport == TransportKind::Iceoryx2 {
            let flags: Vec<&str> = [
                (!self.zenoh_connect.is_empty(), "--zenoh-connect"),
                (!self.zenoh_listen.is_empty(), "--zenoh-listen"),
                (self.zenoh_config.is_some(), "--zenoh-config"),
            ]
            .into_iter()
            .filter_map(|(given, f)| given.then_some(f))
            .collect();
            if !flags.is_empty() {
                return Err(BusError::ZenohFlags(flags.join(", ")));
            }
        }
        for (flag, e) in self
            .zenoh_connect
            .iter()
            .map(|e| ("--zenoh-connect", e))
            .chain(self.zenoh_listen.iter().map(|e| ("--zenoh-listen", e)))
        {
            check_endpoint(e).map_err(|reason| BusError::Endpoint {
                flag,
                endpoint: e.clone(),
                reason,
            })?;
        }
        Ok(Topics::new(&self.ns)?)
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

/// A bus flag the transport cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BusError {
    /// An invalid namespace.
    #[error("--ns: {0}")]
    Name(#[from] NameError),
    /// zenoh flags with the iceoryx2 transport.
    #[error(
        "{0}: zenoh flags, but the transport is iceoryx2 (shared memory, one host): add --transport zenoh, or drop them"
    )]
    ZenohFlags(String),
    /// An endpoint zenoh cannot use.
    #[error("{flag} {endpoint:?}: {reason}")]
    Endpoint {
        /// The flag.
        flag: &'static str,
        /// The endpoint as given.
        endpoint: String,
        /// Why.
        reason: String,
    },
}

/// Checks a zenoh endpoint `PROTO/ADDRESS` (tcp, udp, tls, quic, ws: `HOST:PORT`; a
/// dotted-number host must be an IPv4 address).
pub fn check_endpoint(e: &str) -> Result<(), String> {
    let Some((proto, rest)) = e.split_once('/') else {
        return Err("expected PROTOCOL/ADDRESS, e.g. tcp/10.0.0.5:7447".into());
    };
    let addr = rest.split('#').next().unwrap_or(rest);
    match proto {
        "tcp" | "udp" | "tls" | "quic" | "ws" => {
            let Some((host, port)) = addr.rsplit_once(':') else {
                return Err(format!("{addr:?}: expected HOST:PORT"));
            };
            if port.parse::<u16>().is_err() {
                return Err(format!("port {port:?}: expected 0–65535"));
            }
            let host = host.trim_start_matches('[').trim_end_matches(']');
            if host.is_empty() {
                return Err("no host".into());
            }
            if host.chars().all(|c| c.is_ascii_digit() || c == '.')
                && host.parse::<std::net::Ipv4Addr>().is_err()
            {
                return Err(format!("{host:?} is not an IPv4 address"));
            }
            if host.contains(':') && host.parse::<std::net::Ipv6Addr>().is_err() {
                return Err(format!("{host:?} is not an IPv6 address"));
            }
            Ok(())
        }
        "unixsock-stream" | "unixpipe" | "serial" | "vsock" => Ok(()),
        p => Err(format!(
            "protocol {p:?}: expected tcp, udp, tls, quic, ws, unixsock-stream"
        )),
    }
}

/// Default log filter of the binaries: warnings, without zenoh's expected noise (the
/// loopback rendezvous port refusing a second listener, a process meeting itself).
pub const DEFAULT_LOG_FILTER: &str =
    "warn,zenoh::net::runtime::orchestrator=error,zenoh_transport::unicast=off";

/// Installs the binaries' logger on stderr: `RUST_LOG` if set, else `default_filter`,
/// with colour only on a terminal, and without the one error zenoh 1.10 logs while this
/// process closes its own session ([`ZenohCloseNoise`]).
pub fn init_logging(default_filter: &str) {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| default_filter.into());
    let fmt = tracing_subscriber::fmt::layer()
        .with_ansi(stderr_is_terminal())
        .with_writer(std::io::stderr);
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(tracing_subscriber::Layer::with_filter(fmt, ZenohCloseNoise))
        .try_init();
}

/// Drops exactly one zenoh 1.10 log line, and only once this process has begun closing a
/// zenoh session: `ERROR zenoh::api::session: Received Data for unknown key_expr: Remote
/// resource N not found`. Measured cause (stop 23): while our session closes, its links
/// to the peers go down and the routing tables hand the session the withdrawal of each
/// peer's presence token, keyed on a resource the closing session has already forgotten
/// — one line per peer, 20 ms into the close, after all work is done. Nothing is lost
/// (the tokens are of peers this process is leaving). The same text at any other time
/// is logged.
#[derive(Debug, Clone, Copy)]
pub struct ZenohCloseNoise;

impl ZenohCloseNoise {
    /// Whether an event with this target and message is the close noise.
    pub fn is_noise(target: &str, message: &str) -> bool {
        target == "zenoh::api::session"
            && message.starts_with("Received Data for unknown key_expr: Remote resource ")
            && crate::transport::zenoh_session_closing()
    }
}

impl<S> tracing_subscriber::layer::Filter<S> for ZenohCloseNoise {
    fn enabled(
        &self,
        _meta: &tracing::Metadata<'_>,
        _cx: &tracing_subscriber::layer::Context<'_, S>,
    ) -> bool {
        true
    }

    fn event_enabled(
        &self,
        event: &tracing::Event<'_>,
        _cx: &tracing_subscriber::layer::Context<'_, S>,
    ) -> bool {
        let target = event.metadata().target();
        if target != "zenoh::api::session" {
            return true;
        }
        struct Message(String);
        impl tracing::field::Visit for Message {
            fn record_debug(&mut self, f: &tracing::field::Field, v: &dyn std::fmt::Debug) {
                if f.name() == "message" {
                    self.0 = format!("{v:?}");
                }
            }
        }
        let mut m = Message(String::new());
        event.record(&mut m);
        !Self::is_noise(target, &m.0)
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        bus: BusArgs,
    }

    fn topics(args: &[&str]) -> Result<Topics, BusError> {
        let mut a = vec!["x"];
        a.extend_from_slice(args);
        Cli::parse_from(a).bus.topics()
    }

    #[test]
    fn bus_flags_the_transport_would_ignore_or_cannot_use_are_refused() {
        assert!(topics(&[]).is_ok());
        assert!(
            topics(&[
                "--transport",
                "zenoh",
                "--zenoh-connect",
                "tcp/10.0.0.5:7447"
            ])
            .is_ok()
        );
        assert!(topics(&["--transport", "zenoh", "--zenoh-listen", "tcp/[::]:7448"]).is_ok());
        let e = topics(&["--zenoh-connect", "tcp/10.0.0.5:7447"]).unwrap_err();
        assert!(e.to_string().contains("the transport is iceoryx2"), "{e}");
        for (ep, needle) in [
            ("tcp/999.1.1.1:7447", "not an IPv4 address"),
            ("tcp/10.0.0.5", "HOST:PORT"),
            ("tcp/10.0.0.5:99999", "port"),
            ("10.0.0.5:7447", "PROTOCOL/ADDRESS"),
            ("mqtt/h:1", "protocol \"mqtt\""),
        ] {
            let e = topics(&["--transport", "zenoh", "--zenoh-connect", ep]).unwrap_err();
            assert!(e.to_string().contains(needle), "{ep}: {e}");
        }
        assert!(matches!(topics(&["--ns", "a/b"]), Err(BusError::Name(_))));
    }
}
