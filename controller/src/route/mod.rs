//! The leader's route: a list of waypoints made into a reference a boat can fly.
//!
//! A polyline flown in time turns through each corner in one step, which no boat can
//! follow (Assumption 1 of the paper asks for a smooth, bounded reference). [`Route::plan`]
//! makes it flyable before it is flown:
//!
//! * **Geometry**: each corner is cut by a turn tangent to both legs whose curvature rises
//!   from zero to 1 / R and back, smoothly (kappa(s) = sin^2(pi s / L) / R over the turn's
//!   length L = 2 theta R for a turn of theta). The heading, the curvature and the
//!   curvature's rate are continuous: a follower's slot, and with the offsets in the
//!   leader's axes the formation's rotation, start and end a turn without a jump. R is the
//!   radius asked for, or smaller where the legs are too short for it, never below the
//!   smallest the formation can turn on.
//! * **Speed**: the cruise speed on the lines; in a turn at most sqrt(a_lat R) (the lateral
//!   acceleration bound), what keeps the farthest slot below the boats' speed limit and the
//!   turn rate below theirs; the changes of speed at a bounded acceleration, from rest at
//!   the first waypoint to rest at the last (a trapezoidal profile over the path length).
//!
//! A route that cannot be flown within these bounds is refused with the reason
//! ([`RouteError`]), never accepted and then failed.
//!
//! Sampling ([`Route::sample`]): the path's tangent T, curvature kappa and its rate are
//! exact, the position of a turn is its tangent integrated (a table at 0.25 m at most,
//! Gauss-Legendre within each step, cubic Hermite between: well below a millimetre); with
//! the speed profile's s, s', s'': v = s' T, a = s'' T + kappa s'^2 N,
//! j = (3 kappa s' s'' + kappa' s'^3) N - kappa^2 s'^3 T, with N = J T the normal.
//!
//! Layout: [`limits`] (what a route must keep to, and the checks a formation's slots must
//! pass on a turn), `turn` (a corner's geometry), `speed` (the speed profile), and here
//! the route itself.

mod limits;
mod speed;
mod turn;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::types::ReferenceSample;
pub use limits::{check_turn, farthest_slot, RouteError, RouteLimits, INNER_SLOT_SPEED};
use speed::{speed_profile, Piece};
use turn::{turn_point, turn_table, unit_tangent_length};

/// Turns smaller than this (rad) are straight on: no turn.
const STRAIGHT_RAD: f64 = 1e-6;

/// Waypoints closer than this (m) are the same point.
const SAME_POINT_M: f64 = 1e-6;

/// Turns closer to a reversal than this (rad) are refused.
const REVERSAL_RAD: f64 = 0.05;

/// Most waypoints a route may have (the API's bound is lower).
pub const MAX_WAYPOINTS: usize = 10_000;

/// One piece of the path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Shape {
    Line {
        start: Vector2<f64>,
        dir: Vector2<f64>,
    },
    /// A corner: from `start` on heading `heading0`, the curvature
    /// kappa(s) = turn sin^2(pi s / length) / radius (turn = +1 towards +J, -1 the other
    /// way); its positions every `length / (table.len() - 1)` from the start, in the
    /// turn's own axes (x along `heading0`).
    Turn {
        start: Vector2<f64>,
        heading0: f64,
        radius: f64,
        turn: f64,
        table: Vec<Vector2<f64>>,
    },
}

/// A segment of the path: its shape, where it starts along the path, its length, and the
/// speed it may be flown at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Segment {
    shape: Shape,
    s0: f64,
    length: f64,
    speed_cap: f64,
    /// The waypoint whose corner this turn cuts; the line's first waypoint.
    waypoint: usize,
}

/// Where, along the path and in time, a route is.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PathState {
    s: f64,
    ds: f64,
    dds: f64,
}

/// The path's geometry at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Point {
    p: Vector2<f64>,
    tangent: Vector2<f64>,
    kappa: f64,
    /// d kappa / ds.
    dkappa: f64,
}

/// A planned route: the path (lines and turns) and its speed profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Route {
    segments: Vec<Segment>,
    pieces: Vec<Piece>,
    length: f64,
    duration: f64,
    end: Vector2<f64>,
    end_heading: f64,
}

fn unit(v: Vector2<f64>) -> Vector2<f64> {
    v / v.norm()
}

/// J v: v turned by +90 degrees in the (x, y) plane.
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

pub(super) fn dir_of(heading: f64) -> Vector2<f64> {
    let (s, c) = heading.sin_cos();
    Vector2::new(c, s)
}

fn signed_angle(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    (a.x * b.y - a.y * b.x).atan2(a.dot(&b))
}

impl Route {
    /// The route through `points` within `limits` for a formation whose slots are at `slots`
    /// (offsets from the reference point in the leader's axes: ahead, right; none when the
    /// offsets are in the earth's axes, every slot then runs the leader's path), or why
    /// there is none.
    pub fn plan(
        points: &[[f64; 2]],
        limits: &RouteLimits,
        slots: &[Vector2<f64>],
    ) -> Result<Self, RouteError> {
        limits.check()?;
        if points.len() > MAX_WAYPOINTS {
            return Err(RouteError::TooManyPoints);
        }
        if let Some(i) = points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(RouteError::NotFinite(i));
        }
        // Distinct consecutive points, each with its index in the list as given.
        let mut pts: Vec<(usize, Vector2<f64>)> = Vec::with_capacity(points.len());
        for (i, p) in points.iter().enumerate() {
            let p = Vector2::from(*p);
            if pts
                .last()
                .is_none_or(|(_, q)| (p - q).norm() > SAME_POINT_M)
            {
                pts.push((i, p));
            }
        }
        if pts.len() < 2 {
            return Err(RouteError::TooFewPoints);
        }
        let legs: Vec<f64> = pts.windows(2).map(|w| (w[1].1 - w[0].1).norm()).collect();
        // Each interior corner's turn: (tangent length, radius, signed turn angle).
        let mut corners = Vec::with_capacity(pts.len());
        corners.push(None);
        for k in 1..pts.len() - 1 {
            let (index, p) = pts[k];
            let d_in = unit(p - pts[k - 1].1);
            let d_out = unit(pts[k + 1].1 - p);
            let theta = signed_angle(d_in, d_out);
            if theta.abs() < STRAIGHT_RAD {
                corners.push(None);
                continue;
            }
            if theta.abs() > std::f64::consts::PI - REVERSAL_RAD {
                return Err(RouteError::Reversal {
                    index,
                    angle_deg: theta.abs().to_degrees(),
                });
            }
            // A leg is shared by the corners at both its ends (half each), the first and
            // the last only by one.
            let share = |leg: usize| {
                let ends = usize::from(leg > 0) + usize::from(leg + 1 < legs.len());
                legs[leg] / ends.max(1) as f64
            };
            let room = share(k - 1).min(share(k));
            let unit_t = unit_tangent_length(theta.abs());
            let radius = limits.turn_radius.min(room / unit_t);
            if radius < limits.min_turn_radius {
                return Err(RouteError::CornerTooTight {
                    index,
                    angle_deg: theta.abs().to_degrees(),
                    leg_in_m: legs[k - 1],
                    leg_out_m: legs[k],
                    radius_m: radius,
                    min_m: limits.min_turn_radius,
                });
            }
            corners.push(Some((radius * unit_t, radius, theta)));
        }
        corners.push(None);
        let tangent = |k: usize| corners[k].map_or(0.0, |(t, _, _)| t);
        let mut segments = Vec::with_capacity(2 * pts.len());
        let mut s = 0.0;
        for k in 0..pts.len() - 1 {
            let (index, a) = pts[k];
            let b = pts[k + 1].1;
            let dir = unit(b - a);
            let start = a + dir * tangent(k);
            let length = (legs[k] - tangent(k) - tangent(k + 1)).max(0.0);
            if length > 0.0 {
                segments.push(Segment {
                    shape: Shape::Line { start, dir },
                    s0: s,
                    length,
                    speed_cap: limits.speed,
                    waypoint: index,
                });
                s += length;
            }
            if let Some((t, radius, theta)) = corners[k + 1] {
                let speed_cap = limits.turn_speed(radius, slots);
                let at = format!(" at waypoint {}", pts[k + 1].0);
                check_turn(
                    slots,
                    radius,
                    speed_cap,
                    limits.speed_max,
                    limits.turn_rate_max,
                    &at,
                )?;
                let length = 2.0 * theta.abs() * radius;
                let turn = theta.signum();
                segments.push(Segment {
                    shape: Shape::Turn {
                        start: b - dir * t,
                        heading0: dir.y.atan2(dir.x),
                        radius,
                        turn,
                        table: turn_table(radius, length, turn),
                    },
                    s0: s,
                    length,
                    speed_cap,
                    waypoint: pts[k + 1].0,
                });
                s += length;
            }
        }
        let pieces = speed_profile(&segments, limits.accel);
        let duration = pieces.last().map_or(0.0, |p| p.t0);
        let last = unit(pts[pts.len() - 1].1 - pts[pts.len() - 2].1);
        Ok(Self {
            segments,
            pieces,
            length: s,
            duration,
            end: pts[pts.len() - 1].1,
            end_heading: last.y.atan2(last.x),
        })
    }

    /// The path's length (m).
    pub fn length(&self) -> f64 {
        self.length
    }

    /// When the route ends at rest on its last waypoint (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Each turn's smallest radius and the speed it is flown at (m, m/s).
    pub fn turns(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.segments.iter().filter_map(|s| match s.shape {
            Shape::Turn { radius, .. } => Some((radius, s.speed_cap)),
            Shape::Line { .. } => None,
        })
    }

    /// The fastest a slot runs on this route (m/s), every slot within `reach` (m) of the
    /// reference point: the profile's top speed on a line; on a turn its speed there, times
    /// (1 + reach / radius) with the offsets in the leader's axes (the formation turns as
    /// one body; the turn's curvature is at most 1 / radius).
    pub fn top_slot_speed(&self, reach: f64, leader_axes: bool) -> f64 {
        let top = self.pieces.iter().fold(0.0f64, |m, p| m.max(p.v0));
        self.segments.iter().fold(0.0f64, |m, s| {
            let turn = match s.shape {
                Shape::Turn { radius, .. } if leader_axes => 1.0 + reach / radius,
                _ => 1.0,
            };
            m.max(s.speed_cap.min(top) * turn)
        })
    }

    /// Whether a formation with slots at `slots` (leader's axes) can fly this route as
    /// planned (a formation changed during the mission: the route is not planned again).
    pub fn admits(
        &self,
        slots: &[Vector2<f64>],
        speed_max: f64,
        turn_rate_max: f64,
    ) -> Result<(), RouteError> {
        for g in &self.segments {
            if let Shape::Turn { radius, .. } = g.shape {
                let at = format!(" at waypoint {}", g.waypoint);
                check_turn(slots, radius, g.speed_cap, speed_max, turn_rate_max, &at)?;
            }
        }
        Ok(())
    }

    fn state_at(&self, t: f64) -> PathState {
        let rest = |s| PathState {
            s,
            ds: 0.0,
            dds: 0.0,
        };
        if t.is_nan() || t <= 0.0 || self.pieces.is_empty() {
            return rest(0.0);
        }
        let k = self.pieces.partition_point(|p| p.t0 <= t).saturating_sub(1);
        if k + 1 >= self.pieces.len() {
            // The last entry marks the end: at rest there.
            return rest(self.length);
        }
        let p = self.pieces[k];
        let tau = t - p.t0;
        PathState {
            s: (p.s0 + p.v0 * tau + 0.5 * p.a * tau * tau).min(self.length),
            ds: (p.v0 + p.a * tau).max(0.0),
            dds: p.a,
        }
    }

    /// The path's geometry at path length `s`.
    fn geometry(&self, s: f64) -> Point {
        let k = self
            .segments
            .partition_point(|g| g.s0 <= s)
            .saturating_sub(1);
        let Some(g) = self.segments.get(k) else {
            return Point {
                p: self.end,
                tangent: dir_of(self.end_heading),
                kappa: 0.0,
                dkappa: 0.0,
            };
        };
        let local = (s - g.s0).clamp(0.0, g.length);
        match &g.shape {
            Shape::Line { start, dir } => Point {
                p: start + dir * local,
                tangent: *dir,
                kappa: 0.0,
                dkappa: 0.0,
            },
            Shape::Turn {
                start,
                heading0,
                radius,
                turn,
                table,
            } => {
                let (q, rel, kappa, dkappa) = turn_point(local, g.length, *radius, *turn, table);
                let (s0, c0) = heading0.sin_cos();
                Point {
                    p: start + Vector2::new(c0 * q.x - s0 * q.y, s0 * q.x + c0 * q.y),
                    tangent: dir_of(heading0 + rel),
                    kappa,
                    dkappa,
                }
            }
        }
    }

    /// The reference at mission time `t` (s): at rest on the first waypoint before 0, on the
    /// last after [`Self::duration`].
    pub fn sample(&self, t: f64) -> ReferenceSample {
        let st = self.state_at(t);
        let g = self.geometry(st.s);
        let (tan, n) = (g.tangent, perp(g.tangent));
        let (v, a, k) = (st.ds, st.dds, g.kappa);
        ReferenceSample {
            p: g.p,
            v: tan * v,
            a: tan * a + n * (k * v * v),
            j: n * (3.0 * k * v * a + g.dkappa * v * v * v) - tan * (k * k * v * v * v),
        }
    }

    /// The heading of the path at mission time `t`, defined at rest too (rad).
    pub fn heading(&self, t: f64) -> f64 {
        let tan = self.geometry(self.state_at(t).s).tangent;
        tan.y.atan2(tan.x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> RouteLimits {
        RouteLimits {
            speed: 0.7,
            turn_radius: 6.0,
            min_turn_radius: 1.0,
            lateral_accel: 0.1,
            accel: 0.1,
            speed_max: 1.5,
            turn_rate_max: 1.0,
        }
    }

    const SQUARE: [[f64; 2]; 5] = [
        [0.0, 0.0],
        [40.0, 0.0],
        [40.0, 40.0],
        [0.0, 40.0],
        [0.0, 0.0],
    ];

    /// Finite differences of the samples against their analytic derivatives, away from the
    /// speed profile's joints (where the acceleration jumps).
    #[test]
    fn samples_are_the_derivatives_of_each_other() {
        let r = Route::plan(&SQUARE, &limits(), &[]).unwrap();
        let h = 1e-3;
        let mut checked = 0;
        let mut t = 0.37;
        while t < r.duration() {
            let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
            let dv = (c.p - a.p) / (2.0 * h) - b.v;
            let da = (c.v - a.v) / (2.0 * h) - b.a;
            let dj = (c.a - a.a) / (2.0 * h) - b.j;
            // A joint of the speed profile: skip the samples that straddle one.
            if dj.norm() < 1e-2 {
                assert!(dv.norm() < 1e-5, "t {t}: velocity {dv}");
                assert!(da.norm() < 1e-5, "t {t}: acceleration {da}");
                assert!(dj.norm() < 1e-4, "t {t}: jerk {dj}");
                checked += 1;
            }
            t += 0.25;
        }
        assert!(checked > 300, "{checked}");
    }

    #[test]
    fn corners_turn_smoothly_within_the_bounds_and_the_route_rests_at_both_ends() {
        let l = limits();
        let r = Route::plan(&SQUARE, &l, &[]).unwrap();
        assert_eq!(r.turns().count(), 3, "three corners inside the route");
        let mut t = 0.0;
        let (mut vmax, mut amax) = (0.0f64, 0.0f64);
        let mut prev = r.sample(0.0);
        while t <= r.duration() + 1.0 {
            let s = r.sample(t);
            vmax = vmax.max(s.v.norm());
            amax = amax.max(s.a.norm());
            // Neither the heading nor the lateral acceleration jumps (the curvature rises
            // smoothly; the speed profile's steps are along the path).
            if prev.v.norm() > 0.05 && s.v.norm() > 0.05 {
                let turn = signed_angle(prev.v, s.v).abs();
                assert!(turn < 0.01, "t {t}: the heading jumps {turn} rad");
                let lateral = |x: &ReferenceSample| x.a.dot(&perp(unit(x.v)));
                let step = (lateral(&s) - lateral(&prev)).abs();
                assert!(step < 2e-3, "t {t}: the lateral acceleration jumps {step}");
            }
            prev = s;
            t += 0.05;
        }
        assert!(vmax <= l.speed + 1e-9, "{vmax}");
        assert!(
            amax <= l.accel.max(l.lateral_accel) * (1.0 + 1e-6),
            "{amax}"
        );
        assert_eq!(r.sample(0.0).p, Vector2::zeros());
        assert_eq!(r.sample(0.0).v, Vector2::zeros());
        let end = r.sample(r.duration() + 5.0);
        assert!(
            end.p.norm() < 1e-9 && end.v == Vector2::zeros(),
            "{}",
            end.p
        );
        assert!(r.heading(0.0).abs() < 1e-12);
        // The turn through each corner stays near it: it passes the corner's bisector
        // inside the square, within a few metres of the corner.
        let corner = Vector2::new(40.0, 0.0);
        let closest = (0..20_000)
            .map(|k| r.sample(k as f64 * 0.02).p)
            .map(|p| (p - corner).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(closest > 0.5 && closest < 6.0, "{closest}");
    }

    #[test]
    fn a_turn_meets_both_legs_tangent_and_on_them() {
        let r = Route::plan(&[[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]], &limits(), &[]).unwrap();
        let turn = r
            .segments
            .iter()
            .find(|s| matches!(s.shape, Shape::Turn { .. }))
            .unwrap();
        let (a, b) = (r.geometry(turn.s0), r.geometry(turn.s0 + turn.length));
        assert!(a.p.y.abs() < 1e-9 && (a.tangent - Vector2::new(1.0, 0.0)).norm() < 1e-12);
        assert!((b.p.x - 20.0).abs() < 1e-6, "{}", b.p);
        assert!((b.tangent - Vector2::new(0.0, 1.0)).norm() < 1e-9);
        assert_eq!((a.kappa, b.kappa), (0.0, b.kappa.min(1e-12)));
        let mid = r.geometry(turn.s0 + turn.length / 2.0);
        assert!((mid.kappa - 1.0 / 6.0).abs() < 1e-12, "{}", mid.kappa);
    }

    #[test]
    fn a_tight_corner_is_slower_and_a_wide_formation_slower_still() {
        let mut l = limits();
        l.turn_radius = 2.0;
        l.speed = 1.0;
        let r = Route::plan(&SQUARE, &l, &[]).unwrap();
        let (radius, v) = r.turns().next().unwrap();
        assert_eq!(radius, 2.0);
        assert!((v - (0.1f64 * 2.0).sqrt()).abs() < 1e-12, "{v}");
        l.lateral_accel = 10.0;
        l.turn_radius = 8.0;
        // A V behind the leader: its tail 10 m behind, the wings 4 m out.
        let v_slots = [
            Vector2::zeros(),
            Vector2::new(-5.0, -4.0),
            Vector2::new(-5.0, 4.0),
            Vector2::new(-10.0, 0.0),
        ];
        let r = Route::plan(&SQUARE, &l, &v_slots).unwrap();
        let (_, v) = r.turns().next().unwrap();
        // The outer wing runs sqrt(25 + 144) m from the centre at 1.5 m/s at most.
        assert!((v - 1.5 * 8.0 / 13.0).abs() < 1e-12, "{v}");
        assert!(r.admits(&v_slots, 1.5, 1.0).is_ok());
        // A slot 5 m to the side on an 8 m turn would run ahead at 3/8 of the leader.
        let wide = [Vector2::zeros(), Vector2::new(0.0, 5.0)];
        let e = r.admits(&wide, 1.5, 1.0).unwrap_err().to_string();
        assert!(
            e.contains("half the leader's speed") && e.contains("waypoint 1"),
            "{e}"
        );
    }

    #[test]
    fn routes_that_cannot_be_flown_are_refused_with_the_reason() {
        let l = limits();
        let e = Route::plan(&[[0.0, 0.0]], &l, &[]).unwrap_err();
        assert_eq!(e, RouteError::TooFewPoints);
        let e = Route::plan(&[[0.0, 0.0], [0.0, 0.0]], &l, &[]).unwrap_err();
        assert_eq!(e, RouteError::TooFewPoints);
        let e = Route::plan(&[[0.0, 0.0], [f64::NAN, 0.0]], &l, &[]).unwrap_err();
        assert_eq!(e, RouteError::NotFinite(1));
        let e = Route::plan(&[[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]], &l, &[]).unwrap_err();
        assert!(matches!(e, RouteError::Reversal { index: 1, .. }), "{e}");
        let mut strict = l;
        strict.min_turn_radius = 2.0;
        let e = Route::plan(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &strict, &[]).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(e, RouteError::CornerTooTight { index: 1, .. }),
            "{msg}"
        );
        assert!(
            msg.contains("waypoint 1") && msg.contains("2.00 m"),
            "{msg}"
        );
        let mut fast = l;
        fast.speed = 2.0;
        let e = Route::plan(&SQUARE, &fast, &[]).unwrap_err().to_string();
        assert!(e.contains("above the boats' limit"), "{e}");
        // A slot 20 m to the side on a 6 m turn: refused, naming the corner; 20 m behind,
        // it only slows the turn.
        let e = Route::plan(&SQUARE, &l, &[Vector2::new(0.0, 20.0)]).unwrap_err();
        assert!(matches!(e, RouteError::InnerSlot { .. }), "{e}");
        assert!(Route::plan(&SQUARE, &l, &[Vector2::new(-20.0, 0.0)]).is_ok());
    }

    #[test]
    fn duplicate_points_are_one_and_a_straight_point_is_no_corner() {
        let l = limits();
        let r = Route::plan(&[[0.0, 0.0], [0.0, 0.0], [5.0, 0.0], [10.0, 0.0]], &l, &[]).unwrap();
        assert_eq!(r.turns().count(), 0);
        assert!((r.length() - 10.0).abs() < 1e-12);
        // 10 m from rest to rest at 0.1 m/s^2 and at most 0.7 m/s: 7 s up, 7 s down, 4.9 m
        // of them, 5.1 m cruising for 7.29 s.
        assert!(
            (r.duration() - (14.0 + 5.1 / 0.7)).abs() < 1e-9,
            "{}",
            r.duration()
        );
    }
}
