//! The HTTP/WebSocket API under `/api/v1` and the dashboard at `/`.
//!
//! Routes are thin (`routes.rs`): they only parse ([`json`]), send one
//! [`crate::model::Request`] to the mission task through the [`BridgeHandle`] (a `/sim` one to
//! the built-in plant's front, `crate::sim`), which checks it once (`crate::validate`), and map
//! its verdict to a status code ([`error`]); reads return the service's latest `watch` snapshots,
//! and the telemetry WebSocket (`ws.rs`) follows the `broadcast` stream. Every mutating call
//! needs the bearer token ([`auth`]); every request must name this server in `Host`, and the
//! WebSocket refuses foreign `Origin`s (`guard.rs`). The OpenAPI document is generated from the code
//! ([`openapi`]); the dashboard is embedded in the binary (`static.rs`, from `web/`).
//! `GET /healthz`, `GET /readyz` and `GET /api/v1/metrics` need no token ([`probes`]); the
//! metrics come from this router's own Registry (`crate::metrics`).
//!
//! ```no_run
//! # async fn run(handle: bridge::service::BridgeHandle) -> std::io::Result<()> {
//! use bridge::api::{self, ApiConfig};
//! let mut cfg = ApiConfig::default();
//! let origin = cfg.resolve_token(); // Generated: print it, nobody else knows it
//! let (addr, server) = api::serve(handle, cfg.clone()).await?;
//! println!("dashboard: {} (token from {origin:?})", cfg.dashboard_url(addr));
//! # let _ = server; Ok(()) }
//! ```

mod accept;
#[path = "static.rs"]
mod assets;
pub mod auth;
pub mod error;
pub(crate) mod guard;
pub mod json;
pub mod openapi;
pub mod probes;
mod routes;
mod ws;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::DefaultBodyLimit;
use axum::routing::{get, post};
use axum::{middleware, Router};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio::task::JoinHandle;

pub use crate::config::{ApiConfig, Limits};
use crate::service::BridgeHandle;
pub use auth::TokenSource;
pub use error::{ApiError, ErrorBody};
pub use routes::Accepted;

/// What the API does with its configuration (the data lives in `crate::config::api`).
impl ApiConfig {
    /// Fixes the token (configured, else `BRIDGE_API_TOKEN`, else generated) and says where it
    /// came from. Call it before [`serve`] to be able to print a generated token; [`router`]
    /// resolves an unset token itself, and a token generated there is known to nobody.
    pub fn resolve_token(&mut self) -> TokenSource {
        let (token, source) = auth::resolve_token(self.token.as_deref());
        self.token = Some(token);
        source
    }

    /// The dashboard's URL for a server bound at `addr`, with the token (if resolved) as
    /// `?token=`, which the page picks up.
    pub fn dashboard_url(&self, addr: SocketAddr) -> String {
        match &self.token {
            Some(t) => format!("http://{addr}/?token={t}"),
            None => format!("http://{addr}/"),
        }
    }
}

/// What the handlers need besides the handle.
pub(crate) struct Settings {
    pub limits: Limits,
    pub telemetry_rate_hz: f64,
    pub ws_send_timeout: Duration,
    pub ws_max_message_bytes: usize,
    /// One permit per telemetry WebSocket client.
    pub ws_clients: Arc<Semaphore>,
    pub token: Arc<str>,
    /// This router's metrics (one Registry per service, `crate::metrics`).
    pub metrics: prometheus_client::registry::Registry,
}

/// The router's state: cheap to clone.
#[derive(Clone)]
pub(crate) struct AppState {
    pub handle: BridgeHandle,
    pub settings: Arc<Settings>,
}

/// The whole application: `/api/v1/...` and the dashboard at `/`, answering requests whose
/// `Host` is `cfg.bind` (any port if it is 0; [`serve`] passes the bound one), a loopback name
/// or one of `cfg.allowed_hosts`.
pub fn router(handle: BridgeHandle, mut cfg: ApiConfig) -> Router {
    if cfg.token.is_none() {
        cfg.resolve_token();
    }
    let token: Arc<str> = cfg.token.unwrap_or_default().into();
    let [lo, hi] = cfg.limits.telemetry_rate_hz;
    let telemetry_rate_hz = if cfg.telemetry_rate_hz.is_finite() && cfg.telemetry_rate_hz > 0.0 {
        cfg.telemetry_rate_hz.clamp(lo.max(1e-3), hi.max(lo))
    } else {
        20.0
    };
    let settings = Settings {
        limits: cfg.limits,
        telemetry_rate_hz,
        ws_send_timeout: Duration::try_from_secs_f64(cfg.ws_send_timeout_s)
            .unwrap_or(Duration::from_secs(2)),
        ws_max_message_bytes: cfg.ws_max_message_bytes.max(1024),
        ws_clients: Arc::new(Semaphore::new(cfg.max_ws_clients)),
        token: token.clone(),
        metrics: crate::metrics::registry(
            handle.metrics.clone(),
            handle.status.clone(),
            handle.faults.clone(),
        ),
    };
    let hosts = Arc::new(guard::Hosts::new(cfg.bind, &cfg.allowed_hosts));
    let state = AppState {
        handle,
        settings: Arc::new(settings),
    };
    let api = Router::new()
        .route("/status", get(routes::get_status))
        .route(
            "/mission",
            get(routes::get_mission).put(routes::put_mission),
        )
        .route("/mission/start", post(routes::start))
        .route("/mission/hold", post(routes::hold))
        .route("/mission/resume", post(routes::resume))
        .route("/mission/stop", post(routes::stop))
        .route(
            "/formation",
            get(routes::get_formation).put(routes::put_formation),
        )
        .route("/faults", get(routes::get_faults))
        .route("/sim/faults", post(routes::sim_faults))
        .route("/sim/disturbances", post(routes::sim_disturbances))
        .route("/sim/link", post(routes::sim_link))
        .route("/telemetry", get(ws::telemetry))
        .route("/openapi.json", get(openapi::openapi_json))
        .route("/metrics", get(probes::metrics))
        .fallback(routes::not_found)
        .method_not_allowed_fallback(routes::method_not_allowed)
        .layer(middleware::from_fn_with_state(token, auth::require_token))
        .layer(DefaultBodyLimit::max(cfg.max_body_bytes))
        .with_state(state.clone());
    // Layers run outside in: the Host check first (nothing is served to a rebound name),
    // then the security headers on whatever answers.
    let probes = Router::new()
        .route("/healthz", get(probes::healthz))
        .route("/readyz", get(probes::readyz))
        .with_state(state);
    Router::new()
        .nest("/api/v1", api)
        .merge(probes)
        .route("/", get(assets::index))
        .route("/{*path}", get(assets::file))
        .layer(middleware::from_fn(guard::security_headers))
        .layer(middleware::from_fn_with_state(hosts, guard::check_host))
}

/// Binds `cfg.bind`, serves [`router`] on a task and returns the bound address (useful with
/// port 0) and the task.
///
/// HTTP/1.1 only (the dashboard and the WebSocket need nothing else). Each connection must send
/// a complete request header within `header_timeout_s` of opening or of its previous response
/// (hyper's header read timeout, which also bounds keep-alive idling); at most
/// `max_connections` are open at once: one more closes the oldest connection that has not sent
/// a request yet, or is closed itself when every open one has (`accept.rs`).
pub async fn serve(
    handle: BridgeHandle,
    mut cfg: ApiConfig,
) -> std::io::Result<(SocketAddr, JoinHandle<std::io::Result<()>>)> {
    let listener = TcpListener::bind(cfg.bind).await?;
    let addr = listener.local_addr()?;
    let header_timeout =
        Duration::try_from_secs_f64(cfg.header_timeout_s).unwrap_or(Duration::from_secs(10));
    let max_connections = cfg.max_connections;
    cfg.bind = addr;
    let app = router(handle, cfg);
    let task = tokio::spawn(accept::run(listener, app, header_timeout, max_connections));
    Ok((addr, task))
}
