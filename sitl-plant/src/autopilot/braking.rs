//! # How ArduPilot brings a vehicle to a stop
//!
//! * Copter ([`Stopping`]): entering GUIDED (`ModeGuided::velaccel_control_start` with zero
//!   velocity), a GUIDED velocity or acceleration target timing out, LOITER and BRAKE all
//!   shape the velocity target to zero from the current velocity with the position
//!   controller's acceleration limit (WPNAV_ACCEL in GUIDED and LOITER, 7.5 m/s/s in BRAKE,
//!   `BRAKE_MODE_DECEL_RATE`), integrating the position target as it goes: the copter stops
//!   where the ramp ends and holds that point. [`Stopping::at`] is that reference: position,
//!   velocity and acceleration at a time.
//! * Rover ([`rover_stopping_point`]): LOITER and GUIDED's loiter start at
//!   `AR_WPNav::get_stopping_location`, the current position plus v^2 / (2 x deceleration)
//!   along the velocity, with ATC_DECEL_MAX (0: ATC_ACCEL_MAX, 1 m/s/s).

use nalgebra::{Vector2, Vector3};

/// The rover's deceleration for its stopping point (m/s/s): ATC_ACCEL_MAX's default, which
/// ATC_DECEL_MAX = 0 (its default) defers to.
pub const ROVER_DECEL: f64 = 1.0;
/// ArduCopter BRAKE's deceleration (m/s/s, `BRAKE_MODE_DECEL_RATE` 750 cm/s/s).
pub const BRAKE_DECEL: f64 = 7.5;
/// ArduCopter's vertical acceleration limit while stopping in GUIDED and LOITER (m/s/s,
/// WPNAV_ACCEL_Z's default 100 cm/s/s).
pub const COPTER_DECEL_Z: f64 = 1.0;

/// A copter's stop: from `p0` with velocity `v0` at `t0`, decelerating at `decel_xy`
/// horizontally and `decel_z` vertically (world axes, altitude up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stopping {
    pub p0: Vector3<f64>,
    pub v0: Vector3<f64>,
    pub t0: f64,
    pub decel_xy: f64,
    pub decel_z: f64,
}

/// Distance, speed and acceleration along a ramp from `speed` down to 0 at `decel`, `tau`
/// seconds in (the speed is a magnitude, the caller gives the direction).
fn ramp(speed: f64, decel: f64, tau: f64) -> (f64, f64, f64) {
    if speed <= 0.0 || decel <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let stop = speed / decel;
    if tau >= stop {
        (speed * speed / (2.0 * decel), 0.0, 0.0)
    } else {
        (
            speed * tau - 0.5 * decel * tau * tau,
            speed - decel * tau,
            -decel,
        )
    }
}

impl Stopping {
    /// A stop starting now from `p`, `v`.
    pub fn new(p: Vector3<f64>, v: Vector3<f64>, t: f64, decel_xy: f64, decel_z: f64) -> Self {
        Self {
            p0: p,
            v0: v,
            t0: t,
            decel_xy,
            decel_z,
        }
    }

    /// Position, velocity and acceleration of the reference at `t`.
    pub fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let tau = (t - self.t0).max(0.0);
        let h = self.v0.xy();
        let speed = h.norm();
        let dir = if speed > 1e-9 {
            h / speed
        } else {
            Vector2::zeros()
        };
        let (d, v, a) = ramp(speed, self.decel_xy, tau);
        let (dz, vz, az) = ramp(self.v0.z.abs(), self.decel_z, tau);
        let sz = self.v0.z.signum();
        (
            self.p0 + Vector3::new(dir.x * d, dir.y * d, sz * dz),
            Vector3::new(dir.x * v, dir.y * v, sz * vz),
            Vector3::new(dir.x * a, dir.y * a, sz * az),
        )
    }

    /// Where the copter ends up.
    pub fn point(&self) -> Vector3<f64> {
        self.at(f64::INFINITY).0
    }
}

/// Where a boat at `p` moving at `v` (north, east) stops at [`ROVER_DECEL`].
pub fn rover_stopping_point(p: Vector2<f64>, v: Vector2<f64>) -> Vector2<f64> {
    p + v * (v.norm() / (2.0 * ROVER_DECEL))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_ramps_the_speed_down_and_holds_the_end() {
        let s = Stopping::new(
            Vector3::new(0.0, 0.0, 10.0),
            Vector3::new(3.0, 4.0, 0.0),
            1.0,
            2.5,
            1.0,
        );
        let (p, v, a) = s.at(2.0);
        assert!((v.norm() - 2.5).abs() < 1e-9 && (a.norm() - 2.5).abs() < 1e-9);
        assert!((p.xy().norm() - 3.75).abs() < 1e-9);
        let end = s.point();
        assert!((end.xy().norm() - 5.0).abs() < 1e-9, "{end}");
        assert_eq!(end.z, 10.0);
        assert_eq!(s.at(100.0).1, Vector3::zeros());
        let b = rover_stopping_point(Vector2::new(1.0, 0.0), Vector2::new(2.0, 0.0));
        assert_eq!(b, Vector2::new(3.0, 0.0));
    }
}
