//! The plant as a ground station sees it, over real TCP sockets on 127.0.0.1: several
//! clients, clients coming and going, malformed bytes, command acknowledgements, MAVLink 1
//! peers, the real-time clock.

mod common;

use std::time::Duration;

use common::{advance_s, lockstep_plant, Client};
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavModeFlag, MavResult, MavType, HEARTBEAT_DATA,
};
use mavlink::MavlinkVersion;
use sitl_plant::autopilot::{copter_mode, rover_mode, spawn_plant, PlantConfig};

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
        assert_eq!(hb.custom_mode, rover_mode::MANUAL);
    }
    let hb = copter
        .wait_for(T, heartbeat)
        .await
        .expect("copter heartbeat");
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.custom_mode, copter_mode::STABILIZE);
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
                heartbeat(m).filter(|h| h.custom_mode == rover_mode::GUIDED)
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
    // Not ready yet: arming and GUIDED refused, with reasons.
    let (ack, texts) = boat
        .command_with_text(
            MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await;
    assert_eq!(ack.expect("ack").result, MAV_RESULT_FAILED);
    assert!(texts.iter().any(|t| t.contains("PreArm")), "{texts:?}");
    let (ack, texts) = copter
        .command_with_text(MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        .await;
    assert_eq!(ack.expect("ack").result, MAV_RESULT_FAILED);
    assert!(
        texts.iter().any(|t| t.contains("requires position")),
        "{texts:?}"
    );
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
    assert_eq!(ack.result, MAV_RESULT_FAILED, "a message it cannot stream");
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
    assert_eq!(hb.custom_mode, rover_mode::GUIDED);
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    // SET_MODE (the message) is acknowledged as DO_SET_MODE too.
    #[allow(deprecated)]
    let set_mode = MavMessage::SET_MODE(mavlink::dialects::ardupilotmega::SET_MODE_DATA {
        custom_mode: rover_mode::HOLD,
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
        (4.0..=5.5).contains(&rate),
        "simulated s per wall s: {rate}"
    );
    assert!(plant.advance(1).await.is_err(), "advance is lock-step only");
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
