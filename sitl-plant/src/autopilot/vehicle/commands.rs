//! Executing commands (COMMAND_LONG / COMMAND_INT, decoded in `autopilot::command`), each
//! answered with a COMMAND_ACK to the client that asked, as ArduPilot does:
//!
//! * Modes by MAV_CMD_DO_SET_MODE, NAV_LAND (Copter) and NAV_RETURN_TO_LAUNCH.
//! * Arming (400) is refused with MAV_RESULT_FAILED until ready, with ArduPilot's reason
//!   ("Arm: AHRS: waiting for home" before the GPS fix; then Rover "Arm: AHRS: not using
//!   configured AHRS type", Copter "Arm: Need Position Estimate"); then, every failing check
//!   reported (CRITICAL), the fence's ("Arm: Vehicle breaching Circle fence", "Arm: Fence
//!   requires position", ...), the copter's GCS failsafe ("Arm: GCS failsafe on") and the
//!   mode's ("Arm: RTL mode not armable" for Copter RTL, LAND and BRAKE, "Arm: Mode not
//!   armable" for Rover RTL). Force (param2 = 21196) skips the checks. Arming and disarming
//!   are announced ("Throttle armed" / "Arming motors", "Throttle disarmed" / "Disarming
//!   motors"). A flying copter refuses to disarm unless forced.
//! * SET_MESSAGE_INTERVAL faster than 0.8 x SCHED_LOOP_RATE is DENIED with "Requested rate
//!   for message ID <id> too fast. Increase SCHED_LOOP_RATE" (two STATUSTEXT chunks) and the
//!   stream keeps its interval; a message the plant cannot produce is DENIED with "No
//!   ap_message for mavlink id (<id>)".
//! * Copter takeoff (22, param7 = altitude above home) needs GUIDED or LOITER, armed, landed.
//!   Rover answers 22 with UNSUPPORTED.
//! * Flight termination (DO_FLIGHTTERMINATION, param1 > 0.5) without the advanced failsafe,
//!   as ArduCopter's `handle_flight_termination`: disarms at once, flying or not (the motors
//!   stop); param1 <= 0.5 is FAILED.

// GET_MESSAGE_INTERVAL, REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION are deprecated in
// MAVLink but ground stations still send them and ArduPilot answers them.
#![allow(deprecated)]

use ardupilot::{mode_name, VehicleKind};
use mavlink::dialects::ardupilotmega::{
    MavMessage, MavResult, MavSeverity, AUTOPILOT_VERSION_DATA, GPS_GLOBAL_ORIGIN_DATA,
    HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA, MESSAGE_INTERVAL_DATA,
};
use mavlink::{MavHeader, MessageData};
use nalgebra::Vector3;

use super::{
    Autopilot, COPTER_BRAKE, COPTER_GUIDED, COPTER_LAND, COPTER_LOITER, COPTER_RTL, ROVER_RTL,
};
use crate::autopilot::command::{ack, Command, Request};
use crate::autopilot::guidance::YawCmd;
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::outbox::{say, say_chunked, Action, ClientId, Dest};
use crate::autopilot::setpoint::Setpoint;
use crate::autopilot::telemetry;

impl Autopilot {
    pub(super) fn command(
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
            Request::FlightTermination { terminate: true } => {
                if self.armed {
                    say(out, MavSeverity::MAV_SEVERITY_CRITICAL, "Disarming motors");
                }
                self.disarm();
                MAV_RESULT_ACCEPTED
            }
            Request::FlightTermination { terminate: false } => MAV_RESULT_FAILED,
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
                    id: AUTOPILOT_VERSION_DATA::ID,
                });
                MAV_RESULT_ACCEPTED
            }
            Request::HomePosition => {
                self.request_message(HOME_POSITION_DATA::ID, reply_to, &mut after, out)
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
            HOME_POSITION_DATA::ID => self.home.is_some(),
            GPS_GLOBAL_ORIGIN_DATA::ID | LOCAL_POSITION_NED_DATA::ID => self.origin.is_some(),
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
        if !force {
            let mut failures = self.pre_arm_failures();
            if !self.ready {
                failures.insert(0, self.arm_refusal().to_owned());
            }
            for why in &failures {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("Arm: {why}"),
                );
            }
            if !failures.is_empty() {
                return MavResult::MAV_RESULT_FAILED;
            }
        }
        self.armed = true;
        self.anchor = Some(kin.p);
        match self.kind {
            VehicleKind::Rover => say(out, MavSeverity::MAV_SEVERITY_INFO, "Throttle armed"),
            VehicleKind::Copter => {
                if self.ready {
                    // ArduCopter resets home on arming and tells it, with the EKF origin.
                    self.set_home(kin, None);
                    for id in [GPS_GLOBAL_ORIGIN_DATA::ID, HOME_POSITION_DATA::ID] {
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

    /// The firmware's pre-arm report (`AP_Arming::update`, 1 Hz): while disarmed, each failing
    /// check as "PreArm: <reason>" (CRITICAL) every 30 s, and within 4 s of the checks
    /// starting to fail (so right after a disarm). Not before the position estimate: the
    /// plant's compressed start would make it a different timeline from the firmware's.
    pub(super) fn prearm_report(&mut self, t: f64, out: &mut Vec<Action>) {
        let failures = if self.armed || !self.ready {
            Vec::new()
        } else {
            self.pre_arm_failures()
        };
        let r = &mut self.prearm;
        if !failures.is_empty() && r.last_passed {
            r.report_now = true;
        }
        r.last_passed = failures.is_empty();
        let since = t - r.last_display;
        if !((r.report_now && since > 4.0) || since > 30.0) {
            return;
        }
        r.report_now = false;
        r.last_display = t;
        for why in failures {
            say(
                out,
                MavSeverity::MAV_SEVERITY_CRITICAL,
                &format!("PreArm: {why}"),
            );
        }
    }

    /// What refuses arming once the position estimate is ready: the fence, the copter's GCS
    /// failsafe, the mode (ArduPilot runs every check and reports each failure).
    fn pre_arm_failures(&self) -> Vec<String> {
        let mut failures = Vec::new();
        if let Some(why) = self.fence_pre_arm_failure() {
            failures.push(why);
        }
        if self.gcs_failsafe_on() {
            failures.push("GCS failsafe on".to_owned());
        }
        let not_armable = match self.kind {
            VehicleKind::Copter => matches!(self.mode, COPTER_RTL | COPTER_LAND | COPTER_BRAKE)
                .then(|| format!("{} mode not armable", mode_name(self.kind, self.mode))),
            VehicleKind::Rover => (self.mode == ROVER_RTL).then(|| "Mode not armable".to_owned()),
        };
        failures.extend(not_armable);
        failures
    }

    /// The reason ArduPilot gives for refusing to arm before its EKF uses GPS.
    fn arm_refusal(&self) -> &'static str {
        match (self.kind, self.gps_fix) {
            (_, false) => "AHRS: waiting for home",
            (VehicleKind::Rover, true) => "AHRS: not using configured AHRS type",
            (VehicleKind::Copter, true) => "Need Position Estimate",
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

    /// Whether an interval of `interval_us` is faster than the main loop serves: ArduPilot
    /// grants whole milliseconds down to 1000 / (0.8 x SCHED_LOOP_RATE), truncated (Rover at
    /// 50 Hz: 25 ms, so 40 Hz; Copter at 400 Hz: 3 ms, so 333 Hz).
    fn too_fast(&self, interval_us: f32) -> bool {
        let loop_hz = self.params.get("SCHED_LOOP_RATE", 50.0).max(1.0);
        let interval_ms = (f64::from(interval_us) / 1000.0).floor();
        let min_ms = (1000.0 / (0.8 * loop_hz)).floor();
        interval_ms < min_ms
    }
}
