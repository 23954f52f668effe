//! # One vehicle's autopilot: the state machine of ArduPilot Rover (boat frame) or Copter
//!
//! Flight modes, arming and its readiness checks, the execution of commands (decoded in
//! `command`, each answered with a COMMAND_ACK), guided targets (decoded in `setpoint`) and
//! their time-outs, parameters and stream requests. This module decides *what* the vehicle
//! does ([`Autopilot::demand`]); `guidance` decides how the actuators do it, `telemetry`
//! builds what it reports, `firmware` holds the facts about modes.
//!
//! Behaviour that mirrors ArduPilot (docs/plant-fidelity.md: each behaviour as measured on ArduPilot SITL):
//!
//! * Booting: until `startup_mode_after_s` Rover reports INITIALISING (16); then the start-up
//!   mode (Rover INITIAL_MODE, Copter STABILIZE) replaces any mode set before ("ArduPilot
//!   Ready"). The GPS fixes at `gps_fix_after_s` (a boat takes home then, see
//!   `PlantConfig::rover_home_alt_quirk`); the EKF uses GPS at `ready_after_s`.
//! * Modes by SET_MODE or MAV_CMD_DO_SET_MODE; both are answered with
//!   COMMAND_ACK(DO_SET_MODE). Disarmed, any implemented mode is taken (ArduPilot checks a
//!   mode's needs only when armed); armed, modes that need a position (GUIDED, LOITER, RTL,
//!   BRAKE) are refused (FAILED + "Mode change failed: GUIDED requires position") until the
//!   position estimate is ready.
//! * Arming (400) is refused with MAV_RESULT_FAILED until ready, with ArduPilot's reason
//!   ("Arm: AHRS: waiting for home" before the GPS fix; then Rover "Arm: AHRS: not using
//!   configured AHRS type", Copter "Arm: Need Position Estimate"); force (param2 = 21196)
//!   skips the check. Arming and disarming are announced ("Throttle armed" / "Arming motors",
//!   "Throttle disarmed" / "Disarming motors"). A flying copter refuses to disarm unless
//!   forced; an armed copter that has not taken off disarms itself after DISARM_DELAY.
//! * SET_MESSAGE_INTERVAL faster than 0.8 x SCHED_LOOP_RATE is DENIED with "Requested rate
//!   for message ID <id> too fast. Increase SCHED_LOOP_RATE" (two STATUSTEXT chunks) and the
//!   stream keeps its interval; a message the plant cannot produce is DENIED with "No
//!   ap_message for mavlink id (<id>)".
//! * Copter takeoff (22, param7 = altitude above home) needs GUIDED or LOITER, armed, landed.
//!   Rover answers 22 with UNSUPPORTED.
//! * Guided targets in GUIDED only; MANUAL_CONTROL (the `force` profile) in Rover MANUAL only.
//! * Time-outs: velocity and acceleration targets after `velocity_timeout_s` (3 s; the
//!   vehicle then stops and holds), attitude targets after `attitude_timeout_s` (1 s; the
//!   copter levels and holds its altitude, a boat stops), MANUAL_CONTROL after
//!   `manual_timeout_s` (3 s, RC_OVERRIDE_TIME; forces go to zero).

// SET_MODE and REQUEST_DATA_STREAM are deprecated in MAVLink but ArduPilot and pymavlink
// still use them: the emulator must speak them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::{
    CopterMode, MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, RoverMode,
    MESSAGE_INTERVAL_DATA, PARAM_VALUE_DATA,
};
use mavlink::MavHeader;
use nalgebra::Vector3;

use super::command::{ack, Command, Request};
use super::config::{LocalOrigin, PlantConfig};
use super::firmware::{accepts_guided_targets, requires_position};
use super::guidance::{CopterDemand, RoverDemand, Vertical, YawCmd};
use super::kinematics::Kinematics;
use super::outbox::{say, say_chunked, Action, ClientId, Dest};
use super::params::Params;
use super::setpoint::{self, Decoded, Expiry, Setpoint};
use super::telemetry::{self, id, Streams};

pub use super::firmware::{base_mode, mode_name, VehicleKind, FORCE_ARM_MAGIC};

// Custom-mode numbers the state machine branches on (the dialect's values).
const ROVER_MANUAL: u32 = RoverMode::ROVER_MODE_MANUAL as u32;
const ROVER_INITIALISING: u32 = RoverMode::ROVER_MODE_INITIALIZING as u32;
const ROVER_LOITER: u32 = RoverMode::ROVER_MODE_LOITER as u32;
const ROVER_RTL: u32 = RoverMode::ROVER_MODE_RTL as u32;
const ROVER_GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const COPTER_STABILIZE: u32 = CopterMode::COPTER_MODE_STABILIZE as u32;
const COPTER_GUIDED: u32 = CopterMode::COPTER_MODE_GUIDED as u32;
const COPTER_LOITER: u32 = CopterMode::COPTER_MODE_LOITER as u32;
const COPTER_RTL: u32 = CopterMode::COPTER_MODE_RTL as u32;
const COPTER_LAND: u32 = CopterMode::COPTER_MODE_LAND as u32;
const COPTER_BRAKE: u32 = CopterMode::COPTER_MODE_BRAKE as u32;

/// How often a disarmed ArduPilot Rover moves its home to where it is (s, as measured: its
/// HOME_POSITION comes every 3-5 s while disarmed).
const ROVER_HOME_UPDATE_S: f64 = 5.0;

/// Rover's start-up mode: INITIAL_MODE if the plant implements it, else MANUAL.
fn initial_rover_mode(params: &Params) -> u32 {
    let initial = params.get("INITIAL_MODE", 0.0) as u32;
    if mode_name(VehicleKind::Rover, initial).is_some() {
        initial
    } else {
        ROVER_MANUAL
    }
}

/// What the guidance loops run this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    Rover(RoverDemand),
    Copter(CopterDemand),
}

/// Time-outs of the guided targets (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    pub velocity_s: f64,
    pub attitude_s: f64,
    pub manual_s: f64,
}

/// One vehicle's autopilot state.
#[derive(Debug, Clone)]
pub struct Autopilot {
    pub kind: VehicleKind,
    pub sysid: u8,
    pub mode: u32,
    pub armed: bool,
    /// Position estimate ready (EKF using GPS).
    pub ready: bool,
    /// EKF origin, world frame.
    pub origin: Option<Vector3<f64>>,
    /// Home, world frame.
    pub home: Option<Vector3<f64>>,
    pub setpoint: Setpoint,
    /// When the setpoint times out (simulated s).
    expiry: Option<f64>,
    /// LOITER / BRAKE / LAND hold point, GUIDED entry point.
    anchor: Option<Vector3<f64>>,
    /// A takeoff is in progress to this altitude (world up, m).
    takeoff_alt: Option<f64>,
    rtl_landing: bool,
    landed_since: Option<f64>,
    /// Armed on the ground without a takeoff since (copter auto-disarm).
    idle_since: Option<f64>,
    /// Booting is over and the start-up mode applied.
    pub booted: bool,
    /// The GPS has a fix (positions are reported from then on).
    pub gps_fix: bool,
    /// The altitude (m above sea level) the firmware reports for home.
    pub home_alt_msl: Option<f64>,
    /// When a disarmed boat last moved its home (simulated s).
    home_updated_at: Option<f64>,
    /// Id of the next chunked STATUSTEXT.
    text_id: u16,
    pub params: Params,
    pub streams: Streams,
    ready_after_s: f64,
    gps_fix_after_s: f64,
    startup_mode_after_s: f64,
    rover_home_alt_quirk: bool,
    /// Altitude of the world origin above sea level (m).
    geo_alt_m: f64,
    local_origin: LocalOrigin,
    timeouts: Timeouts,
    tau_max: Vector3<f64>,
    thrust_max: f64,
}

impl Autopilot {
    /// Instance `index` of kind `kind`, booting at t = 0.
    pub fn new(kind: VehicleKind, index: usize, cfg: &PlantConfig) -> Self {
        let sysid = cfg.sysid_base.saturating_add(index.min(254) as u8);
        let mut params = Params::defaults(kind, sysid);
        match kind {
            VehicleKind::Rover => {
                params.set("SCHED_LOOP_RATE", f32::from(cfg.rover_sched_loop_rate));
            }
            VehicleKind::Copter => {
                params.set("SCHED_LOOP_RATE", f32::from(cfg.copter_sched_loop_rate));
                params.set("DISARM_DELAY", cfg.copter_disarm_delay_s as f32);
            }
        }
        // Booting takes no time when the start-up mode applies at 0.
        let booted = cfg.startup_mode_after_s <= 0.0;
        let mode = match kind {
            VehicleKind::Rover if booted => initial_rover_mode(&params),
            VehicleKind::Rover => ROVER_INITIALISING,
            VehicleKind::Copter => COPTER_STABILIZE,
        };
        Self {
            kind,
            sysid,
            mode,
            armed: false,
            ready: false,
            origin: None,
            home: None,
            setpoint: Setpoint::None,
            expiry: None,
            anchor: None,
            takeoff_alt: None,
            rtl_landing: false,
            landed_since: None,
            idle_since: None,
            booted,
            gps_fix: false,
            home_alt_msl: None,
            home_updated_at: None,
            text_id: 1,
            params,
            streams: Streams::defaults(kind),
            ready_after_s: cfg.ready_after_s,
            gps_fix_after_s: cfg.gps_fix_after_s.min(cfg.ready_after_s),
            startup_mode_after_s: cfg.startup_mode_after_s,
            rover_home_alt_quirk: cfg.rover_home_alt_quirk,
            geo_alt_m: cfg.home.alt_m,
            local_origin: cfg.local_origin,
            timeouts: Timeouts {
                velocity_s: cfg.velocity_timeout_s,
                attitude_s: cfg.attitude_timeout_s,
                manual_s: cfg.manual_timeout_s,
            },
            tau_max: cfg.usv_tau_max,
            thrust_max: cfg.uav_thrust_max_n,
        }
    }

    /// Whether the copter is in the air.
    fn airborne(&self, kin: &Kinematics) -> bool {
        self.kind == VehicleKind::Copter && !kin.on_ground
    }

    /// Per-step housekeeping at simulated time `t`: readiness, target time-outs, takeoff and
    /// landing progress.
    pub fn tick(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        if !self.booted && t >= self.startup_mode_after_s {
            self.boot(kin, out);
        }
        if !self.gps_fix && t >= self.gps_fix_after_s {
            self.gps_fix = true;
        }
        let rover_home = self.kind == VehicleKind::Rover && self.rover_home_alt_quirk;
        if rover_home
            && self.gps_fix
            && !self.armed
            && self
                .home_updated_at
                .is_none_or(|u| t - u >= ROVER_HOME_UPDATE_S)
        {
            // Rover takes home from the fix on and moves it while disarmed, with the altitude
            // it reads then: relative to the start until the EKF uses GPS.
            let alt = if self.ready {
                self.geo_alt_m + kin.p.z
            } else {
                kin.p.z
            };
            self.set_home(kin, Some(alt));
            self.home_updated_at = Some(t);
            out.push(Action::Telemetry {
                dest: Dest::All,
                id: id::HOME_POSITION,
            });
        }
        if !self.ready && t >= self.ready_after_s {
            self.ready = true;
            let origin = match self.local_origin {
                LocalOrigin::Ekf => kin.p,
                LocalOrigin::World => Vector3::zeros(),
            };
            self.origin = Some(origin);
            if self.home.is_none() {
                self.set_home(kin, None);
            }
            say(
                out,
                MavSeverity::MAV_SEVERITY_INFO,
                "EKF3 IMU0 is using GPS",
            );
            for id in [id::GPS_GLOBAL_ORIGIN, id::HOME_POSITION] {
                out.push(Action::Telemetry {
                    dest: Dest::All,
                    id,
                });
            }
        }
        if self.expiry.is_some_and(|e| t > e) {
            self.expiry = None;
            self.setpoint = match self.setpoint {
                Setpoint::RoverSpeedHeading { .. } | Setpoint::RoverSpeedTurnRate { .. } => {
                    Setpoint::RoverStop { heading: kin.yaw }
                }
                Setpoint::UsvForce { .. } => Setpoint::None,
                Setpoint::CopterVelocity { .. } | Setpoint::CopterAccel { .. } => {
                    Setpoint::CopterPosition {
                        p: kin.p,
                        v_ff: Vector3::zeros(),
                        yaw: YawCmd::Hold,
                    }
                }
                Setpoint::CopterAttitude { .. } => Setpoint::CopterAttitude {
                    roll: 0.0,
                    pitch: 0.0,
                    yaw: YawCmd::Rate(0.0),
                    vertical: Vertical::ClimbRate(0.0),
                },
                other => other,
            };
        }
        if self.kind != VehicleKind::Copter {
            return;
        }
        if let Some(alt) = self.takeoff_alt {
            if kin.p.z >= alt - 0.3 || !self.armed {
                self.takeoff_alt = None;
            }
        }
        self.auto_disarm(t, kin, out);
        if self.mode == COPTER_RTL && !self.rtl_landing {
            if let Some(home) = self.home {
                if (home.xy() - kin.p.xy()).norm() < 1.0 && kin.v.xy().norm() < 0.5 {
                    self.rtl_landing = true;
                }
            }
        }
        let landing = self.mode == COPTER_LAND || (self.mode == COPTER_RTL && self.rtl_landing);
        if self.armed && landing && kin.on_ground {
            let since = *self.landed_since.get_or_insert(t);
            if t - since >= 1.0 {
                self.disarm();
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_INFO,
                    "Land complete, disarming",
                );
            }
        } else {
            self.landed_since = None;
        }
    }

    /// Booting is over: the start-up mode replaces whatever mode was set before.
    fn boot(&mut self, kin: &Kinematics, out: &mut Vec<Action>) {
        self.booted = true;
        let mode = match self.kind {
            VehicleKind::Rover => initial_rover_mode(&self.params),
            VehicleKind::Copter => COPTER_STABILIZE,
        };
        self.mode = mode;
        self.setpoint = Setpoint::None;
        self.expiry = None;
        self.anchor = Some(kin.p);
        say(out, MavSeverity::MAV_SEVERITY_INFO, "ArduPilot Ready");
    }

    /// Home at the vehicle's position; `reported_alt` is the altitude the firmware reads for
    /// it (m above sea level), by default the true one.
    fn set_home(&mut self, kin: &Kinematics, reported_alt: Option<f64>) {
        self.home = Some(kin.p);
        self.home_alt_msl = Some(reported_alt.unwrap_or(self.geo_alt_m + kin.p.z));
    }

    /// Copter: armed on the ground without a takeoff for DISARM_DELAY seconds disarms.
    fn auto_disarm(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        let lifting = self.takeoff_alt.is_some()
            || (self.mode == COPTER_GUIDED
                && matches!(self.setpoint, Setpoint::CopterAttitude { .. }));
        if !(self.armed && kin.on_ground && !lifting) {
            self.idle_since = None;
            return;
        }
        let since = *self.idle_since.get_or_insert(t);
        let delay = self.params.get("DISARM_DELAY", 10.0);
        if delay > 0.0 && t - since >= delay {
            self.disarm();
            say(out, MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
        }
    }

    /// A takeoff is under way (EXTENDED_SYS_STATE reports TAKEOFF).
    pub fn takeoff_in_progress(&self) -> bool {
        self.takeoff_alt.is_some()
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.idle_since = None;
        self.takeoff_alt = None;
        self.landed_since = None;
        self.setpoint = Setpoint::None;
        self.expiry = None;
    }

    /// What the loops should do now.
    pub fn demand(&self, kin: &Kinematics) -> Demand {
        match self.kind {
            VehicleKind::Rover => Demand::Rover(self.rover_demand(kin)),
            VehicleKind::Copter => Demand::Copter(self.copter_demand(kin)),
        }
    }

    fn rover_demand(&self, kin: &Kinematics) -> RoverDemand {
        if !self.armed {
            return RoverDemand::Off;
        }
        let speed = self.params.get("WP_SPEED", 3.0);
        let radius = self.params.get("WP_RADIUS", 2.0);
        let hold_at = |p: Option<Vector3<f64>>| RoverDemand::Position {
            ne: p.unwrap_or(kin.p).xy(),
            speed,
            radius,
        };
        match self.mode {
            ROVER_MANUAL => match self.setpoint {
                Setpoint::UsvForce { tau } => RoverDemand::Tau(tau),
                _ => RoverDemand::Off,
            },
            ROVER_LOITER => hold_at(self.anchor),
            ROVER_RTL => hold_at(self.home),
            ROVER_GUIDED => match self.setpoint {
                Setpoint::RoverSpeedHeading { speed, heading } => {
                    RoverDemand::SpeedHeading { speed, heading }
                }
                Setpoint::RoverSpeedTurnRate { speed, rate } => {
                    RoverDemand::SpeedTurnRate { speed, rate }
                }
                Setpoint::RoverPosition { ne } => RoverDemand::Position { ne, speed, radius },
                Setpoint::RoverStop { heading } => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading,
                },
                _ => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading: kin.yaw,
                },
            },
            _ => RoverDemand::Off,
        }
    }

    fn copter_demand(&self, kin: &Kinematics) -> CopterDemand {
        if !self.armed {
            return CopterDemand::Idle;
        }
        let attitude_target =
            matches!(self.setpoint, Setpoint::CopterAttitude { .. }) && self.mode == COPTER_GUIDED;
        if kin.on_ground && self.takeoff_alt.is_none() && !attitude_target {
            // Landed: motors idle until a takeoff (or an attitude target) lifts it.
            return CopterDemand::Idle;
        }
        let hold = |p: Option<Vector3<f64>>| CopterDemand::Position {
            p: p.unwrap_or(kin.p),
            v_ff: Vector3::zeros(),
            yaw: YawCmd::Hold,
        };
        let land_rate = self.params.get("LAND_SPEED", 50.0) / 100.0;
        match self.mode {
            COPTER_GUIDED => match self.setpoint {
                Setpoint::CopterPosition { p, v_ff, yaw } => {
                    CopterDemand::Position { p, v_ff, yaw }
                }
                Setpoint::CopterVelocity { v, a_ff, yaw } => {
                    CopterDemand::Velocity { v, a_ff, yaw }
                }
                Setpoint::CopterAccel { a, yaw } => CopterDemand::Accel { a, yaw },
                Setpoint::CopterAttitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                } => CopterDemand::Attitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                },
                _ => hold(self.anchor),
            },
            COPTER_LOITER | COPTER_BRAKE => hold(self.anchor),
            COPTER_LAND => CopterDemand::Descend {
                ne: self.anchor.unwrap_or(kin.p).xy(),
                rate: land_rate,
            },
            COPTER_RTL => {
                let home = self.home.unwrap_or(kin.p);
                if self.rtl_landing {
                    CopterDemand::Descend {
                        ne: home.xy(),
                        rate: land_rate,
                    }
                } else {
                    let rtl_alt = home.z + self.params.get("RTL_ALT", 1500.0) / 100.0;
                    let alt = self.anchor.map_or(kin.p.z, |a| a.z).max(rtl_alt);
                    hold(Some(Vector3::new(home.x, home.y, alt)))
                }
            }
            // STABILIZE / ALT_HOLD without sticks: level, hold the altitude.
            _ => CopterDemand::Attitude {
                roll: 0.0,
                pitch: 0.0,
                yaw: YawCmd::Hold,
                vertical: Vertical::ClimbRate(0.0),
            },
        }
    }

    /// Handles one message from client `client` at simulated time `t`.
    pub fn handle(
        &mut self,
        t: f64,
        kin: &Kinematics,
        client: ClientId,
        header: &MavHeader,
        msg: &MavMessage,
        out: &mut Vec<Action>,
    ) {
        if let Some(target) = mavlink::Message::target_system_id(msg) {
            if target != 0 && target != self.sysid {
                return;
            }
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                self.command(t, kin, client, header, Command::from_long(c), out);
            }
            MavMessage::COMMAND_INT(c) => {
                self.command(t, kin, client, header, Command::from_int(c), out);
            }
            MavMessage::SET_MODE(m) => {
                let result = if m
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    self.try_set_mode(m.custom_mode, kin, out)
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "SET_MODE needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
                    );
                    MavResult::MAV_RESULT_FAILED
                };
                out.push(Action::Send {
                    dest: Dest::Client(client),
                    msg: ack(header, MavCmd::MAV_CMD_DO_SET_MODE, result),
                });
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)
                if accepts_guided_targets(self.kind, self.mode) =>
            {
                let Some(origin) = self.origin else { return };
                match self.kind {
                    VehicleKind::Rover => {
                        let speed_max = self.params.get("WP_SPEED", 3.0);
                        match setpoint::rover_position_target(kin, &origin, sp, speed_max) {
                            Ok(Some(d)) => self.apply(t, d),
                            Ok(None) => {}
                            Err(e) => say(out, MavSeverity::MAV_SEVERITY_WARNING, &e.to_string()),
                        }
                    }
                    VehicleKind::Copter => {
                        if let Some(d) = setpoint::copter_position_target(kin, &origin, sp) {
                            self.apply(t, d);
                        }
                    }
                }
            }
            MavMessage::SET_ATTITUDE_TARGET(at) if accepts_guided_targets(self.kind, self.mode) => {
                if let Some(d) = setpoint::attitude_target(self.kind, &self.params, at) {
                    self.apply(t, d);
                }
            }
            MavMessage::MANUAL_CONTROL(mc)
                if mc.target == self.sysid
                    && self.kind == VehicleKind::Rover
                    && self.mode == ROVER_MANUAL =>
            {
                let d = setpoint::manual_control(&self.tau_max, mc);
                self.apply(t, d);
            }
            MavMessage::PARAM_SET(ps) => {
                let name = ps.param_id.to_str().unwrap_or("").to_owned();
                if let Some(index) = self.params.set(&name, ps.param_value) {
                    self.push_param(index, Dest::All, out);
                }
            }
            MavMessage::PARAM_REQUEST_READ(pr) => {
                let index = if pr.param_index >= 0 {
                    Some(pr.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    let name = pr.param_id.to_str().unwrap_or("");
                    self.params.find(name).map(|(i, _)| i)
                };
                if let Some(index) = index {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for index in 0..self.params.len() {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::REQUEST_DATA_STREAM(rs) => {
                let rate = f64::from(rs.req_message_rate);
                let interval = (rs.start_stop != 0 && rate > 0.0).then(|| 1.0 / rate);
                for &id in telemetry::stream_group(rs.req_stream_id as u8) {
                    self.streams.set(id, interval, t);
                }
            }
            _ => {}
        }
    }

    /// Whether an interval of `interval_us` is faster than the main loop serves: ArduPilot
    /// grants whole milliseconds down to 1000 / (0.8 x SCHED_LOOP_RATE), truncated (Rover at
    /// 50 Hz: 25 ms, so 40 Hz; Copter at 400 Hz: 3 ms, so 333 Hz).
    fn too_fast(&self, interval_us: f32) -> bool {
        let loop_hz = self.params.get("SCHED_LOOP_RATE", 50.0).max(1.0);
        let interval_ms = (f64::from(interval_us) / 1000.0).floor();
        let min_ms = (1000.0 / (0.8 * loop_hz)).floor();
        interval_ms < min_ms
    }

    /// Takes a decoded target and starts its time-out.
    fn apply(&mut self, t: f64, d: Decoded) {
        self.setpoint = d.setpoint;
        self.expiry = match d.expiry {
            Expiry::Never => None,
            Expiry::Velocity => Some(t + self.timeouts.velocity_s),
            Expiry::Attitude => Some(t + self.timeouts.attitude_s),
            Expiry::Manual => Some(t + self.timeouts.manual_s),
        };
    }

    fn push_param(&self, index: usize, dest: Dest, out: &mut Vec<Action>) {
        if let Some(p) = self.params.by_index(index) {
            out.push(Action::Send {
                dest,
                msg: MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                    param_value: p.value,
                    param_count: self.params.len() as u16,
                    param_index: index as u16,
                    param_id: p.name.into(),
                    param_type: p.kind,
                }),
            });
        }
    }

    /// Sets `mode` or explains why not (STATUSTEXT). ACCEPTED or FAILED.
    fn try_set_mode(&mut self, mode: u32, kin: &Kinematics, out: &mut Vec<Action>) -> MavResult {
        let Some(name) = mode_name(self.kind, mode) else {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mode change to {mode} failed: unsupported mode"),
            );
            return MavResult::MAV_RESULT_FAILED;
        };
        // ArduPilot checks a mode's needs only while armed: disarmed, any mode is taken.
        if requires_position(self.kind, mode) && !self.ready && self.armed {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mode change failed: {name} requires position"),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        if self.mode != mode {
            self.mode = mode;
            self.setpoint = match self.kind {
                VehicleKind::Rover if mode == ROVER_GUIDED => {
                    Setpoint::RoverStop { heading: kin.yaw }
                }
                _ => Setpoint::None,
            };
            self.expiry = None;
            self.anchor = Some(kin.p);
            self.rtl_landing = false;
            if mode == COPTER_LAND || mode == COPTER_RTL {
                self.takeoff_alt = None;
            }
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn command(
        &mut self,
        t: f64,
        kin: &Kinematics,
        client: ClientId,
        header: &MavHeader,
        c: Command,
        out: &mut Vec<Action>,
    ) {
        use MavResult::*;
        let reply_to = Dest::Client(client);
        let mut after: Vec<Action> = Vec::new();
        let result = match c.request() {
            Request::SetMode(Some(mode)) => self.try_set_mode(mode, kin, out),
            Request::SetMode(None) => {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "DO_SET_MODE needs param1 = 1 (custom mode)",
                );
                MAV_RESULT_FAILED
            }
            Request::Arm { force } => self.arm(kin, force, out),
            Request::Disarm { force } => self.disarm_request(kin, force, out),
            Request::ArmInvalid => {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "ARM_DISARM: param1 must be 0 or 1",
                );
                MAV_RESULT_FAILED
            }
            Request::Takeoff { alt } => self.takeoff(kin, alt, out),
            Request::Land if self.kind == VehicleKind::Copter => {
                self.try_set_mode(COPTER_LAND, kin, out)
            }
            Request::ReturnToLaunch => self.try_set_mode(self.kind.rtl_mode(), kin, out),
            Request::SetMessageInterval { id, interval_us } => {
                if !telemetry::producible(id) {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_INFO,
                        &format!("No ap_message for mavlink id ({id})"),
                    );
                    MAV_RESULT_DENIED
                } else if interval_us > 0.0 && self.too_fast(interval_us) {
                    // The stream keeps its interval.
                    let text = format!(
                        "Requested rate for message ID {id} too fast. Increase SCHED_LOOP_RATE"
                    );
                    say_chunked(out, MavSeverity::MAV_SEVERITY_INFO, &text, self.text_id);
                    self.text_id = self.text_id.wrapping_add(1).max(1);
                    MAV_RESULT_DENIED
                } else {
                    if interval_us < 0.0 {
                        self.streams.set(id, None, t);
                    } else if interval_us == 0.0 {
                        self.streams.set_default(id, t);
                    } else {
                        self.streams.set(id, Some(f64::from(interval_us) / 1e6), t);
                    }
                    MAV_RESULT_ACCEPTED
                }
            }
            Request::GetMessageInterval { id } => {
                let interval_us = self
                    .streams
                    .interval(id)
                    .map_or(-1, |s| (s * 1e6).round() as i32);
                after.push(Action::Send {
                    dest: reply_to,
                    msg: MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us: if telemetry::producible(id) {
                            interval_us
                        } else {
                            0
                        },
                        message_id: id as u16,
                    }),
                });
                MAV_RESULT_ACCEPTED
            }
            Request::RequestMessage { id } => self.request_message(id, reply_to, &mut after, out),
            Request::AutopilotCapabilities => {
                after.push(Action::Telemetry {
                    dest: reply_to,
                    id: id::AUTOPILOT_VERSION,
                });
                MAV_RESULT_ACCEPTED
            }
            Request::HomePosition => {
                self.request_message(id::HOME_POSITION, reply_to, &mut after, out)
            }
            Request::ChangeSpeed { speed } => {
                if speed > 0.0 {
                    match self.kind {
                        VehicleKind::Rover => self.params.set("WP_SPEED", speed),
                        VehicleKind::Copter => self.params.set("WPNAV_SPEED", speed * 100.0),
                    };
                    MAV_RESULT_ACCEPTED
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "DO_CHANGE_SPEED: speed must be positive",
                    );
                    MAV_RESULT_FAILED
                }
            }
            Request::Land | Request::Unsupported(_) => {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Unsupported command {}", c.cmd as u32),
                );
                MAV_RESULT_UNSUPPORTED
            }
        };
        out.push(Action::Send {
            dest: reply_to,
            msg: ack(header, c.cmd, result),
        });
        out.extend(after);
    }

    fn request_message(
        &self,
        id: u32,
        dest: Dest,
        after: &mut Vec<Action>,
        out: &mut Vec<Action>,
    ) -> MavResult {
        let available = match id {
            id::HOME_POSITION => self.home.is_some(),
            id::GPS_GLOBAL_ORIGIN | id::LOCAL_POSITION_NED => self.origin.is_some(),
            other => telemetry::producible(other),
        };
        if available {
            after.push(Action::Telemetry { dest, id });
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("REQUEST_MESSAGE: message {id} not available"),
            );
            MavResult::MAV_RESULT_FAILED
        }
    }

    fn arm(&mut self, kin: &Kinematics, force: bool, out: &mut Vec<Action>) -> MavResult {
        if self.armed {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if !force && !self.ready {
            say(out, MavSeverity::MAV_SEVERITY_CRITICAL, self.arm_refusal());
            return MavResult::MAV_RESULT_FAILED;
        }
        if self.kind == VehicleKind::Copter && matches!(self.mode, COPTER_RTL | COPTER_LAND) {
            say(
                out,
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Arm: Mode not armable",
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        self.armed = true;
        self.anchor = Some(kin.p);
        match self.kind {
            VehicleKind::Rover => say(out, MavSeverity::MAV_SEVERITY_INFO, "Throttle armed"),
            VehicleKind::Copter => {
                if self.ready {
                    // ArduCopter resets home on arming and tells it, with the EKF origin.
                    self.set_home(kin, None);
                    for id in [id::GPS_GLOBAL_ORIGIN, id::HOME_POSITION] {
                        out.push(Action::Telemetry {
                            dest: Dest::All,
                            id,
                        });
                    }
                }
                say(out, MavSeverity::MAV_SEVERITY_INFO, "Arming motors");
            }
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// The reason ArduPilot gives for refusing to arm before its EKF uses GPS.
    fn arm_refusal(&self) -> &'static str {
        match (self.kind, self.gps_fix) {
            (_, false) => "Arm: AHRS: waiting for home",
            (VehicleKind::Rover, true) => "Arm: AHRS: not using configured AHRS type",
            (VehicleKind::Copter, true) => "Arm: Need Position Estimate",
        }
    }

    fn disarm_request(
        &mut self,
        kin: &Kinematics,
        force: bool,
        out: &mut Vec<Action>,
    ) -> MavResult {
        if self.armed && self.airborne(kin) && !force {
            say(
                out,
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "Disarm refused: vehicle is flying",
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        if self.armed {
            let text = match self.kind {
                VehicleKind::Rover => "Throttle disarmed",
                VehicleKind::Copter => "Disarming motors",
            };
            say(out, MavSeverity::MAV_SEVERITY_INFO, text);
        }
        self.disarm();
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn takeoff(&mut self, kin: &Kinematics, alt: f64, out: &mut Vec<Action>) -> MavResult {
        if self.kind != VehicleKind::Copter {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                "Unsupported command 22 (NAV_TAKEOFF)",
            );
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        let refuse = |out: &mut Vec<Action>, why: &str| {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Takeoff refused: {why}"),
            );
            MavResult::MAV_RESULT_FAILED
        };
        if !self.armed {
            return refuse(out, "not armed");
        }
        if !matches!(self.mode, COPTER_GUIDED | COPTER_LOITER) {
            return refuse(out, "mode does not support takeoff");
        }
        if !kin.on_ground {
            return refuse(out, "already flying");
        }
        if !(alt.is_finite() && alt > 0.0) {
            return refuse(out, "altitude must be positive");
        }
        let home_alt = self.home.map_or(kin.p.z, |h| h.z);
        let target = Vector3::new(kin.p.x, kin.p.y, home_alt + alt);
        self.takeoff_alt = Some(target.z);
        self.anchor = Some(target);
        if self.mode == COPTER_GUIDED {
            self.setpoint = Setpoint::CopterPosition {
                p: target,
                v_ff: Vector3::zeros(),
                yaw: YawCmd::Hold,
            };
            self.expiry = None;
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Full thrust of the copter (N).
    pub fn thrust_max(&self) -> f64 {
        self.thrust_max
    }
}

impl Autopilot {
    /// The `force` profile's full-scale forces.
    pub fn tau_max(&self) -> Vector3<f64> {
        self.tau_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavFrame, PositionTargetTypemask, COMMAND_LONG_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
    };

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    fn ready(kind: VehicleKind) -> (Autopilot, Kinematics) {
        let cfg = PlantConfig {
            ready_after_s: 0.0,
            startup_mode_after_s: 0.0,
            ..PlantConfig::default()
        };
        let mut ap = Autopilot::new(kind, 0, &cfg);
        let kin = Kinematics {
            p: Vector3::new(1.0, 2.0, 5.0),
            ..Default::default()
        };
        let mut out = Vec::new();
        ap.tick(0.0, &kin, &mut out);
        assert!(ap.ready);
        (ap, kin)
    }

    fn cmd(ap: &mut Autopilot, kin: &Kinematics, command: MavCmd, p1: f32, p2: f32) -> MavResult {
        let mut out = Vec::new();
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            command,
            target_system: ap.sysid,
            target_component: 1,
            ..Default::default()
        });
        ap.handle(0.0, kin, 7, &gcs(), &msg, &mut out);
        out.iter()
            .find_map(|a| match a {
                Action::Send {
                    dest: Dest::Client(7),
                    msg: MavMessage::COMMAND_ACK(a),
                } => Some(a.result),
                _ => None,
            })
            .expect("an ACK to the asking client")
    }

    fn target(mask: u16, vx: f32) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx,
            type_mask: PositionTargetTypemask::from_bits_retain(mask),
            target_system: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    }

    #[test]
    fn copter_velocity_target_times_out_into_hold() {
        let (mut ap, kin) = ready(VehicleKind::Copter);
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0),
            MavResult::MAV_RESULT_ACCEPTED
        );
        let mut out = Vec::new();
        ap.handle(1.0, &kin, 7, &gcs(), &target(0x0DC7, 1.0), &mut out);
        assert!(matches!(ap.setpoint, Setpoint::CopterVelocity { .. }));
        assert_eq!(ap.expiry, Some(4.0));
        ap.tick(3.9, &kin, &mut out);
        assert!(matches!(ap.setpoint, Setpoint::CopterVelocity { .. }));
        ap.tick(4.1, &kin, &mut out);
        assert!(matches!(ap.setpoint, Setpoint::CopterPosition { .. }));
    }

    #[test]
    fn rover_rejects_acceleration_with_a_statustext_every_time() {
        let (mut ap, kin) = ready(VehicleKind::Rover);
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 15.0),
            MavResult::MAV_RESULT_ACCEPTED
        );
        for _ in 0..2 {
            let mut out = Vec::new();
            ap.handle(0.0, &kin, 7, &gcs(), &target(0x0007, 1.0), &mut out);
            assert!(out.iter().any(|a| matches!(
                a,
                Action::Send {
                    msg: MavMessage::STATUSTEXT(_),
                    ..
                }
            )));
        }
    }

    #[test]
    fn arming_refused_until_ready_unless_forced() {
        let cfg = PlantConfig {
            ready_after_s: 5.0,
            ..PlantConfig::default()
        };
        let mut ap = Autopilot::new(VehicleKind::Rover, 0, &cfg);
        let kin = Kinematics::default();
        assert_eq!(
            cmd(
                &mut ap,
                &kin,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                1.0,
                0.0
            ),
            MavResult::MAV_RESULT_FAILED
        );
        assert_eq!(
            cmd(
                &mut ap,
                &kin,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                1.0,
                FORCE_ARM_MAGIC
            ),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_SERVO, 1.0, 1500.0),
            MavResult::MAV_RESULT_UNSUPPORTED
        );
    }
}
