//! One vehicle as the registry knows it: its latest telemetry, each sample with its own
//! vehicle time, its fix, its link's round trip and counters, and what each message it sends
//! tells of it (`Vehicle::apply`); where it is in the mission plane, and since when it is
//! stale or silent.

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::{
    EkfStatusFlags, GpsFixType, MavCmd, MavLandedState, MavMessage, MavModeFlag, MavResult,
};
use nalgebra::Vector3;
use tokio::time::{Duration, Instant};

use super::counters::{RateMeter, SequenceTracker};
use crate::geo::{Geo, MissionPlane};
use crate::model::{LinkHealth, VehicleKind};
use crate::timesync::RoundTrip;
use crate::vehicle_time::{BootClock, SampleTime};

/// LOCAL_POSITION_NED as received (the vehicle's own origin), NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalSample {
    pub at: Instant,
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// GLOBAL_POSITION_INT as received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GlobalSample {
    pub at: Instant,
    pub geo: Geo,
    /// NED velocity (m/s).
    pub v: Vector3<f64>,
}

/// ATTITUDE as received.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeSample {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub yaw_rate: f64,
}

/// One COMMAND_ACK.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ack {
    pub at: Instant,
    pub result: MavResult,
}

/// Everything known of one vehicle.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub sysid: u8,
    pub kind: VehicleKind,
    pub index: Option<usize>,
    pub link: usize,
    pub endpoint: String,
    pub custom_mode: Option<u32>,
    pub armed: bool,
    pub last_heartbeat: Option<Instant>,
    pub last_position: Option<Instant>,
    /// The last decoded frame of this vehicle's own (any message): its liveness.
    pub last_frame: Option<Instant>,
    /// The vehicle's time_boot_ms on the service's clock.
    pub boot_clock: BootClock,
    /// The link's round trip, from the vehicle's TIMESYNC answers.
    pub round_trip: RoundTrip,
    /// Vehicle time and arrival of the kept LOCAL_POSITION_NED, GLOBAL_POSITION_INT and
    /// ATTITUDE.
    pub local_time: Option<SampleTime>,
    pub global_time: Option<SampleTime>,
    pub attitude_time: Option<SampleTime>,
    pub local: Option<LocalSample>,
    pub global: Option<GlobalSample>,
    /// GPS_GLOBAL_ORIGIN: where the vehicle's LOCAL_POSITION_NED has its origin.
    pub gps_origin: Option<Geo>,
    /// Mission-plane NED position of the local origin, estimated from GLOBAL - LOCAL while
    /// no GPS_GLOBAL_ORIGIN is known.
    origin_estimate: Option<Vector3<f64>>,
    pub attitude: Option<AttitudeSample>,
    pub attitude_at: Option<Instant>,
    pub battery_v: Option<f64>,
    /// GPS_RAW_INT fix type.
    pub gps_fix: Option<GpsFixType>,
    /// EKF_STATUS_REPORT flags.
    pub ekf_flags: Option<EkfStatusFlags>,
    /// EXTENDED_SYS_STATE landed state (the copter).
    pub landed: Option<MavLandedState>,
    /// When `landed` was received: a 1 Hz stream, so the state it tells can be a second or
    /// more older than the position (or older still when frames are lost).
    pub landed_at: Option<Instant>,
    pub last_text: Option<(Instant, String)>,
    /// The last "PreArm:" / "Arm:" STATUSTEXT: why the autopilot refuses to arm.
    pub prearm: Option<(Instant, String)>,
    /// A STATUSTEXT being reassembled from its chunks (id, text so far).
    text_chunks: Option<(u16, String)>,
    /// Frames received of each message id (the stream check takes its rates over windows
    /// of its own from these counts).
    pub arrivals: HashMap<u32, u64>,
    pub acks: HashMap<u32, Ack>,
    pub params: HashMap<String, (Instant, f32)>,
    pub seq: SequenceTracker,
    pub rate: RateMeter,
    /// Marked lost by the failsafe.
    pub lost: bool,
    /// Our (the bridge's) system id: acks to others are ignored.
    pub our_sysid: u8,
}

impl Vehicle {
    pub fn new(
        sysid: u8,
        kind: VehicleKind,
        index: Option<usize>,
        link: usize,
        endpoint: String,
    ) -> Self {
        Self {
            sysid,
            kind,
            index,
            link,
            endpoint,
            custom_mode: None,
            armed: false,
            last_heartbeat: None,
            last_position: None,
            last_frame: None,
            boot_clock: BootClock::default(),
            round_trip: RoundTrip::default(),
            local_time: None,
            global_time: None,
            attitude_time: None,
            local: None,
            global: None,
            gps_origin: None,
            origin_estimate: None,
            attitude: None,
            attitude_at: None,
            battery_v: None,
            gps_fix: None,
            ekf_flags: None,
            landed: None,
            landed_at: None,
            last_text: None,
            prearm: None,
            text_chunks: None,
            arrivals: HashMap::new(),
            acks: HashMap::new(),
            params: HashMap::new(),
            seq: SequenceTracker::default(),
            rate: RateMeter::default(),
            lost: false,
            our_sysid: 255,
        }
    }

    /// Mission-plane position of this vehicle's local origin, if known: north and east, and
    /// down 0 (heights are the vehicle's own, see the module doc).
    pub fn origin_in(&self, plane: &MissionPlane) -> Option<Vector3<f64>> {
        self.gps_origin
            .map(|g| plane.to_ned(&g))
            .or(self.origin_estimate)
            .map(|o| Vector3::new(o.x, o.y, 0.0))
    }

    /// Whether the autopilot has an absolute position: a 3D GPS fix and an EKF using it
    /// (each checked when the vehicle reports it).
    pub fn has_fix(&self) -> bool {
        let gps = self
            .gps_fix
            .is_none_or(|f| (f as u32) >= GpsFixType::GPS_FIX_TYPE_3D_FIX as u32);
        let ekf = self.ekf_flags.is_none_or(|f| {
            f.contains(EkfStatusFlags::EKF_POS_HORIZ_ABS)
                && !f.contains(EkfStatusFlags::EKF_CONST_POS_MODE)
        });
        gps && ekf
    }

    /// Position (NED, mission plane; down from the vehicle's own origin) and velocity (NED),
    /// if the vehicle has one.
    pub fn position_ned(
        &self,
        plane: Option<&MissionPlane>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let plane = plane?;
        if !self.has_fix() {
            return None;
        }
        if let Some(p) = self.local_in(plane) {
            return Some(p);
        }
        // The global fallback has no own height: above the mission origin.
        self.global.map(|g| (plane.to_ned(&g.geo), g.v))
    }

    /// When the sample [`Self::position_ned`] reads was taken: LOCAL_POSITION_NED's when it
    /// reads that one (the vehicle's origin known), else GLOBAL_POSITION_INT's.
    pub fn position_time(&self, plane: Option<&MissionPlane>) -> Option<SampleTime> {
        if self.local_in(plane?).is_some() {
            self.local_time
        } else {
            self.global_time
        }
    }

    /// The local position and velocity in the mission plane, where the vehicle's origin in
    /// it is known.
    fn local_in(&self, plane: &MissionPlane) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (l, o) = (self.local?, self.origin_in(plane)?);
        Some((l.p + o, l.v))
    }

    /// Height above the vehicle's own origin (m, up), from its latest position.
    pub fn height(&self) -> Option<f64> {
        if !self.has_fix() {
            return None;
        }
        self.local.map(|l| -l.p.z)
    }

    /// Every message `id` received so far.
    pub fn arrivals_of(&self, id: u32) -> u64 {
        self.arrivals.get(&id).copied().unwrap_or(0)
    }

    /// Yaw from ATTITUDE (rad).
    pub fn yaw(&self) -> Option<f64> {
        self.attitude.map(|a| a.yaw)
    }

    /// Why this vehicle counts as stale at `now`, if it does.
    pub fn staleness(&self, now: Instant, limit: Duration) -> Option<String> {
        let age = |t: Option<Instant>| t.map(|t| now.duration_since(t));
        match age(self.last_heartbeat) {
            None => return Some("no heartbeat yet".into()),
            Some(a) if a > limit => {
                return Some(format!("heartbeat stale for {:.1} s", a.as_secs_f64()))
            }
            _ => {}
        }
        match age(self.last_position) {
            None => Some("no position yet".into()),
            Some(a) if a > limit => Some(format!("position stale for {:.1} s", a.as_secs_f64())),
            _ => None,
        }
    }

    /// Why this vehicle counts as silent at `now` (no frame of its own for longer than
    /// `limit`), if it does: the link-loss failsafe's test.
    pub fn silence(&self, now: Instant, limit: Duration) -> Option<String> {
        match self.last_frame.map(|t| now.duration_since(t)) {
            None => Some("nothing heard yet".into()),
            Some(a) if a > limit => Some(format!("no frame for {:.1} s", a.as_secs_f64())),
            _ => None,
        }
    }

    /// Whether a sample stamped `boot_ms` arriving at `now` replaces the kept one whose time
    /// is `kept` (and then records it there); every stamp feeds the boot clock.
    fn newer(
        clock: &mut BootClock,
        kept: &mut Option<SampleTime>,
        boot_ms: u32,
        now: Instant,
    ) -> bool {
        clock.observe(now, boot_ms);
        if kept.is_some_and(|k| !k.superseded_by(boot_ms)) {
            return false;
        }
        *kept = Some(SampleTime {
            boot_ms,
            arrival: now,
        });
        true
    }

    pub fn link_health(&self, now: Instant, connected: bool) -> LinkHealth {
        let age = |t: Option<Instant>| t.map(|t| now.duration_since(t).as_secs_f64());
        LinkHealth {
            endpoint: self.endpoint.clone(),
            connected,
            heartbeat_age_s: age(self.last_heartbeat),
            position_age_s: age(self.last_position),
            message_rate_hz: self.rate.rate(now),
            dropped: self.seq.dropped,
            lost: self.lost,
            rtt_ms: self.round_trip.rtt_s().map(|s| s * 1000.0),
            refused: Default::default(),
        }
    }

    fn update_origin_estimate(&mut self, plane: Option<&MissionPlane>) {
        let (Some(plane), Some(l), Some(g)) = (plane, self.local, self.global) else {
            return;
        };
        // Only from samples taken together (the autopilot sends both in the same burst).
        let dt = if l.at > g.at {
            l.at - g.at
        } else {
            g.at - l.at
        };
        if dt <= Duration::from_millis(50) && valid_global(&g.geo) && self.has_fix() {
            let est = plane.to_ned(&g.geo) - l.p;
            self.origin_estimate = Some(match self.origin_estimate {
                // Smooth the integer rounding of the global position.
                Some(prev) => prev + (est - prev) * 0.05,
                None => est,
            });
        }
    }

    /// Applies one decoded message received at `now`.
    pub(super) fn apply(&mut self, msg: &MavMessage, now: Instant, plane: Option<&MissionPlane>) {
        match msg {
            MavMessage::HEARTBEAT(h) => {
                // Only autopilot heartbeats (a GCS or companion on the same id is not the vehicle).
                if h.autopilot
                    == mavlink::dialects::ardupilotmega::MavAutopilot::MAV_AUTOPILOT_INVALID
                {
                    return;
                }
                self.last_heartbeat = Some(now);
                self.custom_mode = Some(h.custom_mode);
                self.armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                if !Self::newer(
                    &mut self.boot_clock,
                    &mut self.local_time,
                    p.time_boot_ms,
                    now,
                ) {
                    return;
                }
                self.local = Some(LocalSample {
                    at: now,
                    p: Vector3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z)),
                    v: Vector3::new(f64::from(p.vx), f64::from(p.vy), f64::from(p.vz)),
                });
                if self.origin_in_any(plane) && self.has_fix() {
                    self.last_position = Some(now);
                }
                self.update_origin_estimate(plane);
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                let geo = Geo::from_int(g.lat, g.lon, g.alt);
                if !valid_global(&geo) {
                    // Before the fix: not a position.
                    return;
                }
                if !Self::newer(
                    &mut self.boot_clock,
                    &mut self.global_time,
                    g.time_boot_ms,
                    now,
                ) {
                    return;
                }
                self.global = Some(GlobalSample {
                    at: now,
                    geo,
                    v: Vector3::new(f64::from(g.vx), f64::from(g.vy), f64::from(g.vz)) * 0.01,
                });
                if plane.is_some() && self.local.is_none() && self.has_fix() {
                    self.last_position = Some(now);
                }
                self.update_origin_estimate(plane);
            }
            MavMessage::GPS_GLOBAL_ORIGIN(o) => {
                let geo = Geo::from_int(o.latitude, o.longitude, o.altitude);
                if valid_global(&geo) {
                    self.gps_origin = Some(geo);
                }
            }
            MavMessage::GPS_RAW_INT(g) => self.gps_fix = Some(g.fix_type),
            MavMessage::EKF_STATUS_REPORT(e) => self.ekf_flags = Some(e.flags),
            MavMessage::EXTENDED_SYS_STATE(e) => {
                self.landed = Some(e.landed_state);
                self.landed_at = Some(now);
            }
            MavMessage::ATTITUDE(a) => {
                if !Self::newer(
                    &mut self.boot_clock,
                    &mut self.attitude_time,
                    a.time_boot_ms,
                    now,
                ) {
                    return;
                }
                self.attitude = Some(AttitudeSample {
                    roll: f64::from(a.roll),
                    pitch: f64::from(a.pitch),
                    yaw: f64::from(a.yaw),
                    yaw_rate: f64::from(a.yawspeed),
                });
                self.attitude_at = Some(now);
            }
            MavMessage::SYS_STATUS(s) if s.voltage_battery != u16::MAX => {
                self.battery_v = Some(f64::from(s.voltage_battery) / 1000.0);
            }
            MavMessage::STATUSTEXT(t) => {
                let part = String::from_utf8_lossy(t.text.as_slice());
                let complete = part.contains('\0') || part.len() < 50;
                let part = part.trim_end_matches('\0');
                // ArduPilot splits a long text into chunks of 50 with one id (not 0).
                let text = match (t.id, self.text_chunks.take()) {
                    (0, _) => Some(part.to_string()),
                    (id, Some((prev, mut so_far))) if prev == id && t.chunk_seq > 0 => {
                        so_far.push_str(part);
                        if complete {
                            Some(so_far)
                        } else {
                            self.text_chunks = Some((id, so_far));
                            None
                        }
                    }
                    (id, _) if complete => Some(part.to_string()).filter(|_| id > 0),
                    (id, _) => {
                        self.text_chunks = Some((id, part.to_string()));
                        None
                    }
                };
                if let Some(text) = text {
                    tracing::info!(sysid = self.sysid, text = %text, "STATUSTEXT");
                    if text.starts_with("PreArm:") || text.starts_with("Arm:") {
                        self.prearm = Some((now, text.clone()));
                    }
                    self.last_text = Some((now, text));
                }
            }
            MavMessage::COMMAND_ACK(a) => {
                // Acks addressed to another GCS (pass-through) are not ours.
                if a.target_system != 0 && a.target_system != self.our_sysid {
                    return;
                }
                self.acks.insert(
                    a.command as u32,
                    Ack {
                        at: now,
                        result: a.result,
                    },
                );
            }
            MavMessage::PARAM_VALUE(p) => {
                let name = p
                    .param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                self.params.insert(name, (now, p.param_value));
            }
            _ => {}
        }
    }

    fn origin_in_any(&self, plane: Option<&MissionPlane>) -> bool {
        plane.is_some_and(|f| self.origin_in(f).is_some())
    }

    /// The ack of `cmd` received after `since`, if any.
    pub fn ack_since(&self, cmd: MavCmd, since: Instant) -> Option<MavResult> {
        self.acks
            .get(&(cmd as u32))
            .filter(|a| a.at >= since)
            .map(|a| a.result)
    }

    /// The last STATUSTEXT received after `since`.
    pub fn text_since(&self, since: Instant) -> Option<&str> {
        self.last_text
            .as_ref()
            .filter(|(t, _)| *t >= since)
            .map(|(_, s)| s.as_str())
    }

    /// The last PreArm reason received after `since`.
    pub fn prearm_since(&self, since: Instant) -> Option<&str> {
        self.prearm
            .as_ref()
            .filter(|(t, _)| *t >= since)
            .map(|(_, s)| s.as_str())
    }
}

/// Whether a geodetic point from the autopilot is one: ArduPilot sends lat = lon = 0 before
/// its fix.
fn valid_global(g: &Geo) -> bool {
    g.lat_deg.is_finite() && g.lon_deg.is_finite() && !(g.lat_deg == 0.0 && g.lon_deg == 0.0)
}
