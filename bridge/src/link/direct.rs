//! Writing a link's frames on the sender's own task: the write side of a connected TCP
//! stream (`tcpout`) or UDP socket (`udpout`), shared by the link's task and
//! [`super::Link::send`].
//!
//! A frame handed to the link's task through its queue waits for that task to be woken and
//! scheduled: one cross-task wake-up per vehicle and control tick, most of the time from
//! the tick to the command on the socket (docs/performance.md, "Writing on the mission
//! task"). A non-blocking write from the sender puts the frame on the socket before `send`
//! returns. The socket's buffer is rarely full (a tick sends a few hundred bytes); when it
//! is, or a partial write leaves a frame's tail, the frames wait here in order and the link
//! task writes them once the socket is writable. Every write, the sender's and the task's,
//! is made under the one mutex, so frames never interleave on a stream and leave in the
//! order they were sent. The mutex is held only for non-blocking system calls.
//!
//! Servers (`tcpin`, `udpin`) answer several peers and keep their task's queue, as does a
//! serial port.

use std::collections::VecDeque;
use std::io;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use tokio::net::tcp::OwnedWriteHalf;
use tokio::net::UdpSocket;
use tokio::sync::Notify;

use super::{LinkCounters, WriteHook, OUTBOUND_CAPACITY};

/// The write side of a connected socket.
#[derive(Debug, Clone)]
pub enum Socket {
    Tcp(Arc<OwnedWriteHalf>),
    Udp {
        socket: Arc<UdpSocket>,
        target: SocketAddr,
    },
}

impl Socket {
    /// One non-blocking write: the bytes taken (a datagram is taken whole or not at all).
    fn try_write(&self, bytes: &[u8]) -> io::Result<usize> {
        match self {
            Self::Tcp(w) => w.try_write(bytes),
            Self::Udp { socket, target } => socket.try_send_to(bytes, *target),
        }
    }

    async fn writable(&self) -> io::Result<()> {
        match self {
            Self::Tcp(w) => w.writable().await,
            Self::Udp { socket, .. } => socket.writable().await,
        }
    }
}

/// What became of a frame given to [`Direct::write`].
#[derive(Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Wholly on the socket.
    Written,
    /// Waiting for the socket, behind the frames before it; the link task writes it.
    Queued,
    /// Dropped and counted: the wait is full, or the socket failed (the link task sees the
    /// failure on its side too and reconnects).
    Dropped,
    /// No socket attached (not connected, or a link type that writes on its task).
    Detached(Arc<Vec<u8>>),
}

#[derive(Debug)]
struct Attached {
    socket: Socket,
    /// Frames not yet wholly written, oldest first.
    pending: VecDeque<Arc<Vec<u8>>>,
    /// Bytes of the oldest pending frame already on the socket.
    head: usize,
}

/// A link's shared write side.
#[derive(Debug)]
pub struct Direct {
    link: usize,
    state: Mutex<Option<Attached>>,
    /// Tells the link task that frames wait for the socket.
    waiting: Notify,
    counters: Arc<LinkCounters>,
    /// Told of every write (`bridge bench`); none otherwise.
    writes: Option<Arc<dyn WriteHook>>,
}

impl Direct {
    pub fn new(
        link: usize,
        counters: Arc<LinkCounters>,
        writes: Option<Arc<dyn WriteHook>>,
    ) -> Self {
        Self {
            link,
            state: Mutex::new(None),
            waiting: Notify::new(),
            counters,
            writes,
        }
    }

    fn lock(&self) -> MutexGuard<'_, Option<Attached>> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// From now on frames are written to `socket`.
    pub fn attach(&self, socket: Socket) {
        *self.lock() = Some(Attached {
            socket,
            pending: VecDeque::new(),
            head: 0,
        });
    }

    /// No more direct writes; the frames still waiting are dropped and counted.
    pub fn detach(&self) {
        if let Some(a) = self.lock().take() {
            self.counters
                .dropped_out
                .fetch_add(a.pending.len() as u64, Ordering::Relaxed);
        }
    }

    /// Writes `frame` now if the socket takes it and nothing waits before it, else queues
    /// it behind the others.
    pub fn write(&self, frame: Arc<Vec<u8>>) -> Outcome {
        let mut guard = self.lock();
        let Some(a) = guard.as_mut() else {
            return Outcome::Detached(frame);
        };
        if !a.pending.is_empty() {
            if a.pending.len() >= OUTBOUND_CAPACITY {
                self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                return Outcome::Dropped;
            }
            a.pending.push_back(frame);
            return Outcome::Queued;
        }
        // The bytes of the frame the socket took: all (written), some or none (it waits).
        let head = match a.socket.try_write(&frame) {
            Ok(n) if n == frame.len() => {
                drop(guard);
                self.written(&frame);
                return Outcome::Written;
            }
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => 0,
            Err(e) => {
                drop(guard);
                tracing::debug!(link = self.link, error = %e, "direct write failed");
                self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                return Outcome::Dropped;
            }
        };
        a.head = head;
        a.pending.push_back(frame);
        drop(guard);
        self.waiting.notify_one();
        Outcome::Queued
    }

    /// Completes until frames wait for the socket (for the link task's `select!`).
    pub async fn frames_waiting(&self) {
        self.waiting.notified().await
    }

    /// Writes the waiting frames as the socket takes them; returns when none is left (or
    /// none is attached), or with a stream's error.
    pub async fn flush(&self) -> io::Result<()> {
        loop {
            let socket = match self.lock().as_ref() {
                Some(a) if !a.pending.is_empty() => a.socket.clone(),
                _ => return Ok(()),
            };
            socket.writable().await?;
            let mut done = Vec::new();
            {
                let mut guard = self.lock();
                let Some(a) = guard.as_mut() else {
                    return Ok(());
                };
                while let Some(front) = a.pending.front() {
                    match a.socket.try_write(&front[a.head..]) {
                        Ok(n) if a.head + n == front.len() => {
                            a.head = 0;
                            if let Some(f) = a.pending.pop_front() {
                                done.push(f);
                            }
                        }
                        Ok(n) => a.head += n,
                        Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                        // A datagram refused is that frame's loss; a stream's error ends
                        // the session.
                        Err(e) if matches!(a.socket, Socket::Udp { .. }) => {
                            tracing::debug!(link = self.link, error = %e, "datagram not sent");
                            a.head = 0;
                            a.pending.pop_front();
                            self.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(e) => return Err(e),
                    }
                }
            }
            for f in &done {
                self.written(f);
            }
        }
    }

    fn written(&self, frame: &[u8]) {
        if let Some(w) = &self.writes {
            w.written(self.link, frame);
        }
        self.counters.frames_out.fetch_add(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::AsyncReadExt;
    use tokio::net::{TcpListener, TcpStream};

    fn frame(n: usize, fill: u8) -> Arc<Vec<u8>> {
        Arc::new(vec![fill; n])
    }

    #[tokio::test]
    async fn detached_frames_come_back_to_the_caller() {
        let d = Direct::new(0, Arc::default(), None);
        let f = frame(10, 1);
        assert_eq!(d.write(f.clone()), Outcome::Detached(f));
    }

    #[tokio::test]
    async fn a_full_socket_keeps_the_frames_in_order_and_the_task_writes_them() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let client = TcpStream::connect(addr).await.unwrap();
        let (mut server, _) = listener.accept().await.unwrap();
        let (_rd, wr) = client.into_split();
        let counters = Arc::new(LinkCounters::default());
        let d = Direct::new(0, counters.clone(), None);
        d.attach(Socket::Tcp(Arc::new(wr)));
        // Nobody reads yet: the kernel's buffers fill and frames start waiting.
        let mut sent = 0usize;
        let mut outcomes = (0, 0, 0);
        for i in 0..OUTBOUND_CAPACITY * 100 {
            match d.write(frame(1000, (i % 251) as u8)) {
                Outcome::Written => outcomes.0 += 1,
                Outcome::Queued => outcomes.1 += 1,
                Outcome::Dropped => break,
                Outcome::Detached(_) => panic!("attached"),
            }
            sent += 1;
        }
        assert!(outcomes.0 > 0, "{outcomes:?}");
        assert_eq!(outcomes.1, OUTBOUND_CAPACITY, "{outcomes:?}");
        assert_eq!(LinkCounters::get(&counters.dropped_out), 1);
        // The task's flush and a reader together: every byte arrives, frames in order.
        let reader = tokio::spawn(async move {
            let mut got = vec![0u8; sent * 1000];
            server.read_exact(&mut got).await.map(|_| got)
        });
        tokio::time::timeout(std::time::Duration::from_secs(10), d.flush())
            .await
            .expect("flush within 10 s")
            .unwrap();
        let got = tokio::time::timeout(std::time::Duration::from_secs(10), reader)
            .await
            .expect("read within 10 s")
            .unwrap()
            .unwrap();
        for (i, chunk) in got.chunks(1000).enumerate() {
            assert!(
                chunk.iter().all(|&b| b == (i % 251) as u8),
                "frame {i} torn"
            );
        }
        assert_eq!(LinkCounters::get(&counters.frames_out), sent as u64);
        // Nothing waits any more: the next frame goes straight out.
        assert_eq!(d.write(frame(10, 7)), Outcome::Written);
        d.detach();
        assert!(matches!(d.write(frame(10, 7)), Outcome::Detached(_)));
    }

    #[tokio::test]
    async fn udp_frames_go_out_before_write_returns() {
        let rx = UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let tx = Arc::new(UdpSocket::bind("127.0.0.1:0").await.unwrap());
        tx.writable().await.unwrap();
        let d = Direct::new(3, Arc::default(), None);
        d.attach(Socket::Udp {
            socket: tx,
            target: rx.local_addr().unwrap(),
        });
        assert_eq!(d.write(frame(20, 5)), Outcome::Written);
        let mut buf = [0u8; 64];
        let n = tokio::time::timeout(std::time::Duration::from_secs(5), rx.recv(&mut buf))
            .await
            .expect("a datagram within 5 s")
            .unwrap();
        assert_eq!(&buf[..n], &[5u8; 20][..]);
    }
}
