//! # The autopilot emulator: simulated vehicles that look like ArduPilot SITL on the wire
//!
//! Each vehicle is its own MAVLink system, like one ArduPilot SITL instance: instance i
//! (boats first, the copter last) has system id `sysid_base + i` and a TCP server on
//! `base_port + 10 i`, serving several clients at once. How closely it follows the firmware:
//! docs/plant-fidelity.md.
//!
//! In-process use (the bridge embeds it, tests drive it):
//!
//! ```no_run
//! # async fn demo() -> Result<(), sitl_plant::autopilot::PlantError> {
//! use sitl_plant::autopilot::{spawn_plant, PlantConfig};
//! let cfg = PlantConfig { base_port: 0, lockstep: true, ready_after_s: 0.5, ..Default::default() };
//! let plant = spawn_plant(cfg).await?;
//! let ports = plant.tcp_ports().to_vec(); // connect MAVLink clients here
//! plant.advance(200).await?;              // 1 s of simulated time at 200 Hz
//! plant.shutdown().await;
//! # let _ = ports; Ok(()) }
//! ```
//!
//! Layout, one concept per file (the firmware's own facts, mode numbers and names, base_mode,
//! the geodetic plane, are the `ardupilot` crate's, shared with the bridge):
//!
//! * [`config`]: [`PlantConfig`] (TOML), the world it builds.
//! * [`axes`]: world (north, east, up) <-> local NED; attitude quaternions.
//! * [`clock`]: real time x speed-up, or lock-step.
//! * [`link`]: MAVLink framing over streams and datagrams (v1 and v2 in, our version out).
//! * [`impair`]: link impairment (loss, delay and jitter, duplication, reordering,
//!   corruption, cuts) per vehicle and direction, changeable at run time.
//! * [`params`]: the emulated parameters (GUID_OPTIONS, WP_SPEED, ...).
//! * [`modes`]: which of the firmware's modes the plant implements, which take guided
//!   targets.
//! * [`braking`]: how each firmware brings its vehicle to a stop (the copter's stopping
//!   reference, the boat's stopping point).
//! * [`fence`]: the geofence library's state and checks (circle, altitude limits, breaches,
//!   pre-arm).
//! * [`kinematics`]: what the autopilot sees of its vehicle.
//! * [`outbox`]: what an autopilot wants sent, and to whom.
//! * [`command`]: COMMAND_LONG / COMMAND_INT decoding and the COMMAND_ACK.
//! * [`setpoint`]: guided and manual targets decoded like each firmware reads them, per
//!   vehicle kind ([`setpoint::rover`], [`setpoint::copter`]).
//! * [`vehicle`]: per-vehicle autopilot state machine; its [`vehicle::commands`] (command
//!   execution, pre-arm checks), [`vehicle::messages`] (SET_MODE, targets, parameters,
//!   stream requests, the ground station's heartbeat), [`vehicle::copter`] (the copter's
//!   flight phases), [`vehicle::failsafe`] (the GCS failsafe), [`vehicle::fence`] (breach
//!   responses) and [`vehicle::demand`] (what the loops run, per vehicle kind).
//! * [`guidance`]: the autopilot's inner loops (boat speed/heading, copter pos/vel/att).
//! * [`telemetry`]: streams, intervals and message construction.
//! * [`plant`]: the world plus every autopilot on one simulated clock (synchronous).
//! * [`client`]: [`PlantClient`], driving a running plant from other tasks.
//! * [`server`]: TCP/UDP endpoints and the simulation task ([`spawn_plant`]).
//! * [`connection`]: one client connection: its link view and the TCP and UDP tasks.
//! * [`control`]: the optional JSON-lines control socket (status, lock-step, faults).
//!
//! Module dependencies go one way: `server` -> {`connection`, `control`, `client`} ->
//! `plant` -> {`vehicle`, `telemetry`, `guidance`} -> the decoders and facts below them.

pub mod axes;
pub mod braking;
pub mod client;
pub mod clock;
pub mod command;
pub mod config;
pub mod connection;
pub mod control;
pub mod fence;
pub mod guidance;
pub mod impair;
pub mod kinematics;
pub mod link;
pub mod modes;
pub mod outbox;
pub mod params;
pub mod plant;
pub mod server;
pub mod setpoint;
pub mod telemetry;
pub mod vehicle;

pub use ardupilot::VehicleKind;
pub use config::{InstanceSigning, LocalOrigin, PlantConfig, ThrottleStick};
pub use plant::{Plant, VehicleStatus};
pub use server::{spawn_plant, PlantClient, PlantError, PlantHandle};
