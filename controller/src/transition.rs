//! A formation change as a planned transition: each boat's way from its slot to its new one,
//! planned so that no two boats come closer than the minimum separation.
//!
//! Planned in the offsets' own space: with every boat on its slot, the distance between two
//! boats is the distance between their offsets (the leader's motion, and in the leader's
//! axes its rotation, move them all alike). A transition is a list of phases; in a phase
//! some boats move, each along a straight line (or two, around a boat in the way) with a
//! smooth start and stop (the quintic smoothstep, so that the offsets' rates and
//! accelerations fed forward to the laws are continuous), the others keep their offsets.
//!
//! The plan ([`Transition::plan`]):
//!
//! 1. the new slots must be at least the separation apart (else refused, naming the pair);
//! 2. every boat straight to its slot at once, all arriving together: taken when no pair
//!    comes closer than it must keep (below);
//! 3. otherwise one boat at a time, in the order that lets each go straight past the
//!    others standing, or around one of them by a waypoint beside it; a boat whose slot is
//!    taken by one still standing there waits for it to leave; when none can move, the
//!    boat in the way steps aside first.
//!
//! What a pair keeps: the boats follow their planned offsets with an error of their own (a
//! few centimetres on a route, more in a turn), so a plan that passed two boats at exactly
//! the separation would put the real boats inside it. A pair keeps the separation plus a
//! clearance ([`PLAN_CLEARANCE_M`]), or less where its start or its slots are closer than
//! that, never less than the separation; a pair that starts closer than the separation
//! (a boat back from a loss, boats started side by side) keeps a little less than its
//! start. Only when no plan keeps the clearance is the change planned on the separation alone.
//!
//! The quintic's peak rate is 15/8 of the mean: a phase whose longest way is L lasts
//! 15 L / (8 rate), so no offset moves faster than `rate`.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Peak over mean rate of the quintic smoothstep 10 x^3 - 15 x^4 + 6 x^5.
pub const SMOOTHSTEP_PEAK: f64 = 15.0 / 8.0;

/// Offsets closer than this (m) are the same.
const SAME_M: f64 = 1e-9;

/// The clearance a plan keeps beyond the separation where it can (m): two boats' tracking
/// errors, each up to 0.2 m on a route with corners (docs/results.md, the field envelope),
/// towards each other.
pub const PLAN_CLEARANCE_M: f64 = 0.4;

/// The bounds of a transition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransitionLimits {
    /// No two boats closer than this (m).
    pub min_separation: f64,
    /// Fastest an offset moves (m/s).
    pub rate: f64,
}

/// Why a formation change cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransitionError {
    #[error("{given} offsets given for {boats} boats")]
    Count { given: usize, boats: usize },
    #[error("offset {0} is not finite")]
    NotFinite(usize),
    #[error(
        "boats {a} and {b} (formation order, from 1) would be {distance_m:.2} m apart in their slots, below the minimum separation {min_m:.2} m"
    )]
    SlotsTooClose {
        a: usize,
        b: usize,
        distance_m: f64,
        min_m: f64,
    },
    #[error("no way found for every boat to its slot keeping {min_m:.2} m apart")]
    NoPlan { min_m: f64 },
    #[error("{0}")]
    Limits(String),
}

/// One boat's way in a phase: straight lines through `points`, first to last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Way {
    boat: usize,
    points: Vec<Vector2<f64>>,
}

/// Some boats moving together, the others standing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Phase {
    /// Start, from the transition's start (s).
    t0: f64,
    /// Each leg's duration (s): leg k of every way in the phase takes `legs[k]`.
    legs: Vec<f64>,
    ways: Vec<Way>,
}

/// A planned transition.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    from: Vec<Vector2<f64>>,
    to: Vec<Vector2<f64>>,
    phases: Vec<Phase>,
    duration: f64,
    /// The smallest distance between two boats on the plan (m); infinity for one boat.
    min_distance: f64,
}

/// An offset and its first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OffsetSample {
    pub o: Vector2<f64>,
    pub rate: Vector2<f64>,
    pub acc: Vector2<f64>,
}

/// s(x) = 10 x^3 - 15 x^4 + 6 x^5 and its first two derivatives, x in [0, 1].
pub fn smoothstep(x: f64) -> (f64, f64, f64) {
    let x = x.clamp(0.0, 1.0);
    let x2 = x * x;
    (
        x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
        30.0 * x2 * (1.0 - x) * (1.0 - x),
        60.0 * x * (1.0 - x) * (1.0 - 2.0 * x),
    )
}

/// The smallest distance between p + t (q - p) and the point c, t in [0, 1].
fn point_segment(c: Vector2<f64>, p: Vector2<f64>, q: Vector2<f64>) -> f64 {
    let d = q - p;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 {
        ((c - p).dot(&d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p + d * t - c).norm()
}

/// The smallest distance of two points moving straight from (a0, b0) to (a1, b1) together.
fn moving_pair(a0: Vector2<f64>, a1: Vector2<f64>, b0: Vector2<f64>, b1: Vector2<f64>) -> f64 {
    point_segment(Vector2::zeros(), a0 - b0, a1 - b1)
}

fn pair_check(offsets: &[Vector2<f64>], active: &[bool], min: f64) -> Result<(), TransitionError> {
    for i in 0..offsets.len() {
        for j in i + 1..offsets.len() {
            if !(active[i] && active[j]) {
                continue;
            }
            let d = (offsets[i] - offsets[j]).norm();
            if d < min {
                return Err(TransitionError::SlotsTooClose {
                    a: i + 1,
                    b: j + 1,
                    distance_m: d,
                    min_m: min,
                });
            }
        }
    }
    Ok(())
}

/// The smallest distance between any two of `offsets` that are `active` (m); infinity for
/// fewer than two.
pub fn min_distance(offsets: &[Vector2<f64>], active: &[bool]) -> f64 {
    let mut min = f64::INFINITY;
    for i in 0..offsets.len() {
        for j in i + 1..offsets.len() {
            if active.get(i) == Some(&true) && active.get(j) == Some(&true) {
                min = min.min((offsets[i] - offsets[j]).norm());
            }
        }
    }
    min
}

/// The distance a pair that starts `d` apart and ends `goal` apart must keep on a plan with
/// separation `min` and `clearance` beyond it: the separation and the clearance, or as much of the
/// clearance as its start and its slots leave; for a pair already closer than the separation
/// (boats back from a loss, boats started side by side), a tenth of it less than they started
/// (none for boats started together): they may not close in, but the first moves of boats
/// that start together need not be exact.
fn keep_of(min: f64, clearance: f64, d: f64, goal: f64) -> f64 {
    if d >= min {
        (min + clearance).min(d).min(goal).max(min)
    } else {
        (d - 0.1 * min).max(0.0)
    }
}

/// Checks that `offsets` put every two boats at least `min` apart (the formation as given,
/// or the initial one).
pub fn check_slots(offsets: &[Vector2<f64>], min: f64) -> Result<(), TransitionError> {
    if let Some(i) = offsets
        .iter()
        .position(|o| !o.iter().all(|x| x.is_finite()))
    {
        return Err(TransitionError::NotFinite(i));
    }
    pair_check(offsets, &vec![true; offsets.len()], min)
}

/// The planner's state: where each boat is, and who still has to move.
struct Planner<'a> {
    at: Vec<Vector2<f64>>,
    to: &'a [Vector2<f64>],
    active: &'a [bool],
    /// The separation a pair keeps: `min`, or less if it started closer.
    keep: Vec<Vec<f64>>,
    phases: Vec<Vec<Way>>,
}

impl Planner<'_> {
    fn pending(&self, i: usize) -> bool {
        self.active[i] && (self.at[i] - self.to[i]).norm() > SAME_M
    }

    /// Whether boat `i` can go along `points` with every other active boat standing.
    fn clear(&self, i: usize, points: &[Vector2<f64>]) -> bool {
        (0..self.at.len()).all(|j| {
            j == i
                || !self.active[j]
                || points
                    .windows(2)
                    .all(|w| point_segment(self.at[j], w[0], w[1]) >= self.keep[i][j] - 1e-9)
        })
    }

    /// Whether boat `j` can go straight to its slot in a phase whose (straight) `ways` are
    /// under way: clear of the boats standing and of those moving.
    fn straight_beside(&self, j: usize, ways: &[Way]) -> bool {
        let (a0, a1) = (self.at[j], self.to[j]);
        (0..self.at.len()).all(|k| {
            if k == j || !self.active[k] {
                return true;
            }
            let keep = self.keep[j][k] - 1e-9;
            match ways.iter().find(|w| w.boat == k) {
                Some(w) => {
                    w.points.len() == 2 && moving_pair(a0, a1, w.points[0], w.points[1]) >= keep
                }
                None => point_segment(self.at[k], a0, a1) >= keep,
            }
        })
    }

    /// A way for boat `i` from where it is to `goal`: straight, or by one waypoint beside a
    /// boat in the way; the shortest found.
    fn way(&self, i: usize, goal: Vector2<f64>, min: f64) -> Option<Vec<Vector2<f64>>> {
        let start = self.at[i];
        let straight = vec![start, goal];
        if self.clear(i, &straight) {
            return Some(straight);
        }
        let d = goal - start;
        let len = d.norm();
        let dir = if len > SAME_M {
            d / len
        } else {
            Vector2::new(1.0, 0.0)
        };
        let side = Vector2::new(-dir.y, dir.x);
        let mut best: Option<(f64, Vec<Vector2<f64>>)> = None;
        for j in 0..self.at.len() {
            if j == i || !self.active[j] {
                continue;
            }
            for k in [1.5, 2.5, 4.0] {
                for sgn in [1.0, -1.0] {
                    for along in [-1.0, 0.0, 1.0] {
                        let via = self.at[j] + side * (sgn * k * min) + dir * (along * min);
                        let pts = vec![start, via, goal];
                        if self.clear(i, &pts) {
                            let l = (via - start).norm() + (goal - via).norm();
                            if best.as_ref().is_none_or(|(b, _)| l < *b) {
                                best = Some((l, pts));
                            }
                        }
                    }
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// A free place for boat `i` to wait in, off the others' ways: out from the formation's
    /// centre, the nearest that can be reached.
    fn aside(&self, i: usize, min: f64) -> Option<Vec<Vector2<f64>>> {
        let n = self
            .at
            .iter()
            .zip(self.active)
            .filter(|(_, a)| **a)
            .count()
            .max(1);
        let centre: Vector2<f64> = self
            .at
            .iter()
            .zip(self.active)
            .filter(|(_, a)| **a)
            .map(|(p, _)| *p)
            .sum::<Vector2<f64>>()
            / n as f64;
        let out = self.at[i] - centre;
        let base = if out.norm() > SAME_M {
            out.y.atan2(out.x)
        } else {
            0.0
        };
        for k in [2.0, 3.0, 5.0] {
            for step in 0..16 {
                let ang = base + std::f64::consts::PI * f64::from(step) / 8.0;
                let spot = self.at[i] + Vector2::new(ang.cos(), ang.sin()) * (k * min);
                let far_from_slots = (0..self.to.len())
                    .all(|j| !self.active[j] || (self.to[j] - spot).norm() >= min);
                if far_from_slots {
                    if let Some(w) = self.way(i, spot, min) {
                        return Some(w);
                    }
                }
            }
        }
        None
    }
}

impl Transition {
    /// The transition from the offsets `from` to `to` of the boats that are `active` (the
    /// others keep theirs and are not in the way: lost, elsewhere).
    pub fn plan(
        from: &[Vector2<f64>],
        to: &[Vector2<f64>],
        active: &[bool],
        limits: &TransitionLimits,
    ) -> Result<Self, TransitionError> {
        let n = from.len();
        if to.len() != n || active.len() != n {
            return Err(TransitionError::Count {
                given: to.len(),
                boats: n,
            });
        }
        let min = limits.min_separation;
        if !(min.is_finite() && min >= 0.0 && limits.rate.is_finite() && limits.rate > 0.0) {
            return Err(TransitionError::Limits(
                "min_separation must be >= 0 and the rate > 0".into(),
            ));
        }
        for (k, o) in from.iter().chain(to).enumerate() {
            if !o.iter().all(|x| x.is_finite()) {
                return Err(TransitionError::NotFinite(k % n));
            }
        }
        pair_check(to, active, min)?;
        match Self::plan_keeping(from, to, active, limits, PLAN_CLEARANCE_M) {
            Err(TransitionError::NoPlan { .. }) => {
                Self::plan_keeping(from, to, active, limits, 0.0)
            }
            planned => planned,
        }
    }

    /// The plan with every pair keeping `keep_of(min, clearance, ..)` (checked by `plan`).
    fn plan_keeping(
        from: &[Vector2<f64>],
        to: &[Vector2<f64>],
        active: &[bool],
        limits: &TransitionLimits,
        clearance: f64,
    ) -> Result<Self, TransitionError> {
        let n = from.len();
        let min = limits.min_separation;
        let keep: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let (d, goal) = ((from[i] - from[j]).norm(), (to[i] - to[j]).norm());
                        keep_of(min, clearance, d, goal)
                    })
                    .collect()
            })
            .collect();
        let moving: Vec<usize> = (0..n)
            .filter(|&i| active[i] && (from[i] - to[i]).norm() > SAME_M)
            .collect();
        let together = moving.iter().all(|&i| {
            (0..n).all(|j| {
                j == i
                    || !active[j]
                    || moving_pair(from[i], to[i], from[j], to[j]) >= keep[i][j] - 1e-9
            })
        });
        let mut planner = Planner {
            at: from.to_vec(),
            to,
            active,
            keep,
            phases: Vec::new(),
        };
        if together {
            if !moving.is_empty() {
                planner.phases.push(
                    moving
                        .iter()
                        .map(|&i| Way {
                            boat: i,
                            points: vec![from[i], to[i]],
                        })
                        .collect(),
                );
            }
        } else {
            sequential(&mut planner, min)?;
        }
        let phases = timed(planner.phases, limits.rate);
        let duration = phases
            .last()
            .map_or(0.0, |p| p.t0 + p.legs.iter().sum::<f64>());
        let mut t = Self {
            from: from.to_vec(),
            to: to.to_vec(),
            phases,
            duration,
            min_distance: f64::INFINITY,
        };
        t.min_distance = t.measure_min_distance(active);
        Ok(t)
    }

    /// How long the transition lasts (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The offsets at the end.
    pub fn goal(&self) -> &[Vector2<f64>] {
        &self.to
    }

    /// The smallest distance between two active boats on the plan (m).
    pub fn min_distance(&self) -> f64 {
        self.min_distance
    }

    /// The farthest any offset of the plan is from the reference point (m): the ways are
    /// straight between their points, so the farthest is one of them.
    pub fn reach(&self) -> f64 {
        let ways = self
            .phases
            .iter()
            .flat_map(|p| &p.ways)
            .flat_map(|w| &w.points);
        self.from
            .iter()
            .chain(&self.to)
            .chain(ways)
            .fold(0.0f64, |m, o| m.max(o.norm()))
    }

    /// How many phases the plan has (1: every boat at once).
    pub fn phases(&self) -> usize {
        self.phases.len()
    }

    /// Boat `i`'s offset at `t` (s) after the start, with its rate and acceleration.
    pub fn sample(&self, i: usize, t: f64) -> OffsetSample {
        // The offset before the first phase that moves it, after the last.
        let mut o = OffsetSample {
            o: self.from.get(i).copied().unwrap_or_default(),
            ..Default::default()
        };
        for p in &self.phases {
            let Some(w) = p.ways.iter().find(|w| w.boat == i) else {
                continue;
            };
            let mut t0 = p.t0;
            for (k, leg) in w.points.windows(2).enumerate() {
                let dur = p.legs.get(k).copied().unwrap_or(0.0);
                if t < t0 {
                    return o;
                }
                let d = leg[1] - leg[0];
                if t < t0 + dur && dur > 0.0 {
                    let (s, ds, dds) = smoothstep((t - t0) / dur);
                    return OffsetSample {
                        o: leg[0] + d * s,
                        rate: d * (ds / dur),
                        acc: d * (dds / (dur * dur)),
                    };
                }
                o = OffsetSample {
                    o: leg[1],
                    ..Default::default()
                };
                t0 += dur;
            }
        }
        o
    }

    /// The smallest distance between two active boats over the plan, sampled finely (m).
    fn measure_min_distance(&self, active: &[bool]) -> f64 {
        let n = self.from.len();
        let steps = 400usize;
        let mut min = f64::INFINITY;
        let mut at = vec![Vector2::zeros(); n];
        for k in 0..=steps {
            let t = self.duration * k as f64 / steps as f64;
            for (i, a) in at.iter_mut().enumerate() {
                *a = self.sample(i, t).o;
            }
            min = min.min(min_distance(&at, active));
        }
        min
    }
}

/// Step 3 of the plan: one boat at a time.
fn sequential(p: &mut Planner, min: f64) -> Result<(), TransitionError> {
    let n = p.at.len();
    // Each boat moves to its slot once, and at most once aside: a bound on the rounds.
    for _ in 0..4 * n + 4 {
        let pending: Vec<usize> = (0..n).filter(|&i| p.pending(i)).collect();
        if pending.is_empty() {
            return Ok(());
        }
        // The longest way first: it is the likeliest to be blocked later.
        let mut order = pending.clone();
        order.sort_by(|&a, &b| {
            let da = (p.to[a] - p.at[a]).norm();
            let db = (p.to[b] - p.at[b]).norm();
            db.total_cmp(&da)
        });
        let next = order
            .iter()
            .find_map(|&i| p.way(i, p.to[i], min).map(|w| (i, w)));
        if let Some((i, points)) = next {
            let mut ways = vec![Way { boat: i, points }];
            // Others that can go straight at the same time, clear of those standing and of
            // those moving with them.
            if ways[0].points.len() == 2 {
                for &j in &order {
                    if j == i || !p.straight_beside(j, &ways) {
                        continue;
                    }
                    ways.push(Way {
                        boat: j,
                        points: vec![p.at[j], p.to[j]],
                    });
                }
            }
            for w in &ways {
                p.at[w.boat] = p.to[w.boat];
            }
            p.phases.push(ways);
            continue;
        }
        // Nobody can reach its slot: the boat standing on a pending boat's slot (or nearest
        // to the first pending boat's way) steps aside.
        let blocked = order[0];
        let blocker = (0..n)
            .filter(|&j| j != blocked && p.active[j])
            .min_by(|&a, &b| {
                let da = (p.at[a] - p.to[blocked]).norm();
                let db = (p.at[b] - p.to[blocked]).norm();
                da.total_cmp(&db)
            })
            .ok_or(TransitionError::NoPlan { min_m: min })?;
        let points = p
            .aside(blocker, min)
            .ok_or(TransitionError::NoPlan { min_m: min })?;
        p.at[blocker] = points[points.len() - 1];
        p.phases.push(vec![Way {
            boat: blocker,
            points,
        }]);
    }
    Err(TransitionError::NoPlan { min_m: min })
}

/// The phases' times: each leg as long as its longest way needs at `rate`.
fn timed(phases: Vec<Vec<Way>>, rate: f64) -> Vec<Phase> {
    let mut t0 = 0.0;
    phases
        .into_iter()
        .map(|ways| {
            let legs_n = ways.iter().map(|w| w.points.len() - 1).max().unwrap_or(0);
            let legs: Vec<f64> = (0..legs_n)
                .map(|k| {
                    ways.iter()
                        .filter_map(|w| w.points.get(k..k + 2))
                        .map(|l| (l[1] - l[0]).norm())
                        .fold(0.0, f64::max)
                        * SMOOTHSTEP_PEAK
                        / rate
                })
                .collect();
            let phase = Phase { t0, legs, ways };
            t0 += phase.legs.iter().sum::<f64>();
            phase
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    fn lim() -> TransitionLimits {
        TransitionLimits {
            min_separation: 2.0,
            rate: 0.5,
        }
    }

    /// Walks the plan finely: no active pair closer than `min` (or than it started), every
    /// offset rate at most the limit, the end on the goal.
    fn check(t: &Transition, from: &[Vector2<f64>], to: &[Vector2<f64>], min: f64, rate: f64) {
        let n = from.len();
        let steps = 2000;
        let mut prev: Vec<Vector2<f64>> = from.to_vec();
        for k in 0..=steps {
            let time = t.duration() * k as f64 / steps as f64;
            let at: Vec<OffsetSample> = (0..n).map(|i| t.sample(i, time)).collect();
            for i in 0..n {
                assert!(
                    at[i].rate.norm() <= rate * (1.0 + 1e-9),
                    "boat {i} at {time}"
                );
                // Continuity: no jump between samples.
                let step = (at[i].o - prev[i]).norm();
                assert!(
                    step <= rate * t.duration() / steps as f64 * 1.01 + 1e-9,
                    "jump {step}"
                );
                for j in i + 1..n {
                    let d = (at[i].o - at[j].o).norm();
                    // What every plan keeps, with its clearance or without.
                    let keep = keep_of(min, 0.0, (from[i] - from[j]).norm(), f64::INFINITY);
                    assert!(d >= keep - 1e-6, "boats {i} {j} at {time}: {d}");
                }
            }
            prev = at.iter().map(|s| s.o).collect();
        }
        for (i, goal) in to.iter().enumerate() {
            assert!((t.sample(i, t.duration() + 1.0).o - goal).norm() < 1e-12);
            assert_eq!(t.sample(i, t.duration() + 1.0).rate, Vector2::zeros());
        }
    }

    #[test]
    fn a_v_to_a_line_abreast_goes_all_at_once() {
        let from = [v(0.0, 0.0), v(-5.0, -4.0), v(-5.0, 4.0), v(-10.0, 0.0)];
        let to = [v(0.0, 0.0), v(0.0, -5.0), v(0.0, 5.0), v(0.0, 10.0)];
        let t = Transition::plan(&from, &to, &[true; 4], &lim()).unwrap();
        assert_eq!(t.phases(), 1);
        // The longest way, 14.1 m, at a peak of 0.5 m/s: 53 s.
        let want = 200f64.sqrt() * SMOOTHSTEP_PEAK / 0.5;
        assert!((t.duration() - want).abs() < 1e-9, "{}", t.duration());
        assert!(t.min_distance() >= 2.0, "{}", t.min_distance());
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn two_boats_swapping_go_one_around_the_other() {
        let from = [v(0.0, 0.0), v(0.0, 3.0), v(0.0, -3.0)];
        let to = [v(0.0, 0.0), v(0.0, -3.0), v(0.0, 3.0)];
        let t = Transition::plan(&from, &to, &[true; 3], &lim()).unwrap();
        assert!(t.phases() > 1, "straight through the leader is refused");
        assert!(t.min_distance() >= 2.0 - 1e-6, "{}", t.min_distance());
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn a_rotation_of_the_whole_formation_is_planned() {
        // Every boat onto the next one's slot: some must step aside.
        let from = [v(0.0, 0.0), v(3.0, 0.0), v(3.0, 3.0), v(0.0, 3.0)];
        let to = [v(3.0, 0.0), v(3.0, 3.0), v(0.0, 3.0), v(0.0, 0.0)];
        let t = Transition::plan(&from, &to, &[true; 4], &lim()).unwrap();
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn slots_too_close_are_refused_naming_the_pair_and_inactive_boats_are_not_in_the_way() {
        let from = [v(0.0, 0.0), v(3.0, 0.0), v(-3.0, 0.0)];
        let to = [v(0.0, 0.0), v(1.0, 0.0), v(-3.0, 0.0)];
        let e = Transition::plan(&from, &to, &[true; 3], &lim()).unwrap_err();
        assert!(
            matches!(e, TransitionError::SlotsTooClose { a: 1, b: 2, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("1.00 m apart"), "{e}");
        // Boat 1 lost: boat 2 may take a slot near where boat 1 was.
        let t = Transition::plan(&from, &to, &[false, true, true], &lim()).unwrap();
        check(&t, &from, &to, 0.0, 0.5);
        let e = check_slots(&[v(0.0, 0.0), v(0.0, 1.0)], 2.0).unwrap_err();
        assert!(matches!(e, TransitionError::SlotsTooClose { .. }), "{e}");
        assert!(check_slots(&[v(0.0, 0.0), v(0.0, 2.0)], 2.0).is_ok());
    }

    #[test]
    fn a_boat_rejoining_from_close_by_never_comes_closer() {
        // Boat 2 back 1.2 m from the leader, its slot on the far side.
        let from = [v(0.0, 0.0), v(0.0, 1.2), v(-4.0, 0.0)];
        let to = [v(0.0, 0.0), v(0.0, -4.0), v(-4.0, 0.0)];
        let t = Transition::plan(&from, &to, &[true; 3], &lim()).unwrap();
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn a_rejoin_around_a_boat_keeps_the_clearance() {
        // The rig's leader back behind the right wing, its slot at the front: planned on the
        // separation alone it passed boat 3 at 2.04 m, and the boats came 1.96 m apart.
        let from = [v(-9.27, 4.32), v(-5.0, -4.0), v(-5.0, 4.0), v(-10.0, 0.0)];
        let to = [v(0.0, 0.0), v(-5.0, -4.0), v(-5.0, 4.0), v(-10.0, 0.0)];
        let t = Transition::plan(&from, &to, &[true; 4], &lim()).unwrap();
        assert!(
            t.min_distance() >= 2.0 + PLAN_CLEARANCE_M - 1e-3,
            "{}",
            t.min_distance()
        );
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn slots_closer_than_the_clearance_are_planned_on_the_separation() {
        // Two slots 2.2 m apart: the pair keeps what its slots allow, not the clearance.
        let from = [v(0.0, 0.0), v(0.0, 6.0)];
        let to = [v(0.0, 0.0), v(0.0, 2.2)];
        let t = Transition::plan(&from, &to, &[true; 2], &lim()).unwrap();
        assert!(
            (t.min_distance() - 2.2).abs() < 1e-6,
            "{}",
            t.min_distance()
        );
        check(&t, &from, &to, 2.0, 0.5);
        // Five boats packed in 10 m where no plan keeps the clearance: planned on the
        // separation alone (found by a random search like the one below).
        let from = [
            v(-2.168, 1.425),
            v(3.842, 3.1405),
            v(0.356, -2.083),
            v(0.702, 1.573),
            v(-4.772, 1.139),
        ];
        let to = [
            v(-3.356, 4.345),
            v(-4.086, -1.986),
            v(-2.003, -0.117),
            v(4.168, -0.587),
            v(1.341, 2.971),
        ];
        let all = [true; 5];
        let with_clearance = Transition::plan_keeping(&from, &to, &all, &lim(), PLAN_CLEARANCE_M);
        assert!(
            matches!(with_clearance, Err(TransitionError::NoPlan { .. })),
            "{with_clearance:?}"
        );
        let t = Transition::plan(&from, &to, &all, &lim()).unwrap();
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn boats_started_together_form_up_all_at_once() {
        // The rig's boats start where SITL puts them all: within a millimetre.
        let eps = 1e-4;
        let from = [v(0.0, 0.0), v(0.0, eps), v(eps, 0.0), v(-eps, eps)];
        let to = [v(0.0, 0.0), v(-5.0, -4.0), v(-5.0, 4.0), v(-10.0, 0.0)];
        let t = Transition::plan(&from, &to, &[true; 4], &lim()).unwrap();
        assert_eq!(t.phases(), 1, "one phase, not one boat at a time");
        check(&t, &from, &to, 2.0, 0.5);
    }

    #[test]
    fn nothing_to_move_is_an_empty_plan() {
        let from = [v(0.0, 0.0), v(3.0, 0.0)];
        let t = Transition::plan(&from, &from, &[true; 2], &lim()).unwrap();
        assert_eq!((t.phases(), t.duration()), (0, 0.0));
        assert_eq!(t.sample(1, 0.0).o, v(3.0, 0.0));
    }

    #[test]
    fn random_changes_are_planned_or_refused_never_unsafe() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let slots = |rng: &mut rand_chacha::ChaCha8Rng, n: usize| -> Vec<Vector2<f64>> {
            let mut out: Vec<Vector2<f64>> = Vec::new();
            while out.len() < n {
                let p = v(rng.gen_range(-10.0..10.0), rng.gen_range(-10.0..10.0));
                if out.iter().all(|q| (p - q).norm() >= 2.5) {
                    out.push(p);
                }
            }
            out
        };
        let mut planned = 0;
        for _ in 0..200 {
            let n = rng.gen_range(2..6);
            let (from, to) = (slots(&mut rng, n), slots(&mut rng, n));
            match Transition::plan(&from, &to, &vec![true; n], &lim()) {
                Ok(t) => {
                    check(&t, &from, &to, 2.0, 0.5);
                    planned += 1;
                }
                Err(e) => assert!(matches!(e, TransitionError::NoPlan { .. }), "{e}"),
            }
        }
        assert!(planned >= 195, "{planned} of 200 planned");
    }
}
