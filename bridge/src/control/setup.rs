//! The controller set up from the configuration and the mission: the paper's parameters for
//! the mission's profile and case, the mission's reference, the formation, what
//! `[controller]` overrides, and the bridge's own defaults (eq 48's regressor and
//! excitation).

use controller::config::{FormationConfig, OffsetAxes, RhoRegressor};
use controller::formation::ConfigError;
use controller::reference::Reference;
use controller::route::{Route, RouteLimits};
use controller::Formation;
use nalgebra::Vector2;

use crate::config::{Config, RouteParams};
use crate::model::{FormationAxes, FormationDef, MissionDef, ReferenceDef};
use crate::profile::UsvProfile;

/// The controller for a mission and formation.
pub fn build_formation(
    cfg: &Config,
    m: &MissionDef,
    f: &FormationDef,
) -> Result<Formation, ConfigError> {
    Formation::new(formation_config(cfg, m, f)?)
}

/// The bridge's least excitation of eq 48, as a fraction of the copter's weight: well above
/// what noise makes of a hover's lateral regressor (some 0.4 N on the 1 kg model under 20 %
/// loss and 50 +- 30 ms), well below its vertical one (the weight); a lateral manoeuvre of
/// 0.2 g or more is adapted.
pub const RHO_EXCITATION_OF_WEIGHT: f64 = 0.2;

/// The controller's configuration for a mission and formation: the paper's for the
/// mission's profile and case, with the mission's reference (a waypoint list planned into a
/// route the formation can fly, or refused: `controller::route`), the formation and what
/// `[controller]` overrides.
pub fn formation_config(
    cfg: &Config,
    m: &MissionDef,
    f: &FormationDef,
) -> Result<FormationConfig, ConfigError> {
    let c = &cfg.controller;
    let mut fc = FormationConfig::paper(m.profile, c.case.unwrap_or_default());
    fc.offsets = f.usv_offsets.iter().map(|o| Vector2::from(*o)).collect();
    fc.axes = match f.axes {
        FormationAxes::Earth => OffsetAxes::Earth,
        FormationAxes::Leader => OffsetAxes::Leader,
    };
    fc.min_separation = f.min_separation_m;
    if let Some(l) = c.usv_limits {
        fc.usv_limits = l;
    }
    if let Some(l) = c.lookahead {
        fc.lookahead = l;
    }
    fc.reference = match &m.reference {
        ReferenceDef::Circle {
            centre,
            radius,
            omega,
            phase,
        } => Reference::Circle {
            centre: Vector2::from(*centre),
            radius: *radius,
            omega: *omega,
            phase: *phase,
        },
        ReferenceDef::Line {
            start,
            heading,
            speed,
        } => Reference::Line {
            start: Vector2::from(*start),
            heading: *heading,
            speed: *speed,
        },
        // The leader is not commanded: its reference only feeds the (unused) leader loop.
        ReferenceDef::External {} => Reference::Hold {
            point: Vector2::zeros(),
        },
        ReferenceDef::Waypoints { points, speed } => {
            let limits = route_limits(&c.route, &fc, *speed);
            let slots: &[Vector2<f64>] = match fc.axes {
                OffsetAxes::Earth => &[],
                OffsetAxes::Leader => &fc.offsets,
            };
            let route = Route::plan(points, &limits, slots).map_err(ConfigError::Route)?;
            Reference::Route(Box::new(route))
        }
    };
    fc.uav_offset = Vector2::from(f.uav_offset);
    fc.altitude = f.altitude;
    fc.saturation = m.saturation;
    fc.usv_output = UsvProfile::from_config(m, &cfg.scaling).controller_output();
    if let Some(sl) = c.slew {
        fc.slew = sl;
    }
    if let Some(g) = c.usv_gains {
        fc.usv_gains = g;
    }
    if let Some(g) = c.uav_gains {
        fc.uav_gains = g;
    }
    if let Some(p) = c.funnel {
        fc.funnel = p;
    }
    if let Some(l) = c.uav_limits {
        fc.uav_limits = l;
    }
    if let Some(t) = c.follower_target {
        fc.follower_target = t;
    }
    fc.detour = c.detour;
    fc.rho_regressor = c.rho_regressor.unwrap_or(RhoRegressor::Feedforward);
    fc.rho_excitation_n = c
        .rho_excitation_n
        .unwrap_or(RHO_EXCITATION_OF_WEIGHT * fc.uav_model.mass * fc.uav_model.g);
    Ok(fc)
}

/// What shapes a route flown at `speed` by the boats of `fc`: `[controller] route`, the
/// boats' speed and turn-rate limits (none: no bound), and the smallest radius a boat turns
/// on: its cruise speed over its turn-rate limit, and never below its look-ahead distance
/// (the point it steers by is that far ahead; a tighter turn cuts inside it).
pub fn route_limits(p: &RouteParams, fc: &FormationConfig, speed: f64) -> RouteLimits {
    let speed_max = fc.usv_limits.speed_max.unwrap_or(f64::MAX);
    let turn_rate_max = fc.usv_limits.yaw_rate_max.unwrap_or(f64::MAX);
    RouteLimits {
        speed,
        turn_radius: p.turn_radius_m,
        min_turn_radius: (speed / turn_rate_max).max(fc.lookahead.distance),
        lateral_accel: p.lateral_accel_m_s2,
        accel: p.accel_m_s2,
        speed_max,
        turn_rate_max,
    }
}
