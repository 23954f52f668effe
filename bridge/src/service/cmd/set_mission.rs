//! `PUT /mission`: a new mission definition (reference, profiles, rates), taken only while
//! idle or stopped; its control loop and plan are built at once, so a mission the controller
//! cannot fly is refused before anything changes.

use std::sync::Arc;

use tokio::time::Instant;

use crate::control::ControlLoop;
use crate::mission::plan::{roles_of, Plan};
use crate::model::{MissionDef, MissionState, RequestError};
use crate::validate;

use super::{conflict, invalid_mission, MissionTask};

/// Its values within `[api.limits]`, and a state that takes a new mission.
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
    let roles = roles_of(&task.cfg, &def);
    task.control = ControlLoop::new(&task.cfg, &def, &task.formation, roles.clone())
        .map_err(|e| invalid_mission(e.to_string()))?;
    task.plan = Plan::of(&task.cfg, &def, &task.formation, roles);
    task.mission = def.clone();
    task.record_mission(now);
    task.publisher.mission.send_replace(Arc::new(def));
    Ok(())
}
