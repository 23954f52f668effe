//! `POST /mission/resume`: a held mission prepared again (the copter to the altitude of the
//! formation in force) and resumed, once no vehicle is lost any more.

use tokio::time::Instant;

use crate::mission::state::Event;
use crate::model::RequestError;

use super::{allowed, conflict, MissionTask};

/// Resuming needs every vehicle back.
fn check(task: &MissionTask) -> Result<(), RequestError> {
    allowed(task, Event::Resume)?;
    match task.registry.vehicles.iter().find(|v| v.lost) {
        Some(v) => Err(conflict(
            task.run.state(),
            format!("vehicle {} is still lost", v.sysid),
        )),
        None => Ok(()),
    }
}

pub(super) fn apply(task: &mut MissionTask, now: Instant) -> Result<(), RequestError> {
    check(task)?;
    task.transition(Event::Resume, Some("operator resume".into()), now);
    let (flight, registry) = (&task.flight, &task.registry);
    task.run
        .start_preparing(flight.plan(), registry, true, flight.takeoff_altitude());
    Ok(())
}
