//! A minimal fake autopilot (a boat) on a TCP server: heartbeat at 1 Hz, positions and
//! attitude at 20 Hz, GPS_GLOBAL_ORIGIN on request, mode changes accepted, and arming always
//! refused with a STATUSTEXT reason, like an ArduPilot whose pre-arm checks fail.

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, MavState, MavType,
    ATTITUDE_DATA, COMMAND_ACK_DATA, GLOBAL_POSITION_INT_DATA, GPS_GLOBAL_ORIGIN_DATA,
    HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA, STATUSTEXT_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpListener;
use tokio::task::JoinHandle;

use bridge::link::codec::{encode, Decoder};

/// The refusal text the fake sends.
pub const REFUSAL: &str = "PreArm: Hardware safety switch";

/// A running fake vehicle.
pub struct FakeBoat {
    pub port: u16,
    task: JoinHandle<()>,
}

impl Drop for FakeBoat {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl FakeBoat {
    /// A boat with system id `sysid` at the geodetic point (degE7, mm), refusing to arm.
    pub async fn start(sysid: u8, lat: i32, lon: i32, alt_mm: i32) -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let port = listener.local_addr()?.port();
        let task = tokio::spawn(async move {
            while let Ok((stream, _)) = listener.accept().await {
                tokio::spawn(serve(stream, sysid, lat, lon, alt_mm));
            }
        });
        Ok(Self { port, task })
    }
}

async fn serve(stream: tokio::net::TcpStream, sysid: u8, lat: i32, lon: i32, alt: i32) {
    let (mut rd, mut wr) = stream.into_split();
    let mut seq: u8 = 0;
    let mut mode: u32 = 0;
    let mut decoder = Decoder::new();
    let mut buf = vec![0u8; 4096];
    let mut fast = tokio::time::interval(std::time::Duration::from_millis(50));
    let mut slow = tokio::time::interval(std::time::Duration::from_secs(1));
    let t0 = tokio::time::Instant::now();
    loop {
        let mut out: Vec<MavMessage> = Vec::new();
        tokio::select! {
            _ = slow.tick() => out.push(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: mode,
                mavtype: MavType::MAV_TYPE_SURFACE_BOAT,
                autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                system_status: MavState::MAV_STATE_STANDBY,
                mavlink_version: 3,
            })),
            _ = fast.tick() => {
                let ms = t0.elapsed().as_millis() as u32;
                out.push(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                    time_boot_ms: ms,
                    ..Default::default()
                }));
                out.push(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: ms,
                    lat,
                    lon,
                    alt,
                    ..Default::default()
                }));
                out.push(MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: ms, ..Default::default() }));
            }
            n = rd.read(&mut buf) => {
                let Ok(n) = n else { return };
                if n == 0 {
                    return;
                }
                decoder.push(&buf[..n]);
                while let Some(f) = decoder.next_frame() {
                    let Some(MavMessage::COMMAND_LONG(c)) = f.message else { continue };
                    let result = match c.command {
                        MavCmd::MAV_CMD_DO_SET_MODE => {
                            mode = c.param2 as u32;
                            MavResult::MAV_RESULT_ACCEPTED
                        }
                        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                            out.push(MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                                severity: MavSeverity::MAV_SEVERITY_CRITICAL,
                                text: REFUSAL.into(),
                                ..Default::default()
                            }));
                            MavResult::MAV_RESULT_FAILED
                        }
                        MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                            out.push(MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
                                latitude: lat,
                                longitude: lon,
                                altitude: alt,
                                time_usec: 0,
                            }));
                            MavResult::MAV_RESULT_ACCEPTED
                        }
                        _ => MavResult::MAV_RESULT_ACCEPTED,
                    };
                    out.insert(0, MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                        command: c.command,
                        result,
                        ..Default::default()
                    }));
                }
            }
        }
        for m in out {
            let header = MavHeader {
                system_id: u32::from(sysid),
                component_id: 1,
                sequence: seq,
            };
            seq = seq.wrapping_add(1);
            if let Some(raw) = encode(MavlinkVersion::V2, header, &m) {
                if wr.write_all(&raw).await.is_err() {
                    return;
                }
            }
        }
    }
}
