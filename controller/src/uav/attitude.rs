//! Eq 12, repaired (docs/control.md, "The paper's defects that stay"): the thrust T = |F| and the roll and pitch that
//! point the thrust axis along F at the current yaw, in MAVLink's NED/FRD Euler convention
//! (ZYX; roll right wing down positive, pitch nose up positive).

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// An attitude and thrust target for the autopilot's attitude loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct AttitudeTarget {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// Total thrust (N).
    pub thrust: f64,
}

impl AttitudeTarget {
    /// The NED attitude as a unit quaternion [w, x, y, z] (MAVLink's SET_ATTITUDE_TARGET order).
    pub fn quaternion(&self) -> [f64; 4] {
        let q = UnitQuaternion::from_euler_angles(self.roll, self.pitch, self.yaw);
        [q.w, q.i, q.j, q.k]
    }
}

/// Eq 12: F = [north, east, up] (N) and the current yaw to roll, pitch and T = |F|.
///
/// In NED the thrust force is -T R e3 with R = Rz(yaw) Ry(pitch) Rx(roll), so
/// F_n sin(yaw) - F_e cos(yaw) = -T sin(roll) and F_n cos(yaw) + F_e sin(yaw) =
/// -T cos(roll) sin(pitch), F_up = T cos(roll) cos(pitch). A zero force gives a level
/// attitude with zero thrust.
pub fn force_to_attitude(force: &Vector3<f64>, yaw: f64) -> AttitudeTarget {
    let thrust = force.norm();
    if !thrust.is_finite() || thrust <= 0.0 {
        return AttitudeTarget {
            yaw,
            ..Default::default()
        };
    }
    let (s, c) = yaw.sin_cos();
    let roll = ((force.y * c - force.x * s) / thrust)
        .clamp(-1.0, 1.0)
        .asin();
    let pitch = (-(force.x * c + force.y * s)).atan2(force.z);
    AttitudeTarget {
        roll,
        pitch,
        yaw,
        thrust,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// The physics: thrust T along -body z, rotated into NED, then up = -down.
    fn forward(a: &AttitudeTarget) -> Vector3<f64> {
        let r = Rotation3::from_euler_angles(a.roll, a.pitch, a.yaw);
        let f_ned = r * Vector3::new(0.0, 0.0, -a.thrust);
        Vector3::new(f_ned.x, f_ned.y, -f_ned.z)
    }

    #[test]
    fn hover_is_level() {
        let a = force_to_attitude(&Vector3::new(0.0, 0.0, 9.8), 0.3);
        assert!(a.roll.abs() < 1e-15 && a.pitch.abs() < 1e-15);
        assert!((a.thrust - 9.8).abs() < 1e-15);
        assert_eq!(a.yaw, 0.3);
    }

    #[test]
    fn hand_values_at_zero_yaw() {
        // North force: nose down (negative pitch) by atan(1/1) = 45 degrees.
        let a = force_to_attitude(&Vector3::new(1.0, 0.0, 1.0), 0.0);
        assert!((a.pitch + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(a.roll.abs() < 1e-12);
        // East force: right wing down (positive roll) by asin(1/sqrt 2).
        let a = force_to_attitude(&Vector3::new(0.0, 1.0, 1.0), 0.0);
        assert!((a.roll - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        assert!(a.pitch.abs() < 1e-12);
        assert!((a.thrust - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn inversion_round_trips_through_the_physics() {
        for &yaw in &[0.0, 0.7, -2.0, 3.0] {
            for f in [
                Vector3::new(1.0, -2.0, 9.0),
                Vector3::new(-3.0, 0.5, 4.0),
                Vector3::new(0.0, 0.0, 1.0),
                Vector3::new(2.0, 2.0, 0.5),
            ] {
                let a = force_to_attitude(&f, yaw);
                let back = forward(&a);
                assert!((back - f).norm() < 1e-12, "yaw={yaw} f={f} back={back}");
            }
        }
    }

    #[test]
    fn zero_force_is_level_and_finite() {
        let a = force_to_attitude(&Vector3::zeros(), 1.0);
        assert_eq!((a.roll, a.pitch, a.thrust), (0.0, 0.0, 0.0));
        let q = a.quaternion();
        assert!(q.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn quaternion_of_yaw_only() {
        let q = AttitudeTarget {
            yaw: std::f64::consts::FRAC_PI_2,
            ..Default::default()
        }
        .quaternion();
        let h = std::f64::consts::FRAC_PI_4;
        assert!((q[0] - h.cos()).abs() < 1e-12 && (q[3] - h.sin()).abs() < 1e-12);
    }
}
