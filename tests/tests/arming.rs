//! A vehicle that refuses to arm (a fake autopilot whose pre-arm checks fail, with a
//! STATUSTEXT reason, like ArduPilot) yields a clear failure within the arming time-out:
//! the mission goes to `stopped` with the autopilot's reason, never hangs in `preparing`.

use std::time::Duration;

use bridge::config::{Config, VehicleConfig};
use bridge::geo::Geo;
use bridge::link::Endpoint;
use bridge::model::{MissionState, Request, VehicleKind};
use bridge::service;
use tests::fake::{FakeBoat, REFUSAL};
use tests::{wait_state, wait_status};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_that_refuses_to_arm_stops_the_mission_with_the_reason() {
    let (lat, lon, alt) = (-353_632_610, 1_491_652_300, 584_000);
    let fake = FakeBoat::start(7, lat, lon, alt).await.expect("fake");
    let mut cfg = Config {
        origin: Some(Geo::from_int(lat, lon, alt)),
        serve_api: false,
        vehicles: vec![VehicleConfig::new(
            7,
            VehicleKind::Usv,
            Endpoint::TcpOut {
                host: "127.0.0.1".into(),
                port: fake.port,
            },
        )],
        ..Config::default()
    };
    cfg.formation.usv_offsets = vec![[0.0, 0.0]];
    cfg.timeouts.arm_s = 4.0;
    // The fake answers no parameters: its own failsafes are left as they are (the arming's
    // refusal is what this test is about; a parameter that cannot be set is refused by name:
    // `mission::prepare`'s tests).
    cfg.failsafe.on_ground_station_loss.usv = bridge::config::UsvGcsLoss::None;
    cfg.geofence.firmware = false;
    tests::capture_logs();
    let running = service::start(cfg, None).await.expect("service");
    let h = running.handle.clone();
    wait_status(&h, Duration::from_secs(10), |s| {
        s.vehicles.first().is_some_and(|v| v.position_ned.is_some())
    })
    .await
    .expect("telemetry");
    let t0 = tokio::time::Instant::now();
    h.request(Request::Start).await.expect("start");
    let s = wait_state(&h, MissionState::Stopped, Duration::from_secs(12))
        .await
        .unwrap_or_else(|s| panic!("still {:?}: {:?}", s.state, s.reason));
    let took = t0.elapsed().as_secs_f64();
    let reason = s.reason.clone().unwrap_or_default();
    println!("stopped after {took:.1} s: {reason}");
    running.shutdown().await;
    assert!(reason.contains("sysid 7"), "{reason}");
    assert!(reason.contains("arming"), "{reason}");
    assert!(reason.contains(REFUSAL), "{reason}");
    assert!(took < 4.0 + 3.0, "took {took} s");
}
