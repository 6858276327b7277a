//! The micro-scale node: answers closure requests addressed to it.
//!
//! * [`compute::compute`]: one closure in-process: the `correlation` fidelity, or the
//!   `fvpm` fidelity's impact campaign ([`solid::campaign`]; an incubation that is not
//!   over, or an unphysical mean, is answered as a typed failure, never a number);
//! * [`serve::serve`]: the serving loop (queue, worker, heartbeats, graceful stop);
//! * [`solid`]: the solid's constitutive models (Mie-Grüneisen, Johnson-Cook strength
//!   and damage, radial return with the Jaumann rate, heating), each pinned by a
//!   doctest, the total-Lagrangian FVPM solid on the `fvpm` crate, one impact against
//!   Hertz, and the campaigns.
//!
//! ```
//! use micro_node::compute::{compute, Control};
//! use protocol::*;
//! let req = ClosureRequest {
//!     request_id: 1, node_id: "local".into(), run_id: "doc".into(),
//!     condition: ImpactCondition { speed: 10.0, angle: 90.0, diameter: 1e-4 },
//!     target: MaterialCard::builtin("copper-c1020").unwrap(),
//!     sediment: SedimentCard::builtin("silica").unwrap(),
//!     fidelity: Fidelity::Correlation,
//! };
//! let r = compute(&req, "local", &Control::default());
//! assert!(r.failure.is_none() && r.erosion_rate > 0.0);
//! ```

pub mod compute;
pub mod knobs;
pub mod serve;
pub mod solid;
