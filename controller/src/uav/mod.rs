//! UAV laws (stub being replaced).
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use crate::config::FormationConfig;
use crate::status::UavStatus;
use crate::types::{UavCommand, UavMeasurement};

/// The UAV's target [p_c + Delta; H_d] with its derivatives.
#[derive(Debug, Clone, Copy)]
pub struct UavTarget {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UavController {}
impl UavController {
    pub fn new(_c: &FormationConfig) -> Self { Self {} }
    pub fn restart(&mut self) {}
    pub fn step(&mut self, _dt: f64, _t: f64, _m: &UavMeasurement, _tg: &UavTarget, _out: &mut UavCommand, _st: &mut UavStatus) {}
}
