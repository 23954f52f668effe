//! What ArduPilot Rover reads from a guided or manual target: SET_POSITION_TARGET_LOCAL_NED
//! (speed and heading, reverse by the sign of vx, no acceleration), SET_ATTITUDE_TARGET
//! (speed from thrust, heading or turn rate) and MANUAL_CONTROL (the `force` profile's body
//! forces).

// BODY_NED frames are deprecated in MAVLink but ArduPilot and pymavlink still use them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::{
    MavFrame, PositionTargetTypemask, MANUAL_CONTROL_DATA, SET_ATTITUDE_TARGET_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{Vector2, Vector3};

use super::{read_attitude, AttitudeReading, Decoded, Expiry, Setpoint};
use crate::autopilot::axes::body_to_ne;
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::params::Params;

/// Why Rover rejects a SET_POSITION_TARGET_LOCAL_NED.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RoverTargetError {
    #[error("Guided: acceleration targets not supported")]
    Acceleration,
}

/// Rover: speed and heading from the velocity, heading or yaw rate (ArduPilot Rover's
/// reading, as observed); speeds capped at `speed_max` (WP_SPEED). `Ok(None)` when the
/// message is ignored (a frame Rover does not take, nothing usable in the mask).
pub fn position_target(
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

/// SET_ATTITUDE_TARGET under parameters `params` (speed = thrust x WP_SPEED); `None` when
/// the attitude or the thrust is marked ignored.
pub fn attitude_target(params: &Params, at: &SET_ATTITUDE_TARGET_DATA) -> Option<Decoded> {
    let AttitudeReading {
        yaw,
        yaw_rate,
        thrust,
        ..
    } = read_attitude(at)?;
    let speed = thrust.clamp(-1.0, 1.0) * params.get("WP_SPEED", 3.0);
    let setpoint = match yaw_rate {
        Some(rate) => Setpoint::RoverSpeedTurnRate { speed, rate },
        None => Setpoint::RoverSpeedHeading {
            speed,
            heading: yaw,
        },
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
    use crate::autopilot::setpoint::test_support::{kin, target};

    #[test]
    fn rover_type_masks() {
        let o = Vector3::zeros();
        let d = position_target(&kin(), &o, &target(0x0DC7, 0.0, 1.0, 0.0, 0.0), 3.0);
        assert!(
            matches!(d, Ok(Some(Decoded { setpoint: Setpoint::RoverSpeedHeading { speed, heading }, .. }))
            if (speed - 1.0).abs() < 1e-9 && (heading - std::f64::consts::FRAC_PI_2).abs() < 1e-9)
        );
        let d = position_target(&kin(), &o, &target(0x0007, 1.0, 0.0, 0.0, 0.0), 3.0);
        assert_eq!(d, Err(RoverTargetError::Acceleration));
        // Speed is capped at WP_SPEED.
        let d = position_target(&kin(), &o, &target(0x0DC7, 30.0, 0.0, 0.0, 0.0), 3.0);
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
