//! Telemetry: which messages each vehicle streams at which interval (simulated time), and
//! how each message is built from the vehicle's state.
//!
//! Defaults as observed on ArduPilot SITL: Copter streams nothing periodic but HEARTBEAT
//! until asked; Rover streams its status set at 1 Hz. MAV_CMD_SET_MESSAGE_INTERVAL sets one
//! message's interval (-1 stops it, 0 restores the default); REQUEST_DATA_STREAM sets a
//! group's rate (ArduPilot's grouping: EXTENDED_STATUS = SYS_STATUS, GPS_RAW_INT;
//! POSITION = GLOBAL_POSITION_INT, LOCAL_POSITION_NED; EXTRA1 = ATTITUDE; EXTRA2 = VFR_HUD;
//! EXTRA3 = SYSTEM_TIME, EKF_STATUS_REPORT; EXTENDED_STATUS also FENCE_STATUS, RC_CHANNELS =
//! RC_CHANNELS). Intervals are per vehicle, shared by all of its
//! clients (ArduPilot keeps them per link). HOME_POSITION and GPS_GLOBAL_ORIGIN are sent once
//! when the position estimate becomes ready, and on request (MAV_CMD_REQUEST_MESSAGE).
//!
//! Positions, as ArduPilot reports them while it starts:
//!
//! * Before the GPS fix: GLOBAL_POSITION_INT is sent with lat = lon = alt = relative_alt = 0
//!   (not a position), GPS_RAW_INT has no GPS (fix_type 0, eph/epv 65535).
//! * From the fix: GPS_RAW_INT fix_type 6 (what SITL's GPS reports), GLOBAL_POSITION_INT the
//!   world position; a boat's altitude reads relative to where it started until its EKF uses
//!   GPS (see `PlantConfig::rover_home_alt_quirk`), then above sea level, `relative_alt` =
//!   altitude - home's reported altitude.
//! * EKF_STATUS_REPORT: attitude, velocities, vertical position and constant-position mode
//!   (flags 167) before the position estimate, 831 after.
//! * LOCAL_POSITION_NED is relative to the vehicle's EKF origin and is not sent before there
//!   is one.
//!
//! HEARTBEAT.system_status: CRITICAL while a failsafe is on (Copter: the GCS failsafe set,
//! Rover: triggered), else Rover CALIBRATING while booting, STANDBY in HOLD, ACTIVE
//! otherwise (armed or not); Copter BOOT while booting, ACTIVE when armed and in the air,
//! STANDBY otherwise. EXTENDED_SYS_STATE (on request): Rover landed_state UNDEFINED; Copter
//! vtol_state MC with ON_GROUND / TAKEOFF / IN_AIR / LANDING.
//!
//! RC_CHANNELS: what SITL feeds with no transmitter (8 channels: 1500, 1500, throttle, 1500,
//! 1800, 1000, 1000, 1800; the throttle 1000 on the copter, 1500 on a boat; rssi 255);
//! Rover streams it at 1 Hz like its status set. FENCE_STATUS: only while a fence is
//! enabled (streamed then with the boats' status set), and once when a breach begins.

// SET_MODE, REQUEST_DATA_STREAM, BODY_NED frames and friends are deprecated in MAVLink but
// ArduPilot and pymavlink still use them: the emulator must speak them.
#![allow(deprecated)]

use ardupilot::{base_mode, GeoPlane, VehicleKind};
use controller::angle::{wrap_2pi, wrap_angle};
use mavlink::dialects::ardupilotmega::{
    CopterMode, EkfStatusFlags, FenceBreach, FenceMitigate, GpsFixType, MavAutopilot,
    MavLandedState, MavMessage, MavProtocolCapability, MavState, MavSysStatusSensor, MavVtolState,
    RoverMode, ATTITUDE_DATA, AUTOPILOT_VERSION_DATA, EKF_STATUS_REPORT_DATA,
    EXTENDED_SYS_STATE_DATA, FENCE_STATUS_DATA, GLOBAL_POSITION_INT_DATA, GPS_GLOBAL_ORIGIN_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HOME_POSITION_DATA, LOCAL_POSITION_NED_DATA,
    RC_CHANNELS_DATA, SYSTEM_TIME_DATA, SYS_STATUS_DATA, VFR_HUD_DATA,
};
use mavlink::MessageData;
use nalgebra::Vector3;

use super::axes::{euler_to_quaternion, flip_vertical, world_to_ned};
use super::fence::{FenceReport, ALT_MAX, ALT_MIN, CIRCLE, POLYGON};

/// Every message id [`build`] knows.
pub const PRODUCIBLE: [u32; 15] = [
    HEARTBEAT_DATA::ID,
    SYS_STATUS_DATA::ID,
    SYSTEM_TIME_DATA::ID,
    GPS_RAW_INT_DATA::ID,
    ATTITUDE_DATA::ID,
    LOCAL_POSITION_NED_DATA::ID,
    GLOBAL_POSITION_INT_DATA::ID,
    GPS_GLOBAL_ORIGIN_DATA::ID,
    VFR_HUD_DATA::ID,
    AUTOPILOT_VERSION_DATA::ID,
    EKF_STATUS_REPORT_DATA::ID,
    HOME_POSITION_DATA::ID,
    EXTENDED_SYS_STATE_DATA::ID,
    RC_CHANNELS_DATA::ID,
    FENCE_STATUS_DATA::ID,
];

/// Whether [`build`] can produce message `id`.
pub fn producible(id: u32) -> bool {
    PRODUCIBLE.contains(&id)
}

/// The messages of a REQUEST_DATA_STREAM group (ArduPilot's grouping), by MAV_DATA_STREAM id.
pub fn stream_group(stream_id: u8) -> &'static [u32] {
    match stream_id {
        0 => &[
            SYS_STATUS_DATA::ID,
            GPS_RAW_INT_DATA::ID,
            GLOBAL_POSITION_INT_DATA::ID,
            LOCAL_POSITION_NED_DATA::ID,
            ATTITUDE_DATA::ID,
            VFR_HUD_DATA::ID,
            SYSTEM_TIME_DATA::ID,
            EKF_STATUS_REPORT_DATA::ID,
            FENCE_STATUS_DATA::ID,
            RC_CHANNELS_DATA::ID,
        ],
        2 => &[
            SYS_STATUS_DATA::ID,
            GPS_RAW_INT_DATA::ID,
            FENCE_STATUS_DATA::ID,
        ],
        3 => &[RC_CHANNELS_DATA::ID],
        6 => &[GLOBAL_POSITION_INT_DATA::ID, LOCAL_POSITION_NED_DATA::ID],
        10 => &[ATTITUDE_DATA::ID],
        11 => &[VFR_HUD_DATA::ID],
        12 => &[SYSTEM_TIME_DATA::ID, EKF_STATUS_REPORT_DATA::ID],
        _ => &[],
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stream {
    id: u32,
    interval_s: f64,
    next_s: f64,
}

/// A vehicle's streamed messages and their intervals (simulated seconds).
#[derive(Debug, Clone, PartialEq)]
pub struct Streams {
    kind: VehicleKind,
    entries: Vec<Stream>,
}

impl Streams {
    /// ArduPilot's defaults for the kind.
    pub fn defaults(kind: VehicleKind) -> Self {
        let mut s = Self {
            kind,
            entries: Vec::new(),
        };
        for &id in &PRODUCIBLE {
            if let Some(interval) = Self::default_interval(kind, id) {
                s.set(id, Some(interval), 0.0);
            }
        }
        s
    }

    fn default_interval(kind: VehicleKind, id: u32) -> Option<f64> {
        match (kind, id) {
            (_, HEARTBEAT_DATA::ID) => Some(1.0),
            (
                VehicleKind::Rover,
                SYS_STATUS_DATA::ID
                | SYSTEM_TIME_DATA::ID
                | GPS_RAW_INT_DATA::ID
                | ATTITUDE_DATA::ID
                | LOCAL_POSITION_NED_DATA::ID
                | GLOBAL_POSITION_INT_DATA::ID
                | VFR_HUD_DATA::ID
                | EKF_STATUS_REPORT_DATA::ID
                | RC_CHANNELS_DATA::ID
                | FENCE_STATUS_DATA::ID,
            ) => Some(1.0),
            _ => None,
        }
    }

    /// Sets message `id`'s interval from now (`None` stops it). The first one goes out now.
    pub fn set(&mut self, id: u32, interval_s: Option<f64>, now: f64) {
        self.entries.retain(|e| e.id != id);
        if let Some(interval_s) = interval_s.filter(|i| i.is_finite() && *i > 0.0) {
            self.entries.push(Stream {
                id,
                interval_s,
                next_s: now,
            });
        }
    }

    /// Restores message `id`'s default interval.
    pub fn set_default(&mut self, id: u32, now: f64) {
        self.set(id, Self::default_interval(self.kind, id), now);
    }

    /// The interval of message `id` (s), `None` if not streamed.
    pub fn interval(&self, id: u32) -> Option<f64> {
        self.entries
            .iter()
            .find(|e| e.id == id)
            .map(|e| e.interval_s)
    }

    /// Appends the ids due at `now` to `out` and schedules their next times.
    pub fn due(&mut self, now: f64, out: &mut Vec<u32>) {
        for e in &mut self.entries {
            if now + 1e-9 >= e.next_s {
                out.push(e.id);
                e.next_s += e.interval_s;
                if e.next_s < now {
                    // Fell behind (a long step): skip, don't burst.
                    e.next_s = now + e.interval_s;
                }
            }
        }
    }
}

/// What telemetry is built from: one vehicle's state now.
#[derive(Debug, Clone)]
pub struct View<'a> {
    pub t: f64,
    pub kind: VehicleKind,
    pub mode: u32,
    pub armed: bool,
    /// Position estimate ready (EKF using GPS).
    pub ready: bool,
    /// Booting is over (the start-up mode applied).
    pub booted: bool,
    /// The GPS has a fix.
    pub gps_fix: bool,
    /// Altitudes read above sea level; `false`: relative to the start (a boat before its EKF
    /// uses GPS, with the home-altitude quirk).
    pub alt_msl: bool,
    /// The altitude the firmware reports for home (m above sea level), if it has one.
    pub home_alt_msl: Option<f64>,
    /// Resting on the ground (copter).
    pub on_ground: bool,
    /// A copter takeoff is under way.
    pub taking_off: bool,
    /// World position [north, east, up] (m).
    pub p: Vector3<f64>,
    /// World velocity [north, east, up] (m/s).
    pub v: Vector3<f64>,
    /// Roll, pitch, yaw (rad).
    pub attitude: Vector3<f64>,
    /// Roll, pitch, yaw rates (rad/s).
    pub rates: Vector3<f64>,
    pub origin: Option<Vector3<f64>>,
    pub home: Option<Vector3<f64>>,
    pub geo: &'a GeoPlane,
    /// An injected actuator fault is active now.
    pub actuator_fault: bool,
    /// Throttle, 0..1.
    pub throttle: f64,
    /// The RC throttle (channel 3) PWM the vehicle reads.
    pub rc_throttle_pwm: u16,
    /// A failsafe is on (HEARTBEAT reports CRITICAL).
    pub critical: bool,
    /// The fence's state, while a fence is enabled.
    pub fence: Option<FenceReport>,
}

fn boot_ms(t: f64) -> u32 {
    (t * 1000.0).max(0.0) as u32
}

fn sensors(kind: VehicleKind) -> MavSysStatusSensor {
    use MavSysStatusSensor as S;
    let mut s = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
        | S::MAV_SYS_STATUS_PREARM_CHECK
        | S::MAV_SYS_STATUS_SENSOR_PROPULSION;
    if kind == VehicleKind::Copter {
        s |= S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL;
    }
    s
}

/// The health bits of SYS_STATUS: GPS, AHRS and the pre-arm check are unhealthy until the
/// position estimate is ready; motor outputs and propulsion are unhealthy while an injected
/// actuator fault is active.
pub fn sensor_health(kind: VehicleKind, ready: bool, actuator_fault: bool) -> MavSysStatusSensor {
    use MavSysStatusSensor as S;
    let mut h = sensors(kind);
    if !ready {
        h &= !(S::MAV_SYS_STATUS_SENSOR_GPS
            | S::MAV_SYS_STATUS_AHRS
            | S::MAV_SYS_STATUS_PREARM_CHECK);
    }
    if actuator_fault {
        h &= !(S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | S::MAV_SYS_STATUS_SENSOR_PROPULSION);
    }
    h
}

/// HEARTBEAT.system_status as each firmware reports it.
fn system_status(view: &View<'_>) -> MavState {
    if view.critical {
        return MavState::MAV_STATE_CRITICAL;
    }
    match view.kind {
        VehicleKind::Rover if !view.booted => MavState::MAV_STATE_CALIBRATING,
        VehicleKind::Rover if view.mode == RoverMode::ROVER_MODE_HOLD as u32 => {
            MavState::MAV_STATE_STANDBY
        }
        VehicleKind::Rover => MavState::MAV_STATE_ACTIVE,
        VehicleKind::Copter if !view.booted => MavState::MAV_STATE_BOOT,
        VehicleKind::Copter if view.armed && !view.on_ground => MavState::MAV_STATE_ACTIVE,
        VehicleKind::Copter => MavState::MAV_STATE_STANDBY,
    }
}

/// EXTENDED_SYS_STATE.landed_state: Rover has none; Copter by ground contact and mode.
fn landed_state(view: &View<'_>) -> MavLandedState {
    let landing = view.mode == CopterMode::COPTER_MODE_LAND as u32;
    match view.kind {
        VehicleKind::Rover => MavLandedState::MAV_LANDED_STATE_UNDEFINED,
        VehicleKind::Copter if view.taking_off => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
        VehicleKind::Copter if view.on_ground || !view.armed => {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        }
        VehicleKind::Copter if landing => MavLandedState::MAV_LANDED_STATE_LANDING,
        VehicleKind::Copter => MavLandedState::MAV_LANDED_STATE_IN_AIR,
    }
}

/// The altitude the firmware reports now (m): above sea level, or relative to the start.
fn reported_alt(view: &View<'_>) -> f64 {
    if view.alt_msl {
        view.geo.origin().alt_m + view.p.z
    } else {
        view.p.z
    }
}

/// GLOBAL_POSITION_INT.hdg (cdeg, 0..35999).
fn heading_cdeg(view: &View<'_>) -> u16 {
    (wrap_2pi(view.attitude.z).to_degrees() * 100.0).round() as u16 % 36000
}

/// Builds message `id` for `view`; `None` when it cannot be produced now (a position
/// message before the position estimate, an unknown id).
pub fn build(id: u32, view: &View<'_>) -> Option<MavMessage> {
    let ms = boot_ms(view.t);
    let global = view.geo.to_global_int(&flip_vertical(&view.p));
    let msg = match id {
        HEARTBEAT_DATA::ID => MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: view.mode,
            mavtype: view.kind.mav_type(),
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: base_mode(view.kind, view.mode, view.armed),
            system_status: system_status(view),
            mavlink_version: 3,
        }),
        SYS_STATUS_DATA::ID => {
            let present = sensors(view.kind);
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: present,
                onboard_control_sensors_enabled: present,
                onboard_control_sensors_health: sensor_health(
                    view.kind,
                    view.ready,
                    view.actuator_fault,
                ),
                load: 100,
                voltage_battery: 12_600,
                current_battery: (view.throttle * 2000.0) as i16,
                battery_remaining: 100,
                ..Default::default()
            })
        }
        SYSTEM_TIME_DATA::ID => MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
            time_unix_usec: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_micros() as u64),
            time_boot_ms: ms,
        }),
        GPS_RAW_INT_DATA::ID if !view.gps_fix => MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            fix_type: GpsFixType::GPS_FIX_TYPE_NO_GPS,
            eph: u16::MAX,
            epv: u16::MAX,
            ..Default::default()
        }),
        GPS_RAW_INT_DATA::ID => {
            let speed = view.v.xy().norm();
            MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
                time_usec: (view.t * 1e6) as u64,
                lat: global.lat,
                lon: global.lon,
                alt: global.alt_mm,
                eph: 121,
                epv: 200,
                vel: (speed * 100.0) as u16,
                cog: if speed > 0.05 {
                    (wrap_2pi(view.v.y.atan2(view.v.x)).to_degrees() * 100.0) as u16
                } else {
                    0
                },
                fix_type: GpsFixType::GPS_FIX_TYPE_RTK_FIXED,
                satellites_visible: 10,
                ..Default::default()
            })
        }
        ATTITUDE_DATA::ID => MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: view.attitude.x as f32,
            pitch: view.attitude.y as f32,
            yaw: wrap_angle(view.attitude.z) as f32,
            rollspeed: view.rates.x as f32,
            pitchspeed: view.rates.y as f32,
            yawspeed: view.rates.z as f32,
        }),
        LOCAL_POSITION_NED_DATA::ID => {
            let origin = view.origin?;
            let ned = world_to_ned(&origin, &view.p);
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                x: ned.x as f32,
                y: ned.y as f32,
                z: ned.z as f32,
                vx: view.v.x as f32,
                vy: view.v.y as f32,
                vz: -view.v.z as f32,
            })
        }
        GLOBAL_POSITION_INT_DATA::ID if !view.gps_fix => {
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                hdg: heading_cdeg(view),
                ..Default::default()
            })
        }
        GLOBAL_POSITION_INT_DATA::ID => {
            let alt = reported_alt(view);
            // Without a home the firmware measures from where it stands.
            let home_alt = view.home_alt_msl.unwrap_or(alt - view.p.z);
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: ms,
                lat: global.lat,
                lon: global.lon,
                alt: (alt * 1000.0).round() as i32,
                relative_alt: ((alt - home_alt) * 1000.0).round() as i32,
                vx: (view.v.x * 100.0).round() as i16,
                vy: (view.v.y * 100.0).round() as i16,
                vz: (-view.v.z * 100.0).round() as i16,
                hdg: heading_cdeg(view),
            })
        }
        GPS_GLOBAL_ORIGIN_DATA::ID => {
            let g = view.geo.to_global_int(&flip_vertical(&view.origin?));
            MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
                latitude: g.lat,
                longitude: g.lon,
                altitude: g.alt_mm,
                time_usec: (view.t * 1e6) as u64,
            })
        }
        HOME_POSITION_DATA::ID => {
            let home = view.home?;
            let mut g = view.geo.to_global_int(&flip_vertical(&home));
            if let Some(alt) = view.home_alt_msl {
                g.alt_mm = (alt * 1000.0).round() as i32;
            }
            let ned = view
                .origin
                .map_or(Vector3::zeros(), |o| world_to_ned(&o, &home));
            let q = euler_to_quaternion(0.0, 0.0, 0.0);
            MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: g.lat,
                longitude: g.lon,
                altitude: g.alt_mm,
                x: ned.x as f32,
                y: ned.y as f32,
                z: ned.z as f32,
                q: q.map(|c| c as f32),
                time_usec: (view.t * 1e6) as u64,
                ..Default::default()
            })
        }
        VFR_HUD_DATA::ID => MavMessage::VFR_HUD(VFR_HUD_DATA {
            airspeed: view.v.norm() as f32,
            groundspeed: view.v.xy().norm() as f32,
            alt: (global.alt_mm as f32) / 1000.0,
            climb: view.v.z as f32,
            heading: (wrap_2pi(view.attitude.z).to_degrees().round() as i16) % 360,
            throttle: (view.throttle.clamp(0.0, 1.0) * 100.0).round() as u16,
        }),
        EKF_STATUS_REPORT_DATA::ID => {
            let flags = if view.ready {
                EkfStatusFlags::EKF_ATTITUDE
                    | EkfStatusFlags::EKF_VELOCITY_HORIZ
                    | EkfStatusFlags::EKF_VELOCITY_VERT
                    | EkfStatusFlags::EKF_POS_HORIZ_REL
                    | EkfStatusFlags::EKF_POS_HORIZ_ABS
                    | EkfStatusFlags::EKF_POS_VERT_ABS
                    | EkfStatusFlags::EKF_PRED_POS_HORIZ_REL
                    | EkfStatusFlags::EKF_PRED_POS_HORIZ_ABS
            } else {
                EkfStatusFlags::EKF_ATTITUDE
                    | EkfStatusFlags::EKF_VELOCITY_HORIZ
                    | EkfStatusFlags::EKF_VELOCITY_VERT
                    | EkfStatusFlags::EKF_POS_VERT_ABS
                    | EkfStatusFlags::EKF_CONST_POS_MODE
            };
            MavMessage::EKF_STATUS_REPORT(EKF_STATUS_REPORT_DATA {
                velocity_variance: 0.02,
                pos_horiz_variance: 0.02,
                pos_vert_variance: 0.02,
                compass_variance: 0.02,
                terrain_alt_variance: 0.0,
                flags,
                airspeed_variance: 0.0,
            })
        }
        EXTENDED_SYS_STATE_DATA::ID => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: match view.kind {
                VehicleKind::Rover => MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                VehicleKind::Copter => MavVtolState::MAV_VTOL_STATE_MC,
            },
            landed_state: landed_state(view),
        }),
        RC_CHANNELS_DATA::ID => MavMessage::RC_CHANNELS(RC_CHANNELS_DATA {
            time_boot_ms: ms,
            chancount: 8,
            chan1_raw: 1500,
            chan2_raw: 1500,
            chan3_raw: view.rc_throttle_pwm,
            chan4_raw: 1500,
            chan5_raw: 1800,
            chan6_raw: 1000,
            chan7_raw: 1000,
            chan8_raw: 1800,
            rssi: 255,
            ..Default::default()
        }),
        FENCE_STATUS_DATA::ID => {
            let f = view.fence?;
            let breach_type = if f.breached & (CIRCLE | POLYGON) != 0 {
                FenceBreach::FENCE_BREACH_BOUNDARY
            } else if f.breached & ALT_MAX != 0 {
                FenceBreach::FENCE_BREACH_MAXALT
            } else if f.breached & ALT_MIN != 0 {
                FenceBreach::FENCE_BREACH_MINALT
            } else {
                FenceBreach::FENCE_BREACH_NONE
            };
            MavMessage::FENCE_STATUS(FENCE_STATUS_DATA {
                breach_time: f.breach_time_ms,
                breach_count: f.breach_count,
                breach_status: u8::from(f.breached != 0),
                breach_type,
                breach_mitigation: FenceMitigate::FENCE_MITIGATE_NONE,
            })
        }
        AUTOPILOT_VERSION_DATA::ID => MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
            // 4.6.0, FIRMWARE_VERSION_TYPE_OFFICIAL.
            flight_sw_version: (4 << 24) | (6 << 16) | 255,
            vendor_id: 0x1209,
            product_id: 0x5741,
            ..Default::default()
        }),
        _ => return None,
    };
    Some(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copter_streams_only_heartbeat_rover_its_status_set() {
        let mut c = Streams::defaults(VehicleKind::Copter);
        let mut out = Vec::new();
        c.due(0.0, &mut out);
        assert_eq!(out, vec![HEARTBEAT_DATA::ID]);
        let r = Streams::defaults(VehicleKind::Rover);
        assert_eq!(r.interval(LOCAL_POSITION_NED_DATA::ID), Some(1.0));
    }

    #[test]
    fn intervals_schedule_without_bursts() {
        let mut s = Streams::defaults(VehicleKind::Copter);
        s.set(LOCAL_POSITION_NED_DATA::ID, Some(0.1), 0.0);
        let mut n = 0;
        let mut out = Vec::new();
        for k in 0..=200 {
            out.clear();
            s.due(k as f64 * 0.005, &mut out);
            n += out
                .iter()
                .filter(|&&i| i == LOCAL_POSITION_NED_DATA::ID)
                .count();
        }
        assert_eq!(n, 11);
        s.set(LOCAL_POSITION_NED_DATA::ID, None, 1.0);
        assert_eq!(s.interval(LOCAL_POSITION_NED_DATA::ID), None);
        s.set_default(HEARTBEAT_DATA::ID, 1.0);
        assert_eq!(s.interval(HEARTBEAT_DATA::ID), Some(1.0));
    }

    #[test]
    fn health_bits_tell_the_truth() {
        let ok = sensor_health(VehicleKind::Copter, true, false);
        assert!(ok.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS));
        let faulty = sensor_health(VehicleKind::Copter, true, true);
        assert!(!faulty.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS));
        let booting = sensor_health(VehicleKind::Rover, false, false);
        assert!(!booting.contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS));
    }
}
