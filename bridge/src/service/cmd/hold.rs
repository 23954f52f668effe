//! `POST /mission/hold`: every vehicle to its hold mode (boats hold position, the copter
//! loiters); a hold while holding changes nothing.

use tokio::time::Instant;

use crate::mission::state::Event;
use crate::model::{MissionState, RequestError};

use super::{allowed, MissionTask};

pub(super) fn apply(task: &mut MissionTask, now: Instant) -> Result<(), RequestError> {
    allowed(task, Event::Hold)?;
    if task.run.state() != MissionState::Holding {
        task.transition(Event::Hold, Some("operator hold".into()), now);
    }
    Ok(())
}
