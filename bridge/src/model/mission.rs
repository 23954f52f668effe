//! The mission's definition (reference, profiles, rates), the formation and the mission's
//! state.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The mission state machine's states: idle -> preparing -> running ->
/// holding / stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum MissionState {
    /// Connected or waiting for vehicles; nothing commanded.
    Idle,
    /// Setting GUIDED, arming, taking off; each step confirmed from telemetry and acks.
    Preparing,
    /// The control loop flies the formation.
    Running,
    /// A failsafe or the operator holds every vehicle (boats hold position, UAV loiters).
    Holding,
    /// Stopped by the operator or by a failure; `reason` says which.
    Stopped,
}

/// The leader's reference trajectory in the mission definition.
///
/// Unknown fields are refused (a misspelt `radius` must not leave the default in force),
/// also beside `"kind": "external"`: that variant is a struct with no fields, because serde
/// ignores whatever follows the tag of a unit variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ReferenceDef {
    /// centre + radius [cos(omega t + phase), sin(omega t + phase)] (m, rad/s, rad).
    Circle {
        centre: [f64; 2],
        radius: f64,
        omega: f64,
        phase: f64,
    },
    /// From `start` along `heading` (rad from north) at `speed` (m/s).
    Line {
        start: [f64; 2],
        heading: f64,
        speed: f64,
    },
    /// Through the points in order at `speed` (m/s), then holding the last.
    Waypoints { points: Vec<[f64; 2]>, speed: f64 },
    /// The leader is driven by its own autopilot or a person; only the followers and the UAV
    /// are controlled (eq 17 literally).
    External {},
}

/// How a USV is actuated (docs/design.md, "Actuation profiles").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum UsvActuation {
    Velocity,
    Force,
}

/// How the UAV is actuated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum UavActuation {
    Attitude,
    Velocity,
}

/// The mission definition (GET/PUT /mission). Unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MissionDef {
    pub reference: ReferenceDef,
    /// Controller profile: `paper` or `improved`.
    #[schema(value_type = String, example = "improved")]
    pub profile: controller::Profile,
    pub usv_actuation: UsvActuation,
    pub uav_actuation: UavActuation,
    /// Control loop rate (Hz), 1..=200.
    pub control_rate_hz: f64,
    /// Telemetry WebSocket frame rate (Hz).
    pub telemetry_rate_hz: f64,
    /// Actuator and speed limits on (the improved profile's saturation handling).
    pub saturation: bool,
}

/// The axes a formation's offsets are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, Default)]
#[serde(rename_all = "lowercase")]
pub enum FormationAxes {
    /// North, east: the formation keeps its orientation as the leader turns.
    #[default]
    Earth,
    /// Ahead of and to the right of the leader's reference heading: the formation turns
    /// with the leader (a V stays behind it through a corner).
    Leader,
}

/// The default minimum separation of two boats (m).
pub const MIN_SEPARATION_M: f64 = 2.0;

fn default_min_separation() -> f64 {
    MIN_SEPARATION_M
}

/// The formation (GET/PUT /formation). Unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FormationDef {
    /// Delta_i per USV, leader first, from the leader's reference (m): (north, east) in the
    /// earth's axes, (ahead, right) in the leader's.
    pub usv_offsets: Vec<[f64; 2]>,
    /// The UAV's horizontal offset from the formation centre (m, in `axes`).
    pub uav_offset: [f64; 2],
    /// The UAV's altitude above the mission origin (m, > 0).
    pub altitude: f64,
    /// The axes of the offsets (default `earth`).
    #[serde(default)]
    pub axes: FormationAxes,
    /// No two boats closer than this in their slots, nor on their way to new ones (m,
    /// default 2).
    #[serde(default = "default_min_separation")]
    pub min_separation_m: f64,
}

/// Which kind of vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Usv,
    Uav,
}
