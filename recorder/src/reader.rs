//! Reads an MCAP file, finished or not, into memory: schemas, channels, messages in file
//! order and metadata. A file whose writer was killed has no summary and ends inside a
//! chunk: everything before the first unreadable record is returned, with the reason
//! reading stopped.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;

/// One recorded message.
#[derive(Debug, Clone)]
pub struct RecordedMessage {
    /// Topic of its channel.
    pub topic: String,
    /// Channel id.
    pub channel_id: u16,
    /// MCAP sequence.
    pub sequence: u32,
    /// Receipt time, ns since the epoch.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The envelope bytes.
    pub data: Vec<u8>,
}

/// A recorded schema.
#[derive(Debug, Clone)]
pub struct RecordedSchema {
    /// Name (message type).
    pub name: String,
    /// Encoding (`jsonschema`).
    pub encoding: String,
    /// Schema bytes.
    pub data: Vec<u8>,
}

/// A recorded channel.
#[derive(Debug, Clone)]
pub struct RecordedChannel {
    /// Topic.
    pub topic: String,
    /// Schema id (0: none).
    pub schema_id: u16,
    /// Message encoding.
    pub message_encoding: String,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

/// Everything readable in a file.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Schemas by id.
    pub schemas: BTreeMap<u16, RecordedSchema>,
    /// Channels by id.
    pub channels: BTreeMap<u16, RecordedChannel>,
    /// Messages, in file order.
    pub messages: Vec<RecordedMessage>,
    /// Metadata records (name, map).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Whether the file has a footer (finished by its writer).
    pub finished: bool,
    /// Why reading stopped early, if it did.
    pub truncated: Option<String>,
}

/// Reading failure (only when the file cannot be read or is not MCAP at all).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// File error.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// Not an MCAP file.
    #[error("{path}: not an MCAP file: {reason}")]
    NotMcap {
        /// File.
        path: String,
        /// Cause.
        reason: String,
    },
}

/// Reads `path`.
pub fn read(path: &Path) -> Result<Recording, ReadError> {
    let p = path.display().to_string();
    let buf = std::fs::read(path).map_err(|e| ReadError::Io {
        path: p.clone(),
        cause: e,
    })?;
    read_bytes(&buf).map_err(|reason| ReadError::NotMcap { path: p, reason })
}

/// Reads an MCAP image.
pub fn read_bytes(buf: &[u8]) -> Result<Recording, String> {
    if buf.len() < 8 || &buf[..8] != mcap::MAGIC {
        return Err("missing MCAP magic".into());
    }
    let mut rec = Recording::default();
    let reader = ChunkFlattener::new_with_options(buf, Options::IgnoreEndMagic.into())
        .map_err(|e| e.to_string())?;
    for r in reader {
        match r {
            Ok(Record::Schema { header, data }) => {
                rec.schemas.insert(
                    header.id,
                    RecordedSchema {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    },
                );
            }
            Ok(Record::Channel(c)) => {
                rec.channels.insert(
                    c.id,
                    RecordedChannel {
                        topic: c.topic,
                        schema_id: c.schema_id,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                    },
                );
            }
            Ok(Record::Message { header, data }) => {
                let topic = rec
                    .channels
                    .get(&header.channel_id)
                    .map(|c| c.topic.clone())
                    .unwrap_or_default();
                rec.messages.push(RecordedMessage {
                    topic,
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                });
            }
            Ok(Record::Metadata(m)) => rec.metadata.push((m.name, m.metadata)),
            Ok(Record::Footer(_)) => rec.finished = true,
            Ok(_) => {}
            Err(e) => {
                rec.truncated = Some(e.to_string());
                break;
            }
        }
    }
    if !rec.finished && rec.truncated.is_none() {
        rec.truncated = Some("file ends without a footer".into());
    }
    Ok(rec)
}
