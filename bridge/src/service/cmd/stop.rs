//! `POST /mission/stop`: every armed vehicle to its safe state (`[stop]`); accepted in every
//! state.

use tokio::time::Instant;

use crate::mission::state::Event;
use crate::model::RequestError;

use super::{allowed, MissionTask};

pub(super) fn apply(task: &mut MissionTask, now: Instant) -> Result<(), RequestError> {
    allowed(task, Event::Stop)?;
    task.transition(Event::Stop, Some("operator stop".into()), now);
    Ok(())
}
