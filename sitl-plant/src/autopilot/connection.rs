//! One client connection of a vehicle, on tokio: what it hands to the simulation task
//! ([`Inbound`]), its view of the vehicle's link ([`Link`]: the impairment queues, the
//! framing, the signer), and the tasks serving it.
//!
//! * [`accept_loop`]: a vehicle's TCP listener, one [`serve_client`] task per connection.
//! * [`serve_client`]: a TCP client's frames both ways, encoded in the version it speaks.
//! * [`udp_loop`]: the optional UDP output, one more client on one socket.
//!
//! Every connection runs its frames through the vehicle's link impairment
//! ([`super::impair`]): one [`Impairer`] per direction, the settings read from the vehicle's
//! `watch` channel for every frame, so a change applies at once.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{broadcast, mpsc, watch};

use super::impair::{self, Corruptible, Impairer, LinkControl, LinkState};
use super::link::{decode_datagram, encode, FrameReader, PeerVersion};
use super::outbox::{ClientId, Dest};
use super::plant::Outgoing;
use ardupilot::signing::{Signer, SigningKey, Verifier};

/// A client whose socket does not take a frame within this time is dropped.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);

/// A message from one client of a vehicle, for the simulation task.
#[derive(Clone)]
pub(super) struct Inbound {
    pub(super) vehicle: usize,
    pub(super) client: ClientId,
    pub(super) header: MavHeader,
    pub(super) msg: MavMessage,
}

impl Corruptible for Inbound {
    /// The autopilot's parser drops a frame whose CRC fails.
    fn corrupted(self, _rng: &mut rand_chacha::ChaCha8Rng) -> Option<Self> {
        None
    }
}

/// One connection's view of its vehicle's link: the settings, a queue per direction, and
/// what frames the vehicle's messages on it (its system id, its next sequence number, its
/// signer).
pub(super) struct Link {
    state: watch::Receiver<LinkState>,
    up: Impairer<Inbound>,
    down: Impairer<Vec<u8>>,
    sysid: u8,
    seq: u8,
    signer: Option<Signer>,
    buf: Vec<u8>,
}

impl Link {
    /// A link of vehicle `v`'s system `sysid` whose queues draw from `up` and `down`, signing
    /// with `signing` when given (ArduPilot signs with the channel's number as link id; a
    /// client is one channel).
    pub(super) fn new(
        state: watch::Receiver<LinkState>,
        up: Impairer<Inbound>,
        down: Impairer<Vec<u8>>,
        sysid: u8,
        signing: Option<SigningKey>,
    ) -> Self {
        Self {
            state,
            up,
            down,
            sysid,
            seq: 0,
            signer: signing.map(|k| Signer::new(k, 0)),
            buf: Vec::with_capacity(300),
        }
    }

    /// Frames `msg` as the vehicle's next frame in `version` (MAVLink 2 and signed when the
    /// link signs) and queues it on the downlink as the impairment has it; a message that
    /// cannot be encoded is skipped.
    fn send_down(&mut self, version: mavlink::MavlinkVersion, msg: &MavMessage) {
        if encode(
            version,
            self.sysid,
            self.seq,
            msg,
            self.signer.as_mut(),
            &mut self.buf,
        )
        .is_err()
        {
            return;
        }
        self.seq = self.seq.wrapping_add(1);
        let state = self.state.borrow().downlink;
        self.down
            .offer(tokio::time::Instant::now(), &state, self.buf.clone());
    }

    /// Hands the uplink frames due at `now` to the simulation task; false once it is gone.
    async fn deliver_up(
        &mut self,
        now: tokio::time::Instant,
        inbound: &mpsc::Sender<Inbound>,
    ) -> bool {
        while let Some(m) = self.up.pop_due(now) {
            if inbound.send(m).await.is_err() {
                return false;
            }
        }
        true
    }

    fn next_due(&self) -> Option<tokio::time::Instant> {
        match (self.up.next_due(), self.down.next_due()) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) async fn accept_loop(
    listener: TcpListener,
    vehicle: usize,
    sysid: u8,
    links: Arc<LinkControl>,
    signing: Option<SigningKey>,
    inbound: mpsc::Sender<Inbound>,
    outbound: broadcast::Sender<Arc<Outgoing>>,
    ids: Arc<AtomicU64>,
    mut shutdown: watch::Receiver<bool>,
) {
    let mut ordinal = 0u64;
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            accepted = listener.accept() => {
                match accepted {
                    Ok((stream, peer)) => {
                        let _ = stream.set_nodelay(true);
                        let client = ids.fetch_add(1, Ordering::Relaxed);
                        tracing::debug!(vehicle, client, %peer, "client connected");
                        let Some(state) = links.subscribe(vehicle) else { break };
                        let link = Link::new(
                            state,
                            Impairer::new(links.rng(vehicle, false, ordinal)),
                            Impairer::new(links.rng(vehicle, true, ordinal)),
                            sysid,
                            signing.clone(),
                        );
                        ordinal += 1;
                        tokio::spawn(serve_client(
                            stream,
                            vehicle,
                            signing.clone(),
                            client,
                            link,
                            inbound.clone(),
                            outbound.subscribe(),
                            shutdown.clone(),
                        ));
                    }
                    Err(e) => {
                        tracing::warn!(vehicle, error = %e, "accept failed");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                    }
                }
            }
        }
    }
}

fn wanted(o: &Outgoing, client: ClientId) -> bool {
    match o.dest {
        Dest::All => true,
        Dest::Client(c) => c == client,
    }
}

#[allow(clippy::too_many_arguments)]
async fn serve_client(
    stream: TcpStream,
    vehicle: usize,
    signing: Option<SigningKey>,
    client: ClientId,
    mut link: Link,
    inbound: mpsc::Sender<Inbound>,
    mut rx: broadcast::Receiver<Arc<Outgoing>>,
    mut shutdown: watch::Receiver<bool>,
) {
    let (rd, mut wr) = stream.into_split();
    let mut reader = FrameReader::new(rd, signing.map(Verifier::new));
    let mut version = PeerVersion::default();
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            received = reader.next() => {
                match received {
                    Ok(r) => {
                        version.observe(r.version);
                        let m = Inbound { vehicle, client, header: r.header, msg: r.message };
                        let now = tokio::time::Instant::now();
                        let state = link.state.borrow().uplink;
                        link.up.offer(now, &state, m);
                    }
                    Err(e) => {
                        tracing::debug!(vehicle, client, error = %e, refused = reader.refused, "client gone");
                        break;
                    }
                }
            }
            _ = impair::until(link.next_due()) => {}
            msg = rx.recv() => {
                let o = match msg {
                    Ok(o) => o,
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        tracing::debug!(vehicle, client, skipped = n, "client lagging");
                        continue;
                    }
                    Err(broadcast::error::RecvError::Closed) => break,
                };
                if wanted(&o, client) {
                    link.send_down(version.reply_version(), &o.msg);
                }
            }
        }
        // What is due now, both ways.
        let now = tokio::time::Instant::now();
        if !link.deliver_up(now, &inbound).await {
            return;
        }
        while let Some(frame) = link.down.pop_due(now) {
            match tokio::time::timeout(WRITE_TIMEOUT, wr.write_all(&frame)).await {
                Ok(Ok(())) => {}
                _ => return,
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) async fn udp_loop(
    socket: UdpSocket,
    dest: SocketAddr,
    vehicle: usize,
    signing: Option<SigningKey>,
    client: ClientId,
    mut link: Link,
    inbound: mpsc::Sender<Inbound>,
    mut rx: broadcast::Receiver<Arc<Outgoing>>,
    mut shutdown: watch::Receiver<bool>,
) {
    let mut verifier = signing.map(Verifier::new);
    let mut datagram = vec![0u8; 65536];
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            got = socket.recv_from(&mut datagram) => {
                let Ok((len, _peer)) = got else { continue };
                let now = tokio::time::Instant::now();
                let state = link.state.borrow().uplink;
                for r in decode_datagram(&datagram[..len], verifier.as_mut()) {
                    let m = Inbound { vehicle, client, header: r.header, msg: r.message };
                    link.up.offer(now, &state, m);
                }
            }
            _ = impair::until(link.next_due()) => {}
            msg = rx.recv() => {
                let o = match msg {
                    Ok(o) => o,
                    Err(broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(broadcast::error::RecvError::Closed) => break,
                };
                if wanted(&o, client) {
                    link.send_down(mavlink::MavlinkVersion::V2, &o.msg);
                }
            }
        }
        let now = tokio::time::Instant::now();
        if !link.deliver_up(now, &inbound).await {
            return;
        }
        while let Some(frame) = link.down.pop_due(now) {
            // Nobody listening on the UDP port is not an error worth stopping for.
            let _ = socket.send_to(&frame, dest).await;
        }
    }
}
