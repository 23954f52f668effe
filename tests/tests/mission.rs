//! A full mission from idle to a held formation, the bridge against the built-in plant over
//! real MAVLink on 127.0.0.1 (plant in real time; every wait bounded), in both actuation
//! profiles:
//!
//! * full law: USVs by force (MANUAL_CONTROL in MANUAL), the UAV by SET_ATTITUDE_TARGET with
//!   GUID_OPTIONS bit 3 set (thrust as thrust). "Held": every USV's formation error below
//!   0.05 m and the UAV inside its funnel on every axis, continuously for 2 s.
//! * `velocity`: USVs by SET_POSITION_TARGET_LOCAL_NED (Rover GUIDED speed + course), the
//!   UAV by its outer loop's velocity (Copter GUIDED). A Rover cannot sway: the law's
//!   desired body velocity has a sway part it cannot follow, and the formation errors stay
//!   at decimetres (measured and printed; see the figures in the report). This test checks
//!   the mission runs and the errors stay bounded; it does NOT claim 0.05 m.
//!
//! Both use a UAV funnel of p_inf = 0.2 m per axis instead of the paper's [0.05, 0.05, 0.1]:
//! over MAVLink, with the copter's 50 ms attitude lag and the sampling, the paper's funnel is
//! left at about 3-4 s (when it has shrunk) and the law then saturates bang-bang (measured at
//! 50 and 100 Hz; p_inf = 0.1 fails too, 0.2 holds).
//!
//! Env overrides for experiments: BRIDGE_TEST_RECORD (dir for tlog + CSV), BRIDGE_TEST_RATE
//! (control and position stream rate, Hz), BRIDGE_TEST_PINF (m), BRIDGE_TEST_VMAX (m/s).

use std::sync::Arc;
use std::time::Duration;

use bridge::handle::{MissionState, UavActuation, UsvActuation};
use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, wait_held};

struct Setup {
    rate_hz: f64,
    p_inf: f64,
    speed_max: Option<f64>,
}

fn env_f64(name: &str) -> Option<f64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

async fn start(usv: UsvActuation, uav: UavActuation, s: Setup) -> service::Running {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let rec = std::env::var_os("BRIDGE_TEST_RECORD").map(std::path::PathBuf::from);
    let mut cfg = bridge_config(&pc, rec.as_deref());
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.mission.usv_actuation = usv;
    cfg.mission.uav_actuation = uav;
    let rate = env_f64("BRIDGE_TEST_RATE").unwrap_or(s.rate_hz);
    cfg.mission.control_rate_hz = rate;
    cfg.streams.position_hz = rate;
    cfg.controller.funnel = Some(controller::config::FunnelParams {
        p_inf: nalgebra::Vector3::repeat(env_f64("BRIDGE_TEST_PINF").unwrap_or(s.p_inf)),
        ..Default::default()
    });
    if let Some(v) = env_f64("BRIDGE_TEST_VMAX").or(s.speed_max) {
        cfg.controller.usv_limits = Some(controller::config::UsvLimits {
            speed_max: Some(v),
            ..Default::default()
        });
    }
    let running = service::start(cfg, Some(plant)).await.expect("service");
    let h = running.handle.clone();
    let st = tests::start_when_ready(&h, Duration::from_secs(10), Duration::from_secs(20)).await;
    let st = st.unwrap_or_else(|s| {
        panic!(
            "not running: {:?} {:?} {:#?}",
            s.state, s.reason, s.vehicles
        )
    });
    assert!(st.vehicles.iter().all(|v| v.armed), "{:?}", st.vehicles);
    running
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn force_and_attitude_profiles_hold_the_formation() {
    let setup = Setup {
        rate_hz: 100.0,
        p_inf: 0.2,
        speed_max: None,
    };
    let running = start(UsvActuation::Force, UavActuation::Attitude, setup).await;
    let h = running.handle.clone();
    let t_run = h.status.borrow().since_s;
    let held = wait_held(&h, 0.05, Duration::from_secs(2), Duration::from_secs(30)).await;
    let status = h.status.borrow().clone();
    running.shutdown().await;
    match held {
        Ok(f) => println!(
            "force/attitude: running at t = {t_run:.1} s, held from t = {:.1} s ({:.1} s after \
             running); final USV errors {:?} m (max while held {:.4} m); UAV error {:?} m in \
             funnel {:?} m; control rate {:.1} Hz",
            f.since_s,
            f.since_s - t_run,
            f.usv_errors,
            f.max_usv_error_while_held,
            f.uav_error,
            f.uav_funnel,
            status.control_rate_hz
        ),
        Err(f) => panic!(
            "force/attitude: not held within 30 s: USV errors {:?} m, UAV error {:?} in funnel \
             {:?}, state {:?} {:?}",
            f.usv_errors, f.uav_error, f.uav_funnel, status.state, status.reason
        ),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn velocity_profiles_fly_the_formation_with_bounded_errors() {
    let setup = Setup {
        rate_hz: 50.0,
        p_inf: 0.2,
        speed_max: Some(1.0),
    };
    let running = start(UsvActuation::Velocity, UavActuation::Velocity, setup).await;
    let h = running.handle.clone();
    let mut rx = h.telemetry.subscribe();
    let t0 = tokio::time::Instant::now();
    // 25 s of flight; statistics over the last 10 s.
    let mut usv_max = [0.0f64; 4];
    let mut usv_sq = [0.0f64; 4];
    let mut n = 0usize;
    let mut uav_max = 0.0f64;
    while t0.elapsed() < Duration::from_secs(25) {
        let f = match tokio::time::timeout(Duration::from_secs(2), rx.recv()).await {
            Ok(Ok(f)) => f,
            Ok(Err(_)) => continue,
            Err(_) => panic!("no telemetry for 2 s"),
        };
        assert_eq!(f.state, MissionState::Running, "left running");
        if t0.elapsed() < Duration::from_secs(15) {
            continue;
        }
        for (k, u) in f.usvs.iter().enumerate().take(4) {
            usv_max[k] = usv_max[k].max(u.error_m);
            usv_sq[k] += u.error_m * u.error_m;
        }
        n += 1;
        if let Some(u) = &f.uav {
            uav_max = uav_max.max(u.error.iter().map(|e| e.abs()).fold(0.0, f64::max));
        }
    }
    running.shutdown().await;
    let rms: Vec<f64> = usv_sq
        .iter()
        .map(|s| (s / n.max(1) as f64).sqrt())
        .collect();
    println!(
        "velocity/velocity: over the last 10 s of 25 s running ({n} frames): USV RMS errors \
         {rms:.3?} m, max {usv_max:.3?} m; UAV max |e| {uav_max:.3} m (0.05 m NOT reached)"
    );
    assert!(n > 50, "too few frames");
    assert!(
        usv_max.iter().all(|e| *e < 2.0),
        "USV errors unbounded: {usv_max:?}"
    );
    assert!(uav_max < 1.0, "UAV error {uav_max}");
}
