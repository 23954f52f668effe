//! The REST routes under `/api/v1`: thin. Each only parses its input (malformed JSON 400, a
//! wrong type or an unknown field 422 naming it, `json.rs`), sends one [`Request`] to the
//! mission task (a `/sim` one, a [`SimRequest`], to the built-in plant's front) and maps the
//! verdict; the values are checked once, by whoever applies them (the mission task's
//! commands, `crate::sim`), against the mission's own roles and `[api.limits]`. Reads return
//! the latest snapshot from the service's `watch` channels. Mutating routes sit behind
//! [`super::auth`].

use axum::extract::State;
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::{ApiError, ErrorBody};
use super::json::{self, ApiJson, RawBody};
use super::AppState;
use crate::model::{
    FaultReport, FormationDef, MissionDef, Request, SimDisturbances, SimFaults, SimLink,
    SimRequest, Status,
};

/// The answer to an accepted mutating call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Accepted {
    /// Always true.
    pub ok: bool,
    /// What was accepted, e.g. `start`, `formation`.
    pub request: String,
}

fn accepted(request: &str) -> Json<Accepted> {
    Json(Accepted {
        ok: true,
        request: request.to_owned(),
    })
}

async fn send(state: &AppState, request: Request, name: &str) -> Result<Json<Accepted>, ApiError> {
    state.handle.request(request).await?;
    Ok(accepted(name))
}

/// Mission state and why, vehicles with their link health, the control rate achieved.
#[utoipa::path(get, path = "/api/v1/status", tag = "status",
    responses((status = 200, description = "The latest status", body = Status)))]
pub async fn get_status(State(state): State<AppState>) -> Json<Status> {
    Json(Status::clone(&state.handle.status.borrow()))
}

/// The mission definition in force.
#[utoipa::path(get, path = "/api/v1/mission", tag = "mission",
    responses((status = 200, description = "The mission definition", body = MissionDef)))]
pub async fn get_mission(State(state): State<AppState>) -> Json<MissionDef> {
    Json(MissionDef::clone(&state.handle.mission.borrow()))
}

/// Replaces the mission definition (validated; the state machine may refuse it while flying).
#[utoipa::path(put, path = "/api/v1/mission", tag = "mission", request_body = MissionDef,
    security(("bearer" = [])),
    responses(
        (status = 200, description = "Accepted", body = Accepted),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over the limit", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 409, description = "Not allowed in the current state", body = ErrorBody),
        (status = 422, description = "Invalid value; `field` names it", body = ErrorBody)))]
pub async fn put_mission(
    State(state): State<AppState>,
    ApiJson(mission): ApiJson<MissionDef>,
) -> Result<Json<Accepted>, ApiError> {
    send(&state, Request::SetMission(mission), "mission").await
}

macro_rules! mission_action {
    ($name:ident, $path:literal, $request:expr, $what:literal, $doc:literal) => {
        #[doc = $doc]
        #[utoipa::path(post, path = $path, tag = "mission", security(("bearer" = [])),
            responses(
                (status = 200, description = "Accepted", body = Accepted),
                (status = 401, description = "Missing or wrong token", body = ErrorBody),
                (status = 409, description = "Not allowed in the current state", body = ErrorBody),
                (status = 503, description = "The service is not running", body = ErrorBody)))]
        pub async fn $name(State(state): State<AppState>) -> Result<Json<Accepted>, ApiError> {
            send(&state, $request, $what).await
        }
    };
}

mission_action!(
    start,
    "/api/v1/mission/start",
    Request::Start,
    "start",
    "Starts the mission: GUIDED, arm, take off, then fly the formation."
);
mission_action!(
    hold,
    "/api/v1/mission/hold",
    Request::Hold,
    "hold",
    "Holds every vehicle (boats hold position, the UAV loiters)."
);
mission_action!(
    resume,
    "/api/v1/mission/resume",
    Request::Resume,
    "resume",
    "Resumes a held mission."
);
mission_action!(
    stop,
    "/api/v1/mission/stop",
    Request::Stop,
    "stop",
    "Stops the mission."
);

/// The formation in force: per-USV offsets, the UAV's offset and altitude.
#[utoipa::path(get, path = "/api/v1/formation", tag = "formation",
    responses((status = 200, description = "The formation", body = FormationDef)))]
pub async fn get_formation(State(state): State<AppState>) -> Json<FormationDef> {
    Json(FormationDef::clone(&state.handle.formation.borrow()))
}

/// Replaces the formation; during a mission the service applies it smoothly (the funnel
/// restarts from the new error).
#[utoipa::path(put, path = "/api/v1/formation", tag = "formation", request_body = FormationDef,
    security(("bearer" = [])),
    responses(
        (status = 200, description = "Accepted", body = Accepted),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over the limit", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 409, description = "Not allowed in the current state", body = ErrorBody),
        (status = 422, description = "Invalid value (not finite, out of bounds, duplicate \
            offsets, wrong count, altitude not positive); `field` names it", body = ErrorBody)))]
pub async fn put_formation(
    State(state): State<AppState>,
    ApiJson(formation): ApiJson<FormationDef>,
) -> Result<Json<Accepted>, ApiError> {
    send(&state, Request::SetFormation(formation), "formation").await
}

/// Fault estimates: per UAV axis rhohat, chat + dhat (the only identifiable sum) and the
/// separate estimates, the thresholds, the alarms in plain words, the USV disturbance
/// estimates; link faults appear among the alarms.
#[utoipa::path(get, path = "/api/v1/faults", tag = "faults",
    responses((status = 200, description = "The fault report", body = FaultReport)))]
pub async fn get_faults(State(state): State<AppState>) -> Json<FaultReport> {
    Json(FaultReport::clone(&state.handle.faults.borrow()))
}

/// Without the built-in plant every `/sim` route is a 404, whatever the body.
fn require_simulated(state: &AppState) -> Result<(), ApiError> {
    if state.handle.sim.is_some() {
        Ok(())
    } else {
        Err(ApiError::not_found(
            "the built-in plant is not running in this process (status.simulated is false)",
        ))
    }
}

async fn simulate(
    state: &AppState,
    request: SimRequest,
    name: &str,
) -> Result<Json<Accepted>, ApiError> {
    state.handle.sim_request(request).await?;
    Ok(accepted(name))
}

/// Injects actuator faults into the built-in plant (absent fields unchanged).
#[utoipa::path(post, path = "/api/v1/sim/faults", tag = "simulation", request_body = SimFaults,
    security(("bearer" = [])),
    responses(
        (status = 200, description = "Accepted", body = Accepted),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over the limit", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 404, description = "No built-in plant here", body = ErrorBody),
        (status = 422, description = "Invalid value; `field` names it", body = ErrorBody)))]
pub async fn sim_faults(
    State(state): State<AppState>,
    RawBody(body): RawBody,
) -> Result<Json<Accepted>, ApiError> {
    require_simulated(&state)?;
    let faults: SimFaults = json::parse(&body)?;
    simulate(&state, SimRequest::Faults(faults), "sim_faults").await
}

/// Changes the built-in plant's disturbances (absent fields unchanged).
#[utoipa::path(post, path = "/api/v1/sim/disturbances", tag = "simulation",
    request_body = SimDisturbances, security(("bearer" = [])),
    responses(
        (status = 200, description = "Accepted", body = Accepted),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over the limit", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 404, description = "No built-in plant here", body = ErrorBody),
        (status = 422, description = "Invalid value; `field` names it", body = ErrorBody)))]
pub async fn sim_disturbances(
    State(state): State<AppState>,
    RawBody(body): RawBody,
) -> Result<Json<Accepted>, ApiError> {
    require_simulated(&state)?;
    let disturbances: SimDisturbances = json::parse(&body)?;
    simulate(
        &state,
        SimRequest::Disturbances(disturbances),
        "sim_disturbances",
    )
    .await
}

/// Impairs the built-in plant's links (loss, delay and jitter, duplication, reordering,
/// corruption, cuts) of one vehicle or all, from now on (absent fields unchanged).
#[utoipa::path(post, path = "/api/v1/sim/link", tag = "simulation", request_body = SimLink,
    security(("bearer" = [])),
    responses(
        (status = 200, description = "Accepted", body = Accepted),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body over the limit", body = ErrorBody),
        (status = 401, description = "Missing or wrong token", body = ErrorBody),
        (status = 404, description = "No built-in plant here", body = ErrorBody),
        (status = 422, description = "Invalid value (no such vehicle, a probability outside \
            [0, 1], a delay or cut negative or over the limit); `field` names it",
            body = ErrorBody)))]
pub async fn sim_link(
    State(state): State<AppState>,
    RawBody(body): RawBody,
) -> Result<Json<Accepted>, ApiError> {
    require_simulated(&state)?;
    let link: SimLink = json::parse(&body)?;
    simulate(&state, SimRequest::Link(link), "sim_link").await
}

/// Any other path under `/api/v1`.
pub async fn not_found() -> ApiError {
    ApiError::not_found("no such route (see /api/v1/openapi.json)")
}

/// A route under `/api/v1` called with a method it does not have.
pub async fn method_not_allowed() -> ApiError {
    ApiError::method_not_allowed()
}
