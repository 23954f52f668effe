//! The pace at which the formation flies its reference: 1 (the reference as given) but
//! while boats move to new slots, when the reference slows so that a slot moving along its
//! planned way still stays within the boats' speed limit.
//!
//! Why: a slot's velocity is the reference's (plus, in the leader's axes, its turn) plus the
//! rate of its offset along the transition, up to [`TransitionLimits::rate`]. At a reference
//! speed near the boats' limit that sum is more than a boat can run: it falls behind its
//! slot, and the plan's separation, which holds for boats on their planned offsets, no
//! longer holds for the boats.
//!
//! The reference is flown in a time of its own, tau, with d tau / dt = k (the pace):
//! eta_r(tau) with v = k eta_r', a = k^2 eta_r'' + k' eta_r', j = k^3 eta_r''' +
//! 3 k k' eta_r'' + k'' eta_r', so that the laws get the slowed reference's exact
//! derivatives. k changes along a quintic smoothstep whose peak deceleration of the
//! fastest slot is [`FormationSlew::pace_m_s2`], and a transition waits (its clock stands)
//! until the pace is down to what it needs. The pace needed: the fastest slot at k times
//! its speed plus the transition's rate within [`SPEED_USE`] of the boats' limit.
//!
//! A run starts at pace 0 ([`Pace::from_rest`]): a circle or a line then starts at rest and
//! comes up to speed along the same smoothstep, as a route does by its own profile.
//!
//! [`TransitionLimits::rate`]: crate::transition::TransitionLimits
//! [`FormationSlew::pace_m_s2`]: crate::config::FormationSlew

use serde::{Deserialize, Serialize};

use crate::reference::{Reference, ReferenceSample};
use crate::transition::{smoothstep, SMOOTHSTEP_PEAK};

/// The share of the boats' speed limit a slot in a transition may ask for: the rest is the
/// boat's to correct its error with.
pub const SPEED_USE: f64 = 0.9;

/// The slowest pace: the reference keeps moving, so that its heading stays defined.
pub const PACE_MIN: f64 = 0.2;

/// Paces closer than this are the same.
const SAME: f64 = 1e-9;

/// A change of pace under way: from `k0` to `k1` over `dur` seconds, `at` into it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Ramp {
    k0: f64,
    k1: f64,
    at: f64,
    dur: f64,
}

/// The pace and the reference's own time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pace {
    /// How far the reference's time is behind the mission's (s): tau = t - lag.
    lag: f64,
    /// The pace now.
    k: f64,
    ramp: Option<Ramp>,
}

impl Default for Pace {
    fn default() -> Self {
        Self {
            lag: 0.0,
            k: 1.0,
            ramp: None,
        }
    }
}

/// What the pace of a formation in a transition must be: the fastest slot (`top_m_s` at
/// pace one) at k times its speed plus the offsets' `rate` within [`SPEED_USE`] of
/// `speed_max`; one where there is room enough.
pub fn needed(top_m_s: f64, rate: f64, speed_max: f64) -> f64 {
    if !(top_m_s.is_finite() && top_m_s > 0.0) {
        return 1.0;
    }
    ((SPEED_USE * speed_max - rate) / top_m_s).clamp(PACE_MIN, 1.0)
}

impl Pace {
    /// A reference that starts at rest (pace 0) and comes up to speed at the first step's
    /// rate of change, as a route does: boats start a run at rest, and a reference at full
    /// speed from its first instant runs off from them, each at its own lag.
    pub fn from_rest() -> Self {
        Self {
            k: 0.0,
            ..Self::default()
        }
    }

    /// The pace now.
    pub fn k(&self) -> f64 {
        self.k
    }

    /// The reference's time at mission time `t` (s).
    pub fn reference_time(&self, t: f64) -> f64 {
        t - self.lag
    }

    /// Whether the reference is flown as given: pace 1, no change of pace under way.
    pub fn settled(&self) -> bool {
        self.k == 1.0 && self.ramp.is_none()
    }

    /// Whether the pace is down to `want` (or below it), no slowing under way.
    pub fn at_most(&self, want: f64) -> bool {
        self.k <= want + SAME && self.ramp.is_none_or(|r| r.k1 <= want + SAME)
    }

    /// One step of `dt` toward the pace `want`, the fastest slot running at `top_m_s` at
    /// pace 1, its speed changing at most `accel` (m/s^2); then the reference at mission
    /// time `t`, flown at this pace.
    pub fn step(
        &mut self,
        reference: &Reference,
        t: f64,
        dt: f64,
        want: f64,
        top_m_s: f64,
        accel: f64,
    ) -> ReferenceSample {
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let target = self.ramp.map_or(self.k, |r| r.k1);
        if (target - want).abs() > SAME {
            let top = if top_m_s.is_finite() { top_m_s } else { 0.0 };
            let dur = SMOOTHSTEP_PEAK * (want - self.k).abs() * top / accel;
            self.ramp = (dur.is_finite() && dur > 0.0).then_some(Ramp {
                k0: self.k,
                k1: want,
                at: 0.0,
                dur,
            });
            if self.ramp.is_none() {
                self.k = want;
            }
        }
        let (mut dk, mut ddk) = (0.0, 0.0);
        if let Some(r) = self.ramp.as_mut() {
            r.at += dt;
            let (s, ds, dds) = smoothstep(r.at / r.dur);
            let span = r.k1 - r.k0;
            self.k = r.k0 + span * s;
            dk = span * ds / r.dur;
            ddk = span * dds / (r.dur * r.dur);
            if r.at >= r.dur {
                self.k = r.k1;
                self.ramp = None;
            }
        }
        self.lag += (1.0 - self.k) * dt;
        let r = reference.sample(self.reference_time(t));
        let k = self.k;
        ReferenceSample {
            p: r.p,
            v: r.v * k,
            a: r.a * (k * k) + r.v * dk,
            j: r.j * (k * k * k) + r.a * (3.0 * k * dk) + r.v * ddk,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{FollowerTarget, FormationConfig, Profile, UavCase};
    use crate::formation::Formation;
    use crate::types::{FormationCommand, FormationMeasurement, UsvMeasurement};
    use nalgebra::Vector2;

    fn circle() -> Reference {
        Reference::Circle {
            centre: Vector2::zeros(),
            radius: 20.0,
            omega: 0.07,
            phase: 0.3,
        }
    }

    #[test]
    fn the_pace_needed_leaves_the_boats_their_share_of_the_limit() {
        // 1.43 m/s with 0.5 m/s of offset rate and a 1.5 m/s limit: 0.85 / 1.43.
        assert!((needed(1.43, 0.5, 1.5) - 0.85 / 1.43).abs() < 1e-12);
        assert_eq!(needed(0.6, 0.5, 1.5), 1.0);
        assert_eq!(needed(0.0, 0.5, 1.5), 1.0);
        assert_eq!(needed(1.43, 2.0, 1.5), PACE_MIN);
    }

    /// The slowed reference's velocity and acceleration are the derivatives of its
    /// positions, through a ramp down and back up.
    #[test]
    fn the_paced_reference_is_differentiated_exactly() {
        let (dt, top, accel) = (0.001, 1.4, 0.2);
        let mut pace = Pace::default();
        let reference = circle();
        let mut samples = Vec::new();
        for n in 0..30_000 {
            let t = n as f64 * dt;
            let want = if (2.0..14.0).contains(&t) { 0.5 } else { 1.0 };
            samples.push(pace.step(&reference, t, dt, want, top, accel));
        }
        let mut worst: (f64, f64) = (0.0, 0.0);
        for w in samples.windows(3) {
            let v = (w[2].p - w[0].p) / (2.0 * dt);
            let a = (w[2].v - w[0].v) / (2.0 * dt);
            worst.0 = worst.0.max((v - w[1].v).norm());
            worst.1 = worst.1.max((a - w[1].a).norm());
        }
        assert!(worst.0 < 1e-3 && worst.1 < 1e-3, "{worst:?}");
        assert_eq!(pace.k(), 1.0);
        // The speed fell to half and came back, at most `accel` per second at the top speed.
        let speeds: Vec<f64> = samples.iter().map(|s| s.v.norm()).collect();
        let slowest = speeds.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!((slowest - 0.5 * 1.4).abs() < 1e-9, "{slowest}");
        let decel = samples
            .windows(2)
            .map(|w| (w[1].v.norm() - w[0].v.norm()).abs() / dt)
            .fold(0.0, f64::max);
        assert!(decel <= accel * 1.01, "{decel}");
        // Behind the reference of mission time by the time the slowing took.
        assert!(pace.reference_time(30.0) < 30.0 - 5.0);
    }

    /// A formation change on a circle flown at 1.42 m/s, the boats' limit 1.5 m/s: the
    /// reference slows before the offsets move, so that no slot runs faster than the
    /// formation did before the change (without the pace a slot would run at the reference's
    /// speed and its offset's rate together), and it is back at its speed after.
    /// A V on a circle flown at 1.42 m/s (returned), the boats' limit 1.5 m/s, the followers
    /// on their slots on the reference.
    fn near_the_limit() -> (FormationConfig, f64) {
        let mut c = FormationConfig::paper(Profile::Improved, UavCase::Case1);
        c.reference = Reference::Circle {
            centre: Vector2::zeros(),
            radius: 35.5,
            omega: 0.04,
            phase: 0.0,
        };
        c.follower_target = FollowerTarget::Virtual;
        c.offsets = crate::formation::envelope_tests::the_v();
        c.min_separation = 2.0;
        c.saturation = true;
        c.usv_limits.speed_max = Some(1.5);
        (c, 35.5 * 0.04)
    }

    /// Four boats standing at the origin, at `t`: the slots' targets do not depend on them.
    fn standing(t: f64) -> FormationMeasurement {
        FormationMeasurement {
            t,
            usvs: vec![UsvMeasurement::default(); 4],
            ..Default::default()
        }
    }

    /// A run starts with the reference at rest and brings it up to speed at `pace_m_s2`; the
    /// paper's runs (no speed limit) start at speed, as the paper's reference does.
    #[test]
    fn a_run_starts_from_rest_where_the_boats_have_a_speed_limit() {
        let (c, v) = near_the_limit();
        let accel = c.slew.pace_m_s2;
        let mut f = Formation::new(c.clone()).unwrap();
        f.start_reference();
        let mut cmd = FormationCommand::default();
        let dt = 0.02;
        let mut speeds = Vec::new();
        let mut last: Option<Vector2<f64>> = None;
        for n in 0..1000 {
            f.step(dt, &standing(n as f64 * dt), &mut cmd);
            let p = f.status().usvs[0].p_d;
            if let Some(q) = last {
                speeds.push((p - q).norm() / dt);
            }
            last = Some(p);
        }
        assert!(speeds[0] < 0.01, "{}", speeds[0]);
        let up = SMOOTHSTEP_PEAK * v / accel;
        let at = |t: f64| speeds[(t / dt) as usize];
        assert!(at(0.5 * up) > 0.3 * v && at(0.5 * up) < 0.7 * v);
        assert!((at(up + 1.0) - v).abs() < 1e-3, "{}", at(up + 1.0));
        assert_eq!(f.pace(), 1.0);
        let mut paper = c;
        paper.saturation = false;
        let mut f = Formation::new(paper).unwrap();
        f.start_reference();
        f.step(dt, &standing(0.0), &mut cmd);
        assert_eq!(f.pace(), 1.0);
    }

    #[test]
    fn a_formation_change_near_the_speed_limit_slows_the_reference() {
        let (c, v) = near_the_limit();
        let rate = c.slew.offset_m_s;
        let mut f = Formation::new(c).unwrap();
        let mut cmd = FormationCommand::default();
        let dt = 0.02;
        let m = standing;
        let line = vec![
            Vector2::zeros(),
            Vector2::new(0.0, 4.0),
            Vector2::new(0.0, -4.0),
            Vector2::new(0.0, -8.0),
        ];
        let mut last: Option<Vec<Vector2<f64>>> = None;
        let (mut fastest, mut slowest_pace, mut before) = (0.0f64, 1.0f64, 0.0f64);
        let mut ended = None;
        for n in 0..20_000 {
            let t = n as f64 * dt;
            if n == 500 {
                f.set_formation(line.clone(), Vector2::zeros(), 10.0)
                    .unwrap();
            }
            f.step(dt, &m(t), &mut cmd);
            let now: Vec<Vector2<f64>> = f.status().usvs.iter().map(|u| u.p_d).collect();
            if let Some(prev) = &last {
                let speed = now
                    .iter()
                    .zip(prev)
                    .map(|(a, b)| (a - b).norm() / dt)
                    .fold(0.0, f64::max);
                if n < 500 {
                    before = before.max(speed);
                } else {
                    fastest = fastest.max(speed);
                }
            }
            last = Some(now);
            slowest_pace = slowest_pace.min(f.pace());
            if n > 500 && ended.is_none() && f.transition().is_none() {
                ended = Some(t);
            }
        }
        assert!((before - v).abs() < 1e-3, "{before}");
        let want = needed(v, rate, 1.5);
        assert!(want < 1.0);
        assert!(
            fastest <= v + 1e-3,
            "a slot at {fastest} m/s, faster than {v}"
        );
        assert!((slowest_pace - want).abs() < 1e-9, "{slowest_pace} {want}");
        assert!(ended.is_some(), "the change never ended");
        assert_eq!(f.pace(), 1.0);
        assert_eq!(f.config().offsets, line);
    }

    #[test]
    fn a_pace_at_one_is_the_reference_itself() {
        let mut pace = Pace::default();
        let reference = circle();
        for n in 0..100 {
            let t = n as f64 * 0.02;
            assert_eq!(
                pace.step(&reference, t, 0.02, 1.0, 1.4, 0.2),
                reference.sample(t)
            );
        }
        assert!(pace.at_most(1.0) && !pace.at_most(0.5));
    }
}
