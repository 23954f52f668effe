//! A stale sample pauses the controller: boat 2's telemetry is dropped by a proxy while the
//! bridge's commands still reach it (a one-way link failure). Within `failsafe.fresh_s` the
//! bridge stops running the controller on the frozen sample and sends every vehicle its
//! neutral command (the boats stop, the copter hovers), reports why, and stays running; the
//! stale time (3 s) has not passed, so nothing is lost. When the telemetry flows again the
//! controller resumes: its steps advance the reference again, the boats are commanded
//! non-zero speeds and get under way (waited for, bounded). Velocity profiles (Rover speed + turn rate, Copter velocity); real
//! plant, real sockets on 127.0.0.1, every wait bounded.

use std::sync::Arc;
use std::time::Duration;

use bridge::model::{MissionState, Telemetry, UavActuation, UsvActuation, UsvCommandTelemetry};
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

/// What shows that the controller runs again after the pause.
#[derive(Debug, Default)]
struct Resumed {
    /// How far each boat's desired point moved since the first frame after the pause (m):
    /// the reference advances only on a controller step, never on a neutral tick.
    reference_moved: Vec<f64>,
    /// Each boat's commanded speed in the last frame (m/s).
    commanded: Vec<f64>,
    /// Controller steps per second (the status), 0 while paused.
    control_rate_hz: f64,
    /// The plant's boat speeds (m/s).
    speeds: Vec<f64>,
}

impl Resumed {
    fn holds(&self) -> bool {
        !self.reference_moved.is_empty()
            && self.reference_moved.iter().all(|d| *d > 0.2)
            && self.commanded.iter().all(|c| *c > 0.05)
            && self.control_rate_hz > 5.0
            && self.speeds[..4].iter().any(|s| *s > 0.2)
    }
}

fn commanded_speed(c: &UsvCommandTelemetry) -> f64 {
    match *c {
        UsvCommandTelemetry::SpeedTurnRate { speed, .. } => speed.abs(),
        UsvCommandTelemetry::Velocity { u, v, .. } => u.hypot(v),
        UsvCommandTelemetry::Force { tau_u, tau_v, .. } => tau_u.hypot(tau_v),
        UsvCommandTelemetry::None => 0.0,
    }
}

/// Waits (at most `timeout`) until the controller demonstrably steps again: the boats'
/// desired points advance along the reference, every boat is commanded a non-zero speed,
/// the status counts controller steps again and the boats are under way. Panics with the
/// last figures when it does not happen in time (a controller still paused fails here:
/// neutral ticks neither advance the reference nor move the boats).
async fn wait_control_resumed(
    h: &bridge::service::BridgeHandle,
    plant: &sitl_plant::autopilot::PlantHandle,
    frames: &mut tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
    timeout: Duration,
) -> Resumed {
    let deadline = tokio::time::Instant::now() + timeout;
    let mut first: Option<Vec<[f64; 2]>> = None;
    let mut r = Resumed::default();
    loop {
        let frame = match tokio::time::timeout_at(deadline, frames.recv()).await {
            Ok(Ok(f)) => Some(f),
            Ok(Err(tokio::sync::broadcast::error::RecvError::Lagged(_))) => None,
            Ok(Err(e)) => panic!("telemetry ended: {e}"),
            Err(_) => panic!("control did not resume within {timeout:?}: {r:?}"),
        };
        let Some(f) = frame else { continue };
        if f.state != MissionState::Running || f.usvs.is_empty() {
            continue;
        }
        let d0 = first.get_or_insert_with(|| f.usvs.iter().map(|u| u.desired_ned).collect());
        r.reference_moved = f
            .usvs
            .iter()
            .zip(d0.iter())
            .map(|(u, d)| (u.desired_ned[0] - d[0]).hypot(u.desired_ned[1] - d[1]))
            .collect();
        r.commanded = f.usvs.iter().map(|u| commanded_speed(&u.command)).collect();
        r.control_rate_hz = h.status.borrow().control_rate_hz;
        r.speeds = speeds(plant).await;
        if r.holds() {
            return r;
        }
    }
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
    // them at up to 0.11 m/s) and hover the copter; boat 2 gets them too. Waited for (the
    // boats decelerate), bounded by the stale time: past it the link would be lost.
    let stop_by = muted_at + Duration::from_secs_f64(stale_s - 0.3);
    let mut still = speeds(&plant).await;
    while !still.iter().all(|v| *v < 0.2) && tokio::time::Instant::now() < stop_by {
        tokio::time::sleep(Duration::from_millis(100)).await;
        still = speeds(&plant).await;
    }
    let stopped_after = muted_at.elapsed().as_secs_f64();
    let s = h.status.borrow().clone();
    println!(
        "paused {paused_after:.2} s after the mute (fresh_s {fresh_s} s): {why}; speeds \
         before {moving:.3?} m/s, {stopped_after:.2} s after the mute {still:.3?} m/s; state {:?}",
        s.state
    );
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    assert!(s.paused.is_some(), "the pause ended while muted");
    assert!(
        muted_at.elapsed().as_secs_f64() < stale_s,
        "too slow to check"
    );
    assert!(still.iter().all(|v| *v < 0.2), "not stopped: {still:?}");

    // Telemetry again: the controller resumes.
    let mut frames = h.telemetry.subscribe();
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
    let resumed = wait_control_resumed(&h, &plant, &mut frames, Duration::from_secs(15)).await;
    println!(
        "control resumed {:.2} s after the telemetry returned: {resumed:?}",
        resumed_at.elapsed().as_secs_f64()
    );
    running.shutdown().await;
}
