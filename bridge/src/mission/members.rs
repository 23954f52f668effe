//! Who is in the formation while the mission runs. With `[failsafe] on_lost = "continue"`
//! a boat that is lost leaves the formation and the others go on without it; when it is
//! back it is prepared again on its own (its own failsafes, its mode, arming: what its
//! autopilot may have changed while it was gone, e.g. its GCS failsafe's HOLD) and then
//! rejoins. Sans-IO, like the run: every method takes `now`, what must be sent comes back as
//! [`Out`]s.
//!
//! A boat out of the formation (left, or preparing to rejoin) is neither watched (its mode
//! is not the formation's while it is gone) nor guarded; once back in, it is watched from
//! the moment it rejoined.

use tokio::time::Instant;

use crate::config::TimeoutConfig;
use crate::mission::params::Originals;
use crate::mission::prepare::{Job, Out, Poll, Step};
use crate::registry::Registry;

/// The boats out of the formation, and those preparing to rejoin it.
#[derive(Debug, Default)]
pub struct Members {
    /// Out of the formation (lost, or preparing).
    out: Vec<u8>,
    /// The preparation of each boat that is back.
    rejoining: Vec<Job>,
    /// When each boat rejoined (its watch counts from then).
    rejoined_at: Vec<(u8, Instant)>,
}

impl Members {
    /// Whether boat `sysid` is out of the formation.
    pub fn is_out(&self, sysid: u8) -> bool {
        self.out.contains(&sysid)
    }

    /// The boats out of the formation.
    pub fn out(&self) -> &[u8] {
        &self.out
    }

    /// Boat `sysid` leaves the formation (lost).
    pub fn leave(&mut self, sysid: u8) {
        self.rejoining.retain(|j| j.sysid != sysid);
        if !self.out.contains(&sysid) {
            self.out.push(sysid);
        }
    }

    /// Boat `sysid`, out of the formation, is back: its preparation (`steps`) begins.
    pub fn back(&mut self, sysid: u8, steps: Vec<Step>) {
        if self.is_out(sysid) && !self.rejoining.iter().any(|j| j.sysid == sysid) {
            self.rejoining.push(Job::new(sysid, steps));
        }
    }

    /// Advances the rejoining boats' preparations; what they send goes to `out`, the values
    /// their parameters had to `originals`. Returns the boats prepared: back in the
    /// formation from `now`. A preparation that fails leaves the boat out (it is tried
    /// again the next time it is back).
    pub fn poll(
        &mut self,
        reg: &Registry,
        now: Instant,
        t: &TimeoutConfig,
        out: &mut Vec<(u8, Out)>,
        originals: &mut Originals,
    ) -> Vec<u8> {
        let mut done = Vec::new();
        let mut o = Vec::new();
        self.rejoining.retain_mut(|job| {
            let Some(v) = reg.get(job.sysid) else {
                return false;
            };
            let verdict = job.poll(v, v.height(), now, t, &mut o);
            originals.note(job.sysid, job.take_originals());
            out.extend(o.drain(..).map(|x| (job.sysid, x)));
            match verdict {
                Poll::Busy => true,
                Poll::Done => {
                    done.push(job.sysid);
                    false
                }
                Poll::Failed(why) => {
                    tracing::warn!(sysid = job.sysid, reason = %why, "rejoin failed: the boat stays out");
                    false
                }
            }
        });
        for id in &done {
            self.out.retain(|s| s != id);
            self.rejoined_at.retain(|(s, _)| s != id);
            self.rejoined_at.push((*id, now));
        }
        done
    }

    /// From when vehicle `sysid` is watched: when it rejoined, else `since`.
    pub fn watched_from(&self, sysid: u8, since: Instant) -> Instant {
        self.rejoined_at
            .iter()
            .find(|(s, _)| *s == sysid)
            .map_or(since, |(_, at)| (*at).max(since))
    }

    /// What the rejoining boats wait for, for the status.
    pub fn pending(&self) -> impl Iterator<Item = String> + '_ {
        self.rejoining
            .iter()
            .filter_map(|j| j.describe().map(|d| format!("{d} (rejoining)")))
    }

    /// A new run: every boat in.
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}
