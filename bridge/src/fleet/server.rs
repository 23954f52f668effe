//! The fleet server's HTTP side: the dashboard (`web/fleet/`, with the bridge dashboard's
//! style and plots), the list and each formation's detail, its live telemetry as a WebSocket,
//! and the commands, which it signs with the formation's key and relays to its bridge over
//! the router, answering with the bridge's own status and JSON.
//!
//! The browser talks only to this server. Mutating calls need this server's own bearer token
//! (`crate::api::auth`, as the bridge's API); every request must name this server in `Host`
//! and the WebSocket refuses foreign `Origin`s (`crate::api::guard`).
//!
//! | route | what |
//! |---|---|
//! | `GET /api/v1/formations` | the list: router state, every formation seen ([`FleetSnapshot`]) |
//! | `GET /api/v1/formations/{name}` | one formation: summary, latest status and fault report |
//! | `POST /api/v1/formations/{name}/{start,hold,resume,stop}` | the command, signed and relayed |
//! | `PUT /api/v1/formations/{name}/formation` | a formation change (the body as the bridge's API takes it) |
//! | `GET /api/v1/formations/{name}/telemetry` | WebSocket: its telemetry (`?token=`) |
//! | `GET /healthz` | alive |

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use axum::{middleware, Json, Router};
use serde::Deserialize;
use tokio::sync::broadcast::error::RecvError;
use tokio::time::Instant;

use super::follow::{Follower, TelemetryFrame};
use super::view::FleetSnapshot;
use crate::api::{auth, guard, ApiError};
use crate::validate::broker::formation_name_ok;

/// The keys the server signs with: per formation, and one for any other (`*`).
#[derive(Clone, Default)]
pub struct Keys {
    pub by_formation: HashMap<String, String>,
    pub default: Option<String>,
}

impl std::fmt::Debug for Keys {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut names: Vec<&String> = self.by_formation.keys().collect();
        names.sort();
        f.debug_struct("Keys")
            .field("formations", &names)
            .field("default", &self.default.is_some())
            .finish()
    }
}

impl Keys {
    fn of(&self, formation: &str) -> Option<&str> {
        self.by_formation
            .get(formation)
            .or(self.default.as_ref())
            .map(String::as_str)
    }
}

#[derive(Clone)]
struct AppState {
    follower: Arc<Follower>,
    keys: Arc<Keys>,
    token: Arc<str>,
}

/// The application, answering a `Host` of `bind` or a loopback name.
pub fn router(follower: Arc<Follower>, keys: Keys, token: String, bind: SocketAddr) -> Router {
    let token: Arc<str> = token.into();
    let state = AppState {
        follower,
        keys: Arc::new(keys),
        token: token.clone(),
    };
    let hosts = Arc::new(guard::Hosts::new(bind, &[]));
    let api = Router::new()
        .route("/formations", get(list))
        .route("/formations/{name}", get(detail))
        .route("/formations/{name}/formation", put(formation))
        .route("/formations/{name}/telemetry", get(telemetry))
        .route("/formations/{name}/{command}", post(command))
        .fallback(|| async { ApiError::not_found("no such route") })
        .layer(middleware::from_fn_with_state(token, auth::require_token))
        .with_state(state);
    Router::new()
        .nest("/api/v1", api)
        .route(
            "/healthz",
            get(|| async { Json(serde_json::json!({ "alive": true })) }),
        )
        .route("/", get(|| async { assets::serve("fleet/index.html") }))
        .route(
            "/{*path}",
            get(|Path(p): Path<String>| async move { assets::serve(&p) }),
        )
        .layer(middleware::from_fn(guard::security_headers))
        .layer(middleware::from_fn_with_state(hosts, guard::check_host))
}

async fn list(State(s): State<AppState>) -> Result<Json<FleetSnapshot>, ApiError> {
    let f = s
        .follower
        .fleet
        .lock()
        .map_err(|_| ApiError::unavailable())?;
    let mut snapshot = f.snapshot(Instant::now());
    snapshot.dropped = s
        .follower
        .dropped
        .load(std::sync::atomic::Ordering::Relaxed);
    Ok(Json(snapshot))
}

fn known(name: &str) -> Result<(), ApiError> {
    if formation_name_ok(name) {
        Ok(())
    } else {
        Err(ApiError::not_found(format!("no formation {name:?}")))
    }
}

async fn detail(State(s): State<AppState>, Path(name): Path<String>) -> Response {
    if let Err(e) = known(&name) {
        return e.into_response();
    }
    let Ok(f) = s.follower.fleet.lock() else {
        return ApiError::unavailable().into_response();
    };
    match f.detail(&name, Instant::now()) {
        Some(d) => Json(d).into_response(),
        None => {
            ApiError::not_found(format!("no formation {name:?} seen on the router")).into_response()
        }
    }
}

/// Signs and relays `command` to `name`'s bridge; its answer as the bridge gave it.
async fn relay(s: &AppState, name: &str, command: &str, body: &[u8]) -> Response {
    if let Err(e) = known(name) {
        return e.into_response();
    }
    let Some(key) = s.keys.of(name) else {
        return ApiError {
            status: StatusCode::FORBIDDEN,
            body: crate::api::ErrorBody {
                error: format!(
                    "this fleet server holds no key for formation {name:?} (--key {name}=KEY)"
                ),
                field: None,
            },
        }
        .into_response();
    };
    match s
        .follower
        .command(name, command, body, key.as_bytes())
        .await
    {
        Some(a) => {
            let status = StatusCode::from_u16(a.status).unwrap_or(StatusCode::BAD_GATEWAY);
            (status, [(header::CONTENT_TYPE, "application/json")], a.body).into_response()
        }
        None => ApiError {
            status: StatusCode::GATEWAY_TIMEOUT,
            body: crate::api::ErrorBody {
                error: format!(
                    "formation {name:?} did not answer within {} s (gone, or the router \
                     unreachable)",
                    super::follow::COMMAND_TIMEOUT.as_secs()
                ),
                field: None,
            },
        }
        .into_response(),
    }
}

async fn command(
    State(s): State<AppState>,
    Path((name, command)): Path<(String, String)>,
) -> Response {
    if !matches!(command.as_str(), "start" | "hold" | "resume" | "stop") {
        return ApiError::not_found(format!("no command {command:?}")).into_response();
    }
    relay(&s, &name, &command, b"").await
}

async fn formation(State(s): State<AppState>, Path(name): Path<String>, body: Bytes) -> Response {
    relay(&s, &name, "formation", &body).await
}

#[derive(Debug, Deserialize)]
struct WsParams {
    token: Option<String>,
}

async fn telemetry(
    State(s): State<AppState>,
    Path(name): Path<String>,
    headers: HeaderMap,
    Query(p): Query<WsParams>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Response {
    if let Err(origin) = guard::same_origin(&headers) {
        return ApiError::forbidden_origin(&origin).into_response();
    }
    let ok = match p.token.as_deref() {
        Some(t) => auth::token_matches(t, &s.token),
        None => auth::bearer(&headers, &s.token),
    };
    if !ok {
        return ApiError::unauthorized().into_response();
    }
    if let Err(e) = known(&name) {
        return e.into_response();
    }
    let Ok(ws) = ws else {
        return ApiError::upgrade_required("Upgrade", "this route is a WebSocket").into_response();
    };
    let rx = s.follower.telemetry.subscribe();
    ws.max_message_size(64 * 1024)
        .on_upgrade(move |socket| stream(socket, rx, name))
}

/// At most 20 frames a second of `name`'s telemetry, always the newest.
async fn stream(
    mut socket: WebSocket,
    mut rx: tokio::sync::broadcast::Receiver<TelemetryFrame>,
    name: String,
) {
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut newest: Option<Arc<str>> = None;
    loop {
        tokio::select! {
            f = rx.recv() => match f {
                Ok((n, text)) if *n == *name => newest = Some(text),
                Ok(_) | Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => break,
            },
            _ = tick.tick() => {
                let Some(text) = newest.take() else { continue };
                let sent = tokio::time::timeout(
                    Duration::from_secs(2),
                    socket.send(Message::Text(text.to_string().into())),
                )
                .await;
                if !matches!(sent, Ok(Ok(()))) {
                    break;
                }
            }
            m = socket.recv() => match m {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => {}
            },
        }
    }
}

/// The fleet dashboard's files (`web/`), embedded.
mod assets {
    use axum::http::{header, StatusCode};
    use axum::response::{IntoResponse, Response};

    macro_rules! file {
        ($path:literal) => {
            ($path, include_str!(concat!("../../../web/", $path)))
        };
    }

    static FILES: &[(&str, &str)] = &[
        file!("fleet/index.html"),
        file!("fleet/formation.html"),
        file!("fleet/fleet.js"),
        file!("fleet/formation.js"),
        file!("fleet/fleet.css"),
        file!("style.css"),
        file!("js/api.js"),
        file!("js/plot.js"),
        file!("js/topview.js"),
        file!("js/panels.js"),
    ];

    fn content_type(path: &str) -> &'static str {
        match path.rsplit('.').next() {
            Some("html") => "text/html; charset=utf-8",
            Some("css") => "text/css; charset=utf-8",
            _ => "text/javascript; charset=utf-8",
        }
    }

    pub fn serve(path: &str) -> Response {
        let path = if path == "formation.html" {
            "fleet/formation.html"
        } else {
            path
        };
        match FILES.iter().find(|(p, _)| *p == path) {
            Some((p, body)) => (
                [
                    (header::CONTENT_TYPE, content_type(p)),
                    (header::CACHE_CONTROL, "no-cache"),
                ],
                *body,
            )
                .into_response(),
            None => (StatusCode::NOT_FOUND, "not found").into_response(),
        }
    }
}
