//! The seeded generator of missions for the formation's field envelope: one
//! [`ScenarioDef`] per (suite seed, index), drawn from its own random stream
//! ([`super::rng::scenario_seed`]).
//!
//! What a scenario draws:
//!
//! * the leader's reference: a circle (radius 10-40 m), a line, or a closed polygon of 3 to
//!   8 sides whose corners turn by 30-150 degrees, with legs of 15-60 m, flown lap after
//!   lap as a waypoint route (the service's `controller::route` plans its turns); a speed
//!   up to the boats' `usv_limits.speed_max`; the route's turn radius (8-20 m);
//! * the formation: a V, line abreast, column, echelon, or followers placed at random at
//!   least the minimum separation apart; its spacing, its axes (earth or the leader's), its
//!   minimum separation (1.5-3 m);
//! * up to three events, at least 70 s apart: formation changes (the first of a scenario
//!   moves one slot 10 m or more) and boats that leave for 5-30 s and come back (the leader
//!   or a follower);
//! * where the boats start: a few metres apart (at least 3 m, within 10 m of the leader),
//!   any heading; the direction of the rig's mean wave drift.
//!
//! Positions are in the mission plane, whose origin is the first vehicle's position fix:
//! the leader starts at the origin.

use serde::{Deserialize, Serialize};

use super::rng::{scenario_seed, Rng};
use crate::model::{FormationAxes, FormationDef, ReferenceDef};

/// The boats of the rig.
pub const BOATS: usize = 4;

/// The slowest reference drawn (m/s).
const SPEED_MIN: f64 = 0.3;
/// Corners of a polygon turn by this much (degrees), legs are this long (m).
const CORNER_DEG: (f64, f64) = (30.0, 150.0);
const LEG_M: (f64, f64) = (15.0, 60.0);
/// A mission lasts this long at least and at most (s, mission time).
const DURATION_S: (f64, f64) = (300.0, 480.0);
/// The farthest a line reference goes (m): inside the geofence's 500 m.
const LINE_M: f64 = 450.0;
/// The first event no earlier than this (s); events this far apart at least; the last this
/// long before the end at least.
const FIRST_EVENT_S: (f64, f64) = (60.0, 90.0);
const EVENT_GAP_S: (f64, f64) = (70.0, 100.0);
const LAST_EVENT_BEFORE_END_S: f64 = 80.0;
/// A formation change of a scenario's first moves one slot at least this far (m).
pub const BIG_MOVE_M: f64 = 10.0;

/// The shape of a formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    V,
    LineAbreast,
    Column,
    Echelon,
    Random,
}

const SHAPES: [Shape; 5] = [
    Shape::V,
    Shape::LineAbreast,
    Shape::Column,
    Shape::Echelon,
    Shape::Random,
];

/// The kind of the leader's reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Circle,
    Line,
    Polygon,
}

/// A polygon's geometry as drawn: each corner's turn (degrees, the first at the first
/// waypoint), each leg's length (m), and the laps flown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    pub corners_deg: Vec<f64>,
    pub legs_m: Vec<f64>,
    pub laps: usize,
}

/// A formation change at `at_s` (mission time) to `usv_offsets`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Change {
    pub at_s: f64,
    pub shape: Shape,
    pub spacing_m: f64,
    pub usv_offsets: Vec<[f64; 2]>,
    /// The farthest one slot moves (m).
    pub largest_move_m: f64,
}

/// Boat `boat` (formation order from 0; 0 leads) loses its link at `at_s` for `for_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Loss {
    pub boat: usize,
    pub at_s: f64,
    pub for_s: f64,
}

/// One generated mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioDef {
    pub index: u64,
    pub seed: u64,
    pub kind: Kind,
    pub speed_m_s: f64,
    /// `[controller] route.turn_radius_m`.
    pub turn_radius_m: f64,
    pub polygon: Option<Polygon>,
    pub reference: ReferenceDef,
    pub shape: Shape,
    pub spacing_m: f64,
    pub formation: FormationDef,
    pub changes: Vec<Change>,
    pub losses: Vec<Loss>,
    /// Boats' starts: north, east (m), yaw (rad).
    pub usv_starts: Vec<[f64; 3]>,
    pub uav_start: [f64; 2],
    /// Where the rig's mean wave drift force pushes (degrees from north).
    pub wave_drift_towards_deg: f64,
    /// Mission time flown (s).
    pub duration_s: f64,
}

/// What the generator draws within.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The boats' speed limit (m/s): `usv_limits.speed_max`.
    pub speed_max: f64,
    /// The copter's altitude (m).
    pub altitude: f64,
}

/// Scenario `index` of the suite seeded `suite`.
pub fn generate(suite: u64, index: u64, b: &Bounds) -> ScenarioDef {
    let seed = scenario_seed(suite, index);
    let mut rng = Rng::new(seed);
    let speed = rng.range(SPEED_MIN, b.speed_max);
    let turn_radius_m = rng.range(8.0, 20.0);
    let kind = [Kind::Circle, Kind::Line, Kind::Polygon][rng.index(3)];
    let (reference, polygon, duration_s) = match kind {
        Kind::Circle => (circle(&mut rng, speed), None, 360.0),
        Kind::Line => {
            let heading = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            let reference = ReferenceDef::Line {
                start: [0.0, 0.0],
                heading,
                speed,
            };
            (reference, None, (LINE_M / speed).min(360.0))
        }
        Kind::Polygon => {
            let (reference, p, length) = polygon(&mut rng, speed);
            let d = (length / speed + 30.0).clamp(DURATION_S.0, DURATION_S.1);
            (reference, Some(p), d)
        }
    };
    let min_sep = rng.range(1.5, 3.0);
    let shape = SHAPES[rng.index(SHAPES.len())];
    let spacing_m = rng.range((min_sep + 0.5).max(2.5), 7.0);
    let axes = if rng.chance(0.5) {
        FormationAxes::Earth
    } else {
        FormationAxes::Leader
    };
    let offsets = offsets(&mut rng, shape, spacing_m, min_sep);
    let formation = FormationDef {
        usv_offsets: offsets.clone(),
        uav_offset: [0.0, 0.0],
        altitude: b.altitude,
        axes,
        min_separation_m: min_sep,
    };
    let (changes, losses) = events(&mut rng, duration_s, &offsets, min_sep);
    let usv_starts = starts(&mut rng);
    let n = usv_starts.len() as f64;
    let uav_start = [
        usv_starts.iter().map(|s| s[0]).sum::<f64>() / n,
        usv_starts.iter().map(|s| s[1]).sum::<f64>() / n,
    ];
    ScenarioDef {
        index,
        seed,
        kind,
        speed_m_s: speed,
        turn_radius_m,
        polygon,
        reference,
        shape,
        spacing_m,
        formation,
        changes,
        losses,
        usv_starts,
        uav_start,
        wave_drift_towards_deg: rng.range(0.0, 360.0),
        duration_s,
    }
}

/// A circle through the leader's start (the origin), either way round.
fn circle(rng: &mut Rng, speed: f64) -> ReferenceDef {
    let radius = rng.range(10.0, 40.0);
    let phase = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
    ReferenceDef::Circle {
        centre: [-radius * phase.cos(), -radius * phase.sin()],
        radius,
        omega: rng.sign() * speed / radius,
        phase,
    }
}

/// A closed polygon from the origin: its corners' turns in [30, 150] degrees summing to a
/// full turn, its legs in [15, 60] m closing it; flown lap after lap and on to the second
/// waypoint, so that every corner is turned on each lap. Returns the route, the polygon
/// and the route's length.
fn polygon(rng: &mut Rng, speed: f64) -> (ReferenceDef, Polygon, f64) {
    let sides = 3 + rng.index(6);
    // A regular polygon of 30-m legs if no draw closes (none did in 10 000 scenarios).
    let regular = || (vec![360.0 / sides as f64; sides], vec![30.0; sides]);
    let (corners_deg, legs_m) = (0..1000)
        .find_map(|_| closed_polygon(rng, sides))
        .unwrap_or_else(regular);
    let side = rng.sign();
    let h0 = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
    // Vertex 0 at the origin; leg i leaves vertex i on heading h_i; corner i + 1 turns by
    // corners_deg[i + 1] (the last, corners_deg[0], at vertex 0 closes the turn).
    let mut vertices = vec![[0.0, 0.0]];
    let mut h = h0;
    for (i, leg) in legs_m.iter().enumerate().take(sides - 1) {
        let p = vertices[i];
        let (s, c) = h.sin_cos();
        vertices.push([p[0] + leg * c, p[1] + leg * s]);
        h += side * corners_deg[(i + 1) % sides].to_radians();
    }
    let perimeter: f64 = legs_m.iter().sum();
    let laps = ((speed * 330.0 / perimeter).floor() as usize).clamp(1, 6);
    let mut points = Vec::with_capacity(sides * laps + 2);
    for _ in 0..laps {
        points.extend_from_slice(&vertices);
    }
    points.push(vertices[0]);
    points.push(vertices[1]);
    let length = perimeter * laps as f64 + legs_m[0];
    let p = Polygon {
        corners_deg,
        legs_m,
        laps,
    };
    (ReferenceDef::Waypoints { points, speed }, p, length)
}

/// Turns (degrees) and legs (m) of a closed polygon of `n` sides within the bounds, or none
/// from this draw. The turns sum to a full turn; the legs: n - 2 drawn, the last two solved
/// from the closure.
fn closed_polygon(rng: &mut Rng, n: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    // Each turn is the least plus a share of the rest of the full turn (the shares uniform
    // on the simplex), redrawn while a turn would pass the most.
    let rest = 360.0 - CORNER_DEG.0 * n as f64;
    let mut corners = Vec::new();
    for _ in 0..100 {
        let w: Vec<f64> = (0..n).map(|_| -(1.0 - rng.unit()).ln()).collect();
        let sum: f64 = w.iter().sum();
        let c: Vec<f64> = w.iter().map(|x| CORNER_DEG.0 + rest * x / sum).collect();
        if c.iter().all(|x| *x <= CORNER_DEG.1) {
            corners = c;
            break;
        }
    }
    if corners.is_empty() {
        return None;
    }
    // corners[0] is the turn at vertex 0 (the last one flown in a lap).
    // Leg i's heading from leg 0's (heading 0, turning to the left; mirrored later).
    let mut headings = vec![0.0f64];
    for c in corners.iter().skip(1).take(n - 1) {
        let h = headings[headings.len() - 1] + c.to_radians();
        headings.push(h);
    }
    for _ in 0..50 {
        let mut legs: Vec<f64> = (0..n - 2).map(|_| rng.range(LEG_M.0, LEG_M.1)).collect();
        let (mut sx, mut sy) = (0.0, 0.0);
        for (l, h) in legs.iter().zip(&headings) {
            sx += l * h.cos();
            sy += l * h.sin();
        }
        // a d_a + b d_b = -s, with d the last two legs' directions.
        let (ha, hb) = (headings[n - 2], headings[n - 1]);
        let det = ha.cos() * hb.sin() - ha.sin() * hb.cos();
        if det.abs() < 1e-6 {
            continue;
        }
        let a = (-sx * hb.sin() + sy * hb.cos()) / det;
        let b = (-sy * ha.cos() + sx * ha.sin()) / det;
        if (LEG_M.0..=LEG_M.1).contains(&a) && (LEG_M.0..=LEG_M.1).contains(&b) {
            legs.push(a);
            legs.push(b);
            return Some((corners, legs));
        }
    }
    None
}

/// The offsets of `shape` at `spacing` (leader first, at the reference point): (ahead,
/// right) in the leader's axes, (north, east) in the earth's.
fn offsets(rng: &mut Rng, shape: Shape, s: f64, min_sep: f64) -> Vec<[f64; 2]> {
    match shape {
        Shape::V => vec![[0.0, 0.0], [-s, -0.8 * s], [-s, 0.8 * s], [-2.0 * s, 0.0]],
        Shape::LineAbreast => {
            let side = rng.sign();
            vec![
                [0.0, 0.0],
                [0.0, -side * s],
                [0.0, side * s],
                [0.0, side * 2.0 * s],
            ]
        }
        Shape::Column => vec![[0.0, 0.0], [-s, 0.0], [-2.0 * s, 0.0], [-3.0 * s, 0.0]],
        Shape::Echelon => {
            let side = rng.sign();
            let (a, b) = (0.7 * s, side * 0.7 * s);
            vec![
                [0.0, 0.0],
                [-a, b],
                [-2.0 * a, 2.0 * b],
                [-3.0 * a, 3.0 * b],
            ]
        }
        Shape::Random => {
            let mut o = vec![[0.0, 0.0]];
            while o.len() < BOATS {
                let p = [rng.range(-3.0 * s, s), rng.range(-2.0 * s, 2.0 * s)];
                if o.iter()
                    .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= min_sep + 0.5)
                {
                    o.push(p);
                }
            }
            o
        }
    }
}

/// The farthest a slot moves from `a` to `b` (m).
fn largest_move(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max)
}

/// Up to three events at least 70 s apart, from 60-90 s on, the last 80 s before the end:
/// formation changes (the first moves a slot 10 m or more) and losses of a boat's link.
fn events(
    rng: &mut Rng,
    duration: f64,
    initial: &[[f64; 2]],
    min_sep: f64,
) -> (Vec<Change>, Vec<Loss>) {
    let n_changes = [0, 1, 1, 2][rng.index(4)];
    let n_losses = [0, 1, 1, 2][rng.index(4)];
    let mut kinds: Vec<bool> = std::iter::repeat_n(true, n_changes)
        .chain(std::iter::repeat_n(false, n_losses))
        .collect();
    // A shuffle (Fisher-Yates), at most three kept.
    for i in (1..kinds.len()).rev() {
        kinds.swap(i, rng.index(i + 1));
    }
    kinds.truncate(3);
    let (mut changes, mut losses) = (Vec::new(), Vec::new());
    let mut at = rng.range(FIRST_EVENT_S.0, FIRST_EVENT_S.1);
    let mut current = initial.to_vec();
    for is_change in kinds {
        if at > duration - LAST_EVENT_BEFORE_END_S {
            break;
        }
        if is_change {
            let first = changes.is_empty();
            let mut c = None;
            for _ in 0..50 {
                let shape = SHAPES[rng.index(SHAPES.len())];
                let spacing_m = rng.range((min_sep + 0.5).max(2.5), 7.0);
                let o = offsets(rng, shape, spacing_m, min_sep);
                let m = largest_move(&current, &o);
                let candidate = Change {
                    at_s: at,
                    shape,
                    spacing_m,
                    usv_offsets: o,
                    largest_move_m: m,
                };
                let enough = if first { m >= BIG_MOVE_M } else { m > 1.0 };
                c = Some(candidate);
                if enough {
                    break;
                }
            }
            if let Some(c) = c {
                current.clone_from(&c.usv_offsets);
                changes.push(c);
            }
        } else {
            let boat = if rng.chance(0.4) {
                0
            } else {
                1 + rng.index(BOATS - 1)
            };
            losses.push(Loss {
                boat,
                at_s: at,
                for_s: rng.range(5.0, 30.0),
            });
        }
        at += rng.range(EVENT_GAP_S.0, EVENT_GAP_S.1);
    }
    (changes, losses)
}

/// The leader at the origin, the others within 10 m of it, every two at least 3 m apart;
/// headings at random.
fn starts(rng: &mut Rng) -> Vec<[f64; 3]> {
    let yaw = |rng: &mut Rng| rng.range(-std::f64::consts::PI, std::f64::consts::PI);
    let mut s = vec![[0.0, 0.0, yaw(rng)]];
    while s.len() < BOATS {
        let (r, a) = (rng.range(3.0, 10.0), rng.range(0.0, std::f64::consts::TAU));
        let p = [r * a.cos(), r * a.sin()];
        if s.iter().all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= 3.0) {
            s.push([p[0], p[1], yaw(rng)]);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const B: Bounds = Bounds {
        speed_max: 1.5,
        altitude: 10.0,
    };

    #[test]
    fn the_same_seed_and_index_give_the_same_scenario() {
        for k in 0..20 {
            assert_eq!(generate(5, k, &B), generate(5, k, &B));
        }
        assert_ne!(generate(5, 0, &B), generate(6, 0, &B));
    }

    #[test]
    fn scenarios_keep_to_their_bounds() {
        for k in 0..300 {
            let s = generate(11, k, &B);
            assert!((SPEED_MIN..=B.speed_max).contains(&s.speed_m_s));
            assert!((DURATION_S.0 - 60.0..=DURATION_S.1).contains(&s.duration_s));
            let sep = s.formation.min_separation_m;
            for f in std::iter::once(&s.formation.usv_offsets)
                .chain(s.changes.iter().map(|c| &c.usv_offsets))
            {
                assert_eq!(f.len(), BOATS);
                for i in 0..BOATS {
                    for j in i + 1..BOATS {
                        let d = (f[i][0] - f[j][0]).hypot(f[i][1] - f[j][1]);
                        assert!(d >= sep, "scenario {k}: slots {i}, {j} {d} m apart");
                    }
                }
            }
            if let Some(c) = s.changes.first() {
                assert!(c.largest_move_m >= BIG_MOVE_M, "scenario {k}: {c:?}");
            }
            let mut times: Vec<f64> = s.changes.iter().map(|c| c.at_s).collect();
            times.extend(s.losses.iter().map(|l| l.at_s));
            times.sort_by(f64::total_cmp);
            assert!(times.len() <= 3);
            for w in times.windows(2) {
                assert!(w[1] - w[0] >= EVENT_GAP_S.0);
            }
            if let Some(last) = times.last() {
                assert!(*last <= s.duration_s - LAST_EVENT_BEFORE_END_S);
            }
            for l in &s.losses {
                assert!(l.boat < BOATS && (5.0..30.0).contains(&l.for_s));
            }
            for i in 0..BOATS {
                for j in i + 1..BOATS {
                    let (a, b) = (s.usv_starts[i], s.usv_starts[j]);
                    assert!((a[0] - b[0]).hypot(a[1] - b[1]) >= 3.0);
                }
            }
            if let Some(p) = &s.polygon {
                assert!((3..=8).contains(&p.legs_m.len()));
                let turns: f64 = p.corners_deg.iter().sum();
                assert!((turns - 360.0).abs() < 1e-9);
                assert!(p.corners_deg.iter().all(|c| (30.0..=150.0).contains(c)));
                assert!(p.legs_m.iter().all(|l| (15.0..=60.0).contains(l)));
                let ReferenceDef::Waypoints { points, .. } = &s.reference else {
                    panic!("a polygon flies waypoints");
                };
                // Closed: after a lap the route is back at the first waypoint.
                let n = p.legs_m.len();
                let (a, b) = (points[0], points[n]);
                assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9);
            }
        }
    }
}
