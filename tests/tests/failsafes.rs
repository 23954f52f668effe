//! Failsafes and outside commands, against the plant over real sockets:
//!
//! * A read-only pass-through GCS (not in `[gcs] command_sysids`): its DISARM, DO_SET_MODE,
//!   NAV_LAND and SET_MODE are refused (COMMAND_ACK DENIED for the commands, counted), none
//!   obeyed, the mission still running, its parameter read still answered. The GCS allowed
//!   to command: its DO_SET_MODE is forwarded and obeyed, and the mission holds at once
//!   naming the vehicle, which the hold leaves to it.
//! * A DISARM sent straight to a plant port (from outside the bridge): the mission holds
//!   naming the vehicle, at the vehicle's next HEARTBEAT.
//! * The copter's efficiency fault 0.01: the guard holds the mission with an alarm naming
//!   the copter and the bound; the copter ends landed or holding within 10 m of where it was,
//!   never above the ceiling (the plant's truth, sampled).
//! * Stop, then Start while the copter still lands: the start picks the copter up (no
//!   takeoff refused "already flying") and the formation flies again.

use std::sync::Arc;
use std::time::Duration;

use bridge::link::codec::{encode, Decoder};
use bridge::model::{MissionState, Request, SimFaults, SimRequest};
use bridge::service::BridgeHandle;
#[allow(deprecated)] // SET_MODE: superseded, still sent by GCSs
use mavlink::dialects::ardupilotmega::SET_MODE_DATA;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavModeFlag, MavResult};
use mavlink::{MavConnection, MavHeader, MavlinkVersion};
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission, wait_state, wait_status};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio::time::Instant;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

fn frame(sysid: u8, msg: &MavMessage) -> Vec<u8> {
    let header = MavHeader {
        system_id: sysid.into(),
        component_id: 190,
        sequence: 0,
    };
    encode(MavlinkVersion::V2, header, msg).expect("encode")
}

fn set_mode(target: u8, mode: f32) -> MavMessage {
    bridge::mavmsg::command_long(
        target,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, mode, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

fn disarm(target: u8) -> MavMessage {
    bridge::mavmsg::command_long(target, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7])
}

/// The mode and armed flag of vehicle `sysid` in the status.
fn vehicle(h: &BridgeHandle, sysid: u8) -> (String, bool) {
    let s = h.status.borrow().clone();
    let v = s
        .vehicles
        .iter()
        .find(|v| v.sysid == sysid)
        .expect("vehicle");
    (v.mode.clone(), v.armed)
}

/// Waits for the hold; returns the time it took from `from`, its reason, and checks that
/// an alarm with one of `alarms` was raised.
async fn held(h: &BridgeHandle, from: Instant, alarms: &[&str]) -> (Duration, String) {
    let s = wait_state(h, MissionState::Holding, Duration::from_secs(10))
        .await
        .unwrap_or_else(|s| panic!("not holding: {:?} {:?}", s.state, s.reason));
    let took = from.elapsed();
    let why = s.reason.clone().unwrap_or_default();
    let raised = tests::alarm_ids(h);
    assert!(
        raised.iter().any(|a| alarms.contains(&a.as_str())),
        "alarms {raised:?}, wanted one of {alarms:?}; reason {why}"
    );
    (took, why)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_read_only_gcs_is_refused_and_a_commanding_one_holds_the_mission() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let gcs_port = free_port();
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.gcs.passthrough = vec![format!("tcpin://127.0.0.1:{gcs_port}").parse().unwrap()];
    cfg.gcs.command_sysids = vec![250];
    let running = start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    let mut gcs = None;
    for _ in 0..50 {
        if let Ok(s) = TcpStream::connect(("127.0.0.1", gcs_port)).await {
            gcs = Some(s);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let (mut rd, mut wr) = gcs.expect("GCS endpoint up").into_split();
    let (tx, mut rx) = mpsc::unbounded_channel::<(u8, MavMessage)>();
    let reader = tokio::spawn(async move {
        let mut decoder = Decoder::new();
        let mut buf = vec![0u8; 8192];
        while let Ok(n) = rd.read(&mut buf).await {
            if n == 0 {
                break;
            }
            decoder.push(&buf[..n]);
            while let Some(f) = decoder.next_frame() {
                if let Some(m) = f.message {
                    let _ = tx.send((f.header.system_id as u8, m));
                }
            }
        }
    });

    // The stranger (sysid 200): disarm boat 3, boat 4 to HOLD (a command and SET_MODE),
    // land the copter; and a parameter read, which must be answered.
    #[allow(deprecated)] // SET_MODE: superseded, still sent by GCSs
    let set_mode_msg = MavMessage::SET_MODE(SET_MODE_DATA {
        custom_mode: 4,
        target_system: 4,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    let writes = [
        disarm(3),
        set_mode(4, 4.0),
        bridge::mavmsg::command_long(5, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]),
        set_mode_msg,
    ];
    for m in &writes {
        wr.write_all(&frame(200, m)).await.expect("write");
    }
    let read = bridge::mavmsg::param_request_read(3, "WP_SPEED");
    wr.write_all(&frame(200, &read)).await.expect("write");
    let mut denied = std::collections::BTreeSet::new();
    let mut param_answered = false;
    let deadline = Instant::now() + Duration::from_secs(3);
    while let Ok(Some((from, m))) = tokio::time::timeout_at(deadline, rx.recv()).await {
        match m {
            MavMessage::COMMAND_ACK(a) if a.target_system == 200 => {
                assert_eq!(a.result, MavResult::MAV_RESULT_DENIED, "{a:?} from {from}");
                denied.insert((from, format!("{:?}", a.command)));
            }
            MavMessage::PARAM_VALUE(p) if from == 3 => {
                param_answered |= p.param_id.to_str().is_ok_and(|s| s == "WP_SPEED");
            }
            _ => {}
        }
    }
    let s = h.status.borrow().clone();
    assert_eq!(
        s.state,
        MissionState::Running,
        "reason {:?}: a read-only GCS's command was obeyed",
        s.reason
    );
    assert_eq!(vehicle(&h, 3), ("GUIDED".into(), true), "boat 3");
    assert_eq!(vehicle(&h, 4), ("GUIDED".into(), true), "boat 4");
    assert_eq!(vehicle(&h, 5), ("GUIDED".into(), true), "copter");
    assert_eq!(denied.len(), 3, "COMMAND_ACK DENIED for {denied:?}");
    assert!(s.gcs_refused >= 4, "refused {}", s.gcs_refused);
    assert!(param_answered, "the parameter read was not answered");
    println!(
        "read-only GCS: {} frames refused, denied {denied:?}, parameter read answered",
        s.gcs_refused
    );

    // The GCS allowed to command (sysid 250): boat 4 to HOLD, forwarded, and the mission
    // holds naming boat 4.
    let t0 = Instant::now();
    wr.write_all(&frame(250, &set_mode(4, 4.0)))
        .await
        .expect("write");
    let (took, why) = held(&h, t0, &["vehicle.4.outside"]).await;
    assert!(why.contains("vehicle 4"), "{why}");
    println!("commanding GCS: held after {took:?}: {why}");
    assert!(took < Duration::from_secs(1), "held after {took:?}");
    // Obeyed, and left to the GCS: boat 4 stays in HOLD while the others hold in LOITER.
    let s = wait_status(&h, Duration::from_secs(5), |s| {
        s.vehicles.iter().any(|v| v.sysid == 4 && v.mode == "HOLD") && s.pending.is_empty()
    })
    .await
    .unwrap_or_else(|s| panic!("boat 4 not in HOLD: {:#?}", s.vehicles));
    for v in s.vehicles.iter().filter(|v| v.sysid < 4) {
        assert_eq!(v.mode, "LOITER", "boat {}", v.sysid);
    }
    reader.abort();
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_disarm_straight_to_a_plant_port_holds_naming_the_vehicle() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let ports = plant.tcp_ports().to_vec();
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, &ports);
    let running = start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(1)).await;
    let port = ports[2];
    let t0 = Instant::now();
    tokio::task::spawn_blocking(move || {
        let conn = mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}"))
            .expect("second ground station");
        let header = MavHeader {
            system_id: 200,
            component_id: 190,
            sequence: 0,
        };
        conn.send(&header, &disarm(3)).expect("send");
    })
    .await
    .expect("send");
    let (took, why) = held(&h, t0, &["vehicle.3.disarmed"]).await;
    assert!(why.contains("vehicle 3"), "{why}");
    println!("DISARM on the plant port: held after {took:?}: {why}");
    // The disarm shows in the next HEARTBEAT (1 Hz), read at the next housekeeping (10 Hz):
    // at most one heartbeat period and a housekeeping tick after the plant obeyed.
    assert!(took < Duration::from_millis(1500), "held after {took:?}");
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_efficiency_fault_holds_the_copter_inside_its_envelope() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    let ceiling = cfg.geofence.ceiling_m;
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(2)).await;
    h.sim_request(SimRequest::Faults(SimFaults {
        uav_efficiency: Some([0.01, 0.01, 0.01]),
        ..SimFaults::default()
    }))
    .await
    .expect("fault");
    // The copter's truth at 10 Hz for 20 s: the highest it went, and where it ends.
    let track = tests::copter::follow(&h, &plant, Duration::from_secs(20)).await;
    let s = h.status.borrow().clone();
    let why = s.reason.clone().unwrap_or_default();
    let raised = tests::alarm_ids(&h);
    let (before, last, top, away) = (track.first, track.last, track.top_m, track.moved_m());
    println!(
        "efficiency 0.01: held after {:?} ({why}); alarms {raised:?}; copter from \
         {before:.2?} to {last:.2?}: {away:.2} m away, top {top:.2} m (ceiling {ceiling} m)",
        track.held_after
    );
    assert_eq!(s.state, MissionState::Holding, "{why}");
    assert!(why.contains("vehicle 5"), "{why}");
    assert!(
        raised.iter().any(|a| a.starts_with("vehicle.5.")),
        "alarms {raised:?}"
    );
    assert!(
        track.settled,
        "the copter neither landed nor held still: {last:?}"
    );
    assert!(away < 10.0, "{away:.2} m from where it was");
    assert!(top < ceiling, "up to {top:.2} m, ceiling {ceiling} m");
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_start_while_the_stop_still_lands_the_copter_picks_it_up() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    let altitude = cfg.formation.altitude;
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(1)).await;
    h.request(Request::Stop).await.expect("stop");
    tokio::time::sleep(Duration::from_secs(3)).await;
    let (mode, armed) = vehicle(&h, 5);
    let up = tests::copter::truth(&plant).await.expect("copter")[2];
    println!("3 s after the stop: copter {mode}, armed {armed}, at {up:.2} m");
    assert!(
        armed && up > 0.3,
        "the copter already landed ({up:.2} m): nothing to pick up"
    );
    h.request(Request::Start).await.expect("start");
    let s = wait_state(&h, MissionState::Running, Duration::from_secs(20))
        .await
        .unwrap_or_else(|s| panic!("not running: {:?} {:?} {:?}", s.state, s.reason, s.pending));
    println!("running again: {:?}", s.reason);
    // The formation flies again: the copter climbs back to the formation altitude under the
    // law, and the mission keeps running.
    let s = wait_status(&h, Duration::from_secs(20), |s| {
        s.state != MissionState::Running
            || s.vehicles.iter().any(|v| {
                v.sysid == 5
                    && v.position_ned
                        .is_some_and(|p| (-p[2] - altitude).abs() < 0.5)
            })
    })
    .await
    .unwrap_or_else(|s| panic!("the copter did not climb back: {:#?}", s.vehicles));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    running.shutdown().await;
}
