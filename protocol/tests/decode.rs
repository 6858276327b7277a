//! Strict decoding: each malformed payload gives its own error; random bytes never panic.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

mod common;

use proptest::prelude::*;
use protocol::envelope::{self, DEFAULT_MAX_SIZE, DecodeError, Header};
use protocol::*;

const H: Header = Header {
    sequence: 1,
    sim_time: 0.0,
    publisher: 9,
};

fn valid() -> Vec<u8> {
    envelope::encode(&common::all()[0], H)
}

#[test]
fn empty_is_its_own_error() {
    assert_eq!(
        envelope::decode(&[], DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::Empty
    );
}

#[test]
fn wrong_magic() {
    let mut b = valid();
    b[0] = b'X';
    assert!(matches!(
        envelope::decode(&b, DEFAULT_MAX_SIZE),
        Err(DecodeError::BadMagic { .. })
    ));
    assert!(matches!(
        envelope::decode(b"garbage", DEFAULT_MAX_SIZE),
        Err(DecodeError::BadMagic { .. })
    ));
}

#[test]
fn version_mismatch() {
    let mut b = valid();
    b[4] = 99;
    assert_eq!(
        envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::VersionMismatch {
            got: 99,
            expected: PROTOCOL_VERSION
        }
    );
}

#[test]
fn unknown_kind() {
    let mut b = valid();
    b[6] = 200;
    assert_eq!(
        envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::UnknownKind(200)
    );
}

#[test]
fn trailing_bytes() {
    let mut b = valid();
    b.push(0);
    assert_eq!(
        envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::TrailingBytes(1)
    );
}

#[test]
fn trailing_bytes_inside_declared_body() {
    // Body length claims one byte more than the message uses.
    let mut b = valid();
    b.push(0);
    let len = u32::from_le_bytes(b[32..36].try_into().unwrap()) + 1;
    b[32..36].copy_from_slice(&len.to_le_bytes());
    assert_eq!(
        envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::TrailingBytes(1)
    );
}

#[test]
fn truncated() {
    let b = valid();
    assert!(matches!(
        envelope::decode(&b[..b.len() - 1], DEFAULT_MAX_SIZE),
        Err(DecodeError::Truncated { .. })
    ));
    assert!(matches!(
        envelope::decode(&b[..10], DEFAULT_MAX_SIZE),
        Err(DecodeError::Truncated { .. })
    ));
}

#[test]
fn oversize_default_and_configurable() {
    let big = vec![0u8; 2 << 20];
    assert_eq!(
        envelope::decode(&big, DEFAULT_MAX_SIZE).unwrap_err(),
        DecodeError::Oversize {
            len: 2 << 20,
            limit: DEFAULT_MAX_SIZE
        }
    );
    let b = valid();
    assert!(matches!(
        envelope::decode(&b, 64),
        Err(DecodeError::Oversize { .. })
    ));
    // A header announcing a huge body is refused before anything is allocated.
    let mut h = valid();
    h.truncate(36);
    h[32..36].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        envelope::decode(&h, DEFAULT_MAX_SIZE),
        Err(DecodeError::Oversize { .. })
    ));
}

#[test]
fn wrong_body_for_kind() {
    let mut b = envelope::encode(&common::all()[4], H); // RunStatus body
    b[6] = MessageKind::ClosureRequest as u8;
    assert!(matches!(
        envelope::decode(&b, DEFAULT_MAX_SIZE),
        Err(DecodeError::Body { .. } | DecodeError::TrailingBytes(_))
    ));
}

fn arb_condition() -> impl Strategy<Value = ImpactCondition> {
    (0.01f64..500.0, 0.1f64..90.0, 1e-6f64..1e-2).prop_map(|(speed, angle, diameter)| {
        ImpactCondition {
            speed,
            angle,
            diameter,
        }
    })
}

fn arb_fidelity() -> impl Strategy<Value = Fidelity> {
    prop_oneof![
        Just(Fidelity::Correlation),
        (1u32..64, 1u32..400, 0.001f64..1.0, any::<u64>()).prop_map(
            |(resolution, max_impacts, tolerance, seed)| Fidelity::Fvpm {
                resolution,
                max_impacts,
                tolerance,
                seed
            }
        ),
    ]
}

proptest! {
    #[test]
    fn request_round_trips(id in any::<u64>(), node in "[a-z0-9_-]{1,20}", c in arb_condition(), f in arb_fidelity(),
                           seq in any::<u64>(), t in any::<f64>()) {
        let mut r = common::request();
        r.request_id = id; r.node_id = node; r.condition = c; r.fidelity = f;
        let m = Message::ClosureRequest(r);
        let h = Header { sequence: seq, sim_time: t, publisher: id ^ seq };
        let b = envelope::encode(&m, h);
        let (dh, back) = envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap();
        prop_assert_eq!(back, m);
        prop_assert_eq!(dh.sequence, seq);
        prop_assert_eq!(dh.sim_time.to_bits(), t.to_bits());
    }

    #[test]
    fn status_round_trips(queued in proptest::collection::vec(any::<u64>(), 0..50), p in 0.0f64..1.0, served in any::<u64>()) {
        let mut s = common::status();
        s.queued = queued; s.progress = p; s.served = served;
        let m = Message::NodeStatus(s);
        let b = envelope::encode(&m, H);
        prop_assert_eq!(envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap().1, m);
    }

    #[test]
    fn response_round_trips(en in 0.0f64..1.0, et in 0.0f64..1.0, rate in 0.0f64..1.0, c in arb_condition()) {
        let mut r = common::response();
        r.restitution_normal = en; r.restitution_tangential = et; r.erosion_rate = rate; r.condition = c;
        let m = Message::ClosureResponse(r);
        let b = envelope::encode(&m, H);
        prop_assert_eq!(envelope::decode(&b, DEFAULT_MAX_SIZE).unwrap().1, m);
    }

    #[test]
    fn random_bytes_never_panic(b in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let _ = envelope::decode(&b, DEFAULT_MAX_SIZE);
    }

    #[test]
    fn random_bodies_behind_a_valid_header_never_panic(kind in 1u8..=5, body in proptest::collection::vec(any::<u8>(), 0..600)) {
        let mut b = valid();
        b.truncate(36);
        b[6] = kind;
        b[32..36].copy_from_slice(&(body.len() as u32).to_le_bytes());
        b.extend_from_slice(&body);
        let _ = envelope::decode(&b, DEFAULT_MAX_SIZE);
    }

    #[test]
    fn mutated_valid_payloads_never_panic(pos in 0usize..400, byte in any::<u8>(), cut in 0usize..400) {
        let mut b = valid();
        let p = pos % b.len();
        b[p] = byte;
        b.truncate(b.len() - cut.min(b.len()));
        let _ = envelope::decode(&b, DEFAULT_MAX_SIZE);
    }
}
