//! Angle wrapping, the one copy every crate uses (the controller's heading errors, the
//! plant's dynamics and autopilot, the bridge's course reversal).

use std::f64::consts::{PI, TAU};

/// Wraps an angle to (-pi, pi], the range of ArduPilot's `wrap_PI` (so a heading of exactly
/// pi reads as pi, not -pi, on both sides of the link).
///
/// An angle already in range is returned unchanged, bit for bit: going through `rem_euclid`
/// would shift it by the rounding of `a + pi - pi`.
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// Wraps an angle to [0, 2 pi) (headings and courses as MAVLink's cdeg fields want them).
pub fn wrap_2pi(a: f64) -> f64 {
    a.rem_euclid(TAU)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_is_minus_pi_exclusive_to_pi_inclusive() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(0.5 + 4.0 * PI) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-0.5 - 2.0 * PI) + 0.5).abs() < 1e-12);
        for a in [-10.0, -PI, -1.0, 0.0, 1.0, PI, 7.0] {
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - turns.round()).abs() < 1e-12);
        }
        assert_eq!(wrap_angle(0.3), 0.3);
    }

    #[test]
    fn zero_to_two_pi() {
        assert!((wrap_2pi(-0.5) - (TAU - 0.5)).abs() < 1e-12);
        assert_eq!(wrap_2pi(0.0), 0.0);
        assert!(wrap_2pi(TAU) < 1e-12);
    }
}
