//! The measurement hooks of `bridge bench`: an optional [`Probe`] the service is started
//! with ([`super::start_probed`]); without one (every other start) the hooks are an
//! `Option` test and nothing else.
//!
//! With a probe, the mission task reports every control tick that sent commands
//! ([`Observation::Tick`]: its scheduled and actual start, and per command the link, the
//! frame's sequence number and the arrival of the vehicle's LOCAL_POSITION_NED sample the
//! tick used), every frame whose socket write returned is reported by whoever wrote it (the
//! mission task for a client link's direct write, `crate::link::direct`, else the link's
//! task; [`Observation::Written`]), and the task counts the frames the registry ingested. Every
//! time is the service's one [`Clock`], in microseconds from its start; matching a tick's
//! commands to their writes is the observer's job (`crate::bench`), off the service's path.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError};

use tokio::sync::mpsc;
use tokio::time::Instant;

use super::clock::Clock;

/// One command of a tick: on which link, with which sequence number, from which sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sent {
    pub link: usize,
    pub seq: u8,
    /// When the vehicle's LOCAL_POSITION_NED sample the tick used reached the registry (us).
    pub sample_us: Option<u64>,
}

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

/// The sequence number of an encoded MAVLink frame (v2: byte 4, v1: byte 2).
pub fn sequence(frame: &[u8]) -> Option<u8> {
    match frame.first() {
        Some(&0xFD) => frame.get(4).copied(),
        Some(&0xFE) => frame.get(2).copied(),
        _ => None,
    }
}

/// The service's side of the probe: the clock, where observations go, the ingest count.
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
    pub fn new(clock: Clock, tx: mpsc::UnboundedSender<Observation>) -> Self {
        Self {
            clock,
            tx,
            writes: Mutex::new(Vec::new()),
            ingested: AtomicU64::new(0),
        }
    }

    /// A frame's write returned on `link`: stamped now, reported with the next tick.
    pub fn written(&self, link: usize, frame: &[u8]) {
        let at_us = self.clock.us(self.clock.now());
        if let Some(seq) = sequence(frame) {
            self.writes
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(Observation::Written { link, seq, at_us });
        }
    }

    /// A tick scheduled at `scheduled`, begun at `start`, sent `sent`; reported after the
    /// writes stamped since the last one.
    pub fn tick(&self, scheduled: Instant, start: Instant, sent: Vec<Sent>) {
        let writes =
            std::mem::take(&mut *self.writes.lock().unwrap_or_else(PoisonError::into_inner));
        // The observer gone (the bench finished) is no error of the service.
        for w in writes {
            let _ = self.tx.send(w);
        }
        let _ = self.tx.send(Observation::Tick {
            scheduled_us: self.clock.us(scheduled),
            start_us: self.clock.us(start),
            sent,
        });
    }

    /// The sample arrival `at` in the probe's microseconds.
    pub fn us(&self, at: Instant) -> u64 {
        self.clock.us(at)
    }

    /// One frame ingested by the registry (a configured vehicle's).
    pub fn ingest(&self) {
        self.ingested.fetch_add(1, Ordering::Relaxed);
    }

    /// Frames ingested by the registry so far.
    pub fn ingested(&self) -> u64 {
        self.ingested.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_of_v1_and_v2_frames() {
        assert_eq!(sequence(&[0xFD, 9, 0, 0, 42, 1, 1]), Some(42));
        assert_eq!(sequence(&[0xFE, 9, 7, 1, 1]), Some(7));
        assert_eq!(sequence(&[0x00, 1, 2]), None);
        assert_eq!(sequence(&[0xFD, 9]), None);
    }
}
