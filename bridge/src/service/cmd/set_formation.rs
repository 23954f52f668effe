//! `PUT /formation`: a new formation (offsets, altitude), applied live: the controller keeps
//! its states, the mission time and the reference continue, the offsets slew to the new ones.
//! The next preparation (a resume) takes the copter to its altitude.

use tokio::time::Instant;

use crate::model::{FormationDef, RequestError};
use crate::recorder::ControlEvent;
use crate::validate;

use super::MissionTask;

/// The request's one check: one offset per boat of the mission's own roles, every value
/// within `[api.limits]` (the route only parsed it).
fn check(task: &MissionTask, def: &FormationDef) -> Result<(), RequestError> {
    let usvs = task.flight.plan().roles.usvs.len();
    validate::formation(def, usvs, &task.cfg.api.limits)?;
    Ok(())
}

pub(super) fn apply(
    task: &mut MissionTask,
    def: FormationDef,
    now: Instant,
) -> Result<(), RequestError> {
    check(task, &def)?;
    // `Formation::set_formation` (through the control loop) checks the offsets' count again:
    // that is the law's own invariant (its states are per boat), not a check of the request,
    // and after `check` it cannot fail.
    task.flight
        .set_formation(def)
        .map_err(|e| RequestError::Invalid {
            field: "formation".into(),
            message: e.to_string(),
        })?;
    let formation = task.flight.formation().clone();
    task.record_event(now, ControlEvent::Formation { formation });
    task.publisher.publish_formation(task.flight.formation());
    Ok(())
}
