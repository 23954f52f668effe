//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! A library (so the end-to-end tests can run the service in-process) and a thin binary.
//!
//! Layout, one concept per module (the data flow is in docs/architecture.md; no module
//! imports another that imports it back: `scripts/module-cycles.py bridge/src`):
//!
//! * [`link`]: our MAVLink link type over tokio sockets (tcpout/tcpin/udpin/udpout/serial
//!   URLs), frame codec (v1 + v2, malformed input skipped and counted).
//! * [`registry`]: vehicles by system id, latest telemetry, link health.
//! * [`vehicle_time`]: a vehicle's clock on ours; samples predicted to the control tick.
//! * [`timesync`]: a link's round trip and lead from MAVLink TIMESYNC.
//! * [`geo`]: NED <-> altitude up; the geodetic mission plane (the `ardupilot` crate's).
//! * [`firmware`]: the autopilots' modes and parameter bits (the `ardupilot` crate's, for
//!   the bridge's vehicle kinds).
//! * [`mavmsg`]: the GCS's messages (heartbeat, commands, stream requests, parameters).
//! * [`streams`]: stream negotiation (rates asked, refused, accepted, measured), per vehicle
//!   and for the fleet.
//! * [`adapters`]: a controller command -> the MAVLink setpoint that carries it.
//! * [`profile`]: the actuation profiles, one type per vehicle kind (mode, command, neutral
//!   command, telemetry).
//! * [`mission`]: the state machine, the plan (roles; prepare, hold, stop steps), the
//!   preparation steps, the watch and the run, all sans-IO.
//! * [`failsafe`]: link loss (lost, back) and stale samples (the control pause).
//! * [`recorder`]: the recording task: .tlog of every frame in and out, controller CSV, the
//!   control log.
//! * [`config`], [`validate`]: TOML configuration; one set of checks and bounds for requests
//!   and configuration.
//! * [`sim`]: the built-in plant's `/sim` requests (faults, disturbances, link impairment),
//!   checked once against the configured fleet and applied to the plant (feature `plant`)
//!   beside the mission task, never through it.
//! * [`service`]: the mission task and its parts (clock, links, control loop, publisher),
//!   which yields the [`handle`].
//! * [`handle`]: the service's face to its clients (the HTTP API, tests).
//! * [`api`]: the HTTP/WebSocket API and the dashboard.
//! * [`replay`]: a recorded mission through the control loop again (`bridge replay`, feature
//!   `plant`).
//! * [`bench`]: the control path measured end to end against the plant (`bridge bench`,
//!   feature `plant`), through the production path: its probe implements the service's
//!   measurement hooks (`service::hooks`, `link::WriteHook`).
//!
//! Feature `plant` (default): the built-in plant (`sitl-plant`) for the embedded default and
//! `/sim`, and the `experiment` crate for `bridge simulate` and the replay's plots.
//! `cargo build -p bridge --no-default-features` builds the service for real vehicles only.
//! `examples/rover_velocity_modes.rs`: the boats' `velocity` modes through the plant's
//! autopilot double, without sockets.

pub mod adapters;
pub mod api;
#[cfg(feature = "plant")]
pub mod bench;
pub mod config;
pub mod control;
pub mod failsafe;
pub mod firmware;
pub mod geo;
pub mod link;
pub mod mavmsg;
pub mod mission;
pub mod model;
pub mod profile;
pub mod recorder;
pub mod registry;
#[cfg(feature = "plant")]
pub mod replay;
pub mod service;
pub mod sim;
pub mod streams;
pub mod timesync;
pub mod validate;
pub mod vehicle_time;
