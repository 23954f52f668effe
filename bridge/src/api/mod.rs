//! The HTTP/WebSocket API under `/api/v1` and the dashboard at `/`.
//!
//! Routes are thin (`routes.rs`): they parse and validate ([`json`], [`crate::validate`]), send one
//! [`crate::handle::Request`] to the mission task through the [`BridgeHandle`] and map its
//! verdict to a status code ([`error`]); reads return the service's latest `watch` snapshots,
//! and the telemetry WebSocket (`ws.rs`) follows the `broadcast` stream. Every mutating call
//! needs the bearer token ([`auth`]). The OpenAPI document is generated from the code
//! ([`openapi`]); the dashboard is embedded in the binary (`static.rs`, from `web/`).
//!
//! ```no_run
//! # async fn run(handle: bridge::handle::BridgeHandle) -> std::io::Result<()> {
//! use bridge::api::{self, ApiConfig};
//! let mut cfg = ApiConfig::default();
//! let origin = cfg.resolve_token(); // Generated: print it, nobody else knows it
//! let (addr, server) = api::serve(handle, cfg.clone()).await?;
//! println!("dashboard: {} (token from {origin:?})", cfg.dashboard_url(addr));
//! # let _ = server; Ok(()) }
//! ```

#[path = "static.rs"]
mod assets;
pub mod auth;
pub mod error;
pub mod json;
pub mod openapi;
mod routes;
mod ws;

use std::fmt;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;

use axum::routing::{get, post};
use axum::{middleware, Router};
use serde::{Deserialize, Serialize};
use tokio::net::TcpListener;
use tokio::task::JoinHandle;

use crate::handle::BridgeHandle;
pub use crate::validate::Limits;
pub use auth::TokenSource;
pub use error::{ApiError, ErrorBody};
pub use routes::Accepted;

/// The API's configuration (config section `[api]`; every field has a default).
#[derive(Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ApiConfig {
    /// Address to listen on: 127.0.0.1:8080 unless configured otherwise (port 0: any free).
    pub bind: SocketAddr,
    /// The bearer token of mutating calls; when unset, `BRIDGE_API_TOKEN`, else generated
    /// (see [`ApiConfig::resolve_token`]).
    pub token: Option<String>,
    /// Default frame rate of the telemetry WebSocket (Hz).
    pub telemetry_rate_hz: f64,
    /// A WebSocket client that does not take a frame within this time is dropped (s).
    pub ws_send_timeout_s: f64,
    /// Bounds of what clients may set.
    pub limits: Limits,
}

impl Default for ApiConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 8080)),
            token: None,
            telemetry_rate_hz: 20.0,
            ws_send_timeout_s: 2.0,
            limits: Limits::default(),
        }
    }
}

impl fmt::Debug for ApiConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ApiConfig")
            .field("bind", &self.bind)
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .field("telemetry_rate_hz", &self.telemetry_rate_hz)
            .field("ws_send_timeout_s", &self.ws_send_timeout_s)
            .field("limits", &self.limits)
            .finish()
    }
}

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
}

/// The router's state: cheap to clone.
#[derive(Clone)]
pub(crate) struct AppState {
    pub handle: BridgeHandle,
    pub settings: Arc<Settings>,
}

/// The whole application: `/api/v1/...` and the dashboard at `/`.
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
    };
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
        .route("/telemetry", get(ws::telemetry))
        .route("/openapi.json", get(openapi::openapi_json))
        .fallback(routes::not_found)
        .layer(middleware::from_fn_with_state(token, auth::require_token))
        .with_state(state);
    Router::new()
        .nest("/api/v1", api)
        .route("/", get(assets::index))
        .route("/{*path}", get(assets::file))
}

/// Binds `cfg.bind`, serves [`router`] on a task and returns the bound address (useful with
/// port 0) and the task.
pub async fn serve(
    handle: BridgeHandle,
    cfg: ApiConfig,
) -> std::io::Result<(SocketAddr, JoinHandle<std::io::Result<()>>)> {
    let listener = TcpListener::bind(cfg.bind).await?;
    let addr = listener.local_addr()?;
    let app = router(handle, cfg);
    let task = tokio::spawn(async move { axum::serve(listener, app).await });
    Ok((addr, task))
}
