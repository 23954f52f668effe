//! The service's metrics, for `GET /api/v1/metrics` (Prometheus, OpenMetrics text).
//!
//! Nothing here is global: each service owns one [`ServiceMetrics`] (made by the mission
//! task at start, on the clients' handle), and each API router one Registry that reads it
//! ([`registry`]). The control tick only adds to atomics ([`Histogram::observe`]: no lock,
//! no allocation); everything else is read when scraped: the links' own atomic counters
//! (`crate::link::LinkCounters`), the recorder's drop count, the broker's counters, and the
//! published status, fault report and latest telemetry, so that what the metrics say of a
//! vehicle is what `GET /status` said of it.
//!
//! * here: the counters and histograms the service and the broker add to.
//! * `collect.rs`: the Registry's collector, the metrics' names and what each is sampled
//!   from.

mod collect;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use tokio::sync::{broadcast, watch};

use crate::link::LinkCounters;
use crate::model::Telemetry;

pub use collect::{registry, render, CONTENT_TYPE};

/// Bucket bounds of the tick histograms (us); the last bucket is +Inf.
pub const TICK_BUCKETS_US: [u64; 12] = [
    10, 25, 50, 100, 250, 500, 1_000, 2_500, 5_000, 10_000, 25_000, 100_000,
];

/// A histogram of microseconds on atomics: observing takes no lock and allocates nothing.
#[derive(Debug, Default)]
pub struct Histogram {
    /// Per bucket of [`TICK_BUCKETS_US`], then +Inf (not cumulative).
    buckets: [AtomicU64; TICK_BUCKETS_US.len() + 1],
    sum_us: AtomicU64,
    count: AtomicU64,
}

impl Histogram {
    /// One observation of `us` microseconds.
    pub fn observe(&self, us: u64) {
        let i = TICK_BUCKETS_US
            .iter()
            .position(|b| us <= *b)
            .unwrap_or(TICK_BUCKETS_US.len());
        self.buckets[i].fetch_add(1, Ordering::Relaxed);
        self.sum_us.fetch_add(us, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
    }

    /// The count, the sum (us) and each bucket's own count, +Inf last.
    pub fn read(&self) -> (u64, u64, [u64; TICK_BUCKETS_US.len() + 1]) {
        let mut b = [0; TICK_BUCKETS_US.len() + 1];
        for (out, a) in b.iter_mut().zip(&self.buckets) {
            *out = a.load(Ordering::Relaxed);
        }
        (
            self.count.load(Ordering::Relaxed),
            self.sum_us.load(Ordering::Relaxed),
            b,
        )
    }
}

/// One link, for its counters.
#[derive(Debug, Clone)]
pub struct LinkMetrics {
    pub index: usize,
    pub endpoint: String,
    /// A GCS pass-through link (else a vehicle link).
    pub gcs: bool,
    pub counters: Arc<LinkCounters>,
}

/// The reasons a broker command is refused before it reaches the mission task, in the order
/// of the broker's own `Refusal` (`crate::broker`).
pub const BROKER_REFUSALS: [&str; 6] = [
    "unauthenticated",
    "malformed",
    "bad_signature",
    "stale",
    "replayed",
    "busy",
];

/// The broker's counters (all zero without a broker).
#[derive(Debug, Default)]
pub struct BrokerCounters {
    /// Whether the broker is configured at all.
    pub enabled: AtomicBool,
    /// Whether the session with the router is open.
    pub connected: AtomicBool,
    /// Publications handed to Zenoh.
    pub published: AtomicU64,
    /// Publications dropped because the queue to the broker's sender was full.
    pub dropped_full: AtomicU64,
    /// Publications dropped before the first connection to the router.
    pub dropped_unconnected: AtomicU64,
    /// Telemetry updates the broker fell behind on (the broadcast's lag).
    pub dropped_lagged: AtomicU64,
    /// Commands refused, by [`BROKER_REFUSALS`].
    pub refused: [AtomicU64; BROKER_REFUSALS.len()],
    /// Commands that reached the mission task: accepted, or answered with the API's error.
    pub accepted: AtomicU64,
    pub rejected: AtomicU64,
}

impl BrokerCounters {
    /// Counts one refusal of reason `index` (into [`BROKER_REFUSALS`]).
    pub fn refuse(&self, index: usize) {
        if let Some(c) = self.refused.get(index) {
            c.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Every refusal so far.
    pub fn refused_total(&self) -> u64 {
        self.refused.iter().map(|c| c.load(Ordering::Relaxed)).sum()
    }

    /// Every publication dropped so far.
    pub fn dropped_total(&self) -> u64 {
        [
            &self.dropped_full,
            &self.dropped_unconnected,
            &self.dropped_lagged,
        ]
        .iter()
        .map(|c| c.load(Ordering::Relaxed))
        .sum()
    }
}

/// What the service counts for its metrics. Cheap to share (`Arc`).
#[derive(Debug)]
pub struct ServiceMetrics {
    /// Each control tick's start after its schedule.
    pub tick_lateness: Histogram,
    /// Each control tick that sent commands: its start until the last command was handed
    /// to its link (for a client link, on the socket: `crate::link::direct`).
    pub tick_to_send: Histogram,
    /// Records the recorder dropped (its queue full); shared with `crate::recorder`.
    pub recorder_dropped: Arc<AtomicU64>,
    pub links: Vec<LinkMetrics>,
    pub broker: BrokerCounters,
    /// The latest telemetry update (filled by [`follow_telemetry`]).
    latest: watch::Sender<Option<Arc<Telemetry>>>,
}

impl Default for ServiceMetrics {
    fn default() -> Self {
        Self::new(Vec::new(), Arc::default())
    }
}

impl ServiceMetrics {
    pub fn new(links: Vec<LinkMetrics>, recorder_dropped: Arc<AtomicU64>) -> Self {
        Self {
            tick_lateness: Histogram::default(),
            tick_to_send: Histogram::default(),
            recorder_dropped,
            links,
            broker: BrokerCounters::default(),
            latest: watch::channel(None).0,
        }
    }

    /// The latest telemetry update, if one came.
    pub fn latest_telemetry(&self) -> Option<Arc<Telemetry>> {
        self.latest.borrow().clone()
    }
}

/// Keeps `metrics`' latest telemetry from `rx` (a task of its own, off the mission task)
/// until the stream closes.
pub fn follow_telemetry(metrics: Arc<ServiceMetrics>, mut rx: broadcast::Receiver<Arc<Telemetry>>) {
    tokio::spawn(async move {
        loop {
            match rx.recv().await {
                Ok(t) => {
                    metrics.latest.send_replace(Some(t));
                }
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => return,
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_upper_bounds() {
        let h = Histogram::default();
        for us in [0, 10, 11, 99_999, 100_000, 100_001, u64::from(u32::MAX)] {
            h.observe(us);
        }
        let (n, _, b) = h.read();
        assert_eq!(n, 7);
        assert_eq!(b[0], 2, "0 and 10 are <= 10");
        assert_eq!(b[1], 1, "11");
        assert_eq!(b[TICK_BUCKETS_US.len() - 1], 2, "99999 and 100000");
        assert_eq!(b[TICK_BUCKETS_US.len()], 2, "+Inf");
    }
}
