//! The wire envelope: a fixed little-endian header, then the bincode 2 body.
//!
//! ```text
//! offset size field
//!  0      4   magic  b"ERSN"
//!  4      2   protocol version (u16)
//!  6      1   message kind (u8, see MessageKind)
//!  7      1   flags (reserved, must be 0)
//!  8      8   sequence number (u64, per publisher)
//! 16      8   simulation time, s (f64)
//! 24      8   publisher id (u64, random per publisher)
//! 32      4   body length in bytes (u32)
//! 36      n   body: the message struct, bincode 2 standard configuration
//! ```
//!
//! Decoding is strict: every way a payload can be wrong is its own [`DecodeError`].
//!
//! ```
//! use protocol::{envelope, Header, Message, RunStatus, RunPhase};
//! let msg = Message::RunStatus(RunStatus {
//!     run_id: "r1".into(), phase: RunPhase::Done, requests_total: 1, requests_done: 1,
//!     requests_pending: 0, reassignments: 0, nodes_alive: 1, sediments: 0, impacts: 0,
//! });
//! let bytes = envelope::encode(&msg, Header { sequence: 7, sim_time: 0.5, publisher: 9 });
//! let (hdr, back) = envelope::decode(&bytes, envelope::DEFAULT_MAX_SIZE).unwrap();
//! assert_eq!((hdr.sequence, back), (7, msg));
//! ```

use crate::messages::{
    ClosureRequest, ClosureResponse, ImpactBatch, Message, MessageKind, NodeStatus, RejectCounts,
    RunStatus,
};

/// First four bytes of every payload.
pub const MAGIC: [u8; 4] = *b"ERSN";
/// Protocol version this build speaks (3: a closure response says how it was computed,
/// `solver`; 2: the sediment card carries thermal data).
pub const PROTOCOL_VERSION: u16 = 3;
/// Header length, bytes.
pub const HEADER_LEN: usize = 36;
/// Default maximum payload size, bytes (1 MiB).
pub const DEFAULT_MAX_SIZE: usize = 1 << 20;

/// Per-message header fields chosen by the sender.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Header {
    /// Sequence number, per publisher, starting at 0.
    pub sequence: u64,
    /// Simulation time, s.
    pub sim_time: f64,
    /// Random id of the publisher, so that receivers can detect gaps per publisher.
    pub publisher: u64,
}

/// Header as decoded, with the kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodedHeader {
    /// Message kind.
    pub kind: MessageKind,
    /// Sender's fields.
    pub header: Header,
}

impl std::ops::Deref for DecodedHeader {
    type Target = Header;
    fn deref(&self) -> &Header {
        &self.header
    }
}

/// Why a payload was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// Zero bytes.
    #[error("empty payload")]
    Empty,
    /// The magic bytes are wrong (not an erosion message).
    #[error("bad magic {found:02x?} (expected {MAGIC:02x?})")]
    BadMagic {
        /// The first bytes found.
        found: Vec<u8>,
    },
    /// Another protocol version.
    #[error("protocol version {got}, this build speaks {expected}")]
    VersionMismatch {
        /// Version in the payload.
        got: u16,
        /// Version of this build.
        expected: u16,
    },
    /// Fewer bytes than the header or the body length needs.
    #[error("truncated payload: {len} bytes, need {need}")]
    Truncated {
        /// Bytes present.
        len: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Larger than the configured limit.
    #[error("payload of {len} bytes exceeds the limit of {limit}")]
    Oversize {
        /// Bytes present (or announced).
        len: usize,
        /// Configured limit.
        limit: usize,
    },
    /// The kind byte names no message.
    #[error("unknown message kind {0}")]
    UnknownKind(u8),
    /// Reserved flags set.
    #[error("reserved flags {0:#04x} set")]
    BadFlags(u8),
    /// Bytes after the body.
    #[error("{0} trailing bytes after the message")]
    TrailingBytes(usize),
    /// The body does not decode as its kind.
    #[error("undecodable {kind:?} body: {reason}")]
    Body {
        /// Kind announced.
        kind: MessageKind,
        /// bincode's reason.
        reason: String,
    },
    /// A message of another kind than the topic carries.
    #[error("expected {expected:?}, got {got:?}")]
    WrongKind {
        /// Kind the receiver wanted.
        expected: MessageKind,
        /// Kind found.
        got: MessageKind,
    },
}

impl DecodeError {
    /// Adds this error to the matching counter.
    pub fn count(&self, c: &mut RejectCounts) {
        match self {
            DecodeError::Empty => c.empty += 1,
            DecodeError::BadMagic { .. } => c.bad_magic += 1,
            DecodeError::VersionMismatch { .. } => c.version_mismatch += 1,
            DecodeError::Truncated { .. } => c.truncated += 1,
            DecodeError::Oversize { .. } => c.oversize += 1,
            _ => c.other += 1,
        }
    }
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

fn body<T: serde::Serialize>(v: &T) -> Vec<u8> {
    // Serialising plain structs of numbers, strings, options and vectors into a Vec cannot fail.
    bincode::serde::encode_to_vec(v, config()).unwrap_or_default()
}

/// Encodes `msg` with `header` into one payload.
pub fn encode(msg: &Message, header: Header) -> Vec<u8> {
    let b = match msg {
        Message::ClosureRequest(m) => body(m),
        Message::ClosureResponse(m) => body(m),
        Message::NodeStatus(m) => body(m),
        Message::RunStatus(m) => body(m),
        Message::ImpactBatch(m) => body(m),
    };
    let mut out = Vec::with_capacity(HEADER_LEN + b.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&PROTOCOL_VERSION.to_le_bytes());
    out.push(msg.kind() as u8);
    out.push(0);
    out.extend_from_slice(&header.sequence.to_le_bytes());
    out.extend_from_slice(&header.sim_time.to_le_bytes());
    out.extend_from_slice(&header.publisher.to_le_bytes());
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(&b);
    out
}

fn le<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}

/// Decodes the header only, checking magic, version, kind, flags, size and length.
/// Returns the header and the body slice.
pub fn decode_header(bytes: &[u8], max_size: usize) -> Result<(DecodedHeader, &[u8]), DecodeError> {
    if bytes.is_empty() {
        return Err(DecodeError::Empty);
    }
    if bytes.len() > max_size {
        return Err(DecodeError::Oversize {
            len: bytes.len(),
            limit: max_size,
        });
    }
    if bytes.len() < MAGIC.len() || bytes[..4] != MAGIC {
        return Err(DecodeError::BadMagic {
            found: bytes[..bytes.len().min(4)].to_vec(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(DecodeError::Truncated {
            len: bytes.len(),
            need: HEADER_LEN,
        });
    }
    let version = u16::from_le_bytes(le(bytes, 4));
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::VersionMismatch {
            got: version,
            expected: PROTOCOL_VERSION,
        });
    }
    let kind = MessageKind::from_u8(bytes[6]).ok_or(DecodeError::UnknownKind(bytes[6]))?;
    if bytes[7] != 0 {
        return Err(DecodeError::BadFlags(bytes[7]));
    }
    let header = Header {
        sequence: u64::from_le_bytes(le(bytes, 8)),
        sim_time: f64::from_le_bytes(le(bytes, 16)),
        publisher: u64::from_le_bytes(le(bytes, 24)),
    };
    let len = u32::from_le_bytes(le(bytes, 32)) as usize;
    let need = HEADER_LEN + len;
    if need > max_size {
        return Err(DecodeError::Oversize {
            len: need,
            limit: max_size,
        });
    }
    if bytes.len() < need {
        return Err(DecodeError::Truncated {
            len: bytes.len(),
            need,
        });
    }
    if bytes.len() > need {
        return Err(DecodeError::TrailingBytes(bytes.len() - need));
    }
    Ok((DecodedHeader { kind, header }, &bytes[HEADER_LEN..]))
}

fn decode_body<T: serde::de::DeserializeOwned>(
    kind: MessageKind,
    b: &[u8],
) -> Result<T, DecodeError> {
    let (v, used) = bincode::serde::decode_from_slice::<T, _>(
        b,
        config().with_limit::<{ DEFAULT_MAX_SIZE * 16 }>(),
    )
    .map_err(|e| DecodeError::Body {
        kind,
        reason: e.to_string(),
    })?;
    if used != b.len() {
        return Err(DecodeError::TrailingBytes(b.len() - used));
    }
    Ok(v)
}

/// Decodes one payload.
pub fn decode(bytes: &[u8], max_size: usize) -> Result<(DecodedHeader, Message), DecodeError> {
    let (h, b) = decode_header(bytes, max_size)?;
    let msg = match h.kind {
        MessageKind::ClosureRequest => {
            Message::ClosureRequest(decode_body::<ClosureRequest>(h.kind, b)?)
        }
        MessageKind::ClosureResponse => {
            Message::ClosureResponse(decode_body::<ClosureResponse>(h.kind, b)?)
        }
        MessageKind::NodeStatus => Message::NodeStatus(decode_body::<NodeStatus>(h.kind, b)?),
        MessageKind::RunStatus => Message::RunStatus(decode_body::<RunStatus>(h.kind, b)?),
        MessageKind::ImpactBatch => Message::ImpactBatch(decode_body::<ImpactBatch>(h.kind, b)?),
    };
    Ok((h, msg))
}

/// Stamps outgoing messages with a publisher id and consecutive sequence numbers.
#[derive(Debug)]
pub struct Stamper {
    publisher: u64,
    next: u64,
}

impl Stamper {
    /// A stamper with a fresh random publisher id.
    pub fn new() -> Self {
        Self {
            publisher: random_u64(),
            next: 0,
        }
    }

    /// Encodes `msg` with the next sequence number.
    pub fn encode(&mut self, msg: &Message, sim_time: f64) -> Vec<u8> {
        let h = Header {
            sequence: self.next,
            sim_time,
            publisher: self.publisher,
        };
        self.next += 1;
        encode(msg, h)
    }
}

impl Default for Stamper {
    fn default() -> Self {
        Self::new()
    }
}

/// A random u64 from the OS hasher seed, the clock and the process id (no extra dependency).
pub fn random_u64() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    if let Ok(d) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(d.as_nanos());
    }
    h.finish()
}
