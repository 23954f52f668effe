//! The bridge on a Zenoh router (`[broker]`), against a real router in a process of its own
//! (this test binary run again as `bridge router` runs one: [`router_process`]) on a free
//! port of 127.0.0.1, with a client session of the test's own that subscribes and sends
//! commands as any user's program would:
//!
//! * the router is SIGKILLed mid-mission and restarted 3 s later: the formation is held
//!   throughout, by the bounds `tests/tests/mission.rs` holds it to without a broker (no
//!   violation, the UAV within 0.05 m, each boat's RMS within 0.02 m over the 12 s window),
//!   and the telemetry is back at the subscriber within 5 s of the restart, the liveliness
//!   token too;
//! * commands: unauthenticated, wrongly signed, stale, replayed ones are refused with the
//!   API's 401 and change nothing, each counted; a bad body is the API's 422 naming the
//!   field, a Hold in Idle its 409; raw MAVLink has no command.
//!
//! Every wait is bounded.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bridge::broker::{auth, keys};
use bridge::config::{BrokerConfig, BrokerKind};
use bridge::model::{MissionState, UavActuation, UsvActuation};
use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::procs::{free_port, Guard};
use tests::{bridge_config, plant_config, wait_held};

const KEY: &str = "test-formation-key-0123456789";

/// Not a test: the router process of the tests below.
#[test]
#[ignore = "the router process of the other tests"]
fn router_process_main() {
    tests::procs::router_main();
}

fn router_process(port: u16) -> Guard {
    Guard(tests::procs::router_process("router_process_main", port))
}

fn broker_config(port: u16, formation: &str) -> BrokerConfig {
    BrokerConfig {
        kind: Some(BrokerKind::Zenoh),
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        formation: Some(formation.into()),
        key: Some(KEY.into()),
        ..BrokerConfig::default()
    }
}

async fn client(port: u16) -> zenoh::Session {
    let cfg =
        bridge::broker::client_config(&[format!("tcp/127.0.0.1:{port}")], Duration::from_secs(2))
            .expect("config");
    zenoh::open(cfg).await.expect("client session")
}

/// A command's answer: its status and its JSON.
async fn command(
    s: &zenoh::Session,
    formation: &str,
    cmd: &str,
    body: &[u8],
    attachment: Option<String>,
) -> (u16, serde_json::Value) {
    let mut get = s
        .get(keys::command(formation, cmd))
        .payload(body.to_vec())
        .timeout(Duration::from_secs(5));
    if let Some(a) = attachment {
        get = get.attachment(a);
    }
    let replies = get.await.expect("get");
    let reply = replies.recv_async().await.expect("an answer");
    let (status, bytes) = match reply.result() {
        Ok(s) => (200, s.payload().to_bytes().into_owned()),
        Err(e) => (
            keys::status_of(&e.encoding().to_string()).expect("a status"),
            e.payload().to_bytes().into_owned(),
        ),
    };
    (status, serde_json::from_slice(&bytes).expect("JSON"))
}

fn signed(formation: &str, cmd: &str, body: &[u8]) -> String {
    auth::sign(
        KEY.as_bytes(),
        formation,
        cmd,
        body,
        auth::unix_ms(),
        &auth::nonce(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_are_signed_and_a_refusal_changes_nothing() {
    tests::capture_logs();
    let port = free_port();
    let mut router = router_process(port);
    let mut pc = plant_config();
    pc.usvs = 1;
    pc.uav = false;
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.formation.usv_offsets = vec![[0.0, 0.0]];
    let running = service::start(cfg, Some(plant)).await.expect("service");
    let h = running.handle.clone();
    let f = "cmd-test";
    let broker = bridge::broker::start(h.clone(), &broker_config(port, f), KEY).expect("broker");
    let s = client(port).await;
    // The queryable is declared once the broker is on the router.
    let t0 = Instant::now();
    while !h.metrics.broker.connected.load(Ordering::Relaxed) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "broker not connected"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;

    let state = |h: &service::BridgeHandle| h.status.borrow().state;
    let (st, body) = command(&s, f, "start", b"", None).await;
    assert_eq!(st, 401, "{body}");
    assert_eq!(body["field"], "attachment");
    let wrong = auth::sign(
        b"another-key-entirely",
        f,
        "start",
        b"",
        auth::unix_ms(),
        &auth::nonce(),
    );
    let (st, body) = command(&s, f, "start", b"", Some(wrong)).await;
    assert_eq!(st, 401, "{body}");
    assert!(
        body["error"].as_str().unwrap().contains("wrong signature"),
        "{body}"
    );
    let stale = auth::sign(
        KEY.as_bytes(),
        f,
        "start",
        b"",
        auth::unix_ms() - 60_000,
        &auth::nonce(),
    );
    let (st, body) = command(&s, f, "start", b"", Some(stale)).await;
    assert_eq!(st, 401, "{body}");
    assert!(
        body["error"].as_str().unwrap().starts_with("stale"),
        "{body}"
    );
    let (st, body) = command(&s, f, "start", b"", Some("uavusv-hmac-v1 x".into())).await;
    assert_eq!(st, 401, "{body}");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(
        state(&h),
        MissionState::Idle,
        "a refused start changed nothing"
    );

    // The API's own errors, from an authenticated caller.
    let bad = br#"{"usv_offsets":[[0,0]],"uav_offset":[0,0],"altitude":-1}"#;
    let (st, body) = command(&s, f, "formation", bad, Some(signed(f, "formation", bad))).await;
    assert_eq!(
        (st, body["field"].as_str()),
        (422, Some("altitude")),
        "{body}"
    );
    let typo = br#"{"usv_offsets":[[0,0]],"uav_offset":[0,0],"altitdue":5}"#;
    let (st, body) = command(&s, f, "formation", typo, Some(signed(f, "formation", typo))).await;
    assert_eq!(st, 422, "{body}");
    let (st, body) = command(&s, f, "formation", b"{", Some(signed(f, "formation", b"{"))).await;
    assert_eq!(st, 400, "{body}");
    let (st, body) = command(&s, f, "hold", b"", Some(signed(f, "hold", b""))).await;
    assert_eq!(st, 409, "{body}");
    let (st, body) = command(
        &s,
        f,
        "mavlink",
        b"\xfd\x09",
        Some(signed(f, "mavlink", b"\xfd\x09")),
    )
    .await;
    assert_eq!(st, 404, "raw MAVLink has no command: {body}");

    // Accepted once; the same attachment again is a replay.
    let start = signed(f, "start", b"");
    let (st, body) = command(&s, f, "start", b"", Some(start.clone())).await;
    assert_eq!(st, 200, "{body}");
    assert_eq!(body, serde_json::json!({"ok": true, "request": "start"}));
    let (st, body) = command(&s, f, "start", b"", Some(start)).await;
    assert_eq!(st, 401, "{body}");
    assert!(
        body["error"].as_str().unwrap().starts_with("replayed"),
        "{body}"
    );
    let good = br#"{"usv_offsets":[[0,0]],"uav_offset":[0,0],"altitude":6}"#;
    let (st, body) = command(&s, f, "formation", good, Some(signed(f, "formation", good))).await;
    assert_eq!(st, 200, "{body}");
    assert_eq!(h.formation.borrow().altitude, 6.0);
    let (st, _) = command(&s, f, "stop", b"", Some(signed(f, "stop", b""))).await;
    assert_eq!(st, 200);

    let b = &h.metrics.broker;
    let refused: Vec<u64> = b
        .refused
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .collect();
    // unauthenticated, malformed, bad_signature, stale, replayed, busy
    assert_eq!(refused, [1, 1, 1, 1, 1, 0], "refusals counted by reason");
    assert_eq!(b.accepted.load(Ordering::Relaxed), 3);
    let text = bridge::metrics::render(&bridge::metrics::registry(
        h.metrics.clone(),
        h.status.clone(),
        h.faults.clone(),
    ))
    .expect("metrics");
    assert!(
        text.contains("bridge_broker_refused_total{reason=\"replayed\"} 1"),
        "{text}"
    );
    assert!(
        text.contains("bridge_broker_commands_total{outcome=\"accepted\"} 3"),
        "{text}"
    );
    let _ = s.close().await;
    broker.shutdown().await;
    running.shutdown().await;
    router.kill();
}

/// Telemetry samples seen by a subscriber: their arrival times.
type Arrivals = Arc<std::sync::Mutex<Vec<Instant>>>;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_router_restart_mid_mission_keeps_the_formation_and_the_publications_come_back() {
    tests::capture_logs();
    let port = free_port();
    let mut router = router_process(port);
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    // The full law at 100 Hz, as tests/tests/mission.rs flies it.
    cfg.fly_full_law();
    cfg.mission.usv_actuation = UsvActuation::Force;
    cfg.mission.uav_actuation = UavActuation::Attitude;
    let f = "restart-test";
    let running = tests::start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    let broker = bridge::broker::start(h.clone(), &broker_config(port, f), KEY).expect("broker");
    let s = client(port).await;
    let arrivals: Arrivals = Arc::default();
    let seen = arrivals.clone();
    let _sub = s
        .declare_subscriber(keys::key(f, "telemetry"))
        .callback(move |_| seen.lock().expect("lock").push(Instant::now()))
        .await
        .expect("subscriber");
    // The token's comings and goings: (when, alive).
    let tokens: Arc<std::sync::Mutex<Vec<(Instant, bool)>>> = Arc::default();
    let seen = tokens.clone();
    let _live = s
        .liveliness()
        .declare_subscriber(keys::key(f, "alive"))
        .callback(move |sample| {
            let put = sample.kind() == zenoh::sample::SampleKind::Put;
            seen.lock().expect("lock").push((Instant::now(), put));
        })
        .await
        .expect("liveliness subscriber");
    let held = wait_held(&h, 0.05, Duration::from_secs(2), Duration::from_secs(30))
        .await
        .unwrap_or_else(|b| panic!("not held: {b:?}"));
    println!("held from t = {:.1} s", held.since_s);
    assert!(
        !arrivals.lock().unwrap().is_empty(),
        "telemetry on the router before the restart"
    );

    // The window: 2 s, the router killed, 3 s without it, restarted, 7 s more.
    let window = tokio::spawn({
        let h = h.clone();
        async move { tests::steady_state(&h, 0.05, Duration::from_secs(12)).await }
    });
    tokio::time::sleep(Duration::from_secs(2)).await;
    router.kill();
    let killed = Instant::now();
    tokio::time::sleep(Duration::from_secs(3)).await;
    let mut router = router_process(port);
    let restarted = Instant::now();
    let steady = window.await.expect("window");
    let back = arrivals
        .lock()
        .unwrap()
        .iter()
        .find(|t| **t > restarted)
        .map(|t| t.duration_since(restarted));
    let during = arrivals
        .lock()
        .unwrap()
        .iter()
        .filter(|t| **t > killed + Duration::from_millis(100) && **t < restarted)
        .count();
    let token_back = tokens
        .lock()
        .unwrap()
        .iter()
        .find(|(t, put)| *put && *t > restarted)
        .map(|(t, _)| t.duration_since(restarted));
    let status = h.status.borrow().clone();
    println!(
        "router restart: telemetry back at the subscriber {back:?} after the restart ({during} \
         samples while it was down), the token within {token_back:?}; the 12 s window ({} \
         frames): USV max {:.4?} m, RMS {:.4?} m, UAV max |e| {:.4?} m, {} re-anchors, {} \
         clips, {} violations; control rate {:.1} Hz; broker: {} published, {} dropped",
        steady.frames,
        steady.usv_max,
        steady.usv_rms,
        steady.uav_max,
        steady.reanchors,
        steady.clips,
        steady.violations,
        status.control_rate_hz,
        h.metrics.broker.published.load(Ordering::Relaxed),
        h.metrics.broker.dropped_total(),
    );
    let _ = s.close().await;
    broker.shutdown().await;
    running.shutdown().await;
    router.kill();
    assert!(steady.frames > 60, "too few frames: {}", steady.frames);
    assert_eq!(
        steady.violations, 0,
        "the formation was lost across the restart"
    );
    for (k, e) in steady.uav_max.iter().enumerate() {
        assert!(*e <= 0.05, "UAV |e| on axis {k} reached {e:.4} m");
    }
    for (i, rms) in steady.usv_rms.iter().enumerate() {
        assert!(*rms <= 0.02, "boat {} RMS {rms:.4} m", i + 1);
    }
    let back = back.expect("telemetry after the restart");
    assert!(
        back < Duration::from_secs(5),
        "telemetry back after {back:?}"
    );
    let token_back = token_back.expect("the liveliness token after the restart");
    assert!(
        token_back < Duration::from_secs(5),
        "the liveliness token back after {token_back:?}"
    );
}
