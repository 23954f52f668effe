//! Recording rotation against the built-in plant: a mission recorded with a tiny segment
//! size (`[recording] max_file_mb`) and a total cap (`max_total_mb`) is a set of segments,
//! the oldest deleted, each one standing alone: replayed from a segment, the set replays
//! through the last segment (with a controller starting afresh there).
//!
//! A second recording with no total cap keeps every segment: replayed from its first, the
//! whole mission comes out to the byte, as without rotation.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use bridge::recorder::Paths;
use bridge::replay;
use bridge::service;
use sitl_plant::autopilot::spawn_plant;
use tests::{bridge_config, plant_config, start_mission};

/// Records a 4 s mission into `dir` with `recording` tuned by `tune`; the first tlog.
async fn record(dir: &Path, tune: impl FnOnce(&mut bridge::config::RecordingConfig)) -> PathBuf {
    let pc = plant_config();
    let plant = Arc::new(spawn_plant(pc.clone()).await.expect("plant"));
    let mut cfg = bridge_config(&pc, Some(dir));
    tune(&mut cfg.recording);
    cfg.vehicles = service::plant_vehicles(&pc, plant.tcp_ports());
    let running = start_mission(cfg, Some(plant)).await;
    tokio::time::sleep(Duration::from_secs(4)).await;
    let summary = running.shutdown().await;
    assert_eq!(summary.recorded.dropped, 0, "{:?}", summary.recorded);
    println!("recorded: {:?}", summary.recorded);
    summary.tlog.expect("tlog")
}

/// The segments of the recording of `first` on disk, in order, with their total size.
fn segments(first: &Path) -> (Vec<Paths>, u64) {
    let (base, _) = Paths::segment_of(first);
    let mut out = Vec::new();
    let mut total = 0;
    for i in 0..10_000 {
        let p = Paths::segment(&base, i);
        if p.tlog.exists() {
            for f in [&p.tlog, &p.csv, &p.control] {
                total += std::fs::metadata(f).expect("segment file").len();
            }
            out.push(p);
        }
    }
    (out, total)
}

async fn replay_of(tlog: PathBuf) -> replay::Report {
    tokio::task::spawn_blocking(move || replay::replay(&tlog, None, None, |_| {}))
        .await
        .expect("join")
        .expect("replay")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rotated_recording_replays_as_a_set_and_from_any_segment() {
    let dir = tempfile::tempdir().expect("tempdir");
    let capped = dir.path().join("capped");
    let first = record(&capped, |r| {
        r.max_file_mb = Some(0.05);
        r.max_total_mb = Some(0.3);
    })
    .await;
    let (kept, total) = segments(&first);
    println!("capped: {} segments kept, {total} bytes", kept.len());
    assert!(!first.exists(), "the first segment was deleted by the cap");
    assert!(kept.len() >= 3, "{kept:?}");
    // The cap holds up to the segment being written when the cap was last enforced.
    assert!(total <= 300_000 + 3 * 50_000 + 64 * 1024, "{total} bytes");
    for p in &kept {
        let csv = std::fs::read_to_string(&p.csv).expect("csv");
        assert!(csv.starts_with('t'), "{}: header line", p.csv.display());
        let log = std::fs::read_to_string(&p.control).expect("control log");
        let mut lines = log.lines();
        assert!(lines
            .next()
            .is_some_and(|l| l.contains(r#""event":"header""#)));
        assert!(lines
            .next()
            .is_some_and(|l| l.contains(r#""event":"segment""#)));
    }
    let from_oldest = replay_of(kept[0].tlog.clone()).await;
    // The last segment is the one open at shutdown, which may hold only a tick or two; the
    // one before it is a whole segment.
    let later = replay_of(kept[kept.len() - 2].tlog.clone()).await;
    println!("from the oldest kept segment: {from_oldest:?}\nfrom the last but one: {later:?}");
    assert_eq!(from_oldest.segments, kept.len() as u64);
    assert_eq!(later.segments, 2);
    assert!(from_oldest.ticks > later.ticks && later.ticks > 0);
    // A fresh controller and registry: commands are compared, not expected identical.
    assert!(from_oldest.commands_compared > 0 && later.commands_compared > 0);

    let whole = dir.path().join("whole");
    let first = record(&whole, |r| r.max_file_mb = Some(0.05)).await;
    let (kept, _) = segments(&first);
    assert!(kept.len() >= 3, "{kept:?}");
    let set = replay_of(first).await;
    println!("whole set: {set:?}");
    assert_eq!(set.segments, kept.len() as u64);
    assert!(set.commands_compared > 500, "{set:?}");
    assert_eq!(set.commands_unrecorded, 0, "{set:?}");
    assert_eq!(set.commands_identical, set.commands_compared, "{set:?}");
}
