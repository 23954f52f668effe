//! The GCS failsafe on both vehicles, as ArduCopter's `failsafe_gcs_check` /
//! `failsafe_gcs_on_event` and ArduPilot Rover's `gcs_failsafe_check` / `failsafe_trigger`
//! run it (docs/plant-fidelity.md): off by default, armed by the first HEARTBEAT from
//! MAV_GCS_SYSID, FS_GCS_TIMEOUT (+ Rover's FS_TIMEOUT), the actions, the texts, the mode
//! kept when the ground station returns. A synchronous plant whose ground station (system
//! 255) sends a HEARTBEAT a second until it stops.

mod common;

use common::sim::{config, Sim, ARM};
use mavlink::dialects::ardupilotmega::{CopterMode, MavCmd, MavResult, RoverMode};
use sitl_plant::autopilot::PlantConfig;

const C_GUIDED: u32 = CopterMode::COPTER_MODE_GUIDED as u32;
const C_RTL: u32 = CopterMode::COPTER_MODE_RTL as u32;
const C_LAND: u32 = CopterMode::COPTER_MODE_LAND as u32;
const C_BRAKE: u32 = CopterMode::COPTER_MODE_BRAKE as u32;
const R_GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const R_HOLD: u32 = RoverMode::ROVER_MODE_HOLD as u32;
const R_RTL: u32 = RoverMode::ROVER_MODE_RTL as u32;
const R_LOITER: u32 = RoverMode::ROVER_MODE_LOITER as u32;

fn copter() -> Sim {
    Sim::new(PlantConfig {
        usvs: 0,
        ..config(0, true)
    })
}

fn boat() -> Sim {
    Sim::new(config(1, false))
}

#[test]
fn gcs_failsafe_is_off_by_default_and_counts_only_heartbeats_from_mav_gcs_sysid() {
    // FS_GCS_ENABLE 0 (the default): the ground station gone, the copter hovers on.
    let mut sim = copter();
    sim.airborne(0, 10.0);
    sim.heartbeats = false;
    sim.run(60.0);
    let s = sim.status(0);
    assert!(s.armed && s.mode == C_GUIDED, "nothing happens: {s:?}");
    assert_eq!(sim.said(0, "GCS Failsafe", 0.0), None);

    // Enabled, but no HEARTBEAT from system 255 ever: nothing is checked. Another system's
    // heartbeats do not count.
    let mut sim = copter();
    sim.heartbeats = false;
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    for _ in 0..20 {
        sim.heartbeat_from(0, 200);
        sim.run(1.0);
    }
    assert_eq!(sim.said(0, "GCS Failsafe", 0.0), None, "never saw 255");

    // Commands from 255 do not count either: one heartbeat, then only commands.
    sim.heartbeat_from(0, 255);
    let t0 = sim.t();
    for _ in 0..8 {
        sim.ok(0, MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7]);
        sim.run(1.0);
    }
    let at = sim
        .said(0, "GCS Failsafe", t0)
        .expect("failsafe despite the commands");
    assert!((5.0..5.4).contains(&(at - t0)), "after {:.2} s", at - t0);

    // MAV_GCS_SYSID names the ground station.
    let mut sim = copter();
    sim.heartbeats = false;
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.param(0, "MAV_GCS_SYSID", 200.0);
    sim.heartbeat_from(0, 200);
    let t0 = sim.t();
    sim.run(6.0);
    assert!(
        sim.said(0, "GCS Failsafe", t0).is_some(),
        "200's heartbeat armed it"
    );
}

#[test]
fn copter_gcs_failsafe_in_guided_returns_home_and_keeps_rtl_when_the_gcs_returns() {
    let mut sim = copter();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.airborne(0, 10.0);
    sim.heartbeats = false;
    let last = sim.last_heartbeat_at;
    sim.run(7.0);
    let at = sim.said(0, "GCS Failsafe", last).expect("GCS Failsafe");
    // FS_GCS_TIMEOUT 5 s, checked at 3 Hz.
    assert!(
        (5.0..5.9).contains(&(at - last)),
        "after {:.2} s",
        at - last
    );
    assert_eq!(sim.status(0).mode, C_RTL);
    assert!(sim.critical_between(0, at, sim.t()), "HEARTBEAT CRITICAL");
    sim.heartbeats = true;
    sim.run(2.0);
    assert!(sim.said(0, "GCS Failsafe Cleared", at).is_some());
    assert_eq!(sim.status(0).mode, C_RTL, "the mode is not restored");
    sim.run(1.5);
    assert!(
        !sim.critical_between(0, sim.t() - 1.0, sim.t()),
        "not CRITICAL any more"
    );
    // RTL brings it home, lands and disarms.
    assert!(
        sim.run_until(90.0, |s| !s.status(0).armed),
        "landed and disarmed"
    );
}

#[test]
fn copter_gcs_failsafe_continues_pilot_controlled_modes_with_fs_options_16() {
    let mut sim = copter();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.airborne(0, 10.0);
    sim.set_mode(0, C_BRAKE);
    sim.heartbeats = false;
    sim.run(8.0);
    assert!(sim
        .said(0, "GCS Failsafe - Continuing Pilot Control", 0.0)
        .is_some());
    assert_eq!(sim.status(0).mode, C_BRAKE, "BRAKE carries on");

    // Without bit 4, BRAKE gets the action too.
    let mut sim = copter();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.param(0, "FS_OPTIONS", 0.0);
    sim.airborne(0, 10.0);
    sim.set_mode(0, C_BRAKE);
    sim.heartbeats = false;
    sim.run(8.0);
    assert_eq!(sim.status(0).mode, C_RTL);
}

#[test]
fn copter_gcs_failsafe_disarmed_sets_the_flag_and_refuses_arming_until_cleared() {
    let mut sim = copter();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.run(2.0);
    sim.set_mode(0, C_GUIDED);
    sim.heartbeats = false;
    sim.run(7.0);
    assert!(
        sim.said(0, "GCS Failsafe", 0.0).is_some(),
        "announced disarmed too"
    );
    assert!(sim.critical_between(0, 0.0, sim.t()), "HEARTBEAT CRITICAL");
    let (r, texts) = sim.command(0, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
    assert_eq!(r, MavResult::MAV_RESULT_FAILED);
    assert_eq!(texts, vec!["Arm: GCS failsafe on".to_owned()]);
    sim.run(5.0);
    assert!(
        sim.said(0, "PreArm: GCS failsafe on", 0.0).is_some(),
        "and in the pre-arm report"
    );
    sim.heartbeats = true;
    sim.run(1.5);
    assert!(sim.said(0, "GCS Failsafe Cleared", 0.0).is_some());
    sim.arm(0);
}

#[test]
fn copter_gcs_failsafe_landed_in_guided_disarms() {
    let mut sim = copter();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.param(0, "FS_GCS_TIMEOUT", 2.0);
    sim.run(1.0);
    sim.set_mode(0, C_GUIDED);
    sim.arm(0);
    sim.run(0.5);
    sim.heartbeats = false;
    sim.run(4.0);
    assert!(!sim.status(0).armed, "disarmed well before DISARM_DELAY");
    assert!(sim.said(0, "GCS Failsafe - Disarming", 0.0).is_some());
}

#[test]
fn copter_gcs_failsafe_actions_follow_fs_gcs_enable() {
    for (value, mode, text) in [
        (5.0, C_LAND, None),
        (7.0, C_BRAKE, None),
        (3.0, C_RTL, Some("SmartRTL Unavailable, Trying RTL Mode")),
        (4.0, C_LAND, Some("SmartRTL Unavailable, Using Land Mode")),
        (6.0, C_RTL, Some("Trying RTL Mode")),
    ] {
        let mut sim = copter();
        sim.param(0, "FS_GCS_ENABLE", value);
        sim.airborne(0, 10.0);
        sim.heartbeats = false;
        assert!(
            sim.run_until(8.0, |s| s.status(0).mode != C_GUIDED),
            "FS_GCS_ENABLE {value}"
        );
        assert_eq!(sim.status(0).mode, mode, "FS_GCS_ENABLE {value}");
        if let Some(text) = text {
            assert!(sim.said(0, text, 0.0).is_some(), "{text}");
        }
        if mode == C_LAND {
            // A failsafe's land holds its altitude for 4 s first.
            sim.run(3.5);
            let z = sim.status(0).position.z;
            assert!((z - 10.0).abs() < 0.3, "paused at {z:.2} m");
            sim.run(3.0);
            assert!(sim.status(0).position.z < 9.0, "then descends");
        }
    }
}

#[test]
fn rover_gcs_failsafe_holds_after_fs_timeout_armed_or_not() {
    let mut sim = boat();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.run(1.0);
    sim.set_mode(0, R_GUIDED);
    sim.heartbeats = false;
    let last = sim.last_heartbeat_at;
    sim.run(8.0);
    // FS_GCS_TIMEOUT 5 s, then FS_TIMEOUT 1.5 s; the radio check words it "Radio".
    let at = sim.said(0, "Radio Failsafe", last).expect("the failsafe");
    assert!(
        (6.5..6.7).contains(&(at - last)),
        "after {:.2} s",
        at - last
    );
    let s = sim.status(0);
    assert!(
        !s.armed && s.mode == R_HOLD,
        "a disarmed boat goes to HOLD: {s:?}"
    );
    assert!(sim.critical_between(0, at, sim.t()));
    sim.heartbeats = true;
    sim.run(1.5);
    assert!(sim.said(0, "GCS Failsafe Cleared", at).is_some());
    assert_eq!(sim.status(0).mode, R_HOLD, "the mode is not restored");

    // FS_THR_ENABLE off: the text is the GCS's own.
    let mut sim = boat();
    sim.param(0, "FS_GCS_ENABLE", 1.0);
    sim.param(0, "FS_THR_ENABLE", 0.0);
    sim.run(1.0);
    sim.set_mode(0, R_GUIDED);
    sim.arm(0);
    sim.heartbeats = false;
    sim.run(9.0);
    assert!(sim.said(0, "GCS Failsafe", 0.0).is_some());
    assert!(sim.status(0).armed && sim.status(0).mode == R_HOLD);
}

#[test]
fn rover_gcs_failsafe_skips_rtl_and_hold_and_runs_fs_action() {
    // In RTL, and in HOLD without FS_OPTIONS bit 0: nothing.
    for mode in [R_RTL, R_HOLD] {
        let mut sim = boat();
        sim.param(0, "FS_GCS_ENABLE", 1.0);
        sim.run(1.0);
        sim.set_mode(0, mode);
        sim.heartbeats = false;
        sim.run(10.0);
        assert_eq!(sim.status(0).mode, mode);
        assert_eq!(sim.said(0, "Radio Failsafe", 0.0), None);
    }
    // HOLD with bit 0 and FS_ACTION 6: LOITER. GUIDED with FS_ACTION 1: RTL.
    for (from, action, options, to) in [(R_HOLD, 6.0, 1.0, R_LOITER), (R_GUIDED, 1.0, 0.0, R_RTL)] {
        let mut sim = boat();
        sim.param(0, "FS_GCS_ENABLE", 1.0);
        sim.param(0, "FS_ACTION", action);
        sim.param(0, "FS_OPTIONS", options);
        sim.run(1.0);
        sim.set_mode(0, from);
        sim.arm(0);
        sim.heartbeats = false;
        sim.run(10.0);
        assert_eq!(sim.status(0).mode, to, "FS_ACTION {action}");
    }
}
