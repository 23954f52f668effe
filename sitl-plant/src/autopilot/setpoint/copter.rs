//! What ArduCopter reads from a guided target: SET_POSITION_TARGET_LOCAL_NED (any ignore
//! bit of a group ignores the group) and SET_ATTITUDE_TARGET (thrust as a climb rate, or as
//! thrust with GUID_OPTIONS bit 3).

// BODY_NED frames are deprecated in MAVLink but ArduPilot and pymavlink still use them.
#![allow(deprecated)]

use mavlink::dialects::ardupilotmega::{
    MavFrame, PositionTargetTypemask, SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::Vector3;

use super::{read_attitude, AttitudeReading, Decoded, Expiry, Setpoint};
use crate::autopilot::axes::{body_to_ne, flip_vertical, ned_to_world};
use crate::autopilot::guidance::{Vertical, YawCmd};
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::params::Params;

/// Copter: any ignore bit of a group ignores the group (ArduCopter's reading). `None` for a
/// frame it does not take (the message is ignored); an invalid combination stops the copter
/// where it is.
pub fn position_target(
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
    // Invalid input: ArduCopter re-enters GUIDED (`init(true)`): it stops and hovers.
    Some(decoded.unwrap_or(Decoded::new(Setpoint::CopterHalt, Expiry::Never)))
}

/// SET_ATTITUDE_TARGET under parameters `params`; `None` when the attitude or the thrust is
/// marked ignored.
pub fn attitude_target(params: &Params, at: &SET_ATTITUDE_TARGET_DATA) -> Option<Decoded> {
    let AttitudeReading {
        roll,
        pitch,
        yaw,
        yaw_rate,
        thrust,
    } = read_attitude(at)?;
    let yaw = match yaw_rate {
        Some(rate) => YawCmd::Rate(rate),
        None => YawCmd::Angle(yaw),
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
    let setpoint = Setpoint::CopterAttitude {
        roll,
        pitch,
        yaw,
        vertical,
    };
    Some(Decoded::new(setpoint, Expiry::Attitude))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::setpoint::test_support::{kin, target};

    #[test]
    fn copter_type_masks() {
        let o = Vector3::zeros();
        let d = position_target(&kin(), &o, &target(0x0DC7, 1.0, 2.0, -0.5, 0.0));
        assert!(
            matches!(d, Some(Decoded { setpoint: Setpoint::CopterVelocity { v, .. }, expiry: Expiry::Velocity })
            if v == Vector3::new(1.0, 2.0, 0.5))
        );
        let d = position_target(&kin(), &o, &target(0x0C3F, 0.0, 0.0, 0.0, 1.0));
        assert!(
            matches!(d, Some(Decoded { setpoint: Setpoint::CopterAccel { a, .. }, .. })
            if a == Vector3::new(1.0, 0.0, 0.0))
        );
        // 0x09E7 ignores vz, hence the whole velocity: stop and hover.
        let d = position_target(&kin(), &o, &target(0x09E7, 1.0, 0.0, 0.0, 0.0));
        assert_eq!(d, Some(Decoded::new(Setpoint::CopterHalt, Expiry::Never)));
    }
}
