//! `GET /api/v1/telemetry`: the live telemetry as a WebSocket of JSON [`Telemetry`]s.
//!
//! Each client gets its own `broadcast` receiver and sends at most one frame per period
//! (default the API's `telemetry_rate_hz`, `?rate_hz=` to ask for another within the
//! configured range; frames are produced at the mission's `telemetry_rate_hz`), always the
//! newest: frames in between are skipped. The control loop only ever does a non-blocking
//! `broadcast::send`. A slow client is dropped: one whose send does not complete within the
//! send timeout, or that falls a whole `broadcast` buffer behind while a send is pending
//! (`Lagged`); the closing handshake is bounded by the same timeout.
//!
//! Who may connect: a client with the token (`?token=` or `Authorization: Bearer`; the
//! dashboard puts it in the query, browsers cannot set headers on a WebSocket). A foreign or
//! `null` `Origin` is refused with 403 even with the token, a client without the token with
//! 401. What a client sends is bounded (`[api] ws_max_message_bytes`, 64 KiB: it only ever
//! sends pings and close frames): a larger message closes its socket. At most
//! `[api] max_ws_clients` are connected at once (503).
//!
//! A request that is not a WebSocket handshake gets the API's JSON error like every other
//! route ([`upgrade_refused`]): 426 Upgrade Required (with `Upgrade: websocket`) when it does
//! not ask for the upgrade or asks for another WebSocket version, 400 when it asks but the
//! handshake is malformed.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use tokio::sync::broadcast::{self, error::RecvError};
use tokio::time::{interval, timeout, MissedTickBehavior};
use utoipa::IntoParams;

use super::error::{ApiError, ErrorBody};
use super::{auth, guard, AppState};
use crate::model::Telemetry;

/// Query parameters of the telemetry WebSocket.
#[derive(Debug, Deserialize, IntoParams)]
pub struct TelemetryParams {
    /// Frames per second wanted (default: the API's `telemetry_rate_hz`; the mission's
    /// `telemetry_rate_hz` is the most there are).
    pub rate_hz: Option<f64>,
    /// The API token (a browser cannot set the Authorization header on a WebSocket).
    pub token: Option<String>,
}

/// Who may follow the telemetry: a client with the token (query or bearer header) whose
/// Origin, if it sends one, is this server's (a page elsewhere cannot read the stream
/// even with a leaked token in a link).
fn admit(headers: &HeaderMap, query_token: Option<&str>, token: &str) -> Result<(), ApiError> {
    guard::same_origin(headers).map_err(|origin| ApiError::forbidden_origin(&origin))?;
    let with_token = match query_token {
        Some(given) => auth::token_matches(given, token),
        None => auth::bearer(headers, token),
    };
    if with_token {
        Ok(())
    } else {
        Err(ApiError::unauthorized())
    }
}

/// Upgrades to a WebSocket that streams JSON `Telemetry`s.
#[utoipa::path(get, path = "/api/v1/telemetry", tag = "telemetry", params(TelemetryParams),
    responses(
        (status = 101, description = "WebSocket of JSON Telemetry messages",
            body = Telemetry),
        (status = 400, description = "A malformed WebSocket handshake (no Sec-WebSocket-Key)",
            body = ErrorBody),
        (status = 401, description = "No valid token (`?token=` or Bearer)",
            body = ErrorBody),
        (status = 403, description = "A foreign or null Origin", body = ErrorBody),
        (status = 422, description = "rate_hz out of range", body = ErrorBody),
        (status = 426, description = "Not a WebSocket handshake (no `Connection: Upgrade` and \
            `Upgrade: websocket`), or a WebSocket version other than 13",
            body = ErrorBody),
        (status = 503, description = "Too many WebSocket clients", body = ErrorBody)))]
pub async fn telemetry(
    State(state): State<AppState>,
    headers: HeaderMap,
    params: Result<Query<TelemetryParams>, axum::extract::rejection::QueryRejection>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    let settings = &state.settings;
    let params = match params {
        Ok(Query(p)) => p,
        Err(e) => return ApiError::invalid(Some("rate_hz".into()), e.body_text()).into_response(),
    };
    if let Err(e) = admit(&headers, params.token.as_deref(), &settings.token) {
        return e.into_response();
    }
    let [lo, hi] = settings.limits.telemetry_rate_hz;
    let rate = match params.rate_hz {
        None => settings.telemetry_rate_hz,
        Some(r) if r.is_finite() && (lo..=hi).contains(&r) => r,
        Some(_) => {
            return ApiError::invalid(
                Some("rate_hz".into()),
                format!("must be in [{lo}, {hi}] Hz"),
            )
            .into_response()
        }
    };
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => return upgrade_refused(&rejection).into_response(),
    };
    let Ok(permit) = settings.ws_clients.clone().try_acquire_owned() else {
        return ApiError::busy("too many telemetry WebSocket clients ([api] max_ws_clients)")
            .into_response();
    };
    let rx = state.handle.telemetry.subscribe();
    let send_timeout = settings.ws_send_timeout;
    ws.max_message_size(settings.ws_max_message_bytes)
        .max_frame_size(settings.ws_max_message_bytes)
        .on_upgrade(move |socket| async move {
            stream(socket, rx, rate, send_timeout).await;
            drop(permit);
        })
}

/// The JSON error for a request the WebSocket handshake refuses. 426 (RFC 9110 15.5.22:
/// "might be willing to do so after the client upgrades") for a plain request and for a
/// version other than 13 (RFC 6455 4.2.2 answers that with 426 too): the client reached the
/// right resource with the wrong protocol, and the status says what to do. 400 for a
/// handshake that asks for the upgrade but lacks its key: a broken client, not a protocol
/// choice.
fn upgrade_refused(rejection: &WebSocketUpgradeRejection) -> ApiError {
    use WebSocketUpgradeRejection as R;
    match rejection {
        R::WebSocketKeyHeaderMissing(_) => ApiError::bad_handshake(
            "Sec-WebSocket-Key",
            "the WebSocket handshake has no Sec-WebSocket-Key header",
        ),
        R::InvalidWebSocketVersionHeader(_) => ApiError::upgrade_required(
            "Sec-WebSocket-Version",
            "only WebSocket version 13 is spoken (Sec-WebSocket-Version: 13)",
        ),
        // No `Connection: upgrade`, no `Upgrade: websocket`, an HTTP/2 or HTTP/1.0 request
        // that cannot be upgraded, or a future rejection of the extractor.
        _ => ApiError::upgrade_required(
            "Upgrade",
            "this route is a WebSocket: send `Connection: Upgrade` and `Upgrade: websocket` \
             (the telemetry JSON frames are streamed, not answered)",
        ),
    }
}

async fn stream(
    mut socket: WebSocket,
    mut frames: broadcast::Receiver<Arc<Telemetry>>,
    rate_hz: f64,
    send_timeout: Duration,
) {
    let mut tick = interval(Duration::from_secs_f64(1.0 / rate_hz));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut newest: Option<Arc<Telemetry>> = None;
    loop {
        tokio::select! {
            frame = frames.recv() => match frame {
                Ok(f) => newest = Some(f),
                // Only while a send is pending does this receiver go unpolled: a client that
                // takes a whole buffer's worth of frames to take one is too slow.
                Err(RecvError::Lagged(_)) => break,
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
    // A client that stopped reading would hold this task (and its socket) forever here.
    let _ = timeout(send_timeout, socket.send(Message::Close(None))).await;
}
