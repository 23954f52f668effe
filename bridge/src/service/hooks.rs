//! The service's measurement hooks: what an observer of the control path is told, so that it
//! measures the production code itself (`bridge bench` implements them, `crate::bench`;
//! nothing in the service knows who). A service started without them ([`super::start`])
//! tests an `Option` and does nothing else.
//!
//! With hooks, the mission task reports every control tick that sent commands ([`Hooks::tick`]:
//! its scheduled and actual start, and per command the link, the frame's sequence number and
//! the arrival of the vehicle's LOCAL_POSITION_NED sample the tick used), and every frame the
//! registry ingested ([`Hooks::ingest`]); the links report every frame whose socket write
//! returned (`crate::link::WriteHook`, the supertrait). Times are in microseconds on the
//! service's one clock, which the observer gives the service ([`super::start_probed`]) to
//! stamp its own observations on.

use crate::link::WriteHook;

/// One command of a tick: on which link, with which sequence number, from which sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sent {
    pub link: usize,
    pub seq: u8,
    /// When the vehicle's LOCAL_POSITION_NED sample the tick used reached the registry (us).
    pub sample_us: Option<u64>,
}

/// What the service tells an observer. Called on the mission task (and, for the writes, on
/// the link tasks): an implementation must never block, and whatever it does there lengthens
/// the path it measures.
pub trait Hooks: WriteHook {
    /// A control tick scheduled at `scheduled_us` began at `start_us` and sent `sent`.
    fn tick(&self, scheduled_us: u64, start_us: u64, sent: Vec<Sent>);
    /// One frame ingested by the registry (a configured vehicle's).
    fn ingest(&self);
}
