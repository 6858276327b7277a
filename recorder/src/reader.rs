//! Reads an MCAP file, finished or not, into memory: schemas, channels, messages in file
//! order and metadata. A file whose writer was killed has no summary and ends inside a
//! chunk: everything before the first unreadable record is returned, with the reason
//! reading stopped.
//!
//! Damage is detected, not served: every chunk's CRC (of its uncompressed records) and
//! the data section's CRC are checked. A chunk that fails its check, decompresses to
//! another size or holds records that do not parse is skipped whole (none of its
//! messages is returned) and named with its byte offset in [`Recording::corrupt`]; the
//! chunks after it are still read. A top-level record whose framing is broken ends the
//! reading there ([`Recording::truncated`], with the offset): past a broken length
//! nothing can be trusted to be a record.

use std::collections::BTreeMap;
use std::path::Path;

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
    /// The damaged parts that were skipped.
    pub corrupt: Vec<Corruption>,
}

/// A damaged part of a file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Corruption {
    /// Byte offset of the record (chunk) in the file.
    pub offset: u64,
    /// What is wrong.
    pub what: String,
}

impl std::fmt::Display for Corruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte {}: {}", self.offset, self.what)
    }
}

impl Recording {
    /// One line naming the damage, or none for an intact file.
    pub fn damage(&self) -> Option<String> {
        if self.corrupt.is_empty() {
            return None;
        }
        let parts: Vec<String> = self.corrupt.iter().take(4).map(|c| c.to_string()).collect();
        let more = self.corrupt.len().saturating_sub(4);
        Some(format!(
            "corrupt: {} damaged part(s) skipped ({}{})",
            self.corrupt.len(),
            parts.join("; "),
            if more > 0 {
                format!("; and {more} more")
            } else {
                String::new()
            }
        ))
    }
}

/// Largest uncompressed chunk accepted, bytes (the recorder writes 1 MiB chunks; a size
/// field past this is damage, not a chunk to allocate).
pub const MAX_CHUNK: u64 = 1 << 30;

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
    let mut pos = 8usize;
    let mut first = true;
    while pos < buf.len() {
        let Some((op, body, next)) = frame(buf, pos) else {
            rec.truncated = Some(format!(
                "the record at byte {pos} runs past the end of the file"
            ));
            break;
        };
        let record = match mcap::read::parse_record(op, body) {
            Ok(Record::Unknown { opcode, .. }) => {
                Err(format!("unknown record opcode {opcode:#04x}"))
            }
            Ok(r) => Ok(r),
            Err(e) => Err(e.to_string()),
        };
        let record = match record {
            Ok(r) => r,
            Err(e) if first => return Err(format!("the first record does not parse: {e}")),
            Err(e) => {
                rec.truncated = Some(format!("the record at byte {pos} is damaged: {e}"));
                break;
            }
        };
        first = false;
        match record {
            Record::Chunk { header, data } => match chunk_records(&header, &data) {
                Ok(records) => {
                    for r in records {
                        take(&mut rec, r);
                    }
                }
                Err(what) => rec.corrupt.push(Corruption {
                    offset: pos as u64,
                    what: format!("chunk {what}"),
                }),
            },
            Record::DataEnd(d) => {
                if d.data_section_crc != 0 {
                    let got = crc32fast::hash(&buf[..pos]);
                    if got != d.data_section_crc {
                        rec.corrupt.push(Corruption {
                            offset: pos as u64,
                            what: format!(
                                "the data section's CRC is {got:#010x}, its end record says {:#010x}",
                                d.data_section_crc
                            ),
                        });
                    }
                }
            }
            Record::Footer(_) => {
                rec.finished = true;
                break;
            }
            other => take(&mut rec, other),
        }
        pos = next;
    }
    if !rec.finished && rec.truncated.is_none() {
        rec.truncated = Some("file ends without a footer".into());
    }
    Ok(rec)
}

/// The record at `pos`: opcode, body and the next record's offset, if its length fits.
fn frame(buf: &[u8], pos: usize) -> Option<(u8, &[u8], usize)> {
    let op = *buf.get(pos)?;
    let len = u64::from_le_bytes(buf.get(pos + 1..pos + 9)?.try_into().ok()?);
    let start = pos + 9;
    let end = start.checked_add(usize::try_from(len).ok()?)?;
    Some((op, buf.get(start..end)?, end))
}

/// The records of a chunk, if it is intact: its size, CRC and every record check out.
fn chunk_records(
    header: &mcap::records::ChunkHeader,
    data: &[u8],
) -> Result<Vec<Record<'static>>, String> {
    if header.uncompressed_size > MAX_CHUNK {
        return Err(format!(
            "claims {} uncompressed bytes (more than {MAX_CHUNK})",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let raw = match header.compression.as_str() {
        "zstd" => zstd::bulk::decompress(data, size)
            .map_err(|e| format!("does not decompress (zstd): {e}"))?,
        "" => data.to_vec(),
        other => return Err(format!("compression {other:?} is not supported")),
    };
    if raw.len() != size {
        return Err(format!(
            "decompresses to {} bytes, its header says {size}",
            raw.len()
        ));
    }
    if header.uncompressed_crc != 0 {
        let got = crc32fast::hash(&raw);
        if got != header.uncompressed_crc {
            return Err(format!(
                "CRC is {got:#010x}, its header says {:#010x}",
                header.uncompressed_crc
            ));
        }
    }
    let mut out = Vec::new();
    let mut pos = 0usize;
    while pos < raw.len() {
        let (op, body, next) = frame(&raw, pos)
            .ok_or_else(|| format!("record at byte {pos} of its records runs past its end"))?;
        match mcap::read::parse_record(op, body) {
            Ok(Record::Unknown { opcode, .. }) => {
                return Err(format!("holds an unknown record opcode {opcode:#04x}"));
            }
            Ok(r) => out.push(r.into_owned()),
            Err(e) => return Err(format!("holds a record that does not parse: {e}")),
        }
        pos = next;
    }
    Ok(out)
}

/// Adds a schema, channel, message or metadata record.
fn take(rec: &mut Recording, r: Record<'_>) {
    match r {
        Record::Schema { header, data } => {
            rec.schemas.insert(
                header.id,
                RecordedSchema {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                },
            );
        }
        Record::Channel(c) => {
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
        Record::Message { header, data } => {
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
        Record::Metadata(m) => rec.metadata.push((m.name, m.metadata)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::McapRecorder;

    /// A finished recording of 600 messages of 4 KB of hex (several 1 MiB chunks).
    fn recording() -> (Vec<u8>, Vec<(u64, Vec<u8>)>) {
        let dir = std::env::temp_dir().join(format!("reader-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join(format!("r-{:?}.mcap", std::thread::current().id()));
        let mut r = McapRecorder::create(&f, "t", "memory").unwrap();
        let mut stamp = protocol::envelope::Stamper::new();
        let mut seed = 7u64;
        let mut sent = Vec::new();
        for i in 0..600u64 {
            let run_id: String = (0..4096)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    char::from_digit(((seed >> 60) & 15) as u32, 16).unwrap()
                })
                .collect();
            let m = protocol::Message::ImpactBatch(protocol::ImpactBatch {
                run_id,
                impacts: vec![],
            });
            let bytes = stamp.encode(&m, i as f64);
            r.record("erosion/t/macro/r/impacts", &bytes, 1_000 + i)
                .unwrap();
            sent.push((1_000 + i, bytes));
        }
        r.finish(0).unwrap();
        let buf = std::fs::read(&f).unwrap();
        let _ = std::fs::remove_file(&f);
        (buf, sent)
    }

    /// Offsets of the top-level chunks and of the data end record.
    fn layout(buf: &[u8]) -> (Vec<usize>, usize) {
        let (mut chunks, mut pos) = (Vec::new(), 8);
        loop {
            let (op, _, next) = frame(buf, pos).unwrap();
            match op {
                0x06 => chunks.push(pos),
                0x0F => return (chunks, pos),
                _ => {}
            }
            pos = next;
        }
    }

    #[test]
    fn a_flipped_chunk_is_skipped_and_named_and_the_others_are_read() {
        let (buf, sent) = recording();
        let intact = read_bytes(&buf).unwrap();
        assert!(intact.finished && intact.corrupt.is_empty() && intact.truncated.is_none());
        assert_eq!(intact.messages.len(), 600);
        let (chunks, _) = layout(&buf);
        assert!(chunks.len() >= 3, "{} chunks", chunks.len());
        // Eight bytes flipped inside the second chunk's compressed records.
        let mut bad = buf.clone();
        let at = chunks[1] + 200;
        for b in &mut bad[at..at + 8] {
            *b ^= 0xA5;
        }
        let r = read_bytes(&bad).unwrap();
        assert_eq!(r.corrupt.len(), 2, "{:?}", r.corrupt);
        assert_eq!(r.corrupt[0].offset, chunks[1] as u64);
        assert!(
            r.corrupt[1].what.contains("data section"),
            "{:?}",
            r.corrupt
        );
        assert!(
            r.damage()
                .unwrap()
                .contains(&format!("at byte {}", chunks[1]))
        );
        let lost = 600 - r.messages.len();
        assert!(lost > 0 && lost < 600 / 2, "{lost}");
        for m in &r.messages {
            assert!(
                sent.contains(&(m.log_time, m.data.clone())),
                "garbage served"
            );
        }
    }

    #[test]
    fn no_flip_nor_cut_is_served_as_data() {
        let (buf, sent) = recording();
        let (_, data_end) = layout(&buf);
        let sent: std::collections::BTreeSet<(u64, Vec<u8>)> = sent.into_iter().collect();
        let mut seed = 99u64;
        let mut next = |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        for case in 0..150 {
            let mut bad = buf.clone();
            let at = next(bad.len());
            let cut = case % 5 == 0;
            if cut {
                bad.truncate(at);
            } else {
                for k in 0..1 + next(8) {
                    if let Some(b) = bad.get_mut(at + k) {
                        *b ^= 1 << next(8);
                    }
                }
            }
            let Ok(r) = read_bytes(&bad) else {
                assert!(
                    at < 64,
                    "case {case}: only a damaged start is refused whole"
                );
                continue;
            };
            for m in &r.messages {
                assert!(
                    sent.contains(&(m.log_time, m.data.clone())),
                    "case {case} (byte {at}, cut {cut}): garbage served"
                );
            }
            if at < data_end {
                assert!(
                    !r.corrupt.is_empty() || r.truncated.is_some(),
                    "case {case} (byte {at}, cut {cut}): damage not reported"
                );
            }
        }
    }
}
