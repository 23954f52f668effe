//! The checks of a formation's configuration: the laws' parameters in range, the slots
//! apart, and the reference one the formation can fly.

use nalgebra::Vector2;

use super::ConfigError;
use crate::config::{FormationConfig, OffsetAxes};
use crate::reference::Reference;
use crate::route::check_turn;
use crate::transition::check_slots;

pub(super) fn validate(c: &FormationConfig) -> Result<(), ConfigError> {
    let bad = |s: &str| Err(ConfigError::Invalid(s.to_string()));
    if c.offsets.is_empty() {
        return bad("offsets: at least one USV (the leader) is needed");
    }
    if c.offsets.iter().any(|o| !o.iter().all(|x| x.is_finite())) {
        return bad("offsets: every offset must be finite");
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    let pos = |v: &[f64]| v.iter().all(|x| positive(*x));
    if !pos(c.usv_model.mass.as_slice()) {
        return bad("usv_model.mass: every entry must be finite and > 0");
    }
    if !positive(c.uav_model.mass) {
        return bad("uav_model.mass: must be finite and > 0");
    }
    let f = &c.funnel;
    if !pos(f.p_inf.as_slice()) || !positive(f.p0_min) || !positive(f.t_f) || !positive(f.t_c) {
        return bad("funnel: p_inf, p0_min, t_f and t_c must be > 0");
    }
    if !(f.delta > 0.0 && f.delta <= 1.0) || f.n < 2 {
        return bad("funnel: delta must be in (0, 1] and n >= 2");
    }
    if !positive(c.uav_gains.tau_f) {
        return bad("uav_gains.tau_f: must be > 0");
    }
    let g = &c.uav_gains;
    if !(positive(g.rho_min) && g.rho_min < g.rho_max) {
        return bad("uav_gains: need 0 < rho_min < rho_max");
    }
    if !(c.usv_gains.mu > 0.0 && c.usv_gains.mu < 1.0) {
        return bad("usv_gains.mu: must be in (0, 1)");
    }
    if !positive(c.altitude) {
        return bad("altitude: must be finite and > 0");
    }
    let la = &c.lookahead;
    if !positive(la.distance) || !positive(la.crab_min_speed) {
        return bad("lookahead: distance and crab_min_speed must be finite and > 0");
    }
    if !(la.crab_filter_s.is_finite() && la.crab_filter_s >= 0.0) {
        return bad("lookahead.crab_filter_s: must be finite and >= 0");
    }
    if !(la.crab_max >= 0.0 && la.crab_max < std::f64::consts::FRAC_PI_2) {
        return bad("lookahead.crab_max: must be in [0, pi/2)");
    }
    if la.gains.is_some_and(|k| !k.iter().all(|x| positive(*x))) {
        return bad("lookahead.gains: both must be finite and > 0");
    }
    let s = c.slew;
    if ![s.offset_m_s, s.uav_m_s, s.altitude_m_s, s.pace_m_s2]
        .iter()
        .all(|x| positive(*x))
    {
        return bad("slew: offset_m_s, uav_m_s, altitude_m_s and pace_m_s2 must be finite and > 0");
    }
    if !(c.min_separation.is_finite() && c.min_separation >= 0.0) {
        return bad("min_separation: must be finite and >= 0");
    }
    check_slots(&c.offsets, c.min_separation).map_err(ConfigError::Transition)?;
    check_reference(c)
}

/// Whether the formation can fly its reference: with the offsets in the leader's axes, every
/// slot of a turn within the boats' speed and turn-rate limits (`crate::route`); a route is
/// checked as planned, not planned again.
fn check_reference(c: &FormationConfig) -> Result<(), ConfigError> {
    let slots: &[Vector2<f64>] = match c.axes {
        OffsetAxes::Earth => &[],
        OffsetAxes::Leader => &c.offsets,
    };
    let speed_max = c.usv_limits.speed_max.unwrap_or(f64::MAX);
    let turn_rate_max = c.usv_limits.yaw_rate_max.unwrap_or(f64::MAX);
    match &c.reference {
        Reference::Route(r) => r.admits(slots, speed_max, turn_rate_max),
        Reference::Circle { radius, omega, .. } if !slots.is_empty() => check_turn(
            slots,
            radius.abs(),
            (radius * omega).abs(),
            speed_max,
            turn_rate_max,
            " of the circle",
        ),
        _ => Ok(()),
    }
    .map_err(ConfigError::Route)
}
