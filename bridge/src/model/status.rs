//! The service's status (mission state, vehicles, links) and the fault report.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::{MissionState, VehicleKind};

/// A link's health as the registry measures it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
pub struct LinkHealth {
    /// The endpoint URL of the vehicle's link.
    pub endpoint: String,
    pub connected: bool,
    /// Seconds since the last HEARTBEAT (None: never heard).
    pub heartbeat_age_s: Option<f64>,
    /// Seconds since the last position message.
    pub position_age_s: Option<f64>,
    /// Messages per second over the last few seconds.
    pub message_rate_hz: f64,
    /// Frames lost, counted from sequence-number gaps.
    pub dropped: u64,
    /// Marked lost by the failsafe (stale beyond the configured time).
    pub lost: bool,
    /// The link's round trip (ms), median of the vehicle's last TIMESYNC answers (None:
    /// none yet).
    #[serde(default)]
    pub rtt_ms: Option<f64>,
    /// What the vehicle's link refused or dropped (counted per link: vehicles sharing an
    /// endpoint show the same counts).
    #[serde(default)]
    pub refused: LinkRefusals,
}

/// Frames a vehicle link refused, by reason, and dropped under flood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, ToSchema)]
pub struct LinkRefusals {
    /// Whether the link signs (MAVLink 2 signing configured).
    pub signed: bool,
    /// Frames claiming a system id that is not a vehicle of this link.
    pub foreign: u64,
    /// Frames with a payload longer than their message's.
    pub oversize: u64,
    /// Signing links: unsigned, MAVLink 1, wrongly signed and replayed frames.
    pub unsigned: u64,
    pub v1: u64,
    pub bad_signature: u64,
    pub replayed: u64,
    /// Admitted frames dropped (oldest first) because the link's queue was full.
    pub inbox_dropped: u64,
}

/// One vehicle in GET /status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct VehicleStatus {
    /// MAVLink system id.
    pub sysid: u8,
    pub kind: VehicleKind,
    /// Formation index (USV 0 is the leader; the UAV has none).
    pub index: Option<usize>,
    /// Flight mode name as the autopilot reports it (e.g. GUIDED), and its number.
    pub mode: String,
    pub custom_mode: u32,
    pub armed: bool,
    pub link: LinkHealth,
    /// Position in the mission plane, NED (m), if known.
    pub position_ned: Option<[f64; 3]>,
    pub yaw: Option<f64>,
    /// Velocity, NED (m/s), if known.
    #[serde(default)]
    pub velocity_ned: Option<[f64; 3]>,
}

/// GET /status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Status {
    pub state: MissionState,
    /// Why the mission is in this state (a failure, a failsafe, the operator).
    pub reason: Option<String>,
    /// Service time (s) when the state was entered.
    pub since_s: f64,
    /// Service time now (s).
    pub t_s: f64,
    pub vehicles: Vec<VehicleStatus>,
    /// Control loop rate achieved over the last second (Hz).
    pub control_rate_hz: f64,
    /// While running: why the controller is paused and every vehicle gets its neutral
    /// command (a sample older than `failsafe.fresh_s`).
    #[serde(default)]
    pub paused: Option<String>,
    /// Whether the built-in plant runs in this process (the /sim routes exist).
    pub simulated: bool,
    /// The steps being worked on (preparing, holding, stopping), one per vehicle, e.g.
    /// "sysid 5: takeoff to 10.0 m"; empty when nothing is pending.
    #[serde(default)]
    pub pending: Vec<String>,
    /// Pass-through frames refused since the start: frames that would change a vehicle from
    /// a GCS not in `[gcs] command_sysids`.
    #[serde(default)]
    pub gcs_refused: u64,
    /// Who is in the formation and how far apart the boats are.
    #[serde(default)]
    pub formation: FormationStatus,
}

impl Status {
    /// The status of a service that has done nothing yet: idle, no vehicle heard.
    pub fn idle(simulated: bool) -> Self {
        Self {
            state: MissionState::Idle,
            reason: None,
            since_s: 0.0,
            t_s: 0.0,
            vehicles: Vec::new(),
            control_rate_hz: 0.0,
            paused: None,
            simulated,
            pending: Vec::new(),
            gcs_refused: 0,
            formation: FormationStatus::default(),
        }
    }
}

/// The formation as flown: who leads, who is out (lost, rejoining), and the boats'
/// separation from their own positions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema, Default)]
pub struct FormationStatus {
    /// The boat that leads (the first in formation order still in the formation).
    pub leader: Option<u8>,
    /// The boats out of the formation (lost, or preparing to rejoin).
    pub out: Vec<u8>,
    /// The boats in the formation whose links have fallen silent, not yet lost: the others
    /// go on without them (`on_lost = "continue"`).
    #[serde(default)]
    pub unheard: Vec<u8>,
    /// A formation change (or the forming up of a run, or a rejoin) under way.
    pub transition: bool,
    /// The pace the reference is flown at, while running: 1 as given, less while a
    /// transition needs the formation slower for its boats to keep within their speed limit.
    #[serde(default)]
    pub pace: Option<f64>,
    /// The smallest distance between two boats in the formation now (m).
    pub separation_m: Option<f64>,
    /// The smallest since the mission last started (m).
    pub min_separation_m: Option<f64>,
}

/// An alarm in plain words.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Alarm {
    /// Stable identifier, e.g. `uav.efficiency.z`.
    pub id: String,
    /// e.g. "efficiency below 0.95 on z since 12.3 s".
    pub message: String,
    /// Service time the condition started (s).
    pub since_s: f64,
}

/// The UAV's fault estimates per axis [x, y, z].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
pub struct UavFaults {
    pub rho_hat: [f64; 3],
    pub c_hat: [f64; 3],
    pub d_hat: [f64; 3],
    /// chat + dhat: the only identifiable sum (docs/control.md, "The paper's defects that stay").
    pub c_plus_d_hat: [f64; 3],
    /// Alarm when rhohat drops below this (default 0.95).
    pub rho_threshold: f64,
    /// Alarm when |chat + dhat| exceeds this (N).
    pub bias_threshold: f64,
    /// Whether the profile lets the estimates mean anything: with the `attitude` profile the
    /// controller's force reaches the motors; with `velocity` the autopilot closes the
    /// thrust loop itself, the estimates are not of the actuators and raise no alarm.
    #[serde(default)]
    pub identifiable: bool,
}

/// One USV's disturbance estimates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UsvFaults {
    pub sysid: u8,
    pub index: usize,
    /// Position-loop estimate dhat_p (m/s, north/east).
    pub d_hat_p: [f64; 2],
    /// Velocity/yaw-loop estimate dhat_v (surge, sway m/s^2, yaw rad/s^2).
    pub d_hat_v: [f64; 3],
}

/// GET /faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
pub struct FaultReport {
    pub uav: UavFaults,
    pub usvs: Vec<UsvFaults>,
    /// Active alarms, UAV estimates and links alike.
    pub alarms: Vec<Alarm>,
}
