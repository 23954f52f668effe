//! The OpenAPI 3.1 document of the API, generated from the route annotations with utoipa and
//! served at `GET /api/v1/openapi.json`.
//!
//! The served document carries the bounds the validator applies (`minimum`, `maximum`,
//! `exclusiveMinimum`, `minItems`, `maxItems` of every number and array in the request
//! schemas): [`document`] writes [`Limits::bounds`] of the configured `[api.limits]` and the
//! current fleet into the generated schemas, so the document and the checks cannot differ.

use axum::extract::State;
use axum::Json;
use serde_json::{json, Value};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use super::error::ErrorBody;
use super::routes::{self, Accepted};
use super::{probes, ws, AppState};
use crate::model;
use crate::validate::{Bound, Limits};

/// The document.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "bridge API",
        description = "Fly and watch the UAV-USV formation. Mutating calls need \
            `Authorization: Bearer <token>`; errors are `{ \"error\", \"field\" }`."
    ),
    paths(
        routes::get_status,
        routes::get_mission,
        routes::put_mission,
        routes::start,
        routes::hold,
        routes::resume,
        routes::stop,
        routes::get_formation,
        routes::put_formation,
        routes::get_faults,
        routes::sim_faults,
        routes::sim_disturbances,
        routes::sim_link,
        ws::telemetry,
        openapi_json,
        probes::healthz,
        probes::readyz,
        probes::metrics,
    ),
    components(schemas(
        ErrorBody,
        Accepted,
        Limits,
        model::Status,
        model::MissionDef,
        model::FormationDef,
        model::FaultReport,
        model::Telemetry,
        model::SimFaults,
        model::SimDisturbances,
        model::SimLink,
        model::VehicleStatus,
        model::AlarmEvent,
        probes::Health,
        probes::Readiness,
    )),
    modifiers(&BearerAuth),
    tags(
        (name = "status", description = "Mission state, vehicles, links"),
        (name = "mission", description = "The mission definition and its state machine"),
        (name = "formation", description = "Offsets of the formation"),
        (name = "faults", description = "Fault estimates and alarms"),
        (name = "simulation", description = "Faults, disturbances and links of the built-in plant"),
        (name = "telemetry", description = "Live telemetry (WebSocket)"),
    )
)]
pub struct ApiDoc;

struct BearerAuth;

impl Modify for BearerAuth {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// This document, with the bounds of the configured limits for the current fleet.
#[utoipa::path(get, path = "/api/v1/openapi.json", tag = "status",
    responses((status = 200, description = "The OpenAPI document")))]
pub(crate) async fn openapi_json(State(state): State<AppState>) -> Json<Value> {
    let usv_count = state.handle.formation.borrow().usv_offsets.len();
    Json(document(&state.settings.limits, usv_count))
}

/// The document with `limits`' bounds for a fleet of `usv_count` boats written into its
/// schemas.
pub fn document(limits: &Limits, usv_count: usize) -> Value {
    let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap_or(Value::Null);
    if let Some(schemas) = doc
        .pointer_mut("/components/schemas")
        .and_then(Value::as_object_mut)
    {
        for b in limits.bounds(usv_count) {
            let Some((name, steps)) = b.path.split_first() else {
                continue;
            };
            // Every bound lands somewhere (tests::every_bound_lands_in_the_document).
            if let Some(schema) = schemas.get_mut(*name) {
                apply(schema, steps, &b);
            }
        }
    }
    doc
}

/// Writes bound `b` at `steps` below `schema` (through `oneOf`/`anyOf` alternatives, such as
/// those of an `Option`); the number of places written.
fn apply(schema: &mut Value, steps: &[&str], b: &Bound) -> usize {
    let alternatives = ["oneOf", "anyOf", "allOf"]
        .into_iter()
        .find(|k| schema.get(*k).is_some_and(Value::is_array));
    if let Some(alts) = alternatives
        .and_then(|k| schema.get_mut(k))
        .and_then(Value::as_array_mut)
    {
        return match steps.first().and_then(|s| s.strip_prefix('@')) {
            Some(kind) => alts
                .iter_mut()
                .filter(|alt| {
                    alt.pointer("/properties/kind/enum")
                        .and_then(Value::as_array)
                        .is_some_and(|e| e.iter().any(|v| v == kind))
                })
                .map(|alt| apply(alt, &steps[1..], b))
                .sum(),
            None => alts.iter_mut().map(|alt| apply(alt, steps, b)).sum(),
        };
    }
    let Some((step, rest)) = steps.split_first() else {
        return write(schema, b);
    };
    if let Some(k) = item_index(step) {
        return prefix_item(schema, k).map_or(0, |n| apply(n, rest, b));
    }
    let next = if *step == "[]" {
        schema.get_mut("items")
    } else {
        schema.get_mut("properties").and_then(|p| p.get_mut(*step))
    };
    next.map_or(0, |n| apply(n, rest, b))
}

/// `[k]`: the k-th item of a fixed-size array.
fn item_index(step: &str) -> Option<usize> {
    step.strip_prefix('[')?.strip_suffix(']')?.parse().ok()
}

/// The schema of item `k` of an array (OpenAPI 3.1's `prefixItems`), made from `items`
/// for every position up to `k` when not there yet: once `prefixItems` exists, `items`
/// only covers the positions after it, so each earlier position keeps the bounds `items`
/// had (the `[]` bounds come first in [`Limits::bounds`]).
fn prefix_item(schema: &mut Value, k: usize) -> Option<&mut Value> {
    let items = schema.get("items")?.clone();
    let obj = schema.as_object_mut()?;
    let prefix = obj
        .entry("prefixItems")
        .or_insert_with(|| Value::Array(Vec::new()))
        .as_array_mut()?;
    while prefix.len() <= k {
        prefix.push(items.clone());
    }
    prefix.get_mut(k)
}

fn write(schema: &mut Value, b: &Bound) -> usize {
    let Some(obj) = schema.as_object_mut() else {
        return 0;
    };
    // `null`, the other alternative of an optional field, takes no bounds.
    if obj.get("type") == Some(&json!("null")) {
        return 0;
    }
    if let Some(lo) = b.minimum {
        let key = if b.exclusive_minimum {
            "exclusiveMinimum"
        } else {
            "minimum"
        };
        obj.insert(key.into(), json!(lo));
    }
    if let Some(hi) = b.maximum {
        obj.insert("maximum".into(), json!(hi));
    }
    if let Some([fewest, most]) = b.items {
        obj.insert("minItems".into(), json!(fewest));
        obj.insert("maxItems".into(), json!(most));
    }
    1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every number and array below `v`, with its path.
    fn leaves<'a>(v: &'a Value, path: String, out: &mut Vec<(String, &'a Value)>) {
        let Some(obj) = v.as_object() else {
            return;
        };
        let types: Vec<&str> = match obj.get("type") {
            Some(Value::String(t)) => vec![t.as_str()],
            Some(Value::Array(ts)) => ts.iter().filter_map(Value::as_str).collect(),
            _ => Vec::new(),
        };
        if types
            .iter()
            .any(|t| ["number", "integer", "array"].contains(t))
        {
            out.push((path.clone(), v));
        }
        if let Some(items) = obj.get("items") {
            leaves(items, format!("{path}[]"), out);
        }
        if let Some(props) = obj.get("properties").and_then(Value::as_object) {
            for (k, p) in props {
                leaves(p, format!("{path}.{k}"), out);
            }
        }
        for k in ["oneOf", "anyOf", "allOf"] {
            for (i, alt) in obj
                .get(k)
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
                .enumerate()
            {
                leaves(alt, format!("{path}/{k}{i}"), out);
            }
        }
    }

    #[test]
    fn every_request_number_and_array_is_bounded_by_the_limits() {
        let limits = Limits {
            max_offset_m: 123.0,
            ..Limits::default()
        };
        let doc = document(&limits, 4);
        let mut found = Vec::new();
        for name in [
            "MissionDef",
            "FormationDef",
            "ReferenceDef",
            "SimFaults",
            "UsvEfficiency",
            "SimDisturbances",
        ] {
            let s = &doc["components"]["schemas"][name];
            assert!(s.is_object(), "{name}");
            leaves(s, name.into(), &mut found);
        }
        assert!(found.len() > 30, "{}", found.len());
        for (path, v) in &found {
            let is_array = v.get("items").is_some();
            if is_array {
                assert!(
                    v.get("minItems").is_some() && v.get("maxItems").is_some(),
                    "{path}: {v}"
                );
            } else {
                let lo = v.get("minimum").or(v.get("exclusiveMinimum"));
                assert!(lo.is_some() && v.get("maximum").is_some(), "{path}: {v}");
            }
        }
        // The updraft's own bound on wind[2] (prefixItems), the other axes keep theirs.
        let wind = &doc["components"]["schemas"]["SimDisturbances"]["properties"]["wind"];
        let wind = wind
            .get("oneOf")
            .or(wind.get("anyOf"))
            .and_then(|alts| alts.as_array()?.iter().find(|a| a.get("items").is_some()))
            .unwrap_or(wind);
        let prefix = wind["prefixItems"].as_array().expect("wind prefixItems");
        assert_eq!(prefix.len(), 3, "{wind}");
        assert_eq!(prefix[0]["maximum"], limits.max_wind_n);
        assert_eq!(prefix[2]["maximum"], limits.max_updraft_n);
        assert_eq!(prefix[2]["minimum"], -limits.max_wind_n);
        let offsets = &doc["components"]["schemas"]["FormationDef"]["properties"]["usv_offsets"];
        assert_eq!(offsets["minItems"], 4);
        assert_eq!(offsets["items"]["items"]["maximum"], 123.0);
        assert_eq!(offsets["items"]["items"]["minimum"], -123.0);
    }

    #[test]
    fn every_bound_lands_in_the_document() {
        let limits = Limits::default();
        let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap();
        let schemas = doc["components"]["schemas"].as_object_mut().unwrap();
        for b in limits.bounds(3) {
            let (name, steps) = b.path.split_first().unwrap();
            let n = apply(schemas.get_mut(*name).unwrap(), steps, &b);
            assert!(n > 0, "{:?}", b.path);
        }
    }
}
