//! The API end to end against the real service with the built-in plant: over HTTP and the
//! WebSocket on 127.0.0.1 (ephemeral ports), the mission from idle to running, held, resumed
//! and stopped; a formation change, fault injection and its alarm, disturbances; and the
//! refusals (token, bad input, wrong state) changing nothing. Every wait is bounded.

use std::net::{Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};

use futures_util::StreamExt;
use serde_json::{json, Value};

use bridge::api::{self, ApiConfig};
use bridge::config::Config;
use bridge::model::{MissionState, Telemetry};

mod common;

const TOKEN: &str = "e2e-token-9f8e7d";

/// One HTTP/1.1 exchange: the status code and the JSON body (Null when it is not JSON).
async fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<&str>,
) -> (u16, Value) {
    let (status, text) = common::http_text(addr, method, path, token, body).await;
    (status, serde_json::from_str(&text).unwrap_or(Value::Null))
}

async fn get(addr: SocketAddr, path: &str) -> Value {
    let (code, v) = http(addr, "GET", path, None, None).await;
    assert_eq!(code, 200, "GET {path}");
    v
}

/// Polls GET `path` until `pred` holds, at most `within`.
async fn wait_get(
    addr: SocketAddr,
    path: &str,
    within: Duration,
    what: &str,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    let t0 = Instant::now();
    loop {
        let v = get(addr, path).await;
        if pred(&v) {
            return v;
        }
        assert!(
            t0.elapsed() < within,
            "waited {within:?} for {what}; last {v}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// The service with the built-in plant and the API on an ephemeral loopback port, once every
/// vehicle is placed.
async fn start() -> (bridge::service::Running, SocketAddr) {
    let mut cfg = Config::embedded();
    if let Some(p) = cfg.plant.as_mut() {
        p.ready_after_s = 0.5;
    }
    cfg.recording.dir = None;
    cfg.serve_api = false;
    // The embedded default flies the full-law profiles (Config::fly_full_law): the UAV
    // efficiency fault acts on the ground law's thrust, so the estimator sees it (in the
    // velocity profile the autopilot's own loop hides it).
    let service = bridge::service::start(cfg, None)
        .await
        .expect("the service starts");
    let api_cfg = ApiConfig {
        bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
        token: Some(TOKEN.into()),
        ..ApiConfig::default()
    };
    let (addr, _server) = api::serve(service.handle.clone(), api_cfg)
        .await
        .expect("bind");
    assert!(addr.ip().is_loopback());

    wait_get(
        addr,
        "/api/v1/status",
        Duration::from_secs(20),
        "every vehicle placed",
        |s| {
            let vs = s["vehicles"]
                .as_array()
                .map(Vec::as_slice)
                .unwrap_or_default();
            vs.len() == 5 && vs.iter().all(|v| !v["position_ned"].is_null())
        },
    )
    .await;
    (service, addr)
}

async fn start_mission(addr: SocketAddr) {
    let (code, _) = http(addr, "POST", "/api/v1/mission/start", Some(TOKEN), None).await;
    assert_eq!(code, 200);
    wait_get(
        addr,
        "/api/v1/status",
        Duration::from_secs(30),
        "running",
        |s| s["state"] == json!("running"),
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_api_flies_the_built_in_plant() {
    let (service, addr) = start().await;
    let s = get(addr, "/api/v1/status").await;
    assert_eq!(s["simulated"], json!(true));
    assert_eq!(s["state"], json!("idle"));
    let doc = get(addr, "/api/v1/openapi.json").await;
    assert!(doc["paths"]["/api/v1/formation"]["put"].is_object());
    let faults = get(addr, "/api/v1/faults").await;
    assert!(faults["uav"]["rho_threshold"].as_f64().is_some());

    // Refusals change nothing.
    let formation = get(addr, "/api/v1/formation").await;
    let mut changed = formation.clone();
    changed["usv_offsets"][1][0] = json!(3.0);
    let changed_text = changed.to_string();
    for token in [None, Some("wrong")] {
        let (code, _) = http(addr, "PUT", "/api/v1/formation", token, Some(&changed_text)).await;
        assert_eq!(code, 401);
    }
    let mut dup = formation.clone();
    dup["usv_offsets"][2] = dup["usv_offsets"][1].clone();
    let (code, err) = http(
        addr,
        "PUT",
        "/api/v1/formation",
        Some(TOKEN),
        Some(&dup.to_string()),
    )
    .await;
    assert_eq!((code, err["field"].as_str()), (422, Some("usv_offsets[2]")));
    let (code, err) = http(
        addr,
        "PUT",
        "/api/v1/formation",
        Some(TOKEN),
        Some(r#"{"usv_offsets": [["#),
    )
    .await;
    assert_eq!((code, err["field"].clone()), (400, Value::Null));
    assert_eq!(get(addr, "/api/v1/formation").await, formation);
    let (code, err) = http(addr, "POST", "/api/v1/mission/resume", Some(TOKEN), None).await;
    assert_eq!(code, 409, "resume when idle: {err}");
    assert_eq!(get(addr, "/api/v1/status").await["state"], json!("idle"));

    // A new formation before the start is taken as it is.
    let (code, _) = http(
        addr,
        "PUT",
        "/api/v1/formation",
        Some(TOKEN),
        Some(&changed_text),
    )
    .await;
    assert_eq!(code, 200);
    assert_eq!(get(addr, "/api/v1/formation").await, changed);

    // Start: running, and the telemetry WebSocket streams frames of it.
    let (mut ws, _) =
        tokio_tungstenite::connect_async(format!("ws://{addr}/api/v1/telemetry?token={TOKEN}"))
            .await
            .expect("the WebSocket opens");
    start_mission(addr).await;
    let t0 = Instant::now();
    let mut running_frames = 0;
    while running_frames < 10 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "10 running frames within 10 s"
        );
        let msg = tokio::time::timeout(Duration::from_secs(5), ws.next())
            .await
            .expect("a frame within 5 s")
            .expect("open")
            .expect("a message");
        if let tokio_tungstenite::tungstenite::Message::Text(text) = msg {
            let f: Telemetry = serde_json::from_str(&text).expect("a Telemetry");
            if f.state == MissionState::Running {
                assert_eq!(f.usvs.len(), 4);
                assert!(f.uav.is_some());
                running_frames += 1;
            }
        }
    }
    // The mission cannot be replaced in flight.
    let mission = get(addr, "/api/v1/mission").await;
    let mut m2 = mission.clone();
    m2["control_rate_hz"] = json!(25.0);
    let (code, _) = http(
        addr,
        "PUT",
        "/api/v1/mission",
        Some(TOKEN),
        Some(&m2.to_string()),
    )
    .await;
    assert_eq!(code, 409);
    assert_eq!(get(addr, "/api/v1/mission").await, mission);

    // Fault injection and disturbances: validated, then accepted by the plant.
    let (code, _) = http(
        addr,
        "POST",
        "/api/v1/sim/disturbances",
        Some(TOKEN),
        Some(r#"{"current": [0.05, 0]}"#),
    )
    .await;
    assert_eq!(code, 200);
    let (code, err) = http(
        addr,
        "POST",
        "/api/v1/sim/faults",
        Some(TOKEN),
        Some(r#"{"uav_efficiency": [1, 1, 1.5]}"#),
    )
    .await;
    assert_eq!(
        (code, err["field"].as_str()),
        (422, Some("uav_efficiency[2]"))
    );
    let (code, _) = http(
        addr,
        "POST",
        "/api/v1/sim/faults",
        Some(TOKEN),
        Some(r#"{"uav_efficiency": [1, 1, 0.6]}"#),
    )
    .await;
    assert_eq!(code, 200);
    // Hold, resume, stop.
    for (action, state) in [
        ("hold", "holding"),
        ("resume", "running"),
        ("stop", "stopped"),
    ] {
        let (code, err) = http(
            addr,
            "POST",
            &format!("/api/v1/mission/{action}"),
            Some(TOKEN),
            None,
        )
        .await;
        assert_eq!(code, 200, "{action}: {err}");
        wait_get(
            addr,
            "/api/v1/status",
            Duration::from_secs(30),
            state,
            |s| s["state"] == json!(state),
        )
        .await;
        // As an operator would: a moment in each state.
        tokio::time::sleep(Duration::from_secs(2)).await;
    }
    service.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_injected_uav_efficiency_fault_raises_the_alarm() {
    let (service, addr) = start().await;
    start_mission(addr).await;
    // Some flight first, then the fault.
    tokio::time::sleep(Duration::from_secs(3)).await;
    let (code, _) = http(
        addr,
        "POST",
        "/api/v1/sim/faults",
        Some(TOKEN),
        Some(r#"{"uav_efficiency": [1, 1, 0.6]}"#),
    )
    .await;
    assert_eq!(code, 200);
    let faults = wait_get(
        addr,
        "/api/v1/faults",
        Duration::from_secs(30),
        "the efficiency alarm on z",
        |f| {
            f["alarms"].as_array().is_some_and(|a| {
                a.iter().any(|a| {
                    a["message"]
                        .as_str()
                        .is_some_and(|m| m.contains("efficiency") && m.contains(" z"))
                })
            })
        },
    )
    .await;
    assert!(faults["uav"]["rho_hat"][2].as_f64().unwrap() < 0.95);

    service.shutdown().await;
}
