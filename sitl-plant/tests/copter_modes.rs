//! The copter's modes as ArduCopter flies them with no RC transmitter (docs/plant-fidelity.md):
//! the throttle stick at the bottom (LOITER and ALT_HOLD descend, land and disarm; a pilot at
//! mid-stick holds), BRAKE, GUIDED's entry, position target and time-outs, RTL. A synchronous
//! plant (no sockets) driven like a ground station, seconds of simulated time each.

mod common;

use common::sim::{config, local_ned, Sim, ARM, POSITION, VELOCITY};
use mavlink::dialects::ardupilotmega::{
    CopterMode, MavCmd, MavMessage, MavResult, RC_CHANNELS_DATA,
};
use mavlink::MessageData;
use nalgebra::Vector3;
use sitl_plant::autopilot::{PlantConfig, ThrottleStick};

const GUIDED: u32 = CopterMode::COPTER_MODE_GUIDED as u32;
const LOITER: u32 = CopterMode::COPTER_MODE_LOITER as u32;
const ALT_HOLD: u32 = CopterMode::COPTER_MODE_ALT_HOLD as u32;
const BRAKE: u32 = CopterMode::COPTER_MODE_BRAKE as u32;
const RTL: u32 = CopterMode::COPTER_MODE_RTL as u32;

/// One copter, no boats.
fn copter(cfg: PlantConfig) -> Sim {
    Sim::new(PlantConfig {
        usvs: 0,
        uav: true,
        ..cfg
    })
}

/// The copter flying north at `speed` m/s at `alt` m (GUIDED velocity, sent for 4 s).
fn flying_north(sim: &mut Sim, alt: f32, speed: f32) {
    sim.airborne(0, alt);
    for _ in 0..40 {
        sim.send(0, &local_ned(1, VELOCITY, [0.0; 3], [speed, 0.0, 0.0]));
        sim.run(0.1);
    }
    let v = sim.status(0).velocity;
    assert!((v.x - f64::from(speed)).abs() < 0.3, "flying north: {v:?}");
}

#[test]
fn rc_channels_read_what_sitl_feeds_without_a_transmitter() {
    let sim = Sim::new(config(1, true));
    let rc = |sim: &Sim, v: usize| match sim.plant.telemetry(v, RC_CHANNELS_DATA::ID) {
        Some(MavMessage::RC_CHANNELS(r)) => r,
        other => panic!("RC_CHANNELS: {other:?}"),
    };
    let boat = rc(&sim, 0);
    let copter = rc(&sim, 1);
    assert_eq!(
        (
            copter.chancount,
            copter.chan3_raw,
            copter.chan5_raw,
            copter.rssi
        ),
        (8, 1000, 1800, 255),
        "the copter's throttle at RC3_MIN"
    );
    assert_eq!(boat.chan3_raw, 1500, "the boat's throttle neutral");
    let mid = Sim::new(PlantConfig {
        copter_throttle_stick: ThrottleStick::Mid,
        ..config(0, true)
    });
    assert_eq!(rc(&mid, 0).chan3_raw, 1500, "a pilot at mid-stick");
}

#[test]
fn copter_in_loiter_without_a_pilot_descends_lands_and_disarms() {
    let mut sim = copter(config(0, true));
    sim.airborne(0, 10.0);
    sim.set_mode(0, LOITER);
    let t0 = sim.t();
    let p0 = sim.status(0).position;
    sim.run(2.0);
    let s = sim.status(0);
    assert!(
        (s.velocity.z + 2.5).abs() < 0.3,
        "descends at PILOT_SPEED_UP (PILOT_SPEED_DN 0): {:?}",
        s.velocity
    );
    assert!(
        sim.run_until(10.0, |s| s.status(0).position.z < 0.05),
        "landed"
    );
    let landed = sim.t() - t0;
    assert!(
        (3.5..6.5).contains(&landed),
        "landed {landed:.1} s after LOITER"
    );
    let s = sim.status(0);
    assert!(s.armed, "armed on the ground");
    assert!(
        (s.position.xy() - p0.xy()).norm() < 0.5,
        "straight down: {:?}",
        s.position - p0
    );
    assert!(sim.run_until(15.0, |s| !s.status(0).armed), "disarmed");
    let disarmed = sim.t() - t0;
    // The real firmware: 17 s from 10 m. The plant: descent, the 1 s land detector, 10 s.
    assert!(
        (14.0..18.0).contains(&disarmed),
        "disarmed {disarmed:.1} s after LOITER"
    );
    assert!(sim.said(0, "Disarming motors", t0).is_some());
    assert_eq!(sim.status(0).mode, LOITER);
    eprintln!("LOITER from 10 m: landed after {landed:.2} s, disarmed after {disarmed:.2} s");

    // ALT_HOLD descends the same way, at PILOT_SPEED_DN when it is set.
    let mut sim = copter(config(0, true));
    sim.airborne(0, 10.0);
    sim.param(0, "PILOT_SPEED_DN", 100.0);
    sim.set_mode(0, ALT_HOLD);
    sim.run(2.0);
    let vz = sim.status(0).velocity.z;
    assert!((vz + 1.0).abs() < 0.2, "ALT_HOLD at PILOT_SPEED_DN: {vz}");
}

#[test]
fn copter_in_loiter_with_a_pilot_at_mid_stick_holds_its_altitude() {
    let mut sim = copter(PlantConfig {
        copter_throttle_stick: ThrottleStick::Mid,
        ..config(0, true)
    });
    sim.airborne(0, 10.0);
    sim.set_mode(0, LOITER);
    let p0 = sim.status(0).position;
    sim.run(30.0);
    let s = sim.status(0);
    assert!(s.armed);
    assert!(
        (s.position - p0).norm() < 0.3,
        "holds position and altitude: {:?}",
        s.position - p0
    );
    // On the ground with the stick at mid there is no throttle-zero: no auto-disarm.
    sim.ok(0, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]);
    sim.run(40.0);
    sim.set_mode(0, GUIDED);
    sim.arm(0);
    sim.run(20.0);
    assert!(sim.status(0).armed, "no DISARM_DELAY without throttle-zero");
}

#[test]
fn copter_brake_stops_at_up_to_7_5_m_s2_and_holds_without_a_pilot_or_a_time_out() {
    let mut sim = copter(config(0, true));
    flying_north(&mut sim, 10.0, 5.0);
    let p0 = sim.status(0).position;
    sim.set_mode(0, BRAKE);
    let t0 = sim.t();
    assert!(
        sim.run_until(5.0, |s| s.status(0).velocity.norm() < 0.2),
        "stopped"
    );
    let stopped_after = sim.t() - t0;
    let p1 = sim.status(0).position;
    // 7.5 m/s/s would stop it in 0.67 s over 1.7 m; the 30 degree tilt limit allows 5.7.
    eprintln!(
        "BRAKE from 5 m/s: stopped after {stopped_after:.2} s over {:.2} m",
        p1.x - p0.x
    );
    assert!(stopped_after < 2.0, "stopped after {stopped_after:.2} s");
    assert!((p1.x - p0.x) < 3.5, "braked within {:.2} m", p1.x - p0.x);
    sim.run(60.0);
    let s = sim.status(0);
    assert_eq!(s.mode, BRAKE, "BRAKE never times out");
    assert!(
        (s.position.xy() - p1.xy()).norm() < 1.0 && (s.position.z - 10.0).abs() < 0.3,
        "holds position and altitude: {:?}",
        s.position
    );

    // Not armable; on the ground armed it idles and DISARM_DELAY disarms it.
    let mut sim = copter(config(0, true));
    sim.run(1.0);
    sim.set_mode(0, BRAKE);
    let (r, texts) = sim.command(0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert_eq!(texts, vec!["Arm: BRAKE mode not armable".to_owned()]);
    sim.set_mode(0, GUIDED);
    sim.arm(0);
    sim.set_mode(0, BRAKE);
    sim.run(9.0);
    assert!(sim.status(0).armed && sim.status(0).position.z < 0.05);
    sim.run(2.0);
    assert!(!sim.status(0).armed, "auto-disarmed on the ground");

    // Armed without a position it is refused.
    let mut sim = copter(PlantConfig {
        ready_after_s: 100.0,
        ..config(0, true)
    });
    sim.run(1.0);
    sim.ok(
        0,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let (r, texts) = sim.command(
        0,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, BRAKE as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert_eq!(
        texts,
        vec!["Mode change failed: BRAKE requires position".to_owned()]
    );
}

#[test]
fn copter_entering_guided_stops_and_holds_position_and_altitude() {
    let mut sim = copter(config(0, true));
    sim.airborne(0, 10.0);
    // Descending in LOITER (no pilot) at 2.5 m/s, then GUIDED with no target at all.
    sim.set_mode(0, LOITER);
    sim.run(1.5);
    assert!(sim.status(0).velocity.z < -2.0);
    sim.set_mode(0, GUIDED);
    sim.run(6.0);
    let p1 = sim.status(0).position;
    assert!(p1.z > 2.0, "stopped the descent: {p1:?}");
    sim.run(60.0);
    let s = sim.status(0);
    assert!(s.armed && s.mode == GUIDED);
    assert!(
        (s.position - p1).norm() < 0.2,
        "holds position and altitude: {:?}",
        s.position - p1
    );
}

#[test]
fn copter_guided_position_target_in_the_ekf_origin_frame_is_held_indefinitely() {
    let mut sim = copter(config(0, true));
    sim.airborne(0, 10.0);
    let origin = sim
        .plant
        .autopilot(0)
        .and_then(|a| a.origin)
        .expect("origin");
    assert!(
        origin.xy().norm() > 1.0,
        "the origin is where the EKF started"
    );
    sim.send(0, &local_ned(1, POSITION, [20.0, -10.0, -12.0], [0.0; 3]));
    sim.run(120.0);
    let s = sim.status(0);
    let want = origin + Vector3::new(20.0, -10.0, 12.0);
    assert!(
        (s.position - want).norm() < 0.2,
        "at the target 2 minutes on: {:?} (want {want:?})",
        s.position
    );
}

#[test]
fn copter_guided_velocity_target_times_out_after_guid_timeout_into_a_stop_that_holds() {
    let mut sim = copter(config(0, true));
    sim.airborne(0, 10.0);
    sim.send(0, &local_ned(1, VELOCITY, [0.0; 3], [3.0, 0.0, 0.0]));
    sim.run(2.9);
    assert!(sim.status(0).velocity.x > 2.0, "still flying at 2.9 s");
    let p_out = sim.status(0).position;
    sim.run(6.0);
    let p_stop = sim.status(0).position;
    assert!(sim.status(0).velocity.norm() < 0.2, "stopped");
    // Braking at WPNAV_ACCEL (2.5 m/s/s) from 3 m/s: 1.8 m, not back to where it timed out.
    let over = p_stop.x - p_out.x;
    eprintln!("GUIDED velocity time-out at 3 m/s: stopped {over:.2} m on");
    assert!((1.0..4.5).contains(&over), "stopped {over:.2} m on");
    sim.run(30.0);
    let s = sim.status(0);
    assert_eq!(s.mode, GUIDED);
    assert!(
        (s.position - p_stop).norm() < 0.2,
        "holds: {:?}",
        s.position - p_stop
    );

    // GUID_TIMEOUT = 1 s: the stop starts after 1 s.
    sim.param(0, "GUID_TIMEOUT", 1.0);
    sim.send(0, &local_ned(1, VELOCITY, [0.0; 3], [0.0, 3.0, 0.0]));
    sim.run(1.5);
    assert!(sim.status(0).velocity.y < 2.5, "slowing after 1 s");
}

#[test]
fn copter_rtl_climbs_to_rtl_alt_flies_home_lands_and_disarms() {
    let mut sim = copter(config(0, true));
    sim.airborne(0, 5.0);
    let home = sim.plant.autopilot(0).and_then(|a| a.home).expect("home");
    let target = home + Vector3::new(40.0, 0.0, 5.0);
    let origin = sim
        .plant
        .autopilot(0)
        .and_then(|a| a.origin)
        .expect("origin");
    let ned = target - origin;
    sim.send(
        0,
        &local_ned(
            1,
            POSITION,
            [ned.x as f32, ned.y as f32, -(ned.z as f32)],
            [0.0; 3],
        ),
    );
    sim.run(20.0);
    let p0 = sim.status(0).position;
    assert!((p0 - target).norm() < 0.3, "40 m out at 5 m: {p0:?}");
    sim.set_mode(0, RTL);
    let t0 = sim.t();
    // The climb comes first, over the starting point.
    sim.run_until(15.0, |s| s.status(0).position.z > 14.5);
    let p1 = sim.status(0).position;
    assert!((p1.z - 15.0).abs() < 0.6, "up to RTL_ALT: {p1:?}");
    assert!(
        (p1.xy() - p0.xy()).norm() < 2.0,
        "before flying home: {p1:?}"
    );
    let mut top: f64 = 0.0;
    let landed = sim.run_until(120.0, |s| {
        top = top.max(s.status(0).position.z);
        !s.status(0).armed
    });
    assert!(landed, "landed and disarmed");
    let s = sim.status(0);
    assert!(top < 15.6, "never above RTL_ALT: {top}");
    assert!(
        (s.position.xy() - home.xy()).norm() < 1.0,
        "home: {:?}",
        s.position
    );
    let took = sim.t() - t0;
    eprintln!("RTL from 40 m out at 5 m: disarmed at home after {took:.1} s, top {top:.2} m");
    assert!(took > 30.0, "10 m at LAND_SPEED alone is 20 s: {took:.1}");
    assert!(sim.said(0, "Disarming motors", t0).is_some());
}
