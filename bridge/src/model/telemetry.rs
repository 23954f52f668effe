//! What the telemetry stream carries at the mission's telemetry rate: each vehicle's
//! position, target, error, estimates and command.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::MissionState;

/// One USV in a telemetry update.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UsvTelemetry {
    pub sysid: u8,
    pub position_ned: [f64; 2],
    pub yaw: f64,
    pub desired_ned: [f64; 2],
    pub error_m: f64,
    /// The command of the boat's actuation profile.
    pub command: UsvCommandTelemetry,
}

/// A boat's command in a telemetry update, named by what it is (`kind`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UsvCommandTelemetry {
    /// `velocity` profile, `turn_rate` form: forward speed (m/s, negative = reverse), turn
    /// rate (rad/s), the look-ahead loop's heading reference psi_r (rad).
    SpeedTurnRate {
        speed: f64,
        turn_rate: f64,
        psi_r: f64,
    },
    /// `velocity` profile, `course` and `velocity` forms: eq 21's body velocity u, v (m/s)
    /// and its heading psi_d (rad).
    Velocity { u: f64, v: f64, psi_d: f64 },
    /// `force` profile: eq 25's tau_u, tau_v (N), tau_r (N m).
    Force { tau_u: f64, tau_v: f64, tau_r: f64 },
    /// Outside Running: no command.
    None,
}

/// The UAV in a telemetry update (altitude up, as the controller sees it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UavTelemetry {
    pub sysid: u8,
    /// [north, east, altitude] (m).
    pub position: [f64; 3],
    pub target: [f64; 3],
    pub error: [f64; 3],
    pub eps: [f64; 3],
    pub path: [f64; 3],
    /// Funnel half-width p(t) per axis (m).
    pub funnel: [f64; 3],
    pub rho_hat: [f64; 3],
    pub c_plus_d_hat: [f64; 3],
    /// Force command [north, east, up] (N).
    pub force: [f64; 3],
    /// Guard clips of |xi| (funnel violations) since the mission started.
    #[serde(default)]
    pub clips: u64,
    /// Times the improved law restarted its funnel from the current error at the funnel's
    /// edge, since the mission started: "inside the funnel" counts only between them.
    #[serde(default)]
    pub reanchors: u64,
}

/// One update of the telemetry stream (a WebSocket message, a broker publication).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Telemetry {
    pub t_s: f64,
    pub state: MissionState,
    pub usvs: Vec<UsvTelemetry>,
    pub uav: Option<UavTelemetry>,
}
