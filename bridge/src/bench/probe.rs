//! The bench's probe: the service's measurement hooks (`service::hooks::Hooks`, and the
//! links' `link::WriteHook`) implemented as observations sent to the bench over a channel.
//!
//! The service is started with the probe ([`crate::service::start_probed`]) on the probe's
//! clock, so every stamp (the ticks', the samples', the writes') is on the service's one
//! clock, in microseconds from its start. Matching a tick's commands to their writes is the
//! observer's job ([`super::observe`]), off the service's path.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::mpsc;

use crate::clock::Clock;
use crate::config::Config;
use crate::link::WriteHook;
use crate::service::hooks::{Hooks, Sent};
use crate::service::{self, Plant, Running, StartError};

/// What the probe reports.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Observation {
    /// A control tick that sent commands.
    Tick {
        /// When the control interval scheduled it (us).
        scheduled_us: u64,
        /// When the tick began (us).
        start_us: u64,
        sent: Vec<Sent>,
    },
    /// A frame's socket write returned on `link` at `at_us`.
    Written { link: usize, seq: u8, at_us: u64 },
}

/// The probe: the clock it stamps on (the service's), where observations go, the ingest
/// count.
#[derive(Debug)]
pub struct Probe {
    clock: Clock,
    tx: mpsc::UnboundedSender<Observation>,
    /// Writes stamped since the last tick's report. Sent with the next tick, not each on
    /// its own: a channel send can wake the observer's task on another thread (a system
    /// call), and a write made on the mission task would then delay the commands after it
    /// — the probe would lengthen the very tick-to-send it measures.
    writes: Mutex<Vec<Observation>>,
    ingested: AtomicU64,
}

impl Probe {
    /// A probe stamping on `clock` (give the service the same clock), reporting to `tx`.
    pub fn new(clock: Clock, tx: mpsc::UnboundedSender<Observation>) -> Self {
        Self {
            clock,
            tx,
            writes: Mutex::new(Vec::new()),
            ingested: AtomicU64::new(0),
        }
    }

    /// Frames ingested by the registry so far.
    pub fn ingested(&self) -> u64 {
        self.ingested.load(Ordering::Relaxed)
    }
}

impl WriteHook for Probe {
    /// A frame's write returned on `link`: stamped now, reported with the next tick.
    fn written(&self, link: usize, frame: &[u8]) {
        let at_us = self.clock.us(self.clock.now());
        if let Some(seq) = crate::link::codec::raw_sequence(frame) {
            self.writes
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(Observation::Written { link, seq, at_us });
        }
    }
}

impl Hooks for Probe {
    /// Reported after the writes stamped since the last tick.
    fn tick(&self, scheduled_us: u64, start_us: u64, sent: Vec<Sent>) {
        let writes =
            std::mem::take(&mut *self.writes.lock().unwrap_or_else(PoisonError::into_inner));
        // The observer gone (the bench finished) is no error of the service.
        for w in writes {
            let _ = self.tx.send(w);
        }
        let _ = self.tx.send(Observation::Tick {
            scheduled_us,
            start_us,
            sent,
        });
    }

    fn ingest(&self) {
        self.ingested.fetch_add(1, Ordering::Relaxed);
    }
}

/// A service probed from its start.
pub struct Probed {
    pub running: Running,
    pub probe: Arc<Probe>,
    pub observations: mpsc::UnboundedReceiver<Observation>,
}

/// Starts the service on `cfg` (with `plant`, or the one `cfg` configures) with a probe on
/// the service's clock.
pub async fn start(cfg: Config, plant: Option<Plant>) -> Result<Probed, StartError> {
    let (tx, observations) = mpsc::unbounded_channel();
    let clock = Clock::start();
    let probe = Arc::new(Probe::new(clock, tx));
    let running = service::start_probed(cfg, plant, clock, probe.clone()).await?;
    Ok(Probed {
        running,
        probe,
        observations,
    })
}
