//! The controller set up from the configuration and the mission: the paper's parameters for
//! the mission's profile and case, the mission's reference, the formation, what
//! `[controller]` overrides, and the bridge's own defaults (eq 48's regressor and
//! excitation).

use controller::config::{FormationConfig, RhoRegressor};
use controller::formation::ConfigError;
use controller::reference::Reference;
use controller::Formation;
use nalgebra::Vector2;

use crate::config::Config;
use crate::model::{FormationDef, MissionDef, ReferenceDef};
use crate::profile::UsvProfile;

/// The controller for a mission and formation.
pub fn build_formation(
    cfg: &Config,
    m: &MissionDef,
    f: &FormationDef,
) -> Result<Formation, ConfigError> {
    Formation::new(formation_config(cfg, m, f))
}

/// The bridge's least excitation of eq 48, as a fraction of the copter's weight: well above
/// what noise makes of a hover's lateral regressor (some 0.4 N on the 1 kg model under 20 %
/// loss and 50 +- 30 ms), well below its vertical one (the weight); a lateral manoeuvre of
/// 0.2 g or more is adapted.
pub const RHO_EXCITATION_OF_WEIGHT: f64 = 0.2;

/// The controller's configuration for a mission and formation: the paper's for the
/// mission's profile and case, with the mission's reference, the formation and what
/// `[controller]` overrides.
pub fn formation_config(cfg: &Config, m: &MissionDef, f: &FormationDef) -> FormationConfig {
    let c = &cfg.controller;
    let mut fc = FormationConfig::paper(m.profile, c.case.unwrap_or_default());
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
        ReferenceDef::Waypoints { points, speed } => waypoint_reference(points, *speed, 0.0).1,
    };
    fc.offsets = f.usv_offsets.iter().map(|o| Vector2::from(*o)).collect();
    fc.uav_offset = Vector2::from(f.uav_offset);
    fc.altitude = f.altitude;
    fc.saturation = m.saturation;
    fc.usv_output = UsvProfile::from_config(m, &cfg.scaling).controller_output();
    if let Some(l) = c.lookahead {
        fc.lookahead = l;
    }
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
    if let Some(l) = c.usv_limits {
        fc.usv_limits = l;
    }
    if let Some(l) = c.uav_limits {
        fc.uav_limits = l;
    }
    if let Some(t) = c.follower_target {
        fc.follower_target = t;
    }
    fc.rho_regressor = c.rho_regressor.unwrap_or(RhoRegressor::Feedforward);
    fc.rho_excitation_n = c
        .rho_excitation_n
        .unwrap_or(RHO_EXCITATION_OF_WEIGHT * fc.uav_model.mass * fc.uav_model.g);
    fc
}

/// The waypoint list as a piecewise reference: segment k (from point k to k + 1, entered at
/// T_k = the path length so far / speed) is the controller's `Line` through point k at T_k;
/// after the last point, `Hold` there. Returns the segment index (points.len() - 1 when
/// holding) and its reference at mission time `t`. The service switches the controller's
/// reference (`Formation::set_reference`) when the index changes.
pub fn waypoint_reference(points: &[[f64; 2]], speed: f64, t: f64) -> (usize, Reference) {
    let Some(last) = points.last() else {
        return (
            0,
            Reference::Hold {
                point: Vector2::zeros(),
            },
        );
    };
    let mut t_k = 0.0;
    for (k, w) in points.windows(2).enumerate() {
        let (a, b) = (Vector2::from(w[0]), Vector2::from(w[1]));
        let d = (b - a).norm();
        let dt = if speed > 0.0 {
            d / speed
        } else {
            f64::INFINITY
        };
        if d > 1e-9 && t < t_k + dt {
            let heading = (b.y - a.y).atan2(b.x - a.x);
            let dir = (b - a) / d;
            return (
                k,
                Reference::Line {
                    start: a - dir * (speed * t_k),
                    heading,
                    speed,
                },
            );
        }
        t_k += dt;
    }
    (
        points.len() - 1,
        Reference::Hold {
            point: Vector2::from(*last),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_are_lines_in_time_then_hold() {
        let pts = [[0.0, 0.0], [10.0, 0.0], [10.0, 5.0]];
        let (k, r) = waypoint_reference(&pts, 1.0, 3.0);
        assert_eq!(k, 0);
        assert!((r.sample(3.0).p - Vector2::new(3.0, 0.0)).norm() < 1e-12);
        let (k, r) = waypoint_reference(&pts, 1.0, 12.0);
        assert_eq!(k, 1);
        // Continuous at the corner (t = 10 s) and on the second leg at 12 s.
        assert!((r.sample(10.0).p - Vector2::new(10.0, 0.0)).norm() < 1e-9);
        assert!((r.sample(12.0).p - Vector2::new(10.0, 2.0)).norm() < 1e-9);
        let (k, r) = waypoint_reference(&pts, 1.0, 100.0);
        assert_eq!(k, 2);
        assert_eq!(r.sample(100.0).p, Vector2::new(10.0, 5.0));
        let (k, _) = waypoint_reference(&[[1.0, 1.0]], 1.0, 0.0);
        assert_eq!(k, 0);
    }
}
