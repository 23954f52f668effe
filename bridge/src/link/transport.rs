//! The socket loops behind [`super::Link`]: TCP client with reconnect and exponential
//! back-off, TCP server with any number of clients, UDP in (answers every peer heard from),
//! UDP out, serial (reopened with back-off). Every loop ends when the service shuts down.
//!
//! A TCP client and UDP out attach their socket to the link's [`Direct`] while connected:
//! the senders write on it themselves and the loop only writes what had to wait.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;

use super::codec::Decoder;
use super::direct::Socket;
use super::{Admission, Direct, Endpoint, Inbox, LinkCounters, LinkEvent, WriteHook};

/// First back-off after a failed connect; doubles up to [`BACKOFF_MAX`].
pub const BACKOFF_MIN: Duration = Duration::from_millis(100);
pub const BACKOFF_MAX: Duration = Duration::from_secs(5);
/// A session at least this long resets the back-off.
const SESSION_RESETS_BACKOFF: Duration = Duration::from_secs(2);
const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// A UDP peer not heard from for this long gets no more frames.
const UDP_PEER_EXPIRY: Duration = Duration::from_secs(30);
/// The receive buffer asked for a UDP link's socket (the kernel caps it at
/// `net.core.rmem_max`). The default (about 208 KiB, some 270 small datagrams) overflows
/// when the link task waits for a CPU for a few milliseconds at tens of thousands of frames
/// a second; 4 MiB holds about 5,000 of them.
const UDP_RECV_BUFFER: usize = 4 << 20;
/// Datagrams a UDP link takes from its socket before it gives the thread back: one wake-up
/// and one yield per batch, not per frame.
const UDP_BATCH: usize = 64;

/// What every loop needs.
pub struct Ctx {
    pub id: usize,
    pub events: mpsc::Sender<LinkEvent>,
    /// Shared by the sessions of a server link, so a stream's signing timestamps hold
    /// across its clients.
    pub admission: Arc<Mutex<Admission>>,
    pub inbox: Arc<Inbox>,
    pub counters: Arc<LinkCounters>,
    pub shutdown: watch::Receiver<bool>,
    /// Told of every frame whose write returned (`bridge bench`; none otherwise).
    pub writes: Option<Arc<dyn WriteHook>>,
    /// The write side shared with the senders (client links only attach to it).
    pub direct: Arc<Direct>,
}

impl Ctx {
    fn stopping(&self) -> bool {
        *self.shutdown.borrow()
    }

    async fn set_connected(&self, up: bool, reason: &str) {
        let was = self.counters.connected.swap(up, Ordering::Relaxed);
        if was == up {
            return;
        }
        let ev = if up {
            self.counters.connects.fetch_add(1, Ordering::Relaxed);
            LinkEvent::Connected { link: self.id }
        } else {
            LinkEvent::Disconnected {
                link: self.id,
                reason: reason.to_string(),
            }
        };
        let _ = self.events.send(ev).await;
    }

    /// Decodes what `decoder` holds and queues the admitted frames, then gives the thread
    /// back; false when the service is gone.
    async fn forward(&self, decoder: &mut Decoder) -> bool {
        let alive = self.admit(decoder);
        // A flood must not keep this task on the thread the service needs.
        tokio::task::yield_now().await;
        alive
    }

    /// Decodes what `decoder` holds and queues the admitted frames; false when the service
    /// is gone.
    fn admit(&self, decoder: &mut Decoder) -> bool {
        if self.events.is_closed() {
            return false;
        }
        let before = decoder.stats;
        {
            let mut admission = self
                .admission
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            while let Some(frame) = decoder.next_frame() {
                self.counters.frames_in.fetch_add(1, Ordering::Relaxed);
                if admission.check(self.id, &frame, &self.counters).is_ok() {
                    self.inbox.push(Box::new(frame), &self.counters);
                }
            }
        }
        let s = decoder.stats;
        let oversize = s.oversize - before.oversize;
        let bad = (s.skipped_bytes - before.skipped_bytes)
            + (s.bad_crc - before.bad_crc)
            + (s.undecodable - before.undecodable)
            + oversize;
        if bad > 0 {
            self.counters.malformed.fetch_add(bad, Ordering::Relaxed);
        }
        if oversize > 0 {
            self.counters
                .oversize
                .fetch_add(oversize, Ordering::Relaxed);
        }
        true
    }
}

/// Runs the link of `endpoint` until shutdown.
pub async fn run(endpoint: Endpoint, rx: mpsc::Receiver<Arc<Vec<u8>>>, mut ctx: Ctx) {
    let r = match &endpoint {
        Endpoint::TcpOut { .. } => tcp_out(&endpoint, rx, &mut ctx).await,
        Endpoint::TcpIn { .. } => tcp_in(&endpoint, rx, &mut ctx).await,
        Endpoint::UdpIn { .. } => udp(&endpoint, true, rx, &mut ctx).await,
        Endpoint::UdpOut { .. } => udp(&endpoint, false, rx, &mut ctx).await,
        Endpoint::Serial { path, baud } => serial(path, *baud, rx, &mut ctx).await,
    };
    if let Err(e) = r {
        tracing::error!(link = ctx.id, %endpoint, error = %e, "link stopped");
    }
    ctx.set_connected(false, "link stopped").await;
}

fn next_backoff(b: Duration) -> Duration {
    (b * 2).min(BACKOFF_MAX)
}

/// Sleeps `d` unless shutdown comes first; false on shutdown.
async fn pause(d: Duration, shutdown: &mut watch::Receiver<bool>) -> bool {
    tokio::select! {
        _ = tokio::time::sleep(d) => !*shutdown.borrow(),
        _ = shutdown.changed() => false,
    }
}

/// What a session's read `n` means: its bytes decoded and forwarded (none: the session goes
/// on), or why the session ends.
async fn received(
    ctx: &Ctx,
    decoder: &mut Decoder,
    n: std::io::Result<usize>,
    buf: &[u8],
) -> Option<String> {
    match n {
        Ok(0) => Some("closed by peer".into()),
        Ok(n) => {
            ctx.counters.bytes_in.fetch_add(n as u64, Ordering::Relaxed);
            decoder.push(&buf[..n]);
            if ctx.forward(decoder).await {
                None
            } else {
                Some("service gone".into())
            }
        }
        Err(e) => Some(format!("read: {e}")),
    }
}

/// One connected byte stream: reads frames, writes what the service sends. Returns why it
/// ended.
async fn session<S: AsyncRead + AsyncWrite + Unpin>(
    stream: S,
    rx: &mut mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> String {
    let (mut rd, mut wr) = tokio::io::split(stream);
    let mut decoder = Decoder::new();
    let mut buf = vec![0u8; 4096];
    loop {
        tokio::select! {
            _ = ctx.shutdown.changed() => return "shutdown".into(),
            n = rd.read(&mut buf) => {
                if let Some(why) = received(ctx, &mut decoder, n, &buf).await {
                    return why;
                }
            }
            out = rx.recv() => match out {
                Some(bytes) => {
                    match tokio::time::timeout(WRITE_TIMEOUT, wr.write_all(&bytes)).await {
                        Ok(Ok(())) => {
                            if let Some(w) = &ctx.writes {
                                w.written(ctx.id, &bytes);
                            }
                            ctx.counters.frames_out.fetch_add(1, Ordering::Relaxed);
                        }
                        Ok(Err(e)) => return format!("write: {e}"),
                        Err(_) => return "write timed out".into(),
                    }
                }
                None => return "service gone".into(),
            },
        }
    }
}

/// A TCP client's session: as [`session`], with the write half attached to the link's
/// [`Direct`] (by the caller, before the link is reported connected, so no sender's frame
/// can pass one queued earlier); this loop writes only what waited for the socket, and
/// detaches it when the session ends.
async fn tcp_session(
    mut rd: tokio::net::tcp::OwnedReadHalf,
    rx: &mut mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> String {
    let direct = ctx.direct.clone();
    let mut decoder = Decoder::new();
    let mut buf = vec![0u8; 4096];
    let why = loop {
        tokio::select! {
            _ = ctx.shutdown.changed() => break "shutdown".to_string(),
            n = rd.read(&mut buf) => {
                if let Some(why) = received(ctx, &mut decoder, n, &buf).await {
                    break why;
                }
            }
            out = rx.recv() => match out {
                Some(bytes) => {
                    if let super::direct::Outcome::Detached(_) = direct.write(bytes) {
                        break "write side detached".into();
                    }
                }
                None => break "service gone".into(),
            },
            _ = direct.frames_waiting() => {
                match tokio::time::timeout(WRITE_TIMEOUT, direct.flush()).await {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => break format!("write: {e}"),
                    Err(_) => break "write timed out".into(),
                }
            }
        }
    };
    direct.detach();
    why
}

fn drain(rx: &mut mpsc::Receiver<Arc<Vec<u8>>>, counters: &LinkCounters) {
    while rx.try_recv().is_ok() {
        counters.dropped_out.fetch_add(1, Ordering::Relaxed);
    }
}

/// How failed connection attempts are reported: the first at WARN with its error (a
/// refused or unreachable endpoint is a configuration mistake the operator must see at
/// once), then again only when the error changes or every [`FAILURE_REPEAT`], with the count.
#[derive(Debug, Default)]
struct Failures {
    count: u64,
    last: Option<(String, Instant)>,
}

/// A failing endpoint is reported again at most this often.
const FAILURE_REPEAT: Duration = Duration::from_secs(30);

impl Failures {
    fn failed(&mut self, link: usize, endpoint: &dyn std::fmt::Display, error: &str) {
        self.count += 1;
        let repeat = match &self.last {
            None => true,
            Some((e, at)) => e != error || at.elapsed() >= FAILURE_REPEAT,
        };
        if repeat {
            tracing::warn!(link, %endpoint, %error, attempts = self.count, "cannot connect; retrying");
            self.last = Some((error.to_string(), Instant::now()));
        }
    }

    fn succeeded(&mut self) {
        *self = Self::default();
    }
}

async fn tcp_out(
    endpoint: &Endpoint,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> Result<(), String> {
    let addr = endpoint.address().ok_or("not a network endpoint")?;
    let mut backoff = BACKOFF_MIN;
    let mut failures = Failures::default();
    while !ctx.stopping() {
        let attempt = tokio::time::timeout(CONNECT_TIMEOUT, TcpStream::connect(&addr)).await;
        match attempt {
            Ok(Ok(stream)) => {
                let _ = stream.set_nodelay(true);
                drain(&mut rx, &ctx.counters);
                let (rd, wr) = stream.into_split();
                ctx.direct.attach(Socket::Tcp(Arc::new(wr)));
                ctx.set_connected(true, "").await;
                failures.succeeded();
                tracing::info!(link = ctx.id, %endpoint, "connected");
                let began = Instant::now();
                let why = tcp_session(rd, &mut rx, ctx).await;
                if ctx.stopping() {
                    tracing::debug!(link = ctx.id, %endpoint, reason = %why, "closed at shutdown");
                } else {
                    tracing::warn!(link = ctx.id, %endpoint, reason = %why, "disconnected");
                }
                ctx.set_connected(false, &why).await;
                // Only a session that lasted resets the back-off (a peer that accepts and
                // drops at once is retried ever more slowly).
                if began.elapsed() > SESSION_RESETS_BACKOFF {
                    backoff = BACKOFF_MIN;
                }
            }
            Ok(Err(e)) => failures.failed(ctx.id, endpoint, &e.to_string()),
            Err(_) => failures.failed(ctx.id, endpoint, "connection timed out"),
        }
        drain(&mut rx, &ctx.counters);
        if !pause(backoff, &mut ctx.shutdown).await {
            break;
        }
        backoff = next_backoff(backoff);
    }
    Ok(())
}

async fn tcp_in(
    endpoint: &Endpoint,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> Result<(), String> {
    let addr = endpoint.address().ok_or("not a network endpoint")?;
    let listener = TcpListener::bind(&addr)
        .await
        .map_err(|e| format!("bind {addr}: {e}"))?;
    let (fan, _) = broadcast::channel::<Arc<Vec<u8>>>(crate::link::OUTBOUND_CAPACITY);
    let clients = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    // A server is "connected" while it has at least one client.
    loop {
        tokio::select! {
            _ = ctx.shutdown.changed() => break,
            accepted = listener.accept() => {
                let Ok((stream, peer)) = accepted else { continue };
                let _ = stream.set_nodelay(true);
                tracing::info!(link = ctx.id, %peer, "client connected");
                clients.fetch_add(1, Ordering::Relaxed);
                ctx.set_connected(true, "").await;
                let mut client_rx = fan.subscribe();
                let (cr_tx, mut cr_rx) = mpsc::channel(crate::link::OUTBOUND_CAPACITY);
                let mut sub = Ctx {
                    id: ctx.id,
                    events: ctx.events.clone(),
                    admission: ctx.admission.clone(),
                    inbox: ctx.inbox.clone(),
                    counters: ctx.counters.clone(),
                    shutdown: ctx.shutdown.clone(),
                    writes: ctx.writes.clone(),
                    direct: ctx.direct.clone(),
                };
                let clients = clients.clone();
                tokio::spawn(async move {
                    // Bridge the broadcast into the session's mpsc.
                    let pump = tokio::spawn(async move {
                        loop {
                            match client_rx.recv().await {
                                Ok(b) => { if cr_tx.send(b).await.is_err() { break; } }
                                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                                Err(broadcast::error::RecvError::Closed) => break,
                            }
                        }
                    });
                    let why = session(stream, &mut cr_rx, &mut sub).await;
                    pump.abort();
                    tracing::info!(link = sub.id, %peer, reason = %why, "client gone");
                    if clients.fetch_sub(1, Ordering::Relaxed) == 1 {
                        sub.set_connected(false, &why).await;
                    }
                });
            }
            out = rx.recv() => match out {
                Some(bytes) => { let _ = fan.send(bytes); }
                None => break,
            },
        }
    }
    Ok(())
}

async fn udp(
    endpoint: &Endpoint,
    server: bool,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> Result<(), String> {
    let addr = endpoint.address().ok_or("not a network endpoint")?;
    let (socket, target) = if server {
        let s = UdpSocket::bind(&addr)
            .await
            .map_err(|e| format!("bind {addr}: {e}"))?;
        (s, None)
    } else {
        let target: SocketAddr = tokio::net::lookup_host(&addr)
            .await
            .map_err(|e| format!("resolve {addr}: {e}"))?
            .next()
            .ok_or_else(|| format!("resolve {addr}: no address"))?;
        let local: SocketAddr = if target.is_ipv4() {
            "0.0.0.0:0".parse().map_err(|_| "bad bind address")?
        } else {
            "[::]:0".parse().map_err(|_| "bad bind address")?
        };
        let s = UdpSocket::bind(local)
            .await
            .map_err(|e| format!("bind {local}: {e}"))?;
        (s, Some(target))
    };
    let socket = Arc::new(socket);
    if let Some(target) = target {
        // udpout can always send, and its senders write on the socket themselves.
        ctx.direct.attach(Socket::Udp {
            socket: socket.clone(),
            target,
        });
        ctx.set_connected(true, "").await;
    }
    if let Err(e) = socket2::SockRef::from(&socket).set_recv_buffer_size(UDP_RECV_BUFFER) {
        tracing::debug!(link = ctx.id, error = %e, "udp receive buffer left at its default");
    }
    let mut peers: HashMap<SocketAddr, Instant> = HashMap::new();
    let mut datagram = vec![0u8; 65536];
    let mut decoder = Decoder::new();
    loop {
        tokio::select! {
            _ = ctx.shutdown.changed() => break,
            got = socket.recv_from(&mut datagram) => {
                let mut next = got.ok();
                let mut taken = 0;
                while let Some((n, peer)) = next {
                    ctx.counters.bytes_in.fetch_add(n as u64, Ordering::Relaxed);
                    if server && peers.insert(peer, Instant::now()).is_none() {
                        tracing::info!(link = ctx.id, %peer, "udp peer");
                        ctx.set_connected(true, "").await;
                    }
                    // Each datagram on its own: a frame does not continue in the next.
                    decoder.push(&datagram[..n]);
                    if !ctx.admit(&mut decoder) {
                        return Ok(());
                    }
                    // Bytes left over are an incomplete frame: malformed in a datagram.
                    let left = decoder.discard_pending();
                    if left > 0 {
                        ctx.counters.malformed.fetch_add(left as u64, Ordering::Relaxed);
                    }
                    taken += 1;
                    next = if taken < UDP_BATCH {
                        socket.try_recv_from(&mut datagram).ok()
                    } else {
                        None
                    };
                }
                tokio::task::yield_now().await;
            }
            _ = ctx.direct.frames_waiting() => {
                // A datagram that fails is dropped by the flush; only the wait can fail here.
                if let Err(e) = ctx.direct.flush().await {
                    tracing::debug!(link = ctx.id, error = %e, "udp socket not writable");
                }
            }
            out = rx.recv() => {
                let Some(bytes) = out else { break };
                if target.is_some() {
                    // Written (or dropped, and counted) through the shared write side.
                    ctx.direct.write(bytes);
                    continue;
                }
                let now = Instant::now();
                peers.retain(|_, seen| now.duration_since(*seen) < UDP_PEER_EXPIRY);
                let mut sent = false;
                for p in peers.keys() {
                    sent |= socket.send_to(&bytes, p).await.is_ok();
                }
                if sent {
                    if let Some(w) = &ctx.writes {
                        w.written(ctx.id, &bytes);
                    }
                    ctx.counters.frames_out.fetch_add(1, Ordering::Relaxed);
                } else {
                    ctx.counters.dropped_out.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
    ctx.direct.detach();
    Ok(())
}

async fn serial(
    path: &str,
    baud: u32,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    ctx: &mut Ctx,
) -> Result<(), String> {
    use tokio_serial::SerialPortBuilderExt;
    let mut backoff = BACKOFF_MIN;
    let mut failures = Failures::default();
    while !ctx.stopping() {
        match tokio_serial::new(path, baud).open_native_async() {
            Ok(port) => {
                drain(&mut rx, &ctx.counters);
                ctx.set_connected(true, "").await;
                failures.succeeded();
                tracing::info!(link = ctx.id, path, baud, "serial port open");
                let began = Instant::now();
                let why = session(port, &mut rx, ctx).await;
                if ctx.stopping() {
                    tracing::debug!(link = ctx.id, path, reason = %why, "closed at shutdown");
                } else {
                    tracing::warn!(link = ctx.id, path, reason = %why, "serial port closed");
                }
                ctx.set_connected(false, &why).await;
                if began.elapsed() > SESSION_RESETS_BACKOFF {
                    backoff = BACKOFF_MIN;
                }
            }
            Err(e) => failures.failed(ctx.id, &path, &e.to_string()),
        }
        drain(&mut rx, &ctx.counters);
        if !pause(backoff, &mut ctx.shutdown).await {
            break;
        }
        backoff = next_backoff(backoff);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_to_the_cap() {
        let mut b = BACKOFF_MIN;
        let mut seen = vec![b];
        for _ in 0..10 {
            b = next_backoff(b);
            seen.push(b);
        }
        assert_eq!(seen[1], Duration::from_millis(200));
        assert_eq!(*seen.last().unwrap(), BACKOFF_MAX);
    }
}
