//! # What the autopilot sees of its vehicle
//!
//! [`Kinematics`]: position, velocity, heading and ground contact, in the world axes
//! (north, east, up), sampled by the plant before every autopilot call.

use nalgebra::Vector3;

/// The vehicle's kinematic state the autopilot sees (world axes, altitude up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub yaw: f64,
    /// Resting on the ground (copter with ground contact at altitude 0).
    pub on_ground: bool,
}
