//! USV laws (stub being replaced).
use serde::{Deserialize, Serialize};
use crate::config::FormationConfig;
use crate::reference::{HeadingSample, ReferenceSample};
use crate::status::UsvStatus;
use crate::types::{UsvCommand, UsvMeasurement};

/// Desired point p_di with its derivatives, and the heading reference.
#[derive(Debug, Clone, Copy)]
pub struct UsvTarget {
    pub point: ReferenceSample,
    pub heading: HeadingSample,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UsvController {}
impl UsvController {
    pub fn new(_c: &FormationConfig) -> Self { Self {} }
    pub fn step(&mut self, _dt: f64, _m: &UsvMeasurement, _t: &UsvTarget, _out: &mut UsvCommand, _st: &mut UsvStatus) {}
}
