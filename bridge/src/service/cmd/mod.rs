//! The clients' requests to the mission, one command per file (as tokio's mini-redis lays
//! out its commands): each checks what it asks against the mission task's state and, if
//! that holds, applies it, with `&mut` of the [`MissionTask`]. A new request is its file and
//! its arm in [`apply`]; its errors are [`RequestError`]s, which the API maps one to one to
//! status codes (`Invalid` 422 naming the field, `Conflict` 409).
//!
//! * [`start`], [`hold`], [`resume`], [`stop`]: the state machine's operator events.
//! * [`set_mission`]: a new mission definition, while idle or stopped.
//! * [`set_formation`]: a new formation, applied smoothly in flight.

mod hold;
mod resume;
mod set_formation;
mod set_mission;
mod start;
mod stop;

use tokio::time::Instant;

use crate::mission::state::Event;
use crate::model::{MissionState, Request, RequestError};

use super::state::MissionTask;

/// Applies `request` at `now`, or says why not (and then nothing changed).
pub(super) fn apply(
    task: &mut MissionTask,
    request: Request,
    now: Instant,
) -> Result<(), RequestError> {
    match request {
        Request::Start => start::apply(task, now),
        Request::Hold => hold::apply(task, now),
        Request::Resume => resume::apply(task, now),
        Request::Stop => stop::apply(task, now),
        Request::SetMission(def) => set_mission::apply(task, def, now),
        Request::SetFormation(def) => set_formation::apply(task, def, now),
    }
}

/// A request the mission's state refuses.
fn conflict(state: MissionState, message: impl Into<String>) -> RequestError {
    RequestError::Conflict {
        state,
        message: message.into(),
    }
}

/// Whether the state machine takes `event` now, or why not (`Conflict`).
fn allowed(task: &MissionTask, event: Event) -> Result<(), RequestError> {
    task.run
        .allowed(event)
        .map_err(|why| conflict(task.run.state(), why))
}

/// A mission the controller cannot be built for.
fn invalid_mission(message: String) -> RequestError {
    RequestError::Invalid {
        field: "mission".into(),
        message,
    }
}
