//! The copter's rotors under the paper's actuator fault: what force the actuators really
//! apply for a commanded force F.
//!
//! The fault of Eq. (10) is the actuators': rho ⊙ F + c, an efficiency loss rho and a bias c
//! per axis (N). Two physical facts of a rotor airframe bound it:
//!
//! * **The bias is the running motors'.** With the motors stopped (disarmed, a flight
//!   termination) the actuators push nothing, so c is applied only while they run. Armed
//!   on the ground they spin at idle (ArduCopter's MOT_SPIN_ARM), and the bias applies.
//! * **A rotor only pushes, and only so hard.** The net actuator force along the body up
//!   axis b3 lies in [0, `thrust_max`]: a thrust-only rotor cannot pull the airframe down, and
//!   a biased motor cannot spin beyond full thrust. The force across b3 (the horizontal part
//!   of the per-axis bias at level attitude) is left as the fault model gives it.
//!
//! The bounds on b3 apply to an attitude input only (a rotor airframe, whose body axis is
//! its lagged attitude). A force input is the paper's fully actuated point mass (Eq. (13)):
//! rho ⊙ F + c exactly, so the offline experiment and its results do not change.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The state and limits of the rotors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Rotors {
    /// The motors run (the autopilot is armed): the bias applies.
    pub running: bool,
    /// The most net thrust along the body up axis (N); none: unbounded above.
    pub thrust_max: Option<f64>,
}

impl Default for Rotors {
    /// Running, unbounded: the paper's vehicle, which is always flying.
    fn default() -> Self {
        Self {
            running: true,
            thrust_max: None,
        }
    }
}

impl Rotors {
    /// The force the actuators apply for the commanded `force` with efficiency `rho` and
    /// bias `bias`: Eq. (10)'s rho ⊙ F + c, the bias only while running; with `body_up`
    /// (the unit body up axis of a rotor airframe) its component along that axis bounded to
    /// [0, `thrust_max`].
    pub fn applied(
        &self,
        force: &Vector3<f64>,
        rho: &Vector3<f64>,
        bias: &Vector3<f64>,
        body_up: Option<&Vector3<f64>>,
    ) -> Vector3<f64> {
        let mut f = rho.component_mul(force);
        if self.running {
            f += bias;
        }
        let Some(b3) = body_up else {
            return f;
        };
        let along = f.dot(b3);
        let bounded = along.clamp(0.0, self.thrust_max.unwrap_or(f64::INFINITY).max(0.0));
        f + (bounded - along) * b3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stopped_motors_apply_no_bias() {
        let bias = Vector3::new(20.0, -20.0, 20.0);
        let rho = Vector3::repeat(0.01);
        let up = Vector3::z();
        let stopped = Rotors {
            running: false,
            thrust_max: Some(19.6),
        };
        // No thrust commanded: no force at all, with or without a body axis.
        assert_eq!(
            stopped.applied(&Vector3::zeros(), &rho, &bias, Some(&up)),
            Vector3::zeros()
        );
        assert_eq!(
            stopped.applied(&Vector3::zeros(), &rho, &bias, None),
            Vector3::zeros()
        );
        let running = Rotors {
            running: true,
            ..stopped
        };
        assert_eq!(running.applied(&Vector3::zeros(), &rho, &bias, None), bias);
    }

    #[test]
    fn a_rotor_neither_pulls_down_nor_exceeds_full_thrust() {
        let r = Rotors {
            running: true,
            thrust_max: Some(19.6),
        };
        let rho = Vector3::repeat(1.0);
        let up = Vector3::z();
        let hover = Vector3::new(0.0, 0.0, 9.8);
        // A downward bias beyond the thrust: nothing along b3, the rest kept.
        let down = Vector3::new(3.0, 0.0, -20.0);
        let f = r.applied(&hover, &rho, &down, Some(&up));
        assert_eq!(f, Vector3::new(3.0, 0.0, 0.0));
        // An upward bias beyond full thrust: full thrust.
        let f = r.applied(&hover, &rho, &Vector3::new(0.0, 0.0, 20.0), Some(&up));
        assert!((f.z - 19.6).abs() < 1e-12, "{f}");
        // Tilted 90 degrees about north (b3 east): the bound acts along east only.
        let east = Vector3::y();
        let f = r.applied(
            &Vector3::new(0.0, 5.0, 0.0),
            &rho,
            &Vector3::new(0.0, -8.0, 2.0),
            Some(&east),
        );
        assert_eq!(f, Vector3::new(0.0, 0.0, 2.0));
        // A force input (no body axis) is the paper's point mass: rho ⊙ F + c as it is.
        let f = r.applied(&hover, &rho, &down, None);
        assert_eq!(f, hover + down);
    }
}
