//! The OpenAPI 3.1 document of the API, generated from the route annotations with utoipa and
//! served at `GET /api/v1/openapi.json`.

use axum::Json;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::error::ErrorBody;
use super::routes::{self, Accepted};
use super::ws;
use crate::handle;
use crate::validate::Limits;

/// The document.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "bridge API",
        description = "Fly and watch the UAV-USV formation. Mutating calls need \
            `Authorization: Bearer <token>`; errors are `{ \"error\", \"field\" }`."
    ),
    paths(
        routes::get_status,
        routes::get_mission,
        routes::put_mission,
        routes::start,
        routes::hold,
        routes::resume,
        routes::stop,
        routes::get_formation,
        routes::put_formation,
        routes::get_faults,
        routes::sim_faults,
        routes::sim_disturbances,
        routes::sim_link,
        ws::telemetry,
        openapi_json,
    ),
    components(schemas(
        ErrorBody,
        Accepted,
        Limits,
        handle::Status,
        handle::MissionDef,
        handle::FormationDef,
        handle::FaultReport,
        handle::TelemetryFrame,
        handle::SimFaults,
        handle::SimDisturbances,
        handle::SimLink,
    )),
    modifiers(&BearerAuth),
    tags(
        (name = "status", description = "Mission state, vehicles, links"),
        (name = "mission", description = "The mission definition and its state machine"),
        (name = "formation", description = "Offsets of the formation"),
        (name = "faults", description = "Fault estimates and alarms"),
        (name = "simulation", description = "Faults, disturbances and links of the built-in plant"),
        (name = "telemetry", description = "Live telemetry (WebSocket)"),
    )
)]
pub struct ApiDoc;

struct BearerAuth;

impl Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// This document.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "status",
    responses((status = 200, description = "The OpenAPI document")))]
pub async fn openapi_json() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}
