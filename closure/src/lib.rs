//! What the macro-node knows about impacts: the closure table and the analytic
//! correlation that is its prior and the baseline of the multiscale result.
//!
//! * [`correlation::evaluate`]: restitution from Thornton's elastic-plastic contact
//!   theory ([`thornton`]) and erosion rate from Oka (2005) ([`oka`]);
//! * [`table::ClosureTable`]: samples with provenance, validated, saved as versioned JSON;
//! * [`interp::Interpolator`]: the table's answer at any condition, with its statistical
//!   and interpolation error, the local power law in speed, and an explicit
//!   extrapolation policy (at most 200 ns a lookup: `cargo bench -p closure --bench lookup`);
//! * [`refine`]: coverage of a ledger of impacts, the estimated error of its total eroded
//!   mass, and the next samples to ask for, ranked by benefit over cost.
//!
//! ```
//! use protocol::{ImpactCondition, MaterialCard, SedimentCard};
//! let v = closure::correlation::evaluate(
//!     &ImpactCondition { speed: 10.0, angle: 30.0, diameter: 1e-4 },
//!     &MaterialCard::builtin("copper-c1020").unwrap(),
//!     &SedimentCard::builtin("silica").unwrap(),
//! ).unwrap();
//! assert!(v.erosion_rate > 0.0 && v.restitution_normal < 1.0);
//! ```

pub mod correlation;
pub mod interp;
pub mod oka;
pub mod refine;
pub mod table;
pub mod thornton;
