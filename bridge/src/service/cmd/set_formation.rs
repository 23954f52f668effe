//! `PUT /formation`: a new formation (offsets, altitude), applied live: the controller keeps
//! its states, the mission time and the reference continue, the offsets slew to the new ones.

use std::sync::Arc;

use tokio::time::Instant;

use crate::model::{FormationDef, RequestError};
use crate::recorder::ControlEvent;
use crate::validate;

use super::MissionTask;

/// The request's one check: one offset per boat of the mission's own roles, every value
/// within `[api.limits]` (the route only parsed it).
fn check(task: &MissionTask, def: &FormationDef) -> Result<(), RequestError> {
    let usvs = task.plan.roles.usvs.len();
    validate::formation(def, usvs, &task.cfg.api.limits)?;
    Ok(())
}

pub(super) fn apply(
    task: &mut MissionTask,
    def: FormationDef,
    now: Instant,
) -> Result<(), RequestError> {
    check(task, &def)?;
    // Live: the controller keeps its states; the mission time and the reference continue.
    // `Formation::set_formation` checks the offsets' count again: that is the law's own
    // invariant (its states are per boat), not a check of the request, and after `check` it
    // cannot fail.
    task.control
        .set_formation(&def)
        .map_err(|e| RequestError::Invalid {
            field: "formation".into(),
            message: e.to_string(),
        })?;
    task.record_event(
        now,
        ControlEvent::Formation {
            formation: def.clone(),
        },
    );
    task.plan.altitude = def.altitude;
    task.formation = def.clone();
    task.publisher.formation.send_replace(Arc::new(def));
    Ok(())
}
