//! One closure, computed in-process: the fidelity chosen by the request, or a typed
//! failure. Used by `micro-node run` and by the serving loop.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use protocol::{ClosureFailure, ClosureRequest, ClosureResponse, Fidelity};

/// What a computation can watch and report.
#[derive(Debug, Default)]
pub struct Control {
    /// Set to ask the computation to stop; it then answers `Interrupted`.
    pub cancel: AtomicBool,
    /// Progress 0-1, as f64 bits.
    pub progress: AtomicU64,
    /// Artificial delay before computing (tests use it to hold a request), ms.
    pub test_delay_ms: AtomicU64,
}

impl Control {
    /// Current progress, 0-1.
    pub fn progress(&self) -> f64 {
        f64::from_bits(self.progress.load(Ordering::Relaxed))
    }
    fn set_progress(&self, p: f64) {
        self.progress.store(p.to_bits(), Ordering::Relaxed);
    }
}

/// Computes `req` on node `node_id`.
pub fn compute(req: &ClosureRequest, node_id: &str, ctl: &Control) -> ClosureResponse {
    let t0 = Instant::now();
    ctl.set_progress(0.0);
    if let Err(e) = req.validate() {
        return ClosureResponse::failed(
            req,
            node_id,
            ClosureFailure::InvalidRequest {
                reason: e.to_string(),
            },
            0.0,
        );
    }
    let delay = Duration::from_millis(ctl.test_delay_ms.load(Ordering::Relaxed));
    while t0.elapsed() < delay {
        if ctl.cancel.load(Ordering::Relaxed) {
            return ClosureResponse::failed(
                req,
                node_id,
                ClosureFailure::Interrupted {
                    node_id: node_id.into(),
                },
                t0.elapsed().as_secs_f64(),
            );
        }
        ctl.set_progress(t0.elapsed().as_secs_f64() / delay.as_secs_f64() * 0.99);
        std::thread::sleep(Duration::from_millis(10).min(delay.saturating_sub(t0.elapsed())));
    }
    let out = match req.fidelity {
        Fidelity::Correlation => closure::correlation::evaluate(&req.condition, &req.target, &req.sediment)
            .map_err(|e| ClosureFailure::InvalidRequest { reason: e.to_string() }),
        Fidelity::Fvpm { .. } => Err(ClosureFailure::Unsupported {
            what: "fidelity fvpm: the FVPM impact campaign is not built yet; use --fidelity correlation".into(),
        }),
    };
    ctl.set_progress(1.0);
    let wall = t0.elapsed().as_secs_f64();
    match out {
        Ok(v) => ClosureResponse::success(req, node_id, v, wall),
        Err(f) => ClosureResponse::failed(req, node_id, f, wall),
    }
}

/// Fidelities this build computes.
pub fn capabilities() -> protocol::Capabilities {
    protocol::Capabilities {
        fidelities: vec!["correlation".into()],
        protocol_version: protocol::PROTOCOL_VERSION,
    }
}
