//! The vehicle registry: vehicles keyed by MAVLink system id, each with its latest telemetry
//! (HEARTBEAT mode and armed state, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
//! GPS_GLOBAL_ORIGIN, GPS_RAW_INT, EKF_STATUS_REPORT, EXTENDED_SYS_STATE, ATTITUDE,
//! SYS_STATUS, STATUSTEXT, COMMAND_ACK, PARAM_VALUE) and its link health (last heartbeat,
//! message rates, frames lost by sequence gaps).
//!
//! A position counts only when the vehicle has one: ArduPilot sends GLOBAL_POSITION_INT
//! with lat = lon = 0 before its GPS fix, a boat's altitude there is not its altitude, and its
//! EKF reports "constant position mode" until it uses GPS. So a vehicle is placed in the
//! mission plane by its LOCAL_POSITION_NED plus the horizontal position of its EKF origin
//! (GPS_GLOBAL_ORIGIN), only while its EKF (when it reports one) has an absolute horizontal
//! position; GLOBAL_POSITION_INT is a fallback only with a 3D GPS fix and never at (0, 0).
//! Heights are each vehicle's own: up from its EKF origin (the copter's take-off point, the
//! boats' water line), never from the differences of origin altitudes.
//!
//! Liveness ([`Vehicle::last_frame`]) is any decoded frame of the vehicle's own, not only its
//! heartbeats: a lossy link that drops three 1 Hz heartbeats in a row still carries tens of
//! position frames a second. Samples (LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE) keep
//! their own vehicle time ([`SampleTime`]); one older than, or as old as, the kept one (a
//! duplicate, a frame overtaken on the way) is discarded, and every stamp feeds the vehicle's
//! [`BootClock`], so the control loop can date a sample by the vehicle's clock rather than
//! by its arrival (`crate::vehicle_time`).
//!
//! Owned by the service task alone (no locks): frames go in through [`Registry::ingest`], the
//! control loop reads [`Registry::snapshot_usv`] / [`Registry::snapshot_uav`] once per tick.
//! Times are `tokio::time::Instant` (the service's one clock).

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::{
    EkfStatusFlags, GpsFixType, MavCmd, MavLandedState, MavMessage, MavModeFlag, MavResult,
};
use nalgebra::{Vector2, Vector3};
use tokio::time::{Duration, Instant};

use crate::geo::{ne_to_body, Geo, MissionPlane};
use crate::link::Frame;
use crate::model::{LinkHealth, VehicleKind};
use crate::timesync::RoundTrip;
use crate::vehicle_time::{BootClock, SampleTime};
use mavlink::Message;

/// Counts frames lost from gaps in the 8-bit sequence numbers of each (system, component).
#[derive(Debug, Default, Clone)]
pub struct SequenceTracker {
    last: HashMap<(u32, u8), u8>,
    pub dropped: u64,
    pub received: u64,
}

impl SequenceTracker {
    /// Records a frame's sequence number; returns the frames lost before it.
    pub fn observe(&mut self, system: u32, component: u8, seq: u8) -> u64 {
        self.received += 1;
        let lost = match self.last.insert((system, component), seq) {
            // A repeat (seq == last) counts as a restart of the sender, not a loss.
            Some(last) => u64::from(seq.wrapping_sub(last).wrapping_sub(1)) % 256,
            None => 0,
        };
        // A wrap-back of more than half the space is a sender restart or reordering.
        let lost = if lost >= 128 { 0 } else { lost };
        self.dropped += lost;
        lost
    }
}

/// Messages per second, over windows of about a second.
#[derive(Debug, Clone)]
pub struct RateMeter {
    window_start: Option<Instant>,
    count: u64,
    pub rate_hz: f64,
}

impl Default for RateMeter {
    fn default() -> Self {
        Self {
            window_start: None,
            count: 0,
            rate_hz: 0.0,
        }
    }
}

impl RateMeter {
    pub fn tick(&mut self, now: Instant) {
        let start = *self.window_start.get_or_insert(now);
        self.count += 1;
        let dt = now.duration_since(start).as_secs_f64();
        if dt >= 1.0 {
            self.rate_hz = self.count as f64 / dt;
            self.count = 0;
            self.window_start = Some(now);
        }
    }

    /// The rate, decayed to zero when nothing arrived for a while.
    pub fn rate(&self, now: Instant) -> f64 {
        match self.window_start {
            Some(s) if now.duration_since(s).as_secs_f64() > 2.0 => 0.0,
            _ => self.rate_hz,
        }
    }
}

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
    fn apply(&mut self, msg: &MavMessage, now: Instant, plane: Option<&MissionPlane>) {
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

/// All vehicles, and the mission plane.
#[derive(Debug, Default)]
pub struct Registry {
    pub vehicles: Vec<Vehicle>,
    by_sysid: HashMap<u8, usize>,
    pub plane: Option<MissionPlane>,
    /// Frames from systems that are not configured vehicles (GCSs, companions, strangers).
    pub foreign_frames: u64,
    /// Frames of a vehicle's system id from a component other than its autopilot (a
    /// camera, a gimbal, a GCS-type component): not applied.
    pub other_component_frames: u64,
    /// The instant our TIMESYNC requests' ts1 counts from (the service clock's start); none:
    /// answers are not read.
    pub timesync_epoch: Option<Instant>,
}

impl Registry {
    pub fn new(plane: Option<MissionPlane>) -> Self {
        Self {
            plane,
            ..Default::default()
        }
    }

    pub fn add(&mut self, v: Vehicle) {
        self.by_sysid.insert(v.sysid, self.vehicles.len());
        self.vehicles.push(v);
    }

    pub fn get(&self, sysid: u8) -> Option<&Vehicle> {
        self.by_sysid.get(&sysid).map(|&i| &self.vehicles[i])
    }

    pub fn get_mut(&mut self, sysid: u8) -> Option<&mut Vehicle> {
        self.by_sysid.get(&sysid).map(|&i| &mut self.vehicles[i])
    }

    /// Applies a frame received on a vehicle link at `now`. Returns the vehicle's sysid when
    /// it belongs to a configured vehicle and comes from its autopilot component
    /// (MAV_COMP_ID_AUTOPILOT1); other components' frames are counted, not applied.
    pub fn ingest(&mut self, frame: &Frame, now: Instant) -> Option<u8> {
        let sysid = u8::try_from(frame.header.system_id).ok()?;
        let Some(&i) = self.by_sysid.get(&sysid) else {
            self.foreign_frames += 1;
            return None;
        };
        // Only the autopilot's telemetry drives control (the link admitted the frame for
        // its system id; `crate::link::admit`).
        if frame.header.component_id != ardupilot::AUTOPILOT_COMPONENT {
            self.other_component_frames += 1;
            return None;
        }
        let plane_ref = self.plane;
        let v = &mut self.vehicles[i];
        v.seq.observe(
            frame.header.system_id,
            frame.header.component_id,
            frame.header.sequence,
        );
        v.rate.tick(now);
        if let Some(msg) = &frame.message {
            v.last_frame = Some(now);
            *v.arrivals.entry(msg.message_id()).or_default() += 1;
            v.apply(msg, now, plane_ref.as_ref());
            if let (MavMessage::TIMESYNC(t), Some(epoch)) = (msg, self.timesync_epoch) {
                if let Err(e) = v
                    .round_trip
                    .observe(t, v.our_sysid, epoch, now, &v.boot_clock)
                {
                    tracing::trace!(sysid, error = %e, "TIMESYNC not counted");
                }
            }
        }
        // With no configured origin, the first EKF origin (GPS_GLOBAL_ORIGIN) of any vehicle,
        // or failing that its first global position with a fix, is the mission origin.
        if self.plane.is_none() {
            let v = &self.vehicles[i];
            let origin = match &frame.message {
                Some(MavMessage::GPS_GLOBAL_ORIGIN(_)) => v.gps_origin,
                Some(MavMessage::GLOBAL_POSITION_INT(_)) if v.has_fix() && v.gps_fix.is_some() => {
                    v.global.map(|g| g.geo)
                }
                _ => None,
            };
            if let Some(o) = origin {
                self.plane = Some(MissionPlane::new(o));
                tracing::info!(
                    sysid,
                    lat = o.lat_deg,
                    lon = o.lon_deg,
                    "mission origin set"
                );
            }
        }
        Some(sysid)
    }

    /// The controller's view of USV `sysid`: eta, nu, ground velocity (acceleration left
    /// zero; the service filters it).
    pub fn snapshot_usv(&self, sysid: u8) -> Option<controller::types::UsvMeasurement> {
        let v = self.get(sysid)?;
        let (p, vel) = v.position_ned(self.plane.as_ref())?;
        let att = v.attitude?;
        let vel_ne = Vector2::new(vel.x, vel.y);
        // Only ground velocity is measured: nu = R1(psi)^T v_ground (the current included).
        let body = ne_to_body(att.yaw, &vel_ne);
        Some(controller::types::UsvMeasurement {
            eta: Vector3::new(p.x, p.y, att.yaw),
            nu: Vector3::new(body.x, body.y, att.yaw_rate),
            vel_ne,
            acc_ne: Vector2::zeros(),
        })
    }

    /// The controller's view of the UAV (altitude up).
    pub fn snapshot_uav(&self, sysid: u8) -> Option<controller::types::UavMeasurement> {
        let v = self.get(sysid)?;
        let (p, vel) = v.position_ned(self.plane.as_ref())?;
        let yaw = v.yaw()?;
        Some(controller::types::UavMeasurement {
            p: crate::geo::ned_to_up(&p),
            v: crate::geo::ned_to_up(&vel),
            yaw,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{encode, Decoder};
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavState, MavType, GLOBAL_POSITION_INT_DATA, GPS_GLOBAL_ORIGIN_DATA,
        HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
    };
    use mavlink::{MavHeader, MavlinkVersion};

    #[test]
    fn sequence_gaps_count_drops() {
        let mut s = SequenceTracker::default();
        assert_eq!(s.observe(1, 1, 10), 0);
        assert_eq!(s.observe(1, 1, 11), 0);
        assert_eq!(s.observe(1, 1, 14), 2);
        // Wrap-around: 254, 255, 0, 1 is no loss; 254 -> 2 loses 3.
        s.observe(1, 1, 254);
        assert_eq!(s.observe(1, 1, 255), 0);
        assert_eq!(s.observe(1, 1, 0), 0);
        assert_eq!(s.observe(1, 1, 1), 0);
        s.observe(1, 1, 254);
        assert_eq!(s.observe(1, 1, 2), 3);
        // Components are counted separately.
        assert_eq!(s.observe(1, 2, 100), 0);
        assert_eq!(s.observe(1, 2, 101), 0);
        // A restart (big jump backwards) is not a loss.
        assert_eq!(s.observe(1, 2, 5), 0);
        assert_eq!(s.dropped, 5);
    }

    #[test]
    fn rate_meter_measures_and_decays() {
        let t0 = Instant::now();
        let mut r = RateMeter::default();
        for k in 0..=50 {
            r.tick(t0 + Duration::from_millis(20 * k));
        }
        assert!(
            (r.rate(t0 + Duration::from_secs(1)) - 51.0).abs() < 1.5,
            "{}",
            r.rate_hz
        );
        assert_eq!(r.rate(t0 + Duration::from_secs(10)), 0.0);
    }

    fn frame(sys: u8, seq: u8, msg: MavMessage) -> Frame {
        let raw = encode(
            MavlinkVersion::V2,
            MavHeader {
                system_id: u32::from(sys),
                component_id: 1,
                sequence: seq,
            },
            &msg,
        )
        .unwrap();
        let mut d = Decoder::new();
        d.push(&raw);
        d.next_frame().unwrap()
    }

    #[tokio::test(start_paused = true)]
    async fn vehicle_state_origin_and_staleness() {
        let origin = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        let mut reg = Registry::new(Some(MissionPlane::new(origin)));
        reg.add(Vehicle::new(
            2,
            VehicleKind::Usv,
            Some(1),
            0,
            "tcpout://x:1".into(),
        ));
        let now = Instant::now();
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 15,
            mavtype: MavType::MAV_TYPE_SURFACE_BOAT,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        assert_eq!(reg.ingest(&frame(2, 0, hb), now), Some(2));
        assert_eq!(
            reg.ingest(&frame(9, 0, MavMessage::HEARTBEAT(Default::default())), now),
            None
        );
        let v = reg.get(2).unwrap();
        assert_eq!((v.custom_mode, v.armed), (Some(15), true));
        assert!(v
            .staleness(now, Duration::from_secs(3))
            .unwrap()
            .contains("position"));
        // The vehicle's EKF origin is 1 m north, 2 m east of the mission origin.
        let f = MissionPlane::new(origin);
        let o = f.to_geo(&Vector3::new(1.0, 2.0, 0.0));
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: (o.lat_deg * 1e7).round() as i32,
            longitude: (o.lon_deg * 1e7).round() as i32,
            altitude: (o.alt_m * 1e3).round() as i32,
            time_usec: 0,
        });
        reg.ingest(&frame(2, 1, og), now);
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 3.0,
            y: -1.0,
            z: 0.0,
            vx: 0.5,
            ..Default::default()
        });
        reg.ingest(&frame(2, 3, lp), now);
        let v = reg.get(2).unwrap();
        assert_eq!(v.seq.dropped, 1);
        let (p, vel) = v.position_ned(reg.plane.as_ref()).unwrap();
        assert!((p - Vector3::new(4.0, 1.0, 0.0)).norm() < 0.02, "{p}");
        assert_eq!(vel.x, 0.5);
        assert!(v.staleness(now, Duration::from_secs(3)).is_none());
        tokio::time::advance(Duration::from_millis(3100)).await;
        let later = Instant::now();
        let why = reg
            .get(2)
            .unwrap()
            .staleness(later, Duration::from_secs(3))
            .unwrap();
        assert!(why.contains("heartbeat stale"), "{why}");
    }

    fn global(lat: i32, lon: i32, alt: i32) -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            lat,
            lon,
            alt,
            ..Default::default()
        })
    }

    fn gps(fix: GpsFixType) -> MavMessage {
        MavMessage::GPS_RAW_INT(mavlink::dialects::ardupilotmega::GPS_RAW_INT_DATA {
            fix_type: fix,
            ..Default::default()
        })
    }

    #[tokio::test(start_paused = true)]
    async fn the_position_is_dated_by_the_message_it_is_read_from() {
        let origin = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        let mut reg = Registry::new(Some(MissionPlane::new(origin)));
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let t0 = Instant::now();
        let mut g = global(-353_632_610, 1_491_652_300, 584_000);
        if let MavMessage::GLOBAL_POSITION_INT(d) = &mut g {
            d.time_boot_ms = 1_000;
        }
        reg.ingest(&frame(1, 0, g), t0);
        // 100 ms later: too far apart to estimate the local origin from the pair.
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1_100,
            x: 3.0,
            ..Default::default()
        });
        reg.ingest(&frame(1, 1, lp), t0 + Duration::from_millis(100));
        let (v, f) = (reg.get(1).unwrap(), reg.plane.as_ref());
        // The local origin unknown: the position is GLOBAL_POSITION_INT's, and so its time.
        let (p, _) = v.position_ned(f).unwrap();
        assert!(p.x.abs() < 0.02, "{p}");
        assert_eq!(v.position_time(f).map(|t| t.boot_ms), Some(1_000));
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: -353_632_610,
            longitude: 1_491_652_300,
            altitude: 584_000,
            time_usec: 0,
        });
        reg.ingest(&frame(1, 2, og), t0 + Duration::from_millis(110));
        let (v, f) = (reg.get(1).unwrap(), reg.plane.as_ref());
        let (p, _) = v.position_ned(f).unwrap();
        assert!((p.x - 3.0).abs() < 0.02, "{p}");
        assert_eq!(v.position_time(f).map(|t| t.boot_ms), Some(1_100));
        assert_eq!(v.position_time(None), None);
    }

    #[tokio::test(start_paused = true)]
    async fn the_first_fix_sets_the_origin_and_global_minus_local_estimates_it() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let now = Instant::now();
        reg.ingest(&frame(1, 0, gps(GpsFixType::GPS_FIX_TYPE_3D_FIX)), now);
        reg.ingest(
            &frame(1, 1, global(-353_632_610, 1_491_652_300, 584_000)),
            now,
        );
        assert!(reg.plane.is_some());
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 2.0,
            y: 3.0,
            z: -1.5,
            ..Default::default()
        });
        reg.ingest(&frame(1, 2, lp), now);
        let v = reg.get(1).unwrap();
        let (p, _) = v.position_ned(reg.plane.as_ref()).unwrap();
        // The vehicle is at the origin; its local NED says (2, 3): origin at (-2, -3).
        // Its height is its own (1.5 m above its origin), whatever the global altitude.
        assert!(p.xy().norm() < 1e-6, "{p}");
        assert_eq!(p.z, -1.5);
        assert_eq!(v.height(), Some(1.5));
        let m = reg.snapshot_usv(1);
        assert!(m.is_none(), "no attitude yet");
    }

    #[tokio::test(start_paused = true)]
    async fn no_position_before_the_fix() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Uav, None, 0, "x".into()));
        let now = Instant::now();
        // ArduPilot before its GPS fix: lat = lon = 0 (alt 0 on the copter).
        reg.ingest(&frame(1, 0, global(0, 0, 0)), now);
        assert!(reg.plane.is_none(), "lat = lon = 0 is not a fix");
        assert!(reg.get(1).unwrap().global.is_none());
        // A position, but the GPS says no fix: no origin from it.
        reg.ingest(&frame(1, 1, gps(GpsFixType::GPS_FIX_TYPE_NO_FIX)), now);
        reg.ingest(
            &frame(1, 2, global(-353_632_610, 1_491_652_300, 584_000)),
            now,
        );
        assert!(reg.plane.is_none());
        // The EKF origin sets the mission plane; the EKF in constant position mode (not yet
        // using GPS) still gives no position.
        let og = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: -353_632_610,
            longitude: 1_491_652_300,
            altitude: 584_000,
            time_usec: 0,
        });
        reg.ingest(&frame(1, 3, og), now);
        assert!(reg.plane.is_some());
        reg.ingest(&frame(1, 4, gps(GpsFixType::GPS_FIX_TYPE_3D_FIX)), now);
        let ekf = |flags| {
            MavMessage::EKF_STATUS_REPORT(
                mavlink::dialects::ardupilotmega::EKF_STATUS_REPORT_DATA {
                    flags,
                    ..Default::default()
                },
            )
        };
        reg.ingest(
            &frame(
                1,
                5,
                ekf(EkfStatusFlags::EKF_ATTITUDE | EkfStatusFlags::EKF_CONST_POS_MODE),
            ),
            now,
        );
        let lp = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 1.0,
            ..Default::default()
        });
        reg.ingest(&frame(1, 6, lp.clone()), now);
        let v = reg.get(1).unwrap();
        assert!(v.position_ned(reg.plane.as_ref()).is_none());
        assert!(v.last_position.is_none(), "not a position sample");
        reg.ingest(
            &frame(
                1,
                7,
                ekf(EkfStatusFlags::EKF_ATTITUDE | EkfStatusFlags::EKF_POS_HORIZ_ABS),
            ),
            now,
        );
        reg.ingest(&frame(1, 8, lp), now);
        let v = reg.get(1).unwrap();
        let (p, _) = v.position_ned(reg.plane.as_ref()).unwrap();
        assert!((p.x - 1.0).abs() < 1e-6 && p.z == 0.0, "{p}");
        assert!(v.last_position.is_some());
    }

    #[tokio::test(start_paused = true)]
    async fn chunked_statustext_is_reassembled_and_prearm_kept() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let now = Instant::now();
        let text = |s: &str, id: u16, chunk_seq: u8| {
            MavMessage::STATUSTEXT(mavlink::dialects::ardupilotmega::STATUSTEXT_DATA {
                severity: mavlink::dialects::ardupilotmega::MavSeverity::MAV_SEVERITY_INFO,
                text: s.into(),
                id,
                chunk_seq,
            })
        };
        // As Rover sends it: 50 characters, then the rest, under one id.
        let long = "Requested rate for message ID 32 too fast. Increase SCHED_LOOP_RATE";
        reg.ingest(&frame(1, 0, text(&long[..50], 1, 0)), now);
        assert!(reg.get(1).unwrap().last_text.is_none());
        reg.ingest(&frame(1, 1, text(&long[50..], 1, 1)), now);
        assert_eq!(reg.get(1).unwrap().text_since(now), Some(long));
        reg.ingest(
            &frame(1, 2, text("PreArm: Need Position Estimate", 0, 0)),
            now,
        );
        reg.ingest(&frame(1, 3, text("AHRS: EKF3 active", 0, 0)), now);
        let v = reg.get(1).unwrap();
        assert_eq!(v.text_since(now), Some("AHRS: EKF3 active"));
        assert_eq!(v.prearm_since(now), Some("PreArm: Need Position Estimate"));
    }
    #[tokio::test(start_paused = true)]
    async fn any_frame_is_liveness_and_older_samples_are_discarded() {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "x".into()));
        let t0 = Instant::now();
        let local = |ms: u32, x: f32| {
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                x,
                ..Default::default()
            })
        };
        assert!(reg
            .get(1)
            .unwrap()
            .silence(t0, Duration::from_secs(3))
            .is_some());
        reg.ingest(&frame(1, 0, local(10_000, 1.0)), t0);
        let v = reg.get(1).unwrap();
        assert_eq!(v.last_frame, Some(t0));
        assert!(v.last_heartbeat.is_none(), "no heartbeat, yet alive");
        assert_eq!(
            v.silence(t0 + Duration::from_secs(3), Duration::from_secs(3)),
            None
        );
        assert!(v
            .silence(t0 + Duration::from_millis(3_100), Duration::from_secs(3))
            .unwrap()
            .contains("no frame for 3.1 s"));
        // Overtaken on the way (older) and duplicated (the same time): discarded; the boot
        // clock still learns from them.
        let t1 = t0 + Duration::from_millis(30);
        reg.ingest(&frame(1, 1, local(9_990, 2.0)), t1);
        reg.ingest(&frame(1, 2, local(10_000, 3.0)), t1);
        let v = reg.get(1).unwrap();
        assert_eq!(v.local.unwrap().p.x, 1.0);
        assert_eq!(v.local.unwrap().at, t0);
        assert_eq!(v.last_frame, Some(t1));
        reg.ingest(&frame(1, 3, local(10_020, 4.0)), t1);
        let v = reg.get(1).unwrap();
        assert_eq!(v.local.unwrap().p.x, 4.0);
        assert_eq!(
            v.local_time,
            Some(SampleTime {
                boot_ms: 10_020,
                arrival: t1
            })
        );
        assert_eq!(v.boot_clock.instant(10_000), Some(t0));
    }
}
