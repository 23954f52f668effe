//! Replay: a mission recorded against the built-in plant (with a live formation change),
//! replayed through the control loop. With the recorded profile every recorded command comes
//! out again to the byte; with the other profile the commands differ (the other law), and
//! the outputs of `bridge replay` (replay.json, metrics.json, the plots, commands.csv) are
//! written.

use std::sync::Arc;
use std::time::Duration;

use bridge::model::{FormationDef, Request};
use bridge::replay::{self, ReplayArgs};
use bridge::service;
use controller::Profile;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_mission_replays_to_the_same_commands_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, Some(dir.path()));
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    let running = start_mission(cfg.clone(), Some(plant)).await;
    tokio::time::sleep(Duration::from_secs(3)).await;
    let mut f: FormationDef = cfg.formation.clone();
    f.usv_offsets[1][0] += 1.0;
    f.altitude += 1.0;
    running
        .handle
        .request(Request::SetFormation(f))
        .await
        .expect("formation change");
    tokio::time::sleep(Duration::from_secs(2)).await;
    let summary = running.shutdown().await;
    assert_eq!(
        summary.recorded.dropped, 0,
        "nothing dropped by the recorder"
    );
    let tlog = summary.tlog.expect("tlog");

    let same = tokio::task::spawn_blocking({
        let tlog = tlog.clone();
        move || replay::replay(&tlog, None, None, |_| {})
    })
    .await
    .expect("join")
    .expect("replay");
    println!("recorded profile: {same:?}");
    assert_eq!(same.recorded_profile, cfg.mission.profile);
    // 5 s at 50 Hz, 5 vehicles: about 1,250 commands.
    assert!(same.steps > 150, "{same:?}");
    assert!(same.commands_compared > 750, "{same:?}");
    assert_eq!(same.commands_unrecorded, 0, "{same:?}");
    assert_eq!(same.commands_identical, same.commands_compared, "{same:?}");

    let out = dir.path().join("replay-paper");
    let args = ReplayArgs {
        tlog: tlog.clone(),
        profile: Some(Profile::Paper),
        out: out.clone(),
    };
    let other = tokio::task::spawn_blocking(move || replay::main(&args))
        .await
        .expect("join")
        .expect("replay");
    println!("paper profile: {other:?}");
    assert_eq!(other.replayed_profile, Profile::Paper);
    assert_eq!(other.commands_compared, same.commands_compared);
    assert!(
        other.commands_identical < other.commands_compared / 2,
        "the other law commands otherwise: {other:?}"
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("replay.json")).expect("json"))
            .expect("parses");
    assert_eq!(written["commands_compared"], other.commands_compared);
    for f in [
        "metrics.json",
        "commands.csv",
        "uav_error.svg",
        "usv_error.svg",
    ] {
        let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 100, "{f}: {len} bytes");
    }
}
