//! Link loss: boat 2's link runs through a proxy; cutting it mid-mission makes the bridge
//! mark the boat lost once no frame of its own has come for the configured stale time (not
//! before it, and not much after) and hold the mission (the others
//! LOITER); a resume is refused while it is lost; after the link is restored the link
//! reconnects by itself, the boat is back, the operator resumes and the formation is held
//! again. Real plant, real sockets on 127.0.0.1, every wait bounded.

use std::sync::Arc;
use std::time::Duration;

use bridge::model::{MissionState, Request, RequestError, VehicleKind};
use sitl_plant::autopilot::spawn_plant;
use tests::{
    bridge_config, plant_config, start_mission, vehicles_with_proxy, wait_held, wait_state,
    wait_status,
};

const STALE_S: f64 = 1.5;
/// How much earlier than `STALE_S` after the cut the loss may be declared: the boat's last
/// frame came before the cut, by at most a stream period (its streams run at 50 Hz and
/// more, so some 20 ms; 0.1 s leaves room for a late frame).
const EARLY_S: f64 = 0.1;
/// How much later: the mission task checks the links at its ticks (100 Hz here) and the
/// status is read as it changes; measured 1.61-1.70 s after the cut for a stale time of
/// 1.5 s, 4 runs (docs/results.md, "Over MAVLink").
const LATE_S: f64 = 0.5;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cut_link_holds_the_mission_and_it_resumes_after_reconnect() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let (proxy, vehicles) = vehicles_with_proxy(&pc, &plant, 1).await;
    let rec = std::env::var_os("BRIDGE_TEST_RECORD").map(std::path::PathBuf::from);
    let mut cfg = bridge_config(&pc, rec.as_deref());
    cfg.vehicles = vehicles;
    cfg.failsafe.stale_s = STALE_S;
    cfg.fly_full_law();
    let running = start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(2)).await;

    // Cut boat 2's link.
    let cut_at = tokio::time::Instant::now();
    proxy.cut();
    let s = wait_state(
        &h,
        MissionState::Holding,
        Duration::from_secs_f64(STALE_S + 2.0),
    )
    .await
    .unwrap_or_else(|s| panic!("not holding: {:?} {:?}", s.state, s.reason));
    let lost_after = cut_at.elapsed().as_secs_f64();
    let reason = s.reason.clone().unwrap_or_default();
    println!("lost after {lost_after:.2} s (stale time {STALE_S} s): {reason}");
    assert!(reason.contains("vehicle 2 lost"), "{reason}");
    assert!(
        lost_after >= STALE_S - EARLY_S,
        "lost after {lost_after:.2} s, before the stale time of {STALE_S} s"
    );
    assert!(
        lost_after <= STALE_S + LATE_S,
        "lost only after {lost_after:.2} s (stale time {STALE_S} s)"
    );
    let v2 = s.vehicles.iter().find(|v| v.sysid == 2).expect("vehicle 2");
    assert!(v2.link.lost);
    // The others hold: the boats LOITER (Rover 5); the copter stays in GUIDED (4) on a
    // position target (no pilot: LOITER would descend), and keeps its altitude.
    let s = wait_status(&h, Duration::from_secs(5), |s| {
        s.vehicles
            .iter()
            .filter(|v| v.sysid != 2)
            .all(|v| match v.kind {
                VehicleKind::Usv => v.custom_mode == 5,
                VehicleKind::Uav => v.custom_mode == 4 && s.pending.is_empty(),
            })
    })
    .await
    .unwrap_or_else(|s| panic!("others not holding: {:?} {:?}", s.vehicles, s.pending));
    assert_eq!(s.state, MissionState::Holding);
    let altitude = |s: &bridge::model::Status| {
        s.vehicles
            .iter()
            .find(|v| v.kind == VehicleKind::Uav)
            .and_then(|v| v.position_ned)
            .map(|p| -p[2])
    };
    let held_at = altitude(&s).expect("the copter's altitude");
    for _ in 0..5 {
        tokio::time::sleep(Duration::from_secs(1)).await;
        let now = altitude(&h.status.borrow()).expect("the copter's altitude");
        assert!(
            (now - held_at).abs() < 0.5,
            "the held copter went from {held_at:.2} m to {now:.2} m"
        );
    }
    // No resume while it is lost.
    match h.request(Request::Resume).await {
        Err(RequestError::Conflict { message, .. }) => {
            assert!(message.contains("still lost"), "{message}")
        }
        other => panic!("resume while lost: {other:?}"),
    }

    // Restore: the bridge reconnects by itself (back-off), the boat is back.
    tokio::time::sleep(Duration::from_secs(1)).await;
    proxy.restore();
    let restored_at = tokio::time::Instant::now();
    wait_status(&h, Duration::from_secs(12), |s| {
        s.vehicles.iter().all(|v| !v.link.lost && v.link.connected)
    })
    .await
    .unwrap_or_else(|s| panic!("not back: {:?}", s.vehicles));
    let back_after = restored_at.elapsed().as_secs_f64();
    println!("back {back_after:.2} s after the link was restored");
    assert_eq!(
        h.status.borrow().state,
        MissionState::Holding,
        "stays held until resumed"
    );

    h.request(Request::Resume).await.expect("resume");
    wait_state(&h, MissionState::Running, Duration::from_secs(15))
        .await
        .unwrap_or_else(|s| panic!("not running again: {:?} {:?}", s.state, s.reason));
    // The UAV's funnel restarted from its current error: it stays inside from the first
    // frame on, and the formation is held again.
    let held = wait_held(&h, 0.05, Duration::from_secs(2), Duration::from_secs(30)).await;
    let last = h.status.borrow().clone();
    running.shutdown().await;
    match held {
        Ok(f) => println!(
            "held again after resume: USV errors {:?} m, UAV error {:?} m in funnel {:?}",
            f.usv_errors, f.uav_error, f.uav_funnel
        ),
        Err(f) => panic!(
            "not held after resume: {:?} {:?} {:?} {:#?}",
            f.usv_errors, f.uav_error, f.uav_funnel, last.vehicles
        ),
    }
}
