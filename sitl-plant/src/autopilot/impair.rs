//! # Link impairment: what a poor radio link does to the MAVLink frames of one vehicle
//!
//! Layout: [`Impairment`] (one direction's loss, delay and jitter, duplication, reordering,
//! corruption), [`LinkChange`] (a run-time change, as the control socket and the bridge's
//! `/sim/link` send it), [`LinkState`] (a vehicle's two directions and their cuts),
//! [`LinkControl`] (every vehicle's state, shared with the endpoint tasks through `watch`
//! channels) and [`Impairer`], the sans-IO queue each client connection runs its frames
//! through, one per direction.
//!
//! Semantics, per frame and per direction (downlink: vehicle -> client; uplink: client ->
//! vehicle):
//!
//! * during a cut every frame is dropped;
//! * dropped with probability `loss`;
//! * corrupted with probability `corrupt`: downlink, one random bit of the encoded frame is
//!   flipped (the receiver's CRC check rejects it, or a flipped length byte desynchronises
//!   its parser, as on a serial link); uplink, where the plant has the decoded message, the
//!   frame is dropped as the autopilot's parser would drop a frame whose CRC fails;
//! * delayed by `delay_ms` plus jitter, uniform in +-`jitter_ms` or normal with standard
//!   deviation `jitter_ms` (`jitter`), never below zero; frames stay in order (first in,
//!   first out, as on a serial radio or the TCP stream ArduPilot SITL serves): a frame whose
//!   draw would overtake the one before waits for it;
//! * duplicated with probability `duplicate` (the copy follows right after the original);
//! * held back with probability `reorder` until the next frame has been released (at most
//!   [`REORDER_HOLD`] longer), so it arrives after a frame sent later.
//!
//! Delays and cuts are in wall-clock time (the frames cross a real socket), also in lock-step.
//! Every draw comes from a ChaCha8 generator seeded from the plant's seed, the vehicle, the
//! direction and the connection's ordinal on that vehicle: the same seed and the same frames
//! give the same impairment.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tokio::sync::watch;
use tokio::time::{Duration, Instant};

/// Longest time a frame picked for reordering waits for a later frame to overtake it.
pub const REORDER_HOLD: Duration = Duration::from_millis(200);
/// Longest delay plus jitter, and longest cut, a change may ask for.
pub const MAX_DELAY_MS: f64 = 10_000.0;
pub const MAX_CUT_S: f64 = 3_600.0;

/// How the delay jitter is distributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Jitter {
    /// Uniform in [delay - jitter, delay + jitter].
    #[default]
    Uniform,
    /// Normal with mean delay and standard deviation jitter.
    Normal,
}

/// One direction's impairment. The default is a perfect link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Impairment {
    /// Probability that a frame is lost.
    pub loss: f64,
    /// Mean delay (ms).
    pub delay_ms: f64,
    /// Jitter (ms): half-width (uniform) or standard deviation (normal).
    pub jitter_ms: f64,
    pub jitter: Jitter,
    /// Probability that a frame arrives twice.
    pub duplicate: f64,
    /// Probability that a frame is overtaken by the next one.
    pub reorder: f64,
    /// Probability that a frame has a bit flipped.
    pub corrupt: f64,
}

impl Impairment {
    /// Whether this impairment leaves every frame as it is.
    pub fn is_perfect(&self) -> bool {
        *self == Self::default()
    }
}

/// Which direction(s) a change applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    #[default]
    Both,
    /// Client -> vehicle (commands).
    Uplink,
    /// Vehicle -> client (telemetry).
    Downlink,
}

/// Which vehicle(s) a change applies to: a MAVLink system id, or `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LinkTarget {
    Sysid(u8),
    All(AllVehicles),
}

/// The word `all`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AllVehicles {
    All,
}

/// A run-time change of some vehicles' links: absent fields are unchanged; `cut_s` cuts
/// the link (the chosen directions) from now for that long.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct LinkChange {
    pub direction: Direction,
    pub loss: Option<f64>,
    pub delay_ms: Option<f64>,
    pub jitter_ms: Option<f64>,
    pub jitter: Option<Jitter>,
    pub duplicate: Option<f64>,
    pub reorder: Option<f64>,
    pub corrupt: Option<f64>,
    pub cut_s: Option<f64>,
}

impl From<Impairment> for LinkChange {
    /// The change that sets `i` in both directions.
    fn from(i: Impairment) -> Self {
        Self {
            direction: Direction::Both,
            loss: Some(i.loss),
            delay_ms: Some(i.delay_ms),
            jitter_ms: Some(i.jitter_ms),
            jitter: Some(i.jitter),
            duplicate: Some(i.duplicate),
            reorder: Some(i.reorder),
            corrupt: Some(i.corrupt),
            cut_s: None,
        }
    }
}

/// A change the plant refuses: the field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct BadChange {
    pub field: &'static str,
    pub message: String,
}

impl LinkChange {
    /// Probabilities in [0, 1], delays in [0, [`MAX_DELAY_MS`]], the cut in
    /// [0, [`MAX_CUT_S`]], all finite.
    pub fn check(&self) -> Result<(), BadChange> {
        let within = |field: &'static str, v: Option<f64>, max: f64| match v {
            Some(x) if !(x.is_finite() && (0.0..=max).contains(&x)) => Err(BadChange {
                field,
                message: format!("{x} is not in [0, {max}]"),
            }),
            _ => Ok(()),
        };
        within("loss", self.loss, 1.0)?;
        within("duplicate", self.duplicate, 1.0)?;
        within("reorder", self.reorder, 1.0)?;
        within("corrupt", self.corrupt, 1.0)?;
        within("delay_ms", self.delay_ms, MAX_DELAY_MS)?;
        within("jitter_ms", self.jitter_ms, MAX_DELAY_MS)?;
        within("cut_s", self.cut_s, MAX_CUT_S)
    }

    fn apply_to(&self, i: &mut Impairment) {
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v;
            }
        };
        set(&mut i.loss, self.loss);
        set(&mut i.delay_ms, self.delay_ms);
        set(&mut i.jitter_ms, self.jitter_ms);
        set(&mut i.duplicate, self.duplicate);
        set(&mut i.reorder, self.reorder);
        set(&mut i.corrupt, self.corrupt);
        if let Some(j) = self.jitter {
            i.jitter = j;
        }
    }
}

/// One direction of one vehicle's link.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DirectionState {
    pub impairment: Impairment,
    /// Cut until then.
    pub cut_until: Option<Instant>,
}

impl DirectionState {
    pub fn cut_at(&self, now: Instant) -> bool {
        self.cut_until.is_some_and(|t| now < t)
    }
}

/// A vehicle's link, both directions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkState {
    pub uplink: DirectionState,
    pub downlink: DirectionState,
}

impl LinkState {
    /// `change` applied at `now`.
    pub fn changed(mut self, change: &LinkChange, now: Instant) -> Self {
        let (up, down) = match change.direction {
            Direction::Both => (true, true),
            Direction::Uplink => (true, false),
            Direction::Downlink => (false, true),
        };
        for (on, d) in [(up, &mut self.uplink), (down, &mut self.downlink)] {
            if !on {
                continue;
            }
            change.apply_to(&mut d.impairment);
            if let Some(s) = change.cut_s {
                d.cut_until = Some(now + Duration::from_secs_f64(s));
            }
        }
        self
    }
}

/// Every vehicle's link state (instance order), published to the endpoint tasks.
#[derive(Debug)]
pub struct LinkControl {
    sysids: Vec<u8>,
    states: Vec<watch::Sender<LinkState>>,
    seed: u64,
}

impl LinkControl {
    /// Links of the vehicles with these system ids (instance order), each starting with
    /// `initial` in both directions.
    pub fn new(sysids: Vec<u8>, initial: Impairment, seed: u64) -> Self {
        let start = LinkState {
            uplink: DirectionState {
                impairment: initial,
                cut_until: None,
            },
            downlink: DirectionState {
                impairment: initial,
                cut_until: None,
            },
        };
        let states = sysids.iter().map(|_| watch::channel(start).0).collect();
        Self {
            sysids,
            states,
            seed,
        }
    }

    /// Instance `vehicle`'s link, for its endpoint tasks.
    pub fn subscribe(&self, vehicle: usize) -> Option<watch::Receiver<LinkState>> {
        self.states.get(vehicle).map(watch::Sender::subscribe)
    }

    /// Instance `vehicle`'s link now.
    pub fn state(&self, vehicle: usize) -> Option<LinkState> {
        self.states.get(vehicle).map(|s| *s.borrow())
    }

    /// Applies a checked change at `now`; an unknown system id is refused.
    pub fn apply(
        &self,
        target: LinkTarget,
        change: &LinkChange,
        now: Instant,
    ) -> Result<(), BadChange> {
        change.check()?;
        let chosen: Vec<usize> = match target {
            LinkTarget::All(_) => (0..self.states.len()).collect(),
            LinkTarget::Sysid(id) => match self.sysids.iter().position(|s| *s == id) {
                Some(i) => vec![i],
                None => {
                    return Err(BadChange {
                        field: "vehicle",
                        message: format!("no vehicle with system id {id} (ids {:?})", self.sysids),
                    })
                }
            },
        };
        for i in chosen {
            if let Some(s) = self.states.get(i) {
                s.send_modify(|st| *st = st.changed(change, now));
            }
        }
        Ok(())
    }

    /// The generator of instance `vehicle`'s `ordinal`-th connection in `direction`
    /// (uplink or downlink).
    pub fn rng(&self, vehicle: usize, downlink: bool, ordinal: u64) -> ChaCha8Rng {
        seeded(self.seed, vehicle, downlink, ordinal)
    }
}

/// A generator for one direction of one connection, from the plant's seed.
pub fn seeded(seed: u64, vehicle: usize, downlink: bool, ordinal: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // A stream per (vehicle, direction, connection): independent and reproducible.
    rng.set_stream(
        ((vehicle as u64) << 33) | (u64::from(downlink) << 32) | (ordinal & 0xFFFF_FFFF),
    );
    rng
}

/// What can be done to a frame's content.
pub trait Corruptible: Sized {
    /// The frame with a bit flipped by `rng`, or `None` when the receiver would drop it.
    fn corrupted(self, rng: &mut ChaCha8Rng) -> Option<Self>;
}

impl Corruptible for Vec<u8> {
    fn corrupted(mut self, rng: &mut ChaCha8Rng) -> Option<Self> {
        if self.is_empty() {
            return None;
        }
        let bit = rng.gen_range(0..self.len() * 8);
        self[bit / 8] ^= 1 << (bit % 8);
        Some(self)
    }
}

/// What happened to the frames so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImpairStats {
    pub offered: u64,
    pub cut: u64,
    pub lost: u64,
    pub corrupted: u64,
    pub duplicated: u64,
    pub reordered: u64,
    pub delivered: u64,
}

/// One direction of one connection: frames in ([`Impairer::offer`]), frames out when due
/// ([`Impairer::pop_due`]). Sans-IO: the caller passes the time and waits for
/// [`Impairer::next_due`].
pub struct Impairer<T> {
    rng: ChaCha8Rng,
    /// (release time, arrival order) -> frame.
    queue: BinaryHeap<Reverse<Queued<T>>>,
    held: Option<(Instant, T)>,
    order: u64,
    /// The release time of the last frame queued: the next is not released before it.
    last_release: Option<Instant>,
    pub stats: ImpairStats,
}

struct Queued<T> {
    at: Instant,
    order: u64,
    frame: T,
}

impl<T> PartialEq for Queued<T> {
    fn eq(&self, o: &Self) -> bool {
        (self.at, self.order) == (o.at, o.order)
    }
}
impl<T> Eq for Queued<T> {}
impl<T> PartialOrd for Queued<T> {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for Queued<T> {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (self.at, self.order).cmp(&(o.at, o.order))
    }
}

impl<T: Corruptible + Clone> Impairer<T> {
    pub fn new(rng: ChaCha8Rng) -> Self {
        Self {
            rng,
            queue: BinaryHeap::new(),
            held: None,
            order: 0,
            last_release: None,
            stats: ImpairStats::default(),
        }
    }

    fn push(&mut self, at: Instant, frame: T) {
        self.order += 1;
        self.queue.push(Reverse(Queued {
            at,
            order: self.order,
            frame,
        }));
    }

    /// A frame sent at `now` through a link in state `d`.
    pub fn offer(&mut self, now: Instant, d: &DirectionState, frame: T) {
        self.stats.offered += 1;
        if d.cut_at(now) {
            self.stats.cut += 1;
            return;
        }
        let imp = &d.impairment;
        // Every draw is made for every frame, so one setting does not shift the others'.
        let lost = self.rng.gen::<f64>() < imp.loss;
        let corrupt = self.rng.gen::<f64>() < imp.corrupt;
        let duplicate = self.rng.gen::<f64>() < imp.duplicate;
        let reorder = self.rng.gen::<f64>() < imp.reorder;
        let jitter = match imp.jitter {
            Jitter::Uniform => (self.rng.gen::<f64>() * 2.0 - 1.0) * imp.jitter_ms,
            Jitter::Normal => standard_normal(&mut self.rng) * imp.jitter_ms,
        };
        if lost {
            self.stats.lost += 1;
            return;
        }
        let frame = if corrupt {
            self.stats.corrupted += 1;
            match frame.corrupted(&mut self.rng) {
                Some(f) => f,
                None => return,
            }
        } else {
            frame
        };
        let delay_ms = (imp.delay_ms + jitter).clamp(0.0, MAX_DELAY_MS * 2.0);
        let drawn = now + Duration::from_secs_f64(delay_ms / 1000.0);
        let at = self.last_release.map_or(drawn, |l| l.max(drawn));
        self.last_release = Some(at);
        let copies = if duplicate {
            self.stats.duplicated += 1;
            2
        } else {
            1
        };
        if reorder && self.held.is_none() {
            self.stats.reordered += 1;
            if copies == 2 {
                self.push(at, frame.clone());
            }
            self.held = Some((at + REORDER_HOLD, frame));
            return;
        }
        if copies == 2 {
            self.push(at, frame.clone());
        }
        self.push(at, frame);
        // The frame held back goes right after this one.
        if let Some((_, h)) = self.held.take() {
            self.push(at, h);
        }
    }

    /// The next frame due at `now`, if any.
    pub fn pop_due(&mut self, now: Instant) -> Option<T> {
        if let Some((at, _)) = &self.held {
            if *at <= now {
                if let Some((at, h)) = self.held.take() {
                    self.push(at, h);
                }
            }
        }
        if self.queue.peek().is_some_and(|Reverse(q)| q.at <= now) {
            self.stats.delivered += 1;
            return self.queue.pop().map(|Reverse(q)| q.frame);
        }
        None
    }

    /// When the next frame falls due.
    pub fn next_due(&self) -> Option<Instant> {
        let q = self.queue.peek().map(|Reverse(q)| q.at);
        let h = self.held.as_ref().map(|(at, _)| *at);
        match (q, h) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

/// A standard normal draw (Box-Muller).
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.gen::<f64>();
    let u2 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Sleeps until `at`, or forever when there is nothing queued (for `select!`).
pub async fn until(at: Option<Instant>) {
    match at {
        Some(t) => tokio::time::sleep_until(t).await,
        None => std::future::pending().await,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(i: Impairment) -> DirectionState {
        DirectionState {
            impairment: i,
            cut_until: None,
        }
    }

    /// Offers `n` frames 10 ms apart and collects what comes out (time order), draining
    /// everything at the end.
    fn run(seed: u64, i: Impairment, n: u64) -> (Vec<(Duration, Vec<u8>)>, ImpairStats) {
        let t0 = Instant::now();
        let mut imp = Impairer::new(seeded(seed, 1, true, 0));
        let d = state(i);
        let mut out = Vec::new();
        let mut now = t0;
        for k in 0..n {
            now = t0 + Duration::from_millis(10 * k);
            while let Some(f) = imp.pop_due(now) {
                out.push((now - t0, f));
            }
            imp.offer(now, &d, k.to_le_bytes().to_vec());
            while let Some(f) = imp.pop_due(now) {
                out.push((now - t0, f));
            }
        }
        while let Some(at) = imp.next_due() {
            now = now.max(at);
            while let Some(f) = imp.pop_due(now) {
                out.push((now - t0, f));
            }
        }
        (out, imp.stats)
    }

    #[test]
    fn a_perfect_link_delivers_everything_at_once_in_order() {
        let (out, stats) = run(1, Impairment::default(), 100);
        assert_eq!(out.len(), 100);
        for (k, (t, f)) in out.iter().enumerate() {
            assert_eq!(*t, Duration::from_millis(10 * k as u64));
            assert_eq!(f, &(k as u64).to_le_bytes().to_vec());
        }
        assert_eq!(stats.delivered, 100);
    }

    #[test]
    fn the_same_seed_gives_the_same_impairment() {
        let i = Impairment {
            loss: 0.2,
            delay_ms: 50.0,
            jitter_ms: 30.0,
            duplicate: 0.05,
            reorder: 0.05,
            corrupt: 0.05,
            ..Default::default()
        };
        let a = run(7, i, 2000);
        let b = run(7, i, 2000);
        let c = run(8, i, 2000);
        assert_eq!(a, b);
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn loss_fraction_within_a_binomial_bound() {
        let n = 20_000u64;
        for (p, seed) in [(0.2, 3), (0.05, 4), (0.5, 5)] {
            let (out, stats) = run(
                seed,
                Impairment {
                    loss: p,
                    ..Default::default()
                },
                n,
            );
            let lost = (n - out.len() as u64) as f64;
            assert_eq!(stats.lost as f64, lost);
            // 5 standard deviations of Binomial(n, p): fails by chance with p < 1e-6.
            let sd = (n as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (lost - n as f64 * p).abs() < 5.0 * sd,
                "p {p}: lost {lost} of {n}"
            );
        }
    }

    #[test]
    fn delays_stay_within_the_jitter_in_order() {
        let (out, _) = run(
            9,
            Impairment {
                delay_ms: 50.0,
                jitter_ms: 30.0,
                ..Default::default()
            },
            1000,
        );
        assert_eq!(out.len(), 1000);
        let mut delays = Vec::new();
        for (k, (t, f)) in out.iter().enumerate() {
            assert_eq!(
                u64::from_le_bytes(f.as_slice().try_into().unwrap()),
                k as u64
            );
            let delay = t.as_secs_f64() * 1000.0 - 10.0 * k as f64;
            assert!((20.0 - 1e-6..=80.0 + 1e-6).contains(&delay), "{delay} ms");
            delays.push(delay);
        }
        // Spread over the jitter's range, not all at its top.
        let mean = delays.iter().sum::<f64>() / delays.len() as f64;
        assert!(delays.iter().any(|d| *d < 40.0), "{mean}");
        assert!(mean > 50.0 && mean < 80.0, "{mean}");
    }

    #[test]
    fn duplicates_corruption_and_holding_back() {
        let (out, stats) = run(
            11,
            Impairment {
                duplicate: 0.1,
                corrupt: 0.1,
                reorder: 0.1,
                ..Default::default()
            },
            5000,
        );
        assert_eq!(out.len() as u64, 5000 + stats.duplicated);
        assert!(
            stats.duplicated > 400 && stats.duplicated < 600,
            "{stats:?}"
        );
        assert!(stats.corrupted > 400 && stats.corrupted < 600, "{stats:?}");
        let intact = out
            .iter()
            .filter(|(_, f)| {
                let k = u64::from_le_bytes(f.as_slice().try_into().unwrap());
                k < 5000
            })
            .count() as u64;
        // A flipped bit of a small counter's high bytes makes it large: most corrupted
        // frames no longer read as one of ours.
        assert!(5000 + stats.duplicated - intact > stats.corrupted / 2);
        // Held back frames come after a later one.
        let mut overtaken = 0;
        for w in out.windows(2) {
            let a = u64::from_le_bytes(w[0].1.as_slice().try_into().unwrap());
            let b = u64::from_le_bytes(w[1].1.as_slice().try_into().unwrap());
            if a < 5000 && b < 5000 && b < a {
                overtaken += 1;
            }
        }
        assert!(
            overtaken as u64 >= stats.reordered / 2,
            "{overtaken} {stats:?}"
        );
    }

    #[test]
    fn cuts_and_changes_per_direction() {
        let c = LinkControl::new(vec![1, 2, 5], Impairment::default(), 0);
        let now = Instant::now();
        let change = LinkChange {
            direction: Direction::Downlink,
            loss: Some(0.3),
            cut_s: Some(5.0),
            ..Default::default()
        };
        c.apply(LinkTarget::Sysid(2), &change, now).unwrap();
        let s = c.state(1).unwrap();
        assert_eq!(s.downlink.impairment.loss, 0.3);
        assert!(s.downlink.cut_at(now + Duration::from_secs(4)));
        assert!(!s.downlink.cut_at(now + Duration::from_secs(5)));
        assert_eq!(s.uplink, DirectionState::default());
        assert_eq!(c.state(0).unwrap(), LinkState::default());
        // Absent fields unchanged.
        let more = LinkChange {
            delay_ms: Some(20.0),
            ..Default::default()
        };
        c.apply(LinkTarget::All(AllVehicles::All), &more, now)
            .unwrap();
        let s = c.state(1).unwrap();
        assert_eq!(
            (s.downlink.impairment.loss, s.downlink.impairment.delay_ms),
            (0.3, 20.0)
        );
        assert_eq!(c.state(2).unwrap().uplink.impairment.delay_ms, 20.0);
        // Refused: nothing changes.
        for bad in [
            LinkChange {
                loss: Some(1.5),
                ..Default::default()
            },
            LinkChange {
                delay_ms: Some(f64::NAN),
                ..Default::default()
            },
            LinkChange {
                cut_s: Some(-1.0),
                ..Default::default()
            },
        ] {
            assert!(c.apply(LinkTarget::Sysid(1), &bad, now).is_err());
        }
        assert!(c.apply(LinkTarget::Sysid(9), &more, now).is_err());
        assert_eq!(c.state(0).unwrap().uplink.impairment.delay_ms, 20.0);
        // JSON forms.
        let t: LinkTarget = serde_json::from_str("\"all\"").unwrap();
        assert_eq!(t, LinkTarget::All(AllVehicles::All));
        let t: LinkTarget = serde_json::from_str("3").unwrap();
        assert_eq!(t, LinkTarget::Sysid(3));
        assert!(serde_json::from_str::<LinkChange>(r#"{"los":0.1}"#).is_err());
        // Every frame during a cut is dropped.
        let mut imp = Impairer::new(seeded(0, 0, false, 0));
        let d = c.state(1).unwrap().downlink;
        imp.offer(now, &d, vec![1]);
        assert_eq!(imp.pop_due(now + Duration::from_secs(1)), None);
        assert_eq!(imp.stats.cut, 1);
    }
}
