//! The contract between the service and its clients (the HTTP/WebSocket API, the tests).
//!
//! Mutating requests go to the mission task as [`Request`] messages with a reply channel
//! (never by sharing a lock with the control loop); state comes back as snapshots on `watch`
//! channels and as a `broadcast` telemetry stream, which a slow client can only lag behind,
//! never block. Every type here is serialisable: the API returns them as JSON as they are.
//!
//! Frames: positions are in the mission frame, local NED around the mission origin
//! (x north, y east, z down) except where a field says `altitude` (up, m).

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tokio::sync::{broadcast, mpsc, oneshot, watch};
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

/// The formation (GET/PUT /formation). Unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FormationDef {
    /// Delta_i per USV (north, east, m), leader first.
    pub usv_offsets: Vec<[f64; 2]>,
    /// The UAV's horizontal offset from the formation centre (north, east, m).
    pub uav_offset: [f64; 2],
    /// The UAV's altitude above the mission origin (m, > 0).
    pub altitude: f64,
}

/// Which kind of vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    Usv,
    Uav,
}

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
    /// Position in the mission frame, NED (m), if known.
    pub position_ned: Option<[f64; 3]>,
    pub yaw: Option<f64>,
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
    /// chat + dhat: the only identifiable sum (spec, "Known defects").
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

/// One USV in a telemetry frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UsvFrame {
    pub sysid: u8,
    pub position_ned: [f64; 2],
    pub yaw: f64,
    pub desired_ned: [f64; 2],
    pub error_m: f64,
    /// The command of the boat's actuation profile.
    pub command: UsvCommandFrame,
}

/// A boat's command in a telemetry frame, named by what it is (`kind`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum UsvCommandFrame {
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

/// The UAV in a telemetry frame (altitude up, as the controller sees it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct UavFrame {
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

/// One frame of the telemetry WebSocket.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TelemetryFrame {
    pub t_s: f64,
    pub state: MissionState,
    pub usvs: Vec<UsvFrame>,
    pub uav: Option<UavFrame>,
}

/// Fault injection into the built-in plant (POST /sim/faults). Absent fields are unchanged;
/// unknown fields are refused (a misspelt field would otherwise change nothing, silently).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimFaults {
    /// UAV efficiency rho per axis, in (0, 1].
    pub uav_efficiency: Option<[f64; 3]>,
    /// UAV bias c per axis (N).
    pub uav_bias: Option<[f64; 3]>,
    /// USV thruster efficiency per axis, in (0, 1], for one boat.
    pub usv_efficiency: Option<UsvEfficiency>,
    /// Plant time of onset (s); now when absent.
    pub onset_s: Option<f64>,
}

/// One boat's thruster efficiency in [`SimFaults`]. Unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UsvEfficiency {
    pub index: usize,
    pub efficiency: [f64; 3],
}

/// Disturbances of the built-in plant (POST /sim/disturbances). Absent fields are unchanged;
/// unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimDisturbances {
    /// Ocean current (north, east, m/s).
    pub current: Option<[f64; 2]>,
    /// Constant wind force on the UAV (north, east, up, N; up at most
    /// `[api.limits] max_updraft_n`, below the copter's weight).
    pub wind: Option<[f64; 3]>,
    /// Constant USV body force disturbance (surge N, sway N, yaw N m).
    pub usv_force: Option<[f64; 3]>,
}

/// Which vehicles a link change applies to: a MAVLink system id, or `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum LinkVehicle {
    Sysid(u8),
    All(AllVehicles),
}

/// The word `all`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum AllVehicles {
    All,
}

/// The direction(s) of a link change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, Default)]
#[serde(rename_all = "lowercase")]
pub enum LinkDirection {
    /// Both ways (the default).
    #[default]
    Both,
    /// Ground station -> vehicle (commands).
    Uplink,
    /// Vehicle -> ground station (telemetry).
    Downlink,
}

/// How the delay jitter is distributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum LinkJitter {
    /// Uniform in delay +- jitter.
    Uniform,
    /// Normal, standard deviation jitter.
    Normal,
}

/// Impairment of the built-in plant's links (POST /sim/link), per frame: lost, corrupted
/// (a bit flipped), delayed by `delay_ms` + jitter, duplicated, held back behind the next
/// frame; `cut_s` cuts the link from now for that long. Absent fields are unchanged; unknown
/// fields are refused. Bounds: probabilities in [0, 1], delays and the cut in [0, the
/// `[api.limits]` maxima].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimLink {
    /// A vehicle's system id, or `"all"`.
    pub vehicle: LinkVehicle,
    #[serde(default)]
    pub direction: LinkDirection,
    /// Probability that a frame is lost, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub loss: Option<f64>,
    /// Mean delay (ms), [0, max_link_delay_ms].
    #[schema(minimum = 0.0, maximum = 10000.0)]
    pub delay_ms: Option<f64>,
    /// Jitter (ms): half-width (uniform) or standard deviation (normal), [0,
    /// max_link_delay_ms].
    #[schema(minimum = 0.0, maximum = 10000.0)]
    pub jitter_ms: Option<f64>,
    /// The jitter's distribution (uniform unless set).
    pub jitter: Option<LinkJitter>,
    /// Probability that a frame arrives twice, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub duplicate: Option<f64>,
    /// Probability that a frame is overtaken by the next, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub reorder: Option<f64>,
    /// Probability that a frame has a bit flipped, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub corrupt: Option<f64>,
    /// Cut the link from now for this long (s), [0, max_link_cut_s].
    #[schema(minimum = 0.0, maximum = 3600.0)]
    pub cut_s: Option<f64>,
}

/// What a client may ask of the mission task.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    Start,
    Hold,
    Resume,
    Stop,
    SetMission(MissionDef),
    SetFormation(FormationDef),
    SimFaults(SimFaults),
    SimDisturbances(SimDisturbances),
    SimLink(SimLink),
}

/// Why a request was refused. The API maps `Invalid` to 422 (with the field), `Conflict` to
/// 409, `NotSimulated` to 404 and `Unavailable` to 503.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RequestError {
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
    #[error("not allowed in state {state:?}: {message}")]
    Conflict {
        state: MissionState,
        message: String,
    },
    #[error("the plant is not built in")]
    NotSimulated,
    #[error("the service is not running")]
    Unavailable,
}

/// A request with its reply channel.
pub type Envelope = (Request, oneshot::Sender<Result<(), RequestError>>);

/// The clients' handle on a running service. Cheap to clone.
#[derive(Clone)]
pub struct BridgeHandle {
    pub requests: mpsc::Sender<Envelope>,
    pub status: watch::Receiver<Arc<Status>>,
    pub mission: watch::Receiver<Arc<MissionDef>>,
    pub formation: watch::Receiver<Arc<FormationDef>>,
    pub faults: watch::Receiver<Arc<FaultReport>>,
    pub telemetry: broadcast::Sender<Arc<TelemetryFrame>>,
}

impl BridgeHandle {
    /// Sends `request` to the mission task and waits for its verdict.
    pub async fn request(&self, request: Request) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.requests
            .send((request, tx))
            .await
            .map_err(|_| RequestError::Unavailable)?;
        rx.await.map_err(|_| RequestError::Unavailable)?
    }
}
