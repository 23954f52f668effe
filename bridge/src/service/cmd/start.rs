//! `POST /mission/start`: a fresh control loop for the mission in force, then every vehicle
//! prepared (mode, arming, takeoff) before the run begins.

use tokio::time::Instant;

use crate::control::ControlLoop;
use crate::mission::plan::roles_of;
use crate::mission::state::Event;
use crate::model::RequestError;

use super::{allowed, invalid_mission, MissionTask};

pub(super) fn apply(task: &mut MissionTask, now: Instant) -> Result<(), RequestError> {
    allowed(task, Event::Start)?;
    let roles = roles_of(&task.cfg, &task.mission);
    task.control = ControlLoop::new(&task.cfg, &task.mission, &task.formation, roles)
        .map_err(|e| invalid_mission(e.to_string()))?;
    task.record_mission(now);
    task.transition(Event::Start, Some("operator start".into()), now);
    task.run.start_preparing(&task.plan, &task.registry, false);
    Ok(())
}
