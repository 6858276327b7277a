//! The macro-scale node. For now: the [`dispatch::Dispatcher`] that sends closure
//! requests to micro-nodes (launched by hand or spawned on demand by the
//! [`pool::WorkerPool`]) and collects their answers, the closure jobs built on it
//! (`macro-node closure sweep` and `closure query`), the [`refine`] driver that grows a
//! table where a ledger of impacts needs it (`closure refine`), and the [`study`] that
//! measures it against uniform grids on known truths (`closure study`).
//!
//! ```no_run
//! use macro_node::dispatch::{Dispatcher, DispatchOptions};
//! use protocol::{transport::MemoryBus, *};
//! use std::{sync::Arc, time::Duration};
//! let bus = Arc::new(MemoryBus::new());
//! let mut d = Dispatcher::new(bus, Topics::new("doc").unwrap(), "run1", DispatchOptions::default(), None).unwrap();
//! let cu = MaterialCard::builtin("copper-c1020").unwrap();
//! let sand = SedimentCard::builtin("silica").unwrap();
//! d.submit(ImpactCondition { speed: 10.0, angle: 30.0, diameter: 1e-4 }, &cu, &sand, Fidelity::Correlation);
//! while d.pending() > 0 {
//!     for r in d.poll(Duration::from_millis(100)).unwrap() { println!("{}", r.erosion_rate); }
//! }
//! ```

pub mod dispatch;
pub mod figures;
pub mod flow;
pub mod pool;
pub mod probe;
pub mod refine;
pub mod resume;
pub mod rng;
pub mod run;
pub mod scene;
pub mod sediment;
pub mod study;
pub mod sweep;
