//! What a client may ask of the mission and of the built-in plant, and why a request is
//! refused.

use serde::{Deserialize, Serialize};

use super::{FormationDef, MissionDef, MissionState, SimDisturbances, SimFaults, SimLink};

/// What a client may ask of the mission task.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    Start,
    Hold,
    Resume,
    Stop,
    SetMission(MissionDef),
    SetFormation(FormationDef),
}

/// What a client may ask of the built-in plant (`/sim`; `crate::sim`), never of the mission
/// task.
#[derive(Debug, Clone, PartialEq)]
pub enum SimRequest {
    Faults(SimFaults),
    Disturbances(SimDisturbances),
    Link(SimLink),
}

/// Why a request was refused. The API maps `Invalid` to 422 (with the field), `Conflict` to
/// 409, `NotSimulated` to 404 and `Unavailable` to 503.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RequestError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("not allowed in state {state:?}: {message}")]
    Conflict {
        state: MissionState,
        message: String,
    },
    #[error("the plant is not built in")]
    NotSimulated,
    #[error("the service is not running")]
    Unavailable,
}
