//! Whether the bridge would fly a generated mission: the same checks, in the same order,
//! as a client's requests meet in the service. The mission and every formation within
//! `[api.limits]` (`crate::validate`); the control loop built for the mission (the route
//! planner: `controller::route`, and the formation's slots on its turns); each formation
//! change planned from the one before it (the transition planner:
//! `controller::transition`, and in the leader's axes the new slots on the route's turns).
//! A refusal names the stage and a reason key (the error's kind) with the bridge's
//! message; a refused mission is not flown.

use controller::formation::ConfigError;
use controller::route::RouteError;
use controller::transition::TransitionError;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::generate::{ScenarioDef, BOATS};
use crate::config::{Config, OnLost};
use crate::control::{build_formation, ControlLoop};
use crate::mission::plan::roles_of;
use crate::model::FormationDef;
use crate::validate;

/// Why the bridge refuses a mission, or one of its changes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Refusal {
    /// `mission`, or `change N` (from 1).
    pub stage: String,
    /// The kind of refusal: `route.corner_too_tight`, `transition.no_plan`,
    /// `limits.reference.speed`, ...
    pub reason: String,
    /// The bridge's own message.
    pub message: String,
}

/// The configuration a scenario is flown with: the rig's, with the scenario's reference,
/// formation and turn radius, and a lost boat leaving the formation (`on_lost =
/// continue`).
pub fn config_of(rig: &Config, s: &ScenarioDef) -> Config {
    let mut cfg = rig.clone();
    cfg.mission.reference = s.reference.clone();
    cfg.formation = s.formation.clone();
    cfg.controller.route.turn_radius_m = s.turn_radius_m;
    cfg.failsafe.on_lost = OnLost::Continue;
    cfg
}

/// The formation of change `k` of `s`.
pub fn change_def(s: &ScenarioDef, k: usize) -> Option<FormationDef> {
    let c = s.changes.get(k)?;
    Some(FormationDef {
        usv_offsets: c.usv_offsets.clone(),
        ..s.formation.clone()
    })
}

fn route_reason(e: &RouteError) -> &'static str {
    match e {
        RouteError::TooFewPoints => "route.too_few_points",
        RouteError::TooManyPoints => "route.too_many_points",
        RouteError::NotFinite(_) => "route.not_finite",
        RouteError::Limits(_) => "route.limits",
        RouteError::Reversal { .. } => "route.reversal",
        RouteError::CornerTooTight { .. } => "route.corner_too_tight",
        RouteError::InnerSlot { .. } => "route.inner_slot",
        RouteError::SlotTooFast { .. } => "route.slot_too_fast",
        RouteError::TurnTooFast { .. } => "route.turn_too_fast",
    }
}

fn transition_reason(e: &TransitionError) -> &'static str {
    match e {
        TransitionError::Count { .. } => "transition.count",
        TransitionError::NotFinite(_) => "transition.not_finite",
        TransitionError::SlotsTooClose { .. } => "transition.slots_too_close",
        TransitionError::NoPlan { .. } => "transition.no_plan",
        TransitionError::Limits(_) => "transition.limits",
    }
}

/// The reason key of a controller refusal.
pub fn reason_of(e: &ConfigError) -> String {
    match e {
        ConfigError::Invalid(_) => "controller.invalid".into(),
        ConfigError::Transition(t) => transition_reason(t).into(),
        ConfigError::Route(r) => route_reason(r).into(),
    }
}

fn refusal(stage: &str, reason: String, message: String) -> Refusal {
    Refusal {
        stage: stage.into(),
        reason,
        message,
    }
}

/// The first refusal of scenario `s` flown with `cfg` ([`config_of`]), or none: it is
/// flown.
pub fn admit(cfg: &Config, s: &ScenarioDef) -> Option<Refusal> {
    let limits = &cfg.api.limits;
    if let Err(e) = validate::mission(&cfg.mission, limits) {
        return Some(refusal(
            "mission",
            format!("limits.{}", e.field),
            e.to_string(),
        ));
    }
    if let Err(e) = validate::formation(&cfg.formation, BOATS, limits) {
        return Some(refusal(
            "mission",
            format!("limits.{}", e.field),
            e.to_string(),
        ));
    }
    let roles = roles_of(cfg, &cfg.mission);
    if let Err(e) = ControlLoop::new(cfg, &cfg.mission, &cfg.formation, roles) {
        return Some(refusal("mission", reason_of(&e), e.to_string()));
    }
    let mut before = cfg.formation.clone();
    for k in 0..s.changes.len() {
        let stage = format!("change {}", k + 1);
        let next = change_def(s, k)?;
        if let Err(e) = validate::formation(&next, BOATS, limits) {
            return Some(refusal(
                &stage,
                format!("limits.{}", e.field),
                e.to_string(),
            ));
        }
        // The change as `PUT /formation` makes it: planned from the formation in force.
        let planned = build_formation(cfg, &cfg.mission, &before).and_then(|mut f| {
            f.set_formation(
                next.usv_offsets.iter().map(|o| Vector2::from(*o)).collect(),
                Vector2::from(next.uav_offset),
                next.altitude,
            )
        });
        if let Err(e) = planned {
            return Some(refusal(&stage, reason_of(&e), e.to_string()));
        }
        before = next;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::super::generate::{generate, Bounds};
    use super::*;
    use crate::model::{FormationAxes, ReferenceDef};

    fn rig() -> Config {
        super::super::rig_config().expect("the rig's configuration")
    }

    fn scenario() -> ScenarioDef {
        let mut s = generate(
            1,
            0,
            &Bounds {
                speed_max: 1.5,
                altitude: 10.0,
            },
        );
        s.reference = ReferenceDef::Circle {
            centre: [20.0, 0.0],
            radius: 20.0,
            omega: 0.03,
            phase: 0.0,
        };
        s.formation.axes = FormationAxes::Earth;
        s.formation.usv_offsets = vec![[0.0, 0.0], [-4.0, 0.0], [-8.0, 0.0], [-12.0, 0.0]];
        s.formation.min_separation_m = 2.0;
        s.changes.clear();
        s
    }

    #[test]
    fn a_flyable_mission_is_admitted_and_refusals_name_their_reason() {
        let cfg = config_of(&rig(), &scenario());
        assert_eq!(admit(&cfg, &scenario()), None);
        // A corner the legs leave no room for.
        let mut s = scenario();
        s.reference = ReferenceDef::Waypoints {
            points: vec![[0.0, 0.0], [0.5, 0.0], [0.5, 0.5]],
            speed: 1.0,
        };
        let r = admit(&config_of(&rig(), &s), &s).expect("refused");
        assert_eq!(
            (r.stage.as_str(), r.reason.as_str()),
            ("mission", "route.corner_too_tight")
        );
        // Faster than the boats' limit.
        let mut s = scenario();
        s.reference = ReferenceDef::Line {
            start: [0.0, 0.0],
            heading: 0.0,
            speed: 20.0,
        };
        let r = admit(&config_of(&rig(), &s), &s).expect("refused");
        assert_eq!(r.reason, "limits.reference.speed");
        // A change whose slots are too close.
        let mut s = scenario();
        s.changes.push(super::super::generate::Change {
            at_s: 60.0,
            shape: super::super::generate::Shape::Random,
            spacing_m: 1.0,
            usv_offsets: vec![[0.0, 0.0], [-1.0, 0.0], [-8.0, 0.0], [-12.0, 0.0]],
            largest_move_m: 3.0,
        });
        let r = admit(&config_of(&rig(), &s), &s).expect("refused");
        assert_eq!(r.stage, "change 1");
        assert!(r.reason.starts_with("limits.usv_offsets"), "{r:?}");
    }
}
