//! Checkpoints of a coupled run's transport, so that a killed run resumes to the result
//! it would have given uninterrupted.
//!
//! * **Independent tracks** (no collisions): every sediment is a pure function of the
//!   scene, the seed and its index. Each finished sediment is appended to
//!   `checkpoint-PASS.log` as one record (length, CRC-32, bincode of the tracked sediment),
//!   flushed at least every [`FLUSH_EVERY`]; a resumed run reads the records up to the
//!   first torn or damaged one and tracks only the others.
//! * **Colliding sediments** (all on one clock): the whole state at a step boundary
//!   (sediments in flight with their random streams and eddies, finished ones, the clock,
//!   the next injection, the collision count) is written to `checkpoint-PASS.bin` every
//!   [`SNAPSHOT_EVERY`], atomically (a temporary file renamed over it).
//!
//! Both files start with a magic, a format version and the run's key (a hash of the
//! resolved scene, the seed, the sediment count, the kept tracks and the pass), so a
//! checkpoint is never applied to another run.

use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::run::Tracked;

/// Longest time a finished sediment waits in memory before it is on disk.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// Interval between snapshots of a colliding run.
pub const SNAPSHOT_EVERY: Duration = Duration::from_secs(2);

const LOG_MAGIC: &[u8; 8] = b"MNRUNLG\x01";
const SNAP_MAGIC: &[u8; 8] = b"MNRUNSN\x01";

/// Why a checkpoint cannot be used or written.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Reading or writing failed.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// Not this run's checkpoint, or damaged beyond its records.
    #[error("{path}: {reason}")]
    Bad {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
}

/// The state of a colliding run at a step boundary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Together {
    /// Sediments in flight, in index order.
    pub live: Vec<Tracked>,
    /// Finished sediments.
    pub done: Vec<Tracked>,
    /// Next sediment to inject.
    pub next: u32,
    /// Clock, s.
    pub t: f64,
    /// Collisions so far.
    pub collisions: u64,
}

/// FNV-1a over the parts that make a run what it is.
pub fn key(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in p.iter().chain(&[0xff]) {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> CheckpointError + '_ {
    move |cause| CheckpointError::Io {
        path: path.display().to_string(),
        cause,
    }
}

fn bad(path: &Path, reason: String) -> CheckpointError {
    CheckpointError::Bad {
        path: path.display().to_string(),
        reason,
    }
}

/// Checkpointing of one transport pass in a run folder.
pub struct Checkpointer {
    dir: PathBuf,
    name: String,
    key: u64,
    log: Mutex<Option<(BufWriter<std::fs::File>, Instant)>>,
    last_snapshot: Mutex<Instant>,
}

impl Checkpointer {
    /// Checkpoints of the pass `name` (a file-name part) in `dir` for the run with this
    /// `key`.
    pub fn new(dir: &Path, name: &str, key: u64) -> Self {
        Self {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            key,
            log: Mutex::new(None),
            last_snapshot: Mutex::new(Instant::now()),
        }
    }

    /// The independent-tracks log.
    pub fn log_path(&self) -> PathBuf {
        self.dir.join(format!("checkpoint-{}.log", self.name))
    }

    /// The colliding-run snapshot.
    pub fn snapshot_path(&self) -> PathBuf {
        self.dir.join(format!("checkpoint-{}.bin", self.name))
    }

    /// The finished sediments a log holds (none when there is no log), keeping the file
    /// for appending. Records after a torn or damaged one are dropped (a kill mid-write).
    pub fn resume_log(&self) -> Result<Vec<Tracked>, CheckpointError> {
        let path = self.log_path();
        let mut done = Vec::new();
        let mut keep = 16usize;
        if path.exists() {
            let mut bytes = Vec::new();
            std::fs::File::open(&path)
                .and_then(|mut f| f.read_to_end(&mut bytes))
                .map_err(io(&path))?;
            if bytes.len() < 16 || &bytes[..8] != LOG_MAGIC {
                return Err(bad(&path, "not a run checkpoint log".into()));
            }
            if u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) != self.key {
                return Err(bad(
                    &path,
                    "the checkpoint belongs to another run (scene, seed, sediments or pass \
                     changed)"
                        .into(),
                ));
            }
            let mut at = 16;
            while at + 8 <= bytes.len() {
                let n = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4")) as usize;
                let crc = u32::from_le_bytes(bytes[at + 4..at + 8].try_into().expect("4"));
                let Some(body) = bytes.get(at + 8..at + 8 + n) else {
                    break;
                };
                if crc32fast::hash(body) != crc {
                    break;
                }
                let Ok((g, _)) = bincode::serde::decode_from_slice::<Tracked, _>(
                    body,
                    bincode::config::standard(),
                ) else {
                    break;
                };
                done.push(g);
                at += 8 + n;
                keep = at;
            }
        }
        // Reopen for appending after the last good record.
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(io(&path))?;
        if done.is_empty() {
            f.set_len(0).map_err(io(&path))?;
            f.write_all(LOG_MAGIC).map_err(io(&path))?;
            f.write_all(&self.key.to_le_bytes()).map_err(io(&path))?;
        } else {
            f.set_len(keep as u64).map_err(io(&path))?;
            std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map_err(io(&path))?;
        }
        *self.log.lock().expect("log lock") = Some((BufWriter::new(f), Instant::now()));
        Ok(done)
    }

    /// Appends a finished sediment (flushed within [`FLUSH_EVERY`]).
    pub fn append(&self, g: &Tracked) -> Result<(), CheckpointError> {
        let path = self.log_path();
        let body = bincode::serde::encode_to_vec(g, bincode::config::standard())
            .map_err(|e| bad(&path, format!("encoding: {e}")))?;
        let mut lock = self.log.lock().expect("log lock");
        let Some((w, flushed)) = lock.as_mut() else {
            return Ok(());
        };
        w.write_all(&(body.len() as u32).to_le_bytes())
            .and_then(|_| w.write_all(&crc32fast::hash(&body).to_le_bytes()))
            .and_then(|_| w.write_all(&body))
            .map_err(io(&path))?;
        if flushed.elapsed() >= FLUSH_EVERY {
            w.flush().map_err(io(&path))?;
            *flushed = Instant::now();
        }
        Ok(())
    }

    /// Flushes the log.
    pub fn flush(&self) -> Result<(), CheckpointError> {
        let path = self.log_path();
        if let Some((w, _)) = self.log.lock().expect("log lock").as_mut() {
            w.flush().map_err(io(&path))?;
        }
        Ok(())
    }

    /// The snapshot of a colliding run, when there is one.
    pub fn resume_snapshot(&self) -> Result<Option<Together>, CheckpointError> {
        let path = self.snapshot_path();
        if !path.exists() {
            return Ok(None);
        }
        let bytes = std::fs::read(&path).map_err(io(&path))?;
        if bytes.len() < 20 || &bytes[..8] != SNAP_MAGIC {
            return Err(bad(&path, "not a run snapshot".into()));
        }
        if u64::from_le_bytes(bytes[8..16].try_into().expect("8")) != self.key {
            return Err(bad(
                &path,
                "the snapshot belongs to another run (scene, seed, sediments or pass changed)"
                    .into(),
            ));
        }
        let crc = u32::from_le_bytes(bytes[16..20].try_into().expect("4"));
        if crc32fast::hash(&bytes[20..]) != crc {
            return Err(bad(&path, "damaged (checksum mismatch)".into()));
        }
        let (t, _) = bincode::serde::decode_from_slice::<Together, _>(
            &bytes[20..],
            bincode::config::standard(),
        )
        .map_err(|e| bad(&path, format!("undecodable: {e}")))?;
        Ok(Some(t))
    }

    /// Whether a snapshot is due.
    pub fn snapshot_due(&self) -> bool {
        self.last_snapshot.lock().expect("lock").elapsed() >= SNAPSHOT_EVERY
    }

    /// Writes a snapshot atomically.
    pub fn snapshot(&self, state: &Together) -> Result<(), CheckpointError> {
        let path = self.snapshot_path();
        let tmp = self.dir.join(format!("checkpoint-{}.tmp", self.name));
        let body = bincode::serde::encode_to_vec(state, bincode::config::standard())
            .map_err(|e| bad(&path, format!("encoding: {e}")))?;
        let mut out = Vec::with_capacity(body.len() + 20);
        out.extend(SNAP_MAGIC);
        out.extend(self.key.to_le_bytes());
        out.extend(crc32fast::hash(&body).to_le_bytes());
        out.extend(&body);
        protocol::files::replace_atomically(&path, &tmp, &out).map_err(io(&path))?;
        *self.last_snapshot.lock().expect("lock") = Instant::now();
        Ok(())
    }

    /// Removes this pass's checkpoint files (the pass is complete).
    pub fn clear(&self) -> Result<(), CheckpointError> {
        *self.log.lock().expect("log lock") = None;
        for p in [self.log_path(), self.snapshot_path()] {
            if p.exists() {
                std::fs::remove_file(&p).map_err(io(&p))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::{Closure, Setup};
    use crate::scene::Scene;

    fn setup() -> Setup {
        let s = Scene::parse(
            include_str!("../../scenes/jet_analytic.toml"),
            "jet_analytic.toml",
        )
        .expect("scene");
        Setup::new(s, Closure::Correlation, 1).expect("setup")
    }

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ck-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("dir");
        d
    }

    #[test]
    fn a_torn_log_keeps_its_whole_records_and_another_run_is_refused() {
        let s = setup();
        let d = tmp("log");
        let ck = Checkpointer::new(&d, "transport", 42);
        assert!(ck.resume_log().expect("fresh").is_empty());
        let gs: Vec<Tracked> = (0..3)
            .map(|i| {
                let mut g = s.launch(i, 0.0, false);
                s.advance(&mut g);
                g
            })
            .collect();
        for g in &gs {
            ck.append(g).expect("append");
        }
        ck.flush().expect("flush");
        // A kill in the middle of the third record.
        let p = ck.log_path();
        let len = std::fs::metadata(&p).expect("log").len();
        std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .and_then(|f| f.set_len(len - 5))
            .expect("cut");
        let back = Checkpointer::new(&d, "transport", 42)
            .resume_log()
            .expect("resume");
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].g, gs[1].g);
        assert_eq!(back[1].id, gs[1].id);
        // A flipped byte in the second record: only the first survives.
        let mut bytes = std::fs::read(&p).expect("log");
        let n = bytes.len();
        bytes[n - 3] ^= 0x40;
        std::fs::write(&p, bytes).expect("write");
        let back = Checkpointer::new(&d, "transport", 42)
            .resume_log()
            .expect("resume");
        assert_eq!(back.len(), 1);
        let e = Checkpointer::new(&d, "transport", 43)
            .resume_log()
            .expect_err("another run")
            .to_string();
        assert!(e.contains("another run"), "{e}");
    }

    #[test]
    fn a_damaged_snapshot_is_refused_and_a_good_one_round_trips() {
        let s = setup();
        let d = tmp("snap");
        let ck = Checkpointer::new(&d, "transport", 7);
        let mut g = s.launch(3, 0.0, true);
        for _ in 0..10 {
            s.advance(&mut g);
        }
        let state = Together {
            live: vec![g.clone()],
            done: vec![],
            next: 4,
            t: 1.5e-4,
            collisions: 2,
        };
        ck.snapshot(&state).expect("write");
        let back = ck.resume_snapshot().expect("read").expect("there");
        assert_eq!((back.next, back.t, back.collisions), (4, 1.5e-4, 2));
        assert_eq!(back.live[0].g, g.g);
        assert_eq!(back.live[0].path, g.path);
        let p = ck.snapshot_path();
        let mut bytes = std::fs::read(&p).expect("snap");
        let n = bytes.len();
        bytes[n / 2] ^= 1;
        std::fs::write(&p, bytes).expect("write");
        let e = ck.resume_snapshot().expect_err("damaged").to_string();
        assert!(e.contains("checksum"), "{e}");
    }
}
