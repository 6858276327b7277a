//! The recorder: every message on every topic of a namespace into MCAP, and the tools
//! around the files (info, recover, replay, export).
//!
//! * [`writer::McapRecorder`]: channels per topic, `jsonschema` schemas named after the
//!   message types, envelope bytes as data, periodic flushes, loss counting;
//! * [`reader::read`]: reads finished and unfinished files alike;
//! * [`export`]: JSON, Foxglove MCAP and CSV.
//!
//! ```
//! let dir = std::env::temp_dir().join(format!("rec-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let f = dir.join("a.mcap");
//! let mut r = recorder::writer::McapRecorder::create(&f, "doc", "memory").unwrap();
//! r.record("erosion/doc/closure/response", b"not an envelope", 1).unwrap();
//! let stats = r.finish(0).unwrap();
//! assert_eq!((stats.messages, stats.decode_errors), (1, 1));
//! let rec = recorder::reader::read(&f).unwrap();
//! assert!(rec.finished && rec.messages.len() == 1);
//! ```

pub mod export;
pub mod reader;
pub mod writer;
