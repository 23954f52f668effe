//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! A library (so the end-to-end tests can run the service in-process) and a thin binary.
//!
//! Layout, one concept per module (the same as docs/architecture.md, "The bridge's
//! modules", which also gives the data flow; no module imports another that imports it
//! back: `scripts/module-cycles.py bridge/src`):
//!
//! * [`clock`]: the one clock (whole microseconds on tokio's clock, or a replay's recorded
//!   times) and the control tick's schedule ([`clock::ticker`]).
//! * [`link`]: our MAVLink link type over tokio sockets (tcpout/tcpin/udpin/udpout/serial
//!   URLs), frame codec (v1 + v2, malformed input skipped and counted); what a written frame
//!   reports to an observer (`link::WriteHook`).
//! * [`registry`]: vehicles by system id, latest telemetry, link health.
//! * [`vehicle_time`]: a vehicle's clock on ours; samples predicted to the control tick.
//! * [`timesync`]: a link's round trip and lead from MAVLink TIMESYNC.
//! * [`geo`]: NED <-> altitude up; the geodetic mission plane (the `ardupilot` crate's).
//! * [`firmware`]: the autopilots' modes and parameter bits (the `ardupilot` crate's, for
//!   the bridge's vehicle kinds).
//! * [`mavmsg`]: the GCS's messages (heartbeat, commands, stream requests, parameters) and
//!   what a pass-through GCS may send.
//! * [`streams`]: stream negotiation (rates asked, refused, accepted, measured), per vehicle
//!   and for the fleet.
//! * [`adapters`]: a controller command -> the MAVLink setpoint that carries it.
//! * [`profile`]: the actuation profiles, one type per vehicle kind (mode, command, neutral
//!   command, telemetry).
//! * [`mission`]: the state machine, the plan (roles; prepare, hold, stop steps), the
//!   preparation steps, the watch, the flight envelope and the geofence's escalation, and
//!   the run, all sans-IO.
//! * [`control`]: the control loop, sans-IO (the Smith predictor, the model's miss, the set-up
//!   from the configuration), which the service and the replay both run.
//! * [`failsafe`]: link loss (lost, back) and stale samples (the control pause).
//! * [`recorder`]: the recording task: .tlog of every frame in and out, controller CSV, the
//!   control log.
//! * [`config`]: the TOML configuration by section, data only.
//! * [`validate`]: one set of checks and bounds for requests and configuration; the
//!   configuration's loading.
//! * [`model`]: what the service and its clients share (mission, formation, status, faults,
//!   telemetry, the plant's requests, requests and their errors).
//! * [`sim`]: the built-in plant's `/sim` requests (faults, disturbances, link impairment),
//!   checked once against the configured fleet and applied to the plant (feature `plant`)
//!   beside the mission task, never through it.
//! * [`service`]: the mission task: its state and parts (links, the mission in force,
//!   publisher, pass-through policy), its router, control tick, timers and one command per
//!   request; the clients' handle ([`service::BridgeHandle`]) and the measurement hooks.
//! * [`metrics`]: the service's counters and histograms (atomics) and the Prometheus
//!   Registry that samples them and the published status (`GET /api/v1/metrics`).
//! * [`api`]: the HTTP/WebSocket API (routes that only parse), health and readiness, and the
//!   dashboard.
//! * [`replay`]: a recorded mission through the control loop again (`bridge replay`, feature
//!   `plant`).
//! * [`scenario`]: the formation's field envelope as distributions (`bridge scenarios`,
//!   feature `plant`): seeded missions (references, axes, formations, speeds, changes,
//!   losses) judged by the bridge's own checks and flown by its own control loop, registry
//!   and failsafes against the plant's autopilot double, lock-step, without sockets.
//! * [`broker`](mod@broker): the bridge on a Zenoh router (`[broker]`, feature `broker`):
//!   publications, signed commands, liveliness, from tasks of its own beside the mission
//!   task; `bridge router`.
//! * [`fleet`](mod@fleet): `bridge fleet`, one view of every formation on a router, with its
//!   dashboard and signed Start / Stop (feature `broker`).
//! * [`bench`](mod@bench): the control path measured end to end against the plant (`bridge bench`,
//!   feature `plant`), through the production path: its probe implements the service's
//!   measurement hooks (`service::hooks`, `link::WriteHook`); no other module imports it.
//!
//! Feature `plant` (default): the built-in plant (`sitl-plant`) for the embedded default and
//! `/sim`, and the `experiment` crate for `bridge simulate` and the replay's plots. Feature
//! `broker` (default): Zenoh, for `[broker]`, `bridge fleet` and `bridge router`.
//! `cargo build -p bridge --no-default-features` builds the service for real vehicles only.
//! `examples/rover_velocity_modes.rs`: the boats' `velocity` modes through the plant's
//! autopilot double, without sockets.

pub mod adapters;
pub mod api;
#[cfg(feature = "plant")]
pub mod bench;
#[cfg(feature = "broker")]
pub mod broker;
pub mod clock;
pub mod config;
pub mod control;
pub mod failsafe;
pub mod firmware;
#[cfg(feature = "broker")]
pub mod fleet;
pub mod geo;
pub mod link;
pub mod mavmsg;
pub mod metrics;
pub mod mission;
pub mod model;
pub mod profile;
pub mod recorder;
pub mod registry;
#[cfg(feature = "plant")]
pub mod replay;
#[cfg(feature = "plant")]
pub mod scenario;
pub mod service;
pub mod sim;
pub mod streams;
pub mod timesync;
pub mod validate;
pub mod vehicle_time;
