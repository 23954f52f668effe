//! The control tick's schedule: ticks due every period from the start, a missed one skipped.
//!
//! Two sources, chosen by the service's [`Clock`](super::Clock):
//!
//! * [`TickSource::Wall`], the live service: a thread of the ticker's own sleeps until each
//!   tick with the operating system's high-resolution sleep and wakes the service task
//!   through a [`Notify`]. tokio's timer cannot do this job: its wheel turns in whole
//!   milliseconds and the runtime parks with a millisecond time-out, so a 200 Hz tick
//!   through `tokio::time::interval` comes 1-2 ms late, a large part of its 5 ms period.
//! * [`TickSource::Tokio`], tokio's `interval`: follows tokio's clock, so a test with paused
//!   time steps the control loop exactly.
//!
//! Either way a tick reports the instant it was scheduled for, on tokio's clock (the
//! service's one clock), so lateness is measured the same for both.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use tokio::sync::Notify;
use tokio::time::{Duration, Instant, Interval, MissedTickBehavior};

/// Where the ticks come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickSource {
    /// A thread sleeping on the wall clock (live service).
    Wall,
    /// tokio's timer (paused-time tests).
    Tokio,
}

/// The control tick.
#[derive(Debug)]
pub enum Ticker {
    Wall(WallTicker),
    Tokio(Interval),
}

impl Ticker {
    /// Ticks every `period` from now, the first at once.
    pub fn new(period: Duration, source: TickSource) -> Self {
        match source {
            TickSource::Wall => match WallTicker::start(period) {
                Ok(w) => Self::Wall(w),
                Err(e) => {
                    // Start-up only: without a thread the service still runs, less exactly.
                    tracing::warn!(error = %e, "no ticker thread; the control tick uses tokio's timer");
                    Self::tokio(period)
                }
            },
            TickSource::Tokio => Self::tokio(period),
        }
    }

    fn tokio(period: Duration) -> Self {
        let mut i = tokio::time::interval(period);
        i.set_missed_tick_behavior(MissedTickBehavior::Skip);
        Self::Tokio(i)
    }

    /// Waits for the next tick; the instant it was due.
    pub async fn tick(&mut self) -> Instant {
        match self {
            Self::Wall(w) => w.tick().await,
            Self::Tokio(i) => i.tick().await,
        }
    }
}

/// What the ticker thread and the service share.
#[derive(Debug)]
struct Shared {
    due: Notify,
    /// The number of the last tick the thread fired (tick k is due at start + k period).
    fired: AtomicU64,
    stop: AtomicBool,
}

/// The thread-driven ticker; the thread ends when this is dropped.
#[derive(Debug)]
pub struct WallTicker {
    shared: Arc<Shared>,
    start: std::time::Instant,
    period: Duration,
    /// The last tick handed to the service: a wake-up whose tick was already handed
    /// (the thread moved on between the wake-up and the read) is not a new tick.
    handed: Option<u64>,
    thread: Option<JoinHandle<()>>,
}

impl WallTicker {
    fn start(period: Duration) -> std::io::Result<Self> {
        let period = period.max(Duration::from_micros(100));
        let shared = Arc::new(Shared {
            due: Notify::new(),
            fired: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        });
        let start = std::time::Instant::now();
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("control-tick".into())
            .spawn(move || run(&s, start, period))?;
        Ok(Self {
            shared,
            start,
            period,
            handed: None,
            thread: Some(thread),
        })
    }

    async fn tick(&mut self) -> Instant {
        loop {
            self.shared.due.notified().await;
            let k = self.shared.fired.load(Ordering::Acquire);
            if self.handed.is_none_or(|h| k > h) {
                self.handed = Some(k);
                return Instant::from_std(self.start + offset(self.period, k));
            }
        }
    }
}

impl Drop for WallTicker {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
        }
    }
}

/// The thread: fires tick 0 at once, then each tick at its time; a tick whose time passed
/// while the thread was descheduled is skipped, not fired late in a burst.
fn run(shared: &Shared, start: std::time::Instant, period: Duration) {
    exact_timer_slack();
    let mut k: u64 = 0;
    loop {
        let due = start + offset(period, k);
        // `park_timeout` sleeps on a futex with a high-resolution time-out and returns
        // early when the ticker is dropped; it may also return spuriously, hence the loop.
        loop {
            if shared.stop.load(Ordering::Acquire) {
                return;
            }
            let now = std::time::Instant::now();
            if now >= due {
                break;
            }
            std::thread::park_timeout(due - now);
        }
        shared.fired.store(k, Ordering::Release);
        shared.due.notify_one();
        k = next_tick(k, start.elapsed(), period);
    }
}

/// Asks Linux to wake this thread's timed sleeps within 1 us of their time instead of the
/// default slack of 50 us, which the kernel may add to coalesce wake-ups. Best effort.
fn exact_timer_slack() {
    #[cfg(target_os = "linux")]
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and touches no memory of ours.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
    }
}

/// The tick after tick `k`, `elapsed` after the start: the next whose time has not come,
/// so ticks missed while the thread was descheduled are skipped.
fn next_tick(k: u64, elapsed: Duration, period: Duration) -> u64 {
    let passed = elapsed.as_nanos() / period.as_nanos().max(1);
    (k + 1).max(u64::try_from(passed).unwrap_or(u64::MAX).saturating_add(1))
}

/// The time of tick `k` after the start (saturating at 584 years).
fn offset(period: Duration, k: u64) -> Duration {
    let ns = period.as_nanos().saturating_mul(u128::from(k));
    Duration::from_nanos(u64::try_from(ns).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missed_ticks_are_skipped() {
        let p = Duration::from_millis(5);
        assert_eq!(next_tick(0, Duration::from_micros(100), p), 1);
        assert_eq!(next_tick(3, Duration::from_millis(16), p), 4);
        // Descheduled for 50 ms after tick 3: the next is the first still to come.
        assert_eq!(next_tick(3, Duration::from_millis(66), p), 14);
        assert_eq!(offset(p, 14), Duration::from_millis(70));
        assert_eq!(offset(p, u64::MAX), Duration::from_nanos(u64::MAX));
    }

    #[tokio::test(start_paused = true)]
    async fn the_tokio_source_follows_paused_time_exactly() {
        let start = Instant::now();
        let mut t = Ticker::new(Duration::from_millis(5), TickSource::Tokio);
        for k in 0..10u32 {
            let due = t.tick().await;
            assert_eq!(due, start + Duration::from_millis(5) * k);
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn the_wall_source_ticks_whole_periods_apart_and_never_twice() {
        let period = Duration::from_millis(5);
        let mut t = Ticker::new(period, TickSource::Wall);
        assert!(matches!(t, Ticker::Wall(_)));
        let first = t.tick().await;
        let mut last = first;
        for _ in 0..20 {
            let due = tokio::time::timeout(Duration::from_secs(5), t.tick())
                .await
                .expect("a tick within 5 s");
            // Due instants are whole periods from the first, strictly increasing.
            let steps = (due - first).as_nanos() as f64 / period.as_nanos() as f64;
            assert!((steps - steps.round()).abs() < 1e-3, "{steps}");
            assert!(due > last);
            last = due;
        }
        drop(t);
    }
}
