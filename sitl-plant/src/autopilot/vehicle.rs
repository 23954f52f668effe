//! One vehicle's autopilot as ArduPilot Rover (boat frame) or Copter presents it on the wire:
//! flight modes, arming and its readiness checks, command handling with a COMMAND_ACK for
//! every command, guided targets and their time-outs, parameters and stream requests.
//!
//! This module decides *what* the vehicle does ([`Autopilot::demand`]); `guidance` decides how
//! the actuators do it, `telemetry` builds what it reports.
//!
//! Behaviour that mirrors ArduPilot (see `architecture.md`, "Observed on real ArduPilot SITL"):
//!
//! * Modes by SET_MODE or MAV_CMD_DO_SET_MODE (param1 with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
//!   param2 = custom mode); both are answered with COMMAND_ACK(DO_SET_MODE). Modes that need a
//!   position (GUIDED, LOITER, RTL, BRAKE) are refused (FAILED + STATUSTEXT "Mode change
//!   failed: GUIDED requires position") until the position estimate is ready.
//! * Arming (400) is refused with MAV_RESULT_FAILED and "PreArm: Need Position Estimate" until
//!   ready (ArduPilot answers a failed arm with FAILED, not DENIED); force (param2 = 21196)
//!   skips the check. A flying copter refuses to disarm unless forced.
//! * Copter takeoff (22, param7 = altitude above home) needs GUIDED or LOITER, armed, landed.
//!   Rover answers 22 with UNSUPPORTED.
//! * SET_POSITION_TARGET_LOCAL_NED in GUIDED only, type_mask read like each firmware reads it
//!   (Copter: any ignore bit of a group ignores the group, so 0x09E7 stops the copter; Rover:
//!   speed = |(vx, vy)|, heading from `yaw` if given, the sign of vx picks reverse; a mask
//!   that uses acceleration is rejected with a STATUSTEXT on every message).
//! * SET_ATTITUDE_TARGET in GUIDED. Copter: roll/pitch/yaw from the quaternion (yaw rate when
//!   bit 0x04 is clear); thrust is a climb-rate demand (0.5 = hold, 1 = WPNAV_SPEED_UP,
//!   0 = -WPNAV_SPEED_DN) unless GUID_OPTIONS bit 3 is set, then thrust x thrust_max.
//!   Rover: heading (or yaw rate) and speed = thrust x WP_SPEED.
//! * Time-outs: velocity and acceleration targets after `velocity_timeout_s` (3 s; the
//!   vehicle then stops and holds), attitude targets after `attitude_timeout_s` (1 s; the
//!   copter levels and holds its altitude, a boat stops), MANUAL_CONTROL after
//!   `manual_timeout_s` (3 s, RC_OVERRIDE_TIME; forces go to zero).
//!
//! The `force` profile (USV): MANUAL mode + MANUAL_CONTROL, like sticks on a real Rover in
//! MANUAL. x = surge, y = sway (starboard positive), r = yaw (clockwise positive), each
//! normalised to [-1000, 1000] against `PlantConfig::usv_tau_max` (default 100 N, 80 N,
//! 30 N m): tau = [x / 1000 * tau_max_u, y / 1000 * tau_max_v, r / 1000 * tau_max_r], values
//! outside [-1000, 1000] are clamped, INT16_MAX (MAVLink's "unused") reads as 0. z and the
//! buttons are ignored.

// SET_MODE, REQUEST_DATA_STREAM, BODY_NED frames and friends are deprecated in MAVLink but
// ArduPilot and pymavlink still use them: the emulator must speak them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, MavSeverity,
    PositionTargetTypemask, COMMAND_ACK_DATA, MESSAGE_INTERVAL_DATA, PARAM_VALUE_DATA,
    SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA, STATUSTEXT_DATA,
};
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};

use super::config::{LocalOrigin, PlantConfig};
use super::frame::{body_to_ne, flip_vertical, ned_to_world, quaternion_to_euler};
use super::guidance::{CopterDemand, RoverDemand, Vertical, YawCmd};
use super::params::Params;
use super::telemetry::{self, id, Streams};

/// Identifies one connected client (a TCP connection or the UDP peer) of a vehicle.
pub type ClientId = u64;

/// The magic param2 of MAV_CMD_COMPONENT_ARM_DISARM that skips the checks.
pub const FORCE_ARM_MAGIC: f32 = 21196.0;

/// Which firmware the vehicle pretends to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// ArduPilot Rover, boat frame (MAV_TYPE_SURFACE_BOAT).
    Rover,
    /// ArduPilot Copter, quad (MAV_TYPE_QUADROTOR).
    Copter,
}

/// ArduPilot Rover custom modes.
pub mod rover_mode {
    pub const MANUAL: u32 = 0;
    pub const HOLD: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 11;
    pub const GUIDED: u32 = 15;
}

/// ArduPilot Copter custom modes.
pub mod copter_mode {
    pub const STABILIZE: u32 = 0;
    pub const ALT_HOLD: u32 = 2;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 6;
    pub const LAND: u32 = 9;
    pub const BRAKE: u32 = 17;
}

/// The name ArduPilot gives mode `mode`, `None` for modes this plant does not implement.
pub fn mode_name(kind: VehicleKind, mode: u32) -> Option<&'static str> {
    match kind {
        VehicleKind::Rover => match mode {
            rover_mode::MANUAL => Some("MANUAL"),
            rover_mode::HOLD => Some("HOLD"),
            rover_mode::LOITER => Some("LOITER"),
            rover_mode::RTL => Some("RTL"),
            rover_mode::GUIDED => Some("GUIDED"),
            _ => None,
        },
        VehicleKind::Copter => match mode {
            copter_mode::STABILIZE => Some("STABILIZE"),
            copter_mode::ALT_HOLD => Some("ALT_HOLD"),
            copter_mode::GUIDED => Some("GUIDED"),
            copter_mode::LOITER => Some("LOITER"),
            copter_mode::RTL => Some("RTL"),
            copter_mode::LAND => Some("LAND"),
            copter_mode::BRAKE => Some("BRAKE"),
            _ => None,
        },
    }
}

fn requires_position(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Rover => matches!(
            mode,
            rover_mode::GUIDED | rover_mode::LOITER | rover_mode::RTL
        ),
        VehicleKind::Copter => matches!(
            mode,
            copter_mode::GUIDED | copter_mode::LOITER | copter_mode::RTL | copter_mode::BRAKE
        ),
    }
}

fn is_guided(kind: VehicleKind, mode: u32) -> bool {
    match kind {
        VehicleKind::Rover => mode == rover_mode::GUIDED,
        VehicleKind::Copter => mode == copter_mode::GUIDED,
    }
}

/// HEARTBEAT.base_mode as ArduPilot reports it.
pub fn base_mode(kind: VehicleKind, mode: u32, armed: bool) -> MavModeFlag {
    use MavModeFlag as F;
    let mut f = F::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    match kind {
        VehicleKind::Copter => {
            f |= F::MAV_MODE_FLAG_STABILIZE_ENABLED | F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED;
            if matches!(
                mode,
                copter_mode::GUIDED | copter_mode::LOITER | copter_mode::RTL | copter_mode::BRAKE
            ) {
                f |= F::MAV_MODE_FLAG_GUIDED_ENABLED;
            }
        }
        VehicleKind::Rover => match mode {
            rover_mode::MANUAL => f |= F::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
            rover_mode::HOLD => f |= F::MAV_MODE_FLAG_STABILIZE_ENABLED,
            _ => f |= F::MAV_MODE_FLAG_STABILIZE_ENABLED | F::MAV_MODE_FLAG_GUIDED_ENABLED,
        },
    }
    if armed {
        f |= F::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    f
}

/// Where a reply goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dest {
    /// Every client of the vehicle (HEARTBEAT, STATUSTEXT, PARAM_VALUE, streams).
    All,
    /// Only the client that asked (COMMAND_ACK, requested messages).
    Client(ClientId),
}

/// What the autopilot wants sent.
// Actions live briefly in a reused buffer; boxing every message would cost an allocation each.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Send {
        dest: Dest,
        msg: MavMessage,
    },
    /// A telemetry message built from the vehicle's current state.
    Telemetry {
        dest: Dest,
        id: u32,
    },
}

/// The vehicle's kinematic state the autopilot sees (world frame, altitude up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub yaw: f64,
    /// Resting on the ground (copter with ground contact at altitude 0).
    pub on_ground: bool,
}

/// A guided (or manual) target, world frame, altitude up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    None,
    RoverSpeedHeading {
        speed: f64,
        heading: f64,
    },
    RoverSpeedTurnRate {
        speed: f64,
        rate: f64,
    },
    RoverPosition {
        ne: Vector2<f64>,
    },
    RoverStop {
        heading: f64,
    },
    UsvForce {
        tau: Vector3<f64>,
    },
    CopterPosition {
        p: Vector3<f64>,
        v_ff: Vector3<f64>,
        yaw: YawCmd,
    },
    CopterVelocity {
        v: Vector3<f64>,
        a_ff: Vector3<f64>,
        yaw: YawCmd,
    },
    CopterAccel {
        a: Vector3<f64>,
        yaw: YawCmd,
    },
    CopterAttitude {
        roll: f64,
        pitch: f64,
        yaw: YawCmd,
        vertical: Vertical,
    },
}

/// What the guidance loops run this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    Rover(RoverDemand),
    Copter(CopterDemand),
}

/// Time-outs of the guided targets (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    pub velocity_s: f64,
    pub attitude_s: f64,
    pub manual_s: f64,
}

/// One vehicle's autopilot state.
#[derive(Debug, Clone)]
pub struct Autopilot {
    pub kind: VehicleKind,
    pub sysid: u8,
    pub mode: u32,
    pub armed: bool,
    /// Position estimate ready (EKF using GPS).
    pub ready: bool,
    /// EKF origin, world frame.
    pub origin: Option<Vector3<f64>>,
    /// Home, world frame.
    pub home: Option<Vector3<f64>>,
    pub setpoint: Setpoint,
    /// When the setpoint times out (simulated s).
    expiry: Option<f64>,
    /// LOITER / BRAKE / LAND hold point, GUIDED entry point.
    anchor: Option<Vector3<f64>>,
    /// A takeoff is in progress to this altitude (world up, m).
    takeoff_alt: Option<f64>,
    rtl_landing: bool,
    landed_since: Option<f64>,
    pub params: Params,
    pub streams: Streams,
    ready_after_s: f64,
    local_origin: LocalOrigin,
    timeouts: Timeouts,
    tau_max: Vector3<f64>,
    thrust_max: f64,
}

fn ack(header: &MavHeader, command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: header.system_id.min(255) as u8,
        target_component: header.component_id,
    })
}

/// A STATUSTEXT (text cut at 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut end = text.len().min(50);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text[..end].into(),
        id: 0,
        chunk_seq: 0,
    })
}

fn say(out: &mut Vec<Action>, severity: MavSeverity, text: &str) {
    out.push(Action::Send {
        dest: Dest::All,
        msg: statustext(severity, text),
    });
}

/// A command from COMMAND_LONG or COMMAND_INT.
#[derive(Debug, Clone, Copy)]
struct Command {
    cmd: MavCmd,
    p: [f32; 7],
}

impl Autopilot {
    /// Instance `index` of kind `kind`, booting at t = 0.
    pub fn new(kind: VehicleKind, index: usize, cfg: &PlantConfig) -> Self {
        let sysid = cfg.sysid_base.saturating_add(index.min(254) as u8);
        Self {
            kind,
            sysid,
            mode: match kind {
                VehicleKind::Rover => rover_mode::MANUAL,
                VehicleKind::Copter => copter_mode::STABILIZE,
            },
            armed: false,
            ready: false,
            origin: None,
            home: None,
            setpoint: Setpoint::None,
            expiry: None,
            anchor: None,
            takeoff_alt: None,
            rtl_landing: false,
            landed_since: None,
            params: Params::defaults(kind, sysid),
            streams: Streams::defaults(kind),
            ready_after_s: cfg.ready_after_s,
            local_origin: cfg.local_origin,
            timeouts: Timeouts {
                velocity_s: cfg.velocity_timeout_s,
                attitude_s: cfg.attitude_timeout_s,
                manual_s: cfg.manual_timeout_s,
            },
            tau_max: cfg.usv_tau_max,
            thrust_max: cfg.uav_thrust_max_n,
        }
    }

    /// Whether the copter is in the air.
    fn airborne(&self, kin: &Kinematics) -> bool {
        self.kind == VehicleKind::Copter && !kin.on_ground
    }

    /// Per-step housekeeping at simulated time `t`: readiness, target time-outs, takeoff and
    /// landing progress.
    pub fn tick(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        if !self.ready && t >= self.ready_after_s {
            self.ready = true;
            let origin = match self.local_origin {
                LocalOrigin::Ekf => kin.p,
                LocalOrigin::World => Vector3::zeros(),
            };
            self.origin = Some(origin);
            self.home = Some(kin.p);
            say(
                out,
                MavSeverity::MAV_SEVERITY_INFO,
                "EKF3 IMU0 is using GPS",
            );
            for id in [id::GPS_GLOBAL_ORIGIN, id::HOME_POSITION] {
                out.push(Action::Telemetry {
                    dest: Dest::All,
                    id,
                });
            }
        }
        if self.expiry.is_some_and(|e| t > e) {
            self.expiry = None;
            self.setpoint = match self.setpoint {
                Setpoint::RoverSpeedHeading { .. } | Setpoint::RoverSpeedTurnRate { .. } => {
                    Setpoint::RoverStop { heading: kin.yaw }
                }
                Setpoint::UsvForce { .. } => Setpoint::None,
                Setpoint::CopterVelocity { .. } | Setpoint::CopterAccel { .. } => {
                    Setpoint::CopterPosition {
                        p: kin.p,
                        v_ff: Vector3::zeros(),
                        yaw: YawCmd::Hold,
                    }
                }
                Setpoint::CopterAttitude { .. } => Setpoint::CopterAttitude {
                    roll: 0.0,
                    pitch: 0.0,
                    yaw: YawCmd::Rate(0.0),
                    vertical: Vertical::ClimbRate(0.0),
                },
                other => other,
            };
        }
        if self.kind != VehicleKind::Copter {
            return;
        }
        if let Some(alt) = self.takeoff_alt {
            if kin.p.z >= alt - 0.3 || !self.armed {
                self.takeoff_alt = None;
            }
        }
        if self.mode == copter_mode::RTL && !self.rtl_landing {
            if let Some(home) = self.home {
                if (home.xy() - kin.p.xy()).norm() < 1.0 && kin.v.xy().norm() < 0.5 {
                    self.rtl_landing = true;
                }
            }
        }
        let landing =
            self.mode == copter_mode::LAND || (self.mode == copter_mode::RTL && self.rtl_landing);
        if self.armed && landing && kin.on_ground {
            let since = *self.landed_since.get_or_insert(t);
            if t - since >= 1.0 {
                self.disarm();
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_INFO,
                    "Land complete, disarming",
                );
            }
        } else {
            self.landed_since = None;
        }
    }

    fn disarm(&mut self) {
        self.armed = false;
        self.takeoff_alt = None;
        self.landed_since = None;
        self.setpoint = Setpoint::None;
        self.expiry = None;
    }

    /// What the loops should do now.
    pub fn demand(&self, kin: &Kinematics) -> Demand {
        match self.kind {
            VehicleKind::Rover => Demand::Rover(self.rover_demand(kin)),
            VehicleKind::Copter => Demand::Copter(self.copter_demand(kin)),
        }
    }

    fn rover_demand(&self, kin: &Kinematics) -> RoverDemand {
        if !self.armed {
            return RoverDemand::Off;
        }
        let speed = self.params.get("WP_SPEED", 3.0);
        let radius = self.params.get("WP_RADIUS", 2.0);
        let hold_at = |p: Option<Vector3<f64>>| RoverDemand::Position {
            ne: p.unwrap_or(kin.p).xy(),
            speed,
            radius,
        };
        match self.mode {
            rover_mode::MANUAL => match self.setpoint {
                Setpoint::UsvForce { tau } => RoverDemand::Tau(tau),
                _ => RoverDemand::Off,
            },
            rover_mode::LOITER => hold_at(self.anchor),
            rover_mode::RTL => hold_at(self.home),
            rover_mode::GUIDED => match self.setpoint {
                Setpoint::RoverSpeedHeading { speed, heading } => {
                    RoverDemand::SpeedHeading { speed, heading }
                }
                Setpoint::RoverSpeedTurnRate { speed, rate } => {
                    RoverDemand::SpeedTurnRate { speed, rate }
                }
                Setpoint::RoverPosition { ne } => RoverDemand::Position { ne, speed, radius },
                Setpoint::RoverStop { heading } => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading,
                },
                _ => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading: kin.yaw,
                },
            },
            _ => RoverDemand::Off,
        }
    }

    fn copter_demand(&self, kin: &Kinematics) -> CopterDemand {
        if !self.armed {
            return CopterDemand::Idle;
        }
        let attitude_target = matches!(self.setpoint, Setpoint::CopterAttitude { .. })
            && self.mode == copter_mode::GUIDED;
        if kin.on_ground && self.takeoff_alt.is_none() && !attitude_target {
            // Landed: motors idle until a takeoff (or an attitude target) lifts it.
            return CopterDemand::Idle;
        }
        let hold = |p: Option<Vector3<f64>>| CopterDemand::Position {
            p: p.unwrap_or(kin.p),
            v_ff: Vector3::zeros(),
            yaw: YawCmd::Hold,
        };
        let land_rate = self.params.get("LAND_SPEED", 50.0) / 100.0;
        match self.mode {
            copter_mode::GUIDED => match self.setpoint {
                Setpoint::CopterPosition { p, v_ff, yaw } => {
                    CopterDemand::Position { p, v_ff, yaw }
                }
                Setpoint::CopterVelocity { v, a_ff, yaw } => {
                    CopterDemand::Velocity { v, a_ff, yaw }
                }
                Setpoint::CopterAccel { a, yaw } => CopterDemand::Accel { a, yaw },
                Setpoint::CopterAttitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                } => CopterDemand::Attitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                },
                _ => hold(self.anchor),
            },
            copter_mode::LOITER | copter_mode::BRAKE => hold(self.anchor),
            copter_mode::LAND => CopterDemand::Descend {
                ne: self.anchor.unwrap_or(kin.p).xy(),
                rate: land_rate,
            },
            copter_mode::RTL => {
                let home = self.home.unwrap_or(kin.p);
                if self.rtl_landing {
                    CopterDemand::Descend {
                        ne: home.xy(),
                        rate: land_rate,
                    }
                } else {
                    let rtl_alt = home.z + self.params.get("RTL_ALT", 1500.0) / 100.0;
                    let alt = self.anchor.map_or(kin.p.z, |a| a.z).max(rtl_alt);
                    hold(Some(Vector3::new(home.x, home.y, alt)))
                }
            }
            // STABILIZE / ALT_HOLD without sticks: level, hold the altitude.
            _ => CopterDemand::Attitude {
                roll: 0.0,
                pitch: 0.0,
                yaw: YawCmd::Hold,
                vertical: Vertical::ClimbRate(0.0),
            },
        }
    }

    /// Handles one message from client `client` at simulated time `t`.
    pub fn handle(
        &mut self,
        t: f64,
        kin: &Kinematics,
        client: ClientId,
        header: &MavHeader,
        msg: &MavMessage,
        out: &mut Vec<Action>,
    ) {
        if let Some(target) = mavlink::Message::target_system_id(msg) {
            if target != 0 && target != self.sysid {
                return;
            }
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                let cmd = Command {
                    cmd: c.command,
                    p: [
                        c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                    ],
                };
                self.command(t, kin, client, header, cmd, out);
            }
            MavMessage::COMMAND_INT(c) => {
                let cmd = Command {
                    cmd: c.command,
                    p: [
                        c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                    ],
                };
                self.command(t, kin, client, header, cmd, out);
            }
            MavMessage::SET_MODE(m) => {
                let result = if m
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    self.try_set_mode(m.custom_mode, kin, out)
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "SET_MODE needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
                    );
                    MavResult::MAV_RESULT_FAILED
                };
                out.push(Action::Send {
                    dest: Dest::Client(client),
                    msg: ack(header, MavCmd::MAV_CMD_DO_SET_MODE, result),
                });
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) if is_guided(self.kind, self.mode) => {
                match self.kind {
                    VehicleKind::Rover => self.rover_position_target(t, kin, sp, out),
                    VehicleKind::Copter => self.copter_position_target(t, kin, sp),
                }
            }
            MavMessage::SET_ATTITUDE_TARGET(at) if is_guided(self.kind, self.mode) => {
                self.attitude_target(t, at);
            }
            MavMessage::MANUAL_CONTROL(mc)
                if mc.target == self.sysid
                    && self.kind == VehicleKind::Rover
                    && self.mode == rover_mode::MANUAL =>
            {
                let axis = |v: i16, max: f64| {
                    if v == i16::MAX {
                        0.0
                    } else {
                        f64::from(v).clamp(-1000.0, 1000.0) / 1000.0 * max
                    }
                };
                let tau = Vector3::new(
                    axis(mc.x, self.tau_max.x),
                    axis(mc.y, self.tau_max.y),
                    axis(mc.r, self.tau_max.z),
                );
                self.setpoint = Setpoint::UsvForce { tau };
                self.expiry = Some(t + self.timeouts.manual_s);
            }
            MavMessage::PARAM_SET(ps) => {
                let name = ps.param_id.to_str().unwrap_or("").to_owned();
                if let Some(index) = self.params.set(&name, ps.param_value) {
                    self.push_param(index, Dest::All, out);
                }
            }
            MavMessage::PARAM_REQUEST_READ(pr) => {
                let index = if pr.param_index >= 0 {
                    Some(pr.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    let name = pr.param_id.to_str().unwrap_or("");
                    self.params.find(name).map(|(i, _)| i)
                };
                if let Some(index) = index {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for index in 0..self.params.len() {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::REQUEST_DATA_STREAM(rs) => {
                let rate = f64::from(rs.req_message_rate);
                let interval = (rs.start_stop != 0 && rate > 0.0).then(|| 1.0 / rate);
                for &id in telemetry::stream_group(rs.req_stream_id as u8) {
                    self.streams.set(id, interval, t);
                }
            }
            _ => {}
        }
    }

    fn push_param(&self, index: usize, dest: Dest, out: &mut Vec<Action>) {
        if let Some(p) = self.params.by_index(index) {
            out.push(Action::Send {
                dest,
                msg: MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                    param_value: p.value,
                    param_count: self.params.len() as u16,
                    param_index: index as u16,
                    param_id: p.name.into(),
                    param_type: p.kind,
                }),
            });
        }
    }

    /// Sets `mode` or explains why not (STATUSTEXT). ACCEPTED or FAILED.
    fn try_set_mode(&mut self, mode: u32, kin: &Kinematics, out: &mut Vec<Action>) -> MavResult {
        let Some(name) = mode_name(self.kind, mode) else {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mode change to {mode} failed: unsupported mode"),
            );
            return MavResult::MAV_RESULT_FAILED;
        };
        if requires_position(self.kind, mode) && !self.ready {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Mode change failed: {name} requires position"),
            );
            return MavResult::MAV_RESULT_FAILED;
        }
        if self.mode != mode {
            self.mode = mode;
            self.setpoint = match self.kind {
                VehicleKind::Rover if mode == rover_mode::GUIDED => {
                    Setpoint::RoverStop { heading: kin.yaw }
                }
                _ => Setpoint::None,
            };
            self.expiry = None;
            self.anchor = Some(kin.p);
            self.rtl_landing = false;
            if mode == copter_mode::LAND || mode == copter_mode::RTL {
                self.takeoff_alt = None;
            }
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn command(
        &mut self,
        t: f64,
        kin: &Kinematics,
        client: ClientId,
        header: &MavHeader,
        c: Command,
        out: &mut Vec<Action>,
    ) {
        use MavResult::*;
        let reply_to = Dest::Client(client);
        let mut after: Vec<Action> = Vec::new();
        let result = match c.cmd {
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if (c.p[0] as u32)
                    & u32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits())
                    != 0
                {
                    self.try_set_mode(c.p[1] as u32, kin, out)
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "DO_SET_MODE needs param1 = 1 (custom mode)",
                    );
                    MAV_RESULT_FAILED
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm_disarm(kin, c, out),
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff(kin, f64::from(c.p[6]), out),
            MavCmd::MAV_CMD_NAV_LAND if self.kind == VehicleKind::Copter => {
                self.try_set_mode(copter_mode::LAND, kin, out)
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                let rtl = match self.kind {
                    VehicleKind::Rover => rover_mode::RTL,
                    VehicleKind::Copter => copter_mode::RTL,
                };
                self.try_set_mode(rtl, kin, out)
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = c.p[0] as u32;
                let interval_us = c.p[1];
                if !telemetry::producible(id) {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("SET_MESSAGE_INTERVAL: cannot stream message {id}"),
                    );
                    MAV_RESULT_FAILED
                } else {
                    if interval_us < 0.0 {
                        self.streams.set(id, None, t);
                    } else if interval_us == 0.0 {
                        self.streams.set_default(id, t);
                    } else {
                        self.streams.set(id, Some(f64::from(interval_us) / 1e6), t);
                    }
                    MAV_RESULT_ACCEPTED
                }
            }
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = c.p[0] as u32;
                let interval_us = self
                    .streams
                    .interval(id)
                    .map_or(-1, |s| (s * 1e6).round() as i32);
                after.push(Action::Send {
                    dest: reply_to,
                    msg: MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                        interval_us: if telemetry::producible(id) {
                            interval_us
                        } else {
                            0
                        },
                        message_id: id as u16,
                    }),
                });
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = c.p[0] as u32;
                self.request_message(id, reply_to, &mut after, out)
            }
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                after.push(Action::Telemetry {
                    dest: reply_to,
                    id: id::AUTOPILOT_VERSION,
                });
                MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                self.request_message(id::HOME_POSITION, reply_to, &mut after, out)
            }
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let speed = c.p[1];
                if speed > 0.0 {
                    match self.kind {
                        VehicleKind::Rover => self.params.set("WP_SPEED", speed),
                        VehicleKind::Copter => self.params.set("WPNAV_SPEED", speed * 100.0),
                    };
                    MAV_RESULT_ACCEPTED
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "DO_CHANGE_SPEED: speed must be positive",
                    );
                    MAV_RESULT_FAILED
                }
            }
            other => {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Unsupported command {}", other as u32),
                );
                MAV_RESULT_UNSUPPORTED
            }
        };
        out.push(Action::Send {
            dest: reply_to,
            msg: ack(header, c.cmd, result),
        });
        out.extend(after);
    }

    fn request_message(
        &self,
        id: u32,
        dest: Dest,
        after: &mut Vec<Action>,
        out: &mut Vec<Action>,
    ) -> MavResult {
        let available = match id {
            id::HOME_POSITION => self.home.is_some(),
            id::GPS_GLOBAL_ORIGIN | id::LOCAL_POSITION_NED => self.origin.is_some(),
            id::GLOBAL_POSITION_INT => self.ready,
            other => telemetry::producible(other),
        };
        if available {
            after.push(Action::Telemetry { dest, id });
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("REQUEST_MESSAGE: message {id} not available"),
            );
            MavResult::MAV_RESULT_FAILED
        }
    }

    fn arm_disarm(&mut self, kin: &Kinematics, c: Command, out: &mut Vec<Action>) -> MavResult {
        let force = c.p[1] == FORCE_ARM_MAGIC;
        if c.p[0] == 1.0 {
            if self.armed {
                return MavResult::MAV_RESULT_ACCEPTED;
            }
            if !force && !self.ready {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "PreArm: Need Position Estimate",
                );
                return MavResult::MAV_RESULT_FAILED;
            }
            if self.kind == VehicleKind::Copter
                && matches!(self.mode, copter_mode::RTL | copter_mode::LAND)
            {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Arm: Mode not armable",
                );
                return MavResult::MAV_RESULT_FAILED;
            }
            self.armed = true;
            self.anchor = Some(kin.p);
            if self.kind == VehicleKind::Copter && self.ready {
                // ArduCopter resets home on arming.
                self.home = Some(kin.p);
            }
            MavResult::MAV_RESULT_ACCEPTED
        } else if c.p[0] == 0.0 {
            if self.armed && self.airborne(kin) && !force {
                say(
                    out,
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Disarm refused: vehicle is flying",
                );
                return MavResult::MAV_RESULT_FAILED;
            }
            self.disarm();
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                "ARM_DISARM: param1 must be 0 or 1",
            );
            MavResult::MAV_RESULT_FAILED
        }
    }

    fn takeoff(&mut self, kin: &Kinematics, alt: f64, out: &mut Vec<Action>) -> MavResult {
        if self.kind != VehicleKind::Copter {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                "Unsupported command 22 (NAV_TAKEOFF)",
            );
            return MavResult::MAV_RESULT_UNSUPPORTED;
        }
        let refuse = |out: &mut Vec<Action>, why: &str| {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Takeoff refused: {why}"),
            );
            MavResult::MAV_RESULT_FAILED
        };
        if !self.armed {
            return refuse(out, "not armed");
        }
        if !matches!(self.mode, copter_mode::GUIDED | copter_mode::LOITER) {
            return refuse(out, "mode does not support takeoff");
        }
        if !kin.on_ground {
            return refuse(out, "already flying");
        }
        if !(alt.is_finite() && alt > 0.0) {
            return refuse(out, "altitude must be positive");
        }
        let home_alt = self.home.map_or(kin.p.z, |h| h.z);
        let target = Vector3::new(kin.p.x, kin.p.y, home_alt + alt);
        self.takeoff_alt = Some(target.z);
        self.anchor = Some(target);
        if self.mode == copter_mode::GUIDED {
            self.setpoint = Setpoint::CopterPosition {
                p: target,
                v_ff: Vector3::zeros(),
                yaw: YawCmd::Hold,
            };
            self.expiry = None;
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Copter: any ignore bit of a group ignores the group (ArduCopter's reading).
    fn copter_position_target(
        &mut self,
        t: f64,
        kin: &Kinematics,
        sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    ) {
        let Some(origin) = self.origin else { return };
        let m = sp.type_mask.bits();
        let pos_ignore = m & 0x7 != 0;
        let vel_ignore = m & 0x38 != 0;
        let acc_ignore = m & 0x1C0 != 0;
        let force_set = m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET.bits() != 0;
        let yaw_ignore =
            m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE.bits() != 0;
        let rate_ignore =
            m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits() != 0;
        let (body, offset) = match sp.coordinate_frame {
            MavFrame::MAV_FRAME_LOCAL_NED => (false, false),
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (false, true),
            MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED => (true, true),
            _ => return,
        };
        let rotate = |v: Vector3<f64>| {
            if body {
                let ne = body_to_ne(kin.yaw, v.xy());
                Vector3::new(ne.x, ne.y, v.z)
            } else {
                v
            }
        };
        let ned = |x: f32, y: f32, z: f32| Vector3::new(f64::from(x), f64::from(y), f64::from(z));
        let pos = {
            let p = rotate(ned(sp.x, sp.y, sp.z));
            if offset {
                kin.p + flip_vertical(&p)
            } else {
                ned_to_world(&origin, &p)
            }
        };
        let vel = flip_vertical(&rotate(ned(sp.vx, sp.vy, sp.vz)));
        let acc = flip_vertical(&rotate(ned(sp.afx, sp.afy, sp.afz)));
        let yaw = if !yaw_ignore {
            let y = f64::from(sp.yaw);
            YawCmd::Angle(if body { y + kin.yaw } else { y })
        } else if !rate_ignore {
            YawCmd::Rate(f64::from(sp.yaw_rate))
        } else {
            YawCmd::Hold
        };
        let zero = Vector3::zeros();
        let (setpoint, expires) = if force_set {
            (None, false)
        } else if !pos_ignore && vel_ignore && acc_ignore {
            (
                Some(Setpoint::CopterPosition {
                    p: pos,
                    v_ff: zero,
                    yaw,
                }),
                false,
            )
        } else if !pos_ignore && !vel_ignore {
            (
                Some(Setpoint::CopterPosition {
                    p: pos,
                    v_ff: vel,
                    yaw,
                }),
                false,
            )
        } else if pos_ignore && !vel_ignore {
            let a_ff = if acc_ignore { zero } else { acc };
            (Some(Setpoint::CopterVelocity { v: vel, a_ff, yaw }), true)
        } else if pos_ignore && vel_ignore && !acc_ignore {
            (Some(Setpoint::CopterAccel { a: acc, yaw }), true)
        } else {
            (None, false)
        };
        match setpoint {
            Some(s) => {
                self.setpoint = s;
                self.expiry = expires.then_some(t + self.timeouts.velocity_s);
            }
            None => {
                // Invalid input: ArduCopter stops and holds where it is.
                self.setpoint = Setpoint::CopterPosition {
                    p: kin.p,
                    v_ff: zero,
                    yaw: YawCmd::Hold,
                };
                self.expiry = None;
            }
        }
    }

    /// Rover: speed and heading from the velocity, heading or yaw rate (ArduPilot Rover's
    /// reading, as observed).
    fn rover_position_target(
        &mut self,
        t: f64,
        kin: &Kinematics,
        sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
        out: &mut Vec<Action>,
    ) {
        let Some(origin) = self.origin else { return };
        let m = sp.type_mask.bits();
        let pos_ignore = m & 0x3 == 0x3;
        let vel_ignore = m & 0x18 == 0x18;
        let acc_ignore = m & 0x1C0 == 0x1C0;
        let yaw_ignore =
            m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE.bits() != 0;
        let rate_ignore =
            m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits() != 0;
        if !acc_ignore {
            say(
                out,
                MavSeverity::MAV_SEVERITY_WARNING,
                "Guided: acceleration targets not supported",
            );
            return;
        }
        let body = matches!(
            sp.coordinate_frame,
            MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED
        );
        let offset = match sp.coordinate_frame {
            MavFrame::MAV_FRAME_LOCAL_NED => false,
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED
            | MavFrame::MAV_FRAME_BODY_NED
            | MavFrame::MAV_FRAME_BODY_OFFSET_NED => true,
            _ => return,
        };
        let speed_max = self.params.get("WP_SPEED", 3.0);
        let vx = f64::from(sp.vx);
        let vy = f64::from(sp.vy);
        let mut speed = vx.hypot(vy).min(speed_max);
        let mut heading = vy.atan2(vx) + if body { kin.yaw } else { 0.0 };
        if !yaw_ignore {
            heading = f64::from(sp.yaw) + if body { kin.yaw } else { 0.0 };
        }
        if !vel_ignore && (!yaw_ignore || !rate_ignore) && vx < 0.0 {
            speed = -speed;
        }
        let setpoint = if !pos_ignore {
            let xy = Vector2::new(f64::from(sp.x), f64::from(sp.y));
            let ne = if offset {
                let d = if body { body_to_ne(kin.yaw, xy) } else { xy };
                kin.p.xy() + d
            } else {
                origin.xy() + xy
            };
            self.setpoint = Setpoint::RoverPosition { ne };
            self.expiry = None;
            return;
        } else if !vel_ignore && rate_ignore {
            Setpoint::RoverSpeedHeading { speed, heading }
        } else if !vel_ignore {
            Setpoint::RoverSpeedTurnRate {
                speed,
                rate: f64::from(sp.yaw_rate),
            }
        } else if !rate_ignore {
            Setpoint::RoverSpeedTurnRate {
                speed: 0.0,
                rate: f64::from(sp.yaw_rate),
            }
        } else if !yaw_ignore {
            Setpoint::RoverSpeedHeading {
                speed: 0.0,
                heading,
            }
        } else {
            return;
        };
        self.setpoint = setpoint;
        self.expiry = Some(t + self.timeouts.velocity_s);
    }

    fn attitude_target(&mut self, t: f64, at: &SET_ATTITUDE_TARGET_DATA) {
        let m = at.type_mask;
        if m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
            || m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
        {
            return;
        }
        let (roll, pitch, yaw) = quaternion_to_euler(at.q.map(f64::from));
        let use_rate =
            !m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE);
        let thrust = f64::from(at.thrust);
        match self.kind {
            VehicleKind::Copter => {
                let yaw = if use_rate {
                    YawCmd::Rate(f64::from(at.body_yaw_rate))
                } else {
                    YawCmd::Angle(yaw)
                };
                let vertical = if self.params.thrust_as_thrust() {
                    Vertical::Thrust(thrust.clamp(0.0, 1.0))
                } else {
                    let up = self.params.get("WPNAV_SPEED_UP", 250.0) / 100.0;
                    let down = self.params.get("WPNAV_SPEED_DN", 150.0) / 100.0;
                    let th = thrust.clamp(0.0, 1.0);
                    Vertical::ClimbRate(if th >= 0.5 {
                        (th - 0.5) * 2.0 * up
                    } else {
                        (th - 0.5) * 2.0 * down
                    })
                };
                self.setpoint = Setpoint::CopterAttitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                };
            }
            VehicleKind::Rover => {
                let speed = thrust.clamp(-1.0, 1.0) * self.params.get("WP_SPEED", 3.0);
                self.setpoint = if use_rate {
                    Setpoint::RoverSpeedTurnRate {
                        speed,
                        rate: f64::from(at.body_yaw_rate),
                    }
                } else {
                    Setpoint::RoverSpeedHeading {
                        speed,
                        heading: yaw,
                    }
                };
            }
        }
        self.expiry = Some(t + self.timeouts.attitude_s);
    }

    /// Full thrust of the copter (N).
    pub fn thrust_max(&self) -> f64 {
        self.thrust_max
    }
}

impl Autopilot {
    /// The `force` profile's full-scale forces.
    pub fn tau_max(&self) -> Vector3<f64> {
        self.tau_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::COMMAND_LONG_DATA;

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        }
    }

    fn ready(kind: VehicleKind) -> (Autopilot, Kinematics) {
        let cfg = PlantConfig {
            ready_after_s: 0.0,
            ..PlantConfig::default()
        };
        let mut ap = Autopilot::new(kind, 0, &cfg);
        let kin = Kinematics {
            p: Vector3::new(1.0, 2.0, 5.0),
            ..Default::default()
        };
        let mut out = Vec::new();
        ap.tick(0.0, &kin, &mut out);
        assert!(ap.ready);
        (ap, kin)
    }

    fn cmd(ap: &mut Autopilot, kin: &Kinematics, command: MavCmd, p1: f32, p2: f32) -> MavResult {
        let mut out = Vec::new();
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            command,
            target_system: ap.sysid,
            target_component: 1,
            ..Default::default()
        });
        ap.handle(0.0, kin, 7, &gcs(), &msg, &mut out);
        out.iter()
            .find_map(|a| match a {
                Action::Send {
                    dest: Dest::Client(7),
                    msg: MavMessage::COMMAND_ACK(a),
                } => Some(a.result),
                _ => None,
            })
            .expect("an ACK to the asking client")
    }

    fn target(mask: u16, vx: f32, vy: f32, vz: f32, afx: f32) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx,
            vy,
            vz,
            afx,
            type_mask: PositionTargetTypemask::from_bits_retain(mask),
            target_system: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    }

    #[test]
    fn copter_base_mode_like_arducopter() {
        assert_eq!(
            base_mode(VehicleKind::Copter, copter_mode::GUIDED, true).bits(),
            217
        );
        assert_eq!(
            base_mode(VehicleKind::Copter, copter_mode::GUIDED, false).bits(),
            89
        );
        assert_eq!(
            base_mode(VehicleKind::Copter, copter_mode::STABILIZE, false).bits(),
            81
        );
    }

    #[test]
    fn copter_type_masks() {
        let (mut ap, kin) = ready(VehicleKind::Copter);
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0),
            MavResult::MAV_RESULT_ACCEPTED
        );
        let mut out = Vec::new();
        ap.handle(
            1.0,
            &kin,
            7,
            &gcs(),
            &target(0x0DC7, 1.0, 2.0, -0.5, 0.0),
            &mut out,
        );
        assert!(
            matches!(ap.setpoint, Setpoint::CopterVelocity { v, .. } if v == Vector3::new(1.0, 2.0, 0.5))
        );
        assert_eq!(ap.expiry, Some(4.0));
        ap.handle(
            1.0,
            &kin,
            7,
            &gcs(),
            &target(0x0C3F, 0.0, 0.0, 0.0, 1.0),
            &mut out,
        );
        assert!(
            matches!(ap.setpoint, Setpoint::CopterAccel { a, .. } if a == Vector3::new(1.0, 0.0, 0.0))
        );
        // 0x09E7 ignores vz, hence the whole velocity: stop and hold here.
        ap.handle(
            1.0,
            &kin,
            7,
            &gcs(),
            &target(0x09E7, 1.0, 0.0, 0.0, 0.0),
            &mut out,
        );
        assert!(matches!(ap.setpoint, Setpoint::CopterPosition { p, .. } if p == kin.p));
        // Velocity times out 3 s after the last target: hold.
        ap.handle(
            1.0,
            &kin,
            7,
            &gcs(),
            &target(0x0DC7, 1.0, 0.0, 0.0, 0.0),
            &mut out,
        );
        ap.tick(3.9, &kin, &mut out);
        assert!(matches!(ap.setpoint, Setpoint::CopterVelocity { .. }));
        ap.tick(4.1, &kin, &mut out);
        assert!(matches!(ap.setpoint, Setpoint::CopterPosition { .. }));
    }

    #[test]
    fn rover_type_masks() {
        let (mut ap, kin) = ready(VehicleKind::Rover);
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 15.0),
            MavResult::MAV_RESULT_ACCEPTED
        );
        let mut out = Vec::new();
        ap.handle(
            0.0,
            &kin,
            7,
            &gcs(),
            &target(0x0DC7, 0.0, 1.0, 0.0, 0.0),
            &mut out,
        );
        assert!(
            matches!(ap.setpoint, Setpoint::RoverSpeedHeading { speed, heading }
            if (speed - 1.0).abs() < 1e-9 && (heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9)
        );
        // Acceleration used: rejected, with a STATUSTEXT every time.
        out.clear();
        ap.handle(
            0.0,
            &kin,
            7,
            &gcs(),
            &target(0x0007, 1.0, 0.0, 0.0, 0.0),
            &mut out,
        );
        assert!(out.iter().any(|a| matches!(
            a,
            Action::Send {
                msg: MavMessage::STATUSTEXT(_),
                ..
            }
        )));
        // Speed is capped at WP_SPEED.
        ap.handle(
            0.0,
            &kin,
            7,
            &gcs(),
            &target(0x0DC7, 30.0, 0.0, 0.0, 0.0),
            &mut out,
        );
        assert!(matches!(ap.setpoint, Setpoint::RoverSpeedHeading { speed, .. } if speed == 3.0));
    }

    #[test]
    fn arming_refused_until_ready_unless_forced() {
        let cfg = PlantConfig {
            ready_after_s: 5.0,
            ..PlantConfig::default()
        };
        let mut ap = Autopilot::new(VehicleKind::Rover, 0, &cfg);
        let kin = Kinematics::default();
        assert_eq!(
            cmd(
                &mut ap,
                &kin,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                1.0,
                0.0
            ),
            MavResult::MAV_RESULT_FAILED
        );
        assert_eq!(
            cmd(
                &mut ap,
                &kin,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                1.0,
                FORCE_ARM_MAGIC
            ),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            cmd(&mut ap, &kin, MavCmd::MAV_CMD_DO_SET_SERVO, 1.0, 1500.0),
            MavResult::MAV_RESULT_UNSUPPORTED
        );
    }
}
