//! The leader's reference trajectory eta_r(t) with analytic derivatives (Assumption 1: smooth
//! and bounded), and the heading reference the yaw loop tracks.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::route::Route;
pub use crate::types::ReferenceSample;

/// The leader's reference trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Reference {
    /// centre + radius [cos(omega t + phase), sin(omega t + phase)].
    Circle {
        centre: Vector2<f64>,
        radius: f64,
        omega: f64,
        phase: f64,
    },
    /// start + speed t [cos heading, sin heading].
    Line {
        start: Vector2<f64>,
        heading: f64,
        speed: f64,
    },
    /// A fixed point.
    Hold { point: Vector2<f64> },
    /// Waypoints made flyable: lines and arcs, a bounded speed profile ([`Route`]).
    Route(Box<Route>),
}

impl Reference {
    /// Paper, section 5.1.1: eta_r = 5 [cos 0.1t, sin 0.1t].
    pub fn paper() -> Self {
        Reference::Circle {
            centre: Vector2::zeros(),
            radius: 5.0,
            omega: 0.1,
            phase: 0.0,
        }
    }

    pub fn sample(&self, t: f64) -> ReferenceSample {
        match *self {
            Reference::Circle {
                centre,
                radius,
                omega,
                phase,
            } => {
                let (s, c) = (omega * t + phase).sin_cos();
                let w2 = omega * omega;
                ReferenceSample {
                    p: centre + radius * Vector2::new(c, s),
                    v: radius * omega * Vector2::new(-s, c),
                    a: -radius * w2 * Vector2::new(c, s),
                    j: radius * w2 * omega * Vector2::new(s, -c),
                }
            }
            Reference::Line {
                start,
                heading,
                speed,
            } => {
                let (s, c) = heading.sin_cos();
                let dir = Vector2::new(c, s);
                ReferenceSample {
                    p: start + speed * t * dir,
                    v: speed * dir,
                    a: Vector2::zeros(),
                    j: Vector2::zeros(),
                }
            }
            Reference::Hold { point } => ReferenceSample {
                p: point,
                ..Default::default()
            },
            Reference::Route(ref r) => r.sample(t),
        }
    }

    /// The fastest a slot of the formation runs on this reference (m/s), every slot within
    /// `reach` (m) of the reference point: the reference's top speed; with the offsets in
    /// the leader's axes (`leader_axes`), up to (1 + reach kappa) times it on a turn of
    /// curvature kappa.
    pub fn top_slot_speed(&self, reach: f64, leader_axes: bool) -> f64 {
        match self {
            Reference::Circle { radius, omega, .. } => {
                let v = (radius * omega).abs();
                if leader_axes && radius.abs() > 0.0 {
                    v * (1.0 + reach / radius.abs())
                } else {
                    v
                }
            }
            Reference::Line { speed, .. } => speed.abs(),
            Reference::Hold { .. } => 0.0,
            Reference::Route(r) => r.top_slot_speed(reach, leader_axes),
        }
    }

    /// The heading to hold where the reference stands still (rad): a route's own heading
    /// (at rest at its ends), none for the others (the last defined heading is held).
    pub fn heading_at_rest(&self, t: f64) -> Option<f64> {
        match self {
            Reference::Route(r) => Some(r.heading(t)),
            _ => None,
        }
    }

    /// The heading psi_d at `t` (rad): the velocity's, where the reference moves; else its
    /// heading at rest, else `fallback`. The leader's axes at the start of a run are these:
    /// a circle or a line moves from its first instant on.
    pub fn heading_at(&self, t: f64, fallback: f64) -> f64 {
        heading_of(&self.sample(t), self.heading_at_rest(t).unwrap_or(fallback)).psi
    }
}

/// Heading psi_d of a velocity and its first two derivatives (rad, rad/s, rad/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadingSample {
    pub psi: f64,
    pub dpsi: f64,
    pub ddpsi: f64,
}

/// Below this speed (m/s) the reference heading is undefined and `fallback` is held.
pub const MIN_HEADING_SPEED: f64 = 1e-3;

/// psi_d = atan2(v_y, v_x) of the reference velocity, with dpsi = (v x a)/|v|^2 and its
/// derivative; `fallback` (held, derivatives zero) when the speed is below
/// [`MIN_HEADING_SPEED`].
pub fn heading_of(r: &ReferenceSample, fallback: f64) -> HeadingSample {
    let v2 = r.v.norm_squared();
    if v2 < MIN_HEADING_SPEED * MIN_HEADING_SPEED {
        return HeadingSample {
            psi: fallback,
            dpsi: 0.0,
            ddpsi: 0.0,
        };
    }
    let cross = r.v.x * r.a.y - r.v.y * r.a.x;
    let dcross = r.v.x * r.j.y - r.v.y * r.j.x;
    let dv2 = 2.0 * r.v.dot(&r.a);
    HeadingSample {
        psi: r.v.y.atan2(r.v.x),
        dpsi: cross / v2,
        ddpsi: (dcross * v2 - cross * dv2) / (v2 * v2),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_derivatives_match_finite_differences() {
        let r = Reference::paper();
        let h = 1e-5;
        for &t in &[0.0, 1.3, 7.9, 25.0] {
            let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
            assert!(((c.p - a.p) / (2.0 * h) - b.v).norm() < 1e-8);
            assert!(((c.v - a.v) / (2.0 * h) - b.a).norm() < 1e-8);
            assert!(((c.a - a.a) / (2.0 * h) - b.j).norm() < 1e-8);
        }
    }

    #[test]
    fn circle_heading_is_the_tangent_turning_at_omega() {
        let r = Reference::paper();
        let h = heading_of(&r.sample(0.0), 0.0);
        assert!((h.psi - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((h.dpsi - 0.1).abs() < 1e-12);
        assert!(h.ddpsi.abs() < 1e-12);
    }

    #[test]
    fn heading_falls_back_when_standing_still() {
        let r = Reference::Hold {
            point: Vector2::new(1.0, 2.0),
        };
        let h = heading_of(&r.sample(3.0), 0.7);
        assert_eq!(h.psi, 0.7);
        assert_eq!(h.dpsi, 0.0);
    }
}
