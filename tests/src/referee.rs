//! A referee for tests against real autopilots: the formation's errors measured from the
//! vehicles' own positions, on a MAVLink connection of its own (ArduPilot SITL's second TCP
//! port of each instance), independent of the bridge's links, registry and frames.
//!
//! Each vehicle gets a thread with a blocking `mavlink` connection (the bridge's message
//! builders, none of its links or state): it sends a GCS heartbeat and asks for
//! GLOBAL_POSITION_INT at 10 Hz on its own channel (ArduPilot's stream rates
//! are per channel, so the bridge's streams are not touched), and keeps the latest fix. The
//! threads end when the autopilot's socket closes (the test kills the SITL processes).
//!
//! Its heartbeat is ground station 254's, never 255's: ArduPilot's GCS failsafe counts only
//! its own ground station (`MAV_GCS_SYSID`, 255, the bridge), so the referee does not keep a
//! vehicle's failsafe from firing when the bridge is gone. Besides the positions it keeps
//! each vehicle's mode and arming (HEARTBEAT) with every change, and its STATUSTEXTs.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bridge::mavmsg::{gcs_heartbeat, set_message_interval};
use mavlink::dialects::ardupilotmega::{MavMessage, MavModeFlag, GLOBAL_POSITION_INT_DATA};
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
    /// Ground velocity north, east (m/s).
    pub vel_ne: [f64; 2],
}

/// A vehicle's mode and arming, from its HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beat {
    /// When this mode and arming were first seen.
    pub since: Instant,
    pub custom_mode: u32,
    pub armed: bool,
}

/// What the referee keeps of one vehicle.
#[derive(Debug, Clone, Default)]
struct Seen {
    fix: Option<Fix>,
    /// Every mode and arming seen, in order (a new entry at each change).
    beats: Vec<Beat>,
    texts: Vec<(Instant, String)>,
}

/// A vehicle where the referee sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// North, east in the plane asked for (m).
    pub ne: [f64; 2],
    /// Above the vehicle's home (m).
    pub height_m: f64,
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
    seen: Arc<Mutex<Vec<Seen>>>,
}

impl Referee {
    /// Connects to vehicle i (system id `sysids[i]`) on `127.0.0.1:ports[i]`, retrying for
    /// at most `connect_for`.
    pub fn start(ports: &[u16], sysids: &[u8], connect_for: Duration) -> Self {
        let fixes = Arc::new(Mutex::new(vec![Seen::default(); ports.len()]));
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
                    let have = got.lock().map(|f| f[i].fix.is_some()).unwrap_or(true);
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
                                f[i].fix = Some(Fix {
                                    at: Instant::now(),
                                    lat_e7: g.lat,
                                    lon_e7: g.lon,
                                    relative_alt_m: f64::from(g.relative_alt) / 1000.0,
                                    vel_ne: [f64::from(g.vx) / 100.0, f64::from(g.vy) / 100.0],
                                });
                            }
                        }
                        Ok((h, MavMessage::HEARTBEAT(b)))
                            if h.system_id == u32::from(sysid) && h.component_id == 1 =>
                        {
                            let armed = b
                                .base_mode
                                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                            if let Ok(mut f) = fixes.lock() {
                                let beats = &mut f[i].beats;
                                let same = beats.last().is_some_and(|l| {
                                    l.custom_mode == b.custom_mode && l.armed == armed
                                });
                                if !same {
                                    beats.push(Beat {
                                        since: Instant::now(),
                                        custom_mode: b.custom_mode,
                                        armed,
                                    });
                                }
                            }
                        }
                        Ok((h, MavMessage::STATUSTEXT(t))) if h.system_id == u32::from(sysid) => {
                            let text = t
                                .text
                                .to_str()
                                .unwrap_or_default()
                                .trim_end_matches('\0')
                                .to_string();
                            if let Ok(mut f) = fixes.lock() {
                                f[i].texts.push((Instant::now(), text));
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
        Self { seen: fixes }
    }

    /// Vehicle `i`'s latest fix.
    pub fn fix(&self, i: usize) -> Option<Fix> {
        self.seen.lock().ok()?.get(i)?.fix
    }

    /// Vehicle `i`'s mode and arming now (the last HEARTBEAT's).
    pub fn beat(&self, i: usize) -> Option<Beat> {
        self.seen.lock().ok()?.get(i)?.beats.last().copied()
    }

    /// Every mode and arming vehicle `i` was seen in, from `after` on (the one in force at
    /// `after` first).
    pub fn beats_since(&self, i: usize, after: Instant) -> Vec<Beat> {
        let Ok(seen) = self.seen.lock() else {
            return Vec::new();
        };
        let Some(v) = seen.get(i) else {
            return Vec::new();
        };
        let first = v.beats.iter().rposition(|b| b.since <= after).unwrap_or(0);
        v.beats[first..].to_vec()
    }

    /// Vehicle `i`'s STATUSTEXTs from `after` on.
    pub fn texts_since(&self, i: usize, after: Instant) -> Vec<(Instant, String)> {
        let Ok(seen) = self.seen.lock() else {
            return Vec::new();
        };
        seen.get(i)
            .map(|v| v.texts.iter().filter(|t| t.0 >= after).cloned().collect())
            .unwrap_or_default()
    }

    /// Every vehicle's position now in `plane` (north, east, m), each fix carried forward
    /// to this instant by its own ground velocity (the fixes of five vehicles at 10 Hz are
    /// up to 0.1 s apart), and its height above its home (m); none unless every fix is
    /// younger than `fresh`.
    pub fn positions(&self, plane: &ardupilot::GeoPlane, fresh: Duration) -> Option<Vec<Place>> {
        let now = Instant::now();
        let seen = self.seen.lock().ok()?;
        seen.iter()
            .map(|v| {
                let f = v.fix?;
                let age = now.duration_since(f.at);
                if age > fresh {
                    return None;
                }
                let g = ardupilot::GlobalInt {
                    lat: f.lat_e7,
                    lon: f.lon_e7,
                    alt_mm: 0,
                };
                let p = plane.global_int_to_ned(&g);
                let dt = age.as_secs_f64();
                Some(Place {
                    ne: [p.x + f.vel_ne[0] * dt, p.y + f.vel_ne[1] * dt],
                    height_m: f.relative_alt_m,
                })
            })
            .collect()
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
            .seen
            .lock()
            .ok()?
            .iter()
            .map(|v| v.fix)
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
