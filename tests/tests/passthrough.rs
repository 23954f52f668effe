//! GCS pass-through: a GCS connected to the bridge's `tcpin` GCS endpoint receives every
//! vehicle's traffic, and what it sends is routed to the vehicle it targets (here a
//! MAV_CMD_REQUEST_MESSAGE to boat 3, a read, answered by boat 3 through the bridge; what a
//! GCS may not send without `[gcs] command_sysids`: tests/tests/failsafes.rs).

use std::sync::Arc;
use std::time::Duration;

use bridge::link::codec::{encode, Decoder};
use bridge::service;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavResult};
use mavlink::{MavHeader, MavlinkVersion};
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gcs_sees_every_vehicle_and_reaches_the_one_it_targets() {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let gcs_port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.gcs.passthrough = vec![format!("tcpin://127.0.0.1:{gcs_port}").parse().unwrap()];
    tests::capture_logs();
    let running = service::start(cfg, Some(plant)).await.expect("service");
    let mut gcs = None;
    for _ in 0..50 {
        if let Ok(s) = TcpStream::connect(("127.0.0.1", gcs_port)).await {
            gcs = Some(s);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut gcs = gcs.expect("GCS endpoint up");
    let mut decoder = Decoder::new();
    let mut buf = vec![0u8; 8192];
    let mut heartbeats = std::collections::BTreeSet::new();
    let mut sent = false;
    let mut answered = false;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(15);
    while !(answered && heartbeats.len() == 5) {
        let n = tokio::time::timeout_at(deadline, gcs.read(&mut buf))
            .await
            .unwrap_or_else(|_| panic!("heartbeats from {heartbeats:?}, answered {answered}"))
            .expect("read");
        assert!(n > 0, "closed");
        decoder.push(&buf[..n]);
        while let Some(f) = decoder.next_frame() {
            match &f.message {
                Some(MavMessage::HEARTBEAT(_)) => {
                    heartbeats.insert(f.header.system_id);
                }
                Some(MavMessage::COMMAND_ACK(a))
                    if f.header.system_id == 3
                        && a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE
                        && a.target_system == 250 =>
                {
                    assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED);
                    answered = true;
                }
                _ => {}
            }
        }
        if !sent && heartbeats.contains(&3) {
            // From "our" GCS (sysid 250) to boat 3: send AUTOPILOT_VERSION once.
            let msg = bridge::mavmsg::request_message(3, 148);
            let header = MavHeader {
                system_id: 250,
                component_id: 190,
                sequence: 0,
            };
            gcs.write_all(&encode(MavlinkVersion::V2, header, &msg).unwrap())
                .await
                .unwrap();
            sent = true;
        }
    }
    running.shutdown().await;
    assert_eq!(
        heartbeats.into_iter().collect::<Vec<_>>(),
        vec![1, 2, 3, 4, 5]
    );
}
