//! The floor: a UDP ping-pong between two sockets on 127.0.0.1 (blocking std sockets, the
//! echo on a thread of its own), timed on the monotonic clock.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use super::stats::{spread, Spread};

/// Round trips (us) of `count` pings of a MAVLink-sized datagram.
pub fn loopback_rtt(count: usize) -> std::io::Result<Spread> {
    let echo = UdpSocket::bind("127.0.0.1:0")?;
    let ping = UdpSocket::bind("127.0.0.1:0")?;
    ping.connect(echo.local_addr()?)?;
    ping.set_read_timeout(Some(Duration::from_secs(1)))?;
    echo.set_read_timeout(Some(Duration::from_secs(1)))?;
    let echoer = std::thread::spawn(move || {
        let mut buf = [0u8; 512];
        for _ in 0..count {
            match echo.recv_from(&mut buf) {
                Ok((n, peer)) => {
                    if echo.send_to(&buf[..n], peer).is_err() {
                        return;
                    }
                }
                Err(_) => return,
            }
        }
    });
    let frame = [0x5Au8; 48];
    let mut buf = [0u8; 512];
    let mut rtts = Vec::with_capacity(count);
    for _ in 0..count {
        let t0 = Instant::now();
        ping.send(&frame)?;
        ping.recv(&mut buf)?;
        rtts.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let _ = echoer.join();
    spread(rtts).ok_or_else(|| std::io::Error::other("no round trip measured"))
}
