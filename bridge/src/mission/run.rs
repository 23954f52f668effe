//! The mission run, sans-IO: its state (the [`state`](super::state) machine), the reason and
//! time of the last transition, the jobs of each vehicle (preparing, holding, stopping:
//! [`prepare`](super::prepare)), the watch on the vehicles while running, the guard of their
//! flight envelope ([`envelope`](super::envelope)) and the alarms they raised. Every method
//! takes `now`; what must be sent comes back as [`Out`]s.
//!
//! A hold on an envelope breach puts the vehicles in their breach modes (boats HOLD, the
//! copter `failsafe.uav_breach`); every other hold in their hold modes (LOITER). While held,
//! a copter that goes on leaving the geofence is escalated ([`fence`](super::fence)).

use tokio::time::Instant;

use controller::status::FormationStatus;

use crate::config::{FailsafeConfig, GeofenceConfig, TimeoutConfig};
use crate::mission::envelope::Guard;
use crate::mission::fence::{self, Escalation};
use crate::mission::members::Members;
use crate::mission::params::Originals;
use crate::mission::plan::Plan;
use crate::mission::prepare::{airborne, Job, Out, Poll, Step};
use crate::mission::state::{self, Event};
use crate::mission::watch::{self, Expect, Violation};
use crate::model::{Alarm, MissionState};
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
    /// Vehicles that left their prepared state or their envelope: kept until the next
    /// start.
    vehicle_alarms: Vec<Alarm>,
    /// The flight envelope's guard of this run.
    guard: Guard,
    /// The hold is on an envelope breach.
    breach: bool,
    /// A vehicle taken over from outside: the hold leaves it as it is (its pilot has it).
    hands_off: Option<u8>,
    /// The vehicle the current hold left to its pilot: not escalated either.
    left_alone: Option<u8>,
    /// The copter's rung of the geofence's escalation in the current hold.
    fence: Escalation,
    /// Who is in the formation (boats lost while it runs may leave it and rejoin).
    members: Members,
    /// The vehicles' parameters the bridge set, with the values to give back at the stop.
    originals: Originals,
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
            guard: Guard::new(&[], 0),
            breach: false,
            hands_off: None,
            left_alone: None,
            fence: Escalation::default(),
            members: Members::default(),
            originals: Originals::default(),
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
        self.transition_to(event, reason, now, plan, reg, false)
    }

    /// [`transition`](Self::transition); `breach`: a hold entered here puts the vehicles in
    /// their breach modes.
    fn transition_to(
        &mut self,
        event: Event,
        reason: Option<String>,
        now: Instant,
        plan: &Plan,
        reg: &Registry,
        breach: bool,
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
                    self.breach = breach;
                    self.fence = Escalation::default();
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

    /// Starts preparing every vehicle (a start, or a resume after a hold); the copter takes
    /// off to `takeoff_altitude` (m).
    pub fn start_preparing(
        &mut self,
        plan: &Plan,
        reg: &Registry,
        resume: bool,
        takeoff_altitude: f64,
    ) {
        self.jobs = reg
            .vehicles
            .iter()
            .map(|v| Job::new(v.sysid, plan.prepare_steps(v.sysid, reg, takeoff_altitude)))
            .collect();
        self.purpose = Purpose::Prepare { resume };
        self.members.clear();
        if !resume {
            self.vehicle_alarms.clear();
        }
    }

    /// Holding: every vehicle that is not lost to its hold mode (its breach mode on a breach).
    fn start_hold_jobs(&mut self, plan: &Plan, reg: &Registry) {
        let breach = self.breach;
        let hands_off = self.hands_off.take();
        self.left_alone = hands_off;
        self.jobs = reg
            .vehicles
            .iter()
            .filter(|v| !v.lost && Some(v.sysid) != hands_off)
            .filter_map(|v| Self::hold_job_of(plan, v.sysid, breach))
            .collect();
        self.purpose = Purpose::BestEffort;
    }

    /// Stopped (by the operator or at shutdown): every armed vehicle to its safe state; a
    /// disarmed one is left as it is.
    /// Every vehicle's parameters the bridge changed are given back, after its stop steps.
    fn start_stop_jobs(&mut self, plan: &Plan, reg: &Registry) {
        self.members.clear();
        let mut jobs = Vec::new();
        for v in &reg.vehicles {
            let mut steps = if v.armed {
                plan.stop_steps(v.sysid)
            } else {
                Vec::new()
            };
            steps.extend(self.originals.restore_steps(v.sysid));
            if !steps.is_empty() {
                jobs.push(Job::new(v.sysid, steps));
            }
        }
        self.jobs = jobs;
        self.purpose = Purpose::BestEffort;
    }

    fn hold_job_of(plan: &Plan, sysid: u8, breach: bool) -> Option<Job> {
        if breach {
            plan.breach_job(sysid)
        } else {
            plan.hold_job(sysid)
        }
    }

    /// Every vehicle prepared: running, each controlled vehicle watched from `now` and its
    /// envelope guarded from the control step after `ticks`.
    pub fn enter_running(
        &mut self,
        plan: &Plan,
        reg: &Registry,
        resume: bool,
        now: Instant,
        ticks: u64,
    ) {
        self.watch = plan.expectations(reg);
        self.watch_since = now;
        self.guard = Guard::new(&plan.roles.usvs, ticks);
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
            if let Some(j) = Self::hold_job_of(plan, sysid, self.breach) {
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
        let members = &self.members;
        let w = self.watch.iter().find_map(|e| {
            if members.is_out(e.sysid) {
                return None;
            }
            let v = reg.get(e.sysid)?;
            watch::check(e, v, members.watched_from(e.sysid, self.watch_since))
        })?;
        tracing::warn!(alarm = %w.id, reason = %w.message, "vehicle left its prepared state");
        // Left its mode or disarmed: whoever did it has the vehicle; the hold does not take
        // it back.
        self.hands_off = Some(w.sysid);
        Some(self.raise(w, t_s))
    }

    /// While running: a ground station (the pass-through, with the permission) sends
    /// vehicle `sysid` a change of mode or arming (`what`, e.g. "MAV_CMD_DO_SET_MODE from
    /// ground station 250"). The mission holds at once, that vehicle left to the ground
    /// station. True when it held.
    pub fn outside_command(
        &mut self,
        sysid: u8,
        what: &str,
        plan: &Plan,
        reg: &Registry,
        now: Instant,
        t_s: f64,
    ) -> bool {
        if self.state != MissionState::Running || plan.control_mode(sysid).is_none() {
            return false;
        }
        let w = Violation {
            sysid,
            id: format!("vehicle.{sysid}.outside"),
            message: format!("vehicle {sysid}: {what}"),
        };
        tracing::warn!(alarm = %w.id, reason = %w.message, "vehicle commanded from outside");
        let why = self.raise(w, t_s);
        self.hands_off = Some(sysid);
        self.transition(Event::Failsafe, Some(why), now, plan, reg)
    }

    /// Keeps `w` as an alarm raised at `t_s`; the reason to hold.
    fn raise(&mut self, w: Violation, t_s: f64) -> String {
        self.vehicle_alarms.retain(|a| a.id != w.id);
        self.vehicle_alarms.push(Alarm {
            id: w.id,
            message: w.message.clone(),
            since_s: t_s,
        });
        format!("failsafe: {}", w.message)
    }

    /// While running: a breach of the flight envelope (`envelope`) holds the mission at
    /// once, the vehicles to their breach modes, with an alarm naming the vehicle and the
    /// bound. While holding: the copter past the geofence climbs the escalation
    /// ([`fence`](super::fence)). True when it held or escalated.
    #[allow(clippy::too_many_arguments)] // one call per housekeeping tick; a struct would only rename them
    pub fn guard(
        &mut self,
        reg: &Registry,
        status: &FormationStatus,
        ticks: u64,
        limits: (&GeofenceConfig, &FailsafeConfig),
        plan: &Plan,
        now: Instant,
        t_s: f64,
    ) -> bool {
        let (fence, fs) = limits;
        if self.state == MissionState::Holding {
            return self.escalate(reg, fence, plan, t_s);
        }
        if self.state != MissionState::Running {
            return false;
        }
        let Some(w) = self.guard.check(
            &plan.roles,
            self.members.out(),
            reg,
            status,
            ticks,
            fence,
            fs,
            now,
        ) else {
            return false;
        };
        tracing::warn!(alarm = %w.id, reason = %w.message, "flight envelope breached");
        let why = self.raise(w, t_s);
        self.transition_to(Event::Failsafe, Some(why), now, plan, reg, true)
    }

    /// Holding: the copter (armed, not lost, not left to its pilot) past the geofence goes
    /// up the escalation; its job is replaced by the rung's. True when it climbed.
    fn escalate(&mut self, reg: &Registry, fence: &GeofenceConfig, plan: &Plan, t_s: f64) -> bool {
        let Some(sysid) = plan.roles.uav.filter(|id| Some(*id) != self.left_alone) else {
            return false;
        };
        let Some(v) = reg.get(sysid).filter(|v| v.armed && !v.lost) else {
            return false;
        };
        if self.grounded(sysid, v, t_s) {
            return true;
        }
        if !fence.enabled {
            return false;
        }
        let Some(out) = fence::outside(v, reg.plane.as_ref(), fence) else {
            return false;
        };
        let Some((rung, below)) = self.fence.climb(out.by_m, fence) else {
            return false;
        };
        let part = if out.above { "ceiling" } else { "radius" };
        let w = Violation {
            sysid,
            id: format!("vehicle.{sysid}.fence"),
            message: format!(
                "vehicle {sysid}: {:.1} m beyond the geofence {part} while held: {}",
                out.by_m,
                rung.describe(fence)
            ),
        };
        tracing::warn!(alarm = %w.id, reason = %w.message, "geofence escalation");
        self.raise(w, t_s);
        let steps = rung.steps(below, fence);
        if !steps.is_empty() {
            self.jobs.retain(|j| j.sysid != sysid);
            self.jobs.push(Job::new(sysid, steps));
        }
        true
    }

    /// Holding: a copter that came down armed (it could not hold its altitude: a motor fault
    /// beyond what it can lift) is landed and disarmed, once: GUIDED on the ground would keep
    /// its motors reaching for the position it lost. True when it did.
    fn grounded(&mut self, sysid: u8, v: &crate::registry::Vehicle, t_s: f64) -> bool {
        let landing = self.jobs.iter().any(|j| {
            j.sysid == sysid
                && j.steps()
                    .any(|s| matches!(s, Step::Mode(m) if *m == crate::firmware::COPTER_LAND))
        });
        if landing || airborne(v) || v.custom_mode == Some(crate::firmware::COPTER_LAND.number) {
            return false;
        }
        let w = Violation {
            sysid,
            id: format!("vehicle.{sysid}.grounded"),
            message: format!("vehicle {sysid}: came down while held: LAND, then disarmed"),
        };
        tracing::warn!(alarm = %w.id, reason = %w.message, "held copter on the ground");
        self.raise(w, t_s);
        self.jobs.retain(|j| j.sysid != sysid);
        self.jobs.push(Job::new(
            sysid,
            vec![Step::Mode(crate::firmware::COPTER_LAND), Step::Disarmed],
        ));
        true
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
            let verdict = job.poll(v, v.height(), now, t, &mut o);
            // What a preparation found is given back at the stop; a stop's own restores
            // find the bridge's values and keep nothing.
            let found = job.take_originals();
            if matches!(self.purpose, Purpose::Prepare { .. }) {
                self.originals.note(job.sysid, found);
            }
            match verdict {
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
        self.jobs
            .iter()
            .filter_map(Job::describe)
            .chain(self.members.pending())
            .collect()
    }

    /// While running, boat `sysid` (lost) leaves the formation; the others go on. Its guard
    /// starts afresh when it rejoins.
    pub fn leave(&mut self, sysid: u8) {
        self.members.leave(sysid);
    }

    /// Whether boat `sysid` is out of the formation.
    pub fn is_out(&self, sysid: u8) -> bool {
        self.members.is_out(sysid)
    }

    /// The boats out of the formation.
    pub fn out(&self) -> &[u8] {
        self.members.out()
    }

    /// Boat `sysid`, out of the formation, is back while running: it is prepared again on its
    /// own (`plan`'s steps, the copter's takeoff altitude `altitude`).
    pub fn rejoin(&mut self, sysid: u8, plan: &Plan, reg: &Registry, altitude: f64) {
        if self.state == MissionState::Running {
            self.members
                .back(sysid, plan.prepare_steps(sysid, reg, altitude));
        }
    }

    /// Advances the rejoining boats' preparations (sending to `out`); the boats prepared,
    /// back in the formation from `now` (their envelope guarded afresh).
    pub fn poll_rejoins(
        &mut self,
        reg: &Registry,
        now: Instant,
        t: &TimeoutConfig,
        out: &mut Vec<(u8, Out)>,
    ) -> Vec<u8> {
        if self.state != MissionState::Running {
            return Vec::new();
        }
        let back = self.members.poll(reg, now, t, out, &mut self.originals);
        for id in &back {
            self.guard.rejoined(*id);
        }
        back
    }

    /// The alarms of vehicles that left their prepared state.
    pub fn vehicle_alarms(&self) -> &[Alarm] {
        &self.vehicle_alarms
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapters::RoverVelocityMode;
    use crate::config::StopConfig;
    use crate::firmware;
    use crate::mission::plan::Roles;
    use crate::mission::prepare::Step;
    use crate::model::VehicleKind;
    use crate::profile::{UavProfile, UsvProfile};
    use crate::registry::{LocalSample, Vehicle};
    use nalgebra::Vector3;

    fn plan() -> Plan {
        Plan {
            roles: Roles {
                usvs: vec![1],
                uav: Some(5),
                external_leader: false,
            },
            usv: UsvProfile::Velocity {
                mode: RoverVelocityMode::TurnRate,
            },
            uav: UavProfile::Attitude { thrust_max_n: 20.0 },
            stop: StopConfig::default(),
            uav_breach: crate::config::UavBreach::Loiter,
            rc_pilot: true,
            gcs_loss: Default::default(),
            fence: Default::default(),
        }
    }

    fn at_height(reg: &mut Registry, h: f64) {
        let c = reg.get_mut(5).expect("the copter");
        c.armed = true;
        c.local = Some(LocalSample {
            at: Instant::now(),
            p: Vector3::new(0.0, 0.0, -h),
            v: Vector3::zeros(),
        });
    }

    fn copter_job(run: &MissionRun) -> Option<Step> {
        run.jobs
            .iter()
            .find(|j| j.sysid == 5)
            .and_then(|j| j.current().cloned())
    }

    #[tokio::test(start_paused = true)]
    async fn a_held_copter_leaving_the_fence_goes_rtl_then_land_and_never_back() {
        let (plan, fs) = (plan(), FailsafeConfig::default());
        let fence = GeofenceConfig::default();
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "a".into()));
        reg.add(Vehicle::new(5, VehicleKind::Uav, None, 0, "a".into()));
        let now = Instant::now();
        let mut run = MissionRun::new(now);
        let status = FormationStatus::default();
        let tick = |run: &mut MissionRun, reg: &Registry| {
            run.guard(reg, &status, 0, (&fence, &fs), &plan, now, 0.0)
        };
        assert!(run.transition(Event::Start, None, now, &plan, &reg));
        assert!(run.transition(Event::Failsafe, None, now, &plan, &reg));
        assert_eq!(run.state(), MissionState::Holding);
        assert_eq!(copter_job(&run), Some(Step::Mode(firmware::COPTER_LOITER)));
        // Inside the fence: the hold stands.
        at_height(&mut reg, 20.0);
        assert!(!tick(&mut run, &reg));
        // Past the ceiling: RTL, with the alarm.
        at_height(&mut reg, fence.ceiling_m + 1.0);
        assert!(tick(&mut run, &reg));
        assert_eq!(copter_job(&run), Some(Step::Mode(firmware::COPTER_RTL)));
        let alarm = run
            .vehicle_alarms()
            .iter()
            .find(|a| a.id == "vehicle.5.fence");
        assert!(
            alarm.is_some_and(|a| a.message.contains("RTL")),
            "{alarm:?}"
        );
        assert!(!tick(&mut run, &reg));
        // Past the give-up distance: LAND; termination is not configured, so no farther.
        at_height(&mut reg, fence.ceiling_m + fence.give_up_m + 1.0);
        assert!(tick(&mut run, &reg));
        assert_eq!(copter_job(&run), Some(Step::Mode(firmware::COPTER_LAND)));
        at_height(&mut reg, 1e4);
        assert!(!tick(&mut run, &reg));
        // Back inside: still LAND.
        at_height(&mut reg, 10.0);
        assert!(!tick(&mut run, &reg));
        assert_eq!(copter_job(&run), Some(Step::Mode(firmware::COPTER_LAND)));
    }
}
