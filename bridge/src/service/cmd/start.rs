//! `POST /mission/start`: a fresh control loop for the mission in force, then every vehicle
//! prepared (mode, arming, takeoff to the formation's altitude) before the run begins.

use tokio::time::Instant;

use crate::mission::state::Event;
use crate::model::RequestError;

use super::{allowed, invalid_mission, MissionTask};

pub(super) fn apply(task: &mut MissionTask, now: Instant) -> Result<(), RequestError> {
    allowed(task, Event::Start)?;
    task.flight
        .restart(&task.cfg)
        .map_err(|e| invalid_mission(e.to_string()))?;
    task.record_mission(now);
    task.transition(Event::Start, Some("operator start".into()), now);
    let (flight, registry) = (&task.flight, &task.registry);
    task.run
        .start_preparing(flight.plan(), registry, false, flight.takeoff_altitude());
    Ok(())
}
