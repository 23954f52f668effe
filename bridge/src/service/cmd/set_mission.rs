//! `PUT /mission`: a new mission definition (reference, profiles, rates), taken only while
//! idle or stopped; its control loop and plan are built at once, so a mission the controller
//! cannot fly is refused before anything changes.

use tokio::time::Instant;

use crate::model::{MissionDef, MissionState, RequestError};
use crate::validate;

use super::{conflict, invalid_mission, MissionTask};

/// The request's one check: its values within `[api.limits]` (the route only parsed it), and
/// a state that takes a new mission.
fn check(task: &MissionTask, def: &MissionDef) -> Result<(), RequestError> {
    validate::mission(def, &task.cfg.api.limits)?;
    if !matches!(task.run.state(), MissionState::Idle | MissionState::Stopped) {
        return Err(conflict(
            task.run.state(),
            "the mission can only be changed when idle or stopped",
        ));
    }
    Ok(())
}

pub(super) fn apply(
    task: &mut MissionTask,
    def: MissionDef,
    now: Instant,
) -> Result<(), RequestError> {
    check(task, &def)?;
    task.flight
        .set_mission(&task.cfg, def)
        .map_err(|e| invalid_mission(e.to_string()))?;
    task.record_mission(now);
    task.publisher.publish_mission(task.flight.mission());
    Ok(())
}
