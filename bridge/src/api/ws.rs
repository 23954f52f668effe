//! `GET /api/v1/telemetry`: the live telemetry as a WebSocket of JSON [`TelemetryFrame`]s.
//!
//! Each client gets its own `broadcast` receiver and sends at most one frame per period
//! (default 20 Hz, `?rate_hz=` to ask for another, within the configured range), always the
//! newest: frames in between are skipped. The control loop only ever does a non-blocking
//! `broadcast::send`; a slow client lags behind on its receiver (and skips to the newest), and
//! a client that does not take a frame within the send timeout is dropped.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use tokio::sync::broadcast::{self, error::RecvError};
use tokio::time::{interval, timeout, MissedTickBehavior};
use utoipa::IntoParams;

use super::error::{ApiError, ErrorBody};
use super::AppState;
use crate::handle::TelemetryFrame;

/// Query parameters of the telemetry WebSocket.
#[derive(Debug, Deserialize, IntoParams)]
pub struct TelemetryParams {
    /// Frames per second wanted (default: the configured rate, 20 Hz).
    pub rate_hz: Option<f64>,
}

/// Upgrades to a WebSocket that streams JSON `TelemetryFrame`s.
#[utoipa::path(get, path = "/api/v1/telemetry", tag = "telemetry", params(TelemetryParams),
    responses(
        (status = 101, description = "WebSocket of JSON TelemetryFrame messages",
            body = TelemetryFrame),
        (status = 422, description = "rate_hz out of range", body = ErrorBody)))]
pub async fn telemetry(
    State(state): State<AppState>,
    params: Result<Query<TelemetryParams>, axum::extract::rejection::QueryRejection>,
    ws: WebSocketUpgrade,
) -> Response {
    let [lo, hi] = state.settings.limits.telemetry_rate_hz;
    let rate = match params {
        Ok(Query(TelemetryParams { rate_hz: None })) => state.settings.telemetry_rate_hz,
        Ok(Query(TelemetryParams {
            rate_hz: Some(r), ..
        })) if r.is_finite() && (lo..=hi).contains(&r) => r,
        Ok(_) => {
            return ApiError::invalid(
                Some("rate_hz".into()),
                format!("must be in [{lo}, {hi}] Hz"),
            )
            .into_response()
        }
        Err(e) => return ApiError::invalid(Some("rate_hz".into()), e.body_text()).into_response(),
    };
    let rx = state.handle.telemetry.subscribe();
    let send_timeout = state.settings.ws_send_timeout;
    ws.on_upgrade(move |socket| stream(socket, rx, rate, send_timeout))
}

async fn stream(
    mut socket: WebSocket,
    mut frames: broadcast::Receiver<Arc<TelemetryFrame>>,
    rate_hz: f64,
    send_timeout: Duration,
) {
    let mut tick = interval(Duration::from_secs_f64(1.0 / rate_hz));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut newest: Option<Arc<TelemetryFrame>> = None;
    loop {
        tokio::select! {
            frame = frames.recv() => match frame {
                Ok(f) => newest = Some(f),
                Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => break,
            },
            _ = tick.tick() => {
                let Some(frame) = newest.take() else { continue };
                let Ok(text) = serde_json::to_string(&*frame) else { continue };
                match timeout(send_timeout, socket.send(Message::Text(text.into()))).await {
                    Ok(Ok(())) => {}
                    _ => break,
                }
            }
            msg = socket.recv() => match msg {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => {}
            },
        }
    }
    let _ = socket.send(Message::Close(None)).await;
}
