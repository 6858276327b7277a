//! Protocol of the erosion co-simulation: message types, material cards, the strict
//! versioned envelope, the topic key space, and the transports that carry it.
//!
//! Main types: [`Message`] (every message, [`ClosureRequest`] and [`ClosureResponse`]
//! among them), [`envelope`] (`encode`/`decode`), [`Topics`], and the
//! [`transport::Transport`] trait with its iceoryx2, zenoh and in-memory backends.
//!
//! ```
//! use protocol::{envelope, ImpactCondition, Message, MaterialCard, SedimentCard, Fidelity, ClosureRequest};
//! let req = ClosureRequest {
//!     request_id: 1, node_id: "m1".into(), run_id: "r".into(),
//!     condition: ImpactCondition { speed: 10.0, angle: 90.0, diameter: 1e-4 },
//!     target: MaterialCard::builtin("copper-c1020").unwrap(),
//!     sediment: SedimentCard::builtin("silica").unwrap(),
//!     fidelity: Fidelity::Correlation,
//! };
//! req.validate().unwrap();
//! let mut stamp = envelope::Stamper::new();
//! let bytes = stamp.encode(&Message::ClosureRequest(req.clone()), 0.0);
//! let (_, back) = envelope::decode(&bytes, envelope::DEFAULT_MAX_SIZE).unwrap();
//! assert_eq!(back, Message::ClosureRequest(req));
//! ```

pub mod cards;
pub mod cli;
pub mod envelope;
pub mod files;
pub mod messages;
pub mod rng;
pub mod topics;
pub mod transport;

pub use cards::{
    JohnsonCookDamage, JohnsonCookStrength, MaterialCard, MieGruneisen, SedimentCard, ThermalData,
};
pub use envelope::{DecodeError, Header, PROTOCOL_VERSION};
pub use messages::*;
pub use topics::Topics;
