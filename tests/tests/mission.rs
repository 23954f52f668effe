//! A full mission from idle to a held formation, the bridge against the built-in plant over
//! real MAVLink on 127.0.0.1 (plant in real time; every wait bounded), in both actuation
//! profiles:
//!
//! * full law: USVs by force (MANUAL_CONTROL in MANUAL), the UAV by SET_ATTITUDE_TARGET with
//!   GUID_OPTIONS bit 3 set (thrust as thrust). "Held": every USV's formation error below
//!   0.05 m and the UAV inside its funnel on every axis, continuously for 2 s.
//! * `velocity`: USVs by SET_POSITION_TARGET_LOCAL_NED 0x05C7 (Rover GUIDED forward speed +
//!   turn rate from the controller's look-ahead loop), the UAV by its outer loop's velocity
//!   (Copter GUIDED). "Held" as above, UAV funnel p_inf = 0.1 m per axis.
//!
//! "Inside the funnel" counts only while the funnel neither clips nor re-anchors (the
//! improved law restarts it from the error at its edge, after which "inside" would hold
//! trivially); then 10 s more must pass without a violation.
//!
//! The full law uses p_inf = 0.2 m per axis: through the copter's 50 ms attitude lag over
//! MAVLink the paper's funnel is left on z (e_z up to 0.16 m, 3 re-anchors in 10 s; without
//! re-anchoring the law saturates bang-bang), p_inf = 0.1 fails too. The velocity profile's
//! copter holds its own velocity: the paper's funnel [0.05, 0.05, 0.1] holds too
//! (BRIDGE_TEST_PINF=paper, 4 runs: UAV max abs(e) up to 4.2 cm of 5, 0 re-anchors), but with
//! so thin a margin on a shared machine that this test asks 0.1 m.
//!
//! Besides holding, each test asserts its headline figures within bounds (`Expect`): the
//! time from running to held, the UAV's largest |e| and the boats' RMS over the next 10 s,
//! and the control rate. The margins come from measured runs (docs/results.md, "Over
//! MAVLink"): 12 runs on 2026-12-24, debug build, `cargo test -p tests --test mission --
//! --nocapture`, load average 10-19 (other builds and SITL rigs on the 2 cores). The full
//! law held 2.6-3.1 s after running whenever it held; it kept the hold for the next 10 s in
//! 6 runs (UAV max |e| 3.4-17.4 mm, boats' RMS at most 7.3 mm, 78.8-100.1 Hz) and lost it to
//! the load in 6 (5-74 violations, or every vehicle stale at once). The velocity profiles
//! passed 10 of the 12 (held 15.4-22.6 s after running, UAV max |e| 10.7-21.1 mm, boats' RMS
//! at most 11 mm, 46.7-50.1 Hz; twice every vehicle went stale at once under the load). On a
//! quiet machine with a release build (one test at a time) the full law's boats stay within
//! 0.3-0.5 mm and its loop runs at 99.6-100.1 Hz.
//!
//! Env overrides for experiments: BRIDGE_TEST_RECORD (dir for tlog + CSV), BRIDGE_TEST_RATE
//! (control and position stream rate, Hz), BRIDGE_TEST_PINF (m per axis, or `paper`),
//! BRIDGE_TEST_VMAX (m/s).

use std::sync::Arc;
use std::time::Duration;

use bridge::model::{UavActuation, UsvActuation};
use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, wait_held};

struct Setup {
    rate_hz: f64,
    expect: Expect,
    /// The funnel's p_inf on every axis; `None`: the paper's funnel.
    p_inf: Option<f64>,
    speed_max: Option<f64>,
}

/// The bounds a run's figures must keep (see the module's doc for the measured runs).
#[derive(Clone, Copy)]
struct Expect {
    /// Held at most this long after the mission runs (s).
    held_within_s: f64,
    /// The UAV's largest |e| on every axis over the 10 s after held (m).
    uav_max_m: f64,
    /// Every boat's RMS error over those 10 s (m).
    usv_rms_m: f64,
    /// The control rate at least this fraction of the configured one.
    rate_fraction: f64,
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
    let p_inf = match std::env::var("BRIDGE_TEST_PINF").ok().as_deref() {
        Some("paper") => None,
        Some(v) => v.parse().ok().or(s.p_inf),
        None => s.p_inf,
    };
    let paper = controller::config::FunnelParams::default();
    cfg.controller.funnel = Some(controller::config::FunnelParams {
        p_inf: p_inf.map_or(paper.p_inf, nalgebra::Vector3::repeat),
        ..paper
    });
    if let Some(v) = env_f64("BRIDGE_TEST_VMAX").or(s.speed_max) {
        cfg.controller.usv_limits = Some(controller::config::UsvLimits {
            speed_max: Some(v),
            ..Default::default()
        });
    }
    let running = tests::start_mission(cfg, Some(plant)).await;
    let st = running.handle.status.borrow().clone();
    assert!(st.vehicles.iter().all(|v| v.armed), "{:?}", st.vehicles);
    running
}

/// Flies until held (2 s below 0.05 m and inside the funnel, within `timeout`), then
/// checks a further 10 s of steady state; prints the figures.
async fn fly_and_hold(
    name: &str,
    usv: UsvActuation,
    uav: UavActuation,
    s: Setup,
    timeout: Duration,
) {
    let expect = s.expect;
    let rate_hz = env_f64("BRIDGE_TEST_RATE").unwrap_or(s.rate_hz);
    let running = start(usv, uav, s).await;
    let h = running.handle.clone();
    let t_run = h.status.borrow().since_s;
    let held = wait_held(&h, 0.05, Duration::from_secs(2), timeout).await;
    let steady = match &held {
        Ok(_) => Some(tests::steady_state(&h, 0.05, Duration::from_secs(10)).await),
        Err(_) => None,
    };
    let status = h.status.borrow().clone();
    running.shutdown().await;
    let f = held.unwrap_or_else(|f| {
        panic!(
            "{name}: not held within {timeout:?}: USV errors {:?} m, UAV error {:?} in funnel \
             {:?}, state {:?} {:?}",
            f.usv_errors, f.uav_error, f.uav_funnel, status.state, status.reason
        )
    });
    let st = steady.unwrap_or_default();
    println!(
        "{name}: running at t = {t_run:.1} s, held from t = {:.1} s ({:.1} s after running); \
         the next 10 s ({} frames): USV max {:.4?} m, RMS {:.4?} m, UAV max |e| {:.4?} m in \
         funnel {:?} m, {} re-anchors, {} clips, {} violations; control rate {:.1} Hz",
        f.since_s,
        f.since_s - t_run,
        st.frames,
        st.usv_max,
        st.usv_rms,
        st.uav_max,
        f.uav_funnel,
        st.reanchors,
        st.clips,
        st.violations,
        status.control_rate_hz
    );
    assert!(
        st.frames > 50,
        "{name}: too few frames in the steady window"
    );
    assert_eq!(
        st.violations, 0,
        "{name}: the formation was lost after it was held"
    );
    let held_after = f.since_s - t_run;
    assert!(
        held_after <= expect.held_within_s,
        "{name}: held only {held_after:.1} s after running (at most {} s)",
        expect.held_within_s
    );
    for (k, e) in st.uav_max.iter().enumerate() {
        assert!(
            *e <= expect.uav_max_m,
            "{name}: UAV |e| on axis {k} reached {e:.4} m (at most {} m)",
            expect.uav_max_m
        );
    }
    for (i, rms) in st.usv_rms.iter().enumerate() {
        assert!(
            *rms <= expect.usv_rms_m,
            "{name}: boat {} RMS {rms:.4} m (at most {} m)",
            i + 1,
            expect.usv_rms_m
        );
    }
    assert!(
        status.control_rate_hz >= expect.rate_fraction * rate_hz,
        "{name}: control loop at {:.1} Hz of {rate_hz} Hz",
        status.control_rate_hz
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn force_and_attitude_profiles_hold_the_formation() {
    let setup = Setup {
        rate_hz: 100.0,
        // Measured: held 2.8-3.1 s after running, UAV max |e| up to 17.4 mm, boats' RMS up
        // to 7.3 mm, 78.8-100.1 Hz (module doc).
        expect: Expect {
            held_within_s: 6.0,
            uav_max_m: 0.05,
            usv_rms_m: 0.02,
            rate_fraction: 0.6,
        },
        p_inf: Some(0.2),
        speed_max: None,
    };
    let (usv, uav) = (UsvActuation::Force, UavActuation::Attitude);
    fly_and_hold("force/attitude", usv, uav, setup, Duration::from_secs(30)).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn velocity_profiles_hold_the_formation() {
    let setup = Setup {
        rate_hz: 50.0,
        // Measured: held 15.4-22.6 s after running, UAV max |e| up to 21.1 mm in the
        // 0.1 m funnel, boats' RMS up to 11 mm, 46.7-50.1 Hz (module doc).
        expect: Expect {
            held_within_s: 30.0,
            uav_max_m: 0.05,
            usv_rms_m: 0.02,
            rate_fraction: 0.6,
        },
        p_inf: Some(0.1),
        speed_max: Some(1.0),
    };
    let (usv, uav) = (UsvActuation::Velocity, UavActuation::Velocity);
    fly_and_hold(
        "velocity/velocity",
        usv,
        uav,
        setup,
        Duration::from_secs(45),
    )
    .await;
}
