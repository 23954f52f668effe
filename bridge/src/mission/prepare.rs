//! Preparing one vehicle: a list of steps, each confirmed from telemetry and COMMAND_ACK,
//! each with a time-out and a reason when it fails. Polled by the service (no task of its
//! own, so the control loop and the link events are never blocked):
//!
//! * `Telemetry`: heartbeat and a mission-frame position known.
//! * `Mode(m)`: MAV_CMD_DO_SET_MODE (176, param1 = 1, param2 = m), confirmed from
//!   HEARTBEAT.custom_mode.
//! * `Param`: a bit of a parameter set (PARAM_REQUEST_READ, then PARAM_SET of the value with
//!   the bit), confirmed by PARAM_VALUE (GUID_OPTIONS bit 3 for the `attitude` profile).
//! * `Arm`: MAV_CMD_COMPONENT_ARM_DISARM (400, param1 = 1), confirmed from HEARTBEAT;
//!   refusals are retried with exponential back-off and the autopilot's STATUSTEXT reason is
//!   kept for the report.
//! * `Takeoff`: MAV_CMD_NAV_TAKEOFF (22, param7 = altitude above home), confirmed from the
//!   altitude.
//!
//! A command that gets no COMMAND_ACK within `ack_s` is sent again; after
//! `command_attempts` unacknowledged sends the step fails with that reason.

use std::collections::VecDeque;

use mavlink::dialects::ardupilotmega::{MavCmd, MavResult};
use tokio::time::{Duration, Instant};

use crate::config::TimeoutConfig;
use crate::registry::Vehicle;

/// One preparation step.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    Telemetry,
    Mode {
        mode: u32,
        name: &'static str,
    },
    Param {
        name: &'static str,
        bit: u32,
    },
    Arm,
    /// Climb to `altitude` (mission frame, up, m).
    Takeoff {
        altitude: f64,
    },
}

/// What a step wants sent.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    Command { cmd: MavCmd, params: [f32; 7] },
    ParamRead { name: &'static str },
    ParamSet { name: &'static str, value: f32 },
}

/// A job's verdict after a poll.
#[derive(Debug, Clone, PartialEq)]
pub enum Poll {
    Busy,
    Done,
    Failed(String),
}

#[derive(Debug, Clone)]
struct Progress {
    started: Instant,
    next_send: Instant,
    last_sent: Option<Instant>,
    /// Sends in a row without any COMMAND_ACK.
    unacked: u32,
    sends: u32,
    backoff: Duration,
    refusal: Option<String>,
    start_altitude: Option<f64>,
    /// A COMMAND_ACK ACCEPTED was received for this step.
    accepted: bool,
}

impl Progress {
    fn new(now: Instant) -> Self {
        Self {
            started: now,
            next_send: now,
            last_sent: None,
            unacked: 0,
            sends: 0,
            backoff: Duration::from_secs(1),
            refusal: None,
            start_altitude: None,
            accepted: false,
        }
    }
}

/// The steps of one vehicle, run in order.
#[derive(Debug, Clone)]
pub struct Job {
    pub sysid: u8,
    steps: VecDeque<Step>,
    cur: Option<Progress>,
    done: bool,
    failed: Option<String>,
}

fn step_name(s: &Step) -> String {
    match s {
        Step::Telemetry => "telemetry".into(),
        Step::Mode { name, .. } => format!("mode {name}"),
        Step::Param { name, bit } => format!("{name} bit {bit}"),
        Step::Arm => "arming".into(),
        Step::Takeoff { altitude } => format!("takeoff to {altitude:.1} m"),
    }
}

impl Job {
    pub fn new(sysid: u8, steps: Vec<Step>) -> Self {
        Self {
            sysid,
            steps: steps.into(),
            cur: None,
            done: false,
            failed: None,
        }
    }

    pub fn is_done(&self) -> bool {
        self.done
    }

    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// The step being worked on.
    pub fn current(&self) -> Option<&Step> {
        self.steps.front()
    }

    /// Advances the job; `altitude` is the vehicle's mission-frame altitude (up) if known.
    pub fn poll(
        &mut self,
        v: &Vehicle,
        altitude: Option<f64>,
        now: Instant,
        t: &TimeoutConfig,
        out: &mut Vec<Out>,
    ) -> Poll {
        if let Some(f) = &self.failed {
            return Poll::Failed(f.clone());
        }
        loop {
            let Some(step) = self.steps.front().cloned() else {
                self.done = true;
                return Poll::Done;
            };
            let p = self.cur.get_or_insert_with(|| Progress::new(now));
            match poll_step(&step, p, v, altitude, now, t, out) {
                Poll::Done => {
                    tracing::info!(sysid = self.sysid, step = %step_name(&step), "step confirmed");
                    self.steps.pop_front();
                    self.cur = None;
                }
                Poll::Busy => return Poll::Busy,
                Poll::Failed(why) => {
                    let why = format!("sysid {}: {}: {why}", self.sysid, step_name(&step));
                    tracing::warn!(reason = %why, "step failed");
                    self.failed = Some(why.clone());
                    return Poll::Failed(why);
                }
            }
        }
    }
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
                let text = v.text_since(sent).map(str::to_string);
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

fn poll_step(
    step: &Step,
    p: &mut Progress,
    v: &Vehicle,
    altitude: Option<f64>,
    now: Instant,
    t: &TimeoutConfig,
    out: &mut Vec<Out>,
) -> Poll {
    // Mode and arming are confirmed by a heartbeat received after the step began (an older
    // one may predate a change still in flight).
    let fresh_heartbeat = v.last_heartbeat.is_some_and(|t| t >= p.started);
    match step {
        Step::Telemetry => {
            if v.staleness(now, secs(t.telemetry_s.min(3.0))).is_none() {
                return Poll::Done;
            }
            if timed_out(p, now, t.telemetry_s) {
                let why = v.staleness(now, secs(3.0)).unwrap_or_default();
                return Poll::Failed(format!(
                    "no telemetry within {:.0} s ({why})",
                    t.telemetry_s
                ));
            }
            Poll::Busy
        }
        Step::Mode { mode, .. } => {
            if v.custom_mode == Some(*mode) && fresh_heartbeat {
                return Poll::Done;
            }
            if timed_out(p, now, t.mode_s) {
                return with_reason(format!("not confirmed within {:.0} s", t.mode_s), p);
            }
            let params = [1.0, *mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0];
            match command_step(MavCmd::MAV_CMD_DO_SET_MODE, params, p, v, now, t, true, out) {
                Some(verdict) => verdict,
                None => Poll::Busy,
            }
        }
        Step::Arm => {
            if v.armed && fresh_heartbeat {
                return Poll::Done;
            }
            if timed_out(p, now, t.arm_s) {
                return with_reason(
                    format!("not armed within {:.0} s ({} attempts)", t.arm_s, p.sends),
                    p,
                );
            }
            let params = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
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
        Step::Param { name, bit } => {
            let known = v.params.get(*name).map(|(_, value)| *value);
            match known {
                Some(value) if (value as u32) & bit != 0 => return Poll::Done,
                _ => {}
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
                        value: ((value as u32) | bit) as f32,
                    },
                    None => Out::ParamRead { name },
                });
                p.sends += 1;
                p.next_send = now + secs(t.ack_s);
            }
            Poll::Busy
        }
        Step::Takeoff { altitude: target } => {
            let Some(h) = altitude else {
                if timed_out(p, now, t.takeoff_s) {
                    return Poll::Failed("no altitude".into());
                }
                return Poll::Busy;
            };
            let h0 = *p.start_altitude.get_or_insert(h);
            if h >= target - 0.5 {
                return Poll::Done;
            }
            if timed_out(p, now, t.takeoff_s) {
                return with_reason(
                    format!(
                        "altitude {h:.2} m, not {target:.1} m within {:.0} s",
                        t.takeoff_s
                    ),
                    p,
                );
            }
            // Once accepted, wait for the climb; resend only if refused or unacknowledged.
            if p.accepted {
                return Poll::Busy;
            }
            let above_home = (target - h0).max(1.0) as f32;
            let params = [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, above_home];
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::handle::VehicleKind;
    use crate::registry::Ack;

    fn vehicle() -> Vehicle {
        let mut v = Vehicle::new(3, VehicleKind::Usv, Some(0), 0, "x".into());
        v.last_heartbeat = Some(Instant::now());
        v.last_position = Some(Instant::now());
        v
    }

    fn t() -> TimeoutConfig {
        TimeoutConfig {
            ack_s: 1.0,
            command_attempts: 3,
            telemetry_s: 5.0,
            mode_s: 10.0,
            arm_s: 20.0,
            param_s: 5.0,
            takeoff_s: 10.0,
        }
    }

    #[tokio::test(start_paused = true)]
    async fn mode_then_arm_confirmed_from_heartbeat() {
        let mut v = vehicle();
        v.custom_mode = Some(0);
        let mut job = Job::new(
            3,
            vec![
                Step::Telemetry,
                Step::Mode {
                    mode: 15,
                    name: "GUIDED",
                },
                Step::Arm,
            ],
        );
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert!(
            matches!(out[0], Out::Command { cmd: MavCmd::MAV_CMD_DO_SET_MODE, params } if params[1] == 15.0)
        );
        out.clear();
        v.custom_mode = Some(15);
        tokio::time::advance(Duration::from_millis(10)).await;
        v.last_heartbeat = Some(Instant::now());
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert!(matches!(
            out[0],
            Out::Command {
                cmd: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                ..
            }
        ));
        v.armed = true;
        tokio::time::advance(Duration::from_millis(10)).await;
        v.last_heartbeat = Some(Instant::now());
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
        assert!(job.is_done());
    }

    #[tokio::test(start_paused = true)]
    async fn unacknowledged_commands_are_retried_then_reported() {
        let mut v = vehicle();
        v.custom_mode = Some(0);
        let mut job = Job::new(
            3,
            vec![Step::Mode {
                mode: 15,
                name: "GUIDED",
            }],
        );
        let mut out = Vec::new();
        let mut verdict = Poll::Busy;
        for _ in 0..100 {
            verdict = job.poll(&v, None, Instant::now(), &t(), &mut out);
            if verdict != Poll::Busy {
                break;
            }
            tokio::time::advance(Duration::from_millis(100)).await;
        }
        assert_eq!(out.len(), 3, "sent {out:?}");
        match verdict {
            Poll::Failed(why) => assert!(why.contains("no COMMAND_ACK"), "{why}"),
            other => panic!("{other:?}"),
        }
        v.last_heartbeat = None;
    }

    #[tokio::test(start_paused = true)]
    async fn refused_arming_backs_off_and_fails_with_the_reason() {
        let mut v = vehicle();
        let mut job = Job::new(3, vec![Step::Arm]);
        let mut out = Vec::new();
        let start = Instant::now();
        let mut sends = Vec::new();
        let verdict = loop {
            out.clear();
            let now = Instant::now();
            let verdict = job.poll(&v, None, now, &t(), &mut out);
            if !out.is_empty() {
                sends.push(now.duration_since(start).as_secs_f64());
                // The autopilot refuses at once, with a reason.
                v.last_text = Some((now, "PreArm: Need Position Estimate".into()));
                v.acks.insert(
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM as u32,
                    Ack {
                        at: now,
                        result: MavResult::MAV_RESULT_FAILED,
                    },
                );
            }
            if verdict != Poll::Busy {
                break verdict;
            }
            tokio::time::advance(Duration::from_millis(100)).await;
        };
        match verdict {
            Poll::Failed(why) => {
                assert!(why.contains("PreArm: Need Position Estimate"), "{why}");
                assert!(why.contains("not armed within 20 s"), "{why}");
            }
            other => panic!("{other:?}"),
        }
        // Back-off: 1, 2, 4, 8, 8 ... s between attempts.
        let gaps: Vec<f64> = sends.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(
            gaps[0] >= 0.9 && gaps[1] >= 1.9 && gaps[2] >= 3.9,
            "{gaps:?}"
        );
        assert!(sends.len() <= 7, "{sends:?}");
    }

    #[tokio::test(start_paused = true)]
    async fn param_read_modify_write_and_takeoff() {
        let mut v = vehicle();
        let mut job = Job::new(
            3,
            vec![
                Step::Param {
                    name: "GUID_OPTIONS",
                    bit: 8,
                },
                Step::Takeoff { altitude: 5.0 },
            ],
        );
        let mut out = Vec::new();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert_eq!(
            out,
            vec![Out::ParamRead {
                name: "GUID_OPTIONS"
            }]
        );
        v.params
            .insert("GUID_OPTIONS".into(), (Instant::now(), 1.0));
        tokio::time::advance(Duration::from_millis(1100)).await;
        out.clear();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert_eq!(
            out,
            vec![Out::ParamSet {
                name: "GUID_OPTIONS",
                value: 9.0
            }]
        );
        v.params
            .insert("GUID_OPTIONS".into(), (Instant::now(), 9.0));
        out.clear();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert!(
            matches!(out[0], Out::Command { cmd: MavCmd::MAV_CMD_NAV_TAKEOFF, params } if params[6] == 5.0)
        );
        assert_eq!(
            job.poll(&v, Some(4.6), Instant::now(), &t(), &mut out),
            Poll::Done
        );
    }
}
