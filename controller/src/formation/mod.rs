//! One controller for the whole formation: N USVs (index 0 the leader) and the UAV.
//!
//! Each step reads one consistent snapshot, builds every vehicle's desired point (eq 17 for
//! the followers, eq 30 for the UAV) and steps each vehicle's law.
//!
//! Beyond the paper's fixed formation:
//!
//! * the offsets in the earth's axes (the paper's) or the leader's ([`OffsetAxes`]): turned
//!   by the reference's heading psi_r, a slot's motion gains the rotation's terms
//!   (d/dt R(psi) X = R(psi) (psi' J X + dX/dt));
//! * a formation change is a planned transition ([`crate::transition`]) that keeps the
//!   boats apart, its offsets' rates and accelerations fed forward;
//! * each boat steers to its own slot's heading (the direction its slot moves in), which
//!   is the reference's heading while the offsets stand still in the earth's axes;
//! * a boat may be out of the formation (lost): the others go on, the first boat still in
//!   it, in formation order, leads (follows the reference), the UAV centres on those still
//!   in it, a boat back rejoins its slot by a transition from where it is, and (with
//!   `detour` on) every slot coming up to a boat out of the formation goes round it
//!   ([`detour`]).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{CentreOf, FollowerTarget, FormationConfig, OffsetAxes};
use crate::reference::{heading_of, HeadingSample, ReferenceSample};
use crate::route::RouteError;
use crate::status::FormationStatus;
use crate::transition::{OffsetSample, Transition, TransitionError, TransitionLimits};
use crate::types::{FormationCommand, FormationMeasurement};
use crate::uav::{UavController, UavTarget};
use crate::usv::{UsvController, UsvTarget};

mod detour;
mod pace;
mod slot;
mod validate;

use detour::{add, less};
use pace::Pace;
use slot::{rot, slot_motion};
use validate::validate;

/// A configuration the laws cannot run with.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigError {
    /// A named parameter is out of range; the string says which and why.
    Invalid(String),
    /// A formation change that cannot be planned, or slots too close.
    Transition(TransitionError),
    /// A reference the formation cannot fly.
    Route(RouteError),
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigError::Invalid(s) => write!(f, "invalid controller configuration: {s}"),
            ConfigError::Transition(e) => write!(f, "formation: {e}"),
            ConfigError::Route(e) => write!(f, "reference: {e}"),
        }
    }
}

impl std::error::Error for ConfigError {}

/// The formation controller: a pure struct, serialisable for replay.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Formation {
    config: FormationConfig,
    usvs: Vec<UsvController>,
    uav: UavController,
    status: FormationStatus,
    /// Last defined reference heading, held while the reference stands still.
    heading_hold: f64,
    /// Each slot's last defined heading, held while the slot stands still.
    #[serde(default)]
    slot_heading_hold: Vec<f64>,
    /// Where the UAV's offset and altitude are going (a change under way), if anywhere.
    #[serde(default)]
    goal: Option<UavGoal>,
    /// The boats' transition under way and the time into it (s).
    #[serde(default)]
    transition: Option<(Transition, f64)>,
    /// The pace the reference is flown at ([`pace`]): slowed for a transition.
    #[serde(default)]
    pace: Pace,
    /// The boats in the formation (not lost).
    #[serde(default)]
    active: Vec<bool>,
    /// The boats in the formation not heard now (their link silent, not yet lost): not
    /// stepped, planned round as if out; set by the caller, cleared when a boat leaves.
    #[serde(default)]
    unheard: Vec<bool>,
    /// Each boat's offset and its derivatives this step (a buffer: no allocation per step).
    #[serde(default, skip)]
    offset_now: Vec<OffsetSample>,
    /// The boats whose positions made the UAV's centre at the last step.
    #[serde(default)]
    centre_members: Vec<bool>,
    /// A change of those boats moves the centre: the UAV glides from the old centre to the
    /// new one (the shift at the change, the time into the glide, its duration) instead of
    /// its target jumping.
    #[serde(default)]
    centre_shift: Option<(Vector2<f64>, f64, f64)>,
    /// Boat i's side of boat k out of the formation while its slot goes round it (index
    /// i n + k; see [`detour`]).
    #[serde(default)]
    detour_side: Vec<Option<f64>>,
    /// Each boat's way round the boats out at the last step: its slot's displacement
    /// (north, east), zero with every boat in.
    #[serde(default)]
    detour_now: Vec<Vector2<f64>>,
    /// Each boat's slot this step, before any detour (a buffer: no allocation per step).
    #[serde(default, skip)]
    slot_now: Vec<ReferenceSample>,
    /// Each boat's detour this step (a buffer).
    #[serde(default, skip)]
    around: Vec<ReferenceSample>,
}

/// Where a change of the UAV's offset and altitude is going.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct UavGoal {
    uav_offset: Vector2<f64>,
    altitude: f64,
}

/// Moves `cur` toward `goal` by at most `max` (as a vector); returns the step taken.
fn approach<const N: usize>(
    cur: &mut nalgebra::SVector<f64, N>,
    goal: &nalgebra::SVector<f64, N>,
    max: f64,
) -> nalgebra::SVector<f64, N> {
    let d = goal - *cur;
    let n = d.norm();
    let step = if n <= max { d } else { d * (max / n) };
    *cur += step;
    step
}

impl Formation {
    pub fn new(config: FormationConfig) -> Result<Self, ConfigError> {
        validate(&config)?;
        let n = config.offsets.len();
        let usvs = (0..n).map(|_| UsvController::new(&config)).collect();
        let uav = UavController::new(&config);
        // The reference's heading at the start (a formation in the leader's axes must not
        // turn at the start): a route's own where it starts at rest; north for a hold.
        let heading = config.reference.heading_at(0.0, 0.0);
        Ok(Self {
            status: FormationStatus {
                usvs: vec![Default::default(); n],
                uav: Default::default(),
            },
            heading_hold: heading,
            slot_heading_hold: vec![heading; n],
            goal: None,
            transition: None,
            pace: Pace::default(),
            active: vec![true; n],
            unheard: vec![false; n],
            offset_now: fixed_offsets(&config.offsets),
            centre_members: vec![true; n],
            centre_shift: None,
            detour_side: vec![None; n * n],
            detour_now: vec![Vector2::zeros(); n],
            slot_now: vec![ReferenceSample::default(); n],
            around: vec![ReferenceSample::default(); n],
            config,
            usvs,
            uav,
        })
    }

    pub fn config(&self) -> &FormationConfig {
        &self.config
    }

    pub fn usv_count(&self) -> usize {
        self.usvs.len()
    }

    /// The UAV's hover force (level, weight over the efficiency estimate): its command
    /// when the control step cannot run.
    pub fn uav_hold_force(&self) -> Vector3<f64> {
        self.uav.hold_force()
    }

    /// The internal signals of the last step.
    pub fn status(&self) -> &FormationStatus {
        &self.status
    }

    /// Restarts the UAV's funnel and path from the error at the next step (after a hold, or a
    /// change of offset or altitude), so that the commands do not jump.
    pub fn restart_uav(&mut self) {
        self.uav.restart();
    }

    /// The boats in the formation.
    pub fn active(&self) -> &[bool] {
        &self.active
    }

    /// The boat that leads: the first in formation order still in the formation.
    pub fn acting_leader(&self) -> Option<usize> {
        self.active.iter().position(|a| *a)
    }

    /// The transition under way, if any.
    pub fn transition(&self) -> Option<&Transition> {
        self.transition.as_ref().map(|(t, _)| t)
    }

    fn limits(&self) -> TransitionLimits {
        TransitionLimits {
            min_separation: self.config.min_separation,
            rate: self.config.slew.offset_m_s,
        }
    }

    /// The pace the reference is flown at now (1: as given; below 1 while it waits for a
    /// transition, [`pace`]).
    pub fn pace(&self) -> f64 {
        self.pace.k()
    }

    /// The fastest a slot runs at pace 1 (m/s): on the reference, every slot within the
    /// transition's reach (or the offsets' own).
    fn top_slot_speed(&self) -> f64 {
        let reach = match &self.transition {
            Some((t, _)) => t.reach(),
            None => self
                .config
                .offsets
                .iter()
                .fold(0.0f64, |m, o| m.max(o.norm())),
        };
        let leader_axes = self.config.axes == OffsetAxes::Leader;
        self.config.reference.top_slot_speed(reach, leader_axes)
    }

    /// The boats' speed limit, where the laws keep to one (`saturation`): what the pace
    /// keeps the slots within; none, and the reference is flown as given (the paper's runs).
    fn speed_limit(&self) -> Option<f64> {
        self.config
            .usv_limits
            .speed_max
            .filter(|_| self.config.saturation)
    }

    /// The pace a transition under way needs ([`pace::needed`]); 1 without one, or without
    /// a speed limit on the boats.
    fn pace_wanted(&self, top_m_s: f64) -> f64 {
        match (&self.transition, self.speed_limit()) {
            (Some(_), Some(limit)) => pace::needed(top_m_s, self.config.slew.offset_m_s, limit),
            _ => 1.0,
        }
    }

    /// A new run: its reference from the start at mission time 0; with a speed limit on the
    /// boats and a reference that does not start at rest (a circle, a line; a route has its
    /// own speed profile from rest), from rest ([`Pace::from_rest`]), else at pace 1.
    pub fn start_reference(&mut self) {
        let moving = self.config.reference.sample(0.0).v != Vector2::zeros();
        self.pace = match (self.speed_limit(), moving) {
            (Some(_), true) => Pace::from_rest(),
            _ => Pace::default(),
        };
    }

    /// The offsets now (along a transition under way), each with its way round the boats
    /// out of the formation ([`detour`]): where the slots stand, so that a transition
    /// planned from them starts where the boats are going.
    fn current_offsets(&self) -> Vec<Vector2<f64>> {
        let mut o: Vec<Vector2<f64>> = match &self.transition {
            Some((t, at)) => (0..self.usvs.len()).map(|i| t.sample(i, *at).o).collect(),
            None => self.config.offsets.clone(),
        };
        for (o, d) in o.iter_mut().zip(&self.detour_now) {
            *o += match self.config.axes {
                OffsetAxes::Earth => *d,
                OffsetAxes::Leader => rot(self.heading_hold).transpose() * d,
            };
        }
        o
    }

    /// Replaces the formation (offsets Delta_i, the UAV's horizontal offset and altitude)
    /// during a mission: validated and planned first (nothing changes when refused), then
    /// flown from the next step on: the boats along their planned ways
    /// ([`crate::transition`]), the UAV's offset and altitude as ramps at the rates of
    /// `slew`, every rate fed forward; the UAV's funnel restarts from its error so that the
    /// change never violates it. The number of USVs cannot change.
    pub fn set_formation(
        &mut self,
        offsets: Vec<Vector2<f64>>,
        uav_offset: Vector2<f64>,
        altitude: f64,
    ) -> Result<(), ConfigError> {
        if offsets.len() != self.usvs.len() {
            return Err(ConfigError::Invalid(format!(
                "offsets: {} given for {} USVs",
                offsets.len(),
                self.usvs.len()
            )));
        }
        let mut next = self.config.clone();
        next.offsets = offsets.clone();
        next.uav_offset = uav_offset;
        next.altitude = altitude;
        if !uav_offset.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::Invalid("uav_offset: must be finite".into()));
        }
        validate(&next)?;
        let from = self.current_offsets();
        let plan = Transition::plan(&from, &offsets, &self.active, &self.limits())
            .map_err(ConfigError::Transition)?;
        self.config.offsets = from;
        self.transition = (plan.phases() > 0).then_some((plan, 0.0));
        if self.transition.is_none() {
            self.config.offsets = offsets;
        }
        self.goal = Some(UavGoal {
            uav_offset,
            altitude,
        });
        self.uav.restart();
        Ok(())
    }

    /// Boat `i` (formation order) not heard now, or heard again, for the next steps: a boat
    /// not heard keeps its law's state and gets a zero command, the others go on (a
    /// follower of the leader's measured position follows its slot instead while the leader
    /// is not heard) and, with `detour`, go round it as round a boat out.
    pub fn set_unheard(&mut self, i: usize, unheard: bool) {
        self.unheard.resize(self.usvs.len(), false);
        if let Some(u) = self.unheard.get_mut(i) {
            *u = unheard;
        }
    }

    /// The boats not heard now (formation order; a missing one is heard).
    pub fn unheard(&self) -> &[bool] {
        &self.unheard
    }

    /// Whether boat `i` (formation order) is not heard now.
    pub fn is_unheard(&self, i: usize) -> bool {
        self.unheard.get(i) == Some(&true)
    }

    /// Boat `i` (formation order) leaves the formation (lost): it is not commanded, the
    /// others go on without it (it is no longer one not heard). A transition under way goes
    /// on.
    pub fn leave(&mut self, i: usize) {
        if let Some(a) = self.active.get_mut(i) {
            *a = false;
        }
        if let Some(u) = self.unheard.get_mut(i) {
            *u = false;
        }
    }

    /// The boats form up from where they are: each follower's slot starts where it stands
    /// relative to the acting leader (`at`, formation order, their positions) and moves to
    /// its place by a planned transition, so that a run begins with every follower on its
    /// (moving) slot and no two boats closer than the separation (or than they started).
    /// The leader keeps its own slot on the reference. `t` is the mission time the run
    /// starts at: in the leader's axes the slots start in the axes of the reference's heading
    /// then (not of an earlier run's last step, nor north before a circle's first step).
    /// Refused (nothing changes) when no way is found.
    pub fn assemble(&mut self, at: &[Vector2<f64>], t: f64) -> Result<(), ConfigError> {
        let (Some(lead), true) = (self.acting_leader(), at.len() == self.usvs.len()) else {
            return Err(ConfigError::Invalid(format!(
                "assemble: {} positions for {} USVs",
                at.len(),
                self.usvs.len()
            )));
        };
        let tau = self.pace.reference_time(t);
        let heading = self.config.reference.heading_at(tau, self.heading_hold);
        let goal = self.goal().0.to_vec();
        let mut from = self.current_offsets();
        for (i, p) in at.iter().enumerate() {
            if i != lead && self.active[i] {
                from[i] = self.offset_in(*p, at[lead], lead, heading);
            }
        }
        let plan = Transition::plan(&from, &goal, &self.active, &self.limits())
            .map_err(ConfigError::Transition)?;
        self.heading_hold = heading;
        self.config.offsets = from;
        self.transition = (plan.phases() > 0).then_some((plan, 0.0));
        if self.transition.is_none() {
            self.config.offsets = goal;
        }
        Ok(())
    }

    /// Boat `i` is back at the offset `at` (in the formation's axes, from the reference; see
    /// [`Self::offset_of`]): it rejoins its slot by a transition from there, planned with
    /// the others, its law started afresh. Refused (and left out) when no way keeps the boats
    /// apart.
    pub fn rejoin(&mut self, i: usize, at: Vector2<f64>) -> Result<(), ConfigError> {
        if i >= self.usvs.len() {
            return Err(ConfigError::Invalid(format!("no USV {i}")));
        }
        let goal = self.goal().0.to_vec();
        let mut from = self.current_offsets();
        from[i] = at;
        let mut active = self.active.clone();
        active[i] = true;
        let plan = Transition::plan(&from, &goal, &active, &self.limits())
            .map_err(ConfigError::Transition)?;
        self.active = active;
        self.usvs[i] = UsvController::new(&self.config);
        self.config.offsets = from;
        self.transition = (plan.phases() > 0).then_some((plan, 0.0));
        if self.transition.is_none() {
            self.config.offsets = goal;
        }
        Ok(())
    }

    /// The offset (in the formation's axes, from the reference) at which a boat at `p`
    /// stands, the acting leader being at `leader` (the leader's own offset added; turned by
    /// the reference heading of the last step in the leader's axes).
    pub fn offset_of(&self, p: Vector2<f64>, leader: Vector2<f64>) -> Option<Vector2<f64>> {
        let l = self.acting_leader()?;
        Some(self.offset_in(p, leader, l, self.heading_hold))
    }

    /// [`Self::offset_of`] with boat `lead` leading and the reference's heading `heading`.
    fn offset_in(
        &self,
        p: Vector2<f64>,
        leader: Vector2<f64>,
        lead: usize,
        heading: f64,
    ) -> Vector2<f64> {
        let d = p - leader;
        let d = match self.config.axes {
            OffsetAxes::Earth => d,
            OffsetAxes::Leader => rot(heading).transpose() * d,
        };
        self.current_offsets()[lead] + d
    }

    /// The formation the controller is going to (the one in force when no change is under
    /// way): offsets, UAV offset, altitude.
    pub fn goal(&self) -> (&[Vector2<f64>], Vector2<f64>, f64) {
        let offsets = match &self.transition {
            Some((t, _)) => t.goal(),
            None => &self.config.offsets,
        };
        match &self.goal {
            Some(g) => (offsets, g.uav_offset, g.altitude),
            None => (offsets, self.config.uav_offset, self.config.altitude),
        }
    }

    /// One step of a formation change: the boats' offsets along their transition (into
    /// `offset_now` and `config.offsets`; its clock stands while `wait`, the pace not yet
    /// down to what it needs), the UAV's offset and altitude toward the goal by at most their
    /// rate x dt; returns the UAV offset's and the altitude's rates, for the feed-forward.
    fn slew(&mut self, dt: f64, wait: bool) -> (Vector2<f64>, f64) {
        let n = self.config.offsets.len();
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        self.offset_now.resize(n, OffsetSample::default());
        match &mut self.transition {
            Some((t, at)) => {
                if !wait {
                    *at += dt;
                }
                for (i, o) in self.offset_now.iter_mut().enumerate() {
                    *o = t.sample(i, *at);
                }
                for (c, o) in self.config.offsets.iter_mut().zip(&self.offset_now) {
                    *c = o.o;
                }
                if *at >= t.duration() {
                    self.transition = None;
                }
            }
            None => {
                for (o, c) in self.offset_now.iter_mut().zip(&self.config.offsets) {
                    *o = OffsetSample {
                        o: *c,
                        ..Default::default()
                    };
                }
            }
        }
        let Some(goal) = &self.goal else {
            return (Vector2::zeros(), 0.0);
        };
        let s = self.config.slew;
        let max_o = s.uav_m_s.max(0.0) * dt;
        let max_h = s.altitude_m_s.max(0.0) * dt;
        let rate = |step: Vector2<f64>| if dt > 0.0 { step / dt } else { step * 0.0 };
        let uav_rate = rate(approach(
            &mut self.config.uav_offset,
            &goal.uav_offset,
            max_o,
        ));
        let mut h = nalgebra::Vector1::new(self.config.altitude);
        let dh = approach(&mut h, &nalgebra::Vector1::new(goal.altitude), max_h).x;
        self.config.altitude = h.x;
        if self.config.uav_offset == goal.uav_offset && self.config.altitude == goal.altitude {
            self.goal = None;
        }
        let alt_rate = if dt > 0.0 { dh / dt } else { 0.0 };
        (uav_rate, alt_rate)
    }

    /// Replaces the leader's reference trajectory (the UAV's funnel restarts).
    pub fn set_reference(&mut self, reference: crate::reference::Reference) {
        self.config.reference = reference;
        self.uav.restart();
    }

    /// One control step of `dt` seconds on the snapshot `m`; writes every command into `out`.
    /// A snapshot with another number of USVs than the formation is the caller's error, never
    /// a panic: the USVs get zero commands and the UAV the altitude-hold force; so do they
    /// when no boat is left in the formation. A boat out of it gets a zero command.
    pub fn step(&mut self, dt: f64, m: &FormationMeasurement, out: &mut FormationCommand) {
        let n = self.usvs.len();
        out.usvs.resize(n, Default::default());
        self.status.usvs.resize(n, Default::default());
        self.active.resize(n, true);
        self.unheard.resize(n, false);
        self.slot_heading_hold.resize(n, self.heading_hold);
        let lead = self.acting_leader();
        let (Some(lead), true) = (lead, m.usvs.len() == n) else {
            out.usvs.iter_mut().for_each(|c| *c = Default::default());
            out.uav = crate::types::UavCommand {
                force: self.uav.hold_force(),
                velocity: Vector3::zeros(),
            };
            return;
        };

        // The fastest slot's speed is needed only to plan a change of pace: not while the
        // pace stands at 1 with no transition (every step of a steady run).
        let top = if self.transition.is_some() || !self.pace.settled() {
            self.top_slot_speed()
        } else {
            0.0
        };
        let want = self.pace_wanted(top);
        let accel = self.config.slew.pace_m_s2;
        let r = self
            .pace
            .step(&self.config.reference, m.t, dt, want, top, accel);
        let tau = self.pace.reference_time(m.t);
        let fallback = self.config.reference.heading_at_rest(tau);
        let h = heading_of(&r, fallback.unwrap_or(self.heading_hold));
        self.heading_hold = h.psi;
        let wait = !self.pace.at_most(want);
        let (uav_offset_rate, altitude_rate) = self.slew(dt, wait);
        let axes = self.config.axes;
        // The paper's case (the offsets fixed in the earth's axes): every slot moves with the
        // reference and steers its heading; the expressions as eq 17 writes them.
        let fixed = axes == OffsetAxes::Earth
            && self
                .offset_now
                .iter()
                .all(|o| o.rate == Vector2::zeros() && o.acc == Vector2::zeros());
        let leader = m.usvs[lead];
        let ml = slot_motion(axes, &self.offset_now[lead], &h);
        let virtual_target =
            self.config.follower_target == FollowerTarget::Virtual || self.unheard[lead];
        self.step_detours(&r, &h, m);
        // A follower that follows the leader's measured position has the leader's detour in
        // it already: its own is added less the leader's.
        let lead_around = self.around[lead];
        for i in 0..n {
            if !self.active[i] || self.unheard[i] {
                out.usvs[i] = Default::default();
                continue;
            }
            let target = if fixed {
                let offset = self.offset_now[i].o;
                let zero = Vector2::zeros();
                let point = if i == lead || virtual_target {
                    add(
                        &ReferenceSample {
                            p: r.p + offset,
                            v: r.v + zero,
                            ..r
                        },
                        &self.around[i],
                    )
                } else {
                    let own = ReferenceSample {
                        p: leader.position() + (offset - self.offset_now[lead].o),
                        v: leader.vel_ne + zero,
                        a: leader.acc_ne,
                        j: Vector2::zeros(),
                    };
                    add(&own, &less(&self.around[i], &lead_around))
                };
                UsvTarget { point, heading: h }
            } else {
                // The slot as `step_detours` built it, with its way round the boats out.
                let slot = add(&self.slot_now[i], &self.around[i]);
                let mi = slot_motion(axes, &self.offset_now[i], &h);
                let heading = heading_of(&slot, self.slot_heading_hold[i]);
                self.slot_heading_hold[i] = heading.psi;
                let point = if i == lead || virtual_target {
                    slot
                } else {
                    let own = ReferenceSample {
                        p: leader.position() + (mi.w - ml.w),
                        v: leader.vel_ne + (mi.dw - ml.dw),
                        a: leader.acc_ne + (mi.ddw - ml.ddw),
                        j: Vector2::zeros(),
                    };
                    add(&own, &less(&self.around[i], &lead_around))
                };
                UsvTarget { point, heading }
            };
            self.usvs[i].step(
                dt,
                &m.usvs[i],
                &target,
                &mut out.usvs[i],
                &mut self.status.usvs[i],
            );
        }
        let target = self.uav_target(m, lead, &h, uav_offset_rate, altitude_rate, dt);
        self.uav
            .step(dt, m.t, &m.uav, &target, &mut out.uav, &mut self.status.uav);
    }

    /// Eq 30 over the boats in the formation (all of them, or all but the acting leader
    /// while others are left), the UAV's offset in the formation's axes. When the boats
    /// counted change (one left, one rejoined), the centre would jump by the difference of
    /// the two means: the UAV glides over it instead (a smoothstep at the formation's slew
    /// rate, its rate fed forward).
    fn uav_target(
        &mut self,
        m: &FormationMeasurement,
        lead: usize,
        h: &HeadingSample,
        offset_rate: Vector2<f64>,
        altitude_rate: f64,
        dt: f64,
    ) -> UavTarget {
        let members = self.active.iter().filter(|a| **a).count();
        let centre_of = self.config.centre_of;
        let counted = |active: &[bool], i: usize| {
            active.get(i) == Some(&true)
                && (centre_of == CentreOf::All || i != lead || members == 1)
        };
        let mean = |active: &[bool]| {
            let (mut p_c, mut v_c, mut a_c, mut k) =
                (Vector2::zeros(), Vector2::zeros(), Vector2::zeros(), 0.0);
            for (i, u) in m.usvs.iter().enumerate() {
                if counted(active, i) {
                    p_c += u.position();
                    v_c += u.vel_ne;
                    a_c += u.acc_ne;
                    k += 1.0;
                }
            }
            (p_c / k, v_c / k, a_c / k)
        };
        let (mut p_c, mut v_c, mut a_c) = mean(&self.active);
        if !self.centre_members.is_empty() && self.centre_members != self.active {
            let (before, _, _) = mean(&self.centre_members);
            let shift = self.centre_shift.map_or(Vector2::zeros(), |(s0, at, dur)| {
                s0 * (1.0 - crate::transition::smoothstep(at / dur).0)
            });
            let s0 = before + shift - p_c;
            let dur = crate::transition::SMOOTHSTEP_PEAK * s0.norm() / self.config.slew.uav_m_s;
            self.centre_shift =
                (s0.iter().all(|x| x.is_finite()) && dur > 0.0).then_some((s0, 0.0, dur));
        }
        self.centre_members.clone_from(&self.active);
        if let Some((s0, at, dur)) = self.centre_shift.as_mut() {
            *at += dt.max(0.0);
            let (s, ds, dds) = crate::transition::smoothstep(*at / *dur);
            p_c += *s0 * (1.0 - s);
            v_c -= *s0 * (ds / *dur);
            a_c -= *s0 * (dds / (*dur * *dur));
            if *at >= *dur {
                self.centre_shift = None;
            }
        }
        let mut a = Vector3::new(a_c.x, a_c.y, 0.0);
        let (o, o_rate) = match self.config.axes {
            OffsetAxes::Earth => (self.config.uav_offset, offset_rate),
            OffsetAxes::Leader => {
                let s = OffsetSample {
                    o: self.config.uav_offset,
                    rate: offset_rate,
                    acc: Vector2::zeros(),
                };
                let w = slot_motion(OffsetAxes::Leader, &s, h);
                a += Vector3::new(w.ddw.x, w.ddw.y, 0.0);
                (w.w, w.dw)
            }
        };
        UavTarget {
            p: Vector3::new(p_c.x + o.x, p_c.y + o.y, self.config.altitude),
            v: Vector3::new(v_c.x + o_rate.x, v_c.y + o_rate.y, altitude_rate),
            a,
        }
    }
}

/// Offsets that stand still.
fn fixed_offsets(offsets: &[Vector2<f64>]) -> Vec<OffsetSample> {
    offsets
        .iter()
        .map(|o| OffsetSample {
            o: *o,
            ..Default::default()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Profile, UavCase};
    use crate::types::{UavMeasurement, UsvMeasurement};

    fn snapshot(t: f64) -> FormationMeasurement {
        FormationMeasurement {
            t,
            usvs: (0..4)
                .map(|i| UsvMeasurement {
                    eta: Vector3::new(i as f64, 1.0, 0.2),
                    nu: Vector3::new(0.5, 0.0, 0.0),
                    vel_ne: Vector2::new(0.5, 0.1),
                    acc_ne: Vector2::zeros(),
                })
                .collect(),
            uav: UavMeasurement {
                p: Vector3::new(2.0, 2.0, 5.0),
                v: Vector3::new(0.0, 0.0, -0.5),
                yaw: 0.0,
            },
        }
    }

    #[test]
    fn invalid_configurations_are_refused_with_the_field() {
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.offsets.clear();
        let e = Formation::new(c)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("offsets"), "{e}");
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.altitude = f64::NAN;
        assert!(Formation::new(c).is_err());
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.funnel.delta = 1.5;
        assert!(Formation::new(c).is_err());
    }

    /// Followers track the measured leader plus their offset (eq 17); the UAV targets the
    /// centre of all USVs at H_d (eq 30).
    #[test]
    fn desired_points_follow_eq_17_and_eq_30() {
        let mut f = Formation::new(FormationConfig::paper(Profile::Improved, UavCase::Case1))
            .expect("valid");
        let mut cmd = FormationCommand::default();
        f.step(0.005, &snapshot(0.0), &mut cmd);
        let st = f.status();
        assert_eq!(st.usvs[0].p_d, Vector2::new(5.0, 0.0));
        assert_eq!(st.usvs[1].p_d, Vector2::new(1.5, 1.0));
        assert_eq!(st.usvs[3].p_d, Vector2::new(0.0, 2.0));
        assert_eq!(st.uav.target, Vector3::new(1.5, 1.0, 5.0));
    }

    /// The controller's state serialises for replay: a copy restored from JSON mid-run gives
    /// bit-identical commands.
    #[test]
    fn state_round_trips_for_replay() {
        let mut a =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..50 {
            a.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        let json = serde_json::to_string(&a).expect("serialise");
        let mut b: Formation = serde_json::from_str(&json).expect("deserialise");
        let (mut ca, mut cb) = (FormationCommand::default(), FormationCommand::default());
        for k in 50..100 {
            let m = snapshot(k as f64 * 0.005);
            a.step(0.005, &m, &mut ca);
            b.step(0.005, &m, &mut cb);
            assert_eq!(ca, cb);
        }
    }

    #[test]
    fn set_formation_validates_and_restarts_the_funnel() {
        let mut f = Formation::new(FormationConfig::paper(Profile::Improved, UavCase::Case1))
            .expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..700 {
            f.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        let before = f.config().clone();
        assert!(f
            .set_formation(vec![Vector2::zeros(); 3], Vector2::zeros(), 5.0)
            .is_err());
        assert!(f
            .set_formation(vec![Vector2::zeros(); 4], Vector2::zeros(), -1.0)
            .is_err());
        assert_eq!(f.config(), &before);
        let offsets = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(3.0, 0.0),
            Vector2::new(-3.0, 0.0),
            Vector2::new(0.0, 2.0),
        ];
        f.set_formation(offsets.clone(), Vector2::new(1.0, 0.0), 8.0)
            .expect("valid formation");
        assert_eq!(f.goal().0, &offsets[..]);
        assert_eq!(f.config().offsets, before.offsets, "not applied at once");
        f.step(0.005, &snapshot(3.5), &mut cmd);
        assert_eq!(f.status().uav.t_funnel, 0.0);
        // A ramp at 0.5 m/s: 2.5 mm per 5 ms step, the rate fed forward to the UAV.
        let z = f.status().uav.target.z;
        assert!((z - (5.0 + 0.0025)).abs() < 1e-12, "{z}");
        // 3 m of altitude at 0.5 m/s: there after 6 s, not before.
        for k in 1..1199 {
            f.step(0.005, &snapshot(3.5 + k as f64 * 0.005), &mut cmd);
        }
        assert!(f.status().uav.target.z < 8.0);
        for k in 1199..1300 {
            f.step(0.005, &snapshot(3.5 + k as f64 * 0.005), &mut cmd);
        }
        assert_eq!(f.status().uav.target.z, 8.0);
        assert_eq!(f.config().offsets, offsets);
        assert_eq!(f.config().uav_offset, Vector2::new(1.0, 0.0));
    }

    #[test]
    fn a_snapshot_of_the_wrong_size_gets_zero_commands() {
        let mut f =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        let mut m = snapshot(0.0);
        m.usvs.truncate(2);
        f.step(0.005, &m, &mut cmd);
        assert_eq!(cmd.usvs.len(), 4);
        assert!(cmd.usvs.iter().all(|c| c.tau == Vector3::zeros()));
        m.usvs.clear();
        f.step(0.005, &m, &mut cmd);
        assert_eq!(cmd.uav.force, Vector3::new(0.0, 0.0, 9.8));
    }

    /// After a restart the funnel starts again from the current error.
    #[test]
    fn restart_uav_restarts_the_funnel() {
        // The snapshot is static (nothing moves), so the improved profile would re-anchor by
        // itself once the funnel shrinks onto the error; the paper profile keeps its funnel.
        let mut f =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..800 {
            f.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        assert!(f.status().uav.t_funnel > 3.0);
        f.restart_uav();
        f.step(0.005, &snapshot(4.0), &mut cmd);
        assert_eq!(f.status().uav.t_funnel, 0.0);
        assert_eq!(f.status().uav.eps, Vector3::zeros());
    }
}

#[cfg(test)]
mod envelope_tests {
    use super::*;
    use crate::config::{Profile, UavCase};
    use crate::types::{UavMeasurement, UsvMeasurement};

    /// Boats standing where `at` says, the UAV above the origin.
    fn standing(t: f64, at: &[Vector2<f64>]) -> FormationMeasurement {
        FormationMeasurement {
            t,
            usvs: at
                .iter()
                .map(|p| UsvMeasurement {
                    eta: Vector3::new(p.x, p.y, 0.0),
                    ..Default::default()
                })
                .collect(),
            uav: UavMeasurement {
                p: Vector3::new(0.0, 0.0, 5.0),
                ..Default::default()
            },
        }
    }

    /// The field rigs' V: the leader, two wings 5 m behind and 4 m to each side, the tail
    /// 10 m behind.
    pub(super) fn the_v() -> Vec<Vector2<f64>> {
        vec![
            Vector2::zeros(),
            Vector2::new(-5.0, -4.0),
            Vector2::new(-5.0, 4.0),
            Vector2::new(-10.0, 0.0),
        ]
    }

    fn config(axes: OffsetAxes, target: FollowerTarget) -> FormationConfig {
        let mut c = FormationConfig::paper(Profile::Improved, UavCase::Case1);
        c.axes = axes;
        c.follower_target = target;
        c.offsets = vec![
            Vector2::zeros(),
            Vector2::new(-3.0, 0.0),
            Vector2::new(0.0, 2.0),
            Vector2::new(-3.0, 2.0),
        ];
        c
    }

    /// On the paper's circle (heading east at t = 0, turning at 0.1 rad/s), a slot 3 m
    /// behind the leader in its axes is 3 m west of the reference, and moves with the
    /// formation's rotation.
    #[test]
    fn offsets_in_the_leader_axes_turn_with_the_reference() {
        let mut f = Formation::new(config(OffsetAxes::Leader, FollowerTarget::Virtual)).unwrap();
        let mut cmd = FormationCommand::default();
        let r0 = f.config().reference.sample(0.0);
        f.step(0.01, &standing(0.0, &[Vector2::zeros(); 4]), &mut cmd);
        let st = f.status();
        // Heading pi/2 (east): ahead is east, right is south.
        let behind = r0.p + Vector2::new(0.0, -3.0);
        let right = r0.p + Vector2::new(-2.0, 0.0);
        assert!(
            (st.usvs[1].p_d - behind).norm() < 1e-9,
            "{}",
            st.usvs[1].p_d
        );
        assert!((st.usvs[2].p_d - right).norm() < 1e-9, "{}", st.usvs[2].p_d);
        // A quarter turn later (t = 5 pi s) the slots keep their place in the leader's axes:
        // behind is opposite the reference velocity.
        let t = 5.0 * std::f64::consts::PI;
        f.step(0.01, &standing(t, &[Vector2::zeros(); 4]), &mut cmd);
        let r = f.config().reference.sample(t);
        let back = -r.v / r.v.norm() * 3.0;
        assert!((f.status().usvs[1].p_d - (r.p + back)).norm() < 1e-9);
        // In the earth's axes the slot stays 3 m south (-x is south) of the reference.
        let mut g = Formation::new(config(OffsetAxes::Earth, FollowerTarget::Virtual)).unwrap();
        g.step(0.01, &standing(t, &[Vector2::zeros(); 4]), &mut cmd);
        let south = r.p + Vector2::new(-3.0, 0.0);
        assert!((g.status().usvs[1].p_d - south).norm() < 1e-9);
    }

    /// Forming up in the leader's axes: each follower's slot starts where its boat stands,
    /// in the axes of the reference's heading when the run starts (east on the paper's
    /// circle at t = 0), not in those of an earlier run's last step.
    #[test]
    fn forming_up_in_the_leaders_axes_starts_each_slot_where_its_boat_stands() {
        let mut f = Formation::new(config(OffsetAxes::Leader, FollowerTarget::Virtual)).unwrap();
        let mut cmd = FormationCommand::default();
        // An earlier run's last step, a quarter turn on (heading west).
        let quarter = 5.0 * std::f64::consts::PI;
        f.step(0.01, &standing(quarter, &[Vector2::zeros(); 4]), &mut cmd);
        let r0 = f.config().reference.sample(0.0);
        let at = [
            r0.p,
            r0.p + Vector2::new(-4.0, 1.0),
            r0.p + Vector2::new(1.0, 5.0),
            r0.p + Vector2::new(-5.0, -5.0),
        ];
        f.assemble(&at, 0.0).unwrap();
        f.step(0.01, &standing(0.0, &at), &mut cmd);
        for (i, p) in at.iter().enumerate().skip(1) {
            let p_d = f.status().usvs[i].p_d;
            assert!((p_d - p).norm() < 1e-6, "boat {i}: slot {p_d}, boat {p}");
        }
    }

    #[test]
    fn a_lost_leader_is_succeeded_and_a_boat_back_rejoins_its_slot() {
        let mut f = Formation::new(config(OffsetAxes::Earth, FollowerTarget::Measured)).unwrap();
        let mut cmd = FormationCommand::default();
        let at = [
            Vector2::new(5.0, 0.0),
            Vector2::new(2.0, 0.0),
            Vector2::new(5.0, 2.0),
            Vector2::new(2.0, 2.0),
        ];
        f.step(0.01, &standing(0.0, &at), &mut cmd);
        assert_eq!(f.acting_leader(), Some(0));
        f.leave(0);
        assert_eq!(f.acting_leader(), Some(1));
        f.step(0.01, &standing(0.01, &at), &mut cmd);
        let st = f.status().clone();
        let r = f.config().reference.sample(0.01);
        // The successor follows the reference from its own slot, the others it.
        assert!((st.usvs[1].p_d - (r.p + Vector2::new(-3.0, 0.0))).norm() < 1e-9);
        assert!((st.usvs[2].p_d - (at[1] + Vector2::new(3.0, 2.0))).norm() < 1e-9);
        assert_eq!(
            cmd.usvs[0],
            Default::default(),
            "the lost boat is not commanded"
        );
        // The UAV glides from the centre of four to the centre of the three still in the
        // formation: no jump at the change, there once the glide is over.
        let (four, three) = (
            (at[0] + at[1] + at[2] + at[3]) / 4.0,
            (at[1] + at[2] + at[3]) / 3.0,
        );
        let xy = |f: &Formation| {
            let t = f.status().uav.target;
            Vector2::new(t.x, t.y)
        };
        assert!((xy(&f) - four).norm() < 0.01, "{}", xy(&f));
        let glide = 15.0 / 8.0 * (four - three).norm() / f.config().slew.uav_m_s;
        let mut t = 0.01;
        while t < glide + 0.5 {
            t += 0.05;
            f.step(0.05, &standing(t, &at), &mut cmd);
        }
        assert!((xy(&f) - three).norm() < 1e-9, "{}", xy(&f));
        // Back 6 m away: it rejoins by a planned transition and ends in its slot.
        let back = f.offset_of(Vector2::new(-4.0, 0.0), at[1]).unwrap();
        assert_eq!(back, Vector2::new(-3.0, 0.0) + Vector2::new(-6.0, 0.0));
        f.rejoin(0, back).unwrap();
        assert_eq!(f.acting_leader(), Some(0));
        let dur = f.transition().unwrap().duration();
        assert!(f.transition().unwrap().min_distance() >= 0.0);
        let mut t = 0.02;
        while t < dur + 1.0 {
            f.step(0.05, &standing(t, &at), &mut cmd);
            t += 0.05;
        }
        assert!(f.transition().is_none());
        assert_eq!(f.config().offsets[0], Vector2::zeros());
    }

    /// The leader lost and stopped on the line it led along: the V's tail, whose slot runs
    /// down that line, goes round it (never within the separation and the clearance of it)
    /// and is back on its slot once past; the wings, 4 m to the side, are left alone. With
    /// the followers on the leader's measured position, the successor's way is not added
    /// twice.
    #[test]
    fn the_tail_goes_round_a_leader_lost_on_its_track() {
        for target in [FollowerTarget::Virtual, FollowerTarget::Measured] {
            let mut c = config(OffsetAxes::Earth, target);
            c.reference = crate::reference::Reference::Line {
                start: Vector2::zeros(),
                heading: 0.0,
                speed: 0.7,
            };
            c.offsets = the_v();
            c.min_separation = 2.0;
            c.detour = true;
            let mut f = Formation::new(c.clone()).unwrap();
            let mut cmd = FormationCommand::default();
            let dt = 0.05;
            let slot = |t: f64, i: usize| c.reference.sample(t).p + c.offsets[i];
            let mut at: Vec<Vector2<f64>> = (0..4).map(|i| slot(0.0, i)).collect();
            let lost = slot(2.0, 0);
            let (mut closest, mut moved, mut end_off) = (f64::INFINITY, 0.0_f64, 0.0);
            for k in 0..=800 {
                let t = k as f64 * dt;
                if k == 40 {
                    f.leave(0);
                    at[0] = lost;
                }
                f.step(dt, &standing(t, &at), &mut cmd);
                let lead = if k >= 40 { 1 } else { 0 };
                // Where each boat's target is with nothing in the way: its slot, or the
                // leader's measured position and the offsets' difference.
                let plain = |i: usize| match target {
                    FollowerTarget::Measured if i != lead => {
                        at[lead] + c.offsets[i] - c.offsets[lead]
                    }
                    _ => slot(t, i),
                };
                let expected: Vec<Vector2<f64>> = (0..4).map(plain).collect();
                for i in (lead..4).filter(|i| *i > 0 || k < 40) {
                    let p_d = f.status().usvs[i].p_d;
                    if i == 3 && k >= 40 {
                        closest = closest.min((p_d - lost).norm());
                        let off = (p_d - expected[3]).norm();
                        moved = moved.max(off);
                        end_off = off;
                    } else {
                        let e = (p_d - expected[i]).norm();
                        assert!(e < 1e-9, "{target:?}: boat {i} {e} m off at {t} s");
                    }
                    at[i] = p_d;
                }
            }
            assert!(
                closest >= 2.4 - 1e-9,
                "{target:?}: the tail came within {closest} m"
            );
            assert!(moved > 2.0, "{target:?}: the tail went round by {moved} m");
            assert!(
                end_off < 1e-9,
                "{target:?}: {end_off} m off its slot at the end"
            );
        }
    }

    /// A boat not heard gets a zero command and its law waits (its state as when it fell
    /// silent), while the others are stepped exactly as with it heard; heard again, its law
    /// goes on from there. With the leader not heard, a follower of its measured position
    /// follows its slot on the reference instead.
    #[test]
    fn a_boat_not_heard_waits_while_the_others_go_on() {
        let mut c = config(OffsetAxes::Earth, FollowerTarget::Measured);
        c.reference = crate::reference::Reference::Line {
            start: Vector2::zeros(),
            heading: 0.0,
            speed: 0.7,
        };
        let law = |f: &Formation, i: usize| serde_json::to_string(&f.usvs[i]).unwrap();
        let (mut f, mut heard) = (
            Formation::new(c.clone()).unwrap(),
            Formation::new(c.clone()).unwrap(),
        );
        let (mut cmd, mut cmd_heard) = (FormationCommand::default(), FormationCommand::default());
        let dt = 0.05;
        // Boats a little off their slots, so that every law has work to do.
        let at: Vec<Vector2<f64>> = c
            .offsets
            .iter()
            .enumerate()
            .map(|(i, o)| o + Vector2::new(0.3 * i as f64, -0.2))
            .collect();
        let mut waiting = String::new();
        for k in 0..120 {
            let t = k as f64 * dt;
            if k == 20 {
                waiting = law(&f, 2);
                f.set_unheard(2, true);
            }
            if k == 60 {
                assert_eq!(law(&f, 2), waiting, "boat 2's law moved while not heard");
                f.set_unheard(2, false);
            }
            let m = standing(t, &at);
            f.step(dt, &m, &mut cmd);
            heard.step(dt, &m, &mut cmd_heard);
            for i in [0, 1, 3] {
                assert_eq!(cmd.usvs[i], cmd_heard.usvs[i], "boat {i} at {t} s");
            }
            assert_eq!(cmd.uav, cmd_heard.uav, "the copter at {t} s");
            if (20..60).contains(&k) {
                assert_eq!(cmd.usvs[2], Default::default(), "boat 2 commanded at {t} s");
            } else if k < 20 {
                assert_eq!(cmd.usvs[2], cmd_heard.usvs[2]);
            }
        }
        assert_ne!(
            cmd.usvs[2],
            Default::default(),
            "boat 2 not commanded once heard again"
        );
        // The leader not heard: the followers' targets are their slots on the reference.
        let mut f = Formation::new(c.clone()).unwrap();
        f.set_unheard(0, true);
        let t = 3.0;
        f.step(dt, &standing(t, &at), &mut cmd);
        for i in 1..4 {
            let slot = c.reference.sample(t).p + c.offsets[i];
            let e = (f.status().usvs[i].p_d - slot).norm();
            assert!(e < 1e-12, "follower {i}: {e} m off its slot");
        }
        assert_eq!(cmd.usvs[0], Default::default());
    }

    #[test]
    fn a_formation_too_close_or_too_wide_for_its_turns_is_refused() {
        let mut c = config(OffsetAxes::Earth, FollowerTarget::Measured);
        c.min_separation = 2.0;
        c.offsets[1] = Vector2::new(0.0, 1.0);
        let e = Formation::new(c.clone()).unwrap_err().to_string();
        assert!(
            e.contains("boats 1 and 2") && e.contains("minimum separation"),
            "{e}"
        );
        // The paper's circle (5 m) in the leader's axes, a slot 2 m to the side: fine, at
        // most half the radius; 3 m is not.
        let mut c = config(OffsetAxes::Leader, FollowerTarget::Measured);
        assert!(Formation::new(c.clone()).is_ok());
        c.offsets[2] = Vector2::new(0.0, 3.0);
        let e = Formation::new(c).unwrap_err().to_string();
        assert!(
            e.contains("of the circle") && e.contains("half the leader's speed"),
            "{e}"
        );
    }
}
