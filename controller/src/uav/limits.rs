//! The UAV's force and tilt limits (**I**, docs/control.md): a multicopter pushes only along its thrust
//! axis, tilts only so far, and has a largest thrust.

use nalgebra::Vector3;

use crate::config::UavLimits;

/// Limits `force` = [north, east, up]: the vertical part is kept at or above zero; the
/// horizontal part is shortened to the tilt limit; above `force_max` the vertical part keeps
/// priority (altitude first) and the horizontal part takes what is left. Returns the limited
/// force and whether anything was clipped.
pub fn limit_force(force: &Vector3<f64>, limits: &UavLimits) -> (Vector3<f64>, bool) {
    let mut up = force.z.max(0.0);
    let mut horiz = nalgebra::Vector2::new(force.x, force.y);
    if let Some(tilt) = limits.tilt_max {
        let h_max = up * tilt.tan();
        let h = horiz.norm();
        if h > h_max {
            horiz *= if h > 0.0 { h_max / h } else { 0.0 };
        }
    }
    if let Some(f_max) = limits.force_max {
        up = up.min(f_max);
        let h_room = (f_max * f_max - up * up).max(0.0).sqrt();
        let h = horiz.norm();
        if h > h_room {
            horiz *= h_room / h;
        }
    }
    let out = Vector3::new(horiz.x, horiz.y, up);
    (out, out != *force)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_limits_nothing_changes() {
        let f = Vector3::new(1.0, -1.0, 9.8);
        assert_eq!(limit_force(&f, &UavLimits::default()), (f, false));
    }

    #[test]
    fn tilt_is_limited_keeping_the_direction() {
        let l = UavLimits {
            force_max: None,
            tilt_max: Some(std::f64::consts::FRAC_PI_4),
        };
        let (f, sat) = limit_force(&Vector3::new(3.0, 4.0, 2.0), &l);
        assert!(sat);
        // |F_h| limited to F_up tan(45 deg) = 2, along (3, 4)/5.
        assert!((f - Vector3::new(1.2, 1.6, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn vertical_has_priority_at_the_force_limit() {
        let l = UavLimits {
            force_max: Some(10.0),
            tilt_max: None,
        };
        let (f, _) = limit_force(&Vector3::new(10.0, 0.0, 8.0), &l);
        assert!((f - Vector3::new(6.0, 0.0, 8.0)).norm() < 1e-12);
        let (f, _) = limit_force(&Vector3::new(1.0, 0.0, 20.0), &l);
        assert_eq!(f, Vector3::new(0.0, 0.0, 10.0));
        let (f, sat) = limit_force(&Vector3::new(0.0, 0.0, -3.0), &l);
        assert!(sat);
        assert_eq!(f, Vector3::zeros());
    }
}
