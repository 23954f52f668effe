//! Frames, in one place (spec, "Frames and units"):
//!
//! * MAVLink LOCAL_NED (x north, y east, z down) <-> the controller's altitude-up frame
//!   (north, east, altitude h = -z).
//! * Geodetic (MAVLink degE7 / mm) -> local NED around the mission origin, with ArduPilot's
//!   flat-earth scaling (`LOCATION_SCALING_FACTOR`, longitude scaled by cos(latitude)), the
//!   same approximation the autopilots use, so that GLOBAL_POSITION_INT minus
//!   LOCAL_POSITION_NED equals GPS_GLOBAL_ORIGIN to the integer rounding (about 1 cm).
//! * Each autopilot's LOCAL_POSITION_NED has its own origin (its EKF origin). A vehicle's
//!   position in the mission frame is its LOCAL_POSITION_NED plus the mission-frame position
//!   of its origin, taken from GPS_GLOBAL_ORIGIN, or, until that arrives, estimated as
//!   GLOBAL_POSITION_INT - LOCAL_POSITION_NED.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Metres per 1e-7 degree of latitude (ArduPilot's `LOCATION_SCALING_FACTOR`).
pub const METRES_PER_E7_DEG: f64 = 0.011_131_884_502_145_034;

/// A geodetic point (degrees, metres above mean sea level).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geo {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}

impl Geo {
    /// From MAVLink's integer units (degE7, mm).
    pub fn from_int(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Self {
        Self {
            lat_deg: f64::from(lat_e7) * 1e-7,
            lon_deg: f64::from(lon_e7) * 1e-7,
            alt_m: f64::from(alt_mm) * 1e-3,
        }
    }
}

/// The mission frame: local NED around `origin`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionFrame {
    origin: Geo,
    lon_scale: f64,
}

impl MissionFrame {
    pub fn new(origin: Geo) -> Self {
        Self {
            origin,
            lon_scale: origin.lat_deg.to_radians().cos().max(0.01),
        }
    }

    pub fn origin(&self) -> Geo {
        self.origin
    }

    /// A geodetic point in the mission frame, NED (m).
    pub fn to_ned(&self, g: &Geo) -> Vector3<f64> {
        let dlat_e7 = (g.lat_deg - self.origin.lat_deg) * 1e7;
        let dlon_e7 = (g.lon_deg - self.origin.lon_deg) * 1e7;
        Vector3::new(
            dlat_e7 * METRES_PER_E7_DEG,
            dlon_e7 * METRES_PER_E7_DEG * self.lon_scale,
            -(g.alt_m - self.origin.alt_m),
        )
    }

    /// A mission-frame NED point back to geodetic.
    pub fn to_geo(&self, ned: &Vector3<f64>) -> Geo {
        Geo {
            lat_deg: self.origin.lat_deg + ned.x / METRES_PER_E7_DEG * 1e-7,
            lon_deg: self.origin.lon_deg + ned.y / (METRES_PER_E7_DEG * self.lon_scale) * 1e-7,
            alt_m: self.origin.alt_m - ned.z,
        }
    }
}

/// NED position or velocity to the altitude-up frame [north, east, up].
pub fn ned_to_up(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, -v.z)
}

/// Altitude-up [north, east, up] to NED (the map is its own inverse).
pub fn up_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, -v.z)
}

/// Ground velocity (north, east) into the body frame (surge, sway) at yaw `psi`:
/// R1(psi)^T v.
pub fn ne_to_body(psi: f64, v: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y)
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CMAC: Geo = Geo {
        lat_deg: -35.363_261,
        lon_deg: 149.165_230,
        alt_m: 584.0,
    };

    #[test]
    fn geodetic_round_trip_and_scale() {
        let f = MissionFrame::new(CMAC);
        assert!(f.to_ned(&CMAC).norm() < 1e-9);
        let p = Vector3::new(12.5, -7.25, -5.0);
        let back = f.to_ned(&f.to_geo(&p));
        assert!((back - p).norm() < 1e-6, "{back}");
        // One microdegree of latitude is about 11 cm everywhere.
        let g = Geo {
            lat_deg: CMAC.lat_deg + 1e-6,
            ..CMAC
        };
        assert!((f.to_ned(&g).x - 0.111_318_845).abs() < 1e-6);
        // Longitude shrinks with cos(latitude).
        let g = Geo {
            lon_deg: CMAC.lon_deg + 1e-6,
            ..CMAC
        };
        let expect = 0.111_318_845 * CMAC.lat_deg.to_radians().cos();
        assert!((f.to_ned(&g).y - expect).abs() < 1e-6);
        // Up is negative z.
        let g = Geo {
            alt_m: CMAC.alt_m + 5.0,
            ..CMAC
        };
        assert!((f.to_ned(&g).z + 5.0).abs() < 1e-9);
    }

    #[test]
    fn integer_units() {
        let g = Geo::from_int(-353_632_610, 1_491_652_300, 584_000);
        assert!((g.lat_deg - CMAC.lat_deg).abs() < 1e-9);
        assert!((g.lon_deg - CMAC.lon_deg).abs() < 1e-9);
        assert!((g.alt_m - 584.0).abs() < 1e-9);
    }

    #[test]
    fn ned_and_altitude_up() {
        let ned = Vector3::new(1.0, 2.0, -5.0);
        assert_eq!(ned_to_up(&ned), Vector3::new(1.0, 2.0, 5.0));
        assert_eq!(up_to_ned(&ned_to_up(&ned)), ned);
    }

    #[test]
    fn body_rotation() {
        let psi = std::f64::consts::FRAC_PI_2; // facing east
        let b = ne_to_body(psi, &Vector2::new(0.0, 1.0));
        assert!((b - Vector2::new(1.0, 0.0)).norm() < 1e-12);
        let b = ne_to_body(psi, &Vector2::new(1.0, 0.0));
        assert!((b - Vector2::new(0.0, -1.0)).norm() < 1e-12); // north is to port
    }

    #[test]
    fn wrapping() {
        use std::f64::consts::PI;
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_pi(-0.5 - 2.0 * PI) + 0.5).abs() < 1e-12);
    }
}
