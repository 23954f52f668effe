//! JSON request bodies, parsed so that an error names the field.
//!
//! A body that is not JSON (syntax error, truncated, empty, trailing garbage) is a 400; a
//! document that is JSON but not the expected shape (a value of the wrong type, a missing field,
//! an array of the wrong length, a number that no `f64` can hold such as `1e400`; JSON carries
//! no NaN or infinity) is a 422 whose `field` is the path to the value, e.g. `usv_offsets[1][0]`.
//! Inside an internally tagged enum (the mission's `reference`) serde buffers the value, so the
//! path ends at the enum: `reference`. A field the type does not have (every request type
//! refuses unknown fields) is a 422 naming it, e.g. `uav_efficency` or `reference.radus`.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::StatusCode;
use serde::de::DeserializeOwned;
use serde_json::error::Category;

use super::error::ApiError;

/// Parses `body` as a `T`, mapping failures to 400 or 422 as the module says.
pub fn parse<T: DeserializeOwned>(body: &[u8]) -> Result<T, ApiError> {
    // Syntax first: any JSON document passes (numbers are not converted here).
    serde_json::from_slice::<serde::de::IgnoredAny>(body)
        .map_err(|e| ApiError::bad_json(format!("malformed JSON: {e}")))?;
    let mut de = serde_json::Deserializer::from_slice(body);
    let value = serde_path_to_error::deserialize(&mut de).map_err(map_error)?;
    de.end()
        .map_err(|e| ApiError::bad_json(format!("malformed JSON: {e}")))?;
    Ok(value)
}

fn map_error(e: serde_path_to_error::Error<serde_json::Error>) -> ApiError {
    let path = e.path().to_string();
    let inner = e.into_inner();
    let message = inner.to_string();
    match inner.classify() {
        // The document is known to be JSON: whatever fails now is about a value.
        Category::Data | Category::Syntax => {
            let message = if message.starts_with("number out of range") {
                format!("not a finite number: {message}")
            } else if message.starts_with("trailing characters") {
                format!("too many elements: {message}")
            } else {
                message
            };
            ApiError::invalid(field_of(&path, &message), message)
        }
        Category::Eof | Category::Io => ApiError::bad_json(format!("malformed JSON: {message}")),
    }
}

/// The field a serde message is about: the path, or for "missing field `x`" the path plus
/// `x` (serde reports it at the enclosing object). An unknown field's path ends with its name,
/// except inside the buffered tagged enum, where it ends at the enum: then the name is added.
fn field_of(path: &str, message: &str) -> Option<String> {
    let base = if path == "." { "" } else { path };
    let unknown = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.split('`').next())
        .filter(|name| base != *name && !base.ends_with(&format!(".{name}")));
    let named = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next())
        .or(unknown);
    match (named, base) {
        (Some(name), "") => Some(name.to_owned()),
        (Some(name), base) => Some(format!("{base}.{name}")),
        (None, "") => None,
        (None, base) => Some(base.to_owned()),
    }
}

/// An extractor like `axum::Json` whose rejections are [`ApiError`]s naming the field. It does
/// not insist on a `Content-Type` header (curl users forget it); the body must be JSON.
pub struct ApiJson<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for ApiJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let RawBody(bytes) = RawBody::from_request(req, state).await?;
        parse(&bytes).map(ApiJson)
    }
}

/// The body as bytes, for routes that check something before parsing it; rejections are
/// [`ApiError`]s: a body over the limit (`DefaultBodyLimit`, `[api] max_body_bytes`) is a JSON
/// 413, like every other error, instead of axum's plain text.
pub struct RawBody(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for RawBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        Bytes::from_request(req, state)
            .await
            .map(RawBody)
            .map_err(|e| {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::too_large()
                } else {
                    ApiError::bad_json(format!("could not read the body: {e}"))
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FormationDef, ReferenceDef};

    #[test]
    fn errors_name_the_field() {
        let e = parse::<FormationDef>(
            br#"{"usv_offsets":[[0,0],[1,"a"]],"uav_offset":[0,0],"altitude":5}"#,
        )
        .expect_err("must fail");
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.body.field.as_deref(), Some("usv_offsets[1][1]"));

        let e = parse::<FormationDef>(br#"{"usv_offsets":[],"uav_offset":[0,0]}"#)
            .expect_err("must fail");
        assert_eq!(e.body.field.as_deref(), Some("altitude"));

        let e = parse::<FormationDef>(br#"{"usv_offsets":[],"uav_offset":[0,0],"altitude":1e400}"#)
            .expect_err("must fail");
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.body.field.as_deref(), Some("altitude"));

        let e = parse::<FormationDef>(
            br#"{"usv_offsets":[],"uav_offset":[0,0],"altitude":5,"altitdue":6}"#,
        )
        .expect_err("must fail");
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.body.field.as_deref(), Some("altitdue"));

        let e = parse::<FormationDef>(br#"{"usv_offsets":"#).expect_err("must fail");
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
        let e = parse::<FormationDef>(br#"{"usv_offsets":[],"uav_offset":[0,0],"altitude":1} x"#)
            .expect_err("must fail");
        assert_eq!(e.status, StatusCode::BAD_REQUEST);
    }

    #[test]
    fn internally_tagged_variants_refuse_unknown_fields() {
        let ok = parse::<ReferenceDef>(
            br#"{"kind":"circle","centre":[0,0],"radius":5,"omega":0.1,"phase":0}"#,
        );
        assert!(ok.is_ok(), "{ok:?}");
        let e = parse::<ReferenceDef>(
            br#"{"kind":"circle","centre":[0,0],"radius":5,"omega":0.1,"phase":0,"radus":9}"#,
        )
        .expect_err("must fail");
        assert_eq!(e.status, StatusCode::UNPROCESSABLE_ENTITY);
        assert_eq!(e.body.field.as_deref(), Some("radus"));
    }
}
