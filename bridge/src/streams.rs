//! Stream negotiation with one vehicle, sans-IO: which messages at which rate, what the
//! autopilot accepted, what actually arrives.
//!
//! Each wanted message is asked for with MAV_CMD_SET_MESSAGE_INTERVAL, one request in flight
//! per vehicle (COMMAND_ACK carries no message id; ArduPilot answers in order, so one at a
//! time attributes each answer). A refusal (ArduPilot Rover: DENIED and "Requested rate for
//! message ID 32 too fast. Increase SCHED_LOOP_RATE" above 0.8 x its 50 Hz loop) is answered
//! by asking again at 0.8 x the refused rate, down to 1 Hz. A request without an answer is
//! sent again at once, up to [`RETRIES_AT_ONCE`] times in a row, then with the back-off; one
//! whose frames arrive at the rate asked counts as accepted without its answer (on a lossy
//! link the answer is lost as often as the request). An accepted stream is then
//! measured: if less than half of the accepted rate arrives, it is asked for again with a
//! back-off (2 s doubling to 30 s), so a vehicle that resets its streams gets them back
//! without a request storm. The rate is judged over a window of at least [`SETTLE`] and at
//! least [`JUDGED_ARRIVALS`] periods: over one second, a 1 Hz stream on a link that loses a
//! fifth of its frames reads 0 or 0.5 Hz a third of the time and would be asked again and
//! again for nothing; over five periods still one window in 17 (2 or fewer of 5 arrive with
//! probability 0.058), over ten one in 160 (4 or fewer of 10: 0.0064).
//! [`Streams::accepted`] is what the rest of the service plans with (the freshness limit of
//! the control tick). [`Negotiation`] does it for every vehicle, and
//! asks for each one's EKF origin until it has it.

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavResult, GPS_GLOBAL_ORIGIN_DATA};
use mavlink::MessageData;
use tokio::time::{Duration, Instant};

use crate::config::StreamConfig;
use crate::mavmsg;
use crate::registry::{Registry, Vehicle};

/// The lowest rate asked for after refusals (Hz).
const MIN_HZ: f64 = 1.0;
/// A refused rate is asked again at this fraction.
const REFUSAL_STEP: f64 = 0.8;
/// An answer is awaited this long before the request counts as lost.
const ACK_WAIT: Duration = Duration::from_secs(1);
/// After acceptance, the rate is judged over at least this long (a stream takes a moment to
/// start).
const SETTLE: Duration = Duration::from_secs(3);
/// A stream's rate is judged over at least this many of its periods: a 1 Hz stream that
/// stops is asked again after 10 s.
const JUDGED_ARRIVALS: f64 = 10.0;
/// A request that got no answer is sent again at once this many times in a row, then with
/// the back-off: on a lossy link most are lost once or twice (a fifth lost each way loses
/// 36 % of the round trips), while an autopilot that never answers is not asked every
/// second for ever.
const RETRIES_AT_ONCE: u32 = 3;
const BACKOFF_MIN: Duration = Duration::from_secs(2);
const BACKOFF_MAX: Duration = Duration::from_secs(30);

/// Where one stream stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StreamState {
    /// Not asked yet, or to be asked again at `next`.
    ToAsk,
    /// Asked at `hz` at `sent` (when `count` of its frames had arrived), no answer yet.
    Asked { hz: f64, sent: Instant, count: u64 },
    /// The autopilot accepted `hz`.
    Accepted { hz: f64 },
    /// Refused even at the lowest rate.
    Refused,
}

/// One wanted message.
#[derive(Debug, Clone)]
pub struct Stream {
    pub id: u32,
    /// What the configuration wants (Hz).
    pub want_hz: f64,
    /// What to ask next (Hz): `want_hz`, lowered by refusals.
    pub ask_hz: f64,
    pub state: StreamState,
    next: Option<Instant>,
    /// Accepted: when its current window began, and the arrivals counted then.
    window: Option<(Instant, u64)>,
    backoff: Duration,
    /// Requests in a row that got no answer.
    unanswered: u32,
    /// Requests sent, for the status and the tests (a storm shows here).
    pub requests: u32,
}

/// The streams of one vehicle.
#[derive(Debug, Clone)]
pub struct Streams {
    pub streams: Vec<Stream>,
}

impl Streams {
    /// `wanted`: (message id, Hz) pairs.
    pub fn new(wanted: &[(u32, f64)]) -> Self {
        Self {
            streams: wanted
                .iter()
                .filter(|(_, hz)| *hz > 0.0)
                .map(|&(id, hz)| Stream {
                    id,
                    want_hz: hz,
                    ask_hz: hz,
                    state: StreamState::ToAsk,
                    next: None,
                    window: None,
                    backoff: BACKOFF_MIN,
                    unanswered: 0,
                    requests: 0,
                })
                .collect(),
        }
    }

    /// Starts over (the link came back: the autopilot may have rebooted).
    pub fn reset(&mut self) {
        for s in &mut self.streams {
            s.ask_hz = s.want_hz;
            s.state = StreamState::ToAsk;
            s.next = None;
            s.backoff = BACKOFF_MIN;
            s.unanswered = 0;
        }
    }

    /// Reads the answers and the measured rates; returns the next request to send, if any:
    /// (message id, Hz).
    pub fn poll(&mut self, v: &Vehicle, now: Instant) -> Option<(u32, f64)> {
        // The one request in flight, if any, is answered or given up first.
        if let Some(s) = self
            .streams
            .iter_mut()
            .find(|s| matches!(s.state, StreamState::Asked { .. }))
        {
            let StreamState::Asked { hz, sent, count } = s.state else {
                return None;
            };
            let answer = v.ack_since(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, sent);
            if answer.is_some() {
                s.unanswered = 0;
            }
            match answer {
                Some(MavResult::MAV_RESULT_ACCEPTED) => s.accept(hz, v, now),
                None if now.duration_since(sent) > ACK_WAIT
                    && arrived_at_rate(
                        v.arrivals_of(s.id).saturating_sub(count),
                        hz,
                        now - sent,
                    ) =>
                {
                    // The answer was lost, the stream was not: it arrives at the rate asked.
                    s.unanswered = 0;
                    s.accept(hz, v, now);
                }
                Some(result) => {
                    let lower = hz * REFUSAL_STEP;
                    tracing::warn!(
                        sysid = v.sysid,
                        message = s.id,
                        hz,
                        ?result,
                        reason = v.text_since(sent).unwrap_or(""),
                        "stream rate refused"
                    );
                    if lower < MIN_HZ {
                        s.state = StreamState::Refused;
                    } else {
                        s.ask_hz = lower;
                        s.state = StreamState::ToAsk;
                        s.next = None;
                    }
                }
                None if now.duration_since(sent) > ACK_WAIT => {
                    s.state = StreamState::ToAsk;
                    s.unanswered += 1;
                    if s.unanswered > RETRIES_AT_ONCE {
                        s.next = Some(now + s.backoff);
                        s.backoff = (s.backoff * 2).min(BACKOFF_MAX);
                    } else {
                        s.next = None;
                    }
                }
                None => return None,
            }
            return None;
        }
        for s in &mut self.streams {
            if s.next.is_some_and(|t| now < t) {
                continue;
            }
            match s.state {
                StreamState::ToAsk => {
                    s.state = StreamState::Asked {
                        hz: s.ask_hz,
                        sent: now,
                        count: v.arrivals_of(s.id),
                    };
                    s.requests += 1;
                    return Some((s.id, s.ask_hz));
                }
                StreamState::Accepted { hz } => {
                    let total = v.arrivals_of(s.id);
                    let (from, count) = s.window.unwrap_or((now, total));
                    let span = now.duration_since(from);
                    if span < judged_over(hz) {
                        s.window = Some((from, count));
                        s.next = Some(from + judged_over(hz));
                        continue;
                    }
                    let measured = total.saturating_sub(count) as f64 / span.as_secs_f64();
                    s.window = Some((now, total));
                    if measured < 0.5 * hz {
                        tracing::info!(
                            sysid = v.sysid,
                            message = s.id,
                            accepted_hz = hz,
                            measured_hz = measured,
                            "stream below its rate: asked again"
                        );
                        s.state = StreamState::ToAsk;
                        s.next = Some(now + s.backoff);
                        s.backoff = (s.backoff * 2).min(BACKOFF_MAX);
                    } else {
                        s.backoff = BACKOFF_MIN;
                        s.next = Some(now + judged_over(hz));
                    }
                }
                StreamState::Asked { .. } | StreamState::Refused => {}
            }
        }
        None
    }

    /// The rate the autopilot accepted for `id`, if it did.
    pub fn accepted(&self, id: u32) -> Option<f64> {
        self.streams
            .iter()
            .find(|s| s.id == id)
            .and_then(|s| match s.state {
                StreamState::Accepted { hz } => Some(hz),
                _ => None,
            })
    }

    /// The requests sent so far, all streams.
    pub fn requests(&self) -> u32 {
        self.streams.iter().map(|s| s.requests).sum()
    }
}

impl Stream {
    fn accept(&mut self, hz: f64, v: &Vehicle, now: Instant) {
        self.state = StreamState::Accepted { hz };
        self.window = Some((now, v.arrivals_of(self.id)));
        self.next = Some(now + judged_over(hz));
    }
}

/// Whether `arrived` frames over `span` are the stream asked at `hz`: at least half its rate,
/// and at least [`JUDGED_ARRIVALS`] frames (a slow stream is not judged so soon; one that
/// was already streaming at a lower default rate does not pass for the one asked).
fn arrived_at_rate(arrived: u64, hz: f64, span: Duration) -> bool {
    arrived as f64 >= JUDGED_ARRIVALS.max(0.5 * hz * span.as_secs_f64())
}

/// The window a stream accepted at `hz` is judged over.
fn judged_over(hz: f64) -> Duration {
    SETTLE.max(Duration::from_secs_f64(JUDGED_ARRIVALS / hz.max(MIN_HZ)))
}

/// The streams every vehicle is asked for: (message id, Hz).
pub fn wanted(s: &StreamConfig) -> Vec<(u32, f64)> {
    use mavlink::dialects::ardupilotmega::{
        ATTITUDE_DATA, EKF_STATUS_REPORT_DATA, EXTENDED_SYS_STATE_DATA, GLOBAL_POSITION_INT_DATA,
        GPS_RAW_INT_DATA, LOCAL_POSITION_NED_DATA, SYS_STATUS_DATA,
    };
    use mavlink::MessageData;
    vec![
        (LOCAL_POSITION_NED_DATA::ID, s.position_hz),
        (ATTITUDE_DATA::ID, s.position_hz),
        (GLOBAL_POSITION_INT_DATA::ID, s.global_hz),
        (SYS_STATUS_DATA::ID, s.status_hz),
        (GPS_RAW_INT_DATA::ID, s.status_hz),
        (EKF_STATUS_REPORT_DATA::ID, s.status_hz),
        (EXTENDED_SYS_STATE_DATA::ID, s.status_hz),
    ]
}

/// The negotiation with every vehicle: its streams, and its EKF origin asked for until it
/// has one (GPS_GLOBAL_ORIGIN comes once, when the EKF sets its origin).
#[derive(Debug, Clone)]
pub struct Negotiation {
    wanted: Vec<(u32, f64)>,
    per_vehicle: HashMap<u8, Streams>,
    origin_asked: HashMap<u8, Instant>,
}

/// A heartbeat older than this: the vehicle is not asked for anything.
const HEARD_WITHIN: Duration = Duration::from_secs(3);
/// The EKF origin is asked for again this often until it comes.
const ORIGIN_EVERY: Duration = Duration::from_secs(5);

/// A request for one vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ask {
    /// MAV_CMD_SET_MESSAGE_INTERVAL: (message id, Hz).
    Interval { sysid: u8, id: u32, hz: f64 },
    /// MAV_CMD_REQUEST_MESSAGE GPS_GLOBAL_ORIGIN.
    Origin { sysid: u8 },
}

impl Ask {
    /// The vehicle asked and the command that asks it.
    pub fn message(&self) -> (u8, MavMessage) {
        match *self {
            Ask::Interval { sysid, id, hz } => (sysid, mavmsg::set_message_interval(sysid, id, hz)),
            Ask::Origin { sysid } => (
                sysid,
                mavmsg::request_message(sysid, GPS_GLOBAL_ORIGIN_DATA::ID),
            ),
        }
    }
}

impl Negotiation {
    /// `wanted`: (message id, Hz) pairs, the same for every vehicle.
    pub fn new(wanted: Vec<(u32, f64)>) -> Self {
        Self {
            wanted,
            per_vehicle: HashMap::new(),
            origin_asked: HashMap::new(),
        }
    }

    /// The requests due at `now` for every recently heard vehicle of `reg`.
    pub fn poll(&mut self, reg: &Registry, now: Instant) -> Vec<Ask> {
        let mut todo = Vec::new();
        for v in &reg.vehicles {
            let Some(hb) = v.last_heartbeat else { continue };
            if now.duration_since(hb) > HEARD_WITHIN {
                continue;
            }
            let wanted = &self.wanted;
            let streams = self
                .per_vehicle
                .entry(v.sysid)
                .or_insert_with(|| Streams::new(wanted));
            if let Some((id, hz)) = streams.poll(v, now) {
                todo.push(Ask::Interval {
                    sysid: v.sysid,
                    id,
                    hz,
                });
            }
            let asked = self.origin_asked.get(&v.sysid);
            if v.gps_origin.is_none()
                && asked.is_none_or(|t| now.duration_since(*t) >= ORIGIN_EVERY)
            {
                self.origin_asked.insert(v.sysid, now);
                todo.push(Ask::Origin { sysid: v.sysid });
            }
        }
        todo
    }

    /// Starts over with vehicle `sysid` (its link came back: the autopilot may have
    /// rebooted).
    pub fn reset(&mut self, sysid: u8) {
        if let Some(s) = self.per_vehicle.get_mut(&sysid) {
            s.reset();
        }
        self.origin_asked.remove(&sysid);
    }

    /// The rate vehicle `sysid` accepted for message `id`, if it did.
    pub fn accepted(&self, sysid: u8, id: u32) -> Option<f64> {
        self.per_vehicle.get(&sysid).and_then(|s| s.accepted(id))
    }

    /// One vehicle's streams.
    pub fn of(&self, sysid: u8) -> Option<&Streams> {
        self.per_vehicle.get(&sysid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::VehicleKind;
    use crate::registry::Ack;

    const LOCAL: u32 = 32;

    fn ack(v: &mut Vehicle, result: MavResult) {
        v.acks.insert(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL as u32,
            Ack {
                at: Instant::now(),
                result,
            },
        );
    }

    #[tokio::test(start_paused = true)]
    async fn a_refused_rate_is_lowered_until_accepted() {
        let mut v = Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into());
        let mut s = Streams::new(&[(LOCAL, 50.0)]);
        assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 50.0)));
        tokio::time::advance(Duration::from_millis(10)).await;
        // Rover: above 40 Hz is DENIED.
        ack(&mut v, MavResult::MAV_RESULT_DENIED);
        assert_eq!(s.poll(&v, Instant::now()), None);
        tokio::time::advance(Duration::from_millis(10)).await;
        assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 40.0)));
        tokio::time::advance(Duration::from_millis(10)).await;
        ack(&mut v, MavResult::MAV_RESULT_ACCEPTED);
        s.poll(&v, Instant::now());
        assert_eq!(s.accepted(LOCAL), Some(40.0));
        assert_eq!(s.requests(), 2);
    }

    #[tokio::test(start_paused = true)]
    async fn an_accepted_stream_that_does_not_arrive_is_asked_again_with_back_off() {
        let mut v = Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into());
        let mut s = Streams::new(&[(LOCAL, 25.0)]);
        s.poll(&v, Instant::now());
        tokio::time::advance(Duration::from_millis(10)).await;
        ack(&mut v, MavResult::MAV_RESULT_ACCEPTED);
        s.poll(&v, Instant::now());
        // Nothing arrives for 60 s: the requests back off (2, 4, 8, 16, 30 s), no storm.
        let mut sent = Vec::new();
        for k in 0..600 {
            tokio::time::advance(Duration::from_millis(100)).await;
            let now = Instant::now();
            if s.poll(&v, now).is_some() {
                sent.push(k);
                ack(&mut v, MavResult::MAV_RESULT_ACCEPTED);
            }
        }
        assert!(
            (3..=7).contains(&sent.len()),
            "requests at {sent:?} (x 0.1 s)"
        );
        // A stream that arrives at its rate is left alone.
        let mut quiet = Streams::new(&[(LOCAL, 25.0)]);
        quiet.poll(&v, Instant::now());
        tokio::time::advance(Duration::from_millis(10)).await;
        ack(&mut v, MavResult::MAV_RESULT_ACCEPTED);
        quiet.poll(&v, Instant::now());
        let before = quiet.requests();
        for _ in 0..600 {
            tokio::time::advance(Duration::from_millis(40)).await;
            *v.arrivals.entry(LOCAL).or_default() += 1;
            assert_eq!(quiet.poll(&v, Instant::now()), None);
        }
        assert_eq!(quiet.requests(), before);
    }

    #[tokio::test(start_paused = true)]
    async fn a_slow_stream_on_a_lossy_link_is_not_asked_again() {
        let mut v = Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into());
        let mut s = Streams::new(&[(LOCAL, 1.0)]);
        s.poll(&v, Instant::now());
        tokio::time::advance(Duration::from_millis(10)).await;
        ack(&mut v, MavResult::MAV_RESULT_ACCEPTED);
        s.poll(&v, Instant::now());
        let before = s.requests();
        // 1 Hz with three of every ten frames lost in a row (0.4 Hz over 5 s of them).
        for k in 0..1200u32 {
            tokio::time::advance(Duration::from_millis(100)).await;
            let second = k / 10;
            if k % 10 == 0 && !matches!(second % 10, 1..=3) {
                *v.arrivals.entry(LOCAL).or_default() += 1;
            }
            assert_eq!(
                s.poll(&v, Instant::now()),
                None,
                "asked again at {k} x 0.1 s"
            );
        }
        assert_eq!(s.requests(), before);
        assert_eq!(s.accepted(LOCAL), Some(1.0));
    }

    /// One start-up of the negotiation over a link that loses `loss` of the frames each way
    /// (requests, answers, stream frames alike) and delays each 20-80 ms: the time until
    /// LOCAL_POSITION_NED and ATTITUDE are accepted, and until every stream is, at a 10 ms
    /// poll (the housekeeping runs at 10 Hz; finer here so the figures are the protocol's).
    fn lossy_start(seed: u64, loss: f64) -> (Duration, Duration) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let wanted = wanted(&StreamConfig::default());
        let mut s = Streams::new(&wanted);
        let mut v = Vehicle::new(1, VehicleKind::Uav, Some(0), 0, "x".into());
        let t0 = Instant::now();
        let step = Duration::from_millis(10);
        // Answers in flight (arrival, result) and the streams running (id, Hz, phase).
        let mut answers: Vec<Instant> = Vec::new();
        let mut running: HashMap<u32, (f64, f64)> = HashMap::new();
        let (mut control, mut all) = (None, None);
        for k in 0..20_000u32 {
            let now = t0 + step * k;
            answers.retain(|at| {
                if *at <= now {
                    v.acks.insert(
                        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL as u32,
                        Ack {
                            at: *at,
                            result: MavResult::MAV_RESULT_ACCEPTED,
                        },
                    );
                }
                *at > now
            });
            for (id, (hz, phase)) in running.iter_mut() {
                *phase += *hz * step.as_secs_f64();
                while *phase >= 1.0 {
                    *phase -= 1.0;
                    if !rng.gen_bool(loss) {
                        *v.arrivals.entry(*id).or_default() += 1;
                    }
                }
            }
            if let Some((id, hz)) = s.poll(&v, now) {
                if !rng.gen_bool(loss) {
                    running.insert(id, (hz, 0.0));
                    if !rng.gen_bool(loss) {
                        let delay = rng.gen_range(40..160);
                        answers.push(now + Duration::from_millis(delay));
                    }
                }
            }
            let accepted = |id| s.accepted(id).is_some();
            if control.is_none() && accepted(LOCAL) && accepted(30) {
                control = Some(now - t0);
            }
            if all.is_none() && wanted.iter().all(|(id, _)| accepted(*id)) {
                all = Some(now - t0);
            }
            if control.is_some() && all.is_some() {
                break;
            }
        }
        let never = step * 20_000;
        (control.unwrap_or(never), all.unwrap_or(never))
    }

    #[test]
    fn the_streams_start_through_a_fifth_lost_each_way() {
        let mut control = Vec::new();
        let mut all = Vec::new();
        for seed in 0..1000 {
            let (c, a) = lossy_start(seed, 0.2);
            control.push(c.as_secs_f64());
            all.push(a.as_secs_f64());
        }
        control.sort_by(f64::total_cmp);
        all.sort_by(f64::total_cmp);
        let pct = |v: &[f64], p: usize| v[(v.len() * p / 100).min(v.len() - 1)];
        println!(
            "position and attitude accepted: p50 {:.2} s, p99 {:.2} s, max {:.2} s; \
             every stream: p50 {:.2} s, p99 {:.2} s, max {:.2} s",
            pct(&control, 50),
            pct(&control, 99),
            control[control.len() - 1],
            pct(&all, 50),
            pct(&all, 99),
            all[all.len() - 1]
        );
        assert!(pct(&control, 99) <= 6.0, "p99 {:.2} s", pct(&control, 99));
    }

    #[tokio::test(start_paused = true)]
    async fn an_unanswered_request_is_retried_at_once_then_later() {
        let v = Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into());
        let mut s = Streams::new(&[(LOCAL, 25.0), (30, 25.0)]);
        assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 25.0)));
        // One in flight: nothing else is sent meanwhile.
        assert_eq!(s.poll(&v, Instant::now()), None);
        for _ in 0..RETRIES_AT_ONCE {
            tokio::time::advance(Duration::from_millis(1100)).await;
            // Given up, and asked again at once.
            assert_eq!(s.poll(&v, Instant::now()), None);
            assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 25.0)));
        }
        tokio::time::advance(Duration::from_millis(1100)).await;
        // Unanswered once more: the next stream goes first, the lost one after its back-off.
        assert_eq!(s.poll(&v, Instant::now()), None);
        assert_eq!(s.poll(&v, Instant::now()), Some((30, 25.0)));
        assert_eq!(s.requests(), RETRIES_AT_ONCE + 2);
    }

    #[tokio::test(start_paused = true)]
    async fn a_stream_that_arrives_at_its_rate_needs_no_answer() {
        let mut v = Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into());
        let mut s = Streams::new(&[(LOCAL, 25.0)]);
        // Already streaming at a default 4 Hz: not taken for the 25 Hz asked.
        for _ in 0..40 {
            tokio::time::advance(Duration::from_millis(250)).await;
            *v.arrivals.entry(LOCAL).or_default() += 1;
        }
        assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 25.0)));
        for _ in 0..5 {
            tokio::time::advance(Duration::from_millis(250)).await;
            *v.arrivals.entry(LOCAL).or_default() += 1;
        }
        assert_eq!(s.poll(&v, Instant::now()), None);
        assert_eq!(s.accepted(LOCAL), None);
        // Asked again; the answer is lost but the frames come at 25 Hz.
        assert_eq!(s.poll(&v, Instant::now()), Some((LOCAL, 25.0)));
        for _ in 0..28 {
            tokio::time::advance(Duration::from_millis(40)).await;
            *v.arrivals.entry(LOCAL).or_default() += 1;
        }
        assert_eq!(s.poll(&v, Instant::now()), None);
        assert_eq!(s.accepted(LOCAL), Some(25.0));
    }
}
