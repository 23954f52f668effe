//! A vehicle that leaves its prepared state holds the mission, and the stop leaves every
//! vehicle safe: against the plant (ArduPilot's double) over real sockets.
//!
//! The plant runs as ArduPilot does on the wire: zero positions before its fix, the start-up
//! mode undoing an early GUIDED, Rover's 50 Hz loop refusing streams above 40 Hz; no
//! configured origin (the bridge takes the first EKF origin). The mission must still run
//! with the copter really at its altitude, at the control rate, without a pause.
//!
//! * A second ground station on boat 3's port switches it to HOLD mid-mission: the bridge
//!   holds with the reason and the alarm `vehicle.3.mode`, which stays until the next start.
//!   Resumed at once (before the hold's own steps ran), the copter holds where it is until
//!   the law takes it again.
//! * The same with the copter disarmed by force: `vehicle.5.disarmed` (or `landed`, whichever
//!   it reports first).
//! * Stop: boats HOLD and are disarmed once slow, the copter lands and disarms itself; a
//!   second stop (from stopped) is accepted and changes nothing.

use std::sync::Arc;
use std::time::Duration;

use bridge::model::{MissionState, Request};
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage};
use mavlink::{MavConnection, MavHeader};
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission, wait_state};

/// A COMMAND_LONG from another ground station (sysid 200) on `port`, sent three times.
fn send_command(port: u16, target: u8, command: MavCmd, p: [f32; 7]) {
    let conn =
        mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}")).expect("second client");
    let header = MavHeader {
        system_id: 200,
        component_id: 190,
        sequence: 0,
    };
    let msg = bridge::mavmsg::command_long(target, command, p);
    for _ in 0..3 {
        conn.send(&header, &msg).expect("send");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Waits for the hold; its reason must be one of `reasons` and its alarm the matching one
/// of `alarms`.
async fn holds_with_alarm(h: &bridge::service::BridgeHandle, alarms: &[&str], reasons: &[&str]) {
    let s = wait_state(h, MissionState::Holding, Duration::from_secs(5))
        .await
        .unwrap_or_else(|s| panic!("not holding: {:?} {:?}", s.state, s.reason));
    let why = s.reason.clone().unwrap_or_default();
    let k = reasons
        .iter()
        .position(|r| why.contains(r))
        .unwrap_or_else(|| panic!("reason: {why}"));
    let raised = tests::alarm_ids(h);
    assert!(raised.iter().any(|a| a == alarms[k]), "alarms {raised:?}");
    println!("held: {why}; alarms {raised:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn leaving_guided_or_disarming_holds_and_the_stop_leaves_every_vehicle_safe() {
    let pc = sitl_plant::autopilot::PlantConfig {
        rover_sched_loop_rate: 50,
        ..plant_config()
    };
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let ports = plant.tcp_ports().to_vec();
    let mut cfg = bridge_config(&pc, None);
    cfg.origin = None;
    cfg.streams.position_hz = 50.0;
    cfg.vehicles = bridge::service::plant_vehicles(&pc, &ports);
    let altitude = cfg.formation.altitude;
    let running = start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    let copter_at = |s: &bridge::model::Status| {
        s.vehicles
            .iter()
            .find(|v| v.sysid == 5)
            .and_then(|v| v.position_ned)
            .expect("copter position")
    };
    // Running means climbed: the copter is at its altitude (its own height), not where a
    // wrong origin would put it.
    let s = h.status.borrow().clone();
    let up = -copter_at(&s)[2];
    assert!(
        (up - altitude).abs() < 0.6,
        "copter at {up:.2} m when running, formation altitude {altitude} m"
    );
    for v in &s.vehicles {
        let p = v.position_ned.expect("position");
        assert!(
            p[0].hypot(p[1]) < 20.0,
            "vehicle {} at {p:?}: not near the first EKF origin",
            v.sysid
        );
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    let s = h.status.borrow().clone();
    assert!(s.paused.is_none(), "paused: {:?}", s.paused);
    assert!(
        s.control_rate_hz > 45.0,
        "control at {:.1} Hz with the boats' streams negotiated down to 40 Hz",
        s.control_rate_hz
    );
    println!(
        "running: copter at {up:.2} m, control {:.1} Hz",
        s.control_rate_hz
    );

    // Boat 3 to HOLD (Rover mode 4) from another ground station.
    let port = ports[2];
    tokio::task::spawn_blocking(move || {
        send_command(
            port,
            3,
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    })
    .await
    .expect("send");
    holds_with_alarm(
        &h,
        &["vehicle.3.mode"],
        &["vehicle 3: left GUIDED for HOLD"],
    )
    .await;
    let held_at = copter_at(&h.status.borrow());

    // Resume at once, before the hold's own steps ran: prepared again, the alarm stays until
    // the next start. The copter holds where it was meanwhile (the law's last command must
    // not fly on for the firmware's 3 s).
    h.request(Request::Resume).await.expect("resume");
    let s = wait_state(&h, MissionState::Running, Duration::from_secs(20))
        .await
        .unwrap_or_else(|s| panic!("not running: {:?} {:?}", s.state, s.reason));
    let resumed_at = copter_at(&s);
    let moved = (resumed_at[0] - held_at[0]).hypot(resumed_at[1] - held_at[1]);
    let sank = resumed_at[2] - held_at[2];
    println!("copter from the hold to the resume: {moved:.2} m across, {sank:.2} m down");
    // Flying on the law's last attitude it went 3.4-14.0 m and sank up to 2.5 m in these 2 s
    // (docs/reliability.md); held, 0.0-0.6 m and 0.01 m.
    assert!(
        moved < 1.5 && sank.abs() < 0.5,
        "the copter moved {moved:.2} m and sank {sank:.2} m between the hold and the resume"
    );
    tokio::time::sleep(Duration::from_secs(1)).await;

    // The copter disarmed by force (21196) in flight.
    let port = ports[4];
    tokio::task::spawn_blocking(move || {
        send_command(
            port,
            5,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    })
    .await
    .expect("send");
    // Whichever the copter reports first: its disarmed HEARTBEAT or EXTENDED_SYS_STATE on
    // the ground.
    holds_with_alarm(
        &h,
        &["vehicle.5.disarmed", "vehicle.5.landed"],
        &["vehicle 5: disarmed", "vehicle 5: landed"],
    )
    .await;

    // Stop: every armed vehicle to its safe state.
    let s = tests::stop_until_disarmed(&h, Duration::from_secs(60)).await;
    for v in s.vehicles.iter().filter(|v| v.sysid <= 4) {
        assert_eq!(v.mode, "HOLD", "boat {}", v.sysid);
    }
    // Stop again, from stopped: accepted, nothing pending, nothing changes.
    h.request(Request::Stop).await.expect("a second stop");
    let again = h.status.borrow().clone();
    assert_eq!(again.state, MissionState::Stopped);
    assert!(again.pending.is_empty(), "{:?}", again.pending);
    running.shutdown().await;
}
