//! The copter's truth in the plant, followed after a fault: where it went and how it ended,
//! from the plant's own state (not the bridge's telemetry), sampled at 10 Hz.
//!
//! Layout: [`truth`] (one sample), [`Track`] (what the samples showed), [`follow`] (samples
//! until the mission is held and the copter has settled, or a time limit).

use std::time::Duration;

use bridge::model::MissionState;
use bridge::service::BridgeHandle;
use sitl_plant::autopilot::PlantHandle;
use tokio::time::Instant;

/// Samples a settled copter must show in a row: 2 s at 10 Hz.
const SETTLED_SAMPLES: usize = 20;
/// Movement per sample (m) under which the copter counts as holding still.
const STILL_M: f64 = 0.05;
/// Altitude (m) under which the copter counts as on the ground.
const GROUND_M: f64 = 0.05;

/// The copter's truth in the plant: [north, east, altitude] (m); None without a copter.
pub async fn truth(plant: &PlantHandle) -> Option<[f64; 3]> {
    plant
        .with_plant(|p| {
            p.world
                .uav
                .as_ref()
                .map(|u| [u.state.p.x, u.state.p.y, u.state.p.z])
        })
        .await
        .ok()
        .flatten()
}

/// What the samples showed.
#[derive(Debug, Clone)]
pub struct Track {
    /// The sample when following began.
    pub first: [f64; 3],
    /// The last sample.
    pub last: [f64; 3],
    /// The highest altitude sampled (m).
    pub top_m: f64,
    /// The farthest horizontal distance from the plant's origin (the mission plane's, where
    /// the geofence is centred) sampled (m).
    pub farthest_m: f64,
    /// When the mission was first seen holding, from the start of following.
    pub held_after: Option<Duration>,
    /// Landed (on the ground) or holding still for 2 s at the end.
    pub settled: bool,
}

impl Track {
    /// Horizontal distance of the last sample from the first (m).
    pub fn moved_m(&self) -> f64 {
        (self.last[0] - self.first[0]).hypot(self.last[1] - self.first[1])
    }
}

/// Follows the copter at 10 Hz for at most `limit`, until the mission holds and the copter
/// has been on the ground or still (under 5 cm per sample) for 2 s.
pub async fn follow(h: &BridgeHandle, plant: &PlantHandle, limit: Duration) -> Track {
    let first = truth(plant).await.expect("the plant has a copter");
    let t0 = Instant::now();
    let mut track = Track {
        first,
        last: first,
        top_m: first[2],
        farthest_m: first[0].hypot(first[1]),
        held_after: None,
        settled: false,
    };
    let mut in_a_row = 0;
    for _ in 0..limit.as_millis() / 100 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let p = truth(plant).await.expect("the plant has a copter");
        let l = track.last;
        let moved = ((p[0] - l[0]).powi(2) + (p[1] - l[1]).powi(2) + (p[2] - l[2]).powi(2)).sqrt();
        track.last = p;
        track.top_m = track.top_m.max(p[2]);
        track.farthest_m = track.farthest_m.max(p[0].hypot(p[1]));
        if track.held_after.is_none() && h.status.borrow().state == MissionState::Holding {
            track.held_after = Some(t0.elapsed());
        }
        in_a_row = if p[2] < GROUND_M || moved < STILL_M {
            in_a_row + 1
        } else {
            0
        };
        track.settled = in_a_row >= SETTLED_SAMPLES;
        if track.held_after.is_some() && track.settled {
            break;
        }
    }
    track
}
