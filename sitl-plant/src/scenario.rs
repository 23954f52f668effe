//! Ready-made worlds: the paper's experiment (docs/control.md), its variant with a
//! prescribed initial error (claim 2, fixed time), and an N-boat fleet for the MAVLink plant.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::environment::{Environment, EnvironmentConfig};
use crate::uav::{UavFaults, UavParams, UavSim, UavState};
use crate::usv::{UsvParams, UsvSim, UsvState};
use crate::world::World;

/// The paper's step (s).
pub const PAPER_DT_S: f64 = 0.005;
/// The paper's run length (s).
pub const PAPER_DURATION_S: f64 = 30.0;
/// The paper's USV starting poses eta = [x, y, psi], leader first.
pub const PAPER_USV_STARTS: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0],
    [0.0, 2.0, 0.0],
    [2.0, 2.0, 0.0],
];
/// The paper's formation offsets Delta_i, leader first.
pub const PAPER_OFFSETS: [[f64; 2]; 4] = [[0.0, 0.0], [1.5, 0.0], [-1.5, 0.0], [0.0, 1.0]];
/// The leader's initial surge speed (m/s).
pub const PAPER_LEADER_SURGE: f64 = 0.5;
/// eta_r(0) of the paper's reference eta_r = 5 [cos 0.1t, sin 0.1t].
pub const PAPER_REFERENCE_AT_0: [f64; 2] = [5.0, 0.0];
/// UAV start position [north, east, altitude] (m).
pub const PAPER_UAV_START_P: [f64; 3] = [2.0, 2.0, 5.0];
/// UAV start velocity [vn, ve, climb] (m/s).
pub const PAPER_UAV_START_V: [f64; 3] = [0.0, 0.0, -0.5];

/// Unit vector of `v`, or +x when `v` is zero.
fn unit_or_x(v: Vector2<f64>) -> Vector2<f64> {
    let n = v.norm();
    if n > 0.0 {
        v / n
    } else {
        Vector2::x()
    }
}

/// Start positions with every USV exactly `e` metres from its desired point, along the direction
/// of its paper initial error (`--initial-error E`).
///
/// * Leader (index 0): desired = `reference0`; placed at reference0 + e unit(start_0 -
///   reference0).
/// * Follower i: desired = placed leader + Delta_i; paper error e_i(0) = start_i - (start_0 +
///   Delta_i); placed at desired + e unit(e_i(0)).
///
/// A zero paper error gives direction +x. The result has min(starts, offsets) entries.
pub fn initial_error_starts(
    e: f64,
    paper_starts: &[Vector2<f64>],
    offsets: &[Vector2<f64>],
    reference0: Vector2<f64>,
) -> Vec<Vector2<f64>> {
    let n = paper_starts.len().min(offsets.len());
    let Some(&leader_start) = paper_starts.first() else {
        return Vec::new();
    };
    if n == 0 {
        return Vec::new();
    }
    let leader = reference0 + unit_or_x(leader_start - reference0) * e;
    let mut out = Vec::with_capacity(n);
    out.push(leader);
    for i in 1..n {
        let paper_error = paper_starts[i] - (leader_start + offsets[i]);
        out.push(leader + offsets[i] + unit_or_x(paper_error) * e);
    }
    out
}

/// The paper's experiment as data: every value can be changed before [`PaperScenario::build`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PaperScenario {
    /// Seed of the random wave phases.
    pub seed: u64,
    pub env: EnvironmentConfig,
    pub usv: UsvParams,
    /// Starting poses eta = [x, y, psi], leader first.
    pub usv_starts: Vec<Vector3<f64>>,
    /// Leader's initial surge (m/s); followers start at rest.
    pub leader_surge: f64,
    /// Offsets Delta_i, leader first (used by the initial-error placement only).
    pub offsets: Vec<Vector2<f64>>,
    /// eta_r(0) (used by the initial-error placement only).
    pub reference0: Vector2<f64>,
    /// When set, the USVs start this many metres from their desired points
    /// ([`initial_error_starts`]); headings stay as in `usv_starts`.
    pub initial_error_m: Option<f64>,
    /// `None` for a USV-only run.
    pub uav: Option<UavParams>,
    pub uav_start_p: Vector3<f64>,
    pub uav_start_v: Vector3<f64>,
    pub uav_faults: UavFaults,
}

impl Default for PaperScenario {
    fn default() -> Self {
        Self::paper(0)
    }
}

impl PaperScenario {
    /// The paper's experiment: 4 USVs at eta = `[0, 0, 0]`, `[1, 1, 0]`, `[0, 2, 0]`,
    /// `[2, 2, 0]`, leader surge 0.5 m/s, M = diag(20, 15, 5), D = diag(2, 1.5, 0.8),
    /// V_c = (0.1, -0.05), delta(t) of docs/control.md, no waves; the UAV airborne at p = (2, 2, 5),
    /// v = (0, 0, -0.5), rho = 0.9, c = 0.05 per axis from t = 0, d_w = (0.05, -0.05, -0.05).
    pub fn paper(seed: u64) -> Self {
        Self {
            seed,
            env: EnvironmentConfig::paper(),
            usv: UsvParams::paper(),
            usv_starts: PAPER_USV_STARTS.iter().map(|s| Vector3::from(*s)).collect(),
            leader_surge: PAPER_LEADER_SURGE,
            offsets: PAPER_OFFSETS.iter().map(|o| Vector2::from(*o)).collect(),
            reference0: Vector2::from(PAPER_REFERENCE_AT_0),
            initial_error_m: None,
            uav: Some(UavParams::paper()),
            uav_start_p: Vector3::from(PAPER_UAV_START_P),
            uav_start_v: Vector3::from(PAPER_UAV_START_V),
            uav_faults: UavFaults::paper(),
        }
    }

    /// The paper's experiment with every USV `e` metres from its desired point.
    pub fn with_initial_error(seed: u64, e: f64) -> Self {
        Self {
            initial_error_m: Some(e),
            ..Self::paper(seed)
        }
    }

    /// The USV starting poses actually used (after the initial-error placement, if any).
    pub fn starts(&self) -> Vec<Vector3<f64>> {
        match self.initial_error_m {
            None => self.usv_starts.clone(),
            Some(e) => {
                let planar: Vec<Vector2<f64>> = self.usv_starts.iter().map(|s| s.xy()).collect();
                initial_error_starts(e, &planar, &self.offsets, self.reference0)
                    .into_iter()
                    .zip(&self.usv_starts)
                    .map(|(p, s)| Vector3::new(p.x, p.y, s.z))
                    .collect()
            }
        }
    }

    /// Builds the world at t = 0.
    pub fn build(&self) -> World {
        let usvs = self
            .starts()
            .into_iter()
            .enumerate()
            .map(|(i, eta)| {
                let surge = if i == 0 { self.leader_surge } else { 0.0 };
                UsvSim::new(self.usv, UsvState::new(eta, Vector3::new(surge, 0.0, 0.0)))
            })
            .collect();
        let uav = self.uav.map(|params| {
            let mut sim = UavSim::new(params, UavState::new(self.uav_start_p, self.uav_start_v));
            sim.faults = self.uav_faults;
            sim
        });
        World::new(usvs, uav, Environment::new(&self.env, self.seed))
    }
}

/// How a fleet's boats are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FleetLayout {
    /// One line towards east: boat k at origin + [0, k spacing].
    Line,
    /// Rows of `columns` boats: boat k at origin + [(k / columns) spacing, (k % columns) spacing].
    Grid { columns: usize },
}

/// N boats at rest and optionally a copter on the ground: the MAVLink plant's world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetScenario {
    pub seed: u64,
    pub usv_count: usize,
    pub layout: FleetLayout,
    /// Distance between neighbouring boats (m).
    pub spacing_m: f64,
    /// Position of boat 0 (north, east), m.
    pub origin: Vector2<f64>,
    /// Initial heading of every boat (rad).
    pub heading_rad: f64,
    pub usv: UsvParams,
    /// `None` for boats only.
    pub uav: Option<UavParams>,
    /// The copter's home (north, east), m; it starts on the ground there (altitude 0).
    pub uav_home: Vector2<f64>,
    pub uav_faults: UavFaults,
    pub env: EnvironmentConfig,
}

impl Default for FleetScenario {
    /// Four boats on a line 2 m apart, a copter on its pad 5 m south of boat 0, calm water,
    /// no faults.
    fn default() -> Self {
        let mut uav = UavParams::paper();
        uav.ground = true;
        Self {
            seed: 0,
            usv_count: 4,
            layout: FleetLayout::Line,
            spacing_m: 2.0,
            origin: Vector2::zeros(),
            heading_rad: 0.0,
            usv: UsvParams::paper(),
            uav: Some(uav),
            uav_home: Vector2::new(-5.0, 0.0),
            uav_faults: UavFaults::default(),
            env: EnvironmentConfig::default(),
        }
    }
}

impl FleetScenario {
    /// `n` boats with the defaults otherwise.
    pub fn new(n: usize) -> Self {
        Self {
            usv_count: n,
            ..Self::default()
        }
    }

    /// Position of boat k (north, east).
    pub fn position(&self, k: usize) -> Vector2<f64> {
        let (row, col) = match self.layout {
            FleetLayout::Line => (0, k),
            FleetLayout::Grid { columns } => {
                let c = columns.max(1);
                (k / c, k % c)
            }
        };
        self.origin + Vector2::new(row as f64, col as f64) * self.spacing_m
    }

    /// Builds the world at t = 0 (everything at rest, the copter on the ground).
    pub fn build(&self) -> World {
        let usvs = (0..self.usv_count)
            .map(|k| {
                let p = self.position(k);
                UsvSim::new(
                    self.usv,
                    UsvState::new(Vector3::new(p.x, p.y, self.heading_rad), Vector3::zeros()),
                )
            })
            .collect();
        let uav = self.uav.map(|mut params| {
            params.ground = true;
            let p = Vector3::new(self.uav_home.x, self.uav_home.y, 0.0);
            let mut sim = UavSim::new(params, UavState::new(p, Vector3::zeros()));
            sim.faults = self.uav_faults;
            sim
        });
        World::new(usvs, uav, Environment::new(&self.env, self.seed))
    }
}
