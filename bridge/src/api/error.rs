//! The API's errors, as JSON: `{ "error": "what went wrong", "field": "which field" }`.
//!
//! Status codes: malformed JSON -> 400; a value of the wrong type, out of range or not finite
//! -> 422 naming the field; missing or wrong token -> 401; a request the mission state machine
//! refuses in its current state -> 409; the built-in plant is not in this process -> 404; the
//! service is gone -> 503; a body over the limit -> 413; a `Host` that is not this server ->
//! 421; a WebSocket from a foreign `Origin` -> 403; a request to the WebSocket route that is not
//! a WebSocket handshake -> 426 (with `Upgrade: websocket`), a malformed handshake -> 400. A
//! refused call changes nothing.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::model::RequestError;

/// The JSON body of every error response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ErrorBody {
    /// What went wrong, in plain words.
    pub error: String,
    /// The offending field as a path into the request (e.g. `usv_offsets[1][0]`), if any.
    pub field: Option<String>,
}

/// An error response: a status code and an [`ErrorBody`].
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    pub status: StatusCode,
    pub body: ErrorBody,
}

impl ApiError {
    fn new(status: StatusCode, error: impl Into<String>, field: Option<String>) -> Self {
        Self {
            status,
            body: ErrorBody {
                error: error.into(),
                field,
            },
        }
    }

    /// 400: the body is not JSON (or not complete).
    pub fn bad_json(error: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, error, None)
    }

    /// 422: a field's value is of the wrong type, out of range or not finite.
    pub fn invalid(field: Option<String>, error: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, error, field)
    }

    /// 413: the body is larger than the configured limit (`[api] max_body_bytes`).
    pub fn too_large() -> Self {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "the request body is larger than the limit ([api] max_body_bytes)",
            None,
        )
    }

    /// 405: the route exists but not with this method.
    pub fn method_not_allowed() -> Self {
        Self::new(
            StatusCode::METHOD_NOT_ALLOWED,
            "method not allowed on this route (see /api/v1/openapi.json)",
            None,
        )
    }

    /// 421: the `Host` header names none of the server's own addresses (DNS rebinding).
    pub fn misdirected(host: &str) -> Self {
        Self::new(
            StatusCode::MISDIRECTED_REQUEST,
            format!("Host {host:?} is not this server (allowed: its bind address, 127.0.0.1, localhost, [::1], [api] allowed_hosts)"),
            Some("Host".into()),
        )
    }

    /// 403: a browser page of another origin (or `null`) asked for the telemetry WebSocket.
    pub fn forbidden_origin(origin: &str) -> Self {
        Self::new(
            StatusCode::FORBIDDEN,
            format!("Origin {origin:?} is not this server's origin"),
            Some("Origin".into()),
        )
    }

    /// 426: a plain request (or another WebSocket version) on the WebSocket route; `header`
    /// names what the client must send.
    pub fn upgrade_required(header: &str, error: impl Into<String>) -> Self {
        Self::new(StatusCode::UPGRADE_REQUIRED, error, Some(header.into()))
    }

    /// 400: a WebSocket handshake without the header `header`.
    pub fn bad_handshake(header: &str, error: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, error, Some(header.into()))
    }

    /// 503: too many telemetry WebSocket clients (`[api] max_ws_clients`).
    pub fn busy(error: impl Into<String>) -> Self {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, error, None)
    }

    /// 401: the bearer token is missing or wrong.
    pub fn unauthorized() -> Self {
        Self::new(
            StatusCode::UNAUTHORIZED,
            "missing or wrong bearer token (send `Authorization: Bearer <token>`)",
            None,
        )
    }

    /// 404: no such route, or the built-in plant is not in this process.
    pub fn not_found(error: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, error, None)
    }

    /// 409: the mission state machine refuses the request in its current state.
    pub fn conflict(error: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, error, None)
    }

    /// 503: the service's mission task is not running.
    pub fn unavailable() -> Self {
        Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "the service is not running",
            None,
        )
    }
}

impl From<RequestError> for ApiError {
    fn from(e: RequestError) -> Self {
        match e {
            RequestError::Invalid { field, message } => Self::invalid(Some(field), message),
            e @ RequestError::Conflict { .. } => Self::conflict(e.to_string()),
            RequestError::NotSimulated => {
                Self::not_found("the built-in plant is not running in this process")
            }
            RequestError::Unavailable => Self::unavailable(),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status;
        let version_refused = self.body.field.as_deref() == Some("Sec-WebSocket-Version");
        let mut response = (status, Json(self.body)).into_response();
        let headers = response.headers_mut();
        if status == StatusCode::UNAUTHORIZED {
            headers.insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"bridge\""),
            );
        }
        // RFC 9110 15.5.22: a 426 names the protocol to upgrade to; RFC 6455 4.4: a refused
        // version lists the versions spoken.
        if status == StatusCode::UPGRADE_REQUIRED {
            headers.insert(header::UPGRADE, HeaderValue::from_static("websocket"));
            headers.insert(header::CONNECTION, HeaderValue::from_static("Upgrade"));
            if version_refused {
                headers.insert(
                    header::SEC_WEBSOCKET_VERSION,
                    HeaderValue::from_static("13"),
                );
            }
        }
        response
    }
}
