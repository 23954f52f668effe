//! The plant as a ground station sees it, over real TCP sockets on 127.0.0.1: several
//! clients, clients coming and going, malformed bytes, command acknowledgements, MAVLink 1
//! peers, the real-time clock.

mod common;

use std::time::Duration;

use common::{advance_s, lockstep_plant, Client};
use mavlink::dialects::ardupilotmega::{
    CopterMode, MavCmd, MavMessage, MavModeFlag, MavResult, MavType, RoverMode, HEARTBEAT_DATA,
};
use mavlink::MavlinkVersion;
use sitl_plant::autopilot::{spawn_plant, PlantConfig};

const T: Duration = Duration::from_secs(3);
const SHORT: Duration = Duration::from_millis(300);

fn heartbeat(m: &MavMessage) -> Option<HEARTBEAT_DATA> {
    match m {
        MavMessage::HEARTBEAT(h) => Some(h.clone()),
        _ => None,
    }
}

#[tokio::test]
async fn several_clients_at_once_each_get_telemetry_and_only_their_own_acks() {
    let plant = lockstep_plant(2, true, 0.5).await;
    let ports = plant.tcp_ports().to_vec();
    assert_eq!(ports.len(), 3);
    let mut a = Client::connect(ports[0], 1).await;
    let mut b = Client::connect(ports[0], 1).await;
    let mut c = Client::connect(ports[0], 1).await;
    let mut copter = Client::connect(ports[2], 3).await;
    advance_s(&plant, 1.5).await;
    for cl in [&mut a, &mut b, &mut c] {
        let hb = cl.wait_for(T, heartbeat).await.expect("heartbeat");
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_SURFACE_BOAT);
        assert_eq!(hb.custom_mode, RoverMode::ROVER_MODE_MANUAL as u32);
    }
    let hb = copter
        .wait_for(T, heartbeat)
        .await
        .expect("copter heartbeat");
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.custom_mode, CopterMode::COPTER_MODE_STABILIZE as u32);
    // A's command is acknowledged to A only.
    b.drain(SHORT).await;
    c.drain(SHORT).await;
    let ack = a
        .command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack to A");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    for cl in [&mut b, &mut c] {
        let other_ack = cl
            .wait_for(SHORT, |m| {
                matches!(m, MavMessage::COMMAND_ACK(_)).then_some(())
            })
            .await;
        assert!(other_ack.is_none(), "B and C do not get A's ACK");
    }
    // ...but everybody sees the new mode.
    advance_s(&plant, 1.1).await;
    for cl in [&mut a, &mut b, &mut c] {
        let hb = cl
            .wait_for(T, |m| {
                heartbeat(m).filter(|h| h.custom_mode == RoverMode::ROVER_MODE_GUIDED as u32)
            })
            .await;
        assert!(hb.is_some(), "GUIDED seen by every client");
    }
    // Each system reports its own id.
    let r = copter.recv(T).await.expect("copter traffic");
    assert_eq!(r.header.system_id, 3);
    plant.shutdown().await;
}

#[tokio::test]
async fn a_client_that_disconnects_and_reconnects_is_served_again() {
    let plant = lockstep_plant(1, false, 0.5).await;
    let port = plant.tcp_ports()[0];
    let mut stayer = Client::connect(port, 1).await;
    for round in 0..5 {
        let mut c = Client::connect(port, 1).await;
        advance_s(&plant, 1.0).await;
        assert!(c.wait_for(T, heartbeat).await.is_some(), "round {round}");
        drop(c);
        advance_s(&plant, 0.5).await;
    }
    // Abrupt disconnects mid-frame too.
    let mut half = Client::connect(port, 1).await;
    half.send_raw(&[0xFD, 0x09, 0x00]).await;
    drop(half);
    advance_s(&plant, 1.0).await;
    let mut c = Client::connect(port, 1).await;
    let ack = c
        .command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [30.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack after reconnects");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    stayer.drain(SHORT).await;
    advance_s(&plant, 1.0).await;
    let n = {
        let mut n = 0;
        while let Some(r) = stayer.recv(SHORT).await {
            if matches!(r.message, MavMessage::ATTITUDE(_)) {
                n += 1;
            }
        }
        n
    };
    assert!(
        (9..=12).contains(&n),
        "the first client still streams at 10 Hz: {n}"
    );
    plant.shutdown().await;
}

#[tokio::test]
async fn malformed_bytes_do_not_stop_the_plant() {
    let plant = lockstep_plant(1, true, 0.5).await;
    let port = plant.tcp_ports()[0];
    let mut bad = Client::connect(port, 1).await;
    let mut good = Client::connect(port, 1).await;
    // Deterministic junk with plenty of start markers, a bogus-length v2 header, truncated
    // frames, an unknown message id with a valid-looking header.
    let mut x: u32 = 0x1234_5678;
    let mut junk = Vec::new();
    for i in 0..4000 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let byte = match i % 97 {
            0 => 0xFD,
            1 => 0xFE,
            _ => (x & 0xFF) as u8,
        };
        junk.push(byte);
    }
    junk.extend_from_slice(&[0xFD, 0xFF, 0x00, 0x00, 0x01, 0xFF, 0xBE, 0xEF, 0xBE, 0xEF]);
    bad.send_raw(&junk).await;
    advance_s(&plant, 0.2).await;
    // The same connection still works: resend until the parser has resynchronised.
    let mut ok = false;
    for _ in 0..10 {
        if let Some(ack) = bad.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7]).await {
            assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
            ok = true;
            break;
        }
    }
    assert!(ok, "commands are served after garbage on the same socket");
    // And the other client never noticed.
    let ack = good
        .command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7])
        .await
        .expect("other client served");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    advance_s(&plant, 1.0).await;
    assert!(good.wait_for(T, heartbeat).await.is_some());
    plant.shutdown().await;
}

#[tokio::test]
async fn every_command_is_acknowledged_with_an_honest_result() {
    let plant = lockstep_plant(1, true, 2.0).await;
    let ports = plant.tcp_ports().to_vec();
    let mut boat = Client::connect(ports[0], 1).await;
    let mut copter = Client::connect(ports[1], 2).await;
    use MavCmd::*;
    use MavResult::*;
    // Not ready yet: arming refused with ArduPilot's reason; GUIDED taken while disarmed
    // (ArduPilot checks a mode's needs only when armed).
    let (ack, texts) = boat
        .command_with_text(
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
    assert_eq!(ack.expect("ack").result, MAV_RESULT_FAILED);
    assert!(
        texts.iter().any(|t| t.starts_with("Arm: AHRS")),
        "{texts:?}"
    );
    let ack = copter
        .command(MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await;
    assert_eq!(ack.expect("ack").result, MAV_RESULT_ACCEPTED);
    // Unsupported commands say so.
    let (ack, texts) = boat
        .command_with_text(MAV_CMD_DO_SET_SERVO, [1.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await;
    assert_eq!(ack.expect("ack").result, MAV_RESULT_UNSUPPORTED);
    assert!(texts.iter().any(|t| t.contains("Unsupported")), "{texts:?}");
    let ack = boat
        .command(MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0])
        .await
        .expect("ack");
    assert_eq!(
        ack.result, MAV_RESULT_UNSUPPORTED,
        "a boat does not take off"
    );
    let ack = copter
        .command(MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0])
        .await
        .expect("ack");
    assert_eq!(
        ack.result, MAV_RESULT_FAILED,
        "disarmed copter refuses takeoff"
    );
    let ack = boat
        .command(
            MAV_CMD_SET_MESSAGE_INTERVAL,
            [9999.0, 1e5, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack");
    assert_eq!(ack.result, MAV_RESULT_DENIED, "a message it cannot stream");
    let ack = boat
        .command(MAV_CMD_DO_SET_MODE, [1.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await
        .expect("ack");
    assert_eq!(ack.result, MAV_RESULT_FAILED, "unknown mode");
    // Ready: the same commands succeed, and the heartbeat confirms.
    advance_s(&plant, 2.5).await;
    let ack = boat
        .command(MAV_CMD_DO_SET_MODE, [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await
        .expect("ack");
    assert_eq!(ack.result, MAV_RESULT_ACCEPTED);
    let ack = boat
        .command(
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack");
    assert_eq!(ack.result, MAV_RESULT_ACCEPTED);
    boat.drain(SHORT).await;
    advance_s(&plant, 1.1).await;
    let hb = boat.wait_for(T, heartbeat).await.expect("heartbeat");
    assert_eq!(hb.custom_mode, RoverMode::ROVER_MODE_GUIDED as u32);
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    // SET_MODE (the message) is acknowledged as DO_SET_MODE too.
    #[allow(deprecated)]
    let set_mode = MavMessage::SET_MODE(mavlink::dialects::ardupilotmega::SET_MODE_DATA {
        custom_mode: RoverMode::ROVER_MODE_HOLD as u32,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    boat.send(&set_mode).await;
    let ack = boat
        .wait_for(T, |m| match m {
            MavMessage::COMMAND_ACK(a) => Some(a.clone()),
            _ => None,
        })
        .await
        .expect("SET_MODE ack");
    assert_eq!(
        (ack.command, ack.result),
        (MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED)
    );
    // Requested messages arrive after their ACK.
    let ack = boat
        .command(
            MAV_CMD_REQUEST_MESSAGE,
            [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await
        .expect("ack");
    assert_eq!(ack.result, MAV_RESULT_ACCEPTED);
    let home = boat
        .wait_for(T, |m| {
            matches!(m, MavMessage::HOME_POSITION(_)).then_some(())
        })
        .await;
    assert!(home.is_some());
    // Copter: GUIDED, arm, takeoff accepted.
    for (cmd, p, want) in [
        (
            MAV_CMD_DO_SET_MODE,
            [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MAV_RESULT_ACCEPTED,
        ),
        (
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            MAV_RESULT_ACCEPTED,
        ),
        (
            MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0],
            MAV_RESULT_ACCEPTED,
        ),
    ] {
        let ack = copter.command(cmd, p).await.expect("copter ack");
        assert_eq!(ack.result, want, "{cmd:?}");
    }
    advance_s(&plant, 1.0).await;
    let (ack, texts) = copter
        .command_with_text(
            MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
    assert_eq!(
        ack.expect("ack").result,
        MAV_RESULT_FAILED,
        "no disarm in flight"
    );
    assert!(texts.iter().any(|t| t.contains("flying")), "{texts:?}");
    plant.shutdown().await;
}

#[tokio::test]
async fn a_mavlink1_client_is_answered_in_mavlink1() {
    let plant = lockstep_plant(1, false, 0.5).await;
    let port = plant.tcp_ports()[0];
    let mut c = Client::connect_with(port, 1, MavlinkVersion::V1).await;
    let ack = c
        .command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7])
        .await
        .expect("v1 command acknowledged");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    advance_s(&plant, 1.0).await;
    let r = c.recv(T).await.expect("traffic");
    assert_eq!(r.version, MavlinkVersion::V1);
    plant.shutdown().await;
}

#[tokio::test]
async fn real_time_clock_follows_speedup() {
    let cfg = PlantConfig {
        usvs: 1,
        uav: false,
        base_port: 0,
        speedup: 5.0,
        ..PlantConfig::default()
    };
    let plant = spawn_plant(cfg).await.expect("plant");
    let t0 = plant.with_plant(|p| p.time()).await.expect("time");
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let t1 = plant.with_plant(|p| p.time()).await.expect("time");
    let rate = (t1 - t0) / 1.0;
    assert!(
        (3.0..=5.5).contains(&rate),
        "simulated s per wall s: {rate}"
    );
    assert!(plant.advance(1).await.is_err(), "advance is lock-step only");
    plant.shutdown().await;
}

#[tokio::test]
async fn wait_for_client_holds_time_until_the_first_client() {
    let cfg = PlantConfig {
        usvs: 1,
        uav: false,
        base_port: 0,
        wait_for_client: true,
        speedup: 5.0,
        ..PlantConfig::default()
    };
    let plant = spawn_plant(cfg).await.expect("plant");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(plant.time().await.expect("time"), 0.0, "stands still");
    let _c = Client::connect(plant.tcp_ports()[0], 1).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(
        plant.time().await.expect("time") > 0.5,
        "runs once a client is there"
    );
    plant.shutdown().await;
}

#[tokio::test]
async fn base_port_gives_sitl_style_ports() {
    // Find a free block: bind, read the port, release it; retry a few times on collisions.
    for attempt in 0..5 {
        let probe = std::net::TcpListener::bind("127.0.0.1:0").expect("probe");
        let base = probe.local_addr().expect("addr").port();
        drop(probe);
        if base > 65000 {
            continue;
        }
        let cfg = PlantConfig {
            usvs: 2,
            uav: true,
            base_port: base,
            lockstep: true,
            ..PlantConfig::default()
        };
        match spawn_plant(cfg).await {
            Ok(plant) => {
                assert_eq!(plant.tcp_ports(), &[base, base + 10, base + 20]);
                plant.shutdown().await;
                return;
            }
            Err(e) => eprintln!("attempt {attempt}: {e}"),
        }
    }
    panic!("no free port block found");
}

#[tokio::test]
async fn control_socket_drives_lockstep_and_injects_faults() {
    use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
    let cfg = PlantConfig {
        usvs: 1,
        uav: true,
        base_port: 0,
        lockstep: true,
        control_port: Some(0),
        ..PlantConfig::default()
    };
    let plant = spawn_plant(cfg).await.expect("plant");
    let addr = plant.control_addr().expect("control socket");
    let stream = tokio::net::TcpStream::connect(addr).await.expect("connect");
    let (rd, mut wr) = stream.into_split();
    let mut lines = BufReader::new(rd).lines();
    wr.write_all(b"{\"cmd\":\"advance\",\"steps\":200}\n")
        .await
        .expect("write");
    let line = tokio::time::timeout(T, lines.next_line())
        .await
        .expect("reply in time")
        .expect("read")
        .expect("line");
    let v: serde_json::Value = serde_json::from_str(&line).expect("json");
    assert_eq!(v["ok"], true, "{line}");
    assert!((v["t"].as_f64().expect("t") - 1.0).abs() < 1e-9);
    assert_eq!(v["vehicles"].as_array().expect("vehicles").len(), 2);
    for req in [
        r#"{"cmd":"set_uav_faults","faults":{"efficiency":{"value":[1,1,0.7],"onset_s":0.0},"bias":{"value":[0,0,0],"onset_s":0.0}}}"#,
        r#"{"cmd":"set_usv_faults","index":0,"faults":{"efficiency":{"value":[0.5,1,1],"onset_s":2.0}}}"#,
        r#"{"cmd":"set_environment","environment":{"current":{"constant":[0.1,-0.05]}}}"#,
        r#"{"cmd":"set_usv_faults","index":7,"faults":{"efficiency":{"value":[0.5,1,1],"onset_s":2.0}}}"#,
        r#"not json"#,
    ] {
        wr.write_all(req.as_bytes()).await.expect("write");
        wr.write_all(b"\n").await.expect("write");
        let line = tokio::time::timeout(T, lines.next_line())
            .await
            .expect("reply in time")
            .expect("read")
            .expect("line");
        let v: serde_json::Value = serde_json::from_str(&line).expect("json");
        let should_fail = req.contains("\"index\":7") || req == "not json";
        assert_eq!(v["ok"], !should_fail, "{req} -> {line}");
    }
    let (rho, eff, current) = plant
        .with_plant(|p| {
            (
                p.world.uav.as_ref().map(|u| u.faults.rho_at(p.world.t)),
                p.world.usvs[0].faults.efficiency.value,
                p.world.env.current_at(0.0),
            )
        })
        .await
        .expect("state");
    assert_eq!(rho, Some(nalgebra::Vector3::new(1.0, 1.0, 0.7)));
    assert_eq!(eff, nalgebra::Vector3::new(0.5, 1.0, 1.0));
    assert_eq!(current, nalgebra::Vector2::new(0.1, -0.05));
    plant.shutdown().await;
}

#[tokio::test]
async fn global_minus_local_position_is_the_gps_origin() {
    let plant = lockstep_plant(2, false, 0.5).await;
    let mut c = Client::connect(plant.tcp_ports()[1], 2).await;
    advance_s(&plant, 1.0).await;
    c.drain(SHORT).await;
    // Ask for all three, then collect (a command wait would skip earlier replies).
    for id in [32.0, 33.0, 49.0] {
        c.send(&MavMessage::COMMAND_LONG(
            mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA {
                param1: id,
                command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
                target_system: 2,
                target_component: 1,
                ..Default::default()
            },
        ))
        .await;
    }
    let (mut local, mut global, mut origin) = (None, None, None);
    for _ in 0..50 {
        let Some(r) = c.recv(SHORT).await else { break };
        match r.message {
            MavMessage::LOCAL_POSITION_NED(l) => local = Some(l),
            MavMessage::GLOBAL_POSITION_INT(g) => global = Some(g),
            MavMessage::GPS_GLOBAL_ORIGIN(o) => origin = Some(o),
            _ => {}
        }
    }
    let (l, g, o) = (
        local.expect("LOCAL_POSITION_NED"),
        global.expect("GLOBAL_POSITION_INT"),
        origin.expect("GPS_GLOBAL_ORIGIN"),
    );
    // Boat 1 starts at (1, 1): with EKF origins its local position reads about zero...
    assert!(l.x.abs() < 0.05 && l.y.abs() < 0.05, "{l:?}");
    // ...and global - local = origin, to about 1 cm.
    // (North and east only: NED and the plant's world axes share them.)
    let geo = ardupilot::GeoPlane::new(Default::default());
    let gw = geo.global_int_to_ned(&ardupilot::GlobalInt {
        lat: g.lat,
        lon: g.lon,
        alt_mm: g.alt,
    });
    let ow = geo.global_int_to_ned(&ardupilot::GlobalInt {
        lat: o.latitude,
        lon: o.longitude,
        alt_mm: o.altitude,
    });
    let d = gw - ow;
    assert!((d.x - f64::from(l.x)).abs() < 0.02 && (d.y - f64::from(l.y)).abs() < 0.02);
    assert!(
        (ow.x - 1.0).abs() < 0.02 && (ow.y - 1.0).abs() < 0.02,
        "origin {ow}"
    );
    plant.shutdown().await;
}

#[tokio::test]
async fn udp_output_sends_telemetry_and_takes_commands_back() {
    let gcs = tokio::net::UdpSocket::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let cfg = PlantConfig {
        usvs: 1,
        uav: false,
        base_port: 0,
        lockstep: true,
        udp_out: Some(gcs.local_addr().expect("addr")),
        ..PlantConfig::default()
    };
    let plant = spawn_plant(cfg).await.expect("plant");
    advance_s(&plant, 1.5).await;
    let mut buf = vec![0u8; 65536];
    let mut got_heartbeat = false;
    let mut from = None;
    for _ in 0..50 {
        let Ok(Ok((n, peer))) = tokio::time::timeout(T, gcs.recv_from(&mut buf)).await else {
            break;
        };
        from = Some(peer);
        let msgs = sitl_plant::autopilot::link::decode_datagram(&buf[..n], None);
        if msgs.iter().any(|r| heartbeat(&r.message).is_some()) {
            got_heartbeat = true;
            break;
        }
    }
    assert!(got_heartbeat, "heartbeat over UDP");
    let peer = from.expect("peer");
    assert_eq!(Some(peer), plant.udp_local_addrs().first().copied());
    // A command sent back to the plant's UDP socket is acknowledged there.
    let msg = MavMessage::COMMAND_LONG(mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA {
        command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let header = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut frame = Vec::new();
    mavlink::write_versioned_msg(&mut frame, MavlinkVersion::V2, header, &msg).expect("encode");
    gcs.send_to(&frame, peer).await.expect("send");
    let mut acked = false;
    for _ in 0..50 {
        let Ok(Ok((n, _))) = tokio::time::timeout(T, gcs.recv_from(&mut buf)).await else {
            break;
        };
        let msgs = sitl_plant::autopilot::link::decode_datagram(&buf[..n], None);
        if msgs
            .iter()
            .any(|r| matches!(&r.message, MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_ACCEPTED))
        {
            acked = true;
            break;
        }
    }
    assert!(acked, "COMMAND_ACK over UDP");
    plant.shutdown().await;
}
