//! A minimal ground-station client for the integration tests: real TCP sockets, the crate's
//! own framing, every wait bounded by a time-out.

#![allow(dead_code)]

pub mod sim;

use std::time::Duration;

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use sitl_plant::autopilot::link::{FrameReader, Received};
use sitl_plant::autopilot::{spawn_plant, PlantConfig, PlantHandle};
use tokio::io::AsyncWriteExt;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::TcpStream;

pub const GCS_SYSID: u8 = 255;
pub const GCS_COMPID: u8 = 190;

/// A lock-step plant on ephemeral ports, booted at once (start-up mode applied at t = 0),
/// ready after `ready_after_s`.
pub async fn lockstep_plant(usvs: usize, uav: bool, ready_after_s: f64) -> PlantHandle {
    spawn_plant(lockstep_config(usvs, uav, ready_after_s))
        .await
        .expect("plant starts")
}

/// The configuration of [`lockstep_plant`].
pub fn lockstep_config(usvs: usize, uav: bool, ready_after_s: f64) -> PlantConfig {
    PlantConfig {
        usvs,
        uav,
        base_port: 0,
        lockstep: true,
        ready_after_s,
        startup_mode_after_s: 0.0,
        ..PlantConfig::default()
    }
}

pub struct Client {
    pub reader: FrameReader<OwnedReadHalf>,
    pub writer: OwnedWriteHalf,
    pub seq: u8,
    pub version: MavlinkVersion,
    pub target: u8,
}

impl Client {
    /// Connects to `port` and waits until the plant serves this client (a command round
    /// trip), so nothing published afterwards is missed.
    pub async fn connect(port: u16, target: u8) -> Client {
        Self::connect_with(port, target, MavlinkVersion::V2).await
    }

    /// [`Client::connect`] speaking `version` from the first byte.
    pub async fn connect_with(port: u16, target: u8, version: MavlinkVersion) -> Client {
        let stream = tokio::time::timeout(
            Duration::from_secs(5),
            TcpStream::connect(("127.0.0.1", port)),
        )
        .await
        .expect("connect in time")
        .expect("connect");
        // Small frames back to back: without this, Nagle + delayed ACK hold them ~40 ms.
        stream.set_nodelay(true).expect("nodelay");
        let (rd, wr) = stream.into_split();
        let mut c = Client {
            reader: FrameReader::new(rd, None),
            writer: wr,
            seq: 0,
            version,
            target,
        };
        let ack = c
            .command(MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7])
            .await
            .expect("first command acknowledged");
        assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
        c
    }

    pub async fn send(&mut self, msg: &MavMessage) {
        let header = MavHeader {
            system_id: u32::from(GCS_SYSID),
            component_id: GCS_COMPID,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        let mut buf = Vec::new();
        mavlink::write_versioned_msg(&mut buf, self.version, header, msg).expect("encode");
        self.writer.write_all(&buf).await.expect("write");
    }

    pub async fn send_raw(&mut self, bytes: &[u8]) {
        self.writer.write_all(bytes).await.expect("write raw");
    }

    /// The next received message, or `None` after `timeout`.
    pub async fn recv(&mut self, timeout: Duration) -> Option<Received> {
        tokio::time::timeout(timeout, self.reader.next())
            .await
            .ok()
            .and_then(Result::ok)
    }

    /// Waits up to `timeout` for a message that `f` accepts.
    pub async fn wait_for<T>(
        &mut self,
        timeout: Duration,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            if left.is_zero() {
                return None;
            }
            let r = self.recv(left).await?;
            if let Some(t) = f(&r.message) {
                return Some(t);
            }
        }
    }

    /// Sends COMMAND_LONG and waits (2 s) for its COMMAND_ACK.
    pub async fn command(&mut self, cmd: MavCmd, p: [f32; 7]) -> Option<COMMAND_ACK_DATA> {
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: cmd,
            target_system: self.target,
            target_component: 1,
            confirmation: 0,
        });
        self.send(&msg).await;
        self.wait_for(Duration::from_secs(2), |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.clone()),
            _ => None,
        })
        .await
    }

    /// Like [`Client::command`], also collecting STATUSTEXTs seen before the ACK.
    pub async fn command_with_text(
        &mut self,
        cmd: MavCmd,
        p: [f32; 7],
    ) -> (Option<COMMAND_ACK_DATA>, Vec<String>) {
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: cmd,
            target_system: self.target,
            target_component: 1,
            confirmation: 0,
        });
        self.send(&msg).await;
        let mut texts = Vec::new();
        let ack = self
            .wait_for(Duration::from_secs(2), |m| match m {
                MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.clone()),
                MavMessage::STATUSTEXT(s) => {
                    texts.push(s.text.to_str().unwrap_or("").to_owned());
                    None
                }
                _ => None,
            })
            .await;
        (ack, texts)
    }

    /// Returns once everything sent so far has been handled (a command round trip on this
    /// connection: the plant handles one connection's messages in order).
    #[allow(deprecated)]
    pub async fn sync(&mut self) {
        let ack = self
            .command(MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL, [0.0; 7])
            .await
            .expect("sync ACK");
        assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    }

    /// Drains what has arrived within `quiet` (to forget old traffic).
    pub async fn drain(&mut self, quiet: Duration) {
        while self.recv(quiet).await.is_some() {}
    }
}

/// Advances a lock-step plant by `seconds` of simulated time (200 Hz physics).
pub async fn advance_s(plant: &PlantHandle, seconds: f64) -> f64 {
    let steps = (seconds * 200.0).round() as u64;
    tokio::time::timeout(Duration::from_secs(20), plant.advance(steps))
        .await
        .expect("advance in time")
        .expect("advance")
}
