//! Writes received payloads into MCAP: one channel per topic, a `jsonschema` schema
//! named after the topic's message type, the envelope bytes as message data.
//!
//! Chunks are zstd-compressed and flushed at least every [`FLUSH_PERIOD`], so a
//! recorder killed with SIGKILL leaves every message up to the last flush readable
//! (`recorder recover` turns such a file into a finished one). Per (topic, publisher)
//! sequence numbers reveal messages the transport did not deliver: they are counted
//! and written in a final `recorder.stats` metadata record, never hidden.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata};
use protocol::envelope;
use serde::Serialize;

/// Longest time between two flushes.
pub const FLUSH_PERIOD: Duration = Duration::from_millis(500);
/// Message encoding of the recorded channels.
pub const MESSAGE_ENCODING: &str = "erosion-envelope-bincode";

/// What was recorded.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written.
    pub messages: u64,
    /// Messages by topic.
    pub per_topic: BTreeMap<String, u64>,
    /// Payloads whose envelope header did not decode (still recorded).
    pub decode_errors: u64,
    /// Messages missing from per-publisher sequences (not delivered by the transport).
    pub lost: u64,
}

/// Recorder failure.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// File error.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// MCAP writer error.
    #[error("writing MCAP")]
    Mcap(#[from] mcap::McapError),
}

/// An MCAP file being recorded.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<String, u16>,
    schemas: BTreeMap<&'static str, u16>,
    last_seq: BTreeMap<(String, u64), u64>,
    stats: RecordStats,
    last_flush: Instant,
}

/// Nanoseconds since the Unix epoch, now (the recorder's receipt time).
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

impl McapRecorder {
    /// Creates `path` and writes the metadata record (`recorder`: protocol version,
    /// project version, host, start time, namespace, transport).
    pub fn create(path: &Path, ns: &str, transport: &str) -> Result<Self, RecordError> {
        let f = File::create(path).map_err(|e| RecordError::Io {
            path: path.display().to_string(),
            cause: e,
        })?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("erosion")
            .library(concat!("erosion-recorder ", env!("CARGO_PKG_VERSION")));
        let mut writer = opts.create(BufWriter::new(f))?;
        let start = now_ns();
        let md: BTreeMap<String, String> = [
            ("protocol_version", protocol::PROTOCOL_VERSION.to_string()),
            ("project_version", env!("CARGO_PKG_VERSION").to_string()),
            ("host", hostname()),
            ("start_time_ns", start.to_string()),
            ("namespace", ns.to_string()),
            ("transport", transport.to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        writer.write_metadata(&Metadata {
            name: "recorder".into(),
            metadata: md,
        })?;
        writer.flush()?;
        Ok(Self {
            writer,
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            last_seq: BTreeMap::new(),
            stats: RecordStats::default(),
            last_flush: Instant::now(),
        })
    }

    fn channel(&mut self, topic: &str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema_id = match protocol::topics::kind_of(topic) {
            Some(kind) => match self.schemas.get(kind.type_name()) {
                Some(id) => *id,
                None => {
                    let schema = serde_json::to_vec(&kind.json_schema()).unwrap_or_default();
                    let id = self
                        .writer
                        .add_schema(kind.type_name(), "jsonschema", &schema)?;
                    self.schemas.insert(kind.type_name(), id);
                    id
                }
            },
            None => 0,
        };
        let md = BTreeMap::from([(
            "protocol_version".to_string(),
            protocol::PROTOCOL_VERSION.to_string(),
        )]);
        let id = self
            .writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &md)?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Records one payload received on `topic` at `log_time` (ns).
    pub fn record(
        &mut self,
        topic: &str,
        payload: &[u8],
        log_time: u64,
    ) -> Result<(), RecordError> {
        let channel_id = self.channel(topic)?;
        let mut sequence = 0u32;
        match envelope::decode_header(payload, usize::MAX) {
            Ok((h, _)) => {
                sequence = h.sequence as u32;
                let key = (topic.to_string(), h.publisher);
                if let Some(prev) = self.last_seq.get(&key)
                    && h.sequence > prev + 1
                {
                    self.stats.lost += h.sequence - prev - 1;
                }
                self.last_seq.insert(key, h.sequence);
            }
            Err(_) => self.stats.decode_errors += 1,
        }
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time,
                publish_time: log_time,
            },
            payload,
        )?;
        self.stats.messages += 1;
        *self.stats.per_topic.entry(topic.to_string()).or_default() += 1;
        self.maybe_flush()
    }

    /// Flushes when [`FLUSH_PERIOD`] has passed since the last flush.
    pub fn maybe_flush(&mut self) -> Result<(), RecordError> {
        if self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.writer.flush()?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// Counts so far.
    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// Writes the `recorder.stats` metadata, the summary and the index; returns the stats.
    pub fn finish(mut self, undelivered: u64) -> Result<RecordStats, RecordError> {
        self.stats.lost += undelivered;
        let md: BTreeMap<String, String> = [
            ("messages", self.stats.messages.to_string()),
            ("decode_errors", self.stats.decode_errors.to_string()),
            ("lost", self.stats.lost.to_string()),
            ("end_time_ns", now_ns().to_string()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        self.writer.write_metadata(&Metadata {
            name: "recorder.stats".into(),
            metadata: md,
        })?;
        self.writer.finish()?;
        Ok(self.stats)
    }
}

/// This host's name.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}
