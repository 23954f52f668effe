//! `PUT /formation`: a new formation (offsets, altitude), applied live: the controller keeps
//! its states, the mission time and the reference continue, the offsets slew to the new ones.
//! The next preparation (a resume) takes the copter to its altitude.

use tokio::time::Instant;

use crate::model::{FormationDef, MissionState, RequestError};
use crate::recorder::ControlEvent;
use crate::validate;

use super::MissionTask;

/// The request's one check: one offset per boat of the mission's own roles, every value
/// within `[api.limits]` (the route only parsed it).
fn check(task: &MissionTask, def: &FormationDef) -> Result<(), RequestError> {
    let usvs = task.flight.plan().roles.usvs.len();
    validate::formation(def, usvs, &task.cfg.api.limits)?;
    // The offsets' axes say what they mean: changing them under a moving formation would
    // throw every slot across the water.
    let state = task.run.state();
    let flying = !matches!(state, MissionState::Idle | MissionState::Stopped);
    if flying && def.axes != task.flight.formation().axes {
        return Err(RequestError::Conflict {
            state,
            message: "the offsets' axes can only be changed when idle or stopped".into(),
        });
    }
    Ok(())
}

pub(super) fn apply(
    task: &mut MissionTask,
    def: FormationDef,
    now: Instant,
) -> Result<(), RequestError> {
    check(task, &def)?;
    // `Formation::set_formation` (through the control loop) checks the offsets' count again:
    // that is the law's own invariant (its states are per boat), not a check of the request.
    // It also plans the transition (no way keeping the boats apart: refused, naming the
    // pair) and checks the formation against the route's turns (`controller::route`).
    task.flight
        .set_formation(def)
        .map_err(|e| RequestError::Invalid {
            field: "usv_offsets".into(),
            message: e.to_string(),
        })?;
    let formation = task.flight.formation().clone();
    task.record_event(now, ControlEvent::Formation { formation });
    task.publisher.publish_formation(task.flight.formation());
    Ok(())
}
