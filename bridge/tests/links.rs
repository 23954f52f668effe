//! The link type over real sockets on 127.0.0.1: TCP client reconnect, TCP server with
//! several clients, UDP in answering every peer, v1 and v2 received, malformed bytes
//! skipped and counted. Every wait bounded.

use std::sync::Arc;
use std::time::Duration;

use bridge::link::codec::encode;
use bridge::link::{Endpoint, Inbox, Link, LinkEvent, Policy};
use mavlink::dialects::ardupilotmega::{MavMessage, HEARTBEAT_DATA};
use mavlink::{MavHeader, MavlinkVersion};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{mpsc, watch, Notify};
use tokio::time::timeout;

const T: Duration = Duration::from_secs(5);

fn frame(sys: u32, version: MavlinkVersion) -> Vec<u8> {
    let header = MavHeader {
        system_id: sys,
        component_id: 1,
        sequence: 0,
    };
    encode(
        version,
        header,
        &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
    )
    .unwrap()
}

/// What a link hands the service: its connection events and its inbox.
struct Rx {
    events: mpsc::Receiver<LinkEvent>,
    inbox: Arc<Inbox>,
    ready: Arc<Notify>,
}

/// Starts a link on `url` that admits every system.
fn spawn(url: &str, stop: watch::Receiver<bool>) -> (Link, Rx) {
    let (tx, events) = mpsc::channel(64);
    let ready = Arc::new(Notify::new());
    let inbox = Arc::new(Inbox::new(ready.clone()));
    let link = Link::spawn(
        0,
        url.parse().unwrap(),
        Policy::default(),
        inbox.clone(),
        tx,
        stop,
        None,
    );
    (
        link,
        Rx {
            events,
            inbox,
            ready,
        },
    )
}

async fn next_frame(rx: &mut Rx) -> bridge::link::Frame {
    frame_within(rx, T).await.expect("frame in time")
}

async fn wait_connected(rx: &mut Rx) {
    loop {
        if let LinkEvent::Connected { .. } = timeout(T, rx.events.recv())
            .await
            .expect("in time")
            .expect("open")
        {
            return;
        }
    }
}

async fn frame_within(rx: &mut Rx, d: Duration) -> Option<bridge::link::Frame> {
    timeout(d, async {
        loop {
            let mut got = Vec::new();
            rx.inbox.take(1, &mut got);
            if let Some(f) = got.pop() {
                return *f;
            }
            rx.ready.notified().await;
        }
    })
    .await
    .ok()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[tokio::test]
async fn tcpout_reconnects_and_reads_v1_v2_through_garbage() {
    let server = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = server.local_addr().unwrap().port();
    let (_stop, stop_rx) = watch::channel(false);
    let (link, mut rx) = spawn(&format!("tcpout://127.0.0.1:{port}"), stop_rx);
    let (mut s, _) = timeout(T, server.accept()).await.unwrap().unwrap();
    wait_connected(&mut rx).await;
    let mut bytes = vec![0x00, 0xFE, 0x05, 0x13, 0x37];
    bytes.extend(frame(3, MavlinkVersion::V1));
    bytes.extend([0xAA; 20]);
    bytes.extend(frame(4, MavlinkVersion::V2));
    s.write_all(&bytes).await.unwrap();
    let a = next_frame(&mut rx).await;
    let b = next_frame(&mut rx).await;
    assert_eq!((a.header.system_id, a.version), (3, MavlinkVersion::V1));
    assert_eq!((b.header.system_id, b.version), (4, MavlinkVersion::V2));
    assert!(
        link.counters
            .malformed
            .load(std::sync::atomic::Ordering::Relaxed)
            > 0
    );
    // Outbound reaches the server.
    assert!(link.send(Arc::new(frame(255, MavlinkVersion::V2))));
    let mut buf = vec![0u8; 64];
    let n = timeout(T, s.read(&mut buf)).await.unwrap().unwrap();
    assert!(n > 0 && buf[0] == 0xFD);
    // The server drops us: the link reconnects by itself.
    drop(s);
    let (mut s2, _) = timeout(T, server.accept())
        .await
        .expect("reconnected")
        .unwrap();
    s2.write_all(&frame(5, MavlinkVersion::V2)).await.unwrap();
    assert_eq!(next_frame(&mut rx).await.header.system_id, 5);
}

#[tokio::test]
async fn tcpin_serves_several_clients() {
    let port = free_port();
    let (_stop, stop_rx) = watch::channel(false);
    let ep: Endpoint = format!("tcpin://127.0.0.1:{port}").parse().unwrap();
    let (link, mut rx) = spawn(&ep.to_string(), stop_rx);
    let connect = || async {
        for _ in 0..50 {
            if let Ok(s) = TcpStream::connect(("127.0.0.1", port)).await {
                return s;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        panic!("cannot connect");
    };
    let mut c1 = connect().await;
    let mut c2 = connect().await;
    wait_connected(&mut rx).await;
    c1.write_all(&frame(10, MavlinkVersion::V2)).await.unwrap();
    c2.write_all(&frame(11, MavlinkVersion::V1)).await.unwrap();
    let mut got = [
        next_frame(&mut rx).await.header.system_id,
        next_frame(&mut rx).await.header.system_id,
    ];
    got.sort();
    assert_eq!(got, [10, 11]);
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert!(link.send(Arc::new(frame(255, MavlinkVersion::V2))));
    for c in [&mut c1, &mut c2] {
        let mut buf = vec![0u8; 64];
        let n = timeout(T, c.read(&mut buf)).await.unwrap().unwrap();
        assert!(n > 0 && buf[0] == 0xFD, "each client gets the frame");
    }
}

#[tokio::test]
async fn udpin_answers_every_peer() {
    let port = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let (_stop, stop_rx) = watch::channel(false);
    let (link, mut rx) = spawn(&format!("udpin://127.0.0.1:{port}"), stop_rx);
    let a = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let b = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    // The server may not be bound yet: resend until heard.
    for (sock, sys) in [(&a, 20u32), (&b, 21u32)] {
        let mut heard = false;
        for _ in 0..50 {
            sock.send_to(&frame(sys, MavlinkVersion::V2), ("127.0.0.1", port))
                .await
                .unwrap();
            if let Some(frame) = frame_within(&mut rx, Duration::from_millis(100)).await {
                assert_eq!(frame.header.system_id, sys);
                heard = true;
                break;
            }
        }
        assert!(heard, "udp peer {sys} not heard");
    }
    assert!(link.send(Arc::new(frame(255, MavlinkVersion::V2))));
    for s in [&a, &b] {
        let mut buf = vec![0u8; 300];
        let (n, _) = timeout(T, s.recv_from(&mut buf)).await.unwrap().unwrap();
        assert!(n > 0 && buf[0] == 0xFD);
    }
}
