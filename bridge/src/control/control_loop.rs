//! The control loop, sans-IO: one consistent snapshot of the registry, one
//! `controller::Formation::step`, each vehicle's command through its actuation profile, and
//! the telemetry update of the step. A tick whose samples the failsafe found stale sends the
//! neutral commands instead (the pause); a boat whose link fell silent, with
//! `on_lost = "continue"`, gets its neutral command while the others are stepped without it
//! (its law waits, its last sample stands for it).
//!
//! The measurements are the registry's samples carried forward to the tick's time over
//! their age on the vehicle's own clock (`crate::vehicle_time`): a sample that waited 50 ms
//! in a radio's queue is as old to the controller as it is, not as young as its arrival.
//! With a `time_scale` other than 1 the vehicles' clocks do not run at ours and the age is
//! taken from the arrival. Each sample is carried further by its link's lead
//! (`crate::timesync`, from the vehicle's TIMESYNC answers): the command computed now takes
//! effect only when it reaches the vehicle.
//!
//! [`ControlLoop::tick`] takes the time and the registry and returns the commands; it reads
//! no clock and does no I/O, so the live service and a replay of a recorded mission
//! (`crate::replay`) run the same code.

use controller::formation::ConfigError;
use controller::status::FormationStatus;
use controller::types::{FormationCommand, FormationMeasurement, UavMeasurement};
use controller::Formation;
use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::{Vector2, Vector3};
use tokio::time::Instant;

use super::predictor::Predictor;
use super::setup::build_formation;
use crate::config::Config;
use crate::mission::plan::Roles;
use crate::model::{FormationDef, MissionDef, MissionState, Telemetry, UavTelemetry, UsvTelemetry};
use crate::profile::{UavProfile, UsvProfile};
use crate::registry::{Registry, Vehicle};
use crate::vehicle_time::{predict_uav, predict_usv, SampleTime, MAX_PREDICTION_S};

/// The leader's acceleration estimate: a low-pass filtered finite difference of its
/// measured velocity, updated when a new LOCAL_POSITION_NED sample arrives.
#[derive(Debug, Clone, Default)]
struct AccFilter {
    last: Option<(Instant, Vector2<f64>)>,
    acc: Vector2<f64>,
}

impl AccFilter {
    fn update(&mut self, at: Instant, v: Vector2<f64>, tau_s: f64, time_scale: f64) {
        if tau_s <= 0.0 {
            self.acc = Vector2::zeros();
            return;
        }
        if let Some((t0, v0)) = self.last {
            let dt = at.duration_since(t0).as_secs_f64() * time_scale;
            if dt <= 0.0 {
                return;
            }
            let raw = (v - v0) / dt;
            let a = dt / (tau_s + dt);
            self.acc += (raw - self.acc) * a;
        }
        self.last = Some((at, v));
    }
}

/// A vehicle without the measurement a step needs (a position or an attitude).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Missing {
    #[error("no measurement of USV {0}")]
    Usv(u8),
    #[error("no measurement of UAV {0}")]
    Uav(u8),
}

/// The failsafe's verdict on a tick's samples (`crate::failsafe::freshness`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Freshness {
    /// A stale sample that pauses the tick (the first, and how old): neutral commands for
    /// every vehicle instead of a step.
    pub pause: Option<String>,
    /// The boats whose links fell silent, which the others go on without until they are
    /// heard again or lost (`on_lost = "continue"`): each gets its neutral command and its
    /// law waits.
    pub unheard: Vec<u8>,
}

impl Freshness {
    /// Every sample fresh.
    pub fn fresh() -> Self {
        Self::default()
    }

    /// A tick paused for `why`.
    pub fn paused(why: impl Into<String>) -> Self {
        Self {
            pause: Some(why.into()),
            unheard: Vec::new(),
        }
    }
}

/// What a tick did.
#[derive(Debug, Clone, PartialEq)]
pub enum Tick {
    /// No consistent snapshot yet (a vehicle without a position or attitude): nothing sent.
    Skipped(Missing),
    /// A stale sample: the neutral commands were sent.
    Paused,
    /// A controller step: its commands were sent.
    Stepped,
}

/// The formation controller behind the service's fixed-rate tick.
pub struct ControlLoop {
    roles: Roles,
    usv: UsvProfile,
    uav: UavProfile,
    nominal_dt: f64,
    time_scale: f64,
    acc_tau_s: f64,
    formation: Formation,
    cmd: FormationCommand,
    /// The last snapshot (mission time included).
    m: FormationMeasurement,
    mission_t: f64,
    last_tick: Option<Instant>,
    acc: Vec<AccFilter>,
    /// The copter's yaw, held from the start of the run.
    yaw_hold: Option<f64>,
    /// The control pause of a stale sample: since when, and why.
    paused: Option<(Instant, String)>,
    ticks: u64,
    /// A run starts with the boats forming up from where they are (`[controller] assemble`).
    assemble: bool,
    /// The commands sent over the longest prediction (the Smith predictor).
    predictor: Predictor,
}

impl ControlLoop {
    /// The loop of `mission` flying `formation`, for the vehicles of `roles`.
    pub fn new(
        cfg: &Config,
        mission: &MissionDef,
        formation: &FormationDef,
        roles: Roles,
    ) -> Result<Self, ConfigError> {
        let n = roles.usvs.len();
        Ok(Self {
            usv: UsvProfile::from_config(mission, &cfg.scaling),
            uav: UavProfile::from_config(mission, &cfg.scaling),
            nominal_dt: 1.0 / mission.control_rate_hz,
            time_scale: cfg.time_scale,
            acc_tau_s: cfg.controller.acc_filter_s,
            formation: build_formation(cfg, mission, formation)?,
            cmd: FormationCommand {
                usvs: vec![Default::default(); n],
                uav: Default::default(),
            },
            m: FormationMeasurement {
                t: 0.0,
                usvs: vec![Default::default(); n],
                uav: UavMeasurement::default(),
            },
            mission_t: 0.0,
            last_tick: None,
            acc: vec![AccFilter::default(); n],
            yaw_hold: None,
            paused: None,
            ticks: 0,
            assemble: cfg.controller.assemble,
            predictor: Predictor::new(n),
            roles,
        })
    }

    pub fn usv_profile(&self) -> &UsvProfile {
        &self.usv
    }

    pub fn uav_profile(&self) -> &UavProfile {
        &self.uav
    }

    /// The controller's status (errors, funnel, estimates) after the last step.
    pub fn status(&self) -> &FormationStatus {
        self.formation.status()
    }

    /// Control steps taken.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The boats not heard at the last tick, which the others went on without.
    pub fn unheard(&self) -> impl Iterator<Item = u8> + '_ {
        self.roles
            .usvs
            .iter()
            .zip(self.formation.unheard())
            .filter(|(_, u)| **u)
            .map(|(id, _)| *id)
    }

    /// The pause of a stale sample, if any: since when and why.
    pub fn paused(&self) -> Option<&(Instant, String)> {
        self.paused.as_ref()
    }

    /// The run starts (or resumes after a hold): a resume restarts the funnel and path from
    /// the current error and keeps the mission time (and so the reference); a start begins
    /// at mission time 0. The copter's yaw is held from here.
    pub fn enter_running(&mut self, resume: bool, reg: &Registry) {
        if resume {
            self.formation.restart_uav();
        } else {
            self.mission_t = 0.0;
            self.formation.start_reference();
        }
        for a in &mut self.acc {
            *a = AccFilter::default();
        }
        self.last_tick = None;
        self.paused = None;
        self.predictor.clear();
        self.yaw_hold = self
            .roles
            .uav
            .and_then(|id| reg.get(id))
            .and_then(|v| v.yaw());
        if self.assemble {
            self.assemble(reg);
        }
    }

    /// The boats form up from where they are (`Formation::assemble`): their slots start
    /// where they stand and move to their places by a planned transition. Without every
    /// boat's position, or with no way found, the run starts on the slots themselves.
    fn assemble(&mut self, reg: &Registry) {
        let at: Option<Vec<Vector2<f64>>> = self
            .roles
            .usvs
            .iter()
            .map(|id| reg.snapshot_usv(*id).map(|m| m.position()))
            .collect();
        let Some(at) = at else {
            tracing::warn!("not every boat has a position: the run starts on the slots");
            return;
        };
        match self.formation.assemble(&at, self.mission_t) {
            Ok(()) => {
                let t = self.formation.transition();
                tracing::info!(
                    duration_s = t.map_or(0.0, |t| t.duration()),
                    planned_separation_m = t.map_or(f64::INFINITY, |t| t.min_distance()),
                    "the boats form up from where they are"
                );
            }
            Err(e) => tracing::warn!(error = %e, "no way to form up: the run starts on the slots"),
        }
    }

    /// Boat `sysid` leaves the formation (lost): the others go on without it.
    pub fn leave(&mut self, sysid: u8) {
        if let Some(i) = self.roles.usvs.iter().position(|s| *s == sysid) {
            self.formation.leave(i);
        }
    }

    /// Whether the formation can go on without boat `sysid`: it is a boat, and another boat
    /// is still in the formation.
    pub fn can_continue_without(&self, sysid: u8) -> bool {
        let Some(i) = self.roles.usvs.iter().position(|s| *s == sysid) else {
            return false;
        };
        self.formation
            .active()
            .iter()
            .enumerate()
            .any(|(k, a)| *a && k != i)
    }

    /// Boat `sysid` is back: it rejoins its slot from where it is now (its position in `reg`
    /// against the acting leader's). Returns the offset it rejoined from, for the record.
    pub fn rejoin(&mut self, sysid: u8, reg: &Registry) -> Result<[f64; 2], ConfigError> {
        let leader = self
            .formation
            .acting_leader()
            .and_then(|l| self.roles.usvs.get(l))
            .and_then(|id| reg.snapshot_usv(*id));
        let boat = reg.snapshot_usv(sysid);
        let (Some(leader), Some(boat)) = (leader, boat) else {
            return Err(ConfigError::Invalid(format!(
                "boat {sysid} or the leader has no position"
            )));
        };
        let at = self
            .formation
            .offset_of(boat.position(), leader.position())
            .ok_or_else(|| ConfigError::Invalid("no boat leads".into()))?;
        self.rejoin_at(sysid, [at.x, at.y])?;
        Ok([at.x, at.y])
    }

    /// Boat `sysid` rejoins its slot from the offset `at` (a replay of [`Self::rejoin`]).
    pub fn rejoin_at(&mut self, sysid: u8, at: [f64; 2]) -> Result<(), ConfigError> {
        let i = self
            .roles
            .usvs
            .iter()
            .position(|s| *s == sysid)
            .ok_or_else(|| ConfigError::Invalid(format!("no boat {sysid}")))?;
        self.formation.rejoin(i, Vector2::from(at))
    }

    /// The pace the reference is flown at (`Formation::pace`).
    pub fn pace(&self) -> f64 {
        self.formation.pace()
    }

    /// Whether a transition (a formation change, the forming up, a rejoin) is under way.
    pub fn in_transition(&self) -> bool {
        self.formation.transition().is_some()
    }

    /// How long the transition under way lasts in all (s), none without one.
    pub fn transition_s(&self) -> Option<f64> {
        self.formation.transition().map(|t| t.duration())
    }

    /// The smallest distance between two boats on the transition under way's plan (m).
    pub fn transition_separation_m(&self) -> Option<f64> {
        self.formation.transition().map(|t| t.min_distance())
    }

    /// The boats in the formation (formation order) and the one that leads.
    pub fn members(&self) -> (&[bool], Option<u8>) {
        let lead = self
            .formation
            .acting_leader()
            .and_then(|l| self.roles.usvs.get(l).copied());
        (self.formation.active(), lead)
    }

    /// A live formation change: the controller keeps its states; the UAV's funnel restarts
    /// from the new error (`Formation::set_formation`), with the formation's slew.
    pub fn set_formation(&mut self, def: &FormationDef) -> Result<(), ConfigError> {
        self.formation.set_formation(
            def.usv_offsets.iter().map(|o| Vector2::from(*o)).collect(),
            Vector2::from(def.uav_offset),
            def.altitude,
        )
    }

    /// How far (simulated s) a sample taken at `t` is carried forward at `now`: its age, plus
    /// the link's lead (`crate::timesync`: the uplink delay of the command and what the boot
    /// clock cannot see of the downlink), so the law computes for the state the vehicle will
    /// be in when the command reaches it. At most [`MAX_PREDICTION_S`]; 0 when unknown.
    fn age(&self, v: &Vehicle, t: Option<SampleTime>, now: Instant) -> f64 {
        let Some(t) = t else { return 0.0 };
        let (wall, lead) = if self.time_scale == 1.0 {
            (t.age_s(&v.boot_clock, now), v.round_trip.lead_s())
        } else {
            // Dated by its arrival: the lead measured against the vehicle's clock does not
            // apply; half the round trip stands for the uplink.
            (
                t.age_s(&Default::default(), now),
                v.round_trip.rtt_s().map(|r| r / 2.0),
            )
        };
        (wall + lead.unwrap_or(0.0)).min(MAX_PREDICTION_S) * self.time_scale
    }

    /// When the vehicle took a sample: on its own clock when known, else its arrival.
    fn taken(&self, v: &Vehicle, t: SampleTime) -> Instant {
        match v.boot_clock.instant(t.boot_ms) {
            Some(at) if self.time_scale == 1.0 && t.boot_ms > 0 => at.min(t.arrival),
            _ => t.arrival,
        }
    }

    /// The ages (position, attitude) of a vehicle's samples at `now`, its position taken at
    /// `position` ([`Vehicle::position_time`]).
    fn ages(&self, v: &Vehicle, position: Option<SampleTime>, now: Instant) -> (f64, f64) {
        (
            self.age(v, position, now),
            self.age(v, v.attitude_time, now),
        )
    }

    /// One consistent snapshot of the formation into `self.m`, each sample carried forward to
    /// `now`, or why there is none.
    fn snapshot(&mut self, reg: &Registry, now: Instant) -> Result<(), Missing> {
        let plane = reg.plane.as_ref();
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            let mut m = reg.snapshot_usv(id).ok_or(Missing::Usv(id))?;
            if let Some(v) = reg.get(id) {
                let position = v.position_time(plane);
                if let Some(t) = position {
                    let at = self.taken(v, t);
                    let f = &mut self.acc[i];
                    f.update(at, m.vel_ne, self.acc_tau_s, self.time_scale);
                    m.acc_ne = f.acc;
                }
                let (dt_p, dt_yaw) = self.ages(v, position, now);
                m = predict_usv(&m, dt_p, dt_yaw);
                // Only where the command is the force (in `velocity` the autopilot's loops
                // decide what acts), and on the vehicles' own clock.
                if self.time_scale == 1.0 && matches!(self.usv, UsvProfile::Force { .. }) {
                    let model = &self.formation.config().usv_model;
                    m = self.predictor.usv_forced(i, &m, model, now, dt_p);
                }
            }
            self.m.usvs[i] = m;
        }
        if let Some(id) = self.roles.uav {
            let m = reg.snapshot_uav(id).ok_or(Missing::Uav(id))?;
            self.m.uav = match reg.get(id) {
                Some(v) => {
                    let position = v.position_time(plane);
                    let (dt_p, dt_yaw) = self.ages(v, position, now);
                    let rate = v.attitude.map_or(0.0, |a| a.yaw_rate);
                    let mut q = predict_uav(&m, dt_p, rate, dt_yaw);
                    if self.time_scale == 1.0 && self.uav.thrust_is_thrust() {
                        let (u, model) = (
                            &self.formation.status().uav,
                            &self.formation.config().uav_model,
                        );
                        if let Some(t) = position {
                            let lead = v.round_trip.lead_s().unwrap_or(0.0);
                            let at = self.taken(v, t);
                            self.predictor
                                .observe_uav(at, lead, t.boot_ms, m.v, u, model);
                        }
                        let (dv, dp) = self.predictor.uav_forced(u, model, now, dt_p);
                        let miss = self.predictor.uav_miss();
                        q.v += dv + miss * dt_p;
                        q.p += dp + miss * (0.5 * dt_p * dt_p);
                    }
                    q
                }
                None => m,
            };
        }
        Ok(())
    }

    /// The control tick at `now`: the commands (vehicle, message) go to `out`. `fresh` is
    /// the failsafe's verdict on the samples: a pause sends neutral commands instead of a
    /// step; the boats not heard get theirs while the others are stepped.
    pub fn tick(
        &mut self,
        now: Instant,
        boot_ms: u32,
        reg: &Registry,
        fresh: &Freshness,
        out: &mut Vec<(u8, MavMessage)>,
    ) -> Tick {
        if let Err(why) = self.snapshot(reg, now) {
            return Tick::Skipped(why);
        }
        if let Some(why) = &fresh.pause {
            self.pause(now, why, boot_ms, out);
            return Tick::Paused;
        }
        self.hear(&fresh.unheard);
        if let Some((since, why)) = self.paused.take() {
            let s = now.duration_since(since).as_secs_f64();
            tracing::info!(paused_s = s, %why, "samples fresh again: control resumes");
            // The vehicles stood still meanwhile: the UAV's funnel restarts from its error.
            self.formation.restart_uav();
        }
        let dt_wall = match self.last_tick {
            Some(t) => now
                .duration_since(t)
                .as_secs_f64()
                .clamp(0.2 * self.nominal_dt, 5.0 * self.nominal_dt),
            None => self.nominal_dt,
        };
        self.last_tick = Some(now);
        let dt = dt_wall * self.time_scale;
        self.mission_t += dt;
        self.m.t = self.mission_t;
        self.formation.step(dt, &self.m, &mut self.cmd);
        self.ticks += 1;
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            if !self.roles.commands(id) {
                continue;
            }
            if self.formation.is_unheard(i) {
                out.push((id, self.usv.neutral(id, boot_ms)));
                self.predictor.sent_usv(i, now, Vector3::zeros());
            } else {
                let psi = self.m.usvs[i].eta.z;
                out.push((id, self.usv.command(id, boot_ms, &self.cmd.usvs[i], psi)));
                self.predictor.sent_usv(i, now, self.cmd.usvs[i].tau);
            }
        }
        if let Some(id) = self.roles.uav {
            let yaw = self.yaw_hold.unwrap_or(self.m.uav.yaw);
            out.push((id, self.uav.command(id, boot_ms, &self.cmd.uav, yaw)));
            self.predictor.sent_uav(now, self.cmd.uav.force);
        }
        Tick::Stepped
    }

    /// The boats not heard this tick (`unheard`, system ids) to the formation; a change
    /// logged.
    fn hear(&mut self, unheard: &[u8]) {
        for (i, id) in self.roles.usvs.iter().enumerate() {
            let now = unheard.contains(id);
            if self.formation.is_unheard(i) != now {
                if now {
                    tracing::warn!(sysid = id, "boat not heard: the others go on without it");
                } else {
                    tracing::info!(sysid = id, "boat heard again: its law resumes");
                }
                self.formation.set_unheard(i, now);
            }
        }
    }

    /// A tick without the controller: every vehicle's neutral command.
    fn pause(&mut self, now: Instant, why: &str, boot_ms: u32, out: &mut Vec<(u8, MavMessage)>) {
        match &mut self.paused {
            Some((_, w)) => why.clone_into(w),
            None => {
                tracing::warn!(%why, "stale sample: control paused, neutral commands");
                self.paused = Some((now, why.to_owned()));
            }
        }
        // The next step after the pause takes the nominal period, not the gap.
        self.last_tick = None;
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            if self.roles.commands(id) {
                out.push((id, self.usv.neutral(id, boot_ms)));
                self.predictor.sent_usv(i, now, Vector3::zeros());
            }
        }
        if let Some(id) = self.roles.uav {
            let yaw = self.yaw_hold.unwrap_or(self.m.uav.yaw);
            let hold = self.formation.uav_hold_force();
            out.push((id, self.uav.neutral(id, boot_ms, &hold, yaw)));
            self.predictor.sent_uav(now, hold);
        }
    }

    /// The telemetry update of the last tick (service time `t_s`): positions of the last
    /// snapshot, errors and estimates of the last step.
    pub fn telemetry(&self, t_s: f64) -> Telemetry {
        let st = self.formation.status();
        let m = &self.m;
        let usvs = self
            .roles
            .usvs
            .iter()
            .enumerate()
            .map(|(i, &sysid)| {
                let s = st.usvs.get(i).copied().unwrap_or_default();
                let c = self.cmd.usvs.get(i).copied().unwrap_or_default();
                UsvTelemetry {
                    sysid,
                    position_ned: [m.usvs[i].eta.x, m.usvs[i].eta.y],
                    yaw: m.usvs[i].eta.z,
                    desired_ned: [s.p_d.x, s.p_d.y],
                    error_m: s.e_p.norm(),
                    command: self.usv.telemetry(&c),
                }
            })
            .collect();
        let uav = self.roles.uav.map(|sysid| {
            let u = &st.uav;
            UavTelemetry {
                sysid,
                position: v3(m.uav.p),
                target: v3(u.target),
                error: v3(u.e),
                eps: v3(u.eps),
                path: v3(u.path),
                funnel: v3(u.funnel),
                rho_hat: v3(u.rho_hat),
                c_plus_d_hat: v3(u.c_hat + u.d_hat),
                force: v3(self.cmd.uav.force),
                clips: u.clips,
                reanchors: u.reanchors,
            }
        });
        Telemetry {
            t_s,
            state: MissionState::Running,
            usvs,
            uav,
        }
    }

    /// The last step as the experiment's observers see it (measurement, command, status).
    pub fn sample(&self) -> controller::experiment::Sample<'_> {
        controller::experiment::Sample {
            measurement: &self.m,
            command: &self.cmd,
            status: self.formation.status(),
            truth: Default::default(),
        }
    }
}

fn v3(v: nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}
