//! Our own MAVLink link type over tokio sockets (not the `mavlink` crate's connections: they
//! drop v1 unless told, `tcpin` takes one client, `tcpout` does not reconnect and `udpin`
//! answers only the last peer; docs/design.md).
//!
//! A [`Link`] is a task per endpoint ([`endpoint`] parses the URL). It decodes every frame it
//! receives ([`codec`]) and hands it, raw bytes included, to the service as a
//! [`LinkEvent`]; what the service sends goes out as already encoded bytes (the service owns
//! headers and sequence numbers, and records every frame). Links never give up: a TCP client
//! or serial port reopens with exponential back-off, a server keeps accepting.
//!
//! * [`endpoint`]: the URL schemes.
//! * [`codec`]: frame extraction (v1 + v2, malformed bytes skipped and counted), encoding.
//! * [`transport`]: the socket loops.

pub mod codec;
pub mod endpoint;
pub mod transport;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use tokio::sync::{mpsc, watch};

pub use codec::{Decoder, Frame};
pub use endpoint::{Endpoint, EndpointError};

/// Outbound frames a link buffers while its socket is slow; beyond that they are dropped and
/// counted.
pub const OUTBOUND_CAPACITY: usize = 1024;

/// What a link tells the service.
#[derive(Debug)]
pub enum LinkEvent {
    Frame { link: usize, frame: Box<Frame> },
    Connected { link: usize },
    Disconnected { link: usize, reason: String },
}

/// Counters a link keeps (shared with the service, read for the link health).
#[derive(Debug, Default)]
pub struct LinkCounters {
    pub connected: AtomicBool,
    pub bytes_in: AtomicU64,
    pub frames_in: AtomicU64,
    /// Bytes skipped plus frames with a bad CRC or an undecodable payload.
    pub malformed: AtomicU64,
    pub frames_out: AtomicU64,
    /// Outbound frames dropped (not connected, or the socket too slow).
    pub dropped_out: AtomicU64,
    pub connects: AtomicU64,
}

impl LinkCounters {
    pub fn is_connected(&self) -> bool {
        self.connected.load(Ordering::Relaxed)
    }
    pub fn get(c: &AtomicU64) -> u64 {
        c.load(Ordering::Relaxed)
    }
}

/// A running link.
#[derive(Debug, Clone)]
pub struct Link {
    pub id: usize,
    pub endpoint: Endpoint,
    tx: mpsc::Sender<Arc<Vec<u8>>>,
    pub counters: Arc<LinkCounters>,
}

impl Link {
    /// Starts the task of `endpoint`; its events go to `events` tagged with `id`.
    pub fn spawn(
        id: usize,
        endpoint: Endpoint,
        events: mpsc::Sender<LinkEvent>,
        shutdown: watch::Receiver<bool>,
    ) -> Self {
        Self::spawn_probed(id, endpoint, events, shutdown, None)
    }

    /// [`Link::spawn`], reporting every frame written to `probe` when given (`bridge bench`).
    pub fn spawn_probed(
        id: usize,
        endpoint: Endpoint,
        events: mpsc::Sender<LinkEvent>,
        shutdown: watch::Receiver<bool>,
        probe: Option<Arc<crate::service::probe::Probe>>,
    ) -> Self {
        let (tx, rx) = mpsc::channel(OUTBOUND_CAPACITY);
        let counters = Arc::new(LinkCounters::default());
        let ctx = transport::Ctx {
            id,
            events,
            counters: counters.clone(),
            shutdown,
            probe,
        };
        tokio::spawn(transport::run(endpoint.clone(), rx, ctx));
        Self {
            id,
            endpoint,
            tx,
            counters,
        }
    }

    /// Queues an encoded frame; false (and counted) when it had to be dropped.
    pub fn send(&self, frame: Arc<Vec<u8>>) -> bool {
        if !self.counters.is_connected() {
            self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        match self.tx.try_send(frame) {
            Ok(()) => true,
            Err(_) => {
                self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }
}
