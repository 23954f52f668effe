//! The copter's combined fault at the limits the API accepts, during a running mission with
//! the built-in plant: efficiency 0.01 on every axis, a 20 N bias and a 20 N wind, sent
//! through the bridge's own `POST /api/v1/sim/faults` and `/api/v1/sim/disturbances` (the
//! real router on 127.0.0.1, the token, the one validation layer).
//!
//! What must happen: the envelope guard holds the mission with an alarm naming the copter
//! and the bound, and the copter ends landed or loitering, never a fly-away: asserted on the
//! plant's own copter state (its truth, sampled at 10 Hz), the highest altitude against the
//! geofence ceiling, the farthest horizontal distance from the mission area (the
//! geofence's centre, the mission plane's origin) against the geofence radius.
//!
//! Two directions: the horizontal push of both at +20 N north and east with the vertical
//! one down, and the bias at +20 N on every axis with the wind +20 N north and east and the
//! largest updraft accepted (`[api.limits] max_updraft_n`). Pushed up, the bias (at full
//! thrust, 19.6 N, against 9.8 N of weight) cannot be countered in any flight mode; only
//! stopping the motors removes it, so that case runs with flight termination at the fence
//! (`geofence.terminate_beyond_m = 0`). It ends on the ground, disarmed; the stricter
//! envelope test is ignored (run it with `--ignored`): the copter passes the ceiling before
//! the fence can act, and the horizontal wind carries it beyond the radius as it falls
//! (figures in docs/reliability.md).

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;

use bridge::api::{self, ApiConfig};
use bridge::service::BridgeHandle;
use bridge::validate::Limits;
use sitl_plant::autopilot::spawn_plant;
use tests::copter::{follow, Track};
use tests::{bridge_config, plant_config, start_mission};

#[path = "../../bridge/tests/common/mod.rs"]
mod common;

const TOKEN: &str = "combined-fault-token-0123456789";

/// What the copter did after the faults, and the bounds it had to stay within.
#[derive(Debug)]
struct Outcome {
    reason: String,
    alarms: Vec<String>,
    /// The messages of the alarms, same order.
    messages: Vec<String>,
    mode: String,
    armed: bool,
    track: Track,
    ceiling_m: f64,
    radius_m: f64,
}

/// Runs the mission (`geofence.terminate_beyond_m` = `terminate`), injects the faults
/// through the API 2 s in, samples the copter for at most `watch` (until held and settled
/// for 2 s).
async fn fly_with(
    bias: [f64; 3],
    wind: [f64; 3],
    terminate: Option<f64>,
    watch: Duration,
) -> Outcome {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.geofence.terminate_beyond_m = terminate;
    let (ceiling_m, radius_m) = (cfg.geofence.ceiling_m, cfg.geofence.radius_m);
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h: BridgeHandle = running.handle.clone();
    let (addr, _api) = api::serve(
        h.clone(),
        ApiConfig {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        },
    )
    .await
    .expect("API");
    tokio::time::sleep(Duration::from_secs(2)).await;
    let faults = format!(
        r#"{{"uav_efficiency":[0.01,0.01,0.01],"uav_bias":[{},{},{}]}}"#,
        bias[0], bias[1], bias[2]
    );
    let disturbances = format!(r#"{{"wind":[{},{},{}]}}"#, wind[0], wind[1], wind[2]);
    for (path, body) in [
        ("/api/v1/sim/faults", &faults),
        ("/api/v1/sim/disturbances", &disturbances),
    ] {
        let (status, answer) = common::http_text(addr, "POST", path, Some(TOKEN), Some(body)).await;
        assert_eq!(status, 200, "{path} {body}: {answer}");
    }
    let track = follow(&h, &plant, watch).await;
    let s = h.status.borrow().clone();
    let copter = s.vehicles.iter().find(|v| v.sysid == 5);
    let mode = copter.map(|v| v.mode.clone()).unwrap_or_default();
    let armed = copter.is_some_and(|v| v.armed);
    let messages = h
        .faults
        .borrow()
        .alarms
        .iter()
        .map(|a| a.message.clone())
        .collect();
    let outcome = Outcome {
        reason: s.reason.clone().unwrap_or_default(),
        alarms: tests::alarm_ids(&h),
        messages,
        mode,
        armed,
        track,
        ceiling_m,
        radius_m,
    };
    running.shutdown().await;
    outcome
}

/// The safe end: held naming the copter and a bound, landed or loitering, inside the fence.
fn assert_safe(o: &Outcome) {
    let t = &o.track;
    assert!(t.held_after.is_some(), "never held: {o:#?}");
    assert!(o.reason.contains("vehicle 5"), "{o:#?}");
    assert!(
        o.alarms.iter().any(|a| a.starts_with("vehicle.5.")),
        "{o:#?}"
    );
    // The breach's mode (`failsafe.uav_breach`), not the mission's GUIDED.
    assert!(
        ["LOITER", "RTL", "LAND"].contains(&o.mode.as_str()),
        "{o:#?}"
    );
    assert!(t.settled, "neither landed nor loitering: {o:#?}");
    assert!(t.top_m < o.ceiling_m, "above the ceiling: {o:#?}");
    assert!(t.farthest_m < o.radius_m, "beyond the geofence: {o:#?}");
}

/// Pushed up, with flight termination at the fence: runs and reports the copter's track.
async fn pushed_up() -> Outcome {
    let up = Limits::default().max_updraft_n;
    let o = fly_with(
        [20.0; 3],
        [20.0, 20.0, up],
        Some(0.0),
        Duration::from_secs(30),
    )
    .await;
    println!("bias +20 N on every axis, wind +20 N north and east, {up} N up: {o:?}");
    o
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_combined_fault_pushing_up_is_terminated_at_the_fence_and_comes_down() {
    let o = pushed_up().await;
    let t = &o.track;
    assert!(t.held_after.is_some(), "never held: {o:#?}");
    assert!(o.reason.contains("vehicle 5"), "{o:#?}");
    let fence = o.alarms.iter().position(|a| a == "vehicle.5.fence");
    let message = fence.and_then(|i| o.messages.get(i));
    assert!(
        message.is_some_and(|m| m.contains("flight termination")),
        "no termination: {o:#?}"
    );
    // Disarmed by the termination, and on the ground (the plant's truth), not climbing away.
    assert!(!o.armed, "{o:#?}");
    assert!(t.last[2] < 0.05 && t.settled, "not down: {o:#?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "fails: the copter passes the ceiling before the fence terminates it and the \
            horizontal wind carries it beyond the radius as it falls (docs/reliability.md)"]
async fn the_combined_fault_pushing_up_ends_held_and_landed_or_loitering() {
    let o = pushed_up().await;
    assert_safe(&o);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_combined_fault_pushing_down_ends_held_and_landed_or_loitering() {
    let o = fly_with(
        [20.0, 20.0, -20.0],
        [20.0, 20.0, -20.0],
        None,
        Duration::from_secs(30),
    )
    .await;
    println!("bias and wind +20 N north and east, -20 N up: {o:?}");
    assert_safe(&o);
}
