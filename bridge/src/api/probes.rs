//! What a supervisor asks of the service, no token needed: `GET /healthz` (the process and its
//! mission task are alive), `GET /readyz` (every vehicle's link heard and its position fixed:
//! a mission may start) and `GET /api/v1/metrics` (Prometheus, OpenMetrics text, sampled from
//! the service's counters and its published status by the router's own Registry,
//! `crate::metrics`).

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::AppState;
use crate::model::Status;

/// The answer of `/healthz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Health {
    /// The mission task runs (false: it stopped, the service is shutting down).
    pub alive: bool,
}

/// The answer of `/readyz`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Readiness {
    /// Every vehicle's link is connected and heard, not lost, and its position fixed.
    pub ready: bool,
    /// What is still awaited, one line per vehicle (empty when ready).
    pub waiting: Vec<String>,
}

/// Whether `status` is ready, and what it waits for.
pub fn readiness(status: &Status) -> Readiness {
    let mut waiting = Vec::new();
    if status.vehicles.is_empty() {
        waiting.push("no vehicles yet".to_string());
    }
    for v in &status.vehicles {
        let l = &v.link;
        let why = if !l.connected {
            Some("link not connected")
        } else if l.heartbeat_age_s.is_none() {
            Some("no heartbeat yet")
        } else if l.lost {
            Some("lost")
        } else if v.position_ned.is_none() {
            Some("no position fix yet")
        } else {
            None
        };
        if let Some(why) = why {
            waiting.push(format!("vehicle {}: {why}", v.sysid));
        }
    }
    Readiness {
        ready: waiting.is_empty(),
        waiting,
    }
}

/// The process is alive and its mission task runs (503 once it has stopped).
#[utoipa::path(get, path = "/healthz", tag = "status",
    responses(
        (status = 200, description = "Alive", body = Health),
        (status = 503, description = "The mission task has stopped", body = Health)))]
pub(crate) async fn healthz(State(state): State<AppState>) -> (StatusCode, Json<Health>) {
    let alive = !state.handle.requests.is_closed();
    let code = if alive {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (code, Json(Health { alive }))
}

/// Every vehicle's link heard and its position fixed (200), else what is awaited (503).
#[utoipa::path(get, path = "/readyz", tag = "status",
    responses(
        (status = 200, description = "Ready: a mission may start", body = Readiness),
        (status = 503, description = "Not ready: `waiting` says why", body = Readiness)))]
pub(crate) async fn readyz(State(state): State<AppState>) -> (StatusCode, Json<Readiness>) {
    let r = readiness(&state.handle.status.borrow());
    let code = if r.ready && !state.handle.requests.is_closed() {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (code, Json(r))
}

/// The service's metrics in the OpenMetrics text format (Prometheus scrapes it; parse it with
/// an OpenMetrics parser: counters' samples end in `_total`, the text ends with `# EOF`).
#[utoipa::path(get, path = "/api/v1/metrics", tag = "status",
    responses((status = 200, description = "OpenMetrics text",
        content_type = "application/openmetrics-text", body = String)))]
pub(crate) async fn metrics(State(state): State<AppState>) -> Response {
    match crate::metrics::render(&state.settings.metrics) {
        Ok(text) => (
            [
                (header::CONTENT_TYPE, crate::metrics::CONTENT_TYPE),
                (header::CACHE_CONTROL, "no-store"),
            ],
            text,
        )
            .into_response(),
        Err(_) => StatusCode::INTERNAL_SERVER_ERROR.into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LinkHealth, VehicleKind, VehicleStatus};

    fn vehicle(sysid: u8, heard: bool, fixed: bool) -> VehicleStatus {
        VehicleStatus {
            sysid,
            kind: VehicleKind::Usv,
            index: Some(0),
            mode: "HOLD".into(),
            custom_mode: 4,
            armed: false,
            link: LinkHealth {
                connected: true,
                heartbeat_age_s: heard.then_some(0.1),
                ..LinkHealth::default()
            },
            position_ned: fixed.then_some([0.0; 3]),
            yaw: None,
            velocity_ned: None,
        }
    }

    #[test]
    fn ready_once_every_vehicle_is_heard_and_fixed() {
        let mut s = Status::idle(false);
        assert!(!readiness(&s).ready);
        s.vehicles = vec![vehicle(1, true, true), vehicle(2, true, false)];
        let r = readiness(&s);
        assert!(!r.ready);
        assert_eq!(r.waiting, ["vehicle 2: no position fix yet"]);
        s.vehicles[1] = vehicle(2, false, false);
        assert_eq!(readiness(&s).waiting, ["vehicle 2: no heartbeat yet"]);
        s.vehicles[1] = vehicle(2, true, true);
        assert_eq!(
            readiness(&s),
            Readiness {
                ready: true,
                waiting: vec![]
            }
        );
    }
}
