//! Ingest on one link: a sender on 127.0.0.1 blasts valid MAVLink2 LOCAL_POSITION_NED frames
//! (one per datagram, from the link's vehicle, sequence numbers in order) at stepped rates
//! into the bridge's `udpin` link; per step, the frames sent against the frames the
//! registry ingested (the probe's count), and how many of the lost the kernel dropped from
//! the socket's receive buffer (`drops` of /proc/net/udp for the bridge's port).

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, LOCAL_POSITION_NED_DATA};
use mavlink::{MavHeader, MavlinkVersion};
use serde::Serialize;

use super::probe::{self, Probed};
use crate::config::{Config, VehicleConfig};
use crate::link::{codec, Endpoint};
use crate::model::VehicleKind;
use crate::service;

/// The vehicle the frames come from.
const SYSID: u8 = 1;
/// After a step, how long the ingest count must stand still to be final, and the most the
/// bench waits for it.
const SETTLE: Duration = Duration::from_millis(200);
const SETTLE_MAX: Duration = Duration::from_secs(3);

/// One step.
#[derive(Debug, Clone, Serialize)]
pub struct Step {
    pub target_fps: f64,
    /// The rate the sender achieved.
    pub sent_fps: f64,
    pub sent: u64,
    pub ingested: u64,
    pub lost: u64,
    /// Of the lost, dropped by the kernel (the socket's receive buffer full).
    pub socket_drops: u64,
}

/// Why the ingest bench could not run.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error("socket: {0}")]
    Io(#[from] std::io::Error),
    #[error("service: {0}")]
    Start(#[from] service::StartError),
    #[error("cannot encode LOCAL_POSITION_NED")]
    Encode,
}

/// The 256 frames of the sender, one per sequence number.
fn frames() -> Result<Vec<Vec<u8>>, IngestError> {
    (0..=255u8)
        .map(|seq| {
            let header = MavHeader {
                system_id: u32::from(SYSID),
                component_id: 1,
                sequence: seq,
            };
            let msg = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: u32::from(seq),
                x: 1.0,
                y: 2.0,
                vx: 0.5,
                ..Default::default()
            });
            codec::encode(MavlinkVersion::V2, header, &msg).ok_or(IngestError::Encode)
        })
        .collect()
}

/// Kernel drops of the UDP socket bound to local `port` (/proc/net/udp, last column).
fn socket_drops(port: u16) -> u64 {
    let Ok(table) = std::fs::read_to_string("/proc/net/udp") else {
        return 0;
    };
    let want = format!(":{port:04X}");
    table
        .lines()
        .skip(1)
        .filter_map(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            let local = cols.get(1)?;
            local
                .ends_with(&want)
                .then(|| cols.last()?.parse::<u64>().ok())?
        })
        .sum()
}

/// Sends `count` frames at `fps` to the bridge, for at most twice the time that takes (and
/// a second); the frames sent and the seconds it took. Paced by spinning on the clock (a
/// sleep between bursts would not keep 100k/s).
fn blast(
    socket: &UdpSocket,
    frames: &[Vec<u8>],
    next_seq: &mut usize,
    fps: f64,
    count: u64,
) -> (u64, f64) {
    let t0 = Instant::now();
    let limit = 2.0 * count as f64 / fps + 1.0;
    let mut sent = 0u64;
    while sent < count {
        let elapsed = t0.elapsed().as_secs_f64();
        if elapsed > limit {
            break;
        }
        let due = ((elapsed * fps) as u64 + 1).min(count);
        while sent < due {
            // A refused send (an ICMP error of an earlier datagram) is not a frame sent.
            if socket.send(&frames[*next_seq % frames.len()]).is_err() {
                break;
            }
            *next_seq += 1;
            sent += 1;
        }
        std::hint::spin_loop();
    }
    (sent, t0.elapsed().as_secs_f64())
}

/// Runs the steps at `rates` (frames/s), `step` long each, against one bridge.
pub async fn measure(rates: &[f64], step: Duration) -> Result<Vec<Step>, IngestError> {
    let port = UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port();
    let mut cfg = Config {
        serve_api: false,
        ..Config::default()
    };
    cfg.vehicles = vec![VehicleConfig::new(
        SYSID,
        VehicleKind::Usv,
        Endpoint::UdpIn {
            host: "127.0.0.1".into(),
            port,
        },
    )];
    cfg.formation.usv_offsets = vec![[0.0, 0.0]];
    let Probed {
        running,
        probe,
        observations: mut rx,
    } = probe::start(cfg, None).await?;
    let socket = UdpSocket::bind("127.0.0.1:0")?;
    socket.connect(("127.0.0.1", port))?;
    let frames = frames()?;
    let mut seq = 0usize;
    // The first frames make the bridge's link take the sender as its peer.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let _ = blast(&socket, &frames, &mut seq, 1000.0, 10);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut steps = Vec::new();
    for &fps in rates {
        while rx.try_recv().is_ok() {}
        let before = probe.ingested();
        let drops_before = socket_drops(port);
        let count = (fps * step.as_secs_f64()).round().max(1.0) as u64;
        let (sock, fr, mut s) = (socket.try_clone()?, frames.clone(), seq);
        let ((sent, secs), s) = tokio::task::spawn_blocking(move || {
            let r = blast(&sock, &fr, &mut s, fps, count);
            (r, s)
        })
        .await
        .unwrap_or(((0, f64::NAN), seq));
        seq = s;
        let settle_until = tokio::time::Instant::now() + SETTLE_MAX;
        let mut last = probe.ingested();
        loop {
            tokio::time::sleep(SETTLE).await;
            let now = probe.ingested();
            if now == last || tokio::time::Instant::now() > settle_until {
                break;
            }
            last = now;
        }
        let ingested = probe.ingested() - before;
        steps.push(Step {
            target_fps: fps,
            sent_fps: sent as f64 / secs,
            sent,
            ingested,
            lost: sent.saturating_sub(ingested),
            socket_drops: socket_drops(port).saturating_sub(drops_before),
        });
    }
    running.shutdown().await;
    Ok(steps)
}

/// The highest achieved rate of a step with nothing lost (0 when every step lost frames).
pub fn lossless_fps(steps: &[Step]) -> f64 {
    steps
        .iter()
        .filter(|s| s.lost == 0 && s.sent_fps.is_finite())
        .map(|s| s.sent_fps)
        .fold(0.0, f64::max)
}
