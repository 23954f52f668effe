//! The way round a boat out of the formation. The planned transitions keep the boats in the
//! formation apart, but a boat out of it (lost, or back and not yet rejoined) stops where
//! its own autopilot stops it: a fixed point on the ground that the slots, moving with the
//! reference, sweep over (the V's tail runs down the track of a leader that stopped on it).
//! Each slot coming up to it goes round it instead: beside the boat out the slot is moved
//! across its course to [`Obstacle::radius`] from it, the move eased in and out along the
//! course so that its lateral acceleration stays within [`DETOUR_LATERAL_ACCEL_M_S2`] and
//! changes without a jump.
//!
//! In the slot's course axes at the obstacle (along `s`, across `n`, the slot at (x, y)), a
//! slot on the side `sigma` at `sigma y < R` is moved across by `D = (R - sigma y) w(x)`,
//! with `w = 1` for `|x| <= R` (the disc is cleared) and a smootherstep down to 0 over the
//! ramp `L` beyond. Its rate and acceleration follow from `x' = v.s`, `y' = v.n`,
//! `x'' = a.s`, `y'' = a.n` with the axes held over the step (the course's own turn and
//! the jerk's term are left out).
//!
//! The side is chosen as the slot enters the ramp coming towards the obstacle: the side it
//! is on (the shorter way; on the centre line, the right of its course in north and east),
//! unless the way round there comes nearer another boat of the formation than the
//! separation and the clearance and the other side leaves more room (taken only with half
//! the ramp still ahead, so that the way there does not cross the disc). It is kept until
//! the slot leaves the ramp, so that a slot crossing the centre line does not jump to the
//! other side. A slot already past the obstacle when it appears is left alone.
//!
//! The formation's step takes each boat's way round every boat out ([`Formation`]'s
//! `step_detours`), off unless `FormationConfig::detour` is set. A boat in the formation
//! but not heard now (`Formation::set_unheard`) is gone round in the same way: its
//! autopilot may have taken it anywhere on the disc since.

use nalgebra::Vector2;

use super::{slot_motion, Formation};
use crate::reference::{HeadingSample, ReferenceSample};
use crate::transition::PLAN_CLEARANCE_M;
use crate::types::FormationMeasurement;

/// How long (s) a boat out of the formation may go on from where it was last seen:
/// ArduPilot Rover drops a guided velocity target 3 s after the last one and stops.
pub const LOST_COURSE_S: f64 = 3.0;

/// The largest lateral acceleration (m/s^2) of a slot going round a boat out: three times a
/// route's corners (0.1 m/s^2), since a boat lost in the way gives less notice than a
/// corner known in advance.
pub const DETOUR_LATERAL_ACCEL_M_S2: f64 = 0.3;

/// Below this speed (m/s) a slot has no course: it is pushed straight out of the disc.
const AT_REST_M_S: f64 = 1e-3;

/// A boat out of the formation as the others see it: a disc round where it may stand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    pub centre: Vector2<f64>,
    pub radius: f64,
}

impl Obstacle {
    /// The boat last seen at `p` making `v`: it may stand anywhere it can reach in
    /// [`LOST_COURSE_S`] (it turns from its heading to its last guided target's, and the
    /// waves set it off that course), and the others keep `min_separation` and the
    /// planner's clearance from that. None for a position that is not finite.
    pub fn of_boat(p: Vector2<f64>, v: Vector2<f64>, min_separation: f64) -> Option<Self> {
        let speed = v.norm();
        let course = if speed.is_finite() { speed } else { 0.0 };
        p.iter().all(|x| x.is_finite()).then_some(Self {
            centre: p,
            radius: min_separation + PLAN_CLEARANCE_M + course * LOST_COURSE_S,
        })
    }
}

/// The window w(|x|) (1 on the obstacle, a smootherstep down to 0 over the ramp beyond,
/// its acceleration continuous) and its first two derivatives in |x|.
fn window(ax: f64, r: f64, ramp: f64) -> (f64, f64, f64) {
    if ax <= r {
        return (1.0, 0.0, 0.0);
    }
    let u = (ax - r) / ramp;
    if u >= 1.0 {
        return (0.0, 0.0, 0.0);
    }
    let (u2, v) = (u * u, 1.0 - u);
    (
        1.0 - u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        -30.0 * u2 * v * v / ramp,
        -60.0 * u * v * (1.0 - 2.0 * u) / (ramp * ramp),
    )
}

/// The largest |w''| of the smootherstep (at u = (3 - sqrt 3) / 6), in units of 1 / ramp^2.
const WINDOW_PEAK_CURVATURE: f64 = 5.7735;

/// The detour of `slot` round `obstacle`: the displacement (position, rate, acceleration)
/// to add to it. `side` is this slot's side of this obstacle, kept between steps (none
/// outside the ramp); `room(p)` is how far a point is from the other boats of the
/// formation, and `keep` the room a side must leave to be taken against the shorter way.
pub fn detour(
    slot: &ReferenceSample,
    obstacle: &Obstacle,
    side: &mut Option<f64>,
    room: impl Fn(Vector2<f64>) -> f64,
    keep: f64,
) -> ReferenceSample {
    let zero = ReferenceSample::default();
    let r = obstacle.radius;
    let q = slot.p - obstacle.centre;
    let judged = r > 0.0 && q.iter().all(|x| x.is_finite());
    if !judged {
        *side = None;
        return zero;
    }
    let speed = slot.v.norm();
    let moving = speed > AT_REST_M_S;
    if !moving {
        // No course to ease along: out of the disc the shortest way.
        *side = None;
        let d = q.norm();
        if d >= r {
            return zero;
        }
        let u = if d > 0.0 {
            q / d
        } else {
            Vector2::new(0.0, 1.0)
        };
        return ReferenceSample {
            p: u * (r - d),
            ..zero
        };
    }
    let s = slot.v / speed;
    let n = Vector2::new(-s.y, s.x);
    let (x, y) = (q.dot(&s), q.dot(&n));
    // Eased in over a ramp where D'' = D_max 5.77 / L^2 v^2 stays within the lateral
    // acceleration for the largest move (2R, from the far edge), never shorter than R.
    let ramp = (WINDOW_PEAK_CURVATURE * 2.0 * r * speed * speed / DETOUR_LATERAL_ACCEL_M_S2)
        .sqrt()
        .max(r);
    let (w, dw, ddw) = window(x.abs(), r, ramp);
    if w == 0.0 {
        *side = None;
        return zero;
    }
    if side.is_none() && x > 0.0 {
        return zero;
    }
    let sigma = *side.get_or_insert_with(|| {
        let near = if y < 0.0 { -1.0 } else { 1.0 };
        // Where the slot would be beside the obstacle on each side.
        let beside = |sg: f64| slot.p + n * (sg * (r - sg * y).max(0.0));
        let (here, there) = (room(beside(near)), room(beside(-near)));
        // The far side only with the ramp's first half still ahead: nearer, the way there
        // would cross the disc.
        if x < -(r + ramp / 2.0) && here < keep && there > here {
            -near
        } else {
            near
        }
    });
    let ys = sigma * y;
    if ys >= r {
        return zero;
    }
    let (dx, dys) = (slot.v.dot(&s), sigma * slot.v.dot(&n));
    let (ddx, ddys) = (slot.a.dot(&s), sigma * slot.a.dot(&n));
    let dw = dw * x.signum();
    let gap = r - ys;
    let d = gap * w;
    let d1 = -dys * w + gap * dw * dx;
    let d2 = -ddys * w - 2.0 * dys * dw * dx + gap * (ddw * dx * dx + dw * ddx);
    let across = n * sigma;
    ReferenceSample {
        p: across * d,
        v: across * d1,
        a: across * d2,
        j: Vector2::zeros(),
    }
}

impl Formation {
    /// Each boat's way round the boats out of the formation this step (into `around` and
    /// `detour_now`): its slot on the reference sample `r` and heading `h`, the boats out at
    /// their positions in `m`.
    pub(super) fn step_detours(
        &mut self,
        r: &ReferenceSample,
        h: &HeadingSample,
        m: &FormationMeasurement,
    ) {
        let n = self.usvs.len();
        self.detour_side.resize(n * n, None);
        self.detour_now.resize(n, Vector2::zeros());
        self.slot_now.resize(n, ReferenceSample::default());
        self.around.resize(n, ReferenceSample::default());
        let axes = self.config.axes;
        for i in 0..n {
            let mi = slot_motion(axes, &self.offset_now[i], h);
            self.slot_now[i] = ReferenceSample {
                p: r.p + mi.w,
                v: r.v + mi.dw,
                a: r.a + mi.ddw,
                j: r.j + mi.dddw,
            };
            self.around[i] = ReferenceSample::default();
        }
        if !self.config.detour {
            self.detour_side.iter_mut().for_each(|s| *s = None);
            self.detour_now
                .iter_mut()
                .for_each(|d| *d = Vector2::zeros());
            return;
        }
        let keep = self.config.min_separation + crate::transition::PLAN_CLEARANCE_M;
        for k in 0..n {
            let boat = &m.usvs[k];
            // A boat not heard may be anywhere its autopilot took it since: it is planned
            // round as a boat out is.
            let obstacle = (!self.active[k] || self.unheard[k])
                .then(|| {
                    Obstacle::of_boat(boat.position(), boat.vel_ne, self.config.min_separation)
                })
                .flatten();
            for i in 0..n {
                let side = &mut self.detour_side[i * n + k];
                let Some(obstacle) = obstacle.filter(|_| self.active[i] && !self.unheard[i]) else {
                    *side = None;
                    continue;
                };
                // How far a point is from the other boats in the formation: their slots now,
                // with their ways round as at the last step.
                let (slots, last) = (&self.slot_now, &self.detour_now);
                let (active, unheard) = (&self.active, &self.unheard);
                let room = |p: Vector2<f64>| {
                    (0..n)
                        .filter(|j| *j != i && active[*j] && !unheard[*j])
                        .map(|j| (p - (slots[j].p + last[j])).norm())
                        .fold(f64::INFINITY, f64::min)
                };
                let d = detour(
                    &add(&slots[i], &self.around[i]),
                    &obstacle,
                    side,
                    room,
                    keep,
                );
                self.around[i] = add(&self.around[i], &d);
            }
        }
        for (now, d) in self.detour_now.iter_mut().zip(&self.around) {
            *now = d.p;
        }
    }
}

/// A target and a displacement of it (position and its derivatives) summed.
pub(super) fn add(a: &ReferenceSample, b: &ReferenceSample) -> ReferenceSample {
    ReferenceSample {
        p: a.p + b.p,
        v: a.v + b.v,
        a: a.a + b.a,
        j: a.j + b.j,
    }
}

/// One displacement less another.
pub(super) fn less(a: &ReferenceSample, b: &ReferenceSample) -> ReferenceSample {
    ReferenceSample {
        p: a.p - b.p,
        v: a.v - b.v,
        a: a.a - b.a,
        j: a.j - b.j,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving(p: [f64; 2], v: [f64; 2]) -> ReferenceSample {
        ReferenceSample {
            p: Vector2::from(p),
            v: Vector2::from(v),
            ..Default::default()
        }
    }

    fn far(_: Vector2<f64>) -> f64 {
        f64::INFINITY
    }

    /// A slot running straight over a boat at rest is taken round it: never inside the
    /// disc, on one side all the way, back on its track once past, its rate the derivative
    /// of its position (against finite differences) and its acceleration within the bound.
    #[test]
    fn a_slot_running_over_a_boat_at_rest_goes_round_it() {
        let ob = Obstacle::of_boat(Vector2::zeros(), Vector2::zeros(), 2.0).unwrap();
        assert_eq!(ob.radius, 2.4);
        let mut side = None;
        let (dt, speed) = (0.01, 0.7);
        let mut closest = f64::INFINITY;
        let mut prev: Option<Vector2<f64>> = None;
        let (mut worst_rate, mut most_acc): (f64, f64) = (0.0, 0.0);
        let mut sides = vec![];
        for k in 0..=6000 {
            let x = -30.0 + speed * dt * k as f64;
            let t = moving([x, 0.0], [speed, 0.0]);
            let d = detour(&t, &ob, &mut side, far, 2.4);
            let p = t.p + d.p;
            closest = closest.min(p.norm());
            if let Some(q) = prev {
                worst_rate = worst_rate.max(((p - q) / dt - (t.v + d.v)).norm());
            }
            prev = Some(p);
            most_acc = most_acc.max(d.a.norm());
            sides.extend(side);
            if x > 29.0 {
                assert_eq!(d.p, Vector2::zeros(), "back on its track at x = {x}");
            }
        }
        assert!(closest >= 2.4 - 1e-9, "closest {closest}");
        assert!(!sides.is_empty() && sides.iter().all(|s| *s == 1.0));
        assert!(worst_rate < 1e-3, "rate mismatch {worst_rate}");
        // The ramp is sized for a move of 2R: this one (R) peaks at half the bound.
        assert!(
            most_acc <= DETOUR_LATERAL_ACCEL_M_S2 * 0.51,
            "lateral acceleration {most_acc}"
        );
    }

    /// A track clear of the disc is left alone; a slot crossing the centre line inside the
    /// ramp keeps the side it entered on; a slot already past is left alone.
    #[test]
    fn the_side_is_kept_and_a_clear_track_is_left_alone() {
        let ob = Obstacle::of_boat(Vector2::zeros(), Vector2::zeros(), 2.0).unwrap();
        let mut side = None;
        let d = detour(&moving([0.0, -3.0], [0.7, 0.0]), &ob, &mut side, far, 2.4);
        assert_eq!(d.p, Vector2::zeros());
        let mut side = None;
        let d = detour(&moving([1.0, 0.5], [0.7, 0.0]), &ob, &mut side, far, 2.4);
        assert_eq!((d.p, side), (Vector2::zeros(), None), "already past");
        // Entering the ramp on the right of its course (y > 0: east of a course north).
        let d = detour(&moving([-3.0, 0.5], [0.7, 0.0]), &ob, &mut side, far, 2.4);
        assert_eq!(side, Some(1.0));
        assert!(d.p.y > 0.0);
        // Now across the centre line: pushed to the same side, to the disc's edge.
        let d = detour(&moving([-1.0, -0.5], [0.7, 0.0]), &ob, &mut side, far, 2.4);
        assert_eq!(side, Some(1.0));
        assert!((-0.5 + d.p.y - 2.4).abs() < 1e-9);
    }

    /// The shorter way passes too near another boat of the formation: the other side is
    /// taken when it leaves more room and half the ramp is still ahead (here from 5.8 m
    /// before the disc), the shorter way when it does not or when the obstacle appears
    /// nearer.
    #[test]
    fn the_side_away_from_a_neighbour_is_taken() {
        let ob = Obstacle::of_boat(Vector2::zeros(), Vector2::zeros(), 2.0).unwrap();
        for (x, want) in [(-8.0, -1.0), (-4.0, 1.0)] {
            let neighbour = Vector2::new(x, 3.0);
            let room = |p: Vector2<f64>| (p - neighbour).norm();
            let mut side = None;
            detour(&moving([x, 0.2], [0.7, 0.0]), &ob, &mut side, room, 2.4);
            assert_eq!(side, Some(want), "from {x} m");
        }
        let mut side = None;
        let both = |_: Vector2<f64>| 1.0;
        detour(&moving([-8.0, 0.2], [0.7, 0.0]), &ob, &mut side, both, 2.4);
        assert_eq!(side, Some(1.0));
    }

    /// A slot at rest inside the disc is put on its edge; a boat last seen moving may have
    /// gone on (its disc holds the way it can make); a position not finite is no obstacle.
    #[test]
    fn at_rest_out_the_shortest_way_and_a_moving_boat_covers_its_course() {
        let ob = Obstacle::of_boat(Vector2::new(1.0, 0.0), Vector2::new(1.0, 0.0), 2.0).unwrap();
        assert_eq!(ob.centre, Vector2::new(1.0, 0.0));
        assert!((ob.radius - 5.4).abs() < 1e-12);
        let mut side = None;
        let d = detour(&moving([1.0, 1.0], [0.0, 0.0]), &ob, &mut side, far, 2.4);
        assert!((d.p - Vector2::new(0.0, 4.4)).norm() < 1e-12);
        assert!(Obstacle::of_boat(Vector2::new(f64::NAN, 0.0), Vector2::zeros(), 2.0).is_none());
    }
}
