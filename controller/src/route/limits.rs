//! What a route must keep to ([`RouteLimits`]), why one cannot be flown ([`RouteError`]),
//! and the check of a formation's slots on a turn ([`check_turn`]): with the offsets in
//! the leader's axes the formation turns as one body, every slot at the leader's turn rate
//! and at (its distance from the turn's centre / R) times the leader's speed.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::MAX_WAYPOINTS;

/// On a turn, the slot nearest the turn's side runs ahead at least this fraction of the
/// leader's speed: slower, a boat (which steers only while it makes way) cannot hold it,
/// and a slot beyond the turn's centre would run backwards.
pub const INNER_SLOT_SPEED: f64 = 0.5;

/// What shapes a route (m, m/s, m/s^2, rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RouteLimits {
    /// Cruise speed on the straight legs (m/s).
    pub speed: f64,
    /// The corners' smallest radius asked for (m); a corner whose legs are too short gets
    /// a smaller one, down to `min_turn_radius`.
    pub turn_radius: f64,
    /// The smallest radius a boat turns on (m).
    pub min_turn_radius: f64,
    /// Largest lateral acceleration in a turn (m/s^2).
    pub lateral_accel: f64,
    /// Largest change of speed along the path (m/s^2).
    pub accel: f64,
    /// The boats' speed limit (m/s): no slot may be asked to go faster.
    pub speed_max: f64,
    /// The boats' turn-rate limit (rad/s): every slot of a formation turning with the
    /// leader turns at the leader's rate.
    pub turn_rate_max: f64,
}

/// Why a route cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    #[error("a route needs at least 2 distinct waypoints")]
    TooFewPoints,
    #[error("at most {MAX_WAYPOINTS} waypoints")]
    TooManyPoints,
    #[error("waypoint {0} is not finite")]
    NotFinite(usize),
    #[error("{0}")]
    Limits(String),
    #[error("waypoint {index}: the route turns back on itself ({angle_deg:.0} degrees)")]
    Reversal { index: usize, angle_deg: f64 },
    #[error(
        "waypoint {index}: a turn of {angle_deg:.0} degrees between legs of {leg_in_m:.1} m and {leg_out_m:.1} m leaves room for a radius of {radius_m:.2} m, below the smallest the formation can turn on ({min_m:.2} m)"
    )]
    CornerTooTight {
        index: usize,
        angle_deg: f64,
        leg_in_m: f64,
        leg_out_m: f64,
        radius_m: f64,
        min_m: f64,
    },
    #[error(
        "a turn of radius {radius_m:.2} m{at}: a slot {side_m:.2} m to the side would run ahead at less than half the leader's speed (at most {max_m:.2} m to the side); turn wider or bring the slots closer to the leader's track"
    )]
    InnerSlot {
        radius_m: f64,
        side_m: f64,
        max_m: f64,
        /// " at waypoint N", or empty.
        at: String,
    },
    #[error(
        "a turn of radius {radius_m:.2} m at {speed_m_s:.2} m/s{at}: the farthest slot would run at {slot_m_s:.2} m/s, above the boats' limit {limit_m_s:.2} m/s"
    )]
    SlotTooFast {
        radius_m: f64,
        speed_m_s: f64,
        slot_m_s: f64,
        limit_m_s: f64,
        at: String,
    },
    #[error(
        "a turn of radius {radius_m:.2} m at {speed_m_s:.2} m/s{at} turns at {rate:.2} rad/s, above the boats' limit {limit:.2} rad/s"
    )]
    TurnTooFast {
        radius_m: f64,
        speed_m_s: f64,
        rate: f64,
        limit: f64,
        at: String,
    },
}

/// The farthest a slot at `slots` (ahead, right of the reference point, in the leader's
/// axes) runs from the centre of a turn of radius `r`, to whichever side: it runs at
/// (that / r) times the leader's speed.
pub fn farthest_slot(slots: &[Vector2<f64>], r: f64) -> f64 {
    slots
        .iter()
        .fold(r, |far, o| far.max(o.x.hypot(r + o.y.abs())))
}

/// Whether a formation whose slots are at `slots` (leader's axes) can fly a turn of radius
/// `r` at `v` within `speed_max` and `turn_rate_max`; `at` names where, for the error.
pub fn check_turn(
    slots: &[Vector2<f64>],
    r: f64,
    v: f64,
    speed_max: f64,
    turn_rate_max: f64,
    at: &str,
) -> Result<(), RouteError> {
    let side = slots.iter().fold(0.0f64, |m, o| m.max(o.y.abs()));
    let max_side = (1.0 - INNER_SLOT_SPEED) * r;
    if side > max_side * (1.0 + 1e-9) {
        return Err(RouteError::InnerSlot {
            radius_m: r,
            side_m: side,
            max_m: max_side,
            at: at.into(),
        });
    }
    let slot = v * farthest_slot(slots, r) / r;
    if slot > speed_max * (1.0 + 1e-9) {
        return Err(RouteError::SlotTooFast {
            radius_m: r,
            speed_m_s: v,
            slot_m_s: slot,
            limit_m_s: speed_max,
            at: at.into(),
        });
    }
    if v / r > turn_rate_max * (1.0 + 1e-9) {
        return Err(RouteError::TurnTooFast {
            radius_m: r,
            speed_m_s: v,
            rate: v / r,
            limit: turn_rate_max,
            at: at.into(),
        });
    }
    Ok(())
}

impl RouteLimits {
    pub(super) fn check(&self) -> Result<(), RouteError> {
        let bad = |s: &str| Err(RouteError::Limits(s.to_string()));
        if !positive(self.speed) {
            return bad("speed: must be finite and > 0");
        }
        if !positive(self.speed_max) || self.speed > self.speed_max {
            return Err(RouteError::Limits(format!(
                "speed {:.2} m/s: above the boats' limit {:.2} m/s",
                self.speed, self.speed_max
            )));
        }
        if !positive(self.min_turn_radius) || !positive(self.turn_radius) {
            return bad("turn radius: must be finite and > 0");
        }
        if !positive(self.lateral_accel) || !positive(self.accel) {
            return bad("accelerations: must be finite and > 0");
        }
        if !positive(self.turn_rate_max) {
            return bad("turn rate: must be finite and > 0");
        }
        Ok(())
    }

    /// The speed a turn of radius `r` may be flown at by a formation with slots at
    /// `slots`: the lateral acceleration bound, the farthest slot within the boats' speed
    /// limit and every slot within their turn rate.
    pub(super) fn turn_speed(&self, r: f64, slots: &[Vector2<f64>]) -> f64 {
        let lateral = (self.lateral_accel * r).sqrt();
        let outer = self.speed_max * r / farthest_slot(slots, r);
        self.speed
            .min(lateral)
            .min(outer)
            .min(self.turn_rate_max * r)
    }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}
