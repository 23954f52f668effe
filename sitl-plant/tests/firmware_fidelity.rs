//! The plant against what real ArduPilot SITL does on the wire (docs/plant-fidelity.md), over
//! real TCP sockets on 127.0.0.1 against a lock-step plant: positions before the GPS fix, the
//! start-up mode applied late, the SCHED_LOOP_RATE stream cap, the copter's DISARM_DELAY,
//! Rover HOLD, the boats' relative_alt, MAV_SYSID and the failsafe, fence and pilot
//! parameters, arming texts, HEARTBEAT and EXTENDED_SYS_STATE, and the rig sea (roll, pitch,
//! heading-course gap).

mod common;

use std::time::Duration;

use common::{advance_s, lockstep_config, Client};
use mavlink::dialects::ardupilotmega::{
    CopterMode, EkfStatusFlags, GpsFixType, MavCmd, MavFrame, MavLandedState, MavMessage,
    MavModeFlag, MavParamType, MavResult, MavState, PositionTargetTypemask, RoverMode,
    ATTITUDE_DATA, EKF_STATUS_REPORT_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA,
    PARAM_REQUEST_READ_DATA, PARAM_SET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MessageData};
use nalgebra::Vector3;
use sitl_plant::autopilot::{spawn_plant, Plant, PlantConfig, PlantHandle};
use sitl_plant::environment::EnvironmentConfig;
use sitl_plant::Signal2;

const T: Duration = Duration::from_secs(3);
const SHORT: Duration = Duration::from_millis(200);

async fn start(cfg: PlantConfig) -> PlantHandle {
    spawn_plant(cfg).await.expect("plant starts")
}

fn heartbeat(m: &MavMessage) -> Option<HEARTBEAT_DATA> {
    match m {
        MavMessage::HEARTBEAT(h) => Some(h.clone()),
        _ => None,
    }
}

/// The next HEARTBEAT after the traffic queued so far (a heartbeat a second: advances 1.1 s).
async fn fresh_heartbeat(plant: &PlantHandle, c: &mut Client) -> HEARTBEAT_DATA {
    c.drain(SHORT).await;
    advance_s(plant, 1.1).await;
    c.wait_for(T, heartbeat).await.expect("heartbeat")
}

async fn interval(c: &mut Client, msg_id: u32, hz: f32) -> (MavResult, Vec<String>) {
    let (ack, texts) = c
        .command_with_text(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [msg_id as f32, 1e6 / hz, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
    (ack.expect("ack").result, texts)
}

async fn ok(c: &mut Client, cmd: MavCmd, p: [f32; 7]) {
    let ack = c.command(cmd, p).await.expect("ack");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED, "{cmd:?}");
}

fn mode(m: u32) -> [f32; 7] {
    [1.0, m as f32, 0.0, 0.0, 0.0, 0.0, 0.0]
}

const ARM: [f32; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
const ROVER_GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const ROVER_HOLD: u32 = RoverMode::ROVER_MODE_HOLD as u32;
const COPTER_GUIDED: u32 = CopterMode::COPTER_MODE_GUIDED as u32;

/// EXTENDED_SYS_STATE.landed_state, requested now.
async fn landed_state(c: &mut Client) -> MavLandedState {
    c.drain(SHORT).await;
    c.send(&MavMessage::COMMAND_LONG(
        mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
            param1: EXTENDED_SYS_STATE_DATA::ID as f32,
            target_system: c.target,
            target_component: 1,
            ..Default::default()
        },
    ))
    .await;
    c.wait_for(T, |m| match m {
        MavMessage::EXTENDED_SYS_STATE(e) => Some(e.landed_state),
        _ => None,
    })
    .await
    .expect("EXTENDED_SYS_STATE")
}

/// Tries to arm; expects a refusal and returns the STATUSTEXTs that came with it.
async fn arm_refusal(c: &mut Client) -> Vec<String> {
    let (ack, texts) = c
        .command_with_text(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM)
        .await;
    assert_eq!(ack.expect("ack").result, MavResult::MAV_RESULT_FAILED);
    texts
}

#[tokio::test]
async fn positions_are_zero_until_the_gps_fix_and_the_origin_comes_with_the_ekf() {
    let cfg = PlantConfig {
        gps_fix_after_s: 1.0,
        ..lockstep_config(1, true, 2.0)
    };
    let plant = start(cfg).await;
    let ports = plant.tcp_ports().to_vec();
    for (port, sysid) in [(ports[0], 1), (ports[1], 2)] {
        let mut c = Client::connect(port, sysid).await;
        for msg in [
            GLOBAL_POSITION_INT_DATA::ID,
            GPS_RAW_INT_DATA::ID,
            EKF_STATUS_REPORT_DATA::ID,
        ] {
            assert_eq!(
                interval(&mut c, msg, 10.0).await.0,
                MavResult::MAV_RESULT_ACCEPTED
            );
        }
        advance_s(&plant, 0.3).await;
        let g = c
            .wait_for(T, |m| match m {
                MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
                _ => None,
            })
            .await
            .expect("GLOBAL_POSITION_INT before the fix is sent");
        assert_eq!((g.lat, g.lon, g.alt, g.relative_alt), (0, 0, 0, 0));
        let gps = c
            .wait_for(T, |m| match m {
                MavMessage::GPS_RAW_INT(g) => Some(g.clone()),
                _ => None,
            })
            .await
            .expect("GPS_RAW_INT");
        assert_eq!(gps.fix_type, GpsFixType::GPS_FIX_TYPE_NO_GPS);
        let ekf = c
            .wait_for(T, |m| match m {
                MavMessage::EKF_STATUS_REPORT(e) => Some(e.flags),
                _ => None,
            })
            .await
            .expect("EKF_STATUS_REPORT");
        assert_eq!(ekf.bits(), 167, "no horizontal position bits: {ekf:?}");
        // The fix: positions, but no origin yet.
        c.drain(SHORT).await;
        advance_s(&plant, 1.0).await;
        let mut origin_early = false;
        let mut lat = 0;
        let mut fix = GpsFixType::GPS_FIX_TYPE_NO_GPS;
        while let Some(r) = c.recv(SHORT).await {
            match r.message {
                MavMessage::GPS_GLOBAL_ORIGIN(_) => origin_early = true,
                MavMessage::GLOBAL_POSITION_INT(g) => lat = g.lat,
                MavMessage::GPS_RAW_INT(g) => fix = g.fix_type,
                _ => {}
            }
        }
        assert!(
            fix as u8 >= GpsFixType::GPS_FIX_TYPE_3D_FIX as u8,
            "{fix:?}"
        );
        assert!(
            !origin_early,
            "no GPS_GLOBAL_ORIGIN before the EKF uses GPS"
        );
        assert!(lat != 0, "a position after the fix");
        // The EKF uses GPS: the origin comes, the flags say so.
        advance_s(&plant, 1.0).await;
        let mut origin = false;
        let mut flags = EkfStatusFlags::empty();
        while let Some(r) = c.recv(SHORT).await {
            match r.message {
                MavMessage::GPS_GLOBAL_ORIGIN(_) => origin = true,
                MavMessage::EKF_STATUS_REPORT(e) => flags = e.flags,
                _ => {}
            }
        }
        assert!(origin, "GPS_GLOBAL_ORIGIN once ready");
        assert_eq!(flags.bits(), 831);
        // Next vehicle: start again from a fresh plant time line.
        if sysid == 1 {
            break;
        }
    }
    plant.shutdown().await;
}

#[tokio::test]
async fn rover_refuses_streams_faster_than_its_loop_rate_and_keeps_the_old_rate() {
    let cfg = PlantConfig {
        rover_sched_loop_rate: 50,
        ..lockstep_config(1, true, 0.5)
    };
    let plant = start(cfg).await;
    let ports = plant.tcp_ports().to_vec();
    let mut boat = Client::connect(ports[0], 1).await;
    let lpn = LOCAL_POSITION_NED_DATA::ID;
    assert_eq!(
        interval(&mut boat, lpn, 10.0).await.0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let (result, texts) = interval(&mut boat, lpn, 40.5).await;
    assert_eq!(result, MavResult::MAV_RESULT_DENIED);
    assert_eq!(
        texts.concat(),
        "Requested rate for message ID 32 too fast. Increase SCHED_LOOP_RATE"
    );
    assert_eq!(texts.len(), 2, "two chunks: {texts:?}");
    // Still 10 Hz.
    #[allow(deprecated)]
    boat.send(&MavMessage::COMMAND_LONG(
        mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL,
            param1: lpn as f32,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        },
    ))
    .await;
    let us = boat
        .wait_for(T, |m| match m {
            MavMessage::MESSAGE_INTERVAL(i) => Some(i.interval_us),
            _ => None,
        })
        .await
        .expect("MESSAGE_INTERVAL");
    assert_eq!(us, 100_000);
    // 40 Hz is the limit (25 ms).
    assert_eq!(
        interval(&mut boat, lpn, 40.0).await.0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // The copter's loop is 400 Hz: 330 Hz granted, 350 Hz not.
    let mut copter = Client::connect(ports[1], 2).await;
    assert_eq!(
        interval(&mut copter, lpn, 330.0).await.0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        interval(&mut copter, lpn, 350.0).await.0,
        MavResult::MAV_RESULT_DENIED
    );
    // A message there is none of.
    let (result, texts) = interval(&mut boat, 12345, 1.0).await;
    assert_eq!(result, MavResult::MAV_RESULT_DENIED);
    assert!(texts
        .iter()
        .any(|t| t == "No ap_message for mavlink id (12345)"));
    plant.shutdown().await;
}

#[tokio::test]
async fn the_default_plant_grants_the_bridges_100_hz_streams_and_measures_25_hz() {
    let plant = start(lockstep_config(1, false, 0.5)).await;
    let mut boat = Client::connect(plant.tcp_ports()[0], 1).await;
    for msg in [
        LOCAL_POSITION_NED_DATA::ID,
        ATTITUDE_DATA::ID,
        GLOBAL_POSITION_INT_DATA::ID,
    ] {
        assert_eq!(
            interval(&mut boat, msg, 100.0).await.0,
            MavResult::MAV_RESULT_ACCEPTED
        );
    }
    assert_eq!(
        interval(&mut boat, LOCAL_POSITION_NED_DATA::ID, 25.0)
            .await
            .0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    advance_s(&plant, 1.0).await;
    boat.drain(SHORT).await;
    advance_s(&plant, 4.0).await;
    let mut n = 0;
    while let Some(r) = boat.recv(SHORT).await {
        n += usize::from(matches!(r.message, MavMessage::LOCAL_POSITION_NED(_)));
    }
    assert!((99..=101).contains(&n), "25 Hz over 4 s: {n}");
    plant.shutdown().await;
}

/// A plant of one boat and the copter, a client on each.
async fn boat_and_copter(cfg: PlantConfig) -> (PlantHandle, Client, Client) {
    let plant = start(cfg).await;
    let ports = plant.tcp_ports().to_vec();
    let boat = Client::connect(ports[0], 1).await;
    let copter = Client::connect(ports[1], 2).await;
    (plant, boat, copter)
}

#[tokio::test]
async fn a_mode_set_while_booting_is_undone_by_the_startup_mode() {
    let cfg = PlantConfig {
        startup_mode_after_s: 1.0,
        ..lockstep_config(1, true, 0.5)
    };
    let (plant, mut boat, mut copter) = boat_and_copter(cfg).await;
    let hb = fresh_heartbeat(&plant, &mut boat).await;
    assert_eq!(hb.custom_mode, RoverMode::ROVER_MODE_INITIALIZING as u32);
    assert_eq!(hb.system_status, MavState::MAV_STATE_CALIBRATING);
    let hb = copter.wait_for(T, heartbeat).await.expect("heartbeat");
    assert_eq!(hb.system_status, MavState::MAV_STATE_BOOT);
    // Plant time is past 1.1 s now: use a fresh plant for the mode check.
    plant.shutdown().await;

    let cfg = PlantConfig {
        startup_mode_after_s: 1.0,
        ..lockstep_config(1, true, 0.5)
    };
    let (plant, mut boat, mut copter) = boat_and_copter(cfg).await;
    advance_s(&plant, 0.5).await;
    ok(&mut boat, MavCmd::MAV_CMD_DO_SET_MODE, mode(ROVER_GUIDED)).await;
    ok(
        &mut copter,
        MavCmd::MAV_CMD_DO_SET_MODE,
        mode(COPTER_GUIDED),
    )
    .await;
    assert_eq!(plant.status().await.expect("status")[0].mode, ROVER_GUIDED);
    boat.drain(SHORT).await;
    advance_s(&plant, 0.6).await;
    let mut ready_text = false;
    while let Some(r) = boat.recv(SHORT).await {
        if let MavMessage::STATUSTEXT(s) = r.message {
            ready_text |= s.text.to_str().unwrap_or("") == "ArduPilot Ready";
        }
    }
    assert!(ready_text, "ArduPilot Ready");
    let s = plant.status().await.expect("status");
    assert_eq!(
        s[0].mode,
        RoverMode::ROVER_MODE_MANUAL as u32,
        "INITIAL_MODE"
    );
    assert_eq!(s[1].mode, CopterMode::COPTER_MODE_STABILIZE as u32);
    // Set again, it stays.
    ok(&mut boat, MavCmd::MAV_CMD_DO_SET_MODE, mode(ROVER_GUIDED)).await;
    let hb = fresh_heartbeat(&plant, &mut boat).await;
    assert_eq!(hb.custom_mode, ROVER_GUIDED);
    assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
    plant.shutdown().await;
}

/// A lock-step plant of one copter, booted, in GUIDED (disarmed).
async fn guided_copter() -> (PlantHandle, Client) {
    let plant = start(lockstep_config(0, true, 0.5)).await;
    let mut copter = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    ok(
        &mut copter,
        MavCmd::MAV_CMD_DO_SET_MODE,
        mode(COPTER_GUIDED),
    )
    .await;
    (plant, copter)
}

#[tokio::test]
async fn copter_disarms_itself_after_disarm_delay_unless_it_takes_off() {
    let (plant, mut copter) = guided_copter().await;
    let (ack, texts) = copter
        .command_with_text(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM)
        .await;
    assert_eq!(ack.expect("ack").result, MavResult::MAV_RESULT_ACCEPTED);
    assert!(texts.iter().any(|t| t == "Arming motors"), "{texts:?}");
    advance_s(&plant, 9.5).await;
    assert!(
        plant.status().await.expect("status")[0].armed,
        "armed at 9.5 s"
    );
    copter.drain(SHORT).await;
    advance_s(&plant, 1.0).await;
    assert!(
        !plant.status().await.expect("status")[0].armed,
        "disarmed at 10.5 s"
    );
    let mut said = false;
    while let Some(r) = copter.recv(SHORT).await {
        if let MavMessage::STATUSTEXT(s) = r.message {
            said |= s.text.to_str().unwrap_or("") == "Disarming motors";
        }
    }
    assert!(said, "Disarming motors");
    // Armed again with a takeoff within the delay: stays armed, in the air.
    ok(&mut copter, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM).await;
    advance_s(&plant, 3.0).await;
    ok(
        &mut copter,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0],
    )
    .await;
    advance_s(&plant, 15.0).await;
    let s = plant.status().await.expect("status")[0];
    assert!(s.armed && s.position.z > 4.5, "flying: {:?}", s.position);
    plant.shutdown().await;
}

#[tokio::test]
async fn copter_reports_landed_state_and_system_status_through_a_takeoff() {
    let (plant, mut copter) = guided_copter().await;
    ok(&mut copter, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM).await;
    assert_eq!(
        landed_state(&mut copter).await,
        MavLandedState::MAV_LANDED_STATE_ON_GROUND
    );
    let hb = fresh_heartbeat(&plant, &mut copter).await;
    assert_eq!(
        hb.system_status,
        MavState::MAV_STATE_STANDBY,
        "armed on the ground"
    );
    ok(
        &mut copter,
        MavCmd::MAV_CMD_NAV_TAKEOFF,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0],
    )
    .await;
    advance_s(&plant, 1.0).await;
    assert_eq!(
        landed_state(&mut copter).await,
        MavLandedState::MAV_LANDED_STATE_TAKEOFF
    );
    advance_s(&plant, 10.0).await;
    assert_eq!(
        landed_state(&mut copter).await,
        MavLandedState::MAV_LANDED_STATE_IN_AIR
    );
    let hb = fresh_heartbeat(&plant, &mut copter).await;
    assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
    plant.shutdown().await;
}

#[tokio::test]
async fn rover_hold_stays_armed_with_motors_off_and_drifts_with_the_current() {
    let cfg = PlantConfig {
        environment: EnvironmentConfig {
            current: Signal2::constant(nalgebra::Vector2::new(0.2, 0.0)),
            ..Default::default()
        },
        ..lockstep_config(1, false, 0.5)
    };
    let plant = start(cfg).await;
    let mut boat = Client::connect(plant.tcp_ports()[0], 1).await;
    advance_s(&plant, 1.0).await;
    ok(&mut boat, MavCmd::MAV_CMD_DO_SET_MODE, mode(ROVER_GUIDED)).await;
    let (ack, texts) = boat
        .command_with_text(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM)
        .await;
    assert_eq!(ack.expect("ack").result, MavResult::MAV_RESULT_ACCEPTED);
    assert!(texts.iter().any(|t| t == "Throttle armed"), "{texts:?}");
    ok(&mut boat, MavCmd::MAV_CMD_DO_SET_MODE, mode(ROVER_HOLD)).await;
    let p0 = plant.status().await.expect("status")[0].position;
    advance_s(&plant, 10.0).await;
    let s = plant.status().await.expect("status")[0];
    assert!(s.armed, "HOLD keeps it armed");
    assert!(
        (s.position.x - p0.x - 2.0).abs() < 0.3,
        "drifted with the current: {:?}",
        s.position - p0
    );
    let tau = plant
        .with_plant(|p| p.world.usvs[0].tau)
        .await
        .expect("tau");
    assert_eq!(tau, Vector3::zeros(), "motors stopped");
    let hb = fresh_heartbeat(&plant, &mut boat).await;
    assert_eq!(hb.custom_mode, ROVER_HOLD);
    assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    assert_eq!(
        hb.base_mode.bits(),
        129,
        "CUSTOM_MODE | SAFETY_ARMED, like ArduPilot Rover"
    );
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    plant.shutdown().await;
}

/// GLOBAL_POSITION_INT alt and relative_alt and HOME_POSITION.altitude of instance `v` at
/// `at_s`, armed at 1.5 s if `arm` (ready at 1 s).
async fn altitudes(cfg: PlantConfig, v: usize, arm: bool, at_s: f64) -> (i32, i32, i32) {
    let plant = start(cfg).await;
    let mut c = Client::connect(plant.tcp_ports()[v], v as u8 + 1).await;
    advance_s(&plant, 1.5).await;
    if arm {
        ok(&mut c, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM).await;
    }
    advance_s(&plant, at_s - 2.0).await;
    assert_eq!(
        interval(&mut c, GLOBAL_POSITION_INT_DATA::ID, 10.0).await.0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    advance_s(&plant, 0.5).await;
    let g = c
        .wait_for(T, |m| match m {
            MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
            _ => None,
        })
        .await
        .expect("GLOBAL_POSITION_INT");
    let ack = c
        .command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [HOME_POSITION_DATA::ID as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    let home = c
        .wait_for(T, |m| match m {
            MavMessage::HOME_POSITION(h) => Some(h.altitude),
            _ => None,
        })
        .await
        .expect("HOME_POSITION");
    plant.shutdown().await;
    (g.alt, g.relative_alt, home)
}

#[tokio::test]
async fn boats_relative_alt_reads_the_home_altitude_like_ardupilot_rover() {
    // Armed soon after the EKF uses GPS: home keeps the altitude read before, about 0.
    let (alt, rel, home) = altitudes(lockstep_config(1, true, 1.0), 0, true, 12.0).await;
    assert!((alt - 584_000).abs() < 100, "alt above sea level: {alt}");
    assert!(
        (rel - 584_000).abs() < 100,
        "relative_alt about +584 m: {rel}"
    );
    assert!(home.abs() < 100, "home altitude about 0: {home}");
    // Disarmed, the boat moves its home every 5 s: within 5 s of the EKF the quirk shows,
    // then home reads above sea level too.
    let (_, rel, _) = altitudes(lockstep_config(1, true, 1.0), 0, false, 2.5).await;
    assert!((rel - 584_000).abs() < 100, "{rel}");
    let (_, rel, home) = altitudes(lockstep_config(1, true, 1.0), 0, false, 7.0).await;
    assert!(rel.abs() < 100, "{rel}");
    assert!((home - 584_000).abs() < 100, "{home}");
    // The copter: height above its home.
    let (_, rel, home) = altitudes(lockstep_config(1, true, 1.0), 1, false, 2.5).await;
    assert!(rel.abs() < 100, "copter relative_alt about 0: {rel}");
    assert!((home - 584_000).abs() < 100, "copter home altitude: {home}");
    // Without the quirk, a boat's relative_alt is its height above home.
    let cfg = PlantConfig {
        rover_home_alt_quirk: false,
        ..lockstep_config(1, true, 1.0)
    };
    let (_, rel, _) = altitudes(cfg, 0, true, 12.0).await;
    assert!(rel.abs() < 100, "{rel}");
}

#[tokio::test]
async fn mav_sysid_is_readable_and_the_old_name_is_not() {
    let cfg = PlantConfig {
        sysid_base: 7,
        ..lockstep_config(1, true, 0.5)
    };
    let plant = start(cfg).await;
    let ports = plant.tcp_ports().to_vec();
    for (port, sysid) in [(ports[0], 7u8), (ports[1], 8)] {
        let mut c = Client::connect(port, sysid).await;
        for (name, expect) in [
            ("MAV_SYSID", Some(f32::from(sysid))),
            ("SYSID_THISMAV", None),
        ] {
            c.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: sysid,
                target_component: 1,
                param_id: name.into(),
            }))
            .await;
            let got = c
                .wait_for(Duration::from_millis(500), |m| match m {
                    MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some(name) => {
                        Some(p.param_value)
                    }
                    _ => None,
                })
                .await;
            assert_eq!(got, expect, "{name}");
        }
    }
    plant.shutdown().await;
}

#[tokio::test]
async fn arming_refusals_name_ardupilots_reasons() {
    let cfg = PlantConfig {
        gps_fix_after_s: 1.0,
        ..lockstep_config(1, true, 2.0)
    };
    let (plant, mut boat, mut copter) = boat_and_copter(cfg).await;
    for c in [&mut boat, &mut copter] {
        let texts = arm_refusal(c).await;
        assert!(
            texts.iter().any(|t| t == "Arm: AHRS: waiting for home"),
            "{texts:?}"
        );
    }
    advance_s(&plant, 1.5).await;
    let texts = arm_refusal(&mut boat).await;
    assert!(
        texts
            .iter()
            .any(|t| t == "Arm: AHRS: not using configured AHRS type"),
        "{texts:?}"
    );
    let texts = arm_refusal(&mut copter).await;
    assert!(
        texts.iter().any(|t| t == "Arm: Need Position Estimate"),
        "{texts:?}"
    );
    plant.shutdown().await;
}

/// A GUIDED velocity target north at `speed` m/s (heading from the velocity).
fn north(speed: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: speed,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0DC7),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

#[tokio::test]
async fn rig_sea_rolls_and_pitches_the_boats() {
    let cfg = lockstep_config(2, false, 0.5).with_rig_sea();
    let plant = start(cfg).await;
    let mut boat = Client::connect(plant.tcp_ports()[1], 2).await;
    assert_eq!(
        interval(&mut boat, ATTITUDE_DATA::ID, 10.0).await.0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    advance_s(&plant, 10.0).await;
    let mut max = (0.0_f32, 0.0_f32);
    while let Some(r) = boat.recv(SHORT).await {
        if let MavMessage::ATTITUDE(a) = r.message {
            max = (max.0.max(a.roll.abs()), max.1.max(a.pitch.abs()));
        }
    }
    assert!(max.0 > 1e-4 && max.1 > 1e-4, "rolls and pitches: {max:?}");
    assert!(
        max.0 < 0.01 && max.1 < 0.01,
        "by tenths of a degree: {max:?}"
    );
    plant.shutdown().await;
}

/// Boat 0 of a synchronous plant to GUIDED and armed, by `gcs`.
fn guided_and_armed(
    plant: &mut Plant,
    gcs: &MavHeader,
    out: &mut Vec<sitl_plant::autopilot::plant::Outgoing>,
) {
    let command = |cmd: MavCmd, p: [f32; 7]| {
        MavMessage::COMMAND_LONG(mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA {
            command: cmd,
            param1: p[0],
            param2: p[1],
            target_system: 1,
            target_component: 1,
            ..Default::default()
        })
    };
    plant.step(out, &|_| false);
    plant.handle(
        0,
        1,
        gcs,
        &command(MavCmd::MAV_CMD_DO_SET_MODE, mode(ROVER_GUIDED)),
        out,
    );
    plant.handle(
        0,
        1,
        gcs,
        &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM),
        out,
    );
}

#[test]
fn rig_sea_opens_the_heading_course_gap_like_the_rig() {
    // Synchronous plant (no sockets): 300 s of simulated time in well under a second.
    let cfg = PlantConfig {
        usvs: 1,
        uav: false,
        ready_after_s: 0.0,
        startup_mode_after_s: 0.0,
        ..PlantConfig::default()
    }
    .with_rig_sea();
    let mut plant = Plant::new(&cfg).expect("plant");
    let gcs = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut out = Vec::new();
    guided_and_armed(&mut plant, &gcs, &mut out);
    let gap_deg = |plant: &Plant| {
        let s = plant.status(0).expect("status");
        (s.velocity.y.atan2(s.velocity.x) - s.yaw)
            .to_degrees()
            .abs()
    };
    let mut gaps = Vec::new();
    let steps_per_s = cfg.physics_hz as usize;
    for second in 1..=300 {
        plant.handle(0, 1, &gcs, &north(2.0), &mut out);
        for _ in 0..steps_per_s {
            plant.step(&mut out, &|_| false);
        }
        out.clear();
        if second == 30 || second == 300 {
            gaps.push(gap_deg(&plant));
        }
    }
    eprintln!("heading-course gap at 30 s and 300 s (deg): {gaps:?}");
    assert!((1.5..4.0).contains(&gaps[0]), "2-3 deg at 30 s: {gaps:?}");
    assert!(
        (9.0..15.0).contains(&gaps[1]),
        "11-13 deg at 300 s: {gaps:?}"
    );
    // The paper's calm sea and hull: no gap.
    let calm = PlantConfig {
        usvs: 1,
        uav: false,
        ready_after_s: 0.0,
        startup_mode_after_s: 0.0,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&calm).expect("plant");
    guided_and_armed(&mut plant, &gcs, &mut out);
    for _ in 0..30 {
        plant.handle(0, 1, &gcs, &north(2.0), &mut out);
        for _ in 0..steps_per_s {
            plant.step(&mut out, &|_| false);
        }
        out.clear();
    }
    assert!(gap_deg(&plant) < 0.5, "calm: {}", gap_deg(&plant));
}

/// PARAM_VALUE of `name` asked for on `c` (`None` if unanswered within 500 ms).
async fn read_param(c: &mut Client, name: &str) -> Option<(f32, MavParamType)> {
    c.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: c.target,
        target_component: 1,
        param_id: name.into(),
    }))
    .await;
    c.wait_for(Duration::from_millis(500), |m| match m {
        MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some(name) => {
            Some((p.param_value, p.param_type))
        }
        _ => None,
    })
    .await
}

#[tokio::test]
async fn failsafe_fence_and_pilot_parameters_read_ardupilots_defaults_and_a_set_is_broadcast() {
    use MavParamType::{
        MAV_PARAM_TYPE_INT16 as I16, MAV_PARAM_TYPE_INT32 as I32, MAV_PARAM_TYPE_INT8 as I8,
        MAV_PARAM_TYPE_REAL32 as R,
    };
    let (plant, mut boat, mut copter) = boat_and_copter(lockstep_config(1, true, 0.5)).await;
    // The defaults and types ArduPilot SITL answers with (its copter.parm's FENCE_RADIUS 150
    // aside: the firmware's default is 300).
    let both = [
        ("MAV_GCS_SYSID", 255.0, I16),
        ("FS_GCS_ENABLE", 0.0, I8),
        ("FS_GCS_TIMEOUT", 5.0, R),
        ("FENCE_ENABLE", 0.0, I8),
        ("FENCE_ACTION", 1.0, I8),
        ("FENCE_RADIUS", 300.0, R),
        ("FENCE_MARGIN", 2.0, R),
        ("FENCE_ALT_MAX", 100.0, R),
    ];
    let copter_only = [
        ("FS_OPTIONS", 16.0, I32),
        ("FENCE_TYPE", 7.0, I8),
        ("PILOT_SPEED_UP", 250.0, I16),
        ("PILOT_SPEED_DN", 0.0, I16),
        ("GUID_TIMEOUT", 3.0, R),
        ("DISARM_DELAY", 10.0, I8),
        ("RTL_ALT", 1500.0, I32),
        ("LAND_SPEED", 50.0, I16),
        ("WPNAV_SPEED", 1000.0, R),
    ];
    let boat_only = [
        ("FS_OPTIONS", 0.0, I32),
        ("FENCE_TYPE", 6.0, I8),
        ("FS_ACTION", 2.0, I8),
        ("FS_TIMEOUT", 1.5, R),
        ("LOIT_RADIUS", 2.0, R),
    ];
    for (c, extra) in [(&mut copter, &copter_only[..]), (&mut boat, &boat_only[..])] {
        for &(name, value, kind) in both.iter().chain(extra) {
            assert_eq!(read_param(c, name).await, Some((value, kind)), "{name}");
        }
        // Old and unknown names stay unanswered; the copter has no Rover FS_ACTION.
        assert_eq!(read_param(c, "SYSID_MYGCS").await, None);
    }
    assert_eq!(read_param(&mut copter, "FS_ACTION").await, None);
    assert_eq!(read_param(&mut boat, "GUID_TIMEOUT").await, None);
    // A PARAM_SET is answered to every client of the vehicle, and kept.
    let mut other = Client::connect(plant.tcp_ports()[1], 2).await;
    copter
        .send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: 3.0,
            target_system: 2,
            target_component: 1,
            param_id: "FS_GCS_ENABLE".into(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT8,
        }))
        .await;
    let seen = other
        .wait_for(T, |m| match m {
            MavMessage::PARAM_VALUE(p) if p.param_id.to_str() == Ok("FS_GCS_ENABLE") => {
                Some(p.param_value)
            }
            _ => None,
        })
        .await;
    assert_eq!(seen, Some(3.0), "broadcast to the other client");
    advance_s(&plant, 5.0).await;
    assert_eq!(
        read_param(&mut other, "FS_GCS_ENABLE").await,
        Some((3.0, I8))
    );
    // A value that is not a number is ignored without an answer.
    copter
        .send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: f32::NAN,
            target_system: 2,
            target_component: 1,
            param_id: "FS_GCS_ENABLE".into(),
            param_type: MavParamType::MAV_PARAM_TYPE_INT8,
        }))
        .await;
    copter.sync().await;
    assert_eq!(
        read_param(&mut copter, "FS_GCS_ENABLE").await,
        Some((3.0, I8))
    );
    plant.shutdown().await;
}
