//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! A library (so the end-to-end tests can run the service in-process) and a thin binary.
//!
//! Layout:
//!
//! * [`simulate`]: the offline experiment (the paper's scenario against the plant library).
//! * [`handle`]: the service's face to its clients (the HTTP API, tests): commands in as
//!   messages, state out as snapshots and a telemetry stream.
//!
//! The service modules (links, registry, mission state machine, control loop, failsafes,
//! recording, HTTP API) are listed here as they land.

pub mod handle;
pub mod simulate;
