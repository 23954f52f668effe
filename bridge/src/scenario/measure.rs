//! What one flown scenario measured, and the detectors and accumulators that measure it.
//!
//! Every figure is from the bridge's own view (its control loop's status: each boat's
//! error from its slot as it moves, the copter's tracking error), except the separation of
//! the boats, which is from the plant's true positions at every physics step. Times are
//! mission time (s from the run's start). One definition of "in its slot", the rig's test
//! (docs/results.md, "How the windows are measured"): within 1 m at every control step for
//! 10 s; a time "to" it is the start of those 10 s. The 120-s windows follow the confirmed
//! hold (formed + 10 s) back to back; only whole windows count.

use serde::{Deserialize, Serialize};

/// Within this of its slot (m) ...
pub const IN_SLOT_M: f64 = 1.0;
/// ... for this long (s).
pub const HOLD_S: f64 = 10.0;
/// The windows' length (s).
pub const WINDOW_S: f64 = 120.0;
/// An event this long before a window (s) still marks it.
const EVENT_REACH_S: f64 = 30.0;

/// A condition held at every sample for [`HOLD_S`]: when that began.
#[derive(Debug, Clone, Default)]
pub struct Settle {
    since: Option<f64>,
    at: Option<f64>,
}

impl Settle {
    /// One sample at `t`; returns the start of the hold once it is confirmed (and from then
    /// on).
    pub fn update(&mut self, t: f64, ok: bool) -> Option<f64> {
        if self.at.is_some() {
            return self.at;
        }
        if !ok {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(t);
        if t - since >= HOLD_S {
            self.at = Some(since);
        }
        self.at
    }

    pub fn at(&self) -> Option<f64> {
        self.at
    }
}

/// RMS and max of a series.
#[derive(Debug, Clone, Copy, Default)]
pub struct Moments {
    sum2: f64,
    n: u64,
    max: f64,
}

impl Moments {
    pub fn push(&mut self, e: f64) {
        self.sum2 += e * e;
        self.n += 1;
        self.max = self.max.max(e);
    }

    pub fn rms(&self) -> Option<f64> {
        (self.n > 0).then(|| (self.sum2 / self.n as f64).sqrt())
    }

    pub fn max(&self) -> Option<f64> {
        (self.n > 0).then_some(self.max)
    }
}

/// One 120-s window after the confirmed hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Window {
    pub t0_s: f64,
    /// Every follower's samples pooled.
    pub followers_rms_m: Option<f64>,
    pub followers_max_m: Option<f64>,
    /// The boat that leads, from its slot on the reference.
    pub leader_rms_m: Option<f64>,
    /// The copter's horizontal error.
    pub copter_rms_m: Option<f64>,
    pub copter_max_m: Option<f64>,
    /// The events in it or up to 30 s before it: `change`, `loss`, `rejoin`.
    pub events: Vec<String>,
}

/// One formation change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChangeFigures {
    pub at_s: f64,
    pub largest_move_m: f64,
    /// Refused in flight (the planner, from the formation then in force).
    pub refused: Option<String>,
    /// From the request to every boat in the formation within 1 m of its new slot (the
    /// transition over) for 10 s.
    pub in_slot_s: Option<f64>,
}

/// A successor leading after the leader left.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SuccessionFigures {
    /// Formation order (from 0) of the boat that left and of its successor.
    pub from: usize,
    pub to: usize,
    /// When the boat's link was cut and when the bridge took it out of the formation.
    pub cut_at_s: f64,
    pub left_at_s: f64,
    /// From leaving to the successor within 1 m of its slot on the reference for 10 s.
    pub leading_s: Option<f64>,
}

/// A boat back from a loss, rejoining its slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RejoinFigures {
    pub boat: usize,
    pub cut_at_s: f64,
    /// When the bridge found it lost, and back.
    pub lost_at_s: Option<f64>,
    pub back_at_s: Option<f64>,
    /// When it was prepared again and its rejoining transition began.
    pub rejoined_at_s: Option<f64>,
    /// Its rejoin refused (no way keeping the boats apart) or its preparation failed.
    pub refused: Option<String>,
    /// From back to within 1 m of its slot (its transition over) for 10 s.
    pub in_slot_s: Option<f64>,
}

/// The divergence guard's verdict (`mission::envelope::Guard`, `[failsafe]`'s bounds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuardFigures {
    pub usv_max_error_m: f64,
    pub uav_max_error_m: f64,
    /// Whether it would have held the mission, first when and why.
    pub held: bool,
    pub first_s: Option<f64>,
    pub first_id: Option<String>,
    pub first_message: Option<String>,
    /// The largest errors it judged: boats (in the formation) and the copter, once each
    /// had formed up (within `formed_m`).
    pub usv_error_max_m: f64,
    pub uav_error_max_m: f64,
}

/// The smallest distance between two boats (the plant's true positions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Separation {
    pub min_m: f64,
    /// Formation order (from 0) of the pair, and when.
    pub pair: [usize; 2],
    pub at_s: f64,
}

/// Everything measured of one flown scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// When the run started after the preparation (s from the plant's start).
    pub running_after_s: f64,
    /// Mission time flown (s).
    pub flown_s: f64,
    /// Every follower within 1 m of its slot (the forming up over) for 10 s: the start.
    pub formed_s: Option<f64>,
    /// After the confirmed hold, over the run (every follower's samples pooled).
    pub followers_rms_m: Option<f64>,
    pub followers_max_m: Option<f64>,
    pub leader_rms_m: Option<f64>,
    pub copter_rms_m: Option<f64>,
    pub copter_max_m: Option<f64>,
    pub windows: Vec<Window>,
    /// Over the run from its start, every pair of boats (also one out of the formation).
    pub separation: Option<Separation>,
    /// The same over the pairs both in the formation at the time.
    pub separation_in_formation: Option<Separation>,
    pub changes: Vec<ChangeFigures>,
    pub successions: Vec<SuccessionFigures>,
    pub rejoins: Vec<RejoinFigures>,
    pub guard: GuardFigures,
    /// The mission would have held for another reason (a boat lost with none to go on).
    pub held: Option<String>,
    /// Control ticks stepped, paused (a stale sample: neutral commands) and skipped.
    pub ticks_stepped: u64,
    pub ticks_paused: u64,
    pub ticks_skipped: u64,
}

impl Figures {
    /// A flight's figures before anything was measured: running `t0` s after the start,
    /// its guard's bounds (m).
    pub fn new(t0: f64, usv_bound: f64, uav_bound: f64) -> Self {
        Figures {
            running_after_s: t0,
            flown_s: 0.0,
            formed_s: None,
            followers_rms_m: None,
            followers_max_m: None,
            leader_rms_m: None,
            copter_rms_m: None,
            copter_max_m: None,
            windows: Vec::new(),
            separation: None,
            separation_in_formation: None,
            changes: Vec::new(),
            successions: Vec::new(),
            rejoins: Vec::new(),
            guard: GuardFigures {
                usv_max_error_m: usv_bound,
                uav_max_error_m: uav_bound,
                held: false,
                first_s: None,
                first_id: None,
                first_message: None,
                usv_error_max_m: 0.0,
                uav_error_max_m: 0.0,
            },
            held: None,
            ticks_stepped: 0,
            ticks_paused: 0,
            ticks_skipped: 0,
        }
    }
}

/// One control step's view, for the accumulators.
pub struct Step<'a> {
    pub t: f64,
    /// Each boat's error from its slot (formation order), and whether it is in the
    /// formation.
    pub errors: &'a [f64],
    pub active: &'a [bool],
    /// The boat that leads (formation order).
    pub lead: Option<usize>,
    pub copter_xy_m: f64,
}

impl Step<'_> {
    /// The followers' errors: every boat in the formation but the one that leads.
    pub fn followers(&self) -> impl Iterator<Item = f64> + '_ {
        self.errors
            .iter()
            .enumerate()
            .filter(|(i, _)| self.active[*i] && Some(*i) != self.lead)
            .map(|(_, e)| *e)
    }

    /// Every follower within 1 m of its slot.
    pub fn followers_in_slot(&self) -> bool {
        self.followers().all(|e| e < IN_SLOT_M)
    }
}

/// The run's figures after the confirmed hold: over the run and per window.
#[derive(Debug, Default)]
pub struct Tracking {
    confirmed: Option<f64>,
    followers: Moments,
    leader: Moments,
    copter: Moments,
    window: Option<(f64, Moments, Moments, Moments)>,
    windows: Vec<Window>,
    events: Vec<(f64, &'static str)>,
}

impl Tracking {
    /// The hold was confirmed at `t` (formed + 10 s): the windows count from here.
    pub fn confirm(&mut self, t: f64) {
        if self.confirmed.is_none() {
            self.confirmed = Some(t);
            self.window = Some((
                t,
                Moments::default(),
                Moments::default(),
                Moments::default(),
            ));
        }
    }

    /// An event at `t` (`change`, `loss`, `rejoin`).
    pub fn event(&mut self, t: f64, what: &'static str) {
        self.events.push((t, what));
    }

    pub fn push(&mut self, s: &Step<'_>) {
        let Some(c) = self.confirmed else { return };
        if s.t < c {
            return;
        }
        if self.window.as_ref().is_some_and(|w| s.t >= w.0 + WINDOW_S) {
            self.close_window();
            let t0 = self.windows.last().map_or(c, |w| w.t0_s + WINDOW_S);
            self.window = Some((
                t0,
                Moments::default(),
                Moments::default(),
                Moments::default(),
            ));
        }
        let Some((_, f, l, u)) = self.window.as_mut() else {
            return;
        };
        for e in s.followers() {
            f.push(e);
            self.followers.push(e);
        }
        if let Some(e) = s.lead.and_then(|i| s.errors.get(i)) {
            l.push(*e);
            self.leader.push(*e);
        }
        u.push(s.copter_xy_m);
        self.copter.push(s.copter_xy_m);
    }

    fn close_window(&mut self) {
        let Some((t0, f, l, u)) = self.window.take() else {
            return;
        };
        let t1 = t0 + WINDOW_S;
        let mut events: Vec<String> = self
            .events
            .iter()
            .filter(|(t, _)| *t >= t0 - EVENT_REACH_S && *t < t1)
            .map(|(_, w)| (*w).to_string())
            .collect();
        events.sort();
        events.dedup();
        self.windows.push(Window {
            t0_s: t0,
            followers_rms_m: f.rms(),
            followers_max_m: f.max(),
            leader_rms_m: l.rms(),
            copter_rms_m: u.rms(),
            copter_max_m: u.max(),
            events,
        });
    }

    /// The run ended at `t`: the window under way counts only if whole.
    pub fn finish(mut self, t: f64, fig: &mut Figures) {
        if self
            .window
            .as_ref()
            .is_some_and(|w| t >= w.0 + WINDOW_S - 1e-6)
        {
            self.close_window();
        }
        fig.followers_rms_m = self.followers.rms();
        fig.followers_max_m = self.followers.max();
        fig.leader_rms_m = self.leader.rms();
        fig.copter_rms_m = self.copter.rms();
        fig.copter_max_m = self.copter.max();
        fig.windows = self.windows;
    }
}

/// The smallest distance between two boats, over all pairs and over the pairs in the
/// formation.
#[derive(Debug, Default)]
pub struct SeparationMeter {
    pub all: Option<Separation>,
    pub members: Option<Separation>,
}

impl SeparationMeter {
    /// The boats at `positions` (formation order) at `t`; `in_formation[i]` whether boat i
    /// is in it.
    pub fn push(&mut self, t: f64, positions: &[[f64; 2]], in_formation: &[bool]) {
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                let (a, b) = (positions[i], positions[j]);
                let d = (a[0] - b[0]).hypot(a[1] - b[1]);
                let s = || Separation {
                    min_m: d,
                    pair: [i, j],
                    at_s: t,
                };
                if self.all.as_ref().is_none_or(|m| d < m.min_m) {
                    self.all = Some(s());
                }
                let both = in_formation.get(i) == Some(&true) && in_formation.get(j) == Some(&true);
                if both && self.members.as_ref().is_none_or(|m| d < m.min_m) {
                    self.members = Some(s());
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn a_hold_confirms_after_ten_seconds_in_a_row_and_dates_its_start() {
        let mut s = Settle::default();
        let mut t: f64 = 0.0;
        let mut at = None;
        while t < 30.0 {
            // In from 5 s, out once at 8 s, in again from 8.02 s.
            let ok = t >= 5.0 && (t - 8.0).abs() > 1e-9;
            at = s.update(t, ok);
            t = ((t + 0.02) * 100.0f64).round() / 100.0;
        }
        assert_eq!(at, Some(8.02));
    }

    #[test]
    fn windows_are_whole_and_pool_the_followers() {
        let mut tr = Tracking::default();
        tr.confirm(10.0);
        tr.event(140.0, "change");
        let errors = [0.0, 0.1, 0.2, 0.3];
        let active = [true, true, true, false];
        let mut t = 0.0;
        while t < 300.0 {
            tr.push(&Step {
                t,
                errors: &errors,
                active: &active,
                lead: Some(0),
                copter_xy_m: 0.05,
            });
            t += 0.5;
        }
        let mut fig = figures();
        tr.finish(300.0, &mut fig);
        // [10, 130) and [130, 250): the third is not whole.
        assert_eq!(fig.windows.len(), 2);
        let w = &fig.windows[0];
        assert!((w.followers_rms_m.unwrap() - (0.025f64).sqrt()).abs() < 1e-12);
        assert_eq!(w.followers_max_m, Some(0.2));
        assert!(w.events.is_empty());
        assert_eq!(fig.windows[1].events, vec!["change".to_string()]);
        assert!(fig.copter_rms_m.is_some_and(|r| (r - 0.05).abs() < 1e-12));
    }

    #[test]
    fn separation_over_all_pairs_and_over_the_members() {
        let mut m = SeparationMeter::default();
        m.push(
            1.0,
            &[[0.0, 0.0], [3.0, 0.0], [0.0, 1.0]],
            &[true, true, false],
        );
        assert_eq!(
            m.all.as_ref().map(|s| (s.min_m, s.pair)),
            Some((1.0, [0, 2]))
        );
        assert_eq!(
            m.members.as_ref().map(|s| (s.min_m, s.pair)),
            Some((3.0, [0, 1]))
        );
    }

    pub(crate) fn figures() -> Figures {
        Figures::new(0.0, 15.0, 5.0)
    }
}
