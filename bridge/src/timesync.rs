//! # A vehicle link's round trip, from MAVLink TIMESYNC
//!
//! Layout: [`request`] (the TIMESYNC the bridge sends), [`RoundTrip`] (one vehicle's last
//! [`WINDOW`] answers and their medians), [`AnswerError`] (why an answer does not count).
//! Sans-IO: every time is passed in.
//!
//! The exchange as ArduPilot answers it (`GCS_MAVLINK::handle_timesync`): a request has
//! tc1 = 0 and ts1 = the sender's time (ns); the autopilot answers on the same channel with
//! tc1 = its own time since boot (ns, taken when the request arrived: the same clock as its
//! `time_boot_ms`), ts1 echoed, addressed to the requester (target_system, target_component).
//! The round trip is the answer's arrival less ts1. Our ts1 counts nanoseconds from the
//! service clock's start (`Registry::timesync_epoch`), so a replay, which rebuilds that clock
//! from the tlog, reads the recorded answers the same as the live service did.
//!
//! Besides the round trip, each answer gives the **lead**: when the request reached the
//! vehicle, placed on our clock by the vehicle's [`BootClock`], less when it was sent. The
//! boot clock dates a sample too late by the least downlink delay (which no one-way
//! measurement sees), and a command takes effect one uplink delay after it is sent; the lead
//! is exactly their sum (uplink delay + the boot clock's error), what the control loop must
//! add to a sample's age to compute for the state the vehicle will be in when the command
//! arrives. It needs no symmetric link. When the answer cannot be placed (no boot clock yet,
//! a vehicle whose tc1 is on another clock), half the round trip stands in for it.
//!
//! Medians of the last [`WINDOW`] answers, not means: one answer queued behind a burst or a
//! retransmission must not move the estimate. Not the minimum either: a command waits in
//! the same queue as the request did, so the typical delay is what it sees, not the best.

use mavlink::dialects::ardupilotmega::{MavMessage, TIMESYNC_DATA};
use tokio::time::{Duration, Instant};

use crate::vehicle_time::BootClock;

/// Answers kept per vehicle: at one request a second, about the last ten seconds.
pub const WINDOW: usize = 8;

/// A longer round trip than this (s) is not an answer to a request of this service's run
/// (a stale one, another requester's); it does not count.
pub const MAX_RTT_S: f64 = 5.0;

/// Why a TIMESYNC does not count as an answer to us.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AnswerError {
    #[error("a TIMESYNC request (tc1 = 0), not an answer")]
    Request,
    #[error("an answer to system {0}, not to us")]
    NotOurs(u8),
    #[error("ts1 is not a time this service sent")]
    NotSent,
}

/// The TIMESYNC request to vehicle `target` sent at `now` (tc1 = 0, ts1 = ns since `epoch`).
pub fn request(target: u8, epoch: Instant, now: Instant) -> MavMessage {
    let ts1 = i64::try_from(now.saturating_duration_since(epoch).as_nanos()).unwrap_or(i64::MAX);
    MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1,
        target_system: target,
        target_component: ardupilot::AUTOPILOT_COMPONENT,
    })
}

/// One counted answer: its round trip and, when the vehicle's clock placed it, its lead (s).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Answer {
    rtt_s: f64,
    lead_s: Option<f64>,
}

/// One vehicle's round trip: its last [`WINDOW`] answers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoundTrip {
    answers: [Option<Answer>; WINDOW],
    next: usize,
    /// Answers counted since the start.
    pub counted: u64,
}

impl RoundTrip {
    /// Reads a TIMESYNC from the vehicle that arrived at `now`: an answer to us (`ours`, our
    /// system id) to a request whose ts1 counts from `epoch`, its tc1 placed by `clock`.
    /// Returns the round trip.
    pub fn observe(
        &mut self,
        t: &TIMESYNC_DATA,
        ours: u8,
        epoch: Instant,
        now: Instant,
        clock: &BootClock,
    ) -> Result<Duration, AnswerError> {
        if t.tc1 == 0 {
            return Err(AnswerError::Request);
        }
        // ArduPilot before the target fields answered to everyone (0).
        if t.target_system != 0 && t.target_system != ours {
            return Err(AnswerError::NotOurs(t.target_system));
        }
        let sent = u64::try_from(t.ts1)
            .ok()
            .and_then(|ns| epoch.checked_add(Duration::from_nanos(ns)))
            .filter(|&s| s <= now)
            .ok_or(AnswerError::NotSent)?;
        let rtt = now - sent;
        if rtt.as_secs_f64() > MAX_RTT_S {
            return Err(AnswerError::NotSent);
        }
        let rtt_s = rtt.as_secs_f64();
        // Where the vehicle's clock puts the request's arrival; only a lead inside the round
        // trip (1 ms for the boot clock's rounding) is one: anything else is another clock.
        let lead_s = u64::try_from(t.tc1)
            .ok()
            .zip(clock.instant(0))
            .and_then(|(ns, boot)| boot.checked_add(Duration::from_nanos(ns)))
            .map(|at| signed_s(at, sent))
            .filter(|&l| (-0.001..=rtt_s + 0.001).contains(&l))
            .map(|l| l.clamp(0.0, rtt_s));
        self.answers[self.next] = Some(Answer { rtt_s, lead_s });
        self.next = (self.next + 1) % WINDOW;
        self.counted += 1;
        Ok(rtt)
    }

    /// The median round trip of the kept answers (s), if any.
    pub fn rtt_s(&self) -> Option<f64> {
        median(self.answers.iter().flatten().map(|a| a.rtt_s))
    }

    /// The median lead (s): of the placed answers when at least half of the kept ones were
    /// placed, else half the median round trip.
    pub fn lead_s(&self) -> Option<f64> {
        let kept = self.answers.iter().flatten().count();
        let placed: Vec<f64> = self
            .answers
            .iter()
            .flatten()
            .filter_map(|a| a.lead_s)
            .collect();
        if kept > 0 && 2 * placed.len() >= kept {
            median(placed.into_iter())
        } else {
            self.rtt_s().map(|r| r / 2.0)
        }
    }
}

/// `a - b` in seconds, negative when `a` is earlier.
fn signed_s(a: Instant, b: Instant) -> f64 {
    if a >= b {
        (a - b).as_secs_f64()
    } else {
        -(b - a).as_secs_f64()
    }
}

fn median(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: u8 = 255;

    /// The answer of a vehicle booted at `boot` to `req`, which reached it at `at`.
    fn answer(req: &MavMessage, boot: Instant, at: Instant) -> TIMESYNC_DATA {
        let MavMessage::TIMESYNC(r) = req else {
            panic!("not a TIMESYNC: {req:?}")
        };
        TIMESYNC_DATA {
            tc1: (at - boot).as_nanos() as i64,
            ts1: r.ts1,
            target_system: US,
            target_component: 190,
        }
    }

    #[test]
    fn the_request_is_what_ardupilot_answers() {
        let epoch = Instant::now();
        let MavMessage::TIMESYNC(r) = request(3, epoch, epoch + Duration::from_millis(1500)) else {
            panic!("not a TIMESYNC")
        };
        assert_eq!((r.tc1, r.ts1), (0, 1_500_000_000));
        assert_eq!((r.target_system, r.target_component), (3, 1));
    }

    #[test]
    fn round_trip_and_lead_with_an_asymmetric_link() {
        let epoch = Instant::now();
        // The vehicle booted 10 s before the epoch; downlink 20..30 ms (least 20 ms), uplink
        // 70 ms: its boot clock is placed 20 ms late.
        let boot = epoch - Duration::from_secs(10);
        let mut clock = BootClock::default();
        for k in 0..50u64 {
            let taken = epoch + Duration::from_millis(10 * k);
            let arrival = taken + Duration::from_millis(20 + k % 11);
            clock.observe(arrival, (taken - boot).as_millis() as u32);
        }
        let mut rt = RoundTrip::default();
        assert_eq!((rt.rtt_s(), rt.lead_s()), (None, None));
        for k in 0..3u64 {
            let sent = epoch + Duration::from_secs(k);
            let req = request(2, epoch, sent);
            let at = sent + Duration::from_millis(70);
            let back = at + Duration::from_millis(25);
            let rtt = rt.observe(&answer(&req, boot, at), US, epoch, back, &clock);
            assert_eq!(rtt, Ok(Duration::from_millis(95)));
        }
        assert!((rt.rtt_s().unwrap() - 0.095).abs() < 1e-9);
        // Lead = uplink 70 ms + the boot clock's 20 ms, not half the round trip (47.5 ms).
        let lead = rt.lead_s().unwrap();
        assert!((lead - 0.090).abs() < 1e-6, "{lead}");
    }

    #[test]
    fn medians_ignore_one_late_answer_and_unplaced_answers_fall_back() {
        let epoch = Instant::now();
        let mut rt = RoundTrip::default();
        let clock = BootClock::default();
        let boot = epoch - Duration::from_secs(1);
        for (k, ms) in [100u64, 102, 98, 900, 101].iter().enumerate() {
            let sent = epoch + Duration::from_secs(k as u64);
            let req = request(2, epoch, sent);
            let back = sent + Duration::from_millis(*ms);
            rt.observe(&answer(&req, boot, sent), US, epoch, back, &clock)
                .unwrap();
        }
        assert!((rt.rtt_s().unwrap() - 0.101).abs() < 1e-9);
        // No boot clock: half the round trip.
        assert!((rt.lead_s().unwrap() - 0.0505).abs() < 1e-9);
        // Only the last WINDOW answers count.
        for k in 0..WINDOW as u64 {
            let sent = epoch + Duration::from_secs(10 + k);
            let req = request(2, epoch, sent);
            let back = sent + Duration::from_millis(40);
            rt.observe(&answer(&req, boot, sent), US, epoch, back, &clock)
                .unwrap();
        }
        assert!((rt.rtt_s().unwrap() - 0.040).abs() < 1e-9);
        assert_eq!(rt.counted, 5 + WINDOW as u64);
    }

    #[test]
    fn what_is_not_an_answer_to_us_changes_nothing() {
        let epoch = Instant::now();
        let now = epoch + Duration::from_secs(20);
        let clock = BootClock::default();
        let mut rt = RoundTrip::default();
        let ok = TIMESYNC_DATA {
            tc1: 1,
            ts1: 19_900_000_000,
            target_system: US,
            target_component: 190,
        };
        let cases = [
            (TIMESYNC_DATA { tc1: 0, ..ok }, AnswerError::Request),
            (
                TIMESYNC_DATA {
                    target_system: 7,
                    ..ok
                },
                AnswerError::NotOurs(7),
            ),
            // Another requester's Unix-time ts1, in our future.
            (
                TIMESYNC_DATA {
                    ts1: 1_700_000_000_000_000_000,
                    ..ok
                },
                AnswerError::NotSent,
            ),
            (TIMESYNC_DATA { ts1: -5, ..ok }, AnswerError::NotSent),
            // Sent 10 s ago: too old to be a round trip.
            (
                TIMESYNC_DATA {
                    ts1: 10_000_000_000,
                    ..ok
                },
                AnswerError::NotSent,
            ),
        ];
        for (t, why) in cases {
            assert_eq!(rt.observe(&t, US, epoch, now, &clock), Err(why), "{t:?}");
        }
        assert_eq!(rt, RoundTrip::default());
        // Addressed to everyone (older ArduPilot): counted.
        let broadcast = TIMESYNC_DATA {
            target_system: 0,
            ..ok
        };
        assert!(rt.observe(&broadcast, US, epoch, now, &clock).is_ok());
        assert!((rt.rtt_s().unwrap() - 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_tc1_on_another_clock_is_not_a_lead() {
        let epoch = Instant::now();
        let boot = epoch - Duration::from_secs(10);
        let mut clock = BootClock::default();
        clock.observe(epoch, 10_000);
        let mut rt = RoundTrip::default();
        let sent = epoch + Duration::from_secs(1);
        let req = request(2, epoch, sent);
        // tc1 an hour off (a Unix or other clock): the lead falls back to half the trip.
        let mut a = answer(&req, boot, sent + Duration::from_millis(30));
        a.tc1 += 3_600_000_000_000;
        rt.observe(&a, US, epoch, sent + Duration::from_millis(60), &clock)
            .unwrap();
        assert!((rt.lead_s().unwrap() - 0.030).abs() < 1e-9);
    }
}
