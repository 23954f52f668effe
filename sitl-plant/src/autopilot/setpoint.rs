//! # Guided and manual targets: what each firmware reads from a setpoint message
//!
//! Layout:
//!
//! * [`Setpoint`]: a decoded target in the world frame (altitude up), and [`Expiry`], which
//!   time-out applies to it.
//! * [`copter_position_target`], [`rover_position_target`]: SET_POSITION_TARGET_LOCAL_NED,
//!   type_mask read like each firmware reads it (Copter: any ignore bit of a group ignores the
//!   group, so 0x09E7 stops the copter; Rover: speed = |(vx, vy)|, heading from `yaw` if
//!   given, the sign of vx picks reverse; a mask that uses acceleration is rejected).
//! * [`attitude_target`]: SET_ATTITUDE_TARGET. Copter: roll/pitch/yaw from the quaternion
//!   (yaw rate when bit 0x04 is clear); thrust is a climb-rate demand (0.5 = hold,
//!   1 = WPNAV_SPEED_UP, 0 = -WPNAV_SPEED_DN) unless GUID_OPTIONS bit 3 is set, then
//!   thrust x thrust_max. Rover: heading (or yaw rate) and speed = thrust x WP_SPEED.
//! * [`manual_control`]: MANUAL_CONTROL as the `force` profile's body forces: x = surge,
//!   y = sway (starboard positive), r = yaw (clockwise positive), each normalised to
//!   [-1000, 1000] against the full-scale forces; INT16_MAX (MAVLink's "unused") reads as 0.
//!
//! Decoding is pure: the vehicle state machine decides whether the message applies (mode,
//! target system) and when the target expires.

// BODY_NED frames are deprecated in MAVLink but ArduPilot and pymavlink still use them.
#![allow(deprecated)]

use ardupilot::VehicleKind;
use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, MavFrame, PositionTargetTypemask, MANUAL_CONTROL_DATA,
    SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{Vector2, Vector3};

use super::frame::{body_to_ne, flip_vertical, ned_to_world, quaternion_to_euler};
use super::guidance::{Vertical, YawCmd};
use super::kinematics::Kinematics;
use super::params::Params;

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

/// Which time-out a target is subject to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expiry {
    /// Position targets stay until replaced.
    Never,
    /// Velocity and acceleration targets (ArduPilot's guided time-out, 3 s).
    Velocity,
    /// Attitude targets (1 s).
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
    fn new(setpoint: Setpoint, expiry: Expiry) -> Self {
        Self { setpoint, expiry }
    }
}

/// Why Rover rejects a SET_POSITION_TARGET_LOCAL_NED.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RoverTargetError {
    #[error("Guided: acceleration targets not supported")]
    Acceleration,
}

/// Copter: any ignore bit of a group ignores the group (ArduCopter's reading). `None` for a
/// frame it does not take (the message is ignored); an invalid combination stops the copter
/// where it is.
pub fn copter_position_target(
    kin: &Kinematics,
    origin: &Vector3<f64>,
    sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Option<Decoded> {
    let m = sp.type_mask.bits();
    let pos_ignore = m & 0x7 != 0;
    let vel_ignore = m & 0x38 != 0;
    let acc_ignore = m & 0x1C0 != 0;
    let force_set = m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET.bits() != 0;
    let yaw_ignore = m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE.bits() != 0;
    let rate_ignore =
        m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits() != 0;
    let (body, offset) = match sp.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (false, false),
        MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (false, true),
        MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED => (true, true),
        _ => return None,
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
            ned_to_world(origin, &p)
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
    let decoded = if force_set {
        None
    } else if !pos_ignore && vel_ignore && acc_ignore {
        Some(Decoded::new(
            Setpoint::CopterPosition {
                p: pos,
                v_ff: zero,
                yaw,
            },
            Expiry::Never,
        ))
    } else if !pos_ignore && !vel_ignore {
        Some(Decoded::new(
            Setpoint::CopterPosition {
                p: pos,
                v_ff: vel,
                yaw,
            },
            Expiry::Never,
        ))
    } else if pos_ignore && !vel_ignore {
        let a_ff = if acc_ignore { zero } else { acc };
        Some(Decoded::new(
            Setpoint::CopterVelocity { v: vel, a_ff, yaw },
            Expiry::Velocity,
        ))
    } else if pos_ignore && vel_ignore && !acc_ignore {
        Some(Decoded::new(
            Setpoint::CopterAccel { a: acc, yaw },
            Expiry::Velocity,
        ))
    } else {
        None
    };
    // Invalid input: ArduCopter stops and holds where it is.
    Some(decoded.unwrap_or(Decoded::new(
        Setpoint::CopterPosition {
            p: kin.p,
            v_ff: zero,
            yaw: YawCmd::Hold,
        },
        Expiry::Never,
    )))
}

/// Rover: speed and heading from the velocity, heading or yaw rate (ArduPilot Rover's
/// reading, as observed); speeds capped at `speed_max` (WP_SPEED). `Ok(None)` when the
/// message is ignored (a frame Rover does not take, nothing usable in the mask).
pub fn rover_position_target(
    kin: &Kinematics,
    origin: &Vector3<f64>,
    sp: &SET_POSITION_TARGET_LOCAL_NED_DATA,
    speed_max: f64,
) -> Result<Option<Decoded>, RoverTargetError> {
    let m = sp.type_mask.bits();
    let pos_ignore = m & 0x3 == 0x3;
    let vel_ignore = m & 0x18 == 0x18;
    let acc_ignore = m & 0x1C0 == 0x1C0;
    let yaw_ignore = m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE.bits() != 0;
    let rate_ignore =
        m & PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE.bits() != 0;
    if !acc_ignore {
        return Err(RoverTargetError::Acceleration);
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
        _ => return Ok(None),
    };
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
    let decoded = if !pos_ignore {
        let xy = Vector2::new(f64::from(sp.x), f64::from(sp.y));
        let ne = if offset {
            let d = if body { body_to_ne(kin.yaw, xy) } else { xy };
            kin.p.xy() + d
        } else {
            origin.xy() + xy
        };
        Decoded::new(Setpoint::RoverPosition { ne }, Expiry::Never)
    } else if !vel_ignore && rate_ignore {
        Decoded::new(
            Setpoint::RoverSpeedHeading { speed, heading },
            Expiry::Velocity,
        )
    } else if !vel_ignore {
        Decoded::new(
            Setpoint::RoverSpeedTurnRate {
                speed,
                rate: f64::from(sp.yaw_rate),
            },
            Expiry::Velocity,
        )
    } else if !rate_ignore {
        Decoded::new(
            Setpoint::RoverSpeedTurnRate {
                speed: 0.0,
                rate: f64::from(sp.yaw_rate),
            },
            Expiry::Velocity,
        )
    } else if !yaw_ignore {
        Decoded::new(
            Setpoint::RoverSpeedHeading {
                speed: 0.0,
                heading,
            },
            Expiry::Velocity,
        )
    } else {
        return Ok(None);
    };
    Ok(Some(decoded))
}

/// SET_ATTITUDE_TARGET for `kind` under parameters `params`; `None` when the attitude or the
/// thrust is marked ignored.
pub fn attitude_target(
    kind: VehicleKind,
    params: &Params,
    at: &SET_ATTITUDE_TARGET_DATA,
) -> Option<Decoded> {
    let m = at.type_mask;
    if m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)
        || m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)
    {
        return None;
    }
    let (roll, pitch, yaw) = quaternion_to_euler(at.q.map(f64::from));
    let use_rate =
        !m.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE);
    let thrust = f64::from(at.thrust);
    let setpoint = match kind {
        VehicleKind::Copter => {
            let yaw = if use_rate {
                YawCmd::Rate(f64::from(at.body_yaw_rate))
            } else {
                YawCmd::Angle(yaw)
            };
            let vertical = if params.thrust_as_thrust() {
                Vertical::Thrust(thrust.clamp(0.0, 1.0))
            } else {
                let up = params.get("WPNAV_SPEED_UP", 250.0) / 100.0;
                let down = params.get("WPNAV_SPEED_DN", 150.0) / 100.0;
                let th = thrust.clamp(0.0, 1.0);
                Vertical::ClimbRate(if th >= 0.5 {
                    (th - 0.5) * 2.0 * up
                } else {
                    (th - 0.5) * 2.0 * down
                })
            };
            Setpoint::CopterAttitude {
                roll,
                pitch,
                yaw,
                vertical,
            }
        }
        VehicleKind::Rover => {
            let speed = thrust.clamp(-1.0, 1.0) * params.get("WP_SPEED", 3.0);
            if use_rate {
                Setpoint::RoverSpeedTurnRate {
                    speed,
                    rate: f64::from(at.body_yaw_rate),
                }
            } else {
                Setpoint::RoverSpeedHeading {
                    speed,
                    heading: yaw,
                }
            }
        }
    };
    Some(Decoded::new(setpoint, Expiry::Attitude))
}

/// MANUAL_CONTROL as body forces against the full-scale `tau_max` (values outside
/// [-1000, 1000] are clamped, INT16_MAX reads as 0; z and the buttons are ignored).
pub fn manual_control(tau_max: &Vector3<f64>, mc: &MANUAL_CONTROL_DATA) -> Decoded {
    let axis = |v: i16, max: f64| {
        if v == i16::MAX {
            0.0
        } else {
            f64::from(v).clamp(-1000.0, 1000.0) / 1000.0 * max
        }
    };
    let tau = Vector3::new(
        axis(mc.x, tau_max.x),
        axis(mc.y, tau_max.y),
        axis(mc.r, tau_max.z),
    );
    Decoded::new(Setpoint::UsvForce { tau }, Expiry::Manual)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(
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

    fn kin() -> Kinematics {
        Kinematics {
            p: Vector3::new(1.0, 2.0, 5.0),
            ..Default::default()
        }
    }

    #[test]
    fn copter_type_masks() {
        let o = Vector3::zeros();
        let d = copter_position_target(&kin(), &o, &target(0x0DC7, 1.0, 2.0, -0.5, 0.0));
        assert!(
            matches!(d, Some(Decoded { setpoint: Setpoint::CopterVelocity { v, .. }, expiry: Expiry::Velocity })
            if v == Vector3::new(1.0, 2.0, 0.5))
        );
        let d = copter_position_target(&kin(), &o, &target(0x0C3F, 0.0, 0.0, 0.0, 1.0));
        assert!(
            matches!(d, Some(Decoded { setpoint: Setpoint::CopterAccel { a, .. }, .. })
            if a == Vector3::new(1.0, 0.0, 0.0))
        );
        // 0x09E7 ignores vz, hence the whole velocity: stop and hold here.
        let d = copter_position_target(&kin(), &o, &target(0x09E7, 1.0, 0.0, 0.0, 0.0));
        assert!(
            matches!(d, Some(Decoded { setpoint: Setpoint::CopterPosition { p, .. }, expiry: Expiry::Never })
            if p == kin().p)
        );
    }

    #[test]
    fn rover_type_masks() {
        let o = Vector3::zeros();
        let d = rover_position_target(&kin(), &o, &target(0x0DC7, 0.0, 1.0, 0.0, 0.0), 3.0);
        assert!(
            matches!(d, Ok(Some(Decoded { setpoint: Setpoint::RoverSpeedHeading { speed, heading }, .. }))
            if (speed - 1.0).abs() < 1e-9 && (heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9)
        );
        let d = rover_position_target(&kin(), &o, &target(0x0007, 1.0, 0.0, 0.0, 0.0), 3.0);
        assert_eq!(d, Err(RoverTargetError::Acceleration));
        // Speed is capped at WP_SPEED.
        let d = rover_position_target(&kin(), &o, &target(0x0DC7, 30.0, 0.0, 0.0, 0.0), 3.0);
        assert!(
            matches!(d, Ok(Some(Decoded { setpoint: Setpoint::RoverSpeedHeading { speed, .. }, .. }))
            if speed == 3.0)
        );
    }

    #[test]
    fn manual_control_scales_and_reads_unused_as_zero() {
        let mc = MANUAL_CONTROL_DATA {
            x: 500,
            y: i16::MAX,
            r: -2000,
            ..Default::default()
        };
        let d = manual_control(&Vector3::new(100.0, 80.0, 30.0), &mc);
        assert_eq!(
            d.setpoint,
            Setpoint::UsvForce {
                tau: Vector3::new(50.0, 0.0, -30.0)
            }
        );
        assert_eq!(d.expiry, Expiry::Manual);
    }
}
