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
//! * stale samples ([`stale_sample`]): a control tick whose position or attitude of a
//!   controlled vehicle is older than its freshness limit is not stepped; the control loop
//!   sends neutral commands instead (the pause).

use tokio::time::{Duration, Instant};

use crate::config::FailsafeConfig;
use crate::registry::Registry;
use crate::streams::Negotiation;

/// The first of `ids` whose position or attitude is older than its freshness limit at
/// `now`, and how old. The limit is `fresh_s`, or three periods of the rate the autopilot
/// accepted for the stream when that is longer (a vehicle that only streams at 5 Hz is not
/// paused between its samples), at most `stale_s`.
pub fn stale_sample(
    reg: &Registry,
    ids: impl IntoIterator<Item = u8>,
    streams: &Negotiation,
    f: &FailsafeConfig,
    now: Instant,
) -> Option<String> {
    use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, LOCAL_POSITION_NED_DATA};
    use mavlink::MessageData;
    for id in ids {
        let Some(v) = reg.get(id) else {
            return Some(format!("vehicle {id}: unknown"));
        };
        for (what, mid, at) in [
            ("position", LOCAL_POSITION_NED_DATA::ID, v.last_position),
            ("attitude", ATTITUDE_DATA::ID, v.attitude_at),
        ] {
            let period = streams.accepted(id, mid).map_or(0.0, |hz| 3.0 / hz);
            let limit = f.fresh_s.max(period).min(f.stale_s);
            let age = at.map_or(f64::INFINITY, |t| now.duration_since(t).as_secs_f64());
            if age > limit {
                return Some(format!("vehicle {id}: {what} {age:.2} s old"));
            }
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
