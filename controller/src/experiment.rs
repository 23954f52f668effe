//! The closed loop of an offline experiment: a plant, the formation controller sampled at every
//! integration step (zero-order hold), and an observer of each step's sample.
//!
//! The plant is a trait so that this crate stays free of vehicle dynamics; `sitl-plant`
//! implements it. The loop allocates nothing per step.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::formation::Formation;
use crate::status::FormationStatus;
use crate::types::{FormationCommand, FormationMeasurement};

/// The true values the plant applies, for plots against the estimates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PlantTruth {
    /// UAV actuator efficiency rho per axis.
    pub uav_rho: Vector3<f64>,
    /// UAV actuator bias c per axis (N).
    pub uav_bias: Vector3<f64>,
}

/// A simulated formation that the experiment loop can drive.
pub trait FormationPlant {
    /// Number of USVs the plant simulates.
    fn usv_count(&self) -> usize;
    /// Writes the current measurement (time included) into `out`, reusing its storage.
    fn measure(&self, out: &mut FormationMeasurement);
    /// Holds `cmd` for `dt` seconds and integrates the dynamics.
    fn step(&mut self, dt: f64, cmd: &FormationCommand);
    /// The faults the plant currently applies.
    fn truth(&self) -> PlantTruth;
}

/// One step of an experiment as seen by an observer.
pub struct Sample<'a> {
    pub measurement: &'a FormationMeasurement,
    pub command: &'a FormationCommand,
    pub status: &'a FormationStatus,
    pub truth: PlantTruth,
}

/// Runs `steps` control steps of `dt`: measure, control, hold the command for `dt`.
/// `observe` sees every step's sample, before the plant moves.
pub fn run<P: FormationPlant, F: FnMut(&Sample<'_>)>(
    plant: &mut P,
    formation: &mut Formation,
    dt: f64,
    steps: usize,
    mut observe: F,
) {
    let n = plant.usv_count();
    let mut measurement = FormationMeasurement {
        t: 0.0,
        usvs: vec![Default::default(); n],
        uav: Default::default(),
    };
    let mut command = FormationCommand {
        usvs: vec![Default::default(); n],
        uav: Default::default(),
    };
    for _ in 0..steps {
        plant.measure(&mut measurement);
        formation.step(dt, &measurement, &mut command);
        observe(&Sample {
            measurement: &measurement,
            command: &command,
            status: formation.status(),
            truth: plant.truth(),
        });
        plant.step(dt, &command);
    }
}
