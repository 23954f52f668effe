//! Frames: the plant's world frame (x north, y east, altitude up, metres from the geodetic
//! reference point) against MAVLink's NED local frame and its global (lat/lon/alt) positions.
//!
//! * The world frame is the dynamics' frame (`crate::world::World`): north, east, up.
//! * A vehicle's MAVLink local frame (LOCAL_POSITION_NED, SET_POSITION_TARGET_LOCAL_NED) is
//!   NED relative to that vehicle's EKF origin, a point in the world frame (see
//!   [`crate::autopilot::config::LocalOrigin`]).
//! * Global positions use ArduPilot's flat-earth scaling (`LOCATION_SCALING_FACTOR`: 1e-7
//!   degree of latitude = 0.011131884502145034 m, longitude scaled by cos(latitude)), so that
//!   GLOBAL_POSITION_INT minus LOCAL_POSITION_NED equals GPS_GLOBAL_ORIGIN as on ArduPilot.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Metres per 1e-7 degree of latitude (ArduPilot's `LOCATION_SCALING_FACTOR`).
pub const METRES_PER_E7_DEG: f64 = 0.011_131_884_502_145_034;

/// A geodetic point: latitude and longitude in degrees, altitude above mean sea level in
/// metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoPoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Default for GeoPoint {
    /// ArduPilot SITL's default location (CMAC, Canberra).
    fn default() -> Self {
        Self {
            lat_deg: -35.363_261,
            lon_deg: 149.165_230,
            alt_m: 584.0,
        }
    }
}

/// A global position in MAVLink's integer units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlobalInt {
    /// Latitude (degE7).
    pub lat: i32,
    /// Longitude (degE7).
    pub lon: i32,
    /// Altitude above mean sea level (mm).
    pub alt_mm: i32,
}

/// The geodetic reference of the world frame: world (0, 0, 0) is `reference`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeoFrame {
    reference: GeoPoint,
    lon_scale: f64,
}

impl GeoFrame {
    /// A frame whose world origin is `reference`.
    pub fn new(reference: GeoPoint) -> Self {
        let lon_scale = reference.lat_deg.to_radians().cos().max(0.01);
        Self {
            reference,
            lon_scale,
        }
    }

    /// The geodetic reference point.
    pub fn reference(&self) -> GeoPoint {
        self.reference
    }

    /// World [north, east, up] (m) to a global position.
    pub fn to_global(&self, p: &Vector3<f64>) -> GlobalInt {
        let lat0 = self.reference.lat_deg * 1e7;
        let lon0 = self.reference.lon_deg * 1e7;
        let lat = lat0 + p.x / METRES_PER_E7_DEG;
        let lon = lon0 + p.y / (METRES_PER_E7_DEG * self.lon_scale);
        GlobalInt {
            lat: lat.round() as i32,
            lon: lon.round() as i32,
            alt_mm: ((self.reference.alt_m + p.z) * 1000.0).round() as i32,
        }
    }

    /// A global position back to world [north, east, up] (m).
    pub fn to_world(&self, g: &GlobalInt) -> Vector3<f64> {
        let dlat = f64::from(g.lat) - self.reference.lat_deg * 1e7;
        let dlon = f64::from(g.lon) - self.reference.lon_deg * 1e7;
        Vector3::new(
            dlat * METRES_PER_E7_DEG,
            dlon * METRES_PER_E7_DEG * self.lon_scale,
            f64::from(g.alt_mm) / 1000.0 - self.reference.alt_m,
        )
    }
}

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

/// Wraps an angle to [-pi, pi).
pub fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Wraps an angle to [0, 2 pi).
pub fn wrap_2pi(a: f64) -> f64 {
    a.rem_euclid(std::f64::consts::TAU)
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
    fn global_round_trip_and_difference_is_the_origin() {
        let f = GeoFrame::new(GeoPoint::default());
        let p = Vector3::new(12.5, -7.25, 3.0);
        let g = f.to_global(&p);
        let back = f.to_world(&g);
        assert!((back - p).norm() < 0.02, "{back}");
        // 1 m north is about 89.8 units of 1e-7 degree.
        let north = f.to_global(&Vector3::new(1.0, 0.0, 0.0));
        let zero = f.to_global(&Vector3::zeros());
        assert_eq!(north.lat - zero.lat, 90);
        assert_eq!(zero.alt_mm, 584_000);
    }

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
        assert!((wrap_pi(3.0 * std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-12);
    }
}
