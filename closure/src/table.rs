//! The closure table file: samples over (speed, angle, diameter) for one (target,
//! sediment) pair, each with values, standard errors and provenance.
//!
//! Format (JSON, versioned): `{"format": "erosion-closure-table", "format_version": 1,
//! "protocol_version": 1, "target": "...", "sediment": "...", "samples": [...]}`. A
//! sample is refused (never merged) when its values are NaN, negative or out of range;
//! a file of another format or protocol version is refused with the versions named.
//!
//! ```
//! use closure::table::{ClosureTable, Sample, Provenance};
//! use protocol::{ClosureValues, Fidelity, ImpactCondition};
//! let mut t = ClosureTable::new("copper-c1020", "silica");
//! let v = ClosureValues { restitution_normal: 0.3, restitution_tangential: 0.8, erosion_rate: 1e-6,
//!     restitution_normal_stderr: 0.0, restitution_tangential_stderr: 0.0, erosion_rate_stderr: 0.0,
//!     incubation_mass: 0.0, impacts_simulated: 0 };
//! let p = Provenance { fidelity: Fidelity::Correlation, node_id: "m1".into(), request_id: 1, wall_time: 0.0,
//!     protocol_version: protocol::PROTOCOL_VERSION, solver: String::new() };
//! let c = ImpactCondition { speed: 10.0, angle: 30.0, diameter: 1e-4 };
//! assert!(t.insert(Sample { condition: c, values: v, provenance: p.clone() }).unwrap());
//! assert!(!t.insert(Sample { condition: c, values: v, provenance: p }).unwrap()); // idempotent
//! ```

use std::path::Path;

use protocol::{ClosureResponse, ClosureValues, Fidelity, ImpactCondition, ValidationError};
use serde::{Deserialize, Serialize};

/// Name in the `format` field.
pub const FORMAT_NAME: &str = "erosion-closure-table";
/// Current format version (2: the file carries a `checksum` of its content, so damage
/// is refused instead of read as samples).
pub const FORMAT_VERSION: u32 = 2;

/// The checksum of a table document: `crc32:` and the CRC-32 of its compact JSON without
/// the `checksum` key (keys sorted), in hex.
pub fn checksum(doc: &serde_json::Value) -> String {
    if doc.get("checksum").is_none() {
        return content_checksum(doc);
    }
    let mut v = doc.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("checksum");
    }
    content_checksum(&v)
}

/// The checksum of a document that holds no `checksum` key.
fn content_checksum(content: &serde_json::Value) -> String {
    let bytes = serde_json::to_vec(content).unwrap_or_default();
    format!("crc32:{:08x}", crc32fast::hash(&bytes))
}

/// Sets a table document's `checksum` to its content's: what accepts a deliberate edit
/// of a table file (a damaged or hand-edited file is refused until it is stamped again).
pub fn stamp(doc: &mut serde_json::Value) {
    let c = checksum(doc);
    if let Some(o) = doc.as_object_mut() {
        o.insert("checksum".into(), c.into());
    }
}

/// Where a sample came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// Fidelity (with its seed for FVPM).
    pub fidelity: Fidelity,
    /// Node that computed it.
    pub node_id: String,
    /// Request id.
    pub request_id: u64,
    /// Wall time of the computation, s.
    pub wall_time: f64,
    /// Protocol version of the response.
    pub protocol_version: u16,
    /// How it was computed (the response's `solver` line: the knobs the request does not
    /// carry).
    #[serde(default)]
    pub solver: String,
}

/// One sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Where it was sampled.
    pub condition: ImpactCondition,
    /// The values and their standard errors.
    pub values: ClosureValues,
    /// Provenance.
    pub provenance: Provenance,
}

/// Why a table or sample was refused.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Reading or writing the file failed.
    #[error("{path}: {cause}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
    /// The file is not valid JSON of this format.
    #[error("{path}: not a closure table: {reason}")]
    Parse {
        /// File.
        path: String,
        /// Cause.
        reason: String,
    },
    /// Another format version.
    #[error(
        "{path}: closure table format {name:?} version {got}, this build reads {FORMAT_NAME:?} version {FORMAT_VERSION}"
    )]
    FormatVersion {
        /// File.
        path: String,
        /// Format name found.
        name: String,
        /// Version found.
        got: u32,
    },
    /// Another protocol version.
    #[error("{path}: written by protocol version {got}, this build speaks {expected}")]
    ProtocolVersion {
        /// File.
        path: String,
        /// Version found.
        got: u16,
        /// Version of this build.
        expected: u16,
    },
    /// A sample with invalid values.
    #[error("sample at {condition} refused: {reason}")]
    InvalidSample {
        /// Where.
        condition: ImpactCondition,
        /// Why.
        reason: ValidationError,
    },
    /// A sample of a table file with invalid values.
    #[error("{path}: sample {index} at {condition} refused: {reason}")]
    InvalidSampleInFile {
        /// File.
        path: String,
        /// Position in the file's `samples`, from 0.
        index: usize,
        /// Where.
        condition: ImpactCondition,
        /// Why.
        reason: ValidationError,
    },
    /// Two samples of one condition and fidelity with different values.
    #[error(
        "{path}: sample {index} at {condition} has other values than sample {first} at the same condition and fidelity: which one is right cannot be told; remove one"
    )]
    Conflict {
        /// File.
        path: String,
        /// The later sample's position, from 0.
        index: usize,
        /// The earlier one's.
        first: usize,
        /// Where.
        condition: ImpactCondition,
    },
    /// The content does not match the file's checksum.
    #[error(
        "{path}: damaged or edited: its content's checksum is {got}, the file says {stored} (a deliberate edit is accepted once stamped: closure::table::stamp)"
    )]
    Checksum {
        /// File.
        path: String,
        /// The content's checksum.
        got: String,
        /// The one in the file (empty: none).
        stored: String,
    },
    /// A response that carries a failure, not values.
    #[error("request {request_id} failed and is not a sample: {reason}")]
    FailedResponse {
        /// Request.
        request_id: u64,
        /// The failure.
        reason: String,
    },
}

/// Samples of one material pair.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosureTable {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// Protocol version of the samples.
    pub protocol_version: u16,
    /// Target card name.
    pub target: String,
    /// Sediment card name.
    pub sediment: String,
    /// Samples, in insertion order.
    pub samples: Vec<Sample>,
}

impl ClosureTable {
    /// An empty table for a pair.
    pub fn new(target: &str, sediment: &str) -> Self {
        Self {
            format: FORMAT_NAME.into(),
            format_version: FORMAT_VERSION,
            protocol_version: protocol::PROTOCOL_VERSION,
            target: target.into(),
            sediment: sediment.into(),
            samples: Vec::new(),
        }
    }

    /// Adds a sample after validating it. Returns `false` (and changes nothing) when a
    /// sample with the same condition and fidelity is already there.
    pub fn insert(&mut self, s: Sample) -> Result<bool, TableError> {
        s.condition
            .validate()
            .map_err(|e| TableError::InvalidSample {
                condition: s.condition,
                reason: e,
            })?;
        s.values.validate().map_err(|e| TableError::InvalidSample {
            condition: s.condition,
            reason: e,
        })?;
        if self
            .samples
            .iter()
            .any(|o| o.condition == s.condition && o.provenance.fidelity == s.provenance.fidelity)
        {
            return Ok(false);
        }
        self.samples.push(s);
        Ok(true)
    }

    /// A sample from a successful response.
    pub fn sample_from(resp: &ClosureResponse) -> Result<Sample, TableError> {
        let values = resp.outcome().map_err(|f| TableError::FailedResponse {
            request_id: resp.request_id,
            reason: f.to_string(),
        })?;
        Ok(Sample {
            condition: resp.condition,
            values,
            provenance: Provenance {
                fidelity: resp.fidelity,
                node_id: resp.node_id.clone(),
                request_id: resp.request_id,
                wall_time: resp.wall_time,
                protocol_version: protocol::PROTOCOL_VERSION,
                solver: resp.solver.clone(),
            },
        })
    }

    /// Writes the table as pretty JSON (to a temporary file, then renamed, so a crash never
    /// leaves half a table).
    pub fn save(&self, path: &Path) -> Result<(), TableError> {
        let io = |e| TableError::Io {
            path: path.display().to_string(),
            cause: e,
        };
        let parse = |e: serde_json::Error| TableError::Parse {
            path: path.display().to_string(),
            reason: e.to_string(),
        };
        let mut doc = serde_json::to_value(self).map_err(parse)?;
        stamp(&mut doc);
        let json = serde_json::to_vec_pretty(&doc).map_err(parse)?;
        protocol::files::replace_atomically(path, &path.with_extension("tmp-write"), &json)
            .map_err(io)
    }

    /// Reads and validates a table file.
    pub fn load(path: &Path) -> Result<Self, TableError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| TableError::Io {
            path: p.clone(),
            cause: e,
        })?;
        Self::from_bytes(&bytes, &p)
    }

    /// Reads and validates a table from the bytes of a file; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, TableError> {
        let p = origin.to_string();
        let v: serde_json::Value =
            serde_json::from_slice(bytes).map_err(|e| TableError::Parse {
                path: p.clone(),
                reason: e.to_string(),
            })?;
        let name = v
            .get("format")
            .and_then(|x| x.as_str())
            .unwrap_or("")
            .to_string();
        let ver = v
            .get("format_version")
            .and_then(|x| x.as_u64())
            .unwrap_or(0) as u32;
        if name != FORMAT_NAME || ver != FORMAT_VERSION {
            return Err(TableError::FormatVersion {
                path: p,
                name,
                got: ver,
            });
        }
        let mut v = v;
        let stored = v
            .as_object_mut()
            .and_then(|o| o.remove("checksum"))
            .and_then(|c| c.as_str().map(str::to_string))
            .unwrap_or_default();
        let got = content_checksum(&v);
        if stored != got {
            return Err(TableError::Checksum {
                path: p,
                got,
                stored,
            });
        }
        let t: ClosureTable = serde_json::from_value(v).map_err(|e| TableError::Parse {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        if t.protocol_version != protocol::PROTOCOL_VERSION {
            return Err(TableError::ProtocolVersion {
                path: p,
                got: t.protocol_version,
                expected: protocol::PROTOCOL_VERSION,
            });
        }
        let mut checked = ClosureTable::new(&t.target, &t.sediment);
        for (index, s) in t.samples.into_iter().enumerate() {
            // A second sample of one condition and fidelity: the same values are kept
            // once; other values are a conflict the file must not hide.
            if let Some(first) = checked.samples.iter().position(|o| {
                o.condition == s.condition && o.provenance.fidelity == s.provenance.fidelity
            }) {
                if checked.samples[first].values != s.values {
                    return Err(TableError::Conflict {
                        path: p,
                        index,
                        first,
                        condition: s.condition,
                    });
                }
                continue;
            }
            checked.insert(s).map_err(|e| match e {
                TableError::InvalidSample { condition, reason } => {
                    TableError::InvalidSampleInFile {
                        path: p.clone(),
                        index,
                        condition,
                        reason,
                    }
                }
                other => other,
            })?;
        }
        Ok(checked)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(speed: f64, rate: f64) -> Sample {
        Sample {
            condition: ImpactCondition {
                speed,
                angle: 45.0,
                diameter: 1e-4,
            },
            values: ClosureValues {
                restitution_normal: 0.3,
                restitution_tangential: 0.8,
                erosion_rate: rate,
                restitution_normal_stderr: 0.0,
                restitution_tangential_stderr: 0.0,
                erosion_rate_stderr: 0.0,
                incubation_mass: 0.0,
                impacts_simulated: 0,
            },
            provenance: Provenance {
                fidelity: Fidelity::Correlation,
                node_id: "n".into(),
                request_id: 1,
                wall_time: 0.0,
                protocol_version: protocol::PROTOCOL_VERSION,
                solver: String::new(),
            },
        }
    }

    #[test]
    fn bad_samples_are_refused() {
        let mut t = ClosureTable::new("a", "b");
        assert!(t.insert(sample(10.0, f64::NAN)).is_err());
        assert!(t.insert(sample(10.0, -1.0)).is_err());
        assert!(t.insert(sample(-1.0, 1e-6)).is_err());
        assert!(t.samples.is_empty());
    }

    #[test]
    fn no_flip_in_a_table_file_is_read_as_samples() {
        let dir = std::env::temp_dir().join(format!("closure-flip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.json");
        let mut t = ClosureTable::new("copper-c1020", "silica");
        for k in 0..20 {
            t.insert(sample(10.0 + k as f64, 1e-6 * (1.0 + k as f64)))
                .unwrap();
        }
        t.save(&p).unwrap();
        let good = std::fs::read(&p).unwrap();
        let mut seed = 3u64;
        let mut next = |n: usize| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as usize % n
        };
        let (mut refused, mut same) = (0, 0);
        for case in 0..300 {
            let mut bad = good.clone();
            let at = next(bad.len());
            if case % 6 == 0 {
                bad.truncate(at);
            } else {
                bad[at] ^= 1 << next(8);
            }
            std::fs::write(&p, &bad).unwrap();
            match ClosureTable::load(&p) {
                Err(_) => refused += 1,
                // Only a flip that JSON reads back as the same document (white space).
                Ok(back) => {
                    assert_eq!(back, t, "case {case}: byte {at} served as data");
                    same += 1;
                }
            }
        }
        assert!(
            refused > 250,
            "{refused} refused, {same} read back unchanged"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn save_load_round_trip_and_version_checks() {
        let dir = std::env::temp_dir().join(format!("closure-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.json");
        let mut t = ClosureTable::new("copper-c1020", "silica");
        t.insert(sample(10.0, 1e-6)).unwrap();
        t.insert(sample(20.0, 4e-6)).unwrap();
        t.save(&p).unwrap();
        assert_eq!(ClosureTable::load(&p).unwrap(), t);

        let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        v["format_version"] = 99.into();
        std::fs::write(&p, v.to_string()).unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::FormatVersion { got: 99, .. })
        ));
        v["format_version"] = FORMAT_VERSION.into();
        v["protocol_version"] = 7.into();
        stamp(&mut v);
        std::fs::write(&p, v.to_string()).unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::ProtocolVersion { got: 7, .. })
        ));
        v["protocol_version"] = protocol::PROTOCOL_VERSION.into();
        v["samples"][0]["values"]["erosion_rate"] = (-1.0).into();
        // Unstamped, the edit reads as damage; stamped, the sample is refused by value.
        std::fs::write(&p, v.to_string()).unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::Checksum { .. })
        ));
        stamp(&mut v);
        std::fs::write(&p, v.to_string()).unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::InvalidSampleInFile { index: 0, .. })
        ));
        // A conflicting duplicate is refused, naming both samples.
        let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        v["samples"][0]["values"]["erosion_rate"] = (1e-6).into();
        let mut twin = v["samples"][0].clone();
        twin["values"]["erosion_rate"] = (2e-6).into();
        v["samples"].as_array_mut().unwrap().push(twin);
        stamp(&mut v);
        std::fs::write(&p, v.to_string()).unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::Conflict {
                index: 2,
                first: 0,
                ..
            })
        ));
        std::fs::write(&p, b"{not json").unwrap();
        assert!(matches!(
            ClosureTable::load(&p),
            Err(TableError::Parse { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
