//! The copter's combined fault at the limits the API accepts, during a running mission with
//! the built-in plant: efficiency 0.01 on every axis, a 20 N bias and a 20 N wind, sent
//! through the bridge's own `POST /api/v1/sim/faults` and `/api/v1/sim/disturbances` (the
//! real router on 127.0.0.1, the token, the one validation layer).
//!
//! What must happen: the envelope guard holds the mission with an alarm naming the copter
//! and the bound, and the copter ends landed or loitering, never a fly-away: asserted on the
//! plant's own copter state (its truth, sampled at 10 Hz), the highest altitude against the
//! geofence ceiling, the farthest horizontal distance from the mission area (the
//! geofence's centre, the mission frame's origin) against the geofence radius.
//!
//! Two directions: the horizontal push of both at +20 N north and east with the vertical
//! one down, and every axis at +20 N. The second is ignored (run it with `--ignored`): its
//! net upward force, 40 N against 9.8 N of weight with 1 % of the thrust and a thrust that
//! only lifts, cannot be countered in any flight mode; the guard holds the mission at once,
//! the copter climbs away all the same (figures in docs/reliability.md).

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::Duration;

use bridge::api::{self, ApiConfig};
use bridge::handle::BridgeHandle;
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
    mode: String,
    track: Track,
    ceiling_m: f64,
    radius_m: f64,
}

/// Runs the mission, injects the faults through the API 2 s in, samples the copter for at
/// most `watch` (until held and settled for 2 s).
async fn fly_with(bias: [f64; 3], wind: [f64; 3], watch: Duration) -> Outcome {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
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
    let mode = s
        .vehicles
        .iter()
        .find(|v| v.sysid == 5)
        .map(|v| v.mode.clone())
        .unwrap_or_default();
    let outcome = Outcome {
        reason: s.reason.clone().unwrap_or_default(),
        alarms: tests::alarm_ids(&h),
        mode,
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "fails: an upward bias plus wind beyond the weight is unflyable, the plant's \
            copter climbs away after the hold (docs/reliability.md)"]
async fn the_combined_fault_pushing_up_ends_held_and_landed_or_loitering() {
    let o = fly_with([20.0; 3], [20.0; 3], Duration::from_secs(30)).await;
    println!("bias and wind +20 N on every axis: {o:?}");
    assert_safe(&o);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_combined_fault_pushing_down_ends_held_and_landed_or_loitering() {
    let o = fly_with(
        [20.0, 20.0, -20.0],
        [20.0, 20.0, -20.0],
        Duration::from_secs(30),
    )
    .await;
    println!("bias and wind +20 N north and east, -20 N up: {o:?}");
    assert_safe(&o);
}
