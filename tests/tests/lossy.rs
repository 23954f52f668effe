//! Lossy links: the plant impairs its own links (`sitl_plant::autopilot::impair`), the
//! bridge flies the full law (`Config::fly_full_law`) through them. Real plant, real sockets
//! on 127.0.0.1, every wait bounded.
//!
//! * 20 % loss on every link, both ways, from before the bridge connects, alone and with
//!   50 +- 30 ms of delay (uniform jitter): the mission prepares and runs, the formation is
//!   held (every boat below 0.1 m, the UAV inside its funnel, no re-anchor or clip), then
//!   stays held for the window (`BRIDGE_TEST_LOSSY_S`, 30 s unless set;
//!   docs/reliability.md has 120 s and 600 s runs), no vehicle is ever marked lost and no
//!   fault-estimate alarm (`uav.*`) is raised.
//!   BRIDGE_TEST_LINK_LOSS, BRIDGE_TEST_LINK_DELAY_MS, BRIDGE_TEST_LINK_JITTER_MS and
//!   BRIDGE_TEST_LINK_DIRECTION (`both`, the default, `uplink` or `downlink`) change the
//!   impairment for experiments; BRIDGE_TEST_RECORD records the run.
//! * A 5 s cut of boat 2's link (both ways): lost within the stale time, the mission holds;
//!   when the cut ends the boat is back, the operator resumes, and the formation is held
//!   again within 10 s.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;

use bridge::model::{MissionState, Request};
use bridge::service;
use bridge::service::BridgeHandle;
use sitl_plant::autopilot::impair::{AllVehicles, Direction, LinkChange, LinkTarget};
use sitl_plant::autopilot::spawn_plant;
use tests::{
    bridge_config, plant_config, start_mission, start_mission_within, steady_state, wait_held,
    wait_state,
};

/// What a watcher saw while the formation flew: vehicles marked lost, alarms raised.
#[derive(Debug, Default)]
struct Seen {
    lost: BTreeSet<u8>,
    alarms: BTreeSet<String>,
    states: BTreeSet<String>,
}

/// Watches the status and the fault report every 50 ms until `stop` fires (at most
/// `limit`).
fn watch(
    h: &BridgeHandle,
    limit: Duration,
    mut stop: tokio::sync::oneshot::Receiver<()>,
) -> tokio::task::JoinHandle<Seen> {
    let h = h.clone();
    tokio::spawn(async move {
        let mut seen = Seen::default();
        let deadline = tokio::time::Instant::now() + limit;
        let mut tick = tokio::time::interval(Duration::from_millis(50));
        while tokio::time::Instant::now() < deadline {
            tokio::select! {
                _ = tick.tick() => {}
                _ = &mut stop => break,
            }
            let s = h.status.borrow().clone();
            seen.states.insert(format!("{:?}", s.state));
            for v in s.vehicles.iter().filter(|v| v.link.lost) {
                seen.lost.insert(v.sysid);
            }
            for a in &h.faults.borrow().alarms {
                seen.alarms.insert(a.id.clone());
            }
        }
        seen
    })
}

/// How long the lossy start may take to bring every vehicle's first position and attitude.
/// A stream request and its answer both arrive with probability 0.8 x 0.8 = 0.64 here; one
/// request is in flight per vehicle, and an unanswered one holds the next for 1 s (three
/// times in a row, then with a back-off of 2, 4, 8 s). The streams' own test puts the p99
/// of position and attitude at about 4.3 s; 20 s leaves room for a loaded CI machine
/// (docs/reliability.md, "The first telemetry through the loss").
const LOSSY_TELEMETRY: Duration = Duration::from_secs(20);
/// How long the preparation may take through the loss: each vehicle confirms its seven GCS
/// failsafe and fence parameters, its mode and its arming (the copter its take-off too) in
/// turn, and a request or its answer lost costs a 1 s retry; at
/// 0.64 per round trip that is about 1 s a step on average, more on a bad draw
/// (docs/reliability.md, "The preparation through the loss"); 45 s leaves room for a
/// loaded CI machine.
const LOSSY_PREPARATION: Duration = Duration::from_secs(45);

fn window() -> Duration {
    let s = std::env::var("BRIDGE_TEST_LOSSY_S")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(30.0);
    Duration::from_secs_f64(s)
}

/// 20 % loss on every link, both ways: held, nobody lost, no false alarm.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_percent_loss_holds_the_formation() {
    fly_through(0.2, 0.0, 0.0).await;
}

/// 20 % loss and 50 +- 30 ms each way (uniform jitter): held, nobody lost, no false alarm.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_percent_loss_and_jitter_hold_the_formation() {
    fly_through(0.2, 50.0, 30.0).await;
}

/// Flies the full law with `loss`, `delay_ms` +- `jitter_ms` on every link (each
/// overridable from the environment) and checks the formation, liveness and alarms.
async fn fly_through(loss: f64, delay_ms: f64, jitter_ms: f64) {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let env = |name: &str, default: f64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(default)
    };
    // A misspelt direction must not run the experiment both ways unnoticed.
    let direction = match std::env::var("BRIDGE_TEST_LINK_DIRECTION").as_deref() {
        Err(_) | Ok("both") => Direction::Both,
        Ok("uplink") => Direction::Uplink,
        Ok("downlink") => Direction::Downlink,
        Ok(other) => {
            panic!("BRIDGE_TEST_LINK_DIRECTION: {other:?} is not both, uplink or downlink")
        }
    };
    let lossy = LinkChange {
        direction,
        loss: Some(env("BRIDGE_TEST_LINK_LOSS", loss)),
        delay_ms: Some(env("BRIDGE_TEST_LINK_DELAY_MS", delay_ms)),
        jitter_ms: Some(env("BRIDGE_TEST_LINK_JITTER_MS", jitter_ms)),
        ..Default::default()
    };
    plant
        .set_link(LinkTarget::All(AllVehicles::All), &lossy)
        .expect("impair");
    let rec = std::env::var_os("BRIDGE_TEST_RECORD").map(std::path::PathBuf::from);
    let mut cfg = bridge_config(&pc, rec.as_deref());
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.fly_full_law();
    let stale_s = cfg.failsafe.stale_s;
    let running = start_mission_within(cfg, Some(plant), LOSSY_TELEMETRY, LOSSY_PREPARATION).await;
    let h = running.handle.clone();
    let window = window();
    let (stop, stopped) = tokio::sync::oneshot::channel();
    let watcher = watch(&h, Duration::from_secs(70) + window, stopped);
    let held = wait_held(&h, 0.1, Duration::from_secs(2), Duration::from_secs(60)).await;
    let steady = match &held {
        Ok(_) => Some(steady_state(&h, 0.1, window).await),
        Err(_) => None,
    };
    let status = h.status.borrow().clone();
    let rho_hat = h.faults.borrow().uav.rho_hat;
    let _ = stop.send(());
    let seen = watcher.await.expect("watcher");
    let dropped: Vec<(u8, u64)> = status
        .vehicles
        .iter()
        .map(|v| (v.sysid, v.link.dropped))
        .collect();
    running.shutdown().await;
    println!("seen: {seen:?}");
    let f = held.unwrap_or_else(|f| {
        panic!(
            "not held under {lossy:?}: USV errors {:?} m, UAV error {:?} in funnel {:?}, \
             state {:?} {:?}",
            f.usv_errors, f.uav_error, f.uav_funnel, status.state, status.reason
        )
    });
    let st = steady.unwrap_or_default();
    println!(
        "{lossy:?}: held from t = {:.1} s; the next {:.0} s ({} frames): USV max \
         {:.4?} m, RMS {:.4?} m, UAV max |e| {:.4?} m in funnel {:?} m, {} re-anchors, {} \
         clips, {} violations; rhohat at the end {rho_hat:.4?}; frames lost by sequence gaps \
         {dropped:?}; stale time {stale_s} s",
        f.since_s,
        window.as_secs_f64(),
        st.frames,
        st.usv_max,
        st.usv_rms,
        st.uav_max,
        f.uav_funnel,
        st.reanchors,
        st.clips,
        st.violations,
    );
    assert!(
        seen.lost.is_empty(),
        "vehicles marked lost: {:?}",
        seen.lost
    );
    let estimate_alarms: Vec<&String> = seen
        .alarms
        .iter()
        .filter(|a| a.starts_with("uav."))
        .collect();
    assert!(
        estimate_alarms.is_empty(),
        "false alarms: {estimate_alarms:?}"
    );
    assert!(st.frames > 50, "too few frames in the window");
    assert_eq!(st.violations, 0, "the formation was lost after it was held");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_five_second_cut_holds_then_resumes() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.fly_full_law();
    let stale_s = cfg.failsafe.stale_s;
    let stream_hz = cfg.streams.position_hz;
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h = running.handle.clone();
    wait_held(&h, 0.1, Duration::from_secs(2), Duration::from_secs(40))
        .await
        .unwrap_or_else(|f| panic!("not held before the cut: {f:?}"));

    let cut_s = 5.0;
    let cut = LinkChange {
        cut_s: Some(cut_s),
        ..Default::default()
    };
    let cut_at = tokio::time::Instant::now();
    plant.set_link(LinkTarget::Sysid(2), &cut).expect("cut");
    let s = wait_state(
        &h,
        MissionState::Holding,
        Duration::from_secs_f64(stale_s + 2.0),
    )
    .await
    .unwrap_or_else(|s| panic!("not holding: {:?} {:?}", s.state, s.reason));
    let lost_after = cut_at.elapsed().as_secs_f64();
    let reason = s.reason.clone().unwrap_or_default();
    println!("lost after {lost_after:.2} s (stale time {stale_s} s): {reason}");
    assert!(reason.contains("vehicle 2 lost"), "{reason}");
    // The stale time runs from the last frame received, which can land just before
    // `cut_at` is taken: so the bound from `cut_at` allows one position period, and the
    // exact bound is checked on the boat's own frame ages in the status that held.
    let period_s = 1.0 / stream_hz;
    assert!(
        lost_after >= stale_s - period_s,
        "lost after {lost_after} s, more than one frame period before the stale time"
    );
    let boat = s
        .vehicles
        .iter()
        .find(|v| v.sysid == 2)
        .expect("vehicle 2 in the status");
    for (what, age) in [
        ("heartbeat", boat.link.heartbeat_age_s),
        ("position", boat.link.position_age_s),
    ] {
        let age = age.unwrap_or_else(|| panic!("no {what} age"));
        assert!(
            age >= stale_s,
            "lost with its last {what} {age} s old, before the stale time"
        );
    }
    assert!(
        lost_after <= stale_s + 1.0,
        "lost only after {lost_after} s"
    );

    // The cut ends by itself: the boat is back (the TCP connection never closed).
    tests::wait_status(&h, Duration::from_secs_f64(cut_s + 3.0), |s| {
        s.vehicles.iter().all(|v| !v.link.lost)
    })
    .await
    .unwrap_or_else(|s| panic!("not back: {:?}", s.vehicles));
    let back_after = cut_at.elapsed().as_secs_f64();
    println!("back {back_after:.2} s after the cut began ({cut_s} s)");
    assert!(
        back_after >= cut_s,
        "back after {back_after} s, during the cut"
    );
    assert_eq!(
        h.status.borrow().state,
        MissionState::Holding,
        "held until resumed"
    );

    h.request(Request::Resume).await.expect("resume");
    let resumed_at = tokio::time::Instant::now();
    wait_state(&h, MissionState::Running, Duration::from_secs(15))
        .await
        .unwrap_or_else(|s| panic!("not running again: {:?} {:?}", s.state, s.reason));
    let held = wait_held(&h, 0.1, Duration::from_secs(2), Duration::from_secs(10)).await;
    let held_after = resumed_at.elapsed().as_secs_f64();
    running.shutdown().await;
    let f = held.unwrap_or_else(|f| panic!("not held within 10 s of the resume: {f:?}"));
    println!(
        "held again {held_after:.1} s after the resume: USV errors {:?} m, UAV error {:?} m in \
         funnel {:?}",
        f.usv_errors, f.uav_error, f.uav_funnel
    );
}
