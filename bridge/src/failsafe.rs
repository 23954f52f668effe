//! The failsafes on the vehicles' data, on the service's clock (tests run them with paused
//! time):
//!
//! * link loss ([`check`]): a vehicle that was heard (a heartbeat and a position once) and
//!   from which no valid frame of its own has arrived for the configured stale time is
//!   marked lost (the service then holds the mission and reports the cause); when frames
//!   arrive again it is marked back (the operator resumes). Any decoded frame counts, not
//!   only heartbeats: on a lossy link a 1 Hz heartbeat misses the stale time by chance long
//!   before the link is gone (three lost in a row at 20 % loss: one in 125). A vehicle whose
//!   link carries frames but no positions is the stale-sample failsafe's (below). Checked at
//!   10 Hz.
//! * stale samples ([`freshness`]): a control tick whose position or attitude of a
//!   controlled vehicle is older than its freshness limit is not stepped; the control loop
//!   sends neutral commands instead (the pause). With `on_lost = "continue"` a boat whose
//!   link fell silent pauses nobody: the others go on without it until it is heard again or
//!   lost (it is on its way out of the formation, and its autopilot keeps its last command
//!   meanwhile, or stops; the rest standing still would let it run into them).

use tokio::time::{Duration, Instant};

use crate::config::{FailsafeConfig, OnLost};
use crate::control::Freshness;
use crate::registry::Registry;
use crate::streams::Negotiation;

/// The verdict on a control tick's samples of the boats in the formation (`boats`) and the
/// copter (`uav`): the first sample older than its freshness limit pauses the tick, unless,
/// with `on_lost = "continue"`, it is a boat's whose link fell silent over the same limit
/// (no frame of its own): that boat is unheard, and the others go on without it while one
/// of them is heard. A boat whose link carries frames but no fresh samples still pauses
/// every vehicle: it is there, and does not know where.
pub fn freshness(
    reg: &Registry,
    boats: &[u8],
    uav: Option<u8>,
    streams: &Negotiation,
    f: &FailsafeConfig,
    now: Instant,
) -> Freshness {
    let mut out = Freshness::fresh();
    for &id in boats.iter().chain(uav.iter()) {
        let Some((why, limit)) = stale(reg, id, streams, f, now) else {
            continue;
        };
        let silent = reg
            .get(id)
            .and_then(|v| v.silence(now, Duration::from_secs_f64(limit)))
            .is_some();
        if f.on_lost == OnLost::Continue && silent && boats.contains(&id) {
            out.unheard.push(id);
        } else {
            return Freshness::paused(why);
        }
    }
    if !out.unheard.is_empty() && out.unheard.len() == boats.len() {
        return Freshness::paused(format!("no boat heard (vehicles {:?})", out.unheard));
    }
    out
}

/// Whether vehicle `id`'s position or attitude is older than its freshness limit at `now`:
/// what and how old, and the limit (s). The limit is `fresh_s`, or three periods of the rate
/// the autopilot accepted for the stream when that is longer (a vehicle that only streams at
/// 5 Hz is not paused between its samples), at most `stale_s`.
fn stale(
    reg: &Registry,
    id: u8,
    streams: &Negotiation,
    f: &FailsafeConfig,
    now: Instant,
) -> Option<(String, f64)> {
    use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, LOCAL_POSITION_NED_DATA};
    use mavlink::MessageData;
    let Some(v) = reg.get(id) else {
        return Some((format!("vehicle {id}: unknown"), f.fresh_s));
    };
    for (what, mid, at) in [
        ("position", LOCAL_POSITION_NED_DATA::ID, v.last_position),
        ("attitude", ATTITUDE_DATA::ID, v.attitude_at),
    ] {
        let period = streams.accepted(id, mid).map_or(0.0, |hz| 3.0 / hz);
        let limit = f.fresh_s.max(period).min(f.stale_s);
        let age = at.map_or(f64::INFINITY, |t| now.duration_since(t).as_secs_f64());
        if age > limit {
            return Some((format!("vehicle {id}: {what} {age:.2} s old"), limit));
        }
    }
    None
}

/// A change of a vehicle's link state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    Lost { sysid: u8, reason: String },
    Back { sysid: u8 },
}

/// Marks vehicles lost or back; returns the changes.
pub fn check(reg: &mut Registry, now: Instant, stale: Duration) -> Vec<Change> {
    let mut out = Vec::new();
    for v in &mut reg.vehicles {
        // Only a vehicle that was complete once (heartbeat and position) can be lost.
        let heard = v.last_heartbeat.is_some() && v.last_position.is_some();
        match v.silence(now, stale) {
            Some(reason) if heard && !v.lost => {
                v.lost = true;
                out.push(Change::Lost {
                    sysid: v.sysid,
                    reason,
                });
            }
            None if v.lost => {
                v.lost = false;
                out.push(Change::Back { sysid: v.sysid });
            }
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::VehicleKind;
    use crate::registry::Vehicle;

    /// A boat gone silent pauses every vehicle with `on_lost = "hold"`, and with
    /// `continue` only itself (unheard), unless no boat is heard or the copter is the one;
    /// a boat whose link still carries frames without fresh positions pauses all.
    #[tokio::test(start_paused = true)]
    async fn a_silent_boat_is_gone_on_without_only_where_the_mission_continues() {
        let mut reg = Registry::new(None);
        for (id, kind) in [
            (1, VehicleKind::Usv),
            (2, VehicleKind::Usv),
            (5, VehicleKind::Uav),
        ] {
            reg.add(Vehicle::new(id, kind, Some(0), 0, "x".into()));
        }
        let t0 = Instant::now();
        let hear = |reg: &mut Registry, id: u8, frame: bool, samples: bool, at: Instant| {
            let v = reg.get_mut(id).unwrap();
            if frame {
                v.last_frame = Some(at);
            }
            if samples {
                v.last_position = Some(at);
                v.attitude_at = Some(at);
            }
        };
        for id in [1, 2, 5] {
            hear(&mut reg, id, true, true, t0);
        }
        let streams = Negotiation::new(Vec::new());
        let mut f = FailsafeConfig::default();
        let verdict = |reg: &Registry, f: &FailsafeConfig, boats: &[u8], uav: Option<u8>| {
            freshness(reg, boats, uav, &streams, f, Instant::now())
        };
        assert_eq!(verdict(&reg, &f, &[1, 2], Some(5)), Freshness::fresh());
        // A verdict that pauses every vehicle for `who`'s sample.
        let pauses_for = |v: &Freshness, who: &str| {
            v.unheard.is_empty() && v.pause.as_deref().is_some_and(|w| w.contains(who))
        };
        // 0.6 s on (the limit is 0.5 s), only `heard` heard meanwhile.
        async fn later(reg: &mut Registry, heard: &[u8]) {
            tokio::time::advance(Duration::from_millis(600)).await;
            for id in heard {
                let v = reg.get_mut(*id).unwrap();
                let now = Instant::now();
                (v.last_frame, v.last_position, v.attitude_at) = (Some(now), Some(now), Some(now));
            }
        }
        // Boat 2 silent, the others heard.
        later(&mut reg, &[1, 5]).await;
        let paused = verdict(&reg, &f, &[1, 2], Some(5));
        assert!(pauses_for(&paused, "vehicle 2: position"), "{paused:?}");
        f.on_lost = OnLost::Continue;
        let without = verdict(&reg, &f, &[1, 2], Some(5));
        assert_eq!(without.pause, None);
        assert_eq!(without.unheard, vec![2]);
        // Out of the formation it is nobody's concern.
        assert_eq!(verdict(&reg, &f, &[1], Some(5)), Freshness::fresh());
        // No boat heard at all: a pause.
        assert!(verdict(&reg, &f, &[2], Some(5)).pause.is_some());
        // Its link carrying frames without positions: it is there, and lost: a pause.
        hear(&mut reg, 2, true, false, Instant::now());
        let there = verdict(&reg, &f, &[1, 2], Some(5));
        assert!(pauses_for(&there, "vehicle 2: position"), "{there:?}");
        // The copter silent: a pause, whatever the mission does with boats.
        later(&mut reg, &[1, 2]).await;
        let copter = verdict(&reg, &f, &[1, 2], Some(5));
        assert!(pauses_for(&copter, "vehicle 5"), "{copter:?}");
    }

    #[tokio::test(start_paused = true)]
    async fn lost_after_the_stale_time_and_back_when_fresh() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        reg.add(Vehicle::new(2, VehicleKind::Usv, Some(1), 0, "x".into()));
        let stale = Duration::from_secs(3);
        // Never heard: not lost (not connected yet); heartbeat only: not yet complete.
        assert!(check(&mut reg, Instant::now(), stale).is_empty());
        reg.get_mut(1).unwrap().last_heartbeat = Some(Instant::now());
        assert!(check(&mut reg, Instant::now(), stale).is_empty());
        let t0 = Instant::now();
        for v in &mut reg.vehicles {
            v.last_heartbeat = Some(t0);
            v.last_position = Some(t0);
            v.last_frame = Some(t0);
        }
        // Vehicle 2 keeps sending frames but no heartbeat (a lossy link dropping them):
        // alive. Vehicle 1 goes silent.
        let mut lost_at = None;
        for step in 1..=40 {
            tokio::time::advance(Duration::from_millis(100)).await;
            let now = Instant::now();
            reg.get_mut(2).unwrap().last_frame = Some(now);
            let changes = check(&mut reg, now, stale);
            if let Some(Change::Lost { sysid, reason }) = changes.first() {
                assert_eq!(*sysid, 1);
                assert!(reason.contains("no frame for"), "{reason}");
                lost_at = Some(step);
            }
        }
        // Lost at the first check past 3 s, not before, and only once.
        assert_eq!(lost_at, Some(31));
        assert!(reg.get(1).unwrap().lost && !reg.get(2).unwrap().lost);
        // Any frame brings it back.
        let now = Instant::now();
        reg.get_mut(1).unwrap().last_frame = Some(now);
        assert_eq!(check(&mut reg, now, stale), vec![Change::Back { sysid: 1 }]);
    }
}
