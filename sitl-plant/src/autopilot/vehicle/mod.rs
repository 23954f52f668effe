//! # One vehicle's autopilot: the state machine of ArduPilot Rover (boat frame) or Copter
//!
//! The vehicle's state (mode, arming, readiness, home and EKF origin, the guided target and
//! its time-out, the GCS failsafe and the fence) and its per-step housekeeping
//! ([`Autopilot::tick`]): booting, the GPS fix and the position estimate, target time-outs,
//! arrivals, the copter's flight phases and auto-disarm, the failsafe and fence checks. Mode
//! changes and target application live here too, since commands, messages, the failsafe and
//! the fence all lead to them.
//!
//! Layout:
//!
//! * this file: [`Autopilot`], its state and housekeeping, mode changes.
//! * [`copter`]: the copter's flight phases: the land detector, takeoff, RTL's stages, LAND's
//!   pause and speeds, the pilot's throttle stick, the ground auto-disarm.
//! * [`commands`]: executing COMMAND_LONG / COMMAND_INT (decoded in `autopilot::command`):
//!   modes, arming and its pre-arm checks, takeoff, stream intervals, message requests, each
//!   answered with a COMMAND_ACK.
//! * [`messages`]: every other message the vehicle reads: SET_MODE, guided targets (decoded
//!   in `autopilot::setpoint`), MANUAL_CONTROL, parameters, REQUEST_DATA_STREAM, and the
//!   ground station's heartbeat.
//! * [`failsafe`]: the GCS failsafe, per vehicle kind.
//! * [`fence`]: the fence checks and each vehicle's breach response.
//! * [`demand`]: what the guidance loops run this step, per vehicle kind.
//!
//! Behaviour that mirrors ArduPilot (docs/plant-fidelity.md: each behaviour as the firmware
//! does it and as measured on ArduPilot SITL):
//!
//! * Booting: until `startup_mode_after_s` Rover reports INITIALISING (16); then the start-up
//!   mode (Rover INITIAL_MODE, Copter STABILIZE) replaces any mode set before ("ArduPilot
//!   Ready"). The GPS fixes at `gps_fix_after_s` (a boat takes home then, see
//!   `PlantConfig::rover_home_alt_quirk`); the EKF uses GPS at `ready_after_s`.
//! * Modes: disarmed, any implemented mode is taken (ArduPilot checks a mode's needs only
//!   when armed); armed, modes that need a position (GUIDED, LOITER, RTL, BRAKE) are refused
//!   (FAILED + "Mode change failed: GUIDED requires position") until the position estimate
//!   is ready. Entering a mode starts it where the vehicle stops (`autopilot::braking`):
//!   Copter GUIDED and LOITER brake at WPNAV_ACCEL, BRAKE at 7.5 m/s/s; Rover GUIDED and
//!   LOITER loiter at the stopping point.
//! * Pre-arm: while disarmed (and ready), every failing arming check is reported as
//!   "PreArm: <reason>" every 30 s and right after the checks start failing.
//! * Time-outs: Copter velocity, acceleration and attitude targets after GUID_TIMEOUT (the
//!   copter then brakes to a stop and hovers, or levels and holds its altitude); Rover speed,
//!   heading and turn-rate targets after its fixed 3 s (`guided_timeout_s`; the boat then
//!   loiters at its stopping point); MANUAL_CONTROL after `manual_timeout_s` (3 s,
//!   RC_OVERRIDE_TIME; forces go to zero). Position targets never time out.

pub mod commands;
pub mod copter;
pub mod demand;
pub mod failsafe;
pub mod fence;
pub mod messages;

use ardupilot::{mode_name, requires_position, VehicleKind};
use mavlink::dialects::ardupilotmega::{
    CopterMode, MavResult, MavSeverity, RoverMode, GPS_GLOBAL_ORIGIN_DATA, HOME_POSITION_DATA,
};
use mavlink::MessageData;
use nalgebra::Vector3;

use super::braking::{rover_stopping_point, Stopping, BRAKE_DECEL, COPTER_DECEL_Z};
use super::config::{LocalOrigin, PlantConfig, ThrottleStick};
use super::fence::Fence;
use super::guidance::{Vertical, YawCmd};
use super::kinematics::Kinematics;
use super::modes::implemented;
use super::outbox::{say, Action, Dest};
use super::params::Params;
use super::setpoint::{Decoded, Expiry, Setpoint};
use super::telemetry::Streams;
use copter::RtlStage;
use failsafe::GcsFailsafe;

// Custom-mode numbers the state machine branches on (the dialect's values).
const ROVER_MANUAL: u32 = RoverMode::ROVER_MODE_MANUAL as u32;
const ROVER_HOLD: u32 = RoverMode::ROVER_MODE_HOLD as u32;
const ROVER_INITIALISING: u32 = RoverMode::ROVER_MODE_INITIALIZING as u32;
const ROVER_LOITER: u32 = RoverMode::ROVER_MODE_LOITER as u32;
const ROVER_RTL: u32 = RoverMode::ROVER_MODE_RTL as u32;
const ROVER_GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const COPTER_STABILIZE: u32 = CopterMode::COPTER_MODE_STABILIZE as u32;
const COPTER_ALT_HOLD: u32 = CopterMode::COPTER_MODE_ALT_HOLD as u32;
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
    if implemented(VehicleKind::Rover, initial) {
        initial
    } else {
        ROVER_MANUAL
    }
}

/// A task the firmware's scheduler runs at a fixed rate: due at most once per period.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Periodic {
    period_s: f64,
    next_s: f64,
}

impl Periodic {
    fn every(period_s: f64) -> Self {
        Self {
            period_s,
            next_s: 0.0,
        }
    }

    /// Whether the task runs at `t` (and schedules the next run).
    fn due(&mut self, t: f64) -> bool {
        if t + 1e-9 < self.next_s {
            return false;
        }
        self.next_s = (self.next_s + self.period_s).max(t);
        true
    }
}

/// The periodic pre-arm report's state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PrearmReport {
    last_display: f64,
    last_passed: bool,
    report_now: bool,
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
    /// EKF origin, world axes.
    pub origin: Option<Vector3<f64>>,
    /// Home, world axes.
    pub home: Option<Vector3<f64>>,
    pub setpoint: Setpoint,
    /// When the setpoint times out (simulated s).
    expiry: Option<f64>,
    /// The hold point: Rover LOITER's, Copter LAND's; where the vehicle was armed.
    anchor: Option<Vector3<f64>>,
    /// Copter LOITER's and BRAKE's stop.
    hold: Option<Stopping>,
    /// A takeoff is in progress to this altitude (world up, m).
    takeoff_alt: Option<f64>,
    /// Copter RTL's stage.
    rtl: Option<RtlStage>,
    /// Rover RTL: arrived, loitering about this point.
    rover_rtl_loiter: Option<nalgebra::Vector2<f64>>,
    /// Copter LAND holds its altitude until then (a failsafe's land with pause).
    land_pause_until: Option<f64>,
    /// When the copter entered LAND (the pause counts from it).
    land_started: f64,
    /// On the ground since (the copter's land detector).
    ground_since: Option<f64>,
    /// When the mode was entered and the climb rate then (the pilot's climb is shaped from it).
    climb_entry: (f64, f64),
    /// Landed with the throttle at zero since (the copter's auto-disarm).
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
    /// The simulated time of the last tick or message.
    now: f64,
    gcs: GcsFailsafe,
    gcs_check: Periodic,
    fence: Fence,
    fence_update: Periodic,
    fence_check: Periodic,
    prearm: PrearmReport,
    prearm_check: Periodic,
    ready_after_s: f64,
    gps_fix_after_s: f64,
    startup_mode_after_s: f64,
    rover_home_alt_quirk: bool,
    /// Altitude of the world origin above sea level (m).
    geo_alt_m: f64,
    local_origin: LocalOrigin,
    /// Rover's fixed guided time-out (s).
    rover_guided_timeout_s: f64,
    manual_timeout_s: f64,
    throttle_stick: ThrottleStick,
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
                params.set("GUID_TIMEOUT", cfg.guided_timeout_s as f32);
            }
        }
        // Booting takes no time when the start-up mode applies at 0.
        let booted = cfg.startup_mode_after_s <= 0.0;
        let mode = match kind {
            VehicleKind::Rover if booted => initial_rover_mode(&params),
            VehicleKind::Rover => ROVER_INITIALISING,
            VehicleKind::Copter => COPTER_STABILIZE,
        };
        // The firmware's scheduler rates: Copter checks the GCS at 3 Hz and the fence at
        // 25 Hz, Rover both at 10 Hz; the fence library updates at 10 Hz.
        let (gcs_hz, fence_hz) = match kind {
            VehicleKind::Rover => (10.0, 10.0),
            VehicleKind::Copter => (3.0, 25.0),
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
            hold: None,
            takeoff_alt: None,
            rtl: None,
            rover_rtl_loiter: None,
            land_pause_until: None,
            land_started: 0.0,
            // Booting on the ground, the copter is landed from the start.
            ground_since: Some(f64::NEG_INFINITY),
            climb_entry: (0.0, 0.0),
            idle_since: None,
            booted,
            gps_fix: false,
            home_alt_msl: None,
            home_updated_at: None,
            text_id: 1,
            params,
            streams: Streams::defaults(kind),
            now: 0.0,
            gcs: GcsFailsafe::default(),
            gcs_check: Periodic::every(1.0 / gcs_hz),
            fence: Fence::default(),
            fence_update: Periodic::every(0.1),
            fence_check: Periodic::every(1.0 / fence_hz),
            prearm: PrearmReport {
                last_display: 0.0,
                last_passed: true,
                report_now: false,
            },
            prearm_check: Periodic::every(1.0),
            ready_after_s: cfg.ready_after_s,
            gps_fix_after_s: cfg.gps_fix_after_s.min(cfg.ready_after_s),
            startup_mode_after_s: cfg.startup_mode_after_s,
            rover_home_alt_quirk: cfg.rover_home_alt_quirk,
            geo_alt_m: cfg.home.alt_m,
            local_origin: cfg.local_origin,
            rover_guided_timeout_s: cfg.guided_timeout_s,
            manual_timeout_s: cfg.manual_timeout_s,
            throttle_stick: cfg.copter_throttle_stick,
            tau_max: cfg.usv_tau_max,
            thrust_max: cfg.uav_thrust_max_n,
        }
    }

    /// Whether the copter is in the air.
    fn airborne(&self, kin: &Kinematics) -> bool {
        self.kind == VehicleKind::Copter && !kin.on_ground
    }

    /// Per-step housekeeping at simulated time `t`: readiness, target time-outs, arrivals,
    /// the copter's flight phases, the GCS failsafe and the fence.
    pub fn tick(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        self.now = t;
        if !self.booted && t >= self.startup_mode_after_s {
            self.boot(kin, out);
        }
        if !self.gps_fix && t >= self.gps_fix_after_s {
            self.gps_fix = true;
        }
        if self.kind == VehicleKind::Rover
            && self.gps_fix
            && !self.armed
            && self
                .home_updated_at
                .is_none_or(|u| t - u >= ROVER_HOME_UPDATE_S)
        {
            // Rover takes home from the fix on and moves it while disarmed (the fence's circle
            // follows it), with the altitude it reads then: relative to the start until the
            // EKF uses GPS (the quirk).
            let alt = if self.ready || !self.rover_home_alt_quirk {
                self.geo_alt_m + kin.p.z
            } else {
                kin.p.z
            };
            self.set_home(kin, Some(alt));
            self.home_updated_at = Some(t);
            out.push(Action::Telemetry {
                dest: Dest::All,
                id: HOME_POSITION_DATA::ID,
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
            for id in [GPS_GLOBAL_ORIGIN_DATA::ID, HOME_POSITION_DATA::ID] {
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
                    Setpoint::RoverLoiter {
                        ne: rover_stopping_point(kin.p.xy(), kin.v.xy()),
                    }
                }
                Setpoint::UsvForce { .. } => Setpoint::None,
                Setpoint::CopterVelocity { .. } | Setpoint::CopterAccel { .. } => {
                    Setpoint::CopterStop(self.copter_stop(kin))
                }
                Setpoint::CopterAttitude { .. } => Setpoint::CopterAttitude {
                    roll: 0.0,
                    pitch: 0.0,
                    yaw: YawCmd::Hold,
                    vertical: Vertical::ClimbRate(0.0),
                },
                other => other,
            };
        }
        match self.kind {
            VehicleKind::Rover => self.rover_tick(kin),
            VehicleKind::Copter => self.copter_tick(t, kin, out),
        }
        if self.gcs_check.due(t) {
            self.gcs_failsafe_check(t, kin, out);
        }
        self.rover_radio_check(t, kin, out);
        if self.fence_update.due(t) {
            self.fence.update(&self.fence_params());
        }
        if self.fence_check.due(t) {
            self.fence_tick(t, kin, out);
        }
        if self.prearm_check.due(t) {
            self.prearm_report(t, out);
        }
    }

    /// Rover: a guided position reached, or home reached in RTL, starts a loiter there.
    fn rover_tick(&mut self, kin: &Kinematics) {
        let radius = self.params.get("WP_RADIUS", 2.0);
        let stop = rover_stopping_point(kin.p.xy(), kin.v.xy());
        if let Setpoint::RoverPosition { ne } = self.setpoint {
            if self.mode == ROVER_GUIDED && (ne - kin.p.xy()).norm() <= radius {
                self.setpoint = Setpoint::RoverLoiter { ne: stop };
            }
        }
        if self.mode == ROVER_RTL && self.rover_rtl_loiter.is_none() {
            if let Some(home) = self.home {
                if (home.xy() - kin.p.xy()).norm() <= radius {
                    self.rover_rtl_loiter = Some(stop);
                }
            }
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

    /// A takeoff is under way (EXTENDED_SYS_STATE reports TAKEOFF).
    pub fn takeoff_in_progress(&self) -> bool {
        self.takeoff_alt.is_some()
    }

    /// Whether the vehicle reports MAV_STATE_CRITICAL (a failsafe is on).
    pub fn critical(&self) -> bool {
        self.gcs.critical(self.kind)
    }

    /// The copter's RC throttle (channel 3) PWM, the boats' neutral 1500.
    pub fn rc_throttle_pwm(&self) -> u16 {
        match self.kind {
            VehicleKind::Rover => 1500,
            VehicleKind::Copter => self.throttle_stick.pwm(),
        }
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.idle_since = None;
        self.takeoff_alt = None;
        self.setpoint = Setpoint::None;
        self.expiry = None;
    }

    /// Takes a decoded target and starts its time-out.
    fn apply(&mut self, t: f64, kin: &Kinematics, d: Decoded) {
        self.setpoint = match d.setpoint {
            Setpoint::CopterHalt => Setpoint::CopterStop(self.copter_stop(kin)),
            other => other,
        };
        self.expiry = match d.expiry {
            Expiry::Never => None,
            Expiry::Velocity | Expiry::Attitude => Some(t + self.guided_timeout_s()),
            Expiry::Manual => Some(t + self.manual_timeout_s),
        };
    }

    /// The guided target time-out (s): Copter MAX(GUID_TIMEOUT, 0.1), Rover its fixed one.
    fn guided_timeout_s(&self) -> f64 {
        match self.kind {
            VehicleKind::Rover => self.rover_guided_timeout_s,
            VehicleKind::Copter => self.params.get("GUID_TIMEOUT", 3.0).max(0.1),
        }
    }

    /// The copter's stop from `kin` at GUIDED's limits (WPNAV_ACCEL, WPNAV_ACCEL_Z).
    fn copter_stop(&self, kin: &Kinematics) -> Stopping {
        let accel = self.params.get("WPNAV_ACCEL", 250.0) / 100.0;
        Stopping::new(kin.p, kin.v, self.now, accel, COPTER_DECEL_Z)
    }

    /// Sets `mode` or explains why not (STATUSTEXT). ACCEPTED or FAILED.
    fn try_set_mode(&mut self, mode: u32, kin: &Kinematics, out: &mut Vec<Action>) -> MavResult {
        if !implemented(self.kind, mode) {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mode change to {mode} failed: unsupported mode"),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        // ArduPilot checks a mode's needs only while armed: disarmed, any mode is taken.
        if requires_position(self.kind, mode) && !self.ready && self.armed {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!(
                    "Mode change failed: {} requires position",
                    mode_name(self.kind, mode)
                ),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        if self.mode != mode {
            self.enter_mode(mode, kin, out);
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Enters `mode` (a change): each mode starts where the vehicle stops; a change while a
    /// fence is breached starts the fence's manual recovery (Rover always, Copter unless
    /// FENCE_ACTION is report-only).
    fn enter_mode(&mut self, mode: u32, kin: &Kinematics, out: &mut Vec<Action>) {
        self.mode = mode;
        self.expiry = None;
        self.anchor = Some(kin.p);
        self.takeoff_alt = None;
        self.rtl = None;
        self.rover_rtl_loiter = None;
        self.land_pause_until = None;
        self.hold = None;
        let now = self.now;
        self.climb_entry = (now, kin.v.z);
        self.setpoint = Setpoint::None;
        match self.kind {
            VehicleKind::Rover => {
                let stop = rover_stopping_point(kin.p.xy(), kin.v.xy());
                match mode {
                    ROVER_GUIDED => self.setpoint = Setpoint::RoverLoiter { ne: stop },
                    ROVER_LOITER => self.anchor = Some(Vector3::new(stop.x, stop.y, kin.p.z)),
                    _ => {}
                }
            }
            VehicleKind::Copter => {
                let guided = self.copter_stop(kin);
                match mode {
                    COPTER_GUIDED => self.setpoint = Setpoint::CopterStop(guided),
                    COPTER_LOITER => self.hold = Some(guided),
                    COPTER_BRAKE => {
                        self.hold = Some(Stopping::new(kin.p, kin.v, now, BRAKE_DECEL, BRAKE_DECEL))
                    }
                    COPTER_LAND => {
                        self.anchor = Some(guided.point());
                        self.land_started = now;
                    }
                    COPTER_RTL => self.rtl = Some(self.rtl_start(kin)),
                    _ => {}
                }
            }
        }
        let recovery = self.kind == VehicleKind::Rover || self.fence_params().action != 0;
        if recovery && self.fence.manual_recovery_start(now) {
            say(
                out,
                MavSeverity::MAV_SEVERITY_INFO,
                "Manual recovery started",
            );
        }
    }

    /// A mode change the vehicle makes itself (failsafe, fence): the same checks as a
    /// commanded one; whether it took.
    fn set_mode_internal(&mut self, mode: u32, kin: &Kinematics, out: &mut Vec<Action>) -> bool {
        implemented(self.kind, mode)
            && self.try_set_mode(mode, kin, out) == MavResult::MAV_RESULT_ACCEPTED
    }

    /// Full thrust of the copter (N).
    pub fn thrust_max(&self) -> f64 {
        self.thrust_max
    }

    /// The `force` profile's full-scale forces.
    pub fn tau_max(&self) -> Vector3<f64> {
        self.tau_max
    }

    /// The copter's horizontal acceleration limit now (m/s/s): BRAKE's 7.5, else 5.
    pub fn accel_xy_max(&self) -> f64 {
        if self.kind == VehicleKind::Copter && self.mode == COPTER_BRAKE {
            BRAKE_DECEL
        } else {
            5.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ardupilot::FORCE_ARM_MAGIC;
    use mavlink::dialects::ardupilotmega::{
        MavCmd, MavFrame, MavMessage, PositionTargetTypemask, COMMAND_LONG_DATA,
        SET_POSITION_TARGET_LOCAL_NED_DATA, TIMESYNC_DATA,
    };
    use mavlink::MavHeader;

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
    fn copter_velocity_target_times_out_into_a_stop() {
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
        assert!(matches!(ap.setpoint, Setpoint::CopterStop(_)));
        // GUID_TIMEOUT wins over the plant's default.
        ap.params.set("GUID_TIMEOUT", 1.0);
        ap.handle(5.0, &kin, 7, &gcs(), &target(0x0DC7, 1.0), &mut out);
        assert_eq!(ap.expiry, Some(6.0));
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

    #[test]
    fn timesync_requests_are_answered_with_the_boot_clock_to_the_asker() {
        let (mut ap, kin) = ready(VehicleKind::Rover);
        let req = MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            ts1: 123_456_789,
            target_system: ap.sysid,
            target_component: 1,
        });
        let mut out = Vec::new();
        ap.handle(12.5, &kin, 7, &gcs(), &req, &mut out);
        let answers: Vec<_> = out
            .iter()
            .filter_map(|a| match a {
                Action::Send {
                    dest,
                    msg: MavMessage::TIMESYNC(t),
                } => Some((*dest, t.clone())),
                _ => None,
            })
            .collect();
        assert_eq!(answers.len(), 1, "{out:?}");
        let (dest, t) = answers[0].clone();
        assert_eq!(dest, Dest::Client(7));
        // tc1 on the clock of time_boot_ms (12.5 s), ts1 echoed, to the requester.
        assert_eq!((t.tc1, t.ts1), (12_500_000_000, 123_456_789));
        assert_eq!(
            (t.target_system, t.target_component),
            (gcs().system_id as u8, gcs().component_id)
        );
        // An answer (someone else's) and a request for another system: no reply.
        for other in [
            TIMESYNC_DATA {
                tc1: 5,
                ts1: 1,
                target_system: ap.sysid,
                target_component: 1,
            },
            TIMESYNC_DATA {
                tc1: 0,
                ts1: 1,
                target_system: ap.sysid + 1,
                target_component: 1,
            },
        ] {
            let mut out = Vec::new();
            ap.handle(
                13.0,
                &kin,
                7,
                &gcs(),
                &MavMessage::TIMESYNC(other),
                &mut out,
            );
            assert!(out.is_empty(), "{out:?}");
        }
    }
}
