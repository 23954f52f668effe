//! The link-loss failsafe: a vehicle that was heard and whose heartbeat or position is now
//! older than the configured stale time is marked lost (the service then holds the mission
//! and reports the cause); when both are fresh again it is marked back (the operator
//! resumes). Checked by the service at 10 Hz on the service clock (`tokio::time`), so tests
//! run it with paused time.

use tokio::time::{Duration, Instant};

use crate::registry::Registry;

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
        match v.staleness(now, stale) {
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
    use crate::handle::VehicleKind;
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
        }
        // Vehicle 2 keeps talking, vehicle 1 goes silent.
        let mut lost_at = None;
        for step in 1..=40 {
            tokio::time::advance(Duration::from_millis(100)).await;
            let now = Instant::now();
            reg.get_mut(2).unwrap().last_heartbeat = Some(now);
            reg.get_mut(2).unwrap().last_position = Some(now);
            let changes = check(&mut reg, now, stale);
            if let Some(Change::Lost { sysid, reason }) = changes.first() {
                assert_eq!(*sysid, 1);
                assert!(reason.contains("heartbeat stale"), "{reason}");
                lost_at = Some(step);
            }
        }
        // Lost at the first check past 3 s, not before, and only once.
        assert_eq!(lost_at, Some(31));
        assert!(reg.get(1).unwrap().lost && !reg.get(2).unwrap().lost);
        let now = Instant::now();
        reg.get_mut(1).unwrap().last_heartbeat = Some(now);
        assert!(
            check(&mut reg, now, stale).is_empty(),
            "position still stale"
        );
        reg.get_mut(1).unwrap().last_position = Some(now);
        assert_eq!(check(&mut reg, now, stale), vec![Change::Back { sysid: 1 }]);
    }
}
