//! Preparing (and stopping) one vehicle: a list of steps, each confirmed from the vehicle's
//! own state (HEARTBEAT mode and armed flag, its position, PARAM_VALUE) and COMMAND_ACK,
//! each with a time-out and a reason when it fails. Polled by the service (no task of its
//! own, so the control loop and the link events are never blocked). The steps themselves,
//! what each sends and how it is confirmed, are `step.rs`'s.
//!
//! A mode or arming confirmed once is checked again while later steps run: ArduPilot applies
//! its start-up mode a moment after boot and ArduCopter disarms itself 10 s after arming on the
//! ground, so a step confirmed once can be undone. The step is then done again, up to
//! [`MAX_REDO`] times, and the job fails with what the vehicle did.

use std::collections::VecDeque;

use tokio::time::Instant;

use crate::config::TimeoutConfig;
use crate::firmware::{mode_name, Mode};
use crate::registry::Vehicle;

pub use super::step::{airborne, same_param, Out, Poll, Step, HOLD_TARGET_SENDS};
use super::step::{poll_step, step_name, Progress};

/// How often a mode or arming undone by the vehicle is done again before the job fails.
pub const MAX_REDO: u32 = 5;

/// The steps of one vehicle, run in order.
#[derive(Debug, Clone)]
pub struct Job {
    pub sysid: u8,
    steps: VecDeque<Step>,
    cur: Option<Progress>,
    done: bool,
    failed: Option<String>,
    /// The mode confirmed last, and when: kept while the later steps run.
    mode: Option<(Mode, Instant)>,
    /// When arming was confirmed: kept while the later steps run.
    armed: Option<Instant>,
    redo: u32,
    /// Parameters found at another value than the one set, with the value found: what a
    /// stop gives back.
    originals: Vec<(&'static str, f32)>,
    /// The values of every parameter the job sets were asked for at its first poll: each
    /// set step then finds its value known and sends its PARAM_SET at once, instead of
    /// waiting a round trip (on a lossy link, often a retry) for its own read.
    read_ahead: bool,
}

impl Job {
    pub fn new(sysid: u8, steps: Vec<Step>) -> Self {
        Self {
            sysid,
            steps: steps.into(),
            cur: None,
            done: false,
            failed: None,
            mode: None,
            armed: None,
            redo: 0,
            originals: Vec::new(),
            read_ahead: false,
        }
    }

    /// The parameters this job set and the values they had before (taken: each is
    /// reported once).
    pub fn take_originals(&mut self) -> Vec<(&'static str, f32)> {
        std::mem::take(&mut self.originals)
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

    /// The steps left, the current first.
    pub fn steps(&self) -> impl Iterator<Item = &Step> {
        self.steps.iter()
    }

    /// What the job waits for, for the status: "sysid 5: takeoff to 10.0 m".
    pub fn describe(&self) -> Option<String> {
        self.current()
            .map(|s| format!("sysid {}: {}", self.sysid, step_name(s)))
    }

    /// A mode or arming confirmed earlier and undone since (seen in a heartbeat after the
    /// confirmation): the step to do again, and what the vehicle did.
    fn undone(&self, v: &Vehicle, next: &Step) -> Option<(Step, String)> {
        let hb = v.last_heartbeat?;
        if let Some((m, at)) = self.mode {
            if hb > at && v.custom_mode.is_some_and(|c| c != m.number) {
                let now_in = mode_name(v.kind, v.custom_mode.unwrap_or(0));
                return Some((Step::Mode(m), format!("left {} for {now_in}", m.name)));
            }
        }
        if let Some(at) = self.armed {
            let disarming = matches!(next, Step::Disarm | Step::Disarmed | Step::Terminate);
            if hb > at && !v.armed && !disarming {
                return Some((Step::Arm, "disarmed itself".into()));
            }
        }
        None
    }

    /// Advances the job; `height` is the vehicle's height above its own origin, if known.
    pub fn poll(
        &mut self,
        v: &Vehicle,
        height: Option<f64>,
        now: Instant,
        t: &TimeoutConfig,
        out: &mut Vec<Out>,
    ) -> Poll {
        if let Some(f) = &self.failed {
            return Poll::Failed(f.clone());
        }
        if !self.read_ahead {
            self.read_ahead = true;
            // A set step at the front reads its own value below.
            let front = usize::from(matches!(self.steps.front(), Some(Step::SetParam { .. })));
            let sets = self.steps.iter().skip(front).filter_map(|s| match s {
                Step::SetParam { name, .. } => Some(*name),
                _ => None,
            });
            for name in sets {
                if !v.params.contains_key(name) {
                    out.push(Out::ParamRead { name });
                }
            }
        }
        loop {
            let Some(step) = self.steps.front().cloned() else {
                self.done = true;
                return Poll::Done;
            };
            if let Some((redo, what)) = self.undone(v, &step) {
                self.redo += 1;
                if self.redo > MAX_REDO {
                    let why = format!(
                        "sysid {}: the vehicle {what} {} times",
                        self.sysid, self.redo
                    );
                    tracing::warn!(reason = %why, "step failed");
                    self.failed = Some(why.clone());
                    return Poll::Failed(why);
                }
                tracing::warn!(sysid = self.sysid, %what, step = %step_name(&redo), "undone by the vehicle: again");
                if matches!(redo, Step::Mode(_)) {
                    self.mode = None;
                } else {
                    self.armed = None;
                }
                self.steps.push_front(redo);
                self.cur = None;
                continue;
            }
            let p = self.cur.get_or_insert_with(|| Progress::new(now));
            if let Step::SetParam { name, value } = step {
                // The value found before the first set: what a stop gives back.
                let found = v.params.get(name).map(|(_, x)| *x);
                let first =
                    p.last_sent.is_none() && !self.originals.iter().any(|(n, _)| *n == name);
                if let Some(x) = found.filter(|x| first && !same_param(*x, value)) {
                    self.originals.push((name, x));
                }
            }
            match poll_step(&step, p, v, height, now, t, out) {
                Poll::Done => {
                    tracing::info!(sysid = self.sysid, step = %step_name(&step), "step confirmed");
                    match step {
                        Step::Mode(m) => self.mode = Some((m, v.last_heartbeat.unwrap_or(now))),
                        Step::Arm => self.armed = Some(v.last_heartbeat.unwrap_or(now)),
                        Step::Disarm | Step::Disarmed | Step::Terminate => self.armed = None,
                        _ => {}
                    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::firmware::{COPTER_GUIDED, ROVER_GUIDED};
    use crate::model::VehicleKind;
    use crate::registry::Ack;
    use mavlink::dialects::ardupilotmega::{MavCmd, MavLandedState, MavResult};
    use tokio::time::Duration;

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
            land_s: 30.0,
        }
    }

    #[tokio::test(start_paused = true)]
    async fn mode_then_arm_confirmed_from_heartbeat() {
        let mut v = vehicle();
        v.custom_mode = Some(0);
        let mut job = Job::new(
            3,
            vec![Step::Telemetry, Step::Mode(ROVER_GUIDED), Step::Arm],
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
    async fn termination_is_sent_until_the_vehicle_reports_disarmed() {
        let mut v = vehicle();
        v.armed = true;
        let mut job = Job::new(3, vec![Step::Terminate]);
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert!(
            matches!(out[0], Out::Command { cmd: MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, params } if params[0] == 1.0)
        );
        v.armed = false;
        tokio::time::advance(Duration::from_millis(10)).await;
        v.last_heartbeat = Some(Instant::now());
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
    }

    #[tokio::test(start_paused = true)]
    async fn unacknowledged_commands_are_retried_then_reported() {
        let mut v = vehicle();
        v.custom_mode = Some(0);
        let mut job = Job::new(3, vec![Step::Mode(ROVER_GUIDED)]);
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

    /// The values of every parameter a job sets are asked for at once, each once.
    #[tokio::test(start_paused = true)]
    async fn every_parameter_to_set_is_read_at_the_first_poll() {
        let v = vehicle();
        let set = |name| Step::SetParam { name, value: 1.0 };
        let mut job = Job::new(
            3,
            vec![set("FS_GCS_TIMEOUT"), set("FS_ACTION"), set("FENCE_ENABLE")],
        );
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        let mut read: Vec<_> = out
            .iter()
            .map(|o| match o {
                Out::ParamRead { name } => *name,
                other => panic!("not a read: {other:?}"),
            })
            .collect();
        read.sort_unstable();
        assert_eq!(read, ["FENCE_ENABLE", "FS_ACTION", "FS_GCS_TIMEOUT"]);
    }

    /// A parameter set to a value: read first, the value found kept to give back, set,
    /// confirmed by a PARAM_VALUE after the set; a value already in force is done at once
    /// and nothing is kept.
    #[tokio::test(start_paused = true)]
    async fn a_parameter_is_read_kept_set_and_confirmed() {
        let mut v = vehicle();
        let step = Step::SetParam {
            name: "FS_GCS_ENABLE",
            value: 1.0,
        };
        let mut job = Job::new(3, vec![step.clone()]);
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert_eq!(
            out,
            vec![Out::ParamRead {
                name: "FS_GCS_ENABLE"
            }]
        );
        v.params
            .insert("FS_GCS_ENABLE".into(), (Instant::now(), 0.0));
        tokio::time::advance(Duration::from_millis(1100)).await;
        out.clear();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert_eq!(
            out,
            vec![Out::ParamSet {
                name: "FS_GCS_ENABLE",
                value: 1.0
            }]
        );
        assert_eq!(job.take_originals(), vec![("FS_GCS_ENABLE", 0.0)]);
        tokio::time::advance(Duration::from_millis(50)).await;
        v.params
            .insert("FS_GCS_ENABLE".into(), (Instant::now(), 1.0));
        out.clear();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
        assert!(job.take_originals().is_empty(), "reported once");
        // Already so: done at once, nothing to give back.
        let mut again = Job::new(3, vec![step]);
        assert_eq!(
            again.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
        assert!(again.take_originals().is_empty());
        // Never confirmed: the failure names the parameter.
        let mut stuck = Job::new(
            3,
            vec![Step::SetParam {
                name: "FENCE_ENABLE",
                value: 1.0,
            }],
        );
        v.params
            .insert("FENCE_ENABLE".into(), (Instant::now(), 0.0));
        let mut verdict = Poll::Busy;
        for _ in 0..20 {
            out.clear();
            verdict = stuck.poll(&v, None, Instant::now(), &t(), &mut out);
            if verdict != Poll::Busy {
                break;
            }
            tokio::time::advance(Duration::from_secs(1)).await;
        }
        let Poll::Failed(why) = verdict else {
            panic!("{verdict:?}")
        };
        assert!(
            why.contains("FENCE_ENABLE") && why.contains("it reads 0"),
            "{why}"
        );
    }

    /// The copter's hold: its position and yaw when the hold began, sent a few times.
    #[tokio::test(start_paused = true)]
    async fn a_hold_sends_where_the_copter_was_a_few_times() {
        let mut v = vehicle();
        v.local = Some(crate::registry::LocalSample {
            at: Instant::now(),
            p: nalgebra::Vector3::new(1.0, 2.0, -10.0),
            v: nalgebra::Vector3::zeros(),
        });
        v.attitude = Some(crate::registry::AttitudeSample {
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.5,
            yaw_rate: 0.0,
        });
        let mut job = Job::new(5, vec![Step::HoldPosition]);
        let mut sent = Vec::new();
        for _ in 0..10 {
            let mut out = Vec::new();
            let verdict = job.poll(&v, Some(10.0), Instant::now(), &t(), &mut out);
            sent.extend(out);
            if verdict == Poll::Done {
                break;
            }
            // It drifts meanwhile: the target stays where it was.
            if let Some(l) = v.local.as_mut() {
                l.p.z += 0.3;
            }
            tokio::time::advance(Duration::from_millis(500)).await;
        }
        let want = Out::PositionTarget {
            ned: [1.0, 2.0, -10.0],
            yaw: 0.5,
        };
        assert_eq!(sent, vec![want.clone(); HOLD_TARGET_SENDS as usize]);
        assert!(job.is_done());
        // At once: one target, sent in the poll that reaches the step, which goes on to the
        // next step without waiting; with no position there is nothing to send.
        let mut job = Job::new(5, vec![Step::HoldAtOnce, Step::Mode(COPTER_GUIDED)]);
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, Some(10.0), Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        let z = v.local.map_or(f64::NAN, |l| l.p.z) as f32;
        assert_eq!(
            out.first(),
            Some(&Out::PositionTarget {
                ned: [1.0, 2.0, z],
                yaw: 0.5
            })
        );
        assert_eq!(job.current(), Some(&Step::Mode(COPTER_GUIDED)));
        let mut blind = Job::new(5, vec![Step::HoldPosition]);
        v.local = None;
        let mut out = Vec::new();
        assert!(matches!(
            blind.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Failed(_)
        ));
        let mut blind = Job::new(5, vec![Step::HoldAtOnce]);
        let mut out = Vec::new();
        assert_eq!(
            blind.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
        assert!(out.is_empty(), "{out:?}");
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
                    on: true,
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
        v.armed = true;
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert!(
            matches!(out[0], Out::Command { cmd: MavCmd::MAV_CMD_NAV_TAKEOFF, params } if params[6] == 5.0)
        );
        // A height from before the command confirms nothing: an altitude read the moment the
        // copter armed is not a climb.
        assert_eq!(
            job.poll(&v, Some(9.0), Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        tokio::time::advance(Duration::from_millis(50)).await;
        accept(&mut v, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert_eq!(
            job.poll(&v, Some(9.0), Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        tokio::time::advance(Duration::from_millis(50)).await;
        v.last_position = Some(Instant::now());
        assert_eq!(
            job.poll(&v, Some(3.0), Instant::now(), &t(), &mut out),
            Poll::Busy,
            "3 m is not 5 m"
        );
        assert_eq!(
            job.poll(&v, Some(4.6), Instant::now(), &t(), &mut out),
            Poll::Done
        );
    }

    #[tokio::test(start_paused = true)]
    async fn a_takeoff_whose_ack_is_lost_is_confirmed_by_the_climb() {
        let mut v = vehicle();
        v.armed = true;
        let mut job = Job::new(5, vec![Step::Takeoff { altitude: 5.0 }]);
        let mut out = Vec::new();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        // No COMMAND_ACK arrives; after ack_s the command is sent again and refused, the
        // copter being in the air on the first one.
        tokio::time::advance(Duration::from_millis(1100)).await;
        v.last_position = Some(Instant::now());
        out.clear();
        job.poll(&v, Some(0.4), Instant::now(), &t(), &mut out);
        assert_eq!(out.len(), 1, "sent again: {out:?}");
        tokio::time::advance(Duration::from_millis(50)).await;
        v.acks.insert(
            MavCmd::MAV_CMD_NAV_TAKEOFF as u32,
            Ack {
                at: Instant::now(),
                result: MavResult::MAV_RESULT_FAILED,
            },
        );
        v.last_position = Some(Instant::now());
        out.clear();
        assert_eq!(
            job.poll(&v, Some(1.5), Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        // Climbing: nothing more is sent while it climbs (within the takeoff's time-out).
        for _ in 0..15 {
            tokio::time::advance(Duration::from_millis(500)).await;
            v.last_position = Some(Instant::now());
            assert_eq!(
                job.poll(&v, Some(2.0), Instant::now(), &t(), &mut out),
                Poll::Busy
            );
        }
        assert!(out.is_empty(), "sent while climbing: {out:?}");
        assert_eq!(
            job.poll(&v, Some(4.6), Instant::now(), &t(), &mut out),
            Poll::Done
        );
    }

    fn accept(v: &mut Vehicle, cmd: MavCmd) {
        v.acks.insert(
            cmd as u32,
            Ack {
                at: Instant::now(),
                result: MavResult::MAV_RESULT_ACCEPTED,
            },
        );
    }

    /// One heartbeat from the vehicle, `dt_ms` from now.
    async fn heartbeat(v: &mut Vehicle, mode: u32, armed: bool) {
        tokio::time::advance(Duration::from_millis(100)).await;
        v.custom_mode = Some(mode);
        v.armed = armed;
        v.last_heartbeat = Some(Instant::now());
    }

    #[tokio::test(start_paused = true)]
    async fn a_mode_undone_by_the_start_up_mode_is_set_again() {
        let mut v = vehicle();
        v.custom_mode = Some(0);
        let mut job = Job::new(3, vec![Step::Mode(ROVER_GUIDED), Step::Arm]);
        let mut out = Vec::new();
        job.poll(&v, None, Instant::now(), &t(), &mut out);
        heartbeat(&mut v, 15, false).await;
        out.clear();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert_eq!(job.current(), Some(&Step::Arm));
        // The firmware applies its start-up mode (MANUAL) a moment later.
        heartbeat(&mut v, 0, false).await;
        out.clear();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert_eq!(job.current(), Some(&Step::Mode(ROVER_GUIDED)));
        assert!(
            matches!(out[0], Out::Command { cmd: MavCmd::MAV_CMD_DO_SET_MODE, params } if params[1] == 15.0),
            "{out:?}"
        );
        heartbeat(&mut v, 15, false).await;
        job.poll(&v, None, Instant::now(), &t(), &mut out);
        heartbeat(&mut v, 15, true).await;
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
        // A vehicle that keeps leaving its mode fails the job with what it did.
        let mut job = Job::new(3, vec![Step::Mode(ROVER_GUIDED), Step::Arm]);
        let mut verdict = Poll::Busy;
        for _ in 0..30 {
            heartbeat(&mut v, 15, false).await;
            job.poll(&v, None, Instant::now(), &t(), &mut out);
            heartbeat(&mut v, 0, false).await;
            verdict = job.poll(&v, None, Instant::now(), &t(), &mut out);
            if verdict != Poll::Busy {
                break;
            }
        }
        match verdict {
            Poll::Failed(why) => assert!(why.contains("left GUIDED for MANUAL"), "{why}"),
            other => panic!("{other:?}"),
        }
    }

    #[tokio::test(start_paused = true)]
    async fn a_copter_that_disarms_itself_before_takeoff_is_armed_again() {
        let mut v = vehicle();
        let mut job = Job::new(5, vec![Step::Arm, Step::Takeoff { altitude: 5.0 }]);
        let mut out = Vec::new();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        heartbeat(&mut v, 4, true).await;
        out.clear();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert_eq!(job.current(), Some(&Step::Takeoff { altitude: 5.0 }));
        // Refused takeoff, then ArduCopter disarms itself on the ground.
        heartbeat(&mut v, 4, false).await;
        out.clear();
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert_eq!(job.current(), Some(&Step::Arm));
        assert!(matches!(
            out[0],
            Out::Command { cmd: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, params } if params[0] == 1.0
        ));
    }

    #[tokio::test(start_paused = true)]
    async fn a_copter_already_in_the_air_is_not_asked_to_take_off() {
        let mut v = vehicle();
        v.armed = true;
        v.landed = Some(MavLandedState::MAV_LANDED_STATE_LANDING);
        let mut job = Job::new(5, vec![Step::Takeoff { altitude: 5.0 }]);
        let mut out = Vec::new();
        assert_eq!(
            job.poll(&v, Some(0.8), Instant::now(), &t(), &mut out),
            Poll::Done
        );
        assert!(out.is_empty(), "{out:?}");
        // On the ground it is.
        v.landed = Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND);
        let mut job = Job::new(5, vec![Step::Takeoff { altitude: 5.0 }]);
        job.poll(&v, Some(0.0), Instant::now(), &t(), &mut out);
        assert!(
            matches!(
                out[0],
                Out::Command {
                    cmd: MavCmd::MAV_CMD_NAV_TAKEOFF,
                    ..
                }
            ),
            "{out:?}"
        );
    }

    #[tokio::test(start_paused = true)]
    async fn stopping_a_boat_holds_waits_until_slow_then_disarms() {
        let mut v = vehicle();
        v.custom_mode = Some(15);
        v.armed = true;
        v.local = Some(crate::registry::LocalSample {
            at: Instant::now(),
            p: nalgebra::Vector3::zeros(),
            v: nalgebra::Vector3::new(1.0, 0.0, 0.0),
        });
        let mut job = Job::new(
            3,
            vec![
                Step::Mode(crate::firmware::ROVER_HOLD),
                Step::Slow { speed: 0.3 },
                Step::Disarm,
            ],
        );
        let mut out = Vec::new();
        job.poll(&v, None, Instant::now(), &t(), &mut out);
        heartbeat(&mut v, 4, true).await;
        out.clear();
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Busy
        );
        assert_eq!(job.current(), Some(&Step::Slow { speed: 0.3 }));
        assert!(out.is_empty(), "nothing sent while it slows: {out:?}");
        if let Some(l) = v.local.as_mut() {
            l.v.x = 0.1;
        }
        job.poll(&v, None, Instant::now(), &t(), &mut out);
        assert!(matches!(
            out[0],
            Out::Command { cmd: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, params } if params[0] == 0.0
        ));
        heartbeat(&mut v, 4, false).await;
        assert_eq!(
            job.poll(&v, None, Instant::now(), &t(), &mut out),
            Poll::Done
        );
    }
}
