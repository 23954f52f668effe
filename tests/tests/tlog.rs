//! Recording: a short mission against the built-in plant with recording on; the .tlog must
//! hold every frame the bridge sent (and received), in the standard layout, and read back
//! with pymavlink (tests/python/check_tlog.py, run with the repository's .venv; the Python
//! half is skipped, loudly, when the venv is missing). The controller CSV is checked too.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission};

/// Frames in a tlog by the bridge's frame layout: (total, from `sysid`).
fn count_frames(path: &Path, sysid: u8) -> (u64, u64) {
    let bytes = std::fs::read(path).expect("tlog");
    let (mut i, mut total, mut ours) = (0usize, 0u64, 0u64);
    while i + 8 < bytes.len() {
        let b = &bytes[i + 8..];
        let len = match bridge::link::codec::layout(b) {
            Ok(l) => l.len,
            Err(e) => panic!("no frame at {}: {e}", i + 8),
        };
        if bridge::link::codec::raw_system_id(b) == Some(sysid) {
            ours += 1;
        }
        total += 1;
        i += 8 + len;
    }
    assert_eq!(i, bytes.len(), "trailing bytes");
    (total, ours)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_tlog_holds_every_frame_and_reads_back_with_pymavlink() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, Some(dir.path()));
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    let running = start_mission(cfg, Some(plant)).await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let summary = running.shutdown().await;
    let tlog = summary.tlog.clone().expect("tlog path");
    let csv = summary.csv.clone().expect("csv path");
    println!(
        "tlog {}: {} in, {} out; bridge sent {}",
        tlog.display(),
        summary.recorded.frames_in,
        summary.recorded.frames_out,
        summary.frames_sent
    );
    assert_eq!(
        summary.recorded.frames_out, summary.frames_sent,
        "every frame sent is recorded"
    );
    assert!(summary.recorded.frames_in > 500);
    let (total, ours) = count_frames(&tlog, 255);
    assert_eq!(ours, summary.frames_sent);
    assert_eq!(
        total,
        summary.recorded.frames_in + summary.recorded.frames_out
    );
    // The CSV: a header and one row per control tick of the run (about 2 s at 50 Hz).
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    assert!(header.starts_with("t,usv1_x,usv1_y"), "{header}");
    let rows = lines.count();
    assert!(rows > 50, "{rows} rows");

    // pymavlink.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python = root.join(".venv/bin/python");
    if !python.exists() {
        eprintln!("SKIPPED the pymavlink half: {} missing (python3 -m venv .venv && .venv/bin/pip install -r tests/python/requirements.txt)", python.display());
        return;
    }
    let expect = dir.path().join("expected.json");
    std::fs::write(
        &expect,
        format!(
            "{{\"frames_in\": {}, \"frames_out\": {}, \"gcs_sysid\": 255}}",
            summary.recorded.frames_in, summary.recorded.frames_out
        ),
    )
    .expect("expected.json");
    let out = tokio::time::timeout(
        Duration::from_secs(50),
        tokio::process::Command::new(&python)
            .arg(root.join("tests/python/check_tlog.py"))
            .arg(&tlog)
            .arg(&expect)
            .output(),
    )
    .await
    .expect("pymavlink timed out")
    .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("pymavlink: {stdout}{stderr}");
    assert!(
        out.status.success(),
        "pymavlink check failed: {stdout}{stderr}"
    );
}
