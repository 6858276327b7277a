//! `recorder`: record every message of a namespace to MCAP; inspect, recover, replay and
//! export recordings.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use protocol::cli::BusArgs;
use protocol::envelope;
use recorder::writer::{McapRecorder, now_ns};
use recorder::{export, reader};

#[derive(Parser)]
#[command(
    name = "recorder",
    version,
    about = "Records erosion bus traffic to MCAP and works with the recordings"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Record every message on every topic of the namespace until SIGINT/SIGTERM.
    Record {
        #[command(flatten)]
        bus: BusArgs,
        /// Output MCAP file (refused when it exists, unless --force).
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Replace an existing output file.
        #[arg(long)]
        force: bool,
        /// Stop, finishing the file, when the process that started it dies (SIGKILL
        /// included; Linux's parent-death signal) — what `macro-node` asks of the recorder
        /// it starts, so that none outlives a killed run.
        #[arg(long = "exit-with-parent")]
        exit_with_parent: bool,
    },
    /// Topics, counts, time span and decode errors of a recording.
    Info {
        /// MCAP file (finished or not).
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite a file whose recorder was killed into a valid, finished one.
    Recover {
        /// Damaged MCAP file.
        file: PathBuf,
        /// Output MCAP file.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
    },
    /// Re-publish a recording onto the bus, in recorded order.
    Replay {
        /// MCAP file.
        file: PathBuf,
        #[command(flatten)]
        bus: BusArgs,
        /// Speed factor on the recorded timing (2 = twice as fast).
        #[arg(long, conflicts_with = "max")]
        rate: Option<f64>,
        /// As fast as possible.
        #[arg(long)]
        max: bool,
        /// Only topics matching this key expression (`*` one level, `**` any).
        #[arg(long, value_name = "GLOB")]
        topics: Option<String>,
        /// Seconds to wait after creating the publishers, so subscribers connect.
        #[arg(long = "start-delay", default_value_t = 1.0)]
        start_delay: f64,
        /// Publish under this namespace instead of the recorded one.
        #[arg(long = "remap-ns", value_name = "NAME")]
        remap_ns: Option<String>,
    },
    /// Export a recording: JSON (a document, or a Foxglove MCAP when OUT ends in .mcap) or CSV.
    Export {
        /// MCAP file.
        file: PathBuf,
        /// Output file (json) or directory (csv).
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Format.
        #[arg(long, value_enum)]
        format: Format,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Json,
    Csv,
}

/// Exit code 1 (after a warning naming the damage) for a recording with corrupt parts,
/// which were skipped; 0 for an intact one.
fn damaged(rec: &reader::Recording) -> i32 {
    match rec.damage() {
        Some(d) => {
            eprintln!("recorder: warning: {d}");
            1
        }
        None => 0,
    }
}

/// Longest wait between two replayed messages, s: a longer recorded gap is shortened to
/// it (and counted), so a damaged or odd time stamp never stalls a replay.
const MAX_REPLAY_GAP: f64 = 10.0;

fn record(bus: BusArgs, output: PathBuf, force: bool, exit_with_parent: bool) -> Result<i32> {
    protocol::files::fresh("-o", &output, force)?;
    let topics = bus.topics()?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    if exit_with_parent {
        let parent = nix::unistd::getppid();
        nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
            .context("asking for the parent-death signal")?;
        // The parent may have died before the request took effect (an orphan's parent
        // is init or a subreaper).
        if nix::unistd::getppid() != parent || parent.as_raw() == 1 {
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
    let name = format!("recorder-{}", std::process::id());
    let transport = protocol::transport::open(&bus.transport_config(&name))
        .with_context(|| format!("opening the {} transport", bus.transport))?;
    let mut sub = transport.subscriber(&topics.all()).context("subscribing")?;
    if stop.load(std::sync::atomic::Ordering::Relaxed) {
        // Stopped while it connected (a signal, or the parent's death while a router was
        // unreachable): the output is not touched.
        eprintln!(
            "recorder: stopped before recording; {} left as it was",
            output.display()
        );
        return Ok(0);
    }
    let mut rec = McapRecorder::create(&output, topics.ns(), &bus.transport.to_string())?;
    eprintln!(
        "recorder: recording {} ({}) to {}",
        topics.all(),
        bus.transport,
        output.display()
    );
    // Receiving runs on its own thread, so that compressing and writing a chunk never
    // stalls the subscriber (whose buffer would overflow at high rates).
    let (tx, rx) = std::sync::mpsc::channel();
    let receiving = {
        let stop = stop.clone();
        std::thread::spawn(move || -> Result<(), protocol::transport::TransportError> {
            while !stop.load(Ordering::Relaxed) {
                if let Some(m) = sub.recv(Duration::from_millis(100))?
                    && tx.send((m, now_ns())).is_err()
                {
                    break;
                }
            }
            Ok(())
        })
    };
    let mut failure = None;
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok((m, t)) => {
                if let Err(e) = rec.record(&m.topic, &m.payload, t) {
                    failure = Some(anyhow::Error::from(e));
                    stop.store(true, Ordering::Relaxed);
                    break;
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => rec.maybe_flush()?,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    match receiving.join() {
        Ok(Err(e)) if failure.is_none() => {
            failure = Some(anyhow::Error::from(e).context("receiving"))
        }
        Err(_) if failure.is_none() => failure = Some(anyhow::anyhow!("receiving thread panicked")),
        _ => {}
    }
    let stats = rec.finish(0).context("finishing the MCAP file")?;
    eprintln!(
        "recorder: {} message(s) on {} topic(s), {} undecodable, {} lost, written to {}",
        stats.messages,
        stats.per_topic.len(),
        stats.decode_errors,
        stats.lost,
        output.display()
    );
    match failure {
        Some(e) => Err(e),
        None => Ok(0),
    }
}

fn info(file: PathBuf, json: bool) -> Result<i32> {
    let rec = reader::read(&file)?;
    let mut topics: BTreeMap<&str, (u64, u64, String)> = BTreeMap::new();
    let mut decode_errors = 0u64;
    for m in &rec.messages {
        let e = topics
            .entry(m.topic.as_str())
            .or_insert((0, 0, String::new()));
        e.0 += 1;
        match envelope::decode(&m.data, usize::MAX) {
            Ok((h, _)) => e.2 = h.kind.type_name().to_string(),
            Err(_) => {
                e.1 += 1;
                decode_errors += 1;
            }
        }
    }
    let (t0, t1) = rec.messages.iter().fold((u64::MAX, 0), |(a, b), m| {
        (a.min(m.log_time), b.max(m.log_time))
    });
    let span = if rec.messages.is_empty() {
        0.0
    } else {
        (t1 - t0) as f64 * 1e-9
    };
    if json {
        let v = serde_json::json!({
            "file": file.display().to_string(),
            "finished": rec.finished,
            "truncated": rec.truncated,
            "corrupt": rec.corrupt.iter().map(|c| serde_json::json!({"offset": c.offset, "what": c.what})).collect::<Vec<_>>(),
            "messages": rec.messages.len(),
            "decode_errors": decode_errors,
            "start_time_ns": if rec.messages.is_empty() { None } else { Some(t0) },
            "end_time_ns": if rec.messages.is_empty() { None } else { Some(t1) },
            "duration_s": span,
            "topics": topics.iter().map(|(t, (n, bad, ty))| serde_json::json!({"topic": t, "type": ty, "messages": n, "decode_errors": bad})).collect::<Vec<_>>(),
            "metadata": rec.metadata.iter().map(|(n, m)| serde_json::json!({"name": n, "metadata": m})).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(damaged(&rec));
    }
    println!("file:          {}", file.display());
    println!(
        "state:         {}",
        if rec.finished {
            "finished"
        } else {
            "unfinished (no footer; `recorder recover` rewrites it)"
        }
    );
    if let Some(t) = &rec.truncated {
        println!("reading ended: {t}");
    }
    for c in &rec.corrupt {
        println!("corrupt:       {c} (skipped)");
    }
    println!("messages:      {}", rec.messages.len());
    println!("decode errors: {decode_errors}");
    println!("duration:      {span:.3} s");
    for (name, md) in &rec.metadata {
        let kv: Vec<String> = md.iter().map(|(k, v)| format!("{k}={v}")).collect();
        println!("metadata {name}: {}", kv.join(" "));
    }
    println!("topics:");
    for (t, (n, bad, ty)) in &topics {
        println!("  {t:<56} {ty:<16} {n:>8} msgs {bad:>6} undecodable");
    }
    Ok(damaged(&rec))
}

fn recover(file: PathBuf, output: PathBuf) -> Result<i32> {
    protocol::files::distinct("FILE", &file, "-o", &output)?;
    let rec = reader::read(&file)?;
    let f =
        std::fs::File::create(&output).with_context(|| format!("creating {}", output.display()))?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("erosion")
        .create(std::io::BufWriter::new(f))?;
    for (name, md) in &rec.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: md.clone(),
        })?;
    }
    let mut schema_ids = BTreeMap::new();
    for (id, s) in &rec.schemas {
        schema_ids.insert(*id, w.add_schema(&s.name, &s.encoding, &s.data)?);
    }
    let mut channel_ids = BTreeMap::new();
    for (id, c) in &rec.channels {
        let sid = schema_ids.get(&c.schema_id).copied().unwrap_or(0);
        channel_ids.insert(
            *id,
            w.add_channel(sid, &c.topic, &c.message_encoding, &c.metadata)?,
        );
    }
    for m in &rec.messages {
        let Some(&cid) = channel_ids.get(&m.channel_id) else {
            continue;
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &m.data,
        )?;
    }
    w.finish()?;
    let code = damaged(&rec);
    println!(
        "recovered {} message(s) on {} channel(s) from {} into {}{}",
        rec.messages.len(),
        rec.channels.len(),
        file.display(),
        output.display(),
        rec.truncated
            .map(|t| format!(" (reading ended: {t})"))
            .unwrap_or_default()
    );
    Ok(code)
}

fn replay(
    file: PathBuf,
    bus: BusArgs,
    rate: Option<f64>,
    max: bool,
    pattern: Option<String>,
    start_delay: f64,
    remap_ns: Option<String>,
) -> Result<i32> {
    if let Some(n) = &remap_ns {
        protocol::topics::check_name("namespace", n).context("--remap-ns")?;
    }
    // erosion/<ns>/... → erosion/<remap>/...
    let target = |topic: &str| -> String {
        match (&remap_ns, topic.split_once('/')) {
            (Some(n), Some((root, rest))) => match rest.split_once('/') {
                Some((_, tail)) => format!("{root}/{n}/{tail}"),
                None => topic.to_string(),
            },
            _ => topic.to_string(),
        }
    };
    if let Some(r) = rate
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--rate {r}: must be > 0");
    }
    if !(start_delay.is_finite() && start_delay >= 0.0) {
        bail!("--start-delay {start_delay}: must be >= 0");
    }
    let rec = reader::read(&file)?;
    let mut msgs: Vec<&reader::RecordedMessage> = rec
        .messages
        .iter()
        .filter(|m| {
            pattern
                .as_deref()
                .is_none_or(|p| protocol::topics::matches(p, &m.topic))
        })
        .collect();
    msgs.sort_by_key(|m| m.log_time);
    let transport =
        protocol::transport::open(&bus.client_config(&format!("replay-{}", std::process::id())))
            .with_context(|| format!("opening the {} transport", bus.transport))?;
    let mut pubs = BTreeMap::new();
    for m in &msgs {
        if !pubs.contains_key(&m.topic) {
            pubs.insert(
                m.topic.clone(),
                transport
                    .publisher(&target(&m.topic))
                    .with_context(|| format!("publisher on {}", target(&m.topic)))?,
            );
        }
    }
    std::thread::sleep(Duration::from_secs_f64(start_delay));
    let speed = if max { None } else { Some(rate.unwrap_or(1.0)) };
    let t0 = Instant::now();
    // The schedule: recorded gaps over the speed, each at most MAX_REPLAY_GAP.
    let mut due = 0.0f64;
    let mut shortened = 0usize;
    let mut prev = msgs.first().map(|m| m.log_time).unwrap_or(0);
    for m in &msgs {
        if let Some(s) = speed {
            let gap = m.log_time.saturating_sub(prev) as f64 * 1e-9 / s;
            prev = m.log_time;
            if gap > MAX_REPLAY_GAP {
                shortened += 1;
            }
            due += gap.min(MAX_REPLAY_GAP);
            if let Some(wait) = Duration::from_secs_f64(due).checked_sub(t0.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        if let Some(p) = pubs.get_mut(&m.topic) {
            p.put(&m.data)
                .with_context(|| format!("publishing on {}", m.topic))?;
        }
    }
    // Keep the publishers up a moment so subscribers can take the last messages.
    std::thread::sleep(Duration::from_millis(500));
    eprintln!(
        "replayed {} message(s) on {} topic(s) in {:.3} s{}",
        msgs.len(),
        pubs.len(),
        t0.elapsed().as_secs_f64(),
        if shortened > 0 {
            format!("; {shortened} gap(s) longer than {MAX_REPLAY_GAP} s shortened to it")
        } else {
            String::new()
        }
    );
    Ok(damaged(&rec))
}

fn export_cmd(file: PathBuf, output: PathBuf, format: Format) -> Result<i32> {
    protocol::files::distinct("FILE", &file, "-o", &output)?;
    let rec = reader::read(&file)?;
    let code = damaged(&rec);
    match format {
        Format::Json if output.extension().is_some_and(|e| e == "mcap") => {
            let (ok, bad) = export::to_foxglove_mcap(&rec, &output)?;
            println!(
                "exported {ok} message(s) as JSON channels to {} ({bad} undecodable skipped)",
                output.display()
            );
        }
        Format::Json => {
            let n = export::to_json(&rec, &output)?;
            println!("exported {n} message(s) to {}", output.display());
        }
        Format::Csv => {
            let files = export::to_csv(&rec, &output)?;
            println!(
                "exported {} topic(s) to {}: {}",
                files.len(),
                output.display(),
                files.join(", ")
            );
        }
    }
    Ok(code)
}

fn main() {
    protocol::cli::quiet_broken_pipe();
    protocol::cli::init_logging(protocol::cli::DEFAULT_LOG_FILTER);
    let r = match Cli::parse().cmd {
        Cmd::Record {
            bus,
            output,
            force,
            exit_with_parent,
        } => record(bus, output, force, exit_with_parent),
        Cmd::Info { file, json } => info(file, json),
        Cmd::Recover { file, output } => recover(file, output),
        Cmd::Replay {
            file,
            bus,
            rate,
            max,
            topics,
            start_delay,
            remap_ns,
        } => replay(file, bus, rate, max, topics, start_delay, remap_ns),
        Cmd::Export {
            file,
            output,
            format,
        } => export_cmd(file, output, format),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("recorder: {e:#}");
            std::process::exit(2);
        }
    }
}
