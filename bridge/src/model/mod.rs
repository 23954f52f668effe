//! The model the service and its clients share: the mission and formation definitions, the
//! status, the fault report, the telemetry, the alarms' events, the built-in plant's
//! requests, and the requests with their errors. Every type here is serialisable: the API
//! returns them as JSON as they are (the broker publishes them so), and the OpenAPI document
//! describes them (`api::openapi`).
//!
//! Positions are in the mission plane, local NED around the mission origin (x north, y east,
//! z down) except where a field says `altitude` (up, m).

mod events;
mod mission;
mod request;
mod sim;
mod status;
mod telemetry;

pub use events::*;
pub use mission::*;
pub use request::*;
pub use sim::*;
pub use status::*;
pub use telemetry::*;
