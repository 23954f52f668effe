//! Our own MAVLink link type over tokio sockets (not the `mavlink` crate's connections: they
//! drop v1 unless told, `tcpin` takes one client, `tcpout` does not reconnect and `udpin`
//! answers only the last peer; docs/design.md).
//!
//! A [`Link`] is a task per endpoint ([`endpoint`] parses the URL). It decodes every frame it
//! receives ([`codec`]), admits only those of its own vehicles ([`admit`]: system id bound
//! to the link, MAVLink 2 signing when configured) and queues them, raw bytes included, in
//! its own [`inbox`] for the service; connection changes go to the service as a
//! [`LinkEvent`]. What the service sends goes out as already encoded bytes (the service owns
//! headers, sequence numbers and signatures, and records every frame). Links never give up:
//! a TCP client or serial port reopens with exponential back-off, a server keeps accepting.
//!
//! * [`endpoint`]: the URL schemes.
//! * [`codec`]: frame layout and extraction (v1 + v2, malformed or oversize frames skipped
//!   and counted), encoding.
//! * [`admit`]: which frames a link lets through, refusals counted and logged.
//! * [`inbox`]: the per-link bounded queue to the service.
//! * [`direct`]: the write side a client link shares with its senders, so a frame is on
//!   the socket when [`Link::send`] returns.
//! * [`transport`]: the socket loops.
//!
//! Whoever measures the writes (`bridge bench`) implements [`WriteHook`]; a link reports to
//! it and knows nothing of who it is.

pub mod admit;
pub mod codec;
pub mod direct;
pub mod endpoint;
pub mod inbox;
pub mod transport;

use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use tokio::sync::{mpsc, watch};

pub use admit::{Admission, Policy, Refusal};
pub use codec::{Decoder, Frame};
pub use direct::Direct;
pub use endpoint::{Endpoint, EndpointError};
pub use inbox::Inbox;

/// Outbound frames a link buffers while its socket is slow; beyond that they are dropped and
/// counted.
pub const OUTBOUND_CAPACITY: usize = 1024;

/// What a link reports of its writes to an observer: every frame whose socket write returned,
/// whoever wrote it (the sender's task for a client link's direct write, else the link's
/// task). None in normal service; `bridge bench` measures the control path with it. It is
/// called on the writing task (under the direct writer's lock, see [`direct`]), so it must
/// only note the write, never block.
pub trait WriteHook: Send + Sync + Debug {
    /// `frame` is wholly on the socket of link `link`.
    fn written(&self, link: usize, frame: &[u8]);
}

/// What a link tells the service besides its frames (which are in its [`Inbox`]).
#[derive(Debug)]
pub enum LinkEvent {
    Connected { link: usize },
    Disconnected { link: usize, reason: String },
}

/// Counters a link keeps (shared with the service, read for the link health).
#[derive(Debug, Default)]
pub struct LinkCounters {
    pub connected: AtomicBool,
    pub bytes_in: AtomicU64,
    pub frames_in: AtomicU64,
    /// Bytes skipped plus frames with a bad CRC, an undecodable or an oversize payload.
    pub malformed: AtomicU64,
    /// CRC-valid frames with a payload longer than their message's (also in `malformed`).
    pub oversize: AtomicU64,
    /// Frames refused for a system id that is not a vehicle of this link.
    pub foreign: AtomicU64,
    /// Signing links: frames refused unsigned, MAVLink 1, wrongly signed, replayed (or a
    /// new stream older than the window).
    pub unsigned: AtomicU64,
    pub v1: AtomicU64,
    pub bad_signature: AtomicU64,
    pub replayed: AtomicU64,
    /// Admitted frames dropped, oldest first, because the service had not taken them yet
    /// (a flood on this link).
    pub inbox_dropped: AtomicU64,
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
    direct: Arc<Direct>,
    pub counters: Arc<LinkCounters>,
}

impl Link {
    /// Starts the task of `endpoint`: what `policy` admits goes to `inbox`, its connection
    /// events to `events`, tagged with `id`; every frame written reported to `writes` when
    /// given (`bridge bench`).
    pub fn spawn(
        id: usize,
        endpoint: Endpoint,
        policy: Policy,
        inbox: Arc<Inbox>,
        events: mpsc::Sender<LinkEvent>,
        shutdown: watch::Receiver<bool>,
        writes: Option<Arc<dyn WriteHook>>,
    ) -> Self {
        let (tx, rx) = mpsc::channel(OUTBOUND_CAPACITY);
        let counters = Arc::new(LinkCounters::default());
        let direct = Arc::new(Direct::new(id, counters.clone(), writes.clone()));
        let ctx = transport::Ctx {
            id,
            events,
            admission: Arc::new(Mutex::new(Admission::new(policy))),
            inbox,
            counters: counters.clone(),
            shutdown,
            writes,
            direct: direct.clone(),
        };
        tokio::spawn(transport::run(endpoint.clone(), rx, ctx));
        Self {
            id,
            endpoint,
            tx,
            direct,
            counters,
        }
    }

    /// Sends an encoded frame: written at once on a client link's socket ([`direct`]),
    /// else queued for the link's task; false (and counted) when it had to be dropped.
    pub fn send(&self, frame: Arc<Vec<u8>>) -> bool {
        if !self.counters.is_connected() {
            self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let frame = match self.direct.write(frame) {
            direct::Outcome::Written | direct::Outcome::Queued => return true,
            direct::Outcome::Dropped => return false,
            direct::Outcome::Detached(frame) => frame,
        };
        match self.tx.try_send(frame) {
            Ok(()) => true,
            Err(_) => {
                self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }
}
