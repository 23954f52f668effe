//! A referee for tests against real autopilots: the formation's errors measured from the
//! vehicles' own positions, on a MAVLink connection of its own (ArduPilot SITL's second TCP
//! port of each instance), independent of the bridge's links, registry and frames.
//!
//! Each vehicle gets a thread with a blocking `mavlink` connection (the bridge's message
//! builders, none of its links or state): it sends a GCS heartbeat and asks for
//! GLOBAL_POSITION_INT at 10 Hz on its own channel (ArduPilot's stream rates
//! are per channel, so the bridge's streams are not touched), and keeps the latest fix. The
//! threads end when the autopilot's socket closes (the test kills the SITL processes).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bridge::mavmsg::{gcs_heartbeat, set_message_interval};
use mavlink::dialects::ardupilotmega::{MavMessage, GLOBAL_POSITION_INT_DATA};
use mavlink::{MavConnection, MavHeader, MessageData};

/// Metres per 1e-7 degree of latitude.
const M_PER_E7: f64 = 0.011_131_884_502_145_034;

/// One vehicle's latest GLOBAL_POSITION_INT.
#[derive(Debug, Clone, Copy)]
pub struct Fix {
    pub at: Instant,
    pub lat_e7: i32,
    pub lon_e7: i32,
    /// Above the vehicle's home (m).
    pub relative_alt_m: f64,
}

/// The formation's errors as the referee sees them.
#[derive(Debug, Clone, PartialEq)]
pub struct Errors {
    /// |p_i - (p_1 + Delta_i)| of each follower (m).
    pub followers: Vec<f64>,
    /// The copter's horizontal distance from the boats' centroid plus its offset (m).
    pub uav_horizontal: f64,
    /// The copter's height above its home minus the formation altitude (m).
    pub uav_altitude: f64,
}

/// The referee of `ports.len()` vehicles (boats first, the copter last).
pub struct Referee {
    fixes: Arc<Mutex<Vec<Option<Fix>>>>,
}

impl Referee {
    /// Connects to vehicle i (system id `sysids[i]`) on `127.0.0.1:ports[i]`, retrying for
    /// at most `connect_for`.
    pub fn start(ports: &[u16], sysids: &[u8], connect_for: Duration) -> Self {
        let fixes = Arc::new(Mutex::new(vec![None; ports.len()]));
        for (i, (&port, &sysid)) in ports.iter().zip(sysids).enumerate() {
            let fixes = fixes.clone();
            std::thread::spawn(move || {
                let deadline = Instant::now() + connect_for;
                let addr = format!("tcpout:127.0.0.1:{port}");
                let conn = loop {
                    match mavlink::connect::<MavMessage>(&addr) {
                        Ok(c) => break Arc::new(c),
                        Err(_) if Instant::now() < deadline => {
                            std::thread::sleep(Duration::from_millis(500))
                        }
                        Err(_) => return,
                    }
                };
                let header = MavHeader {
                    system_id: 254,
                    component_id: 190,
                    sequence: 0,
                };
                let tx = conn.clone();
                let got = fixes.clone();
                std::thread::spawn(move || loop {
                    let have = got.lock().map(|f| f[i].is_some()).unwrap_or(true);
                    if tx.send(&header, &gcs_heartbeat()).is_err() {
                        return;
                    }
                    let ask = set_message_interval(sysid, GLOBAL_POSITION_INT_DATA::ID, 10.0);
                    if !have && tx.send(&header, &ask).is_err() {
                        return;
                    }
                    std::thread::sleep(Duration::from_secs(1));
                });
                loop {
                    match conn.recv() {
                        Ok((h, MavMessage::GLOBAL_POSITION_INT(g)))
                            if h.system_id == u32::from(sysid) && (g.lat, g.lon) != (0, 0) =>
                        {
                            if let Ok(mut f) = fixes.lock() {
                                f[i] = Some(Fix {
                                    at: Instant::now(),
                                    lat_e7: g.lat,
                                    lon_e7: g.lon,
                                    relative_alt_m: f64::from(g.relative_alt) / 1000.0,
                                });
                            }
                        }
                        Ok(_) => {}
                        // The connection's read time-out, not the end of the link.
                        Err(mavlink::error::MessageReadError::Io(e))
                            if matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock
                                    | std::io::ErrorKind::TimedOut
                                    | std::io::ErrorKind::Interrupted
                            ) => {}
                        Err(mavlink::error::MessageReadError::Io(e)) => {
                            eprintln!("referee: vehicle {sysid}: {e}");
                            return;
                        }
                        Err(_) => {}
                    }
                }
            });
        }
        Self { fixes }
    }

    /// The errors of the formation (`offsets` per boat, north-east; the copter's offset and
    /// altitude), when every vehicle's fix is younger than `fresh`.
    pub fn errors(
        &self,
        offsets: &[[f64; 2]],
        uav_offset: [f64; 2],
        altitude: f64,
        fresh: Duration,
    ) -> Option<Errors> {
        let fixes: Vec<Fix> = self
            .fixes
            .lock()
            .ok()?
            .iter()
            .copied()
            .collect::<Option<_>>()?;
        if fixes.iter().any(|f| f.at.elapsed() > fresh) || fixes.len() != offsets.len() + 1 {
            return None;
        }
        let origin = fixes[0];
        let scale = (f64::from(origin.lat_e7) * 1e-7).to_radians().cos();
        let ne = |f: &Fix| {
            [
                f64::from(f.lat_e7 - origin.lat_e7) * M_PER_E7,
                f64::from(f.lon_e7 - origin.lon_e7) * M_PER_E7 * scale,
            ]
        };
        let boats: Vec<[f64; 2]> = fixes[..offsets.len()].iter().map(ne).collect();
        let followers = boats
            .iter()
            .zip(offsets)
            .skip(1)
            .map(|(p, o)| {
                let want = [boats[0][0] + o[0], boats[0][1] + o[1]];
                (p[0] - want[0]).hypot(p[1] - want[1])
            })
            .collect();
        let n = boats.len() as f64;
        let centre = [
            boats.iter().map(|p| p[0]).sum::<f64>() / n + uav_offset[0],
            boats.iter().map(|p| p[1]).sum::<f64>() / n + uav_offset[1],
        ];
        let copter = fixes[offsets.len()];
        let c = ne(&copter);
        Some(Errors {
            followers,
            uav_horizontal: (c[0] - centre[0]).hypot(c[1] - centre[1]),
            uav_altitude: copter.relative_alt_m - altitude,
        })
    }
}
