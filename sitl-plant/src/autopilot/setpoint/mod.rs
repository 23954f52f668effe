//! # Guided and manual targets: what each firmware reads from a setpoint message
//!
//! Layout:
//!
//! * this file: [`Setpoint`], a decoded target in the world axes (altitude up), [`Expiry`],
//!   which time-out applies to it, and [`read_attitude`], the part of SET_ATTITUDE_TARGET
//!   both firmwares read alike (roll/pitch/yaw from the quaternion, the yaw rate when bit
//!   0x04 is clear, the thrust).
//! * [`copter`]: SET_POSITION_TARGET_LOCAL_NED with any ignore bit of a group ignoring the
//!   group (so 0x09E7 stops the copter); SET_ATTITUDE_TARGET thrust as a climb-rate demand
//!   (0.5 = hold, 1 = WPNAV_SPEED_UP, 0 = -WPNAV_SPEED_DN) unless GUID_OPTIONS bit 3 is set,
//!   then thrust x thrust_max.
//! * [`rover`]: SET_POSITION_TARGET_LOCAL_NED as speed = |(vx, vy)|, heading from `yaw` if
//!   given, the sign of vx picking reverse, a mask that uses acceleration rejected;
//!   SET_ATTITUDE_TARGET as heading (or yaw rate) and speed = thrust x WP_SPEED;
//!   MANUAL_CONTROL as the `force` profile's body forces: x = surge, y = sway (starboard
//!   positive), r = yaw (clockwise positive), each normalised to [-1000, 1000] against the
//!   full-scale forces, INT16_MAX (MAVLink's "unused") read as 0.
//!
//! Decoding is pure: the vehicle state machine decides whether the message applies (mode,
//! target system) and when the target expires.

pub mod copter;
pub mod rover;

use mavlink::dialects::ardupilotmega::{AttitudeTargetTypemask, SET_ATTITUDE_TARGET_DATA};
use nalgebra::{Vector2, Vector3};

use super::axes::quaternion_to_euler;
use super::braking::Stopping;
use super::guidance::{Vertical, YawCmd};

/// A guided (or manual) target, world axes, altitude up.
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
    /// Loiter about a point (Rover GUIDED with no target: entered, a position reached, a
    /// target timed out).
    RoverLoiter {
        ne: Vector2<f64>,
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
    /// Stop and hover where the copter comes to rest (ArduCopter GUIDED's `init`): what a
    /// decoder asks for; the autopilot turns it into [`Setpoint::CopterStop`] from the
    /// copter's state.
    CopterHalt,
    /// Braking to a stop, then holding the point.
    CopterStop(Stopping),
}

/// Which time-out a target is subject to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expiry {
    /// Position targets stay until replaced.
    Never,
    /// Velocity and acceleration targets (Copter GUID_TIMEOUT, Rover's fixed 3 s).
    Velocity,
    /// Attitude targets (the same time-out: Copter GUID_TIMEOUT, Rover's fixed 3 s).
    Attitude,
    /// MANUAL_CONTROL (RC_OVERRIDE_TIME, 3 s).
    Manual,
}

/// A decoded target and its time-out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded {
    pub setpoint: Setpoint,
    pub expiry: Expiry,
}

impl Decoded {
    pub(crate) fn new(setpoint: Setpoint, expiry: Expiry) -> Self {
        Self { setpoint, expiry }
    }
}

/// SET_ATTITUDE_TARGET as both firmwares read it, before each gives the thrust its meaning.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeReading {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// The body yaw rate, when the mask asks for it instead of the yaw angle.
    pub yaw_rate: Option<f64>,
    pub thrust: f64,
}

/// The attitude, yaw (rate) and thrust of `at`; `None` when the attitude or the thrust is
/// marked ignored.
pub fn read_attitude(at: &SET_ATTITUDE_TARGET_DATA) -> Option<AttitudeReading> {
    let m = at.type_mask;
    if m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
        || m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
    {
        return None;
    }
    let (roll, pitch, yaw) = quaternion_to_euler(at.q.map(f64::from));
    let use_rate =
        !m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE);
    Some(AttitudeReading {
        roll,
        pitch,
        yaw,
        yaw_rate: use_rate.then(|| f64::from(at.body_yaw_rate)),
        thrust: f64::from(at.thrust),
    })
}

/// Messages and kinematics the decoders' tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use mavlink::dialects::ardupilotmega::{
        MavFrame, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
    };
    use nalgebra::Vector3;

    use crate::autopilot::kinematics::Kinematics;

    pub fn target(
        mask: u16,
        vx: f32,
        vy: f32,
        vz: f32,
        afx: f32,
    ) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx,
            vy,
            vz,
            afx,
            type_mask: PositionTargetTypemask::from_bits_retain(mask),
            target_system: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        }
    }

    pub fn kin() -> Kinematics {
        Kinematics {
            p: Vector3::new(1.0, 2.0, 5.0),
            ..Default::default()
        }
    }
}
