//! Actuation adapters (docs/design.md, "Actuation profiles"): one vehicle's controller
//! command into the MAVLink message of its profile.
//!
//! * USV `velocity` (Rover GUIDED): SET_POSITION_TARGET_LOCAL_NED. Default
//!   ([`RoverVelocityMode::TurnRate`]): type_mask 0x05C7 (velocity + yaw rate), LOCAL_NED,
//!   vx = the controller's forward speed (negative = reverse: Rover takes the direction from
//!   the sign of vx), vy = 0, yaw_rate = its turn rate; the controller runs its look-ahead
//!   loop (`controller::usv::lookahead`) for this. The alternatives send eq 21's inertial
//!   desired velocity `v_ne` as it is: [`RoverVelocityMode::Course`], 0x09E7 with
//!   yaw = course of `v_ne` (or its reverse when that is nearer the boat's heading),
//!   vx = +-|v_ne|, vy = 0; [`RoverVelocityMode::Velocity`], 0x0DC7 velocity only, the
//!   heading follows the velocity. Both leave the heading loop to the autopilot and do not
//!   hold the formation (measured: docs/results.md); they are kept for the comparison.
//! * USV `force` (Rover MANUAL): MANUAL_CONTROL x, y, r = tau_u, tau_v, tau_r normalised to
//!   +-1000 against `usv_tau_max` (clamped), z = 0, as the plant documents
//!   (sitl-plant/src/autopilot/setpoint.rs).
//! * UAV `attitude` (Copter GUIDED with GUID_OPTIONS bit 3 set, so thrust is thrust):
//!   SET_ATTITUDE_TARGET type_mask 0x07 (body rates ignored), quaternion of eq 12 from the
//!   force direction and the held yaw, thrust = |F| / `uav_thrust_max_n` in [0, 1].
//! * UAV `velocity` (Copter GUIDED): SET_POSITION_TARGET_LOCAL_NED 0x0DC7 with the outer
//!   loop's alpha_f (altitude up, converted to NED: vz = -alpha_z); yaw held.
//!
//! Velocities are frame-independent, so no vehicle's local origin enters these messages.

use controller::types::UsvCommand;
use mavlink::dialects::ardupilotmega::{
    AttitudeTargetTypemask, MavFrame, MavMessage, PositionTargetTypemask, MANUAL_CONTROL_DATA,
    SET_ATTITUDE_TARGET_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{Vector2, Vector3};

use crate::mavmsg::AUTOPILOT;

/// Velocity only (ignore position, acceleration, yaw, yaw rate).
pub const MASK_VELOCITY: u16 = 0x0DC7;
/// Velocity + yaw on Copter (0x09E7 would make Copter ignore the velocity).
pub const MASK_COPTER_VELOCITY_YAW: u16 = 0x09C7;
/// SET_ATTITUDE_TARGET: ignore the three body rates (quaternion + thrust).
pub const MASK_ATTITUDE: u8 = 0x07;
/// SET_POSITION_TARGET type mask: position and yaw used; velocity, acceleration and yaw
/// rate ignored (bits 3-8 and 11).
pub const MASK_POSITION_YAW: u16 = 0x09F8;

fn finite_or_zero(x: f64) -> f32 {
    if x.is_finite() {
        x as f32
    } else {
        0.0
    }
}

/// USV `velocity`: the inertial desired velocity (north, east).
pub fn usv_velocity(target: u8, time_boot_ms: u32, v_ne: &Vector2<f64>) -> MavMessage {
    let v = Vector3::new(v_ne.x, v_ne.y, 0.0);
    velocity_target(target, time_boot_ms, v, 0.0, 0.0, MASK_VELOCITY)
}

/// Rover speed + course (0x09E7).
pub const MASK_ROVER_SPEED_COURSE: u16 = 0x09E7;

/// Rover speed + turn rate (0x05C7: velocity and yaw rate, position, acceleration and yaw
/// ignored).
pub const MASK_ROVER_SPEED_TURN_RATE: u16 = 0x05C7;

/// How the USV `velocity` profile is sent to a Rover.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RoverVelocityMode {
    /// 0x05C7: the look-ahead loop's forward speed and turn rate (Rover's
    /// set_desired_turn_rate_and_speed).
    #[default]
    TurnRate,
    /// 0x09E7: yaw = the course of v_ne or its reverse, whichever is nearer the boat's
    /// heading, vx = +-|v_ne| (negative = reverse), vy = 0. A boat that overshoots backs up
    /// instead of turning round (Rover reads the sign of vx as forward/reverse).
    Course,
    /// 0x0DC7: velocity only; the heading follows the velocity (a boat turns round to go
    /// back).
    Velocity,
}

/// USV `velocity` as speed and course (0x09E7), reversing when the course is behind the
/// boat's heading `psi`.
pub fn usv_speed_course(
    target: u8,
    time_boot_ms: u32,
    v_ne: &Vector2<f64>,
    psi: f64,
) -> MavMessage {
    let speed = v_ne.norm();
    let mut course = if speed > 1e-6 {
        v_ne.y.atan2(v_ne.x)
    } else {
        psi
    };
    let mut vx = speed;
    if crate::geo::wrap_pi(course - psi).abs() > std::f64::consts::FRAC_PI_2 {
        course = crate::geo::wrap_pi(course + std::f64::consts::PI);
        vx = -speed;
    }
    let v = Vector3::new(vx, 0.0, 0.0);
    velocity_target(
        target,
        time_boot_ms,
        v,
        course,
        0.0,
        MASK_ROVER_SPEED_COURSE,
    )
}

/// USV `velocity` as forward speed (m/s, negative = reverse) and turn rate (rad/s), 0x05C7.
pub fn usv_speed_turn_rate(
    target: u8,
    time_boot_ms: u32,
    speed: f64,
    turn_rate: f64,
) -> MavMessage {
    // Rover reads the speed as +-|(vx, vy)| with the sign of vx, in any frame it accepts
    // (LOCAL_NED kept: BODY_NED is deprecated in the dialect and BODY_FRD is refused).
    let v = Vector3::new(speed, 0.0, 0.0);
    velocity_target(
        target,
        time_boot_ms,
        v,
        0.0,
        turn_rate,
        MASK_ROVER_SPEED_TURN_RATE,
    )
}

/// USV `velocity`: the controller's command `c` as `mode` sends it to a Rover at heading
/// `psi`.
pub fn usv_velocity_command(
    mode: RoverVelocityMode,
    target: u8,
    time_boot_ms: u32,
    c: &UsvCommand,
    psi: f64,
) -> MavMessage {
    match mode {
        RoverVelocityMode::TurnRate => {
            usv_speed_turn_rate(target, time_boot_ms, c.speed, c.turn_rate)
        }
        RoverVelocityMode::Course => usv_speed_course(target, time_boot_ms, &c.v_ne, psi),
        RoverVelocityMode::Velocity => usv_velocity(target, time_boot_ms, &c.v_ne),
    }
}

/// UAV `velocity`: alpha_f, altitude up.
pub fn uav_velocity(target: u8, time_boot_ms: u32, v_up: &Vector3<f64>) -> MavMessage {
    let v = crate::geo::up_to_ned(v_up);
    velocity_target(target, time_boot_ms, v, 0.0, 0.0, MASK_VELOCITY)
}

/// A hold: SET_POSITION_TARGET_LOCAL_NED with the position `ned` (the vehicle's own local
/// NED, m) and the yaw (rad) only; velocities, accelerations and the yaw rate ignored.
/// ArduCopter GUIDED holds such a target indefinitely (no GUID_TIMEOUT for positions).
pub fn position_target(target: u8, time_boot_ms: u32, ned: [f32; 3], yaw: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: ned[0],
        y: ned[1],
        z: ned[2],
        yaw,
        type_mask: PositionTargetTypemask::from_bits_truncate(MASK_POSITION_YAW),
        target_system: target,
        target_component: AUTOPILOT,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// SET_POSITION_TARGET_LOCAL_NED in LOCAL_NED; what `mask` ignores is sent as zero anyway.
fn velocity_target(
    target: u8,
    time_boot_ms: u32,
    v_ned: Vector3<f64>,
    yaw: f64,
    yaw_rate: f64,
    mask: u16,
) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        vx: finite_or_zero(v_ned.x),
        vy: finite_or_zero(v_ned.y),
        vz: finite_or_zero(v_ned.z),
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: finite_or_zero(yaw),
        yaw_rate: finite_or_zero(yaw_rate),
        type_mask: PositionTargetTypemask::from_bits_truncate(mask),
        target_system: target,
        target_component: AUTOPILOT,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// One axis of MANUAL_CONTROL: value / max scaled to +-1000.
pub fn manual_axis(value: f64, max: f64) -> i16 {
    if !(value.is_finite() && max > 0.0) {
        return 0;
    }
    (value / max * 1000.0).round().clamp(-1000.0, 1000.0) as i16
}

/// USV `force`: tau = [tau_u, tau_v, tau_r] as MANUAL_CONTROL.
pub fn usv_force(target: u8, tau: &Vector3<f64>, tau_max: &[f64; 3]) -> MavMessage {
    MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
        x: manual_axis(tau.x, tau_max[0]),
        y: manual_axis(tau.y, tau_max[1]),
        z: 0,
        r: manual_axis(tau.z, tau_max[2]),
        buttons: 0,
        target,
        ..Default::default()
    })
}

/// UAV `attitude`: the force F = [north, east, up] (N) at the held `yaw`.
pub fn uav_attitude(
    target: u8,
    time_boot_ms: u32,
    force: &Vector3<f64>,
    yaw: f64,
    thrust_max: f64,
) -> MavMessage {
    let a = controller::uav::attitude::force_to_attitude(force, yaw);
    let q = a.quaternion();
    let thrust = if thrust_max > 0.0 && a.thrust.is_finite() {
        (a.thrust / thrust_max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        q: q.map(finite_or_zero),
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust: thrust as f32,
        target_system: target,
        target_component: AUTOPILOT,
        type_mask: AttitudeTargetTypemask::from_bits_truncate(MASK_ATTITUDE),
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usv_velocity_mask_and_values() {
        match usv_velocity(2, 10, &Vector2::new(0.5, -0.25)) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!(sp.type_mask.bits(), 0x0DC7);
                assert_eq!((sp.vx, sp.vy, sp.vz), (0.5, -0.25, 0.0));
                assert_eq!(sp.target_system, 2);
                assert_eq!(sp.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn speed_course_reverses_behind() {
        match usv_speed_course(2, 0, &Vector2::new(0.0, 1.0), 0.0) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!(sp.type_mask.bits(), 0x09E7);
                assert!((sp.vx - 1.0).abs() < 1e-6 && sp.vy == 0.0);
                assert!((f64::from(sp.yaw) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
            }
            other => panic!("{other:?}"),
        }
        // Going south while facing north: reverse, keep facing north.
        match usv_speed_course(2, 0, &Vector2::new(-0.5, 0.0), 0.0) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert!((sp.vx + 0.5).abs() < 1e-6);
                assert!(f64::from(sp.yaw).abs() < 1e-6);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn speed_turn_rate_mask_and_values() {
        match usv_speed_turn_rate(3, 7, -0.4, 0.25) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!(sp.type_mask.bits(), 0x05C7);
                assert_eq!((sp.vx, sp.vy, sp.vz, sp.yaw_rate), (-0.4, 0.0, 0.0, 0.25));
                assert_eq!(sp.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
                assert_eq!(sp.target_system, 3);
            }
            other => panic!("{other:?}"),
        }
        match usv_speed_turn_rate(3, 7, f64::NAN, f64::INFINITY) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!((sp.vx, sp.yaw_rate), (0.0, 0.0));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn uav_velocity_is_converted_to_ned() {
        match uav_velocity(5, 0, &Vector3::new(1.0, 2.0, 0.5)) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!((sp.vx, sp.vy, sp.vz), (1.0, 2.0, -0.5));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn manual_control_scaling_clamps() {
        assert_eq!(manual_axis(50.0, 100.0), 500);
        assert_eq!(manual_axis(-500.0, 100.0), -1000);
        assert_eq!(manual_axis(f64::NAN, 100.0), 0);
        match usv_force(1, &Vector3::new(10.0, -8.0, 3.0), &[100.0, 80.0, 30.0]) {
            MavMessage::MANUAL_CONTROL(m) => {
                assert_eq!((m.x, m.y, m.r, m.target), (100, -100, 100, 1))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn hover_attitude_is_level_at_half_thrust() {
        match uav_attitude(5, 0, &Vector3::new(0.0, 0.0, 9.8), 0.0, 19.6) {
            MavMessage::SET_ATTITUDE_TARGET(a) => {
                assert!((a.thrust - 0.5).abs() < 1e-6);
                assert!((a.q[0] - 1.0).abs() < 1e-6 && a.q[1].abs() < 1e-6 && a.q[2].abs() < 1e-6);
                assert_eq!(a.type_mask.bits(), 0x07);
            }
            other => panic!("{other:?}"),
        }
        // Force north: nose down (negative pitch).
        match uav_attitude(5, 0, &Vector3::new(2.0, 0.0, 9.8), 0.0, 19.6) {
            MavMessage::SET_ATTITUDE_TARGET(a) => assert!(a.q[2] < 0.0, "{:?}", a.q),
            other => panic!("{other:?}"),
        }
    }
}
