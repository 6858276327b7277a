//! Export of a recording: JSON (one document, every message decoded with the Rust field
//! names, plus the JSON Schema of every type), a Foxglove-ready MCAP (`json` channels
//! with `jsonschema` schemas), or one CSV per topic.

use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;

use protocol::envelope;
use serde_json::{Value, json};

use crate::reader::Recording;

/// Export failure.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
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

fn io(path: &Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |e| ExportError::Io {
        path: path.display().to_string(),
        cause: e,
    }
}

/// One message as JSON: topic, times, sequence, kind and the decoded message (or the
/// decode error).
pub fn message_json(topic: &str, log_time: u64, publish_time: u64, data: &[u8]) -> Value {
    match envelope::decode(data, usize::MAX) {
        Ok((h, m)) => json!({
            "topic": topic,
            "log_time_ns": log_time,
            "publish_time_ns": publish_time,
            "sequence": h.sequence,
            "publisher": h.publisher,
            "sim_time": h.sim_time,
            "schema": h.kind.type_name(),
            "message": m.body_json(),
        }),
        Err(e) => json!({
            "topic": topic,
            "log_time_ns": log_time,
            "publish_time_ns": publish_time,
            "bytes": data.len(),
            "decode_error": e.to_string(),
        }),
    }
}

/// Writes the JSON document: `{"format", "metadata", "schemas", "messages", "truncated"}`.
pub fn to_json(rec: &Recording, out: &Path) -> Result<usize, ExportError> {
    let schemas: BTreeMap<&str, Value> = protocol::MessageKind::ALL
        .iter()
        .map(|k| (k.type_name(), k.json_schema()))
        .collect();
    let metadata: Vec<Value> = rec
        .metadata
        .iter()
        .map(|(n, m)| json!({"name": n, "metadata": m}))
        .collect();
    let messages: Vec<Value> = rec
        .messages
        .iter()
        .map(|m| message_json(&m.topic, m.log_time, m.publish_time, &m.data))
        .collect();
    let doc = json!({
        "format": "erosion-json-export",
        "format_version": 1,
        "protocol_version": protocol::PROTOCOL_VERSION,
        "metadata": metadata,
        "schemas": schemas,
        "messages": messages,
        "truncated": rec.truncated,
    });
    let f = std::fs::File::create(out).map_err(io(out))?;
    let mut w = BufWriter::new(f);
    serde_json::to_writer(&mut w, &doc).map_err(|e| io(out)(e.into()))?;
    w.flush().map_err(io(out))?;
    Ok(rec.messages.len())
}

/// Writes a Foxglove-ready MCAP: per topic a `json` channel whose schema (`jsonschema`) is
/// named after the message type; undecodable payloads are skipped and counted.
pub fn to_foxglove_mcap(rec: &Recording, out: &Path) -> Result<(usize, usize), ExportError> {
    let f = std::fs::File::create(out).map_err(io(out))?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(BufWriter::new(f))?;
    for (name, md) in &rec.metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.clone(),
            metadata: md.clone(),
        })?;
    }
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    let (mut ok, mut bad) = (0, 0);
    for m in &rec.messages {
        let Ok((h, msg)) = envelope::decode(&m.data, usize::MAX) else {
            bad += 1;
            continue;
        };
        let id = match channels.get(&m.topic) {
            Some(id) => *id,
            None => {
                let schema = serde_json::to_vec(&h.kind.json_schema()).unwrap_or_default();
                let sid = w.add_schema(h.kind.type_name(), "jsonschema", &schema)?;
                let id = w.add_channel(sid, &m.topic, "json", &BTreeMap::new())?;
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        let body = serde_json::to_vec(&msg.body_json()).unwrap_or_default();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            },
            &body,
        )?;
        ok += 1;
    }
    w.finish()?;
    Ok((ok, bad))
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, String)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, x, out);
            }
        }
        Value::Null => out.push((prefix.to_string(), String::new())),
        Value::String(s) => out.push((prefix.to_string(), s.clone())),
        Value::Array(_) => out.push((prefix.to_string(), v.to_string())),
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes one CSV per topic into directory `out` (file name: the topic with `/` as `__`);
/// columns: `log_time_ns`, `sequence`, then the message's fields flattened with dots.
pub fn to_csv(rec: &Recording, out: &Path) -> Result<Vec<String>, ExportError> {
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut rows: BTreeMap<&str, Vec<Vec<(String, String)>>> = BTreeMap::new();
    for m in &rec.messages {
        let j = message_json(&m.topic, m.log_time, m.publish_time, &m.data);
        let mut row = vec![("log_time_ns".to_string(), m.log_time.to_string())];
        match (j.get("sequence"), j.get("message")) {
            (Some(seq), Some(msg)) => {
                row.push(("sequence".into(), seq.to_string()));
                flatten("", msg, &mut row);
            }
            _ => {
                row.push(("sequence".into(), String::new()));
                row.push((
                    "decode_error".into(),
                    j["decode_error"].as_str().unwrap_or("").to_string(),
                ));
            }
        }
        rows.entry(m.topic.as_str()).or_default().push(row);
    }
    let mut files = Vec::new();
    for (topic, rows) in rows {
        let mut cols: Vec<String> = Vec::new();
        for r in &rows {
            for (k, _) in r {
                if !cols.contains(k) {
                    cols.push(k.clone());
                }
            }
        }
        let name = format!("{}.csv", topic.replace('/', "__"));
        let path = out.join(&name);
        let f = std::fs::File::create(&path).map_err(io(&path))?;
        let mut w = BufWriter::new(f);
        writeln!(
            w,
            "{}",
            cols.iter()
                .map(|c| csv_field(c))
                .collect::<Vec<_>>()
                .join(",")
        )
        .map_err(io(&path))?;
        for r in &rows {
            let m: BTreeMap<&str, &str> = r.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
            let line: Vec<String> = cols
                .iter()
                .map(|c| csv_field(m.get(c.as_str()).copied().unwrap_or("")))
                .collect();
            writeln!(w, "{}", line.join(",")).map_err(io(&path))?;
        }
        w.flush().map_err(io(&path))?;
        files.push(name);
    }
    Ok(files)
}
