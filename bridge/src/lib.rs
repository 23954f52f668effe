//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! A library (so the end-to-end tests can run the service in-process) and a thin binary.
//!
//! Layout, one concept per module (data flow as in docs/design.md):
//!
//! * [`link`]: our MAVLink link type over tokio sockets (tcpout/tcpin/udpin/udpout/serial
//!   URLs), frame codec (v1 + v2, malformed input skipped and counted).
//! * [`registry`]: vehicles by system id, latest telemetry, link health.
//! * [`frames`]: NED <-> altitude up, geodetic -> mission frame.
//! * [`firmware`]: the autopilots' modes (on the dialect's enums) and parameter bits.
//! * [`mavmsg`]: the GCS's messages (heartbeat, commands, stream requests, parameters).
//! * [`streams`]: stream negotiation (rates asked, refused, accepted, measured).
//! * [`adapters`]: the actuation profiles (controller command -> MAVLink setpoint).
//! * [`mission`]: the state machine and the per-vehicle preparation steps.
//! * [`failsafe`]: link loss -> lost -> hold (a stale sample pauses the control tick:
//!   `service::control`).
//! * [`recorder`]: .tlog of every frame in and out, controller CSV.
//! * [`config`], [`validate`]: TOML configuration, request checks.
//! * [`sim`]: the built-in plant's fault and disturbance requests.
//! * [`service`]: the mission task that ties it together and yields the [`handle`].
//! * [`handle`]: the service's face to its clients (the HTTP API, tests).
//! * [`api`]: the HTTP/WebSocket API and the dashboard.
//! * [`replay`]: a recorded mission through the control loop again (`bridge replay`).
//!
//! The offline experiment (`bridge simulate`) is the `experiment` crate, embedded by the
//! binary with the `plant` feature (default). `examples/rover_velocity_modes.rs`: the boats'
//! `velocity` modes through the plant's autopilot double, without sockets.

pub mod adapters;
pub mod api;
pub mod config;
pub mod failsafe;
pub mod firmware;
pub mod frames;
pub mod handle;
pub mod link;
pub mod mavmsg;
pub mod mission;
pub mod profile;
pub mod recorder;
pub mod registry;
#[cfg(feature = "plant")]
pub mod replay;
pub mod service;
#[cfg(feature = "plant")]
pub mod sim;
pub mod streams;
pub mod validate;
