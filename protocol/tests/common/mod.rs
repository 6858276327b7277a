//! Sample messages of every kind, shared by the wire tests.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test
#![allow(dead_code)]

use protocol::*;

pub fn request() -> ClosureRequest {
    ClosureRequest {
        request_id: 42,
        node_id: "m1".into(),
        run_id: "run".into(),
        condition: ImpactCondition {
            speed: 10.0,
            angle: 90.0,
            diameter: 1e-4,
        },
        target: MaterialCard::builtin("copper-c1020").unwrap(),
        sediment: SedimentCard::builtin("silica").unwrap(),
        fidelity: Fidelity::Fvpm {
            resolution: 16,
            max_impacts: 200,
            tolerance: 0.05,
            seed: 7,
        },
    }
}

pub fn response() -> ClosureResponse {
    let v = ClosureValues {
        restitution_normal: 0.5,
        restitution_tangential: 0.75,
        erosion_rate: 1e-6,
        restitution_normal_stderr: 0.0,
        restitution_tangential_stderr: 0.0,
        erosion_rate_stderr: 0.0,
        incubation_mass: 0.0,
        impacts_simulated: 0,
    };
    let mut r = ClosureResponse::success(&request(), "m1", v, 0.25);
    r.solver = "fvpm gradient=plain".into();
    r
}

pub fn failure() -> ClosureResponse {
    ClosureResponse::failed(
        &request(),
        "m1",
        ClosureFailure::Unsupported {
            what: "fvpm".into(),
        },
        0.0,
    )
}

pub fn status() -> NodeStatus {
    NodeStatus {
        node_id: "m1".into(),
        host: "h".into(),
        pid: 12,
        state: NodeState::Busy,
        request_id: Some(42),
        progress: 0.5,
        queued: vec![43, 44],
        served: 3,
        rejected: RejectCounts {
            empty: 1,
            ..Default::default()
        },
        capabilities: Capabilities {
            fidelities: vec!["correlation".into()],
            protocol_version: 1,
        },
    }
}

pub fn run_status() -> RunStatus {
    RunStatus {
        run_id: "run".into(),
        phase: RunPhase::Sweeping,
        requests_total: 10,
        requests_done: 4,
        requests_pending: 6,
        reassignments: 1,
        nodes_alive: 2,
        sediments: 0,
        impacts: 0,
    }
}

pub fn impacts() -> ImpactBatch {
    ImpactBatch {
        run_id: "run".into(),
        impacts: vec![ImpactRecord {
            wall_particle: 3,
            condition: ImpactCondition {
                speed: 2.0,
                angle: 30.0,
                diameter: 2e-4,
            },
            mass: 1e-8,
        }],
    }
}

pub fn all() -> Vec<Message> {
    vec![
        Message::ClosureRequest(request()),
        Message::ClosureResponse(response()),
        Message::ClosureResponse(failure()),
        Message::NodeStatus(status()),
        Message::RunStatus(run_status()),
        Message::ImpactBatch(impacts()),
    ]
}
