//! # sitl-plant: simulated USVs and UAV
//!
//! The vehicle dynamics of the formation (the paper's USV and UAV models, with the current and disturbances of docs/results.md),
//! their disturbances and injectable faults, integrated by RK4; deterministic given a seed.
//!
//! Layout, one concept per file:
//!
//! * [`rk4`]: the classical RK4 step over a fixed-size state vector.
//! * [`environment`]: ocean current, USV force disturbance and waves, UAV wind (constant +
//!   sinusoids), and faults with onset times.
//! * [`usv`]: the USV 3-DOF model (kinematics with current, eq 6 dynamics), one simulated boat.
//! * [`uav`]: the UAV point mass (eq 10 with rho and c faults), force or attitude input with a
//!   first-order attitude lag, ground contact.
//! * [`rotors`]: how the UAV's rotors apply the faulted force (the bias only while the
//!   motors run, a rotor's net thrust within [0, its maximum]).
//! * [`world`]: N USVs + an optional UAV on one clock; measurements for the controller and the
//!   `controller::experiment::FormationPlant` implementation.
//! * [`loop_world`]: a world owned by one offline closed loop, which evaluates the environment
//!   and the headings' sin_cos once per step for the measurement and the next step.
//! * [`scenario`]: the paper's experiment, its initial-error variant, and an N-boat fleet.
//!
//! Frames: x north, y east, yaw from north to east; the UAV's vertical axis is altitude up.

pub mod autopilot;
pub mod environment;
pub mod loop_world;
pub mod rk4;
pub mod rotors;
pub mod scenario;
pub mod uav;
pub mod usv;
pub mod world;

pub use environment::{
    Environment, EnvironmentConfig, Fault, Signal2, Signal3, Sinusoid, WaveSpec,
};
pub use loop_world::LoopWorld;
pub use scenario::{FleetLayout, FleetScenario, PaperScenario};
pub use uav::{UavFaults, UavInput, UavParams, UavSim, UavState};
pub use usv::{UsvFaults, UsvParams, UsvSim, UsvState};
pub use world::{PlantError, World};
