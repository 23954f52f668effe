//! Axes and the mission plane, in one place (docs/control.md):
//!
//! * MAVLink LOCAL_NED (x north, y east, z down) <-> the controller's altitude-up axes
//!   (north, east, altitude h = -z).
//! * Geodetic (MAVLink degE7 / mm) -> local NED around the mission origin ([`MissionPlane`],
//!   the `ardupilot` crate's `GeoPlane`), with ArduPilot's flat-earth scaling
//!   (`LOCATION_SCALING_FACTOR`, longitude scaled by cos(latitude)), the
//!   same approximation the autopilots use, so that GLOBAL_POSITION_INT minus
//!   LOCAL_POSITION_NED equals GPS_GLOBAL_ORIGIN to the integer rounding (about 1 cm).
//! * Each autopilot's LOCAL_POSITION_NED has its own origin (its EKF origin). A vehicle's
//!   position in the mission plane is its LOCAL_POSITION_NED plus the mission-plane position
//!   of its origin, taken from GPS_GLOBAL_ORIGIN, or, until that arrives, estimated as
//!   GLOBAL_POSITION_INT - LOCAL_POSITION_NED.
//! * Angles wrap to (-pi, pi] ([`wrap_pi`], the controller's `angle::wrap_angle`).

use nalgebra::{Vector2, Vector3};

pub use ardupilot::geo::Geo;
pub use controller::angle::wrap_angle as wrap_pi;

/// The mission plane: local NED around the mission origin, with ArduPilot's flat-earth
/// scaling ([`ardupilot::GeoPlane`], shared with the plant).
pub type MissionPlane = ardupilot::GeoPlane;

/// NED position or velocity to the altitude-up axes [north, east, up].
pub fn ned_to_up(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, -v.z)
}

/// Altitude-up [north, east, up] to NED (the map is its own inverse).
pub fn up_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, -v.z)
}

/// Ground velocity (north, east) into the body axes (surge, sway) at yaw `psi`:
/// R1(psi)^T v.
pub fn ne_to_body(psi: f64, v: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(c * v.x + s * v.y, -s * v.x + c * v.y)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
