//! What a browser may do with the API: the `Host` check (against DNS rebinding), the
//! WebSocket's `Origin` check (against cross-site pages, which WebSockets do not keep out by
//! themselves) and the security headers of every response.
//!
//! A page from `http://evil.example` whose name the attacker rebinds to 127.0.0.1 reaches this
//! server with `Host: evil.example`: every request whose `Host` is not one of the server's own
//! names is answered 421 before any route runs, so such a page reads nothing. A page of any
//! other origin may open a WebSocket to 127.0.0.1 (browsers send its `Origin` but do not
//! enforce anything), hence the telemetry WebSocket refuses an `Origin` that is not
//! `http://<Host>`, including `null` (sandboxed frames, `file:` pages).

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::error::ApiError;

/// The `Host` values this server answers to.
pub(crate) struct Hosts {
    /// Host names (lower case, IPv6 in brackets) accepted with the bound port.
    names: Vec<String>,
    /// `name:port` values accepted as they are (lower case).
    authorities: Vec<String>,
    /// The bound port; `None` (bound to port 0 and not told the real one): any port.
    port: Option<u16>,
}

impl Hosts {
    pub(crate) fn new(bind: SocketAddr, allowed: &[String]) -> Self {
        let bind_name = match bind {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let mut names = vec![
            "127.0.0.1".to_owned(),
            "localhost".to_owned(),
            "[::1]".to_owned(),
        ];
        // 0.0.0.0 and [::] are not names a client can use: they add nothing.
        if !bind.ip().is_unspecified() {
            names.push(bind_name);
        }
        let mut authorities = Vec::new();
        for a in allowed.iter().map(|a| a.trim().to_ascii_lowercase()) {
            match split_host(&a) {
                Some((_, Some(_))) => authorities.push(a),
                Some((name, None)) => names.push(name.to_owned()),
                None => {}
            }
        }
        Self {
            names,
            authorities,
            port: (bind.port() != 0).then_some(bind.port()),
        }
    }

    /// Whether `host` (a `Host` header's value) names this server.
    pub(crate) fn allows(&self, host: &str) -> bool {
        let host = host.trim().to_ascii_lowercase();
        if self.authorities.contains(&host) {
            return true;
        }
        let Some((name, port)) = split_host(&host) else {
            return false;
        };
        let port_ok = match (self.port, port) {
            (None, _) => true,
            (Some(p), Some(q)) => p == q,
            // A browser leaves out the scheme's default port.
            (Some(p), None) => p == 80,
        };
        port_ok && self.names.iter().any(|n| n == name)
    }
}

/// `name[:port]` or `[v6][:port]` into the name and the port; `None` if malformed.
fn split_host(host: &str) -> Option<(&str, Option<u16>)> {
    let (name, port) = if host.starts_with('[') {
        let end = host.find(']')?;
        let (name, rest) = host.split_at(end + 1);
        match rest {
            "" => (name, None),
            _ => (name, Some(rest.strip_prefix(':')?)),
        }
    } else {
        match host.rsplit_once(':') {
            Some((name, port)) => (name, Some(port)),
            None => (host, None),
        }
    };
    if name.is_empty() {
        return None;
    }
    match port {
        None => Some((name, None)),
        Some(p) => p.parse().ok().map(|p| (name, Some(p))),
    }
}

/// Middleware: a request whose `Host` is missing or not this server is a 421 JSON error.
pub(crate) async fn check_host(
    State(hosts): State<Arc<Hosts>>,
    req: Request,
    next: Next,
) -> Response {
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or("");
    if hosts.allows(host) {
        next.run(req).await
    } else {
        ApiError::misdirected(host).into_response()
    }
}

/// Whether the request's `Origin`, if any, is this server's own (`http://<Host>`, the
/// `Host` already checked). `Err` carries the refused value.
pub(crate) fn same_origin(headers: &HeaderMap) -> Result<(), String> {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return Ok(());
    };
    let origin = origin.to_str().unwrap_or("").trim().to_ascii_lowercase();
    let host = headers
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    let own = ["http://", "https://"]
        .iter()
        .any(|scheme| origin.strip_prefix(scheme) == Some(host.as_str()));
    if own && !host.is_empty() {
        Ok(())
    } else {
        Err(origin)
    }
}

/// The dashboard needs only its own files: scripts and styles from `'self'` (no inline ones,
/// no `eval`), the API and its WebSocket on the same host. `connect-src` names the `ws:` URL
/// explicitly because older browsers do not count it as `'self'`.
fn content_security_policy(host: &str) -> String {
    format!(
        "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; \
         connect-src 'self' ws://{host} wss://{host}; object-src 'none'; base-uri 'none'; \
         form-action 'self'; frame-ancestors 'none'"
    )
}

/// Middleware: the security headers on every response (the API's JSON as well as the
/// dashboard; they cost nothing on JSON and a 421 page needs no exemption).
pub(crate) async fn security_headers(req: Request, next: Next) -> Response {
    // The Host was checked by `check_host`, which runs first: it is one of ours.
    let host = req
        .headers()
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or("127.0.0.1")
        .to_owned();
    let mut resp = next.run(req).await;
    let h = resp.headers_mut();
    if let Ok(csp) = HeaderValue::from_str(&content_security_policy(&host)) {
        h.insert(header::CONTENT_SECURITY_POLICY, csp);
    }
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    resp
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts() {
        let h = Hosts::new("127.0.0.1:8080".parse().unwrap(), &["gcs.local".into()]);
        for ok in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LOCALHOST:8080",
            "[::1]:8080",
            "gcs.local:8080",
        ] {
            assert!(h.allows(ok), "{ok}");
        }
        for bad in [
            "",
            "evil.example",
            "evil.example:8080",
            "127.0.0.1:8081",
            "127.0.0.1",
            "localhost.evil.example:8080",
            "[::1]x:8080",
            ":8080",
        ] {
            assert!(!h.allows(bad), "{bad}");
        }
        let any = Hosts::new("0.0.0.0:0".parse().unwrap(), &["10.0.0.5:9000".into()]);
        assert!(any.allows("localhost:1234"));
        assert!(any.allows("10.0.0.5:9000"));
        assert!(!any.allows("0.0.0.0:1234"));
        assert!(!any.allows("10.0.0.5:9001"));
    }

    #[test]
    fn origins() {
        let with = |origin: Option<&str>| {
            let mut m = HeaderMap::new();
            m.insert(header::HOST, HeaderValue::from_static("127.0.0.1:8080"));
            if let Some(o) = origin {
                m.insert(header::ORIGIN, HeaderValue::from_str(o).unwrap());
            }
            same_origin(&m)
        };
        assert_eq!(with(None), Ok(()));
        assert_eq!(with(Some("http://127.0.0.1:8080")), Ok(()));
        assert!(with(Some("null")).is_err());
        assert!(with(Some("http://evil.example")).is_err());
        assert!(with(Some("http://127.0.0.1:8081")).is_err());
        assert!(with(Some("http://localhost:8080")).is_err());
    }
}
