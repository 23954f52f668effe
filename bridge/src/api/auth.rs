//! Bearer-token authentication of every mutating call.
//!
//! The token comes from the configuration, else from the environment variable
//! `BRIDGE_API_TOKEN`, else it is generated at start (128 random bits, hex) and the service
//! prints it (in the dashboard URL, `?token=...`). Every request whose method is not `GET`,
//! `HEAD` or `OPTIONS` must carry `Authorization: Bearer <token>`; a missing or wrong token is
//! answered 401 before the body is read, so nothing changes.

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use rand::RngCore;

use super::error::ApiError;

/// The environment variable the token is read from when the configuration has none.
pub const TOKEN_ENV: &str = "BRIDGE_API_TOKEN";

/// Where the API token came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokenSource {
    /// The configuration file or the command line.
    Config,
    /// The `BRIDGE_API_TOKEN` environment variable.
    Env,
    /// Generated at start: print it, nobody else knows it.
    Generated,
}

/// The token to use: `configured` if set and not empty, else `BRIDGE_API_TOKEN` if set and not
/// empty, else a fresh random one.
pub fn resolve_token(configured: Option<&str>) -> (String, TokenSource) {
    if let Some(t) = configured.map(str::trim).filter(|t| !t.is_empty()) {
        return (t.to_owned(), TokenSource::Config);
    }
    if let Ok(t) = std::env::var(TOKEN_ENV) {
        let t = t.trim();
        if !t.is_empty() {
            return (t.to_owned(), TokenSource::Env);
        }
    }
    (generate_token(), TokenSource::Generated)
}

/// 128 bits from the operating system's random source, as 32 hex digits.
pub fn generate_token() -> String {
    let mut bytes = [0u8; 16];
    rand::rngs::OsRng.fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Compares in time independent of where the first difference is.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// Whether `given` is the token (in constant time).
pub(crate) fn token_matches(given: &str, token: &str) -> bool {
    !token.is_empty() && constant_time_eq(given.as_bytes(), token.as_bytes())
}

/// Whether the request carries `Authorization: Bearer <token>`.
pub fn authorized(req: &Request, token: &str) -> bool {
    bearer(req.headers(), token)
}

/// Whether `headers` carry `Authorization: Bearer <token>`.
pub(crate) fn bearer(headers: &axum::http::HeaderMap, token: &str) -> bool {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            let (scheme, rest) = v.trim().split_once(' ')?;
            scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
        })
        .is_some_and(|given| token_matches(given, token))
}

/// Middleware: mutating methods need the token; reads pass.
pub async fn require_token(State(token): State<Arc<str>>, req: Request, next: Next) -> Response {
    let reading = matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if reading || authorized(&req, &token) {
        next.run(req).await
    } else {
        ApiError::unauthorized().into_response()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_tokens_are_long_and_differ() {
        let a = generate_token();
        assert_eq!(a.len(), 32);
        assert_ne!(a, generate_token());
        assert!(constant_time_eq(a.as_bytes(), a.as_bytes()));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
    }

    #[test]
    fn configured_token_wins() {
        assert_eq!(
            resolve_token(Some(" s3cret ")),
            ("s3cret".to_owned(), TokenSource::Config)
        );
    }
}
