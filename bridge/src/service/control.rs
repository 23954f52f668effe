//! The fixed-rate control step: one consistent snapshot of the registry, one
//! `controller::Formation::step`, each vehicle's command through its actuation adapter,
//! the CSV row and the telemetry frame; a tick whose samples are older than
//! `failsafe.fresh_s` sends neutral commands instead (the pause). Also the controller's
//! construction from the mission definition, and the step lists of preparing, holding and
//! stopping.

use std::sync::Arc;

use controller::config::FormationConfig;
use controller::reference::Reference;
use controller::types::{FormationMeasurement, UavMeasurement};
use controller::Formation;
use nalgebra::Vector2;
use tokio::time::Instant;

use crate::adapters;
use crate::config::Config;
use crate::config::{UavStop, UsvStop};
use crate::firmware::{self, Mode};
use crate::handle::{
    FormationDef, MissionDef, MissionState, ReferenceDef, TelemetryFrame, UavActuation, UavFrame,
    UsvActuation, UsvFrame,
};
use crate::mission::prepare::{Job, Step};
use crate::mission::watch::Expect;

use super::core::{Core, JobPurpose};

/// The `attitude` profile's GUID_OPTIONS bit 3 set (preparing) or cleared (stopping).
fn thrust_as_thrust(on: bool) -> Step {
    Step::Param {
        name: "GUID_OPTIONS",
        bit: firmware::GUID_OPTIONS_THRUST,
        on,
    }
}

/// The controller for a mission and formation.
pub fn build_formation(
    cfg: &Config,
    m: &MissionDef,
    f: &FormationDef,
) -> Result<Formation, String> {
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
        ReferenceDef::External => Reference::Hold {
            point: Vector2::zeros(),
        },
        ReferenceDef::Waypoints { points, speed } => waypoint_reference(points, *speed, 0.0).1,
    };
    fc.offsets = f.usv_offsets.iter().map(|o| Vector2::from(*o)).collect();
    fc.uav_offset = Vector2::from(f.uav_offset);
    fc.altitude = f.altitude;
    fc.saturation = m.saturation;
    if m.usv_actuation == UsvActuation::Velocity
        && cfg.scaling.rover_velocity == crate::adapters::RoverVelocityMode::TurnRate
    {
        fc.usv_output = controller::config::UsvOutput::SpeedTurnRate;
    }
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
    Formation::new(fc).map_err(|e| e.to_string())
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

/// The controller CSV's columns.
pub fn csv_header(usvs: usize, uav: bool) -> Vec<String> {
    let mut h = vec!["t_s".to_string(), "mission_t_s".to_string()];
    for i in 0..usvs {
        for c in [
            "x", "y", "psi", "xd", "yd", "err", "cmd0", "cmd1", "cmd2", "dhat_p_x", "dhat_p_y",
        ] {
            h.push(format!("usv{i}_{c}"));
        }
    }
    if uav {
        for c in [
            "p", "target", "e", "eps", "funnel", "rho_hat", "cd_hat", "force", "alpha_f",
        ] {
            for a in ["x", "y", "z"] {
                h.push(format!("uav_{c}_{a}"));
            }
        }
        h.push("uav_clips".into());
        h.push("uav_reanchors".into());
    }
    h
}

fn v3(v: nalgebra::Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Core {
    fn external_leader(&self) -> bool {
        matches!(self.mission.reference, ReferenceDef::External)
    }

    /// The mode vehicle `sysid` is flown in, or none for an external leader (driven by its
    /// own autopilot or a person, only watched).
    fn control_mode(&self, sysid: u8) -> Option<Mode> {
        if Some(sysid) == self.uav_id {
            return Some(firmware::COPTER_GUIDED);
        }
        if self.external_leader() && self.usv_ids.first() == Some(&sysid) {
            return None;
        }
        Some(match self.mission.usv_actuation {
            UsvActuation::Velocity => firmware::ROVER_GUIDED,
            UsvActuation::Force => firmware::ROVER_MANUAL,
        })
    }

    /// The steps that put vehicle `sysid` under control.
    fn prepare_steps(&self, sysid: u8) -> Vec<Step> {
        let mut steps = vec![Step::Telemetry];
        let Some(mode) = self.control_mode(sysid) else {
            return steps;
        };
        steps.push(Step::Mode(mode));
        if Some(sysid) == self.uav_id && self.mission.uav_actuation == UavActuation::Attitude {
            steps.push(thrust_as_thrust(true));
        }
        steps.push(Step::Arm);
        if Some(sysid) == self.uav_id {
            // A copter already flying (a resume, a start while an earlier stop still lands
            // it) is not asked to take off (ArduCopter refuses): it climbs under the law.
            let flying = self
                .registry
                .get(sysid)
                .is_some_and(|v| v.armed && v.height().is_some_and(|h| h > 1.0));
            if !flying {
                steps.push(Step::Takeoff {
                    altitude: self.formation_def.altitude,
                });
            }
        }
        steps
    }

    /// Starts preparing every vehicle (a start, or a resume after a hold).
    pub fn start_prepare_jobs(&mut self, resume: bool) {
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        self.jobs = ids
            .into_iter()
            .map(|id| Job::new(id, self.prepare_steps(id)))
            .collect();
        self.purpose = JobPurpose::Prepare { resume };
        if !resume {
            self.vehicle_alarms.clear();
        }
    }

    /// LOITER for `sysid` (copter or boat); none for an external leader.
    fn hold_job(&self, sysid: u8) -> Option<Job> {
        self.control_mode(sysid)?;
        let mode = if Some(sysid) == self.uav_id {
            firmware::COPTER_LOITER
        } else {
            firmware::ROVER_LOITER
        };
        Some(Job::new(sysid, vec![Step::Mode(mode)]))
    }

    /// Holding: boats LOITER (hold position), the copter LOITER (holds position and
    /// altitude). Lost vehicles are left alone until they are back.
    pub fn start_hold_jobs(&mut self) {
        self.jobs = self
            .registry
            .vehicles
            .iter()
            .filter(|v| !v.lost)
            .filter_map(|v| self.hold_job(v.sysid))
            .collect();
        self.purpose = JobPurpose::BestEffort;
    }

    /// A vehicle back while holding joins the hold.
    pub fn hold_job_for(&mut self, sysid: u8) {
        if let Some(j) = self.hold_job(sysid) {
            self.jobs.retain(|j| j.sysid != sysid);
            self.jobs.push(j);
        }
    }

    /// The steps that leave vehicle `sysid` safe when the mission stops (`[stop]`): boats
    /// HOLD and, by default, are disarmed once slow; the copter lands (LAND, until it
    /// disarms itself) or returns (RTL); GUID_OPTIONS is given back its thrust bit.
    fn stop_steps(&self, sysid: u8) -> Vec<Step> {
        if self.control_mode(sysid).is_none() {
            return Vec::new();
        }
        let stop = &self.cfg.stop;
        if Some(sysid) == self.uav_id {
            let mut steps = match stop.uav {
                UavStop::Land => vec![Step::Mode(firmware::COPTER_LAND), Step::Disarmed],
                UavStop::Rtl => vec![Step::Mode(firmware::COPTER_RTL)],
            };
            if self.mission.uav_actuation == UavActuation::Attitude {
                steps.push(thrust_as_thrust(false));
            }
            return steps;
        }
        match stop.usv {
            UsvStop::Hold => vec![Step::Mode(firmware::ROVER_HOLD)],
            UsvStop::Disarm => vec![
                Step::Mode(firmware::ROVER_HOLD),
                Step::Slow {
                    speed: stop.slow_m_s,
                },
                Step::Disarm,
            ],
            UsvStop::Rtl => vec![Step::Mode(firmware::ROVER_RTL)],
        }
    }

    /// Stopped (by the operator or at shutdown): every vehicle that is armed to its safe
    /// state. A disarmed one is left as it is.
    pub fn start_stop_jobs(&mut self) {
        self.jobs = self
            .registry
            .vehicles
            .iter()
            .filter(|v| v.armed)
            .map(|v| Job::new(v.sysid, self.stop_steps(v.sysid)))
            .collect();
        self.purpose = JobPurpose::BestEffort;
    }

    /// Every vehicle is prepared: the control loop takes over, and each vehicle is watched.
    pub fn enter_running(&mut self, resume: bool) {
        if resume {
            // Funnel and path restart from the current error at the next step; the mission
            // time (and so the reference) continues from where it was held.
            self.formation.restart_uav();
        } else {
            self.mission_t = 0.0;
        }
        for a in &mut self.acc {
            a.reset();
        }
        self.last_tick = None;
        self.paused = None;
        self.uav_yaw_hold = self
            .uav_id
            .and_then(|id| self.registry.get(id))
            .and_then(|v| v.yaw());
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        self.watch = ids
            .into_iter()
            .filter_map(|sysid| {
                Some(Expect {
                    sysid,
                    mode: self.control_mode(sysid)?,
                    airborne: Some(sysid) == self.uav_id,
                })
            })
            .collect();
        self.watch_since = Instant::now();
        let why = if resume { "resumed" } else { "prepared" };
        self.transition(crate::mission::state::Event::Prepared, Some(why.into()));
    }

    /// One consistent snapshot of the formation, or why there is none.
    fn snapshot(&mut self) -> Result<FormationMeasurement, String> {
        let mut usvs = Vec::with_capacity(self.usv_ids.len());
        let tau = self.cfg.controller.acc_filter_s;
        let scale = self.cfg.time_scale;
        for (i, &id) in self.usv_ids.iter().enumerate() {
            let mut m = self
                .registry
                .snapshot_usv(id)
                .ok_or_else(|| format!("no measurement of USV {id}"))?;
            if let Some(l) = self.registry.get(id).and_then(|v| v.local) {
                let f = &mut self.acc[i];
                f.update(l.at, m.vel_ne, tau, scale);
                m.acc_ne = f.acc;
            }
            usvs.push(m);
        }
        let uav = match self.uav_id {
            Some(id) => self
                .registry
                .snapshot_uav(id)
                .ok_or_else(|| format!("no measurement of UAV {id}"))?,
            None => UavMeasurement::default(),
        };
        Ok(FormationMeasurement {
            t: self.mission_t,
            usvs,
            uav,
        })
    }

    /// The control tick.
    pub fn on_tick(&mut self) {
        let now = Instant::now();
        if self.state != MissionState::Running {
            self.idle_telemetry(now);
            return;
        }
        let nominal = 1.0 / self.mission.control_rate_hz;
        let dt_wall = match self.last_tick {
            Some(t) => now
                .duration_since(t)
                .as_secs_f64()
                .clamp(0.2 * nominal, 5.0 * nominal),
            None => nominal,
        };
        let m = match self.snapshot() {
            Ok(m) => m,
            Err(why) => {
                tracing::debug!(%why, "tick skipped");
                return;
            }
        };
        if let Some(why) = self.stale_sample(now) {
            self.pause(now, why, &m);
            return;
        }
        if let Some((since, why)) = self.paused.take() {
            let s = now.duration_since(since).as_secs_f64();
            tracing::info!(paused_s = s, %why, "samples fresh again: control resumes");
            // The vehicles stood still meanwhile: the UAV's funnel restarts from its error.
            self.formation.restart_uav();
        }
        self.last_tick = Some(now);
        let dt = dt_wall * self.cfg.time_scale;
        self.mission_t += dt;
        if let ReferenceDef::Waypoints { points, speed } = &self.mission.reference {
            let (k, r) = waypoint_reference(points, *speed, self.mission_t);
            if Some(k) != self.waypoint {
                tracing::info!(segment = k, "waypoint segment");
                self.formation.set_reference(r);
                self.waypoint = Some(k);
            }
        }
        let m = FormationMeasurement {
            t: self.mission_t,
            ..m
        };
        let mut cmd = std::mem::take(&mut self.cmd);
        self.formation.step(dt, &m, &mut cmd);
        self.ticks += 1;
        let boot = self.boot_ms();
        let external = self.external_leader();
        let tau_max = self.cfg.scaling.usv_tau_max;
        let ids = self.usv_ids.clone();
        for (i, &id) in ids.iter().enumerate() {
            if external && i == 0 {
                continue;
            }
            let c = &cmd.usvs[i];
            let msg = match self.mission.usv_actuation {
                UsvActuation::Velocity => adapters::usv_velocity_command(
                    self.cfg.scaling.rover_velocity,
                    id,
                    boot,
                    c,
                    m.usvs[i].eta.z,
                ),
                UsvActuation::Force => adapters::usv_force(id, &c.tau, &tau_max),
            };
            self.send_to(id, &msg);
        }
        if let Some(id) = self.uav_id {
            let yaw = self.uav_yaw_hold.unwrap_or(m.uav.yaw);
            let msg = match self.mission.uav_actuation {
                UavActuation::Attitude => adapters::uav_attitude(
                    id,
                    boot,
                    &cmd.uav.force,
                    yaw,
                    self.cfg.scaling.uav_thrust_max_n,
                ),
                UavActuation::Velocity => adapters::uav_velocity(id, boot, &cmd.uav.velocity),
            };
            self.send_to(id, &msg);
        }
        self.cmd = cmd;
        let frame = self.telemetry_frame(now, &m);
        self.record_row(now, &m, &frame);
        self.last_frame = Some(frame.clone());
        if self.telemetry_due(now) {
            let _ = self.telemetry_tx.send(Arc::new(frame));
        }
    }

    /// Whether a telemetry frame is due at `now` (at `telemetry_rate_hz`); if so, the next
    /// one is scheduled.
    fn telemetry_due(&mut self, now: Instant) -> bool {
        if now < self.next_telemetry {
            return false;
        }
        self.next_telemetry =
            now + std::time::Duration::from_secs_f64(1.0 / self.mission.telemetry_rate_hz);
        true
    }

    /// The first controlled vehicle whose position or attitude is older than its freshness
    /// limit at `now`, and how old. The limit is `failsafe.fresh_s`, or three periods of the
    /// rate the autopilot accepted for the stream when that is longer (a vehicle that only
    /// streams at 5 Hz is not paused between its samples).
    fn stale_sample(&self, now: Instant) -> Option<String> {
        let ids = self.usv_ids.iter().chain(self.uav_id.iter());
        for &id in ids {
            let v = self.registry.get(id)?;
            let streams = self.streams.get(&id);
            for (what, mid, at) in [
                (
                    "position",
                    crate::mavmsg::id::LOCAL_POSITION_NED,
                    v.last_position,
                ),
                ("attitude", crate::mavmsg::id::ATTITUDE, v.attitude_at),
            ] {
                let period = streams
                    .and_then(|s| s.accepted(mid))
                    .map_or(0.0, |hz| 3.0 / hz);
                let limit = self
                    .cfg
                    .failsafe
                    .fresh_s
                    .max(period)
                    .min(self.cfg.failsafe.stale_s);
                let age = at.map_or(f64::INFINITY, |t| now.duration_since(t).as_secs_f64());
                if age > limit {
                    return Some(format!("vehicle {id}: {what} {age:.2} s old"));
                }
            }
        }
        None
    }

    /// A tick without the controller: every vehicle's neutral command, the telemetry of
    /// the last step's errors at the current positions.
    fn pause(&mut self, now: Instant, why: String, m: &FormationMeasurement) {
        match &mut self.paused {
            Some((_, w)) => *w = why,
            None => {
                tracing::warn!(%why, "stale sample: control paused, neutral commands");
                self.paused = Some((now, why));
            }
        }
        // The next step after the pause takes the nominal period, not the gap.
        self.last_tick = None;
        let boot = self.boot_ms();
        let external = self.external_leader();
        let ids = self.usv_ids.clone();
        for (i, &id) in ids.iter().enumerate() {
            if external && i == 0 {
                continue;
            }
            let msg = match self.mission.usv_actuation {
                UsvActuation::Velocity => adapters::usv_speed_turn_rate(id, boot, 0.0, 0.0),
                UsvActuation::Force => adapters::usv_force(
                    id,
                    &nalgebra::Vector3::zeros(),
                    &self.cfg.scaling.usv_tau_max,
                ),
            };
            self.send_to(id, &msg);
        }
        if let Some(id) = self.uav_id {
            let msg = match self.mission.uav_actuation {
                UavActuation::Velocity => {
                    adapters::uav_velocity(id, boot, &nalgebra::Vector3::zeros())
                }
                UavActuation::Attitude => adapters::uav_attitude(
                    id,
                    boot,
                    &self.formation.uav_hold_force(),
                    self.uav_yaw_hold.unwrap_or(m.uav.yaw),
                    self.cfg.scaling.uav_thrust_max_n,
                ),
            };
            self.send_to(id, &msg);
        }
        if self.telemetry_due(now) {
            let frame = self.telemetry_frame(now, m);
            let _ = self.telemetry_tx.send(Arc::new(frame));
        }
    }

    fn telemetry_frame(&self, now: Instant, m: &FormationMeasurement) -> TelemetryFrame {
        let st = self.formation.status();
        let usvs = self
            .usv_ids
            .iter()
            .enumerate()
            .map(|(i, &sysid)| {
                let s = st.usvs.get(i).copied().unwrap_or_default();
                let c = self.cmd.usvs.get(i).copied().unwrap_or_default();
                let command = match self.mission.usv_actuation {
                    UsvActuation::Velocity => match self.cfg.scaling.rover_velocity {
                        adapters::RoverVelocityMode::TurnRate => [c.speed, c.turn_rate, c.psi_d],
                        _ => [c.v_body.x, c.v_body.y, c.psi_d],
                    },
                    UsvActuation::Force => v3(c.tau),
                };
                UsvFrame {
                    sysid,
                    position_ned: [m.usvs[i].eta.x, m.usvs[i].eta.y],
                    yaw: m.usvs[i].eta.z,
                    desired_ned: [s.p_d.x, s.p_d.y],
                    error_m: s.e_p.norm(),
                    command,
                }
            })
            .collect();
        let uav = self.uav_id.map(|sysid| {
            let u = &st.uav;
            UavFrame {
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
        TelemetryFrame {
            t_s: self.t_s(now),
            state: self.state,
            usvs,
            uav,
        }
    }

    /// Telemetry outside Running: positions only (desired = actual, no command).
    fn idle_telemetry(&mut self, now: Instant) {
        if !self.telemetry_due(now) {
            return;
        }
        let frame_ref = self.registry.frame;
        let usvs = self
            .usv_ids
            .iter()
            .filter_map(|&sysid| {
                let v = self.registry.get(sysid)?;
                let (p, _) = v.position_ned(frame_ref.as_ref())?;
                Some(UsvFrame {
                    sysid,
                    position_ned: [p.x, p.y],
                    yaw: v.yaw().unwrap_or(0.0),
                    desired_ned: [p.x, p.y],
                    error_m: 0.0,
                    command: [0.0; 3],
                })
            })
            .collect();
        let uav = self.uav_id.and_then(|sysid| {
            let v = self.registry.get(sysid)?;
            let (p, _) = v.position_ned(frame_ref.as_ref())?;
            let p = [p.x, p.y, -p.z];
            Some(UavFrame {
                sysid,
                position: p,
                target: p,
                error: [0.0; 3],
                eps: [0.0; 3],
                path: [0.0; 3],
                funnel: [0.0; 3],
                rho_hat: [1.0; 3],
                c_plus_d_hat: [0.0; 3],
                force: [0.0; 3],
                clips: 0,
                reanchors: 0,
            })
        });
        let frame = TelemetryFrame {
            t_s: self.t_s(now),
            state: self.state,
            usvs,
            uav,
        };
        let _ = self.telemetry_tx.send(Arc::new(frame));
    }

    fn record_row(&mut self, now: Instant, m: &FormationMeasurement, f: &TelemetryFrame) {
        let Some(csv) = self.csv.as_mut() else { return };
        let st = self.formation.status();
        let mut row = vec![now.duration_since(self.started).as_secs_f64(), m.t];
        for (i, u) in f.usvs.iter().enumerate() {
            let s = st.usvs.get(i).copied().unwrap_or_default();
            row.extend([
                u.position_ned[0],
                u.position_ned[1],
                u.yaw,
                u.desired_ned[0],
                u.desired_ned[1],
                u.error_m,
                u.command[0],
                u.command[1],
                u.command[2],
                s.d_hat_p.x,
                s.d_hat_p.y,
            ]);
        }
        if let Some(u) = &f.uav {
            for v in [
                u.position,
                u.target,
                u.error,
                u.eps,
                u.funnel,
                u.rho_hat,
                u.c_plus_d_hat,
                u.force,
            ] {
                row.extend(v);
            }
            row.extend(v3(self.cmd.uav.velocity));
            row.push(st.uav.clips as f64);
            row.push(st.uav.reanchors as f64);
        }
        csv.row(&row);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
