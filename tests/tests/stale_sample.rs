//! A stale sample pauses the controller: boat 2's telemetry is dropped by a proxy while the
//! bridge's commands still reach it (a one-way link failure). Within `failsafe.fresh_s` the
//! bridge stops running the controller on the frozen sample and sends every vehicle its
//! neutral command (the boats stop, the copter hovers), reports why, and stays running; the
//! stale time (3 s) has not passed, so nothing is lost. When the telemetry flows again the
//! controller resumes. Velocity profiles (Rover speed + turn rate, Copter velocity); real
//! plant, real sockets on 127.0.0.1, every wait bounded.

use std::sync::Arc;
use std::time::Duration;

use bridge::handle::{MissionState, UavActuation, UsvActuation};
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission, vehicles_with_proxy, wait_status};

/// Every vehicle's horizontal ground speed (m/s), as the plant has it.
async fn speeds(plant: &sitl_plant::autopilot::PlantHandle) -> Vec<f64> {
    let status = plant.status().await.expect("plant status");
    status
        .iter()
        .map(|v| v.velocity.x.hypot(v.velocity.y))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stale_sample_pauses_the_controller_with_neutral_commands() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let (proxy, vehicles) = vehicles_with_proxy(&pc, &plant, 1).await;
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = vehicles;
    cfg.mission.usv_actuation = UsvActuation::Velocity;
    cfg.mission.uav_actuation = UavActuation::Velocity;
    cfg.mission.control_rate_hz = 50.0;
    cfg.streams.position_hz = 50.0;
    let fresh_s = cfg.failsafe.fresh_s;
    let stale_s = cfg.failsafe.stale_s;
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h = running.handle.clone();
    // Under way: the boats converge on the circle at up to the speed limit.
    tokio::time::sleep(Duration::from_secs(4)).await;
    let moving = speeds(&plant).await;
    assert!(
        moving[..4].iter().all(|s| *s > 0.2),
        "the boats should be under way: {moving:?}"
    );

    let muted_at = tokio::time::Instant::now();
    proxy.mute_vehicle(true);
    let s = wait_status(&h, Duration::from_secs_f64(fresh_s + 1.0), |s| {
        s.paused.is_some()
    })
    .await
    .unwrap_or_else(|s| panic!("not paused: {:?} {:?}", s.state, s.paused));
    let paused_after = muted_at.elapsed().as_secs_f64();
    let why = s.paused.clone().unwrap_or_default();
    assert!(why.contains("vehicle 2"), "{why}");
    assert_eq!(s.state, MissionState::Running);
    assert!(
        paused_after < fresh_s + 0.5,
        "paused only after {paused_after:.2} s"
    );

    // The neutral commands stop the boats (through the water; the current still carries
    // them at up to 0.11 m/s) and hover the copter; boat 2 gets them too.
    tokio::time::sleep(Duration::from_millis(1800)).await;
    let still = speeds(&plant).await;
    let s = h.status.borrow().clone();
    println!(
        "paused {paused_after:.2} s after the mute (fresh_s {fresh_s} s): {why}; speeds \
         before {moving:.3?} m/s, 1.8 s into the pause {still:.3?} m/s; state {:?}",
        s.state
    );
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    assert!(
        muted_at.elapsed().as_secs_f64() < stale_s,
        "too slow to check"
    );
    assert!(still.iter().all(|v| *v < 0.2), "not stopped: {still:?}");

    // Telemetry again: the controller resumes.
    proxy.mute_vehicle(false);
    let resumed_at = tokio::time::Instant::now();
    let s = wait_status(&h, Duration::from_secs(3), |s| s.paused.is_none())
        .await
        .unwrap_or_else(|s| panic!("still paused: {:?}", s.paused));
    println!(
        "resumed {:.2} s after the telemetry returned; state {:?}",
        resumed_at.elapsed().as_secs_f64(),
        s.state
    );
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    tokio::time::sleep(Duration::from_secs(2)).await;
    let again = speeds(&plant).await;
    assert!(
        again[..4].iter().any(|s| *s > 0.2),
        "the boats should move again: {again:?}"
    );
    running.shutdown().await;
}
