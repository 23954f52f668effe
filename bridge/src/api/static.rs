//! The dashboard (`web/` at the repository root), embedded in the binary with `include_str!`
//! and served at `/`: no files are read at run time and no build step is needed.

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};

/// One embedded file: its URL path under `/`, content type and content.
struct Asset {
    path: &'static str,
    content_type: &'static str,
    body: &'static str,
}

macro_rules! asset {
    ($path:literal, $type:expr) => {
        Asset {
            path: $path,
            content_type: $type,
            body: include_str!(concat!("../../../web/", $path)),
        }
    };
}

const JS: &str = "text/javascript; charset=utf-8";

static ASSETS: &[Asset] = &[
    asset!("index.html", "text/html; charset=utf-8"),
    asset!("style.css", "text/css; charset=utf-8"),
    asset!("js/main.js", JS),
    asset!("js/api.js", JS),
    asset!("js/plot.js", JS),
    asset!("js/topview.js", JS),
    asset!("js/panels.js", JS),
];

fn serve(path: &str) -> Response {
    match ASSETS.iter().find(|a| a.path == path) {
        Some(a) => (
            [
                (header::CONTENT_TYPE, a.content_type),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            a.body,
        )
            .into_response(),
        None => (StatusCode::NOT_FOUND, "not found").into_response(),
    }
}

/// `GET /`: the dashboard.
pub async fn index() -> Response {
    serve("index.html")
}

/// `GET /{*path}`: the dashboard's other files.
pub async fn file(Path(path): Path<String>) -> Response {
    if path.starts_with("api/") {
        return super::error::ApiError::not_found("no such route (see /api/v1/openapi.json)")
            .into_response();
    }
    serve(&path)
}
