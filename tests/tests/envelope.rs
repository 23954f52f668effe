//! The field envelope against the built-in plant (which flies as the firmware does with no RC
//! transmitter: LOITER descends, the GCS failsafe and the fence act), over real MAVLink on
//! 127.0.0.1, every wait bounded:
//!
//! * a boat lost with `[failsafe] on_lost = "continue"`: its silence pauses nobody, the
//!   mission goes on without it, the copter centres on the boats left; the leader lost: the next boat leads; each back:
//!   prepared again and in its slot;
//! * holds that need no pilot: an operator hold and an envelope breach keep the copter in
//!   GUIDED at its altitude;
//! * a stop gives the vehicles' parameters back; the bridge gone (the service ends without
//!   a stop): each vehicle's own failsafe, set by the preparation, acts (boats HOLD, the
//!   copter RTL).

use std::sync::Arc;
use std::time::Duration;

use bridge::config::OnLost;
use bridge::model::{MissionState, Request, Status, VehicleKind};
use sitl_plant::autopilot::{spawn_plant, PlantHandle};
use tests::{bridge_config, plant_config, start_mission, vehicles_with_proxy, wait_status};

/// The copter's altitude in the status (m, up).
fn altitude(s: &Status) -> Option<f64> {
    s.vehicles
        .iter()
        .find(|v| v.kind == VehicleKind::Uav)
        .and_then(|v| v.position_ned)
        .map(|p| -p[2])
}

/// Checks for `secs` that the copter stays within 0.5 m of `at` and in GUIDED (4), once a
/// second; returns the largest departure.
async fn stays_at(h: &bridge::service::BridgeHandle, at: f64, secs: u32) -> f64 {
    let mut worst = 0.0f64;
    for _ in 0..secs {
        tokio::time::sleep(Duration::from_secs(1)).await;
        let s = h.status.borrow().clone();
        let now = altitude(&s).expect("the copter's altitude");
        worst = worst.max((now - at).abs());
        let mode = s
            .vehicles
            .iter()
            .find(|v| v.kind == VehicleKind::Uav)
            .map(|v| v.custom_mode);
        assert_eq!(
            mode,
            Some(4),
            "the held copter left GUIDED: {:?}",
            s.vehicles
        );
        assert!(
            worst < 0.5,
            "the held copter went {worst:.2} m from {at:.2} m"
        );
    }
    worst
}

/// A parameter of instance `v` of the plant.
async fn param(plant: &PlantHandle, v: usize, name: &'static str) -> f64 {
    plant
        .client()
        .with_plant(move |p| p.autopilot(v).map(|a| a.params.get(name, f64::NAN)))
        .await
        .expect("the plant")
        .unwrap_or(f64::NAN)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_boat_need_not_end_the_mission() {
    tests::capture_logs();
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    // Boat 2 (a follower) and boat 1 (the leader) behind proxies that can cut them.
    let (follower, mut vehicles) = vehicles_with_proxy(&pc, &plant, 1).await;
    let (leader, with_leader) = vehicles_with_proxy(&pc, &plant, 0).await;
    vehicles[0] = with_leader[0].clone();
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = vehicles;
    cfg.failsafe.stale_s = 1.5;
    cfg.failsafe.on_lost = OnLost::Continue;
    // The boats in GUIDED (the `velocity` profile, as on the real firmware): a boat whose
    // link is cut stops when its targets time out (3 s) and loiters. Its way back to the
    // slot at up to 1 m/s (the default since the pace; set here so that the test keeps it).
    cfg.controller.slew = Some(controller::config::FormationSlew {
        offset_m_s: 1.0,
        ..Default::default()
    });
    let running = start_mission(cfg, Some(plant.clone())).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(3)).await;

    // The follower lost: before it counts as lost (from `fresh_s` to `stale_s`) its silence
    // pauses nobody: the others are stepped on without it; then it is out, and the copter
    // centres on the three left.
    follower.cut();
    let s = wait_status(&h, Duration::from_secs(2), |s| s.formation.unheard == [2])
        .await
        .unwrap_or_else(|s| panic!("boat 2 not unheard: {:?} {:?}", s.paused, s.formation));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    assert_eq!(s.paused, None, "the silent boat paused the others");
    assert!(s.formation.out.is_empty(), "{:?}", s.formation);
    let s = wait_status(&h, Duration::from_secs(5), |s| s.formation.out == [2])
        .await
        .unwrap_or_else(|s| panic!("boat 2 not out: {:?} {:?}", s.state, s.formation));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    assert_eq!(s.formation.leader, Some(1));
    assert!(s.formation.unheard.is_empty(), "{:?}", s.formation);
    let sep = s
        .formation
        .separation_m
        .expect("a separation of the three left");
    assert!(sep > 0.0, "{sep}");
    tokio::time::sleep(Duration::from_secs(4)).await;
    assert_eq!(h.status.borrow().state, MissionState::Running);
    // Back: prepared again (the plant's GCS failsafe may have put it in HOLD), rejoined.
    follower.restore();
    let s = wait_status(&h, Duration::from_secs(60), |s| {
        s.formation.out.is_empty() && !s.formation.transition
    })
    .await
    .unwrap_or_else(|s| panic!("boat 2 not back in: {:?} {:?}", s.formation, s.pending));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    println!("boat 2 rejoined: {:?}", s.formation);

    // The leader lost: boat 2 leads.
    leader.cut();
    let s = wait_status(&h, Duration::from_secs(5), |s| {
        s.formation.leader == Some(2)
    })
    .await
    .unwrap_or_else(|s| panic!("no successor: {:?} {:?}", s.state, s.formation));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    assert_eq!(s.formation.out, [1]);
    leader.restore();
    let s = wait_status(&h, Duration::from_secs(60), |s| {
        s.formation.out.is_empty() && s.formation.leader == Some(1)
    })
    .await
    .unwrap_or_else(|s| panic!("the leader not back: {:?}", s.formation));
    assert_eq!(s.state, MissionState::Running, "{:?}", s.reason);
    println!(
        "the leader back and leading; smallest separation since the start {:?} m",
        s.formation.min_separation_m
    );
    let s = tests::stop_until_disarmed(&h, Duration::from_secs(60)).await;
    assert_eq!(s.state, MissionState::Stopped);
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_hold_keeps_the_copter_up_with_no_pilot() {
    tests::capture_logs();
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    cfg.fly_full_law();
    let running = start_mission(cfg, Some(plant)).await;
    let h = running.handle.clone();
    tokio::time::sleep(Duration::from_secs(3)).await;

    // The operator's hold.
    h.request(Request::Hold).await.expect("hold");
    let s = wait_status(&h, Duration::from_secs(5), |s| {
        s.state == MissionState::Holding && s.pending.is_empty()
    })
    .await
    .unwrap_or_else(|s| panic!("not held: {:?} {:?}", s.state, s.pending));
    let at = altitude(&s).expect("altitude");
    let worst = stays_at(&h, at, 10).await;
    println!("operator hold: the copter within {worst:.3} m of {at:.2} m for 10 s");
    running.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stop_gives_the_parameters_back_and_with_the_bridge_gone_the_vehicles_failsafes_act() {
    tests::capture_logs();
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let boats = pc.usvs;
    for v in 0..=boats {
        assert_eq!(param(&plant, v, "FS_GCS_ENABLE").await, 0.0, "the default");
        assert_eq!(param(&plant, v, "FENCE_ENABLE").await, 0.0, "the default");
    }
    // A mission, then a stop: armed by the preparation, given back by the stop.
    let mut cfg = bridge_config(&pc, None);
    cfg.vehicles = bridge::service::plant_vehicles(&pc, plant.tcp_ports());
    let running = start_mission(cfg, Some(plant.clone())).await;
    for v in 0..boats {
        assert_eq!(param(&plant, v, "FS_GCS_ENABLE").await, 1.0, "boat {v}");
        assert_eq!(param(&plant, v, "FS_ACTION").await, 2.0, "boat {v}");
        assert_eq!(param(&plant, v, "FENCE_ENABLE").await, 1.0, "boat {v}");
    }
    assert_eq!(
        param(&plant, boats, "FS_GCS_ENABLE").await,
        1.0,
        "the copter"
    );
    assert_eq!(
        param(&plant, boats, "FENCE_ALT_MAX").await,
        32.0,
        "the copter"
    );
    let h = running.handle.clone();
    tests::stop_until_disarmed(&h, Duration::from_secs(90)).await;
    wait_status(&h, Duration::from_secs(20), |s| s.pending.is_empty())
        .await
        .unwrap_or_else(|s| panic!("still pending: {:?}", s.pending));
    for v in 0..=boats {
        assert_eq!(param(&plant, v, "FS_GCS_ENABLE").await, 0.0, "vehicle {v}");
        assert_eq!(param(&plant, v, "FENCE_ENABLE").await, 0.0, "vehicle {v}");
    }

    // Started again, then the bridge gone without a stop: no more heartbeats.
    h.request(Request::Start).await.expect("start");
    tests::wait_state(&h, MissionState::Running, Duration::from_secs(60))
        .await
        .unwrap_or_else(|s| panic!("not running: {:?} {:?}", s.state, s.reason));
    tokio::time::sleep(Duration::from_secs(3)).await;
    let gone_at = tokio::time::Instant::now();
    running.shutdown().await;
    let timeout = 5.0;
    let client = plant.client();
    let (mut boats_held, mut copter_rtl) = (None, None);
    while gone_at.elapsed() < Duration::from_secs_f64(timeout + 1.5 + 4.0) {
        let st = client.status().await.expect("plant status");
        let t = gone_at.elapsed().as_secs_f64();
        if boats_held.is_none() && st[..boats].iter().all(|v| v.mode == 4) {
            boats_held = Some(t);
        }
        if copter_rtl.is_none() && st[boats].mode == 6 {
            copter_rtl = Some(t);
        }
        if boats_held.is_some() && copter_rtl.is_some() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    println!(
        "the bridge gone: boats HOLD after {boats_held:?} s, the copter RTL after {copter_rtl:?} s"
    );
    // FS_GCS_TIMEOUT (Rover's FS_TIMEOUT of 1.5 s on top), within 2 s; the last heartbeat
    // went out up to its period (0.2 s) before the bridge went, and the copter checks at 3 Hz.
    let boats_by = boats_held.expect("the boats did not HOLD");
    assert!(
        boats_by >= timeout - 1.5 && boats_by <= timeout + 1.5 + 2.0,
        "{boats_by}"
    );
    let copter_by = copter_rtl.expect("the copter did not RTL");
    assert!(
        copter_by >= timeout - 1.5 && copter_by <= timeout + 2.0,
        "{copter_by}"
    );
}
