//! The frames a link has received and the service has not taken yet: one bounded queue per
//! link, and one [`Notify`] shared by all links that wakes the service.
//!
//! Per-link queues keep the links apart: a link that floods the service fills only its own
//! queue, and the service takes at most a few frames of each link in turn
//! (`crate::service::links::Links::take`), so another link's frame waits behind at most
//! that many frames of each link, not behind the flood. A full queue drops the oldest frame
//! of the incoming frame's message (else its oldest; counted as
//! `LinkCounters::inbox_dropped`): the newest sample of each message wins, a flood of one
//! message evicts only its own, and memory stays bounded; what is dropped is neither
//! applied nor recorded.
//!
//! A `std` mutex guards each queue: the link task and the service task hold it only to push
//! or pop (no await inside), which is what a channel would do, and a channel cannot drop
//! its oldest entry.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::Notify;

use super::{Frame, LinkCounters};

/// Frames one link's queue holds; beyond that its oldest are dropped.
pub const INBOX_CAPACITY: usize = 1024;

/// One link's queue.
#[derive(Debug)]
pub struct Inbox {
    frames: Mutex<VecDeque<Box<Frame>>>,
    ready: Arc<Notify>,
}

impl Inbox {
    /// A queue that wakes `ready` when it receives.
    pub fn new(ready: Arc<Notify>) -> Self {
        Self {
            frames: Mutex::new(VecDeque::with_capacity(64)),
            ready,
        }
    }

    /// Queues `frame` (dropping the oldest when full, counted on `counters`) and wakes the
    /// service.
    pub fn push(&self, frame: Box<Frame>, counters: &LinkCounters) {
        {
            let mut q = self.frames.lock().unwrap_or_else(PoisonError::into_inner);
            if q.len() >= INBOX_CAPACITY {
                // The oldest frame of the same message goes (the newest sample of each
                // message wins, and a flood of one message evicts only its own), else the
                // oldest of all.
                match q.iter().position(|f| f.message_id == frame.message_id) {
                    Some(i) => {
                        q.remove(i);
                    }
                    None => {
                        q.pop_front();
                    }
                }
                counters.inbox_dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(frame);
        }
        self.ready.notify_one();
    }

    /// Moves at most `max` frames, oldest first, into `out`; true when frames are left.
    pub fn take(&self, max: usize, out: &mut Vec<Box<Frame>>) -> bool {
        let mut q = self.frames.lock().unwrap_or_else(PoisonError::into_inner);
        let n = q.len().min(max);
        out.extend(q.drain(..n));
        !q.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::{MavHeader, MavlinkVersion};

    fn frame(seq: u8) -> Box<Frame> {
        frame_of(seq, 0)
    }

    fn frame_of(seq: u8, message_id: u32) -> Box<Frame> {
        Box::new(Frame {
            raw: Vec::new(),
            version: MavlinkVersion::V2,
            header: MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: seq,
            },
            message_id,
            message: None,
        })
    }

    #[test]
    fn a_flood_of_one_message_evicts_only_its_own() {
        let c = LinkCounters::default();
        let inbox = Inbox::new(Arc::new(Notify::new()));
        inbox.push(frame_of(0, 32), &c);
        for i in 0..2 * INBOX_CAPACITY {
            inbox.push(frame_of(i as u8, 2), &c);
        }
        let mut out = Vec::new();
        inbox.take(1, &mut out);
        assert_eq!(
            out[0].message_id, 32,
            "the other message survives the flood"
        );
    }

    #[test]
    fn a_full_inbox_drops_its_oldest() {
        let c = LinkCounters::default();
        let inbox = Inbox::new(Arc::new(Notify::new()));
        for i in 0..INBOX_CAPACITY + 3 {
            inbox.push(frame(i as u8), &c);
        }
        assert_eq!(LinkCounters::get(&c.inbox_dropped), 3);
        let mut out = Vec::new();
        assert!(inbox.take(10, &mut out));
        assert_eq!(out[0].header.sequence, 3);
        out.clear();
        assert!(!inbox.take(INBOX_CAPACITY, &mut out));
        assert_eq!(out.len(), INBOX_CAPACITY - 10);
    }
}
