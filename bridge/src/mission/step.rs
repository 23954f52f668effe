//! One step of a vehicle's preparation, hold or stop ([`Step`]): what it sends ([`Out`]) and
//! how it is confirmed from the vehicle's own state, polled ([`poll_step`]) until it is done
//! or fails with a reason ([`Poll`]). The sequence of steps is a job's (`prepare.rs`).
//!
//! * `Telemetry`: heartbeat and a mission-plane position known (a real fix).
//! * `Mode(m)`: MAV_CMD_DO_SET_MODE (176, param1 = 1, param2 = m), confirmed from
//!   HEARTBEAT.custom_mode.
//! * `Param`: a bit of a parameter set or cleared (PARAM_REQUEST_READ, then PARAM_SET of the
//!   value with the bit changed), confirmed by PARAM_VALUE (GUID_OPTIONS bit 3 for the
//!   `attitude` profile).
//! * `Arm` / `Disarm`: MAV_CMD_COMPONENT_ARM_DISARM (400, param1 = 1 / 0), confirmed from
//!   HEARTBEAT; refused arming is retried with exponential back-off and the autopilot's
//!   PreArm reason is kept for the report.
//! * `Takeoff`: MAV_CMD_NAV_TAKEOFF (22, param7 = altitude above home), confirmed from a
//!   position received after the command, armed, at the altitude (the climb confirms it
//!   even when its COMMAND_ACK was lost). A copter already in the air when the step
//!   begins (a start while an earlier stop still lands it) is not asked (ArduCopter refuses
//!   "already flying"): the step is done and the law climbs it to the formation altitude.
//! * `SetParam`: a parameter to a value (PARAM_REQUEST_READ first, its value kept as the
//!   one to give back: [`Job::originals`]; then PARAM_SET), confirmed by PARAM_VALUE; a
//!   value already in force is done at once (a resume finds it set).
//! * `HoldPosition`: the copter's position and yaw now, as a GUIDED position target
//!   (SET_POSITION_TARGET_LOCAL_NED, position only: ArduCopter holds it indefinitely),
//!   sent a few times a second apart (a lossy link loses one).
//! * `HoldAtOnce`: the same target sent once, done at once, before anything that waits on
//!   the vehicle (a mode is confirmed only by the next heartbeat, up to a second later). In
//!   GUIDED it replaces the law's last command at once: an attitude target would fly on
//!   for the firmware's GUID_TIMEOUT (3 s), accelerating and sinking the copter. Outside
//!   GUIDED the firmware ignores it; with no position known there is nothing to send.
//! * `Slow`: wait until the vehicle's ground speed is below a bound (a boat stopping in HOLD
//!   before it is disarmed).
//! * `Disarmed`: wait until the vehicle disarms itself (a copter after LAND).
//!
//! A command that gets no COMMAND_ACK within `ack_s` is sent again; after
//! `command_attempts` unacknowledged sends the step fails with that reason.

use mavlink::dialects::ardupilotmega::{MavCmd, MavLandedState, MavMessage, MavResult};
use tokio::time::{Duration, Instant};

use crate::config::TimeoutConfig;
use crate::firmware::Mode;
use crate::mavmsg;
use crate::registry::Vehicle;

/// A copter this high above its origin after a takeoff was sent is climbing on it.
const CLIMBING_M: f64 = 1.0;

/// One preparation step.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    Telemetry,
    Mode(Mode),
    Param {
        name: &'static str,
        bit: u32,
        /// Set the bit (true) or clear it.
        on: bool,
    },
    /// A parameter to `value`.
    SetParam {
        name: &'static str,
        value: f32,
    },
    /// Hold position and altitude where the copter is (GUIDED).
    HoldPosition,
    /// The hold's position target sent once, without waiting (see the module's list).
    HoldAtOnce,
    Arm,
    /// Climb to `altitude` (above the vehicle's own origin, m).
    Takeoff {
        altitude: f64,
    },
    /// Wait until the ground speed is below `speed` (m/s).
    Slow {
        speed: f64,
    },
    Disarm,
    /// Wait until the vehicle disarms itself (after landing).
    Disarmed,
    /// Flight termination (MAV_CMD_DO_FLIGHTTERMINATION), until the vehicle reports
    /// disarmed: the last rung of the geofence's escalation (`mission::fence`).
    Terminate,
}

/// What a step wants sent.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    Command {
        cmd: MavCmd,
        params: [f32; 7],
    },
    ParamRead {
        name: &'static str,
    },
    ParamSet {
        name: &'static str,
        value: f32,
    },
    /// A GUIDED position target in the vehicle's own local NED (m) with its yaw (rad).
    PositionTarget {
        ned: [f32; 3],
        yaw: f32,
    },
}

impl Out {
    /// The MAVLink message that carries this to vehicle `sysid` (`boot_ms`: our time since
    /// start, for a position target).
    pub fn message(&self, sysid: u8, boot_ms: u32) -> MavMessage {
        match *self {
            Out::Command { cmd, params } => mavmsg::command_long(sysid, cmd, params),
            Out::ParamRead { name } => mavmsg::param_request_read(sysid, name),
            Out::ParamSet { name, value } => mavmsg::param_set(sysid, name, value),
            Out::PositionTarget { ned, yaw } => {
                crate::adapters::position_target(sysid, boot_ms, ned, yaw)
            }
        }
    }
}

/// How many times, a second apart, a hold's position target is sent.
pub const HOLD_TARGET_SENDS: u32 = 3;

/// A job's verdict after a poll.
#[derive(Debug, Clone, PartialEq)]
pub enum Poll {
    Busy,
    Done,
    Failed(String),
}

#[derive(Debug, Clone)]
pub(super) struct Progress {
    pub(super) started: Instant,
    next_send: Instant,
    pub(super) last_sent: Option<Instant>,
    /// Sends in a row without any COMMAND_ACK.
    unacked: u32,
    sends: u32,
    backoff: Duration,
    refusal: Option<String>,
    /// A COMMAND_ACK ACCEPTED was received for this step.
    accepted: bool,
    /// The position target a hold keeps (the vehicle's own local NED, m; yaw, rad): where
    /// it was when the hold began.
    hold: Option<([f32; 3], f32)>,
}

impl Progress {
    pub(super) fn new(now: Instant) -> Self {
        Self {
            started: now,
            next_send: now,
            last_sent: None,
            unacked: 0,
            sends: 0,
            backoff: Duration::from_secs(1),
            refusal: None,
            accepted: false,
            hold: None,
        }
    }
}

/// Vehicle `v`'s position (its own local NED, m) and yaw (rad) now, as a hold's target.
fn hold_target(v: &Vehicle) -> Option<([f32; 3], f32)> {
    let (l, yaw) = (v.local?, v.yaw()?);
    Some(([l.p.x as f32, l.p.y as f32, l.p.z as f32], yaw as f32))
}

/// The step as the status names it: "takeoff to 10.0 m".
pub fn step_name(s: &Step) -> String {
    match s {
        Step::Telemetry => "telemetry".into(),
        Step::Mode(m) => format!("mode {}", m.name),
        Step::Param { name, bit, on } => {
            format!("{name} bit {bit} {}", if *on { "set" } else { "cleared" })
        }
        Step::SetParam { name, value } => format!("{name} to {value}"),
        Step::HoldPosition => "holding position".into(),
        Step::HoldAtOnce => "position target at once".into(),
        Step::Arm => "arming".into(),
        Step::Takeoff { altitude } => format!("takeoff to {altitude:.1} m"),
        Step::Slow { speed } => format!("slowing below {speed:.1} m/s"),
        Step::Disarm => "disarming".into(),
        Step::Disarmed => "landing (until disarmed)".into(),
        Step::Terminate => "flight termination".into(),
    }
}

/// Whether the copter `v` is off the ground: its landed state (EXTENDED_SYS_STATE) when it
/// reports one, else its height above 1 m.
pub fn airborne(v: &Vehicle) -> bool {
    use MavLandedState as L;
    match v.landed {
        Some(
            L::MAV_LANDED_STATE_IN_AIR | L::MAV_LANDED_STATE_LANDING | L::MAV_LANDED_STATE_TAKEOFF,
        ) => true,
        Some(L::MAV_LANDED_STATE_ON_GROUND) => false,
        _ => v.height().is_some_and(|h| h > 1.0),
    }
}

/// Whether two parameter values are the same (PARAM_VALUE carries a float; an integer
/// parameter comes back exact, a real one within its float rounding).
pub fn same_param(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-4 * a.abs().max(b.abs()).max(1.0)
}

fn secs(d: f64) -> Duration {
    Duration::from_secs_f64(d.max(0.0))
}

/// Bookkeeping of a command step: ack, refusal, retry. Returns `Some(verdict)` to stop.
#[allow(clippy::too_many_arguments)] // one call per command step; a struct would only rename them
fn command_step(
    cmd: MavCmd,
    params: [f32; 7],
    p: &mut Progress,
    v: &Vehicle,
    now: Instant,
    t: &TimeoutConfig,
    backoff_on_refusal: bool,
    out: &mut Vec<Out>,
) -> Option<Poll> {
    if let Some(sent) = p.last_sent {
        match v.ack_since(cmd, sent) {
            Some(MavResult::MAV_RESULT_ACCEPTED | MavResult::MAV_RESULT_IN_PROGRESS) => {
                p.unacked = 0;
                p.accepted = true;
                p.last_sent = None;
            }
            Some(result) => {
                p.unacked = 0;
                // The PreArm reason when the vehicle gave one (other texts arrive too, e.g.
                // "AHRS: EKF3 active", and say nothing of the refusal).
                let text = v
                    .prearm_since(p.started)
                    .or_else(|| v.text_since(sent))
                    .map(str::to_string);
                let why = match text {
                    Some(s) => format!("{result:?}: {s}"),
                    None => format!("{result:?}"),
                };
                if p.refusal.as_deref() != Some(why.as_str()) {
                    tracing::warn!(sysid = v.sysid, command = ?cmd, reason = %why, "command refused");
                }
                p.refusal = Some(why);
                if matches!(
                    result,
                    MavResult::MAV_RESULT_UNSUPPORTED | MavResult::MAV_RESULT_DENIED
                ) && !backoff_on_refusal
                {
                    return Some(Poll::Failed(format!(
                        "refused ({})",
                        p.refusal.clone().unwrap_or_default()
                    )));
                }
                if backoff_on_refusal {
                    // Refused: wait longer before the next attempt.
                    p.next_send = sent + p.backoff;
                    p.backoff = (p.backoff * 2).min(Duration::from_secs(8));
                }
                // Acknowledged: forget the ack so it is not counted twice.
                p.last_sent = None;
            }
            None => {}
        }
    }
    if now >= p.next_send {
        if p.last_sent.is_some() {
            // The previous send was never acknowledged.
            p.unacked += 1;
            if p.unacked >= t.command_attempts {
                return Some(Poll::Failed(format!(
                    "no COMMAND_ACK to {cmd:?} after {} attempts",
                    p.unacked
                )));
            }
        }
        out.push(Out::Command { cmd, params });
        p.sends += 1;
        p.last_sent = Some(now);
        p.next_send = now + secs(t.ack_s);
    }
    None
}

fn timed_out(p: &Progress, now: Instant, limit_s: f64) -> bool {
    now.duration_since(p.started) > secs(limit_s)
}

fn with_reason(base: String, p: &Progress) -> Poll {
    match &p.refusal {
        Some(r) => Poll::Failed(format!("{base}; last refusal: {r}")),
        None => Poll::Failed(base),
    }
}

pub(super) fn poll_step(
    step: &Step,
    p: &mut Progress,
    v: &Vehicle,
    height: Option<f64>,
    now: Instant,
    t: &TimeoutConfig,
    out: &mut Vec<Out>,
) -> Poll {
    // Mode and arming are confirmed by a heartbeat received after the step began (an older
    // one may predate a change still in flight).
    let fresh_heartbeat = v.last_heartbeat.is_some_and(|t| t > p.started);
    match step {
        Step::Telemetry => {
            if v.staleness(now, secs(t.telemetry_s.min(3.0))).is_none() {
                return Poll::Done;
            }
            if timed_out(p, now, t.telemetry_s) {
                let why = v.staleness(now, secs(3.0)).unwrap_or_default();
                let fix = if v.has_fix() {
                    String::new()
                } else {
                    "; the autopilot has no position (no GPS fix or its EKF not using it)".into()
                };
                return Poll::Failed(format!(
                    "no telemetry within {:.0} s ({why}{fix})",
                    t.telemetry_s
                ));
            }
            Poll::Busy
        }
        Step::Mode(m) => {
            if v.custom_mode == Some(m.number) && fresh_heartbeat {
                return Poll::Done;
            }
            if timed_out(p, now, t.mode_s) {
                return with_reason(format!("not confirmed within {:.0} s", t.mode_s), p);
            }
            let params = [1.0, m.number as f32, 0.0, 0.0, 0.0, 0.0, 0.0];
            match command_step(MavCmd::MAV_CMD_DO_SET_MODE, params, p, v, now, t, true, out) {
                Some(verdict) => verdict,
                None => Poll::Busy,
            }
        }
        Step::Arm | Step::Disarm => {
            let arm = *step == Step::Arm;
            if v.armed == arm && fresh_heartbeat {
                return Poll::Done;
            }
            let limit = if arm { t.arm_s } else { t.mode_s };
            if timed_out(p, now, limit) {
                let what = if arm { "armed" } else { "disarmed" };
                return with_reason(
                    format!("not {what} within {limit:.0} s ({} attempts)", p.sends),
                    p,
                );
            }
            let params = [f32::from(u8::from(arm)), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            match command_step(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                params,
                p,
                v,
                now,
                t,
                true,
                out,
            ) {
                Some(verdict) => verdict,
                None => Poll::Busy,
            }
        }
        Step::Param { name, bit, on } => {
            let known = v.params.get(*name).map(|(_, value)| *value as u32);
            if known.is_some_and(|value| (value & bit != 0) == *on) {
                return Poll::Done;
            }
            if timed_out(p, now, t.param_s) {
                return Poll::Failed(format!(
                    "no PARAM_VALUE confirming it within {:.0} s",
                    t.param_s
                ));
            }
            if now >= p.next_send {
                out.push(match known {
                    Some(value) => Out::ParamSet {
                        name,
                        value: if *on { value | bit } else { value & !bit } as f32,
                    },
                    None => Out::ParamRead { name },
                });
                p.sends += 1;
                p.next_send = now + secs(t.ack_s);
            }
            Poll::Busy
        }
        Step::SetParam { name, value } => {
            let known = v.params.get(*name).map(|(at, x)| (*at, *x));
            // Confirmed by a PARAM_VALUE after our PARAM_SET, or found so at once.
            if let Some((at, x)) = known {
                if same_param(x, *value) && (p.sends == 0 || p.last_sent.is_some_and(|s| at >= s)) {
                    return Poll::Done;
                }
            }
            if timed_out(p, now, t.param_s) {
                let seen = known.map_or("no PARAM_VALUE".into(), |(_, x)| format!("it reads {x}"));
                return Poll::Failed(format!(
                    "{name} could not be set to {value} within {:.0} s ({seen})",
                    t.param_s
                ));
            }
            if now >= p.next_send {
                out.push(match known {
                    Some(_) => Out::ParamSet {
                        name,
                        value: *value,
                    },
                    None => Out::ParamRead { name },
                });
                if known.is_some() {
                    p.last_sent = Some(now);
                }
                p.sends += 1;
                p.next_send = now + secs(t.ack_s);
            }
            Poll::Busy
        }
        Step::HoldAtOnce => {
            if let Some((ned, yaw)) = hold_target(v) {
                out.push(Out::PositionTarget { ned, yaw });
            }
            Poll::Done
        }
        Step::HoldPosition => {
            if p.sends >= HOLD_TARGET_SENDS {
                return Poll::Done;
            }
            if p.hold.is_none() {
                let Some(target) = hold_target(v) else {
                    return Poll::Failed("no position to hold".into());
                };
                p.hold = Some(target);
            }
            if let (true, Some((ned, yaw))) = (now >= p.next_send, p.hold) {
                out.push(Out::PositionTarget { ned, yaw });
                p.sends += 1;
                p.next_send = now + Duration::from_secs(1);
            }
            Poll::Busy
        }
        Step::Takeoff { altitude: target } => {
            if p.sends == 0 && v.armed && airborne(v) {
                return Poll::Done;
            }
            // Only a position received after the first command counts (and only while armed).
            // The climb itself confirms the takeoff: its COMMAND_ACK can be lost, and the
            // command sent again is then refused "already flying".
            let fresh = p.sends > 0 && v.last_position.is_some_and(|at| at > p.started);
            if let (Some(h), true) = (height, fresh && v.armed) {
                if h >= target - 0.5 {
                    return Poll::Done;
                }
                if h >= CLIMBING_M.min(0.5 * target) {
                    // Climbing on a command whose answer was lost: wait for the climb.
                    p.accepted = true;
                }
            }
            if timed_out(p, now, t.takeoff_s) {
                let h = height.map_or("unknown".into(), |h| format!("{h:.2} m"));
                return with_reason(
                    format!(
                        "altitude {h}, not {target:.1} m within {:.0} s",
                        t.takeoff_s
                    ),
                    p,
                );
            }
            // Once accepted, wait for the climb; resend only if refused or unacknowledged.
            if p.accepted {
                return Poll::Busy;
            }
            let params = [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, target.max(1.0) as f32];
            let verdict =
                command_step(MavCmd::MAV_CMD_NAV_TAKEOFF, params, p, v, now, t, true, out);
            if p.accepted {
                out.retain(|o| {
                    !matches!(
                        o,
                        Out::Command {
                            cmd: MavCmd::MAV_CMD_NAV_TAKEOFF,
                            ..
                        }
                    )
                });
                return Poll::Busy;
            }
            verdict.unwrap_or(Poll::Busy)
        }
        Step::Slow { speed } => {
            let moving = v.local.map(|l| l.v.xy().norm());
            if !v.armed || moving.is_some_and(|s| s < *speed) {
                return Poll::Done;
            }
            if timed_out(p, now, t.mode_s) {
                // Still drifting (waves, current): disarm all the same.
                return Poll::Done;
            }
            Poll::Busy
        }
        Step::Disarmed => {
            if !v.armed && fresh_heartbeat {
                return Poll::Done;
            }
            if timed_out(p, now, t.land_s) {
                return Poll::Failed(format!("still armed after {:.0} s", t.land_s));
            }
            Poll::Busy
        }
        Step::Terminate => {
            if !v.armed && fresh_heartbeat {
                return Poll::Done;
            }
            if timed_out(p, now, t.mode_s) {
                return with_reason(format!("still armed after {:.0} s", t.mode_s), p);
            }
            let params = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            match command_step(
                MavCmd::MAV_CMD_DO_FLIGHTTERMINATION,
                params,
                p,
                v,
                now,
                t,
                false,
                out,
            ) {
                Some(verdict) => verdict,
                None => Poll::Busy,
            }
        }
    }
}
