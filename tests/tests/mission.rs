//! A full mission from idle to a held formation, the bridge against the built-in plant over
//! real MAVLink on 127.0.0.1, in both actuation profiles:
//!
//! * `velocity`: USVs by SET_POSITION_TARGET_LOCAL_NED velocity (Rover GUIDED), the UAV by
//!   its outer loop's velocity (Copter GUIDED).
//! * full law: USVs by force (MANUAL_CONTROL in MANUAL), the UAV by SET_ATTITUDE_TARGET with
//!   GUID_OPTIONS bit 3 set (thrust as thrust).
//!
//! "Held": every USV's formation error below 0.05 m and the UAV inside its funnel on every
//! axis, continuously for 2 s. The plant runs in real time (the suite stays well under 60 s).

use std::sync::Arc;
use std::time::Duration;

use bridge::handle::{MissionState, Request, UavActuation, UsvActuation};
use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, wait_held, wait_state};

async fn fly(usv: UsvActuation, uav: UavActuation) {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.mission.usv_actuation = usv;
    cfg.mission.uav_actuation = uav;
    let running = service::start(cfg, Some(plant)).await.expect("service");
    let h = running.handle.clone();
    let t0 = tokio::time::Instant::now();
    // Every vehicle heard and placed in the mission frame.
    tests::wait_status(&h, Duration::from_secs(10), |s| {
        s.vehicles.iter().all(|v| v.position_ned.is_some() && v.yaw.is_some())
    })
    .await
    .expect("telemetry from every vehicle");
    h.request(Request::Start).await.expect("start");
    let s = wait_state(&h, MissionState::Running, Duration::from_secs(20)).await;
    let s = s.unwrap_or_else(|s| panic!("not running: {:?} {:?}", s.state, s.reason));
    let prepared = t0.elapsed().as_secs_f64();
    assert!(s.vehicles.iter().all(|v| v.armed), "{:?}", s.vehicles);
    let held = wait_held(&h, 0.05, Duration::from_secs(2), Duration::from_secs(30)).await;
    let status = h.status.borrow().clone();
    let summary = running.shutdown().await;
    let _ = summary;
    match held {
        Ok(f) => {
            println!(
                "{usv:?}/{uav:?}: running after {prepared:.1} s; held since t = {:.1} s \
                 (service time), final USV errors {:?} m, max while held {:.4} m, \
                 UAV error {:?} m in funnel {:?} m, control rate {:.1} Hz",
                f.since_s, f.usv_errors, f.max_usv_error_while_held, f.uav_error, f.uav_funnel,
                status.control_rate_hz
            );
        }
        Err(f) => panic!(
            "{usv:?}/{uav:?}: formation not held within 30 s: USV errors {:?} m, UAV error {:?} \
             funnel {:?}, state {:?} {:?}",
            f.usv_errors, f.uav_error, f.uav_funnel, status.state, status.reason
        ),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn velocity_profiles_hold_the_formation() {
    fly(UsvActuation::Velocity, UavActuation::Velocity).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn force_and_attitude_profiles_hold_the_formation() {
    fly(UsvActuation::Force, UavActuation::Attitude).await;
}
