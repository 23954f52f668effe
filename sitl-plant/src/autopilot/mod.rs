//! # The autopilot emulator: simulated vehicles that look like ArduPilot SITL on the wire
//!
//! Each vehicle is its own MAVLink system, like one ArduPilot SITL instance: instance i
//! (boats first, the copter last) has system id `sysid_base + i` and a TCP server on
//! `base_port + 10 i`, serving several clients at once. See `architecture.md`, "The built-in
//! plant as an autopilot double".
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
//! Layout, one concept per file:
//!
//! * [`config`]: [`PlantConfig`] (TOML), the world it builds.
//! * [`frame`]: world (north, east, up) <-> NED local frames and global positions.
//! * [`clock`]: real time x speed-up, or lock-step.
//! * [`link`]: MAVLink framing over streams and datagrams (v1 and v2 in, our version out).
//! * [`params`]: the emulated parameters (GUID_OPTIONS, WP_SPEED, ...).
//! * [`vehicle`]: per-vehicle autopilot state machine: modes, arming, commands, targets.
//! * [`guidance`]: the autopilot's inner loops (boat speed/heading, copter pos/vel/att).
//! * [`telemetry`]: streams, intervals and message construction.
//! * [`plant`]: the world plus every autopilot on one simulated clock (synchronous).
//! * [`server`]: TCP/UDP endpoints and the simulation task ([`spawn_plant`]).
//! * [`control`]: the optional JSON-lines control socket (status, lock-step, faults).

pub mod clock;
pub mod config;
pub mod control;
pub mod frame;
pub mod guidance;
pub mod link;
pub mod params;
pub mod plant;
pub mod server;
pub mod telemetry;
pub mod vehicle;

pub use config::{LocalOrigin, PlantConfig};
pub use plant::{Plant, VehicleStatus};
pub use server::{spawn_plant, PlantClient, PlantError, PlantHandle};
pub use vehicle::{copter_mode, rover_mode, VehicleKind};
