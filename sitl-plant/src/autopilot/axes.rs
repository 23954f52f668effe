//! Axes: the plant's world axes (x north, y east, altitude up, metres from the geodetic
//! reference point) against MAVLink's local NED, and attitude quaternions.
//!
//! * The world axes is the dynamics' axes (`crate::world::World`): north, east, up.
//! * A vehicle's MAVLink local NED (LOCAL_POSITION_NED, SET_POSITION_TARGET_LOCAL_NED) is
//!   NED relative to that vehicle's EKF origin, a point in the world axes (see
//!   [`crate::autopilot::config::LocalOrigin`]).
//! * Global positions: the world axes is NED around the geodetic reference with its vertical
//!   flipped ([`flip_vertical`]), converted with ArduPilot's flat-earth scaling by
//!   [`ardupilot::GeoPlane`], so that GLOBAL_POSITION_INT minus LOCAL_POSITION_NED equals
//!   GPS_GLOBAL_ORIGIN as on ArduPilot.
//! * Angles wrap with `controller::angle`.

use nalgebra::{Vector2, Vector3};

/// World [north, east, up] to NED relative to `origin` (a world point).
pub fn world_to_ned(origin: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(p.x - origin.x, p.y - origin.y, -(p.z - origin.z))
}

/// NED relative to `origin` to world [north, east, up].
pub fn ned_to_world(origin: &Vector3<f64>, ned: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(origin.x + ned.x, origin.y + ned.y, origin.z - ned.z)
}

/// A velocity or acceleration [north, east, up] to NED, or back (the map is its own inverse).
pub fn flip_vertical(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, -v.z)
}

/// Rotates a body-frame horizontal vector (forward, right) by `yaw` into (north, east).
pub fn body_to_ne(yaw: f64, v: Vector2<f64>) -> Vector2<f64> {
    let (s, c) = yaw.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Euler ZYX (roll, pitch, yaw) of a unit quaternion [w, x, y, z] (MAVLink's order).
pub fn quaternion_to_euler(q: [f64; 4]) -> (f64, f64, f64) {
    let [w, x, y, z] = q;
    let n = (w * w + x * x + y * y + z * z).sqrt();
    let (w, x, y, z) = if n > 1e-9 {
        (w / n, x / n, y / n, z / n)
    } else {
        (1.0, 0.0, 0.0, 0.0)
    };
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

/// Unit quaternion [w, x, y, z] of Euler ZYX angles.
pub fn euler_to_quaternion(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ned_conversions() {
        let origin = Vector3::new(1.0, 2.0, 0.0);
        let p = Vector3::new(4.0, 6.0, 5.0);
        let ned = world_to_ned(&origin, &p);
        assert_eq!(ned, Vector3::new(3.0, 4.0, -5.0));
        assert_eq!(ned_to_world(&origin, &ned), p);
        let v = body_to_ne(std::f64::consts::FRAC_PI_2, Vector2::new(1.0, 0.0));
        assert!((v - Vector2::new(0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn quaternion_round_trip() {
        let (r, p, y) = (0.1, -0.2, 2.5);
        let q = euler_to_quaternion(r, p, y);
        let (r2, p2, y2) = quaternion_to_euler(q);
        assert!((r - r2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (y - y2).abs() < 1e-12);
    }
}
