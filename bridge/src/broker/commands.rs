//! The commands: one queryable on `uavusv/<formation>/cmd/*`. Each query is authenticated
//! first (`auth.rs`: a refusal is counted, answered 401 and changes nothing), then becomes the
//! request the HTTP API would send: its body parsed as the API parses it (`api::json`: 400
//! for malformed JSON, 422 naming the field), its verdict the mission task's, mapped as the
//! API maps it (`api::error`: 409 in a state that refuses it, 422, 503). The reply is the
//! API's JSON answer: an `Accepted`, or an error reply whose body is the API's `ErrorBody`
//! and whose encoding carries the HTTP status (`keys::error_encoding`). Raw MAVLink is never
//! taken here: there is no command for it.

use std::sync::atomic::Ordering;

use axum::http::StatusCode;
use zenoh::bytes::Encoding;
use zenoh::query::Query;

use super::auth::{unix_ms, Verifier};
use super::keys;
use crate::api::{Accepted, ApiError};
use crate::model::{FormationDef, Request};
use crate::service::BridgeHandle;

/// The request a command names, its body parsed as the API parses it.
pub fn request_of(command: &str, body: &[u8]) -> Result<Request, ApiError> {
    match command {
        "start" => Ok(Request::Start),
        "hold" => Ok(Request::Hold),
        "resume" => Ok(Request::Resume),
        "stop" => Ok(Request::Stop),
        "formation" => crate::api::json::parse::<FormationDef>(body).map(Request::SetFormation),
        other => Err(ApiError::not_found(format!(
            "no command {other:?} (commands: {})",
            keys::COMMANDS.join(", ")
        ))),
    }
}

/// What a command is answered: the API's status and JSON body.
pub struct Answer {
    pub status: StatusCode,
    pub body: Vec<u8>,
}

impl Answer {
    fn accepted(command: &str) -> Self {
        let a = Accepted {
            ok: true,
            request: command.to_string(),
        };
        Self {
            status: StatusCode::OK,
            body: serde_json::to_vec(&a).unwrap_or_default(),
        }
    }

    fn error(e: &ApiError) -> Self {
        Self {
            status: e.status,
            body: serde_json::to_vec(&e.body).unwrap_or_default(),
        }
    }
}

/// Authenticates, applies and answers one command. The verifier is this formation's.
pub async fn answer(
    handle: &BridgeHandle,
    verifier: &mut Verifier,
    command: &str,
    body: &[u8],
    attachment: Option<&str>,
) -> Answer {
    let counters = &handle.metrics.broker;
    let stop = command == "stop";
    if let Err(r) = verifier.check(command, body, attachment, unix_ms(), stop) {
        counters.refuse(r.index());
        tracing::warn!(command, refusal = %r.message(), "broker command refused");
        return Answer::error(&ApiError {
            status: StatusCode::UNAUTHORIZED,
            body: crate::api::ErrorBody {
                error: r.message(),
                field: Some("attachment".into()),
            },
        });
    }
    let request = match request_of(command, body) {
        Ok(r) => r,
        Err(e) => {
            counters.rejected.fetch_add(1, Ordering::Relaxed);
            return Answer::error(&e);
        }
    };
    tracing::info!(command, "broker command");
    match handle.request(request).await {
        Ok(()) => {
            counters.accepted.fetch_add(1, Ordering::Relaxed);
            Answer::accepted(command)
        }
        Err(e) => {
            counters.rejected.fetch_add(1, Ordering::Relaxed);
            Answer::error(&ApiError::from(e))
        }
    }
}

/// Answers `query` (a key under `cmd/`).
pub async fn serve(handle: &BridgeHandle, verifier: &mut Verifier, query: Query) {
    let key = query.key_expr().as_str().to_string();
    let command = key.rsplit('/').next().unwrap_or_default().to_string();
    let body = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let attachment = query
        .attachment()
        .map(|a| String::from_utf8_lossy(&a.to_bytes()).into_owned());
    let a = answer(handle, verifier, &command, &body, attachment.as_deref()).await;
    let sent = if a.status == StatusCode::OK {
        query
            .reply(query.key_expr().clone(), a.body)
            .encoding(Encoding::from(keys::json_schema("Accepted")))
            .await
    } else {
        query
            .reply_err(a.body)
            .encoding(Encoding::from(keys::error_encoding(a.status.as_u16())))
            .await
    };
    if let Err(e) = sent {
        tracing::debug!(error = %e, command, "broker: the reply did not go out");
    }
}
