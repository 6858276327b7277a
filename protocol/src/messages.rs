//! Message types carried on the bus. Every field is SI and names its unit.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::cards::{MaterialCard, SedimentCard};

/// A value that failed validation: which field, its value and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid {field} = {value}: {reason}")]
pub struct ValidationError {
    /// Dotted path of the offending field.
    pub field: String,
    /// The value found.
    pub value: f64,
    /// What the value must satisfy.
    pub reason: String,
}

impl ValidationError {
    /// Builds an error for `field`.
    pub fn new(field: impl Into<String>, value: f64, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value,
            reason: reason.into(),
        }
    }
}

/// One impact of a sediment on a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ImpactCondition {
    /// Impact speed, m/s (magnitude of the sediment velocity at contact).
    pub speed: f64,
    /// Impact angle, degrees measured from the surface (90 = normal incidence).
    pub angle: f64,
    /// Sediment diameter, m.
    pub diameter: f64,
}

/// Fastest impact any model here is built for, m/s: sediment impacts in hydraulic
/// machines and slurry tests stay below ~200 m/s; past ~1 km/s (a quarter of copper's
/// bulk sound speed) an impact is a hypervelocity one (shock melting, jetting) that
/// neither Oka's correlation nor the micro-node's Johnson-Cook solid describes.
pub const MAX_SPEED: f64 = 1000.0;

/// Smallest sediment, m: below 1 µm Brownian motion and surface forces rival the drag
/// the transport models (and clay does not erode metal by impact).
pub const MIN_DIAMETER: f64 = 1e-6;

/// Largest sediment, m: 10 mm is gravel, past the dilute suspension of small grains the
/// transport and closure models assume.
pub const MAX_DIAMETER: f64 = 1e-2;

/// Coarsest FVPM sample, solid particles per sediment diameter.
pub const MIN_RESOLUTION: u32 = 2;

/// Finest FVPM sample, solid particles per sediment diameter (64: ~10⁸ particles, past
/// this machine's memory).
pub const MAX_RESOLUTION: u32 = 64;

/// Impacts faster than this share of the target's bulk sound speed are refused for that
/// target (with [`MAX_SPEED`] the tighter of the two applies).
pub const MAX_SPEED_OVER_SOUND: f64 = 0.25;

/// Checks a sediment diameter (`field`, m): finite, within [`MIN_DIAMETER`] and
/// [`MAX_DIAMETER`].
pub fn validate_diameter(field: &str, d: f64) -> Result<(), ValidationError> {
    if !(d.is_finite() && d > 0.0) {
        return Err(ValidationError::new(field, d, "must be finite and > 0 m"));
    }
    if !(MIN_DIAMETER..=MAX_DIAMETER).contains(&d) {
        return Err(ValidationError::new(
            field,
            d,
            format!(
                "must lie in [{MIN_DIAMETER:e}, {MAX_DIAMETER:e}] m (protocol::MIN_DIAMETER..MAX_DIAMETER: silt to fine gravel, the sediments the transport and closure models are built for)"
            ),
        ));
    }
    Ok(())
}

/// Checks an FVPM resolution (`field`, solid particles per sediment diameter): within
/// [`MIN_RESOLUTION`] and [`MAX_RESOLUTION`].
pub fn validate_resolution(field: &str, r: f64) -> Result<(), ValidationError> {
    if !(r.is_finite() && (MIN_RESOLUTION as f64..=MAX_RESOLUTION as f64).contains(&r)) {
        return Err(ValidationError::new(
            field,
            r,
            format!(
                "must lie in {MIN_RESOLUTION}..={MAX_RESOLUTION} particles per sediment diameter (protocol::MIN_RESOLUTION..MAX_RESOLUTION)"
            ),
        ));
    }
    Ok(())
}

impl std::fmt::Display for ImpactCondition {
    /// `100 m/s at 30° with 0.0001 m` (what users read; `{:?}` is for logs).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} m/s at {}° with {} m",
            self.speed, self.angle, self.diameter
        )
    }
}

impl ImpactCondition {
    /// Checks 0 < speed <= [`MAX_SPEED`], 0 < angle <= 90 and [`MIN_DIAMETER`] <=
    /// diameter <= [`MAX_DIAMETER`], all finite.
    pub fn validate(&self) -> Result<(), ValidationError> {
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return Err(ValidationError::new(
                "speed",
                self.speed,
                "must be finite and > 0 m/s",
            ));
        }
        if self.speed > MAX_SPEED {
            return Err(ValidationError::new(
                "speed",
                self.speed,
                format!(
                    "must be at most {MAX_SPEED} m/s (protocol::MAX_SPEED: faster impacts are hypervelocity ones, outside every model here)"
                ),
            ));
        }
        if !(self.angle.is_finite() && self.angle > 0.0 && self.angle <= 90.0) {
            return Err(ValidationError::new(
                "angle",
                self.angle,
                "must lie in (0, 90] degrees",
            ));
        }
        validate_diameter("diameter", self.diameter)
    }

    /// [`validate`](Self::validate), and the speed at most [`MAX_SPEED_OVER_SOUND`] of
    /// the target's bulk sound speed.
    pub fn validate_for(&self, target: &crate::MaterialCard) -> Result<(), ValidationError> {
        self.validate()?;
        let limit = MAX_SPEED_OVER_SOUND * target.mie_gruneisen.c0;
        if self.speed > limit {
            return Err(ValidationError::new(
                "speed",
                self.speed,
                format!(
                    "must be at most {limit:.0} m/s for {} (a quarter of its bulk sound speed C0 = {:.0} m/s: faster impacts are hypervelocity ones)",
                    target.name, target.mie_gruneisen.c0
                ),
            ));
        }
        Ok(())
    }
}

/// How a closure is computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// Analytic: Thornton restitution and the Oka (2005) erosion correlation.
    Correlation,
    /// FVPM impact campaign on a solid sample.
    Fvpm {
        /// Solid particles per sediment diameter.
        resolution: u32,
        /// Maximum number of impacts in the campaign.
        max_impacts: u32,
        /// Requested relative standard error of the erosion rate, dimensionless.
        tolerance: f64,
        /// Seed of the impact-point random stream.
        seed: u64,
    },
}

impl Fidelity {
    /// Short name: `correlation` or `fvpm`.
    pub fn name(&self) -> &'static str {
        match self {
            Fidelity::Correlation => "correlation",
            Fidelity::Fvpm { .. } => "fvpm",
        }
    }
}

/// A request for one closure, addressed to one micro-node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ClosureRequest {
    /// Unique id chosen by the requester; responses are keyed by it.
    pub request_id: u64,
    /// Id of the micro-node that must answer (others ignore the request).
    pub node_id: String,
    /// Id of the requesting run.
    pub run_id: String,
    /// The impact condition.
    pub condition: ImpactCondition,
    /// Target material.
    pub target: MaterialCard,
    /// Sediment material.
    pub sediment: SedimentCard,
    /// How to compute it.
    pub fidelity: Fidelity,
}

impl ClosureRequest {
    /// Validates the condition and both cards.
    pub fn validate(&self) -> Result<(), ValidationError> {
        self.target.validate()?;
        self.condition.validate_for(&self.target)?;
        self.sediment.validate()?;
        if let Fidelity::Fvpm {
            resolution,
            tolerance,
            ..
        } = self.fidelity
        {
            validate_resolution("fidelity.resolution", resolution as f64)?;
            if !(tolerance.is_finite() && tolerance > 0.0) {
                return Err(ValidationError::new(
                    "fidelity.tolerance",
                    tolerance,
                    "must be finite and > 0",
                ));
            }
        }
        Ok(())
    }
}

/// Why a closure could not be computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum ClosureFailure {
    /// The node cannot compute this fidelity (yet).
    #[error("unsupported: {what}")]
    Unsupported {
        /// What is not supported.
        what: String,
    },
    /// The request was invalid.
    #[error("invalid request: {reason}")]
    InvalidRequest {
        /// What was wrong.
        reason: String,
    },
    /// The node was stopped (SIGINT/SIGTERM) before it finished; the request may be retried elsewhere.
    #[error("interrupted: node {node_id} stopped before finishing")]
    Interrupted {
        /// The node that stopped.
        node_id: String,
    },
    /// A payload of another protocol version reached the node.
    #[error("protocol version mismatch: got {got}, expected {expected}")]
    VersionMismatch {
        /// Version found in the envelope.
        got: u16,
        /// Version this node speaks.
        expected: u16,
    },
    /// The solver stopped on a violated invariant.
    #[error("solver failed: {reason}")]
    SolverFailed {
        /// What went wrong, naming the step, particle and quantity.
        reason: String,
    },
    /// The campaign would need more memory than the node may use (estimated before
    /// anything is allocated); a node with a larger limit may take it.
    #[error(
        "too large: the campaign needs about {:.2} GiB ({particles} particles), over this node's limit of {:.2} GiB (--max-memory)",
        *needed_bytes as f64 / 1073741824.0,
        *limit_bytes as f64 / 1073741824.0
    )]
    TooLarge {
        /// Estimated resident memory, bytes.
        needed_bytes: u64,
        /// The node's limit, bytes.
        limit_bytes: u64,
        /// Particles of the sample.
        particles: u64,
    },
}

impl ClosureFailure {
    /// Whether another node (or a later try) may succeed.
    pub fn is_transient(&self) -> bool {
        matches!(self, ClosureFailure::Interrupted { .. })
    }
}

/// The closure values, with their standard errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ClosureValues {
    /// Normal restitution coefficient (rebound over incoming normal velocity), dimensionless.
    pub restitution_normal: f64,
    /// Tangential restitution coefficient (rebound over incoming tangential velocity), dimensionless.
    pub restitution_tangential: f64,
    /// Steady-state erosion rate, kg of target per kg of erodent.
    pub erosion_rate: f64,
    /// Standard error of `restitution_normal`, dimensionless.
    pub restitution_normal_stderr: f64,
    /// Standard error of `restitution_tangential`, dimensionless.
    pub restitution_tangential_stderr: f64,
    /// Standard error of `erosion_rate`, kg/kg.
    pub erosion_rate_stderr: f64,
    /// Erodent mass delivered before steady-state erosion began, kg.
    pub incubation_mass: f64,
    /// Impacts simulated (0 for an analytic model).
    pub impacts_simulated: u32,
}

impl ClosureValues {
    /// Checks finiteness, restitution in [0, 1] and non-negative rates and errors.
    pub fn validate(&self) -> Result<(), ValidationError> {
        for (f, v) in [
            ("restitution_normal", self.restitution_normal),
            ("restitution_tangential", self.restitution_tangential),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(ValidationError::new(f, v, "must lie in [0, 1]"));
            }
        }
        for (f, v) in [
            ("erosion_rate", self.erosion_rate),
            ("restitution_normal_stderr", self.restitution_normal_stderr),
            (
                "restitution_tangential_stderr",
                self.restitution_tangential_stderr,
            ),
            ("erosion_rate_stderr", self.erosion_rate_stderr),
            ("incubation_mass", self.incubation_mass),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ValidationError::new(f, v, "must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

/// A micro-node's answer to a [`ClosureRequest`].
///
/// The result fields sit at the top level (so that exported JSON reads
/// `restitution_normal`, `erosion_rate`, … directly); when `failure` is set they are
/// NaN (null in JSON) and must not be used. Build with [`ClosureResponse::success`] or
/// [`ClosureResponse::failed`], read with [`ClosureResponse::outcome`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ClosureResponse {
    /// The request answered.
    pub request_id: u64,
    /// The node that answered.
    pub node_id: String,
    /// The requesting run.
    pub run_id: String,
    /// The condition computed.
    pub condition: ImpactCondition,
    /// Target card name.
    pub target: String,
    /// Sediment card name.
    pub sediment: String,
    /// Fidelity used.
    pub fidelity: Fidelity,
    /// Normal restitution coefficient, dimensionless.
    pub restitution_normal: f64,
    /// Tangential restitution coefficient, dimensionless.
    pub restitution_tangential: f64,
    /// Steady-state erosion rate, kg/kg.
    pub erosion_rate: f64,
    /// Standard error of `restitution_normal`, dimensionless.
    pub restitution_normal_stderr: f64,
    /// Standard error of `restitution_tangential`, dimensionless.
    pub restitution_tangential_stderr: f64,
    /// Standard error of `erosion_rate`, kg/kg.
    pub erosion_rate_stderr: f64,
    /// Incubation erodent mass, kg.
    pub incubation_mass: f64,
    /// Impacts simulated.
    pub impacts_simulated: u32,
    /// Wall-clock time spent computing, s (for humans; not part of any result).
    pub wall_time: f64,
    /// How the closure was computed: the solver's knobs that the request does not carry
    /// (for the `fvpm` fidelity: gradient, separation, dissipation, contact, heating, …),
    /// in one line; empty where there are none.
    pub solver: String,
    /// Set when the closure could not be computed.
    pub failure: Option<ClosureFailure>,
}

impl ClosureResponse {
    /// A successful answer to `req`.
    pub fn success(req: &ClosureRequest, node_id: &str, v: ClosureValues, wall_time: f64) -> Self {
        Self {
            request_id: req.request_id,
            node_id: node_id.to_string(),
            run_id: req.run_id.clone(),
            condition: req.condition,
            target: req.target.name.clone(),
            sediment: req.sediment.name.clone(),
            fidelity: req.fidelity,
            restitution_normal: v.restitution_normal,
            restitution_tangential: v.restitution_tangential,
            erosion_rate: v.erosion_rate,
            restitution_normal_stderr: v.restitution_normal_stderr,
            restitution_tangential_stderr: v.restitution_tangential_stderr,
            erosion_rate_stderr: v.erosion_rate_stderr,
            incubation_mass: v.incubation_mass,
            impacts_simulated: v.impacts_simulated,
            wall_time,
            solver: String::new(),
            failure: None,
        }
    }

    /// A failed answer to `req`.
    pub fn failed(
        req: &ClosureRequest,
        node_id: &str,
        failure: ClosureFailure,
        wall_time: f64,
    ) -> Self {
        let mut r = Self::success(
            req,
            node_id,
            ClosureValues {
                restitution_normal: f64::NAN,
                restitution_tangential: f64::NAN,
                erosion_rate: f64::NAN,
                restitution_normal_stderr: f64::NAN,
                restitution_tangential_stderr: f64::NAN,
                erosion_rate_stderr: f64::NAN,
                incubation_mass: f64::NAN,
                impacts_simulated: 0,
            },
            wall_time,
        );
        r.failure = Some(failure);
        r
    }

    /// A failure that answers no decodable request (e.g. a payload of another protocol
    /// version): request id 0, NaN condition, empty card names.
    pub fn unanswerable(node_id: &str, failure: ClosureFailure) -> Self {
        let nan = f64::NAN;
        Self {
            request_id: 0,
            node_id: node_id.to_string(),
            run_id: String::new(),
            condition: ImpactCondition {
                speed: nan,
                angle: nan,
                diameter: nan,
            },
            target: String::new(),
            sediment: String::new(),
            fidelity: Fidelity::Correlation,
            restitution_normal: nan,
            restitution_tangential: nan,
            erosion_rate: nan,
            restitution_normal_stderr: nan,
            restitution_tangential_stderr: nan,
            erosion_rate_stderr: nan,
            incubation_mass: nan,
            impacts_simulated: 0,
            wall_time: 0.0,
            solver: String::new(),
            failure: Some(failure),
        }
    }

    /// The values, or the failure.
    pub fn outcome(&self) -> Result<ClosureValues, &ClosureFailure> {
        match &self.failure {
            Some(f) => Err(f),
            None => Ok(ClosureValues {
                restitution_normal: self.restitution_normal,
                restitution_tangential: self.restitution_tangential,
                erosion_rate: self.erosion_rate,
                restitution_normal_stderr: self.restitution_normal_stderr,
                restitution_tangential_stderr: self.restitution_tangential_stderr,
                erosion_rate_stderr: self.erosion_rate_stderr,
                incubation_mass: self.incubation_mass,
                impacts_simulated: self.impacts_simulated,
            }),
        }
    }
}

/// What a micro-node is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NodeState {
    /// Waiting for work.
    Idle,
    /// Computing a request.
    Busy,
    /// Shutting down; takes no more work.
    Stopping,
}

/// Payloads a node refused, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct RejectCounts {
    /// Empty payloads.
    pub empty: u64,
    /// Payloads without the protocol magic.
    pub bad_magic: u64,
    /// Payloads of another protocol version.
    pub version_mismatch: u64,
    /// Payloads shorter than their header says.
    pub truncated: u64,
    /// Payloads above the size limit.
    pub oversize: u64,
    /// Anything else: unknown kind, trailing bytes, undecodable or invalid body, wrong kind.
    pub other: u64,
}

impl RejectCounts {
    /// All payloads refused.
    pub fn total(&self) -> u64 {
        self.empty
            + self.bad_magic
            + self.version_mismatch
            + self.truncated
            + self.oversize
            + self.other
    }
}

/// "none", or the non-zero counts by reason: "2 truncated, 1 other".
impl std::fmt::Display for RejectCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = [
            (self.empty, "empty"),
            (self.bad_magic, "bad magic"),
            (self.version_mismatch, "version mismatch"),
            (self.truncated, "truncated"),
            (self.oversize, "oversize"),
            (self.other, "other"),
        ]
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, what)| format!("{n} {what}"))
        .collect();
        if parts.is_empty() {
            f.write_str("none")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}

/// What a micro-node can do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Capabilities {
    /// Fidelities it computes (`correlation`, `fvpm`).
    pub fidelities: Vec<String>,
    /// Protocol version it speaks.
    pub protocol_version: u16,
}

/// Heartbeat of a micro-node, published at 1 Hz and on every state change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct NodeStatus {
    /// Node id.
    pub node_id: String,
    /// Host name.
    pub host: String,
    /// Process id.
    pub pid: u32,
    /// Idle, busy or stopping.
    pub state: NodeState,
    /// Request being computed, if busy.
    pub request_id: Option<u64>,
    /// Progress of the current request, 0-1.
    pub progress: f64,
    /// Requests waiting in this node's queue, in order.
    pub queued: Vec<u64>,
    /// Requests answered since start.
    pub served: u64,
    /// Payloads refused since start.
    pub rejected: RejectCounts,
    /// What the node can compute.
    pub capabilities: Capabilities,
}

/// Phase of a macro-node run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RunPhase {
    /// Starting up.
    Starting,
    /// Filling a closure table.
    Sweeping,
    /// Tracking sediments.
    Transport,
    /// Refining the closure table.
    Refining,
    /// Finished.
    Done,
    /// Stopped on an error.
    Failed,
}

/// Progress of a macro-node run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RunStatus {
    /// Run id.
    pub run_id: String,
    /// Phase.
    pub phase: RunPhase,
    /// Closure requests submitted so far.
    pub requests_total: u64,
    /// Requests answered (success or permanent failure).
    pub requests_done: u64,
    /// Requests not yet answered.
    pub requests_pending: u64,
    /// Requests re-assigned after a node died, stopped or lost them.
    pub reassignments: u64,
    /// Micro-nodes alive.
    pub nodes_alive: u32,
    /// Sediments injected.
    pub sediments: u64,
    /// Wall impacts recorded.
    pub impacts: u64,
}

/// One wall impact, as recorded by the macro-node.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ImpactRecord {
    /// Index of the wall particle hit.
    pub wall_particle: u32,
    /// The impact condition.
    pub condition: ImpactCondition,
    /// Sediment mass, kg.
    pub mass: f64,
}

/// A batch of wall impacts (optional impact stream).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ImpactBatch {
    /// Run id.
    pub run_id: String,
    /// Impacts in this batch.
    pub impacts: Vec<ImpactRecord>,
}

/// Every message of the protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum Message {
    /// See [`ClosureRequest`].
    ClosureRequest(ClosureRequest),
    /// See [`ClosureResponse`].
    ClosureResponse(ClosureResponse),
    /// See [`NodeStatus`].
    NodeStatus(NodeStatus),
    /// See [`RunStatus`].
    RunStatus(RunStatus),
    /// See [`ImpactBatch`].
    ImpactBatch(ImpactBatch),
}

/// The kind byte of the envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum MessageKind {
    /// [`ClosureRequest`].
    ClosureRequest = 1,
    /// [`ClosureResponse`].
    ClosureResponse = 2,
    /// [`NodeStatus`].
    NodeStatus = 3,
    /// [`RunStatus`].
    RunStatus = 4,
    /// [`ImpactBatch`].
    ImpactBatch = 5,
}

impl MessageKind {
    /// All kinds.
    pub const ALL: [MessageKind; 5] = [
        MessageKind::ClosureRequest,
        MessageKind::ClosureResponse,
        MessageKind::NodeStatus,
        MessageKind::RunStatus,
        MessageKind::ImpactBatch,
    ];

    /// From the envelope byte.
    pub fn from_u8(b: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u8 == b)
    }

    /// The Rust type name, used as the MCAP schema name.
    pub fn type_name(self) -> &'static str {
        match self {
            MessageKind::ClosureRequest => "ClosureRequest",
            MessageKind::ClosureResponse => "ClosureResponse",
            MessageKind::NodeStatus => "NodeStatus",
            MessageKind::RunStatus => "RunStatus",
            MessageKind::ImpactBatch => "ImpactBatch",
        }
    }

    /// The JSON Schema of this kind's message type.
    pub fn json_schema(self) -> serde_json::Value {
        let s = match self {
            MessageKind::ClosureRequest => schemars::schema_for!(ClosureRequest),
            MessageKind::ClosureResponse => schemars::schema_for!(ClosureResponse),
            MessageKind::NodeStatus => schemars::schema_for!(NodeStatus),
            MessageKind::RunStatus => schemars::schema_for!(RunStatus),
            MessageKind::ImpactBatch => schemars::schema_for!(ImpactBatch),
        };
        s.to_value()
    }
}

impl Message {
    /// The envelope kind of this message.
    pub fn kind(&self) -> MessageKind {
        match self {
            Message::ClosureRequest(_) => MessageKind::ClosureRequest,
            Message::ClosureResponse(_) => MessageKind::ClosureResponse,
            Message::NodeStatus(_) => MessageKind::NodeStatus,
            Message::RunStatus(_) => MessageKind::RunStatus,
            Message::ImpactBatch(_) => MessageKind::ImpactBatch,
        }
    }

    /// The message body as JSON (field names as in Rust).
    pub fn body_json(&self) -> serde_json::Value {
        let r = match self {
            Message::ClosureRequest(m) => serde_json::to_value(m),
            Message::ClosureResponse(m) => serde_json::to_value(m),
            Message::NodeStatus(m) => serde_json::to_value(m),
            Message::RunStatus(m) => serde_json::to_value(m),
            Message::ImpactBatch(m) => serde_json::to_value(m),
        };
        r.unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusal_counts_read_as_words() {
        let mut c = RejectCounts::default();
        assert_eq!(c.to_string(), "none");
        c.truncated = 2;
        c.other = 1;
        assert_eq!(c.to_string(), "2 truncated, 1 other");
        assert_eq!(c.total(), 3);
    }

    #[test]
    fn impossible_conditions_are_refused_with_the_limit_named() {
        let ok = ImpactCondition {
            speed: 100.0,
            angle: 30.0,
            diameter: 1e-4,
        };
        ok.validate().unwrap();
        let cu = MaterialCard::builtin("copper-c1020").unwrap();
        ok.validate_for(&cu).unwrap();
        for (c, field, needle) in [
            (
                ImpactCondition { speed: 1e9, ..ok },
                "speed",
                "at most 1000 m/s",
            ),
            (
                ImpactCondition {
                    diameter: 1000.0,
                    ..ok
                },
                "diameter",
                "[1e-6, 1e-2] m",
            ),
            (
                ImpactCondition {
                    diameter: 1e-8,
                    ..ok
                },
                "diameter",
                "[1e-6, 1e-2] m",
            ),
            (ImpactCondition { angle: 91.0, ..ok }, "angle", "(0, 90]"),
        ] {
            let e = c.validate().unwrap_err();
            assert_eq!(e.field, field);
            assert!(e.to_string().contains(needle), "{e}");
        }
        // A quarter of copper's bulk sound speed, 3940 m/s: 985 m/s.
        let fast = ImpactCondition { speed: 990.0, ..ok };
        fast.validate().unwrap();
        let e = fast.validate_for(&cu).unwrap_err().to_string();
        assert!(e.contains("at most 985 m/s for copper-c1020"), "{e}");
    }
}
