//! The mission run, sans-IO: its state (the [`state`](super::state) machine), the reason and
//! time of the last transition, the jobs of each vehicle (preparing, holding, stopping:
//! [`prepare`](super::prepare)), the watch on the vehicles while running and the alarms it
//! raised. Every method takes `now`; what must be sent comes back as [`Out`]s.

use tokio::time::Instant;

use crate::config::TimeoutConfig;
use crate::handle::{Alarm, MissionState};
use crate::mission::plan::Plan;
use crate::mission::prepare::{Job, Out, Poll};
use crate::mission::state::{self, Event};
use crate::mission::watch::{self, Expect};
use crate::registry::Registry;

/// What the running jobs are for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Purpose {
    /// Preparing (start or resume): all done -> running, one failed -> stopped.
    Prepare { resume: bool },
    /// Best effort (hold modes, stop modes): failures are logged.
    BestEffort,
}

/// What polling the jobs concluded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Nothing to report (still busy, or best-effort jobs).
    Busy,
    /// Every vehicle is prepared: the control loop may take over.
    Prepared { resume: bool },
}

/// One mission's run.
#[derive(Debug)]
pub struct MissionRun {
    state: MissionState,
    reason: Option<String>,
    since: Instant,
    jobs: Vec<Job>,
    purpose: Purpose,
    watch: Vec<Expect>,
    watch_since: Instant,
    /// Vehicles that left their prepared state: kept until the next start.
    vehicle_alarms: Vec<Alarm>,
}

impl MissionRun {
    pub fn new(now: Instant) -> Self {
        Self {
            state: MissionState::Idle,
            reason: None,
            since: now,
            jobs: Vec::new(),
            purpose: Purpose::BestEffort,
            watch: Vec::new(),
            watch_since: now,
            vehicle_alarms: Vec::new(),
        }
    }

    pub fn state(&self) -> MissionState {
        self.state
    }

    pub fn reason(&self) -> Option<&str> {
        self.reason.as_deref()
    }

    /// When the last transition happened.
    pub fn since(&self) -> Instant {
        self.since
    }

    /// Whether `event` is allowed now, or why not.
    pub fn allowed(&self, event: Event) -> Result<(), &'static str> {
        state::next(self.state, event).map(|_| ())
    }

    /// Applies a mission event (logged); entering a hold starts the hold jobs, a stop the
    /// stop jobs. False when the event is not allowed in this state.
    pub fn transition(
        &mut self,
        event: Event,
        reason: Option<String>,
        now: Instant,
        plan: &Plan,
        reg: &Registry,
    ) -> bool {
        match state::next(self.state, event) {
            Ok(next) => {
                tracing::info!(from = ?self.state, to = ?next, ?event, reason = reason.as_deref().unwrap_or(""), "mission transition");
                let entering_hold =
                    next == MissionState::Holding && self.state != MissionState::Holding;
                self.state = next;
                self.reason = reason;
                self.since = now;
                if entering_hold {
                    self.start_hold_jobs(plan, reg);
                }
                if event == Event::Stop {
                    self.start_stop_jobs(plan, reg);
                }
                true
            }
            Err(why) => {
                tracing::debug!(state = ?self.state, ?event, why, "transition refused");
                false
            }
        }
    }

    /// Starts preparing every vehicle (a start, or a resume after a hold).
    pub fn start_preparing(&mut self, plan: &Plan, reg: &Registry, resume: bool) {
        self.jobs = reg
            .vehicles
            .iter()
            .map(|v| Job::new(v.sysid, plan.prepare_steps(v.sysid, reg)))
            .collect();
        self.purpose = Purpose::Prepare { resume };
        if !resume {
            self.vehicle_alarms.clear();
        }
    }

    /// Holding: every vehicle that is not lost to its hold mode.
    fn start_hold_jobs(&mut self, plan: &Plan, reg: &Registry) {
        self.jobs = reg
            .vehicles
            .iter()
            .filter(|v| !v.lost)
            .filter_map(|v| plan.hold_job(v.sysid))
            .collect();
        self.purpose = Purpose::BestEffort;
    }

    /// Stopped (by the operator or at shutdown): every armed vehicle to its safe state; a
    /// disarmed one is left as it is.
    fn start_stop_jobs(&mut self, plan: &Plan, reg: &Registry) {
        self.jobs = reg
            .vehicles
            .iter()
            .filter(|v| v.armed)
            .map(|v| Job::new(v.sysid, plan.stop_steps(v.sysid)))
            .collect();
        self.purpose = Purpose::BestEffort;
    }

    /// Every vehicle prepared: running, each controlled vehicle watched from `now`.
    pub fn enter_running(&mut self, plan: &Plan, reg: &Registry, resume: bool, now: Instant) {
        self.watch = plan.expectations(reg);
        self.watch_since = now;
        let why = if resume { "resumed" } else { "prepared" };
        self.transition(Event::Prepared, Some(why.into()), now, plan, reg);
    }

    /// A vehicle lost: a best-effort job for it is dropped (commands to a lost link would
    /// only land, stale, when it returns).
    pub fn on_lost(&mut self, sysid: u8) {
        if self.purpose == Purpose::BestEffort {
            self.jobs.retain(|j| j.sysid != sysid);
        }
    }

    /// A vehicle back while holding joins the hold.
    pub fn on_back(&mut self, sysid: u8, plan: &Plan) {
        if self.state == MissionState::Holding && self.purpose == Purpose::BestEffort {
            if let Some(j) = plan.hold_job(sysid) {
                self.jobs.retain(|j| j.sysid != sysid);
                self.jobs.push(j);
            }
        }
    }

    /// While running: the first vehicle that left its prepared state, as an alarm (kept
    /// until the next start, raised at service time `t_s`) and the reason to hold.
    pub fn watch(&mut self, reg: &Registry, t_s: f64) -> Option<String> {
        if self.state != MissionState::Running {
            return None;
        }
        let w = self.watch.iter().find_map(|e| {
            let v = reg.get(e.sysid)?;
            watch::check(e, v, self.watch_since)
        })?;
        tracing::warn!(alarm = %w.id, reason = %w.message, "vehicle left its prepared state");
        self.vehicle_alarms.retain(|a| a.id != w.id);
        self.vehicle_alarms.push(Alarm {
            id: w.id,
            message: w.message.clone(),
            since_s: t_s,
        });
        Some(format!("failsafe: {}", w.message))
    }

    /// Advances the jobs; what they send goes to `out`. A failed preparation stops the
    /// mission (returned as done: the transition is made here).
    pub fn poll_jobs(
        &mut self,
        reg: &Registry,
        now: Instant,
        t: &TimeoutConfig,
        plan: &Plan,
        out: &mut Vec<(u8, Out)>,
    ) -> Outcome {
        if self.jobs.is_empty() {
            return Outcome::Busy;
        }
        let mut failure = None;
        let mut all_done = true;
        let mut o = Vec::new();
        for job in &mut self.jobs {
            let Some(v) = reg.get(job.sysid) else {
                continue;
            };
            match job.poll(v, v.height(), now, t, &mut o) {
                Poll::Done => {}
                Poll::Busy => all_done = false,
                Poll::Failed(why) => {
                    all_done = false;
                    failure.get_or_insert(why);
                }
            }
            out.extend(o.drain(..).map(|x| (job.sysid, x)));
        }
        match self.purpose {
            Purpose::Prepare { resume } => {
                if let Some(why) = failure {
                    self.jobs.clear();
                    if self.state == MissionState::Preparing {
                        self.transition(Event::PrepFailed, Some(why), now, plan, reg);
                    }
                } else if all_done {
                    self.jobs.clear();
                    if self.state == MissionState::Preparing {
                        return Outcome::Prepared { resume };
                    }
                }
            }
            Purpose::BestEffort => {
                if let Some(why) = failure {
                    tracing::warn!(reason = %why, "hold/stop step failed");
                    self.jobs.retain(|j| j.failure().is_none());
                }
                if all_done {
                    self.jobs.clear();
                }
            }
        }
        Outcome::Busy
    }

    /// What the jobs wait for, for the status.
    pub fn pending(&self) -> Vec<String> {
        self.jobs.iter().filter_map(Job::describe).collect()
    }

    /// The alarms of vehicles that left their prepared state.
    pub fn vehicle_alarms(&self) -> &[Alarm] {
        &self.vehicle_alarms
    }
}
