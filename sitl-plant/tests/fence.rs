//! The fence on both vehicles, as `AC_Fence` and each vehicle's `fence_check` run it
//! (docs/plant-fidelity.md): the circle about home enabled by PARAM_SET while armed (the
//! breach comes within 100 ms), the breach response (Copter RTL, Rover RTL), the 100 m
//! give-up (Copter LAND, Rover HOLD), a breach reported once (again only 20 m further out or
//! after coming back inside), the 10 s grace after a mode change, guided destinations
//! outside dropped, a landed copter disarmed, the pre-arm refusals. A synchronous plant.

mod common;

use common::sim::{config, local_ned, Sim, ARM, POSITION};
use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, CopterMode, MavCmd, MavMessage, MavResult, RoverMode,
    FENCE_STATUS_DATA, SET_ATTITUDE_TARGET_DATA,
};
use mavlink::MessageData;
use nalgebra::Vector3;
use sitl_plant::autopilot::axes::euler_to_quaternion;
use sitl_plant::autopilot::PlantConfig;

const C_GUIDED: u32 = CopterMode::COPTER_MODE_GUIDED as u32;
const C_RTL: u32 = CopterMode::COPTER_MODE_RTL as u32;
const C_LAND: u32 = CopterMode::COPTER_MODE_LAND as u32;
const C_LOITER: u32 = CopterMode::COPTER_MODE_LOITER as u32;
const R_GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const R_RTL: u32 = RoverMode::ROVER_MODE_RTL as u32;
const R_HOLD: u32 = RoverMode::ROVER_MODE_HOLD as u32;

/// Sends a position target `north` m north of home at `up` m (vehicle 0).
fn go_north_of_home(sim: &mut Sim, north: f64, up: f64) {
    let ap = sim.plant.autopilot(0).expect("vehicle");
    let (home, origin) = (ap.home.expect("home"), ap.origin.expect("origin"));
    let ned = home + Vector3::new(north, 0.0, up) - origin;
    let target = sim.sysid(0);
    sim.send(
        0,
        &local_ned(
            target,
            POSITION,
            [ned.x as f32, ned.y as f32, -(ned.z as f32)],
            [0.0; 3],
        ),
    );
}

/// Distance from home (north, east), m.
fn from_home(sim: &Sim) -> f64 {
    let home = sim.plant.autopilot(0).and_then(|a| a.home).expect("home");
    (sim.status(0).position.xy() - home.xy()).norm()
}

/// A copter hovering `north` m north of home at 10 m, the fence (radius 30 m) not enabled.
fn copter_out(north: f64) -> Sim {
    let mut sim = Sim::new(PlantConfig {
        usvs: 0,
        ..config(0, true)
    });
    sim.param(0, "FENCE_RADIUS", 30.0);
    sim.airborne(0, 10.0);
    go_north_of_home(&mut sim, north, 10.0);
    sim.run(north / 4.0 + 8.0);
    assert!((from_home(&sim) - north).abs() < 0.5, "out at {north} m");
    sim
}

fn fence_status(sim: &Sim) -> Option<mavlink::dialects::ardupilotmega::FENCE_STATUS_DATA> {
    match sim.plant.telemetry(0, FENCE_STATUS_DATA::ID) {
        Some(MavMessage::FENCE_STATUS(f)) => Some(f),
        _ => None,
    }
}

#[test]
fn copter_fence_enabled_outside_breaches_within_100_ms_rtls_and_clears_back_inside() {
    let mut sim = copter_out(45.0);
    assert!(
        fence_status(&sim).is_none(),
        "no FENCE_STATUS while disabled"
    );
    let t0 = sim.t();
    sim.param(0, "FENCE_ENABLE", 1.0);
    assert!(sim.run_until(1.0, |s| s.status(0).mode == C_RTL), "RTL");
    let after = sim.t() - t0;
    assert!(after <= 0.15, "took effect after {after:.3} s");
    assert!(sim.said(0, "Circle fence breached", t0).is_some());
    assert!(sim.said(0, "Manual recovery started", t0).is_some());
    let f = fence_status(&sim).expect("FENCE_STATUS");
    assert_eq!((f.breach_status, f.breach_count), (1, 1));
    // RTL climbs to RTL_ALT, flies home; inside again, the breach clears (once).
    assert!(sim.run_until(40.0, |s| from_home(s) < 28.0), "back inside");
    sim.run(1.0);
    assert_eq!(sim.count(0, "Fence breach cleared"), 1);
    assert_eq!(fence_status(&sim).expect("FENCE_STATUS").breach_status, 0);
    assert!(
        sim.run_until(90.0, |s| !s.status(0).armed),
        "landed at home"
    );
}

#[test]
fn copter_fence_breach_more_than_100_m_outside_lands() {
    let mut sim = copter_out(140.0);
    sim.param(0, "FENCE_ENABLE", 1.0);
    sim.run(0.5);
    assert_eq!(sim.status(0).mode, C_LAND, "110 m outside: LAND");
    assert!(sim.said(0, "Circle fence breached", 0.0).is_some());
}

/// SET_ATTITUDE_TARGET nose down by `pitch` rad, thrust 0.5 (hold the altitude).
fn pitched(pitch: f64) -> MavMessage {
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        q: euler_to_quaternion(0.0, -pitch, 0.0).map(|c| c as f32),
        thrust: 0.5,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
        ..Default::default()
    })
}

#[test]
fn copter_breach_is_reported_once_then_20_m_further_and_a_mode_change_gives_10_s_grace() {
    let mut sim = copter_out(45.0);
    sim.param(0, "FENCE_ENABLE", 1.0);
    sim.run(0.5);
    assert_eq!(sim.status(0).mode, C_RTL);
    // The ground station takes it back to GUIDED outside: 10 s of grace, then the same
    // breach is old news.
    sim.set_mode(0, C_GUIDED);
    let back = sim.t();
    assert_eq!(sim.count(0, "Manual recovery started"), 2);
    sim.run(15.0);
    assert_eq!(sim.status(0).mode, C_GUIDED, "not reported again");
    // Flying out on attitude targets: nothing until 20 m beyond where it breached.
    let breached_at = 45.0;
    let mut quiet: f64 = 0.0;
    let mut again = false;
    for _ in 0..400 {
        sim.send(0, &pitched(0.15));
        sim.run(0.1);
        if sim.status(0).mode == C_RTL {
            again = true;
            break;
        }
        quiet = from_home(&sim);
    }
    eprintln!("breached at {breached_at} m, reported again past {quiet:.1} m");
    assert!(again, "reported again further out");
    assert!(
        (breached_at + 19.0..breached_at + 22.0).contains(&quiet),
        "quiet until {quiet:.1} m"
    );
    assert_eq!(sim.count(0, "Circle fence breached"), 2);
    assert_eq!(sim.count(0, "Fence breach cleared"), 0, "never back inside");
    assert!(sim.t() - back > 15.0);
}

#[test]
fn copter_guided_destination_outside_an_enabled_fence_is_dropped() {
    let mut sim = copter_out(10.0);
    sim.param(0, "FENCE_ENABLE", 1.0);
    sim.run(0.5);
    go_north_of_home(&mut sim, 60.0, 10.0);
    sim.run(20.0);
    assert!(
        (from_home(&sim) - 10.0).abs() < 0.5,
        "the previous target kept: {:.1} m out",
        from_home(&sim)
    );
    assert_eq!(sim.status(0).mode, C_GUIDED);
    go_north_of_home(&mut sim, 20.0, 10.0);
    sim.run(10.0);
    assert!((from_home(&sim) - 20.0).abs() < 0.5, "inside: taken");
}

#[test]
fn a_landed_copter_breaching_is_disarmed_and_refused_arming_while_breaching() {
    let mut sim = copter_out(40.0);
    // Down in LOITER (no pilot): on the ground, still armed.
    sim.set_mode(0, C_LOITER);
    assert!(sim.run_until(10.0, |s| s.status(0).position.z < 0.05));
    sim.run(2.5);
    assert!(sim.status(0).armed);
    let t0 = sim.t();
    sim.param(0, "FENCE_ENABLE", 1.0);
    sim.run(0.5);
    assert!(!sim.status(0).armed, "disarmed by the breach");
    assert_eq!(
        sim.said(0, "Circle fence breached", t0),
        None,
        "landed: no text"
    );
    let (r, texts) = sim.command(0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert_eq!(
        texts,
        vec!["Arm: Vehicle breaching Circle fence".to_owned()]
    );
    sim.run(5.0);
    assert!(sim
        .said(0, "PreArm: Vehicle breaching Circle fence", t0)
        .is_some());
}

#[test]
fn fence_pre_arm_needs_a_position() {
    let mut sim = Sim::new(PlantConfig {
        usvs: 1,
        ready_after_s: 30.0,
        gps_fix_after_s: 30.0,
        ..config(1, true)
    });
    sim.param(1, "FENCE_ENABLE", 1.0);
    sim.param(0, "FENCE_ENABLE", 1.0);
    sim.run(1.0);
    for v in [0, 1] {
        let (r, texts) = sim.command(v, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
        assert_eq!(r, MavResult::MAV_RESULT_FAILED);
        // Every failing check is reported.
        assert!(
            texts.contains(&"Arm: Fence requires position".to_owned()),
            "{texts:?}"
        );
        assert!(
            texts.contains(&"Arm: AHRS: waiting for home".to_owned()),
            "{texts:?}"
        );
    }
}

#[test]
fn rover_fence_breach_returns_home_and_beyond_100_m_holds() {
    for (east, mode) in [(45.0, R_RTL), (140.0, R_HOLD)] {
        let mut sim = Sim::new(config(1, false));
        sim.param(0, "FENCE_RADIUS", 30.0);
        sim.run(1.0);
        sim.set_mode(0, R_GUIDED);
        sim.arm(0);
        let ap = sim.plant.autopilot(0).expect("boat");
        let (home, origin) = (ap.home.expect("home"), ap.origin.expect("origin"));
        let ned = home + Vector3::new(0.0, east, 0.0) - origin;
        sim.send(
            0,
            &local_ned(1, POSITION, [ned.x as f32, ned.y as f32, 0.0], [0.0; 3]),
        );
        sim.run_until(200.0, |s| (from_home(s) - east).abs() < 2.0);
        sim.run(2.0);
        sim.param(0, "FENCE_ENABLE", 1.0);
        sim.run(0.3);
        assert_eq!(sim.status(0).mode, mode, "{east} m out");
        assert_eq!(
            sim.said(0, "Circle fence breached", 0.0),
            None,
            "Rover: no text"
        );
        assert!(fence_status(&sim).is_some_and(|f| f.breach_status == 1));
        if mode == R_RTL {
            assert!(sim.run_until(60.0, |s| from_home(s) < 2.0), "home");
            sim.run(30.0);
            assert!(from_home(&sim) < 5.0, "loiters at home");
        }
    }
}

#[test]
fn rover_home_the_circles_centre_follows_the_disarmed_boat_and_freezes_when_armed() {
    let mut sim = Sim::new(PlantConfig {
        environment: sitl_plant::environment::EnvironmentConfig {
            current: sitl_plant::Signal2::constant(nalgebra::Vector2::new(0.0, 0.5)),
            ..Default::default()
        },
        ..config(1, false)
    });
    let home = |sim: &Sim| sim.plant.autopilot(0).and_then(|a| a.home).expect("home");
    sim.run(2.0);
    let h0 = home(&sim);
    sim.run(40.0);
    let h1 = home(&sim);
    assert!(
        (h1 - h0).y > 15.0,
        "followed the drifting boat: {:?}",
        h1 - h0
    );
    assert!((sim.status(0).position - h1).norm() < 3.0);
    sim.arm(0);
    sim.run(40.0);
    assert_eq!(home(&sim), h1, "frozen once armed");
}
