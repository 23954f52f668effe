//! # controller: the formation's control laws
//!
//! The laws of *Fixed-time prescribed performance formation control of heterogeneous UAV-USV
//! systems under actuator faults* (Liang, Zhou, Wang, Yang), with the repairs of its errors and
//! the improvements that docs/control.md states and docs/results.md measures. Pure and deterministic: no I/O, no clock, no async.
//! Every law is a struct with an explicit `step`; every state is serialisable for replay.
//!
//! Layout, one concept per file:
//!
//! * [`angle`]: angle wrapping to (-pi, pi] (one copy for every crate).
//! * [`sig`]: sig^a(x) = |x|^a sgn(x) and its (regularised) time derivative.
//! * [`reference`]: the leader's reference trajectory eta_r(t) and the heading reference.
//! * [`route`]: waypoints made into a reference a boat can fly (arcs at the corners, a
//!   bounded speed profile), or the reason they cannot be.
//! * [`config`]: every parameter, paper values as defaults, and the two profiles.
//! * [`types`], [`status`]: measurements in, commands out, internal signals for logging.
//! * [`usv`]: the USV loops (position, velocity, yaw) and their observers; the look-ahead
//!   position loop for a boat that takes speed and turn rate (`usv::lookahead`).
//! * [`uav`]: funnel, evolution path, log transform, command filter, adaptive laws, the
//!   PPC law (Cases 1 and 2), the sliding-mode comparison (Case 3), and the
//!   force-to-attitude inversion of eq 12.
//! * [`transition`]: a formation change planned so that no two boats come closer than the
//!   minimum separation.
//! * [`formation`]: one controller for the whole formation (N USVs + the UAV).
//! * [`experiment`]: the offline closed loop against a plant trait.
//! * [`metrics`]: the experiment's figures of merit, accumulated online.
//! * [`record`]: one row of the per-step state (columns, CSV line) for the experiment's and the
//!   service's tables.

pub mod angle;
pub mod config;
pub mod experiment;
pub mod formation;
pub mod metrics;
pub mod record;
pub mod reference;
pub mod route;
pub mod sig;
pub mod status;
pub mod transition;
pub mod types;
pub mod uav;
pub mod usv;

pub use config::{FormationConfig, Profile, UavCase};
pub use formation::Formation;
