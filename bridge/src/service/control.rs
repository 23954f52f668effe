//! The control loop, sans-IO: one consistent snapshot of the registry, one
//! `controller::Formation::step`, each vehicle's command through its actuation profile, and
//! the telemetry update of the step. A tick whose samples the failsafe found stale sends the
//! neutral commands instead (the pause). Also the controller's construction from the mission
//! definition and the waypoint reference.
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

use controller::config::{FormationConfig, RhoRegressor};
use controller::reference::Reference;
use controller::status::FormationStatus;
use controller::types::{FormationCommand, FormationMeasurement, UavMeasurement};
use controller::Formation;
use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::{Vector2, Vector3};
use std::collections::VecDeque;
use tokio::time::{Duration, Instant};

use crate::config::Config;
use crate::mission::plan::Roles;
use crate::model::{
    FormationDef, MissionDef, MissionState, ReferenceDef, Telemetry, UavTelemetry, UsvTelemetry,
};
use crate::profile::{UavProfile, UsvProfile};
use crate::registry::{Registry, Vehicle};
use crate::service::model_error::ModelError;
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

/// The controller for a mission and formation.
pub fn build_formation(
    cfg: &Config,
    m: &MissionDef,
    f: &FormationDef,
) -> Result<Formation, String> {
    Formation::new(formation_config(cfg, m, f)).map_err(|e| e.to_string())
}

/// The bridge's least excitation of eq 48, as a fraction of the copter's weight: well above
/// what noise makes of a hover's lateral regressor (some 0.4 N on the 1 kg model under 20 %
/// loss and 50 +- 30 ms), well below its vertical one (the weight); a lateral manoeuvre of
/// 0.2 g or more is adapted.
pub const RHO_EXCITATION_OF_WEIGHT: f64 = 0.2;

/// The controller's configuration for a mission and formation: the paper's for the
/// mission's profile and case, with the mission's reference, the formation and what
/// `[controller]` overrides.
pub fn formation_config(cfg: &Config, m: &MissionDef, f: &FormationDef) -> FormationConfig {
    let c = &cfg.controller;
    let mut fc = FormationConfig::paper(m.profile, c.case.unwrap_or_default());
    fc.reference = match &m.reference {
        ReferenceDef::Circle {
            centre,
            radius,
            omega,
            phase,
        } => Reference::Circle {
            centre: Vector2::from(*centre),
            radius: *radius,
            omega: *omega,
            phase: *phase,
        },
        ReferenceDef::Line {
            start,
            heading,
            speed,
        } => Reference::Line {
            start: Vector2::from(*start),
            heading: *heading,
            speed: *speed,
        },
        // The leader is not commanded: its reference only feeds the (unused) leader loop.
        ReferenceDef::External {} => Reference::Hold {
            point: Vector2::zeros(),
        },
        ReferenceDef::Waypoints { points, speed } => waypoint_reference(points, *speed, 0.0).1,
    };
    fc.offsets = f.usv_offsets.iter().map(|o| Vector2::from(*o)).collect();
    fc.uav_offset = Vector2::from(f.uav_offset);
    fc.altitude = f.altitude;
    fc.saturation = m.saturation;
    fc.usv_output = UsvProfile::from_config(m, &cfg.scaling).controller_output();
    if let Some(l) = c.lookahead {
        fc.lookahead = l;
    }
    if let Some(sl) = c.slew {
        fc.slew = sl;
    }
    if let Some(g) = c.usv_gains {
        fc.usv_gains = g;
    }
    if let Some(g) = c.uav_gains {
        fc.uav_gains = g;
    }
    if let Some(p) = c.funnel {
        fc.funnel = p;
    }
    if let Some(l) = c.usv_limits {
        fc.usv_limits = l;
    }
    if let Some(l) = c.uav_limits {
        fc.uav_limits = l;
    }
    if let Some(t) = c.follower_target {
        fc.follower_target = t;
    }
    fc.rho_regressor = c.rho_regressor.unwrap_or(RhoRegressor::Feedforward);
    fc.rho_excitation_n = c
        .rho_excitation_n
        .unwrap_or(RHO_EXCITATION_OF_WEIGHT * fc.uav_model.mass * fc.uav_model.g);
    fc
}

/// The waypoint list as a piecewise reference: segment k (from point k to k + 1, entered at
/// T_k = the path length so far / speed) is the controller's `Line` through point k at T_k;
/// after the last point, `Hold` there. Returns the segment index (points.len() - 1 when
/// holding) and its reference at mission time `t`. The service switches the controller's
/// reference (`Formation::set_reference`) when the index changes.
pub fn waypoint_reference(points: &[[f64; 2]], speed: f64, t: f64) -> (usize, Reference) {
    let Some(last) = points.last() else {
        return (
            0,
            Reference::Hold {
                point: Vector2::zeros(),
            },
        );
    };
    let mut t_k = 0.0;
    for (k, w) in points.windows(2).enumerate() {
        let (a, b) = (Vector2::from(w[0]), Vector2::from(w[1]));
        let d = (b - a).norm();
        let dt = if speed > 0.0 {
            d / speed
        } else {
            f64::INFINITY
        };
        if d > 1e-9 && t < t_k + dt {
            let heading = (b.y - a.y).atan2(b.x - a.x);
            let dir = (b - a) / d;
            return (
                k,
                Reference::Line {
                    start: a - dir * (speed * t_k),
                    heading,
                    speed,
                },
            );
        }
        t_k += dt;
    }
    (
        points.len() - 1,
        Reference::Hold {
            point: Vector2::from(*last),
        },
    )
}

/// What a tick did.
#[derive(Debug, Clone, PartialEq)]
pub enum Tick {
    /// No consistent snapshot yet (a vehicle without a position or attitude): nothing sent.
    Skipped(String),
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
    waypoints: Option<(Vec<[f64; 2]>, f64)>,
    formation: Formation,
    cmd: FormationCommand,
    /// The last snapshot (mission time included).
    m: FormationMeasurement,
    mission_t: f64,
    last_tick: Option<Instant>,
    acc: Vec<AccFilter>,
    /// The copter's yaw, held from the start of the run.
    yaw_hold: Option<f64>,
    /// The waypoint segment the controller's reference is on.
    waypoint: Option<usize>,
    /// The control pause of a stale sample: since when, and why.
    paused: Option<(Instant, String)>,
    ticks: u64,
    /// The UAV's forces sent over the last [`MAX_PREDICTION_S`] (when, force): what acts on
    /// the copter between a sample and the command's effect.
    uav_sent: VecDeque<(Instant, Vector3<f64>)>,
    /// Each boat's tau sent over the last [`MAX_PREDICTION_S`] (when, tau), likewise.
    usv_sent: Vec<VecDeque<(Instant, Vector3<f64>)>>,
    /// What the copter's model misses, from its samples: added to the forces' prediction.
    uav_model_error: ModelError,
}

impl ControlLoop {
    /// The loop of `mission` flying `formation`, for the vehicles of `roles`.
    pub fn new(
        cfg: &Config,
        mission: &MissionDef,
        formation: &FormationDef,
        roles: Roles,
    ) -> Result<Self, String> {
        let n = roles.usvs.len();
        let waypoints = match &mission.reference {
            ReferenceDef::Waypoints { points, speed } => Some((points.clone(), *speed)),
            _ => None,
        };
        Ok(Self {
            usv: UsvProfile::from_config(mission, &cfg.scaling),
            uav: UavProfile::from_config(mission, &cfg.scaling),
            nominal_dt: 1.0 / mission.control_rate_hz,
            time_scale: cfg.time_scale,
            acc_tau_s: cfg.controller.acc_filter_s,
            waypoints,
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
            waypoint: None,
            paused: None,
            ticks: 0,
            uav_sent: VecDeque::new(),
            usv_sent: vec![VecDeque::new(); n],
            uav_model_error: ModelError::default(),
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
        }
        for a in &mut self.acc {
            *a = AccFilter::default();
        }
        self.last_tick = None;
        self.paused = None;
        self.uav_sent.clear();
        self.uav_model_error.reset();
        for h in &mut self.usv_sent {
            h.clear();
        }
        self.yaw_hold = self
            .roles
            .uav
            .and_then(|id| reg.get(id))
            .and_then(|v| v.yaw());
    }

    /// A live formation change: the controller keeps its states; the UAV's funnel restarts
    /// from the new error (`Formation::set_formation`), with the formation's slew.
    pub fn set_formation(&mut self, def: &FormationDef) -> Result<(), String> {
        self.formation
            .set_formation(
                def.usv_offsets.iter().map(|o| Vector2::from(*o)).collect(),
                Vector2::from(def.uav_offset),
                def.altitude,
            )
            .map_err(|e| e.to_string())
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
    fn snapshot(&mut self, reg: &Registry, now: Instant) -> Result<(), String> {
        let plane = reg.plane.as_ref();
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            let mut m = reg
                .snapshot_usv(id)
                .ok_or_else(|| format!("no measurement of USV {id}"))?;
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
                    m = self.usv_forced(i, &m, now, dt_p);
                }
            }
            self.m.usvs[i] = m;
        }
        if let Some(id) = self.roles.uav {
            let m = reg
                .snapshot_uav(id)
                .ok_or_else(|| format!("no measurement of UAV {id}"))?;
            self.m.uav = match reg.get(id) {
                Some(v) => {
                    let position = v.position_time(plane);
                    let (dt_p, dt_yaw) = self.ages(v, position, now);
                    let rate = v.attitude.map_or(0.0, |a| a.yaw_rate);
                    let mut q = predict_uav(&m, dt_p, rate, dt_yaw);
                    if self.time_scale == 1.0 && self.uav.thrust_is_thrust() {
                        if let Some(t) = position {
                            self.observe_uav_model(v, t, &m);
                        }
                        let (dv, dp) = self.uav_forced(now, dt_p);
                        let miss = self.uav_model_error.acc();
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

    /// What the forces sent over the last `horizon_s` add to the copter's velocity and
    /// position by the time the command computed at `now` takes effect (eq 10's model as
    /// the law knows it: m dv/dt = rhohat ⊙ F + chat + dhat - m g e3, with the estimates of
    /// the last step). A sample `horizon_s` old (lead included) shows the copter before the
    /// forces sent since `now - horizon_s` took effect; each held until the next. With no
    /// force sent before the horizon began, the part before the first is not counted.
    fn uav_forced(&self, now: Instant, horizon_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        uav_forced(
            &self.uav_sent,
            &self.formation.status().uav,
            &self.formation.config().uav_model,
            now,
            horizon_s,
        )
    }

    /// The copter's sample `m` (as measured, not carried forward, taken at `t`) against what
    /// the model made of the forces that acted since its previous sample (`ModelError`). The
    /// forces that acted up to a sample were sent until one lead before it was taken.
    fn observe_uav_model(&mut self, v: &Vehicle, t: SampleTime, m: &UavMeasurement) {
        let at = self.taken(v, t);
        let lead = v.round_trip.lead_s().unwrap_or(0.0);
        let sent = &self.uav_sent;
        let u = &self.formation.status().uav;
        let model = &self.formation.config().uav_model;
        self.uav_model_error.update(t.boot_ms, m.v, |dt| {
            let to = before(at, lead)?;
            modelled_dv(sent, u, model, before(to, dt)?, to)
        });
    }

    /// A boat's measurement `m` (already carried forward `horizon_s` with its velocity) with
    /// what the tau sent to it over the last `horizon_s` adds by the time the command
    /// computed at `now` takes effect, as the law's model has it (M dnu/dt = tau - D nu,
    /// eq 1 without the Coriolis terms): body velocity, ground velocity, position and
    /// heading.
    fn usv_forced(
        &self,
        i: usize,
        m: &controller::types::UsvMeasurement,
        now: Instant,
        horizon_s: f64,
    ) -> controller::types::UsvMeasurement {
        let mut out = *m;
        let Some(sent) = self.usv_sent.get(i) else {
            return out;
        };
        let model = &self.formation.config().usv_model;
        if model.mass.iter().any(|&x| x <= 0.0) {
            return out;
        }
        let (mut nu, mut dp_body, mut dpsi) = (m.nu, Vector2::zeros(), 0.0);
        for (dt, left, tau) in held(sent, now, horizon_s) {
            let dnu = (tau - model.damping.component_mul(&nu)).component_div(&model.mass) * dt;
            if !dnu.iter().all(|x| x.is_finite()) {
                continue;
            }
            nu += dnu;
            // The part of the velocity the constant-velocity prediction did not carry.
            dp_body += Vector2::new(dnu.x, dnu.y) * left;
            dpsi += dnu.z * left;
        }
        let psi = m.eta.z;
        let (c, sn) = (psi.cos(), psi.sin());
        let rot = |b: Vector2<f64>| Vector2::new(c * b.x - sn * b.y, sn * b.x + c * b.y);
        let dv_ne = rot(Vector2::new(nu.x - m.nu.x, nu.y - m.nu.y));
        let dp_ne = rot(dp_body);
        out.nu = nu;
        out.vel_ne += dv_ne;
        out.eta.x += dp_ne.x;
        out.eta.y += dp_ne.y;
        out.eta.z += dpsi;
        out
    }

    /// A force sent to the copter at `now`; those older than the longest prediction go
    /// (but the one in force at its start stays).
    fn sent_uav(&mut self, now: Instant, force: Vector3<f64>) {
        remember(&mut self.uav_sent, now, force);
    }

    /// The control tick at `now`: the commands (vehicle, message) go to `out`. `stale` is
    /// the failsafe's verdict on the samples (the first too old, and how old): the tick then
    /// sends neutral commands instead of a step.
    pub fn tick(
        &mut self,
        now: Instant,
        boot_ms: u32,
        reg: &Registry,
        stale: Option<String>,
        out: &mut Vec<(u8, MavMessage)>,
    ) -> Tick {
        if let Err(why) = self.snapshot(reg, now) {
            return Tick::Skipped(why);
        }
        if let Some(why) = stale {
            self.pause(now, why, boot_ms, out);
            return Tick::Paused;
        }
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
        if let Some((points, speed)) = &self.waypoints {
            let (k, r) = waypoint_reference(points, *speed, self.mission_t);
            if Some(k) != self.waypoint {
                tracing::info!(segment = k, "waypoint segment");
                self.formation.set_reference(r);
                self.waypoint = Some(k);
            }
        }
        self.m.t = self.mission_t;
        self.formation.step(dt, &self.m, &mut self.cmd);
        self.ticks += 1;
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            if self.roles.commands(id) {
                let psi = self.m.usvs[i].eta.z;
                out.push((id, self.usv.command(id, boot_ms, &self.cmd.usvs[i], psi)));
                if let Some(h) = self.usv_sent.get_mut(i) {
                    remember(h, now, self.cmd.usvs[i].tau);
                }
            }
        }
        if let Some(id) = self.roles.uav {
            let yaw = self.yaw_hold.unwrap_or(self.m.uav.yaw);
            out.push((id, self.uav.command(id, boot_ms, &self.cmd.uav, yaw)));
            self.sent_uav(now, self.cmd.uav.force);
        }
        Tick::Stepped
    }

    /// A tick without the controller: every vehicle's neutral command.
    fn pause(&mut self, now: Instant, why: String, boot_ms: u32, out: &mut Vec<(u8, MavMessage)>) {
        match &mut self.paused {
            Some((_, w)) => *w = why,
            None => {
                tracing::warn!(%why, "stale sample: control paused, neutral commands");
                self.paused = Some((now, why));
            }
        }
        // The next step after the pause takes the nominal period, not the gap.
        self.last_tick = None;
        for (i, &id) in self.roles.usvs.iter().enumerate() {
            if self.roles.commands(id) {
                out.push((id, self.usv.neutral(id, boot_ms)));
                if let Some(h) = self.usv_sent.get_mut(i) {
                    remember(h, now, Vector3::zeros());
                }
            }
        }
        if let Some(id) = self.roles.uav {
            let yaw = self.yaw_hold.unwrap_or(self.m.uav.yaw);
            let hold = self.formation.uav_hold_force();
            out.push((id, self.uav.neutral(id, boot_ms, &hold, yaw)));
            self.sent_uav(now, hold);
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

/// Whether the law's model of the copter is there: a mass, and estimates (before the
/// first step rhohat is 0).
fn modelled(u: &controller::status::UavStatus, model: &controller::config::UavModel) -> bool {
    model.mass > 0.0 && u.rho_hat.iter().all(|&r| r > 0.0)
}

/// [`ControlLoop::uav_forced`] on the forces `sent`, the estimates of `u` and `model`.
fn uav_forced(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    u: &controller::status::UavStatus,
    model: &controller::config::UavModel,
    now: Instant,
    horizon_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (mut dv, mut dp) = (Vector3::zeros(), Vector3::zeros());
    if !modelled(u, model) {
        return (dv, dp);
    }
    let acc = |f: &Vector3<f64>| {
        (u.rho_hat.component_mul(f) + u.c_hat + u.d_hat) / model.mass
            - Vector3::new(0.0, 0.0, model.g)
    };
    for (dt, left, f) in held(sent, now, horizon_s) {
        let a = acc(f);
        if a.iter().all(|x| x.is_finite()) {
            dv += a * dt;
            dp += a * dt * left;
        }
    }
    (dv, dp)
}

/// The copter's velocity change from `from` to `to` (send times) on the forces `sent`
/// then, the estimates of `u` and `model` (None: the force in effect at `from` is not
/// known, or there are no estimates yet).
fn modelled_dv(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    u: &controller::status::UavStatus,
    model: &controller::config::UavModel,
    from: Instant,
    to: Instant,
) -> Option<Vector3<f64>> {
    let known = sent.front().is_some_and(|(t, _)| *t <= from);
    (known && modelled(u, model)).then(|| {
        let h = to.saturating_duration_since(from).as_secs_f64();
        uav_forced(sent, u, model, to, h).0
    })
}

/// The values `sent` held over the last `horizon_s` before `now`, each until the next:
/// (how long it was held inside the horizon (s), from the middle of that to `now` (s), the
/// value).
fn held(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    now: Instant,
    horizon_s: f64,
) -> impl Iterator<Item = (f64, f64, &Vector3<f64>)> {
    let start = before(now, horizon_s.clamp(0.0, MAX_PREDICTION_S));
    sent.iter().enumerate().filter_map(move |(k, (at, value))| {
        let until = sent.get(k + 1).map_or(now, |(t, _)| *t).min(now);
        let from = (*at).max(start?);
        (until > from).then(|| {
            let mid = from + (until - from) / 2;
            (
                (until - from).as_secs_f64(),
                now.saturating_duration_since(mid).as_secs_f64(),
                value,
            )
        })
    })
}

/// The instant `s` seconds before `t`, if `s` is a time and the clock goes back that far.
fn before(t: Instant, s: f64) -> Option<Instant> {
    if !(s.is_finite() && s >= 0.0) {
        return None;
    }
    t.checked_sub(Duration::from_secs_f64(s))
}

/// `value` sent at `now` into `sent`; those older than the longest prediction go (but the
/// one in force at its start stays).
fn remember(sent: &mut VecDeque<(Instant, Vector3<f64>)>, now: Instant, value: Vector3<f64>) {
    sent.push_back((now, value));
    let horizon = Duration::from_secs_f64(MAX_PREDICTION_S);
    while sent
        .get(1)
        .is_some_and(|(t, _)| now.saturating_duration_since(*t) > horizon)
    {
        sent.pop_front();
    }
}

fn v3(v: nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forces_sent_within_the_horizon_carry_the_copter() {
        let model = controller::config::UavModel { mass: 2.0, g: 9.8 };
        let mut u = controller::status::UavStatus::default();
        let t0 = Instant::now();
        let now = t0 + Duration::from_millis(100);
        let mut sent = VecDeque::new();
        remember(&mut sent, t0, Vector3::new(1.0, 0.0, 0.0));
        // No step yet, no estimates: nothing is added.
        assert_eq!(
            uav_forced(&sent, &u, &model, now, 0.1),
            (Vector3::zeros(), Vector3::zeros())
        );
        u.rho_hat = Vector3::new(0.5, 0.5, 0.8);
        u.c_hat = Vector3::new(0.0, 0.0, 0.4);
        let hover = Vector3::new(0.0, 0.0, (2.0 * 9.8 - 0.4) / 0.8);
        sent.clear();
        // 2 m/s^2 north (4 N at efficiency 0.5 on 2 kg) for 50 ms, then the hover.
        remember(&mut sent, t0, hover + Vector3::new(8.0, 0.0, 0.0));
        remember(&mut sent, t0 + Duration::from_millis(50), hover);
        let (dv, dp) = uav_forced(&sent, &u, &model, now, 0.1);
        assert!((dv - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-9, "{dv}");
        // Its velocity change acts for the 75 ms left from the middle of the push.
        assert!((dp - Vector3::new(0.0075, 0.0, 0.0)).norm() < 1e-9, "{dp}");
        // A horizon that begins after the push sees only the hover: nothing.
        let (dv, dp) = uav_forced(&sent, &u, &model, now, 0.04);
        assert!(dv.norm() < 1e-9 && dp.norm() < 1e-9, "{dv} {dp}");
        // Older forces than the longest prediction are dropped, but the one in force stays.
        remember(&mut sent, t0 + Duration::from_secs(2), hover);
        let kept: Vec<Instant> = sent.iter().map(|(t, _)| *t).collect();
        assert_eq!(
            kept,
            [t0 + Duration::from_millis(50), t0 + Duration::from_secs(2)]
        );
    }

    #[test]
    fn the_modelled_velocity_change_needs_the_force_in_effect_and_estimates() {
        let model = controller::config::UavModel { mass: 2.0, g: 9.8 };
        let mut u = controller::status::UavStatus::default();
        let t0 = Instant::now();
        let ms = |k: u64| t0 + Duration::from_millis(k);
        let mut sent = VecDeque::new();
        remember(&mut sent, t0, Vector3::new(4.0, 0.0, 2.0 * 9.8));
        // No estimates yet.
        assert_eq!(modelled_dv(&sent, &u, &model, ms(10), ms(20)), None);
        u.rho_hat = Vector3::repeat(1.0);
        // 4 N north on 2 kg for 10 ms, the weight balanced.
        let dv = modelled_dv(&sent, &u, &model, ms(10), ms(20)).expect("known");
        assert!((dv - Vector3::new(0.02, 0.0, 0.0)).norm() < 1e-12, "{dv}");
        // An interval that begins before the first force sent is not known.
        let before_first = t0.checked_sub(Duration::from_millis(5)).expect("clock");
        assert_eq!(modelled_dv(&sent, &u, &model, before_first, ms(20)), None);
    }

    #[test]
    fn waypoints_are_lines_in_time_then_hold() {
        let pts = [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]];
        let (k, r) = waypoint_reference(&pts, 1.0, 3.0);
        assert_eq!(k, 0);
        assert!((r.sample(3.0).p - Vector2::new(3.0, 0.0)).norm() < 1e-12);
        let (k, r) = waypoint_reference(&pts, 1.0, 12.0);
        assert_eq!(k, 1);
        // Continuous at the corner (t = 10 s) and on the second leg at 12 s.
        assert!((r.sample(10.0).p - Vector2::new(10.0, 0.0)).norm() < 1e-9);
        assert!((r.sample(12.0).p - Vector2::new(10.0, 2.0)).norm() < 1e-9);
        let (k, r) = waypoint_reference(&pts, 1.0, 100.0);
        assert_eq!(k, 2);
        assert_eq!(r.sample(100.0).p, Vector2::new(10.0, 5.0));
        let (k, _) = waypoint_reference(&[[1.0, 1.0]], 1.0, 0.0);
        assert_eq!(k, 0);
    }
}
