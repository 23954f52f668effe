//! The service's configuration (TOML): vehicles and their endpoints, the mission (reference,
//! profile, actuation, rates), the formation, limits, time-outs, the failsafe, recording,
//! GCS pass-through, the API, and optionally the built-in plant.
//!
//! Every section has defaults; [`Config::embedded`] is the embedded default (the built-in
//! plant with the paper's formation: 4 boats + the copter). See `config/*.toml` for examples.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::api::ApiConfig;
use crate::geo::Geo;
use crate::link::Endpoint;
use crate::model::{
    FormationDef, MissionDef, ReferenceDef, UavActuation, UsvActuation, VehicleKind,
};
use ardupilot::signing::SigningKey;

/// One vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// MAVLink system id of the vehicle.
    pub sysid: u8,
    pub kind: VehicleKind,
    /// Endpoint URL (`tcpout://127.0.0.1:5760`, `udpin://127.0.0.1:14550`, ...). Vehicles may
    /// share one endpoint (frames are routed by system id); a frame counts only for the
    /// vehicles of the endpoint it came on.
    pub endpoint: Endpoint,
    /// MAVLink 2 signing key of this vehicle's link, 64 hex digits: what we send is signed
    /// and only frames signed with it are taken. Never printed, logged, recorded or served.
    #[serde(default, skip_serializing)]
    pub signing_key: Option<SigningKey>,
    /// Or a file holding the key's 64 hex digits (not recorded either).
    #[serde(default, skip_serializing)]
    pub signing_key_file: Option<PathBuf>,
    /// The link id of our signatures on this link (0..=255).
    #[serde(default)]
    pub signing_link_id: u8,
}

impl VehicleConfig {
    /// A vehicle on `endpoint` whose link does not sign.
    pub fn new(sysid: u8, kind: VehicleKind, endpoint: Endpoint) -> Self {
        Self {
            sysid,
            kind,
            endpoint,
            signing_key: None,
            signing_key_file: None,
            signing_link_id: 0,
        }
    }

    /// The signing key of this vehicle's link, if it signs (read from `signing_key_file`
    /// when that is given); the error names the field.
    pub fn signing(&self, i: usize) -> Result<Option<SigningKey>, ConfigError> {
        match (&self.signing_key, &self.signing_key_file) {
            (Some(_), Some(_)) => Err(invalid(
                &format!("vehicles[{i}].signing_key"),
                "give signing_key or signing_key_file, not both",
            )),
            (Some(k), None) => Ok(Some(k.clone())),
            (None, Some(path)) => SigningKey::from_file(path)
                .map(Some)
                .map_err(|e| invalid(&format!("vehicles[{i}].signing_key_file"), e.to_string())),
            (None, None) => Ok(None),
        }
    }
}

/// The bridge's own MAVLink identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GcsConfig {
    /// System id (ArduPilot's GCS failsafe counts heartbeats from SYSID_MYGCS, 255).
    pub sysid: u8,
    /// Component id (MAV_COMP_ID_MISSIONPLANNER = 190).
    pub component: u8,
    /// Optional GCS endpoints (QGroundControl, MAVProxy) that get every vehicle frame and
    /// whose frames are routed to the vehicle they target.
    pub passthrough: Vec<Endpoint>,
    /// The GCS system ids whose pass-through frames may change a vehicle (commands, modes,
    /// setpoints, RC, parameter and mission writes: `mavmsg::gcs_access`); every other GCS
    /// is read-only (telemetry, parameter and mission downloads). Empty: all read-only.
    pub command_sysids: Vec<u8>,
}

impl Default for GcsConfig {
    fn default() -> Self {
        Self {
            sysid: 255,
            component: 190,
            passthrough: Vec::new(),
            command_sysids: Vec::new(),
        }
    }
}

/// Telemetry the bridge asks each vehicle for (MAV_CMD_SET_MESSAGE_INTERVAL).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamConfig {
    /// LOCAL_POSITION_NED and ATTITUDE (Hz).
    pub position_hz: f64,
    /// GLOBAL_POSITION_INT (Hz).
    pub global_hz: f64,
    /// SYS_STATUS (Hz).
    pub status_hz: f64,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            position_hz: 50.0,
            global_hz: 5.0,
            status_hz: 1.0,
        }
    }
}

/// Time-outs and retries of the preparation and of commands (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeoutConfig {
    /// A command without COMMAND_ACK within this time is sent again.
    pub ack_s: f64,
    /// ... at most this many times, then reported.
    pub command_attempts: u32,
    /// Waiting for a vehicle's heartbeat and position before preparing it.
    pub telemetry_s: f64,
    /// Mode change confirmed by HEARTBEAT.custom_mode.
    pub mode_s: f64,
    /// Arming (refusals retried with back-off; ArduPilot refuses for tens of seconds after
    /// boot while its EKF waits for GPS).
    pub arm_s: f64,
    /// Parameter set confirmed by PARAM_VALUE.
    pub param_s: f64,
    /// Copter takeoff confirmed from altitude.
    pub takeoff_s: f64,
    /// Copter landing (LAND, when stopping) confirmed by its disarming itself.
    pub land_s: f64,
}

impl Default for TimeoutConfig {
    fn default() -> Self {
        Self {
            ack_s: 1.0,
            command_attempts: 5,
            telemetry_s: 30.0,
            mode_s: 10.0,
            arm_s: 90.0,
            param_s: 10.0,
            takeoff_s: 40.0,
            land_s: 60.0,
        }
    }
}

/// Failsafe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailsafeConfig {
    /// A vehicle whose heartbeat or position is older than this is lost (s).
    pub stale_s: f64,
    /// A control tick whose position or attitude of any controlled vehicle is older than
    /// this (s) does not run the controller: every vehicle gets its neutral command (boats
    /// stop, the copter hovers) until the samples are fresh again or the stale time marks
    /// the vehicle lost. 0.5 s: 25 ticks at 50 Hz, far above the stream's jitter, and a
    /// boat at 1 m/s has covered 0.5 m on the old command.
    pub fresh_s: f64,
    /// Divergence guard: a boat's formation error (m) beyond which the mission holds, once
    /// the boat has been within it since the run began (a boat still converging from far
    /// away is not a divergence).
    pub usv_max_error_m: f64,
    /// The same for the copter's tracking error |e| (m).
    pub uav_max_error_m: f64,
    /// Divergence guard: more funnel re-anchors than this within `reanchor_window_s` hold
    /// the mission. The improved profile re-anchors in nominal flight too (more than 5 in
    /// 10 s with the `velocity` profiles), so the default only catches a funnel re-anchoring
    /// at every few ticks; a funnel re-anchored wide is caught by `uav_max_error_m`.
    pub max_reanchors: u64,
    pub reanchor_window_s: f64,
    /// Ground speed (m/s) beyond which a boat holds the mission.
    pub usv_max_speed_m_s: f64,
    /// Speed |v| (m/s, climb included) beyond which the copter holds the mission.
    pub uav_max_speed_m_s: f64,
    /// What the copter does on a geofence or divergence breach (the boats HOLD).
    pub uav_breach: UavBreach,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            stale_s: 3.0,
            fresh_s: 0.5,
            usv_max_error_m: 15.0,
            uav_max_error_m: 5.0,
            max_reanchors: 50,
            reanchor_window_s: 10.0,
            usv_max_speed_m_s: 5.0,
            uav_max_speed_m_s: 12.0,
            uav_breach: UavBreach::default(),
        }
    }
}

/// What the copter does on a breach of the flight envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavBreach {
    /// LOITER: the autopilot holds its position (ArduCopter's own loops, not the law's).
    #[default]
    Loiter,
    /// RTL: back to its launch point, and land there.
    Rtl,
    /// LAND where it is.
    Land,
}

/// The geofence every vehicle must stay in while the mission runs, and what the copter does
/// when it is beyond it while the mission holds (`mission::fence`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeofenceConfig {
    pub enabled: bool,
    /// Horizontal distance (m) from the mission plane's origin.
    pub radius_m: f64,
    /// Height (m) above the vehicle's own origin (the copter's take-off point).
    pub ceiling_m: f64,
    /// The copter beyond the fence while the mission holds: RTL or LAND (ArduPilot's
    /// FENCE_ACTION 1 "RTL or Land", its default, and 2 "Always Land").
    pub action: FenceAction,
    /// Beyond the fence by more than this (m), the copter lands whatever `action` says
    /// (ArduCopter's AC_FENCE_GIVE_UP_DISTANCE, 100 m).
    pub give_up_m: f64,
    /// Beyond the fence by more than this (m), the last resort: flight termination
    /// (MAV_CMD_DO_FLIGHTTERMINATION; ArduCopter disarms, the motors stop and the copter
    /// falls), as ArduPilot's advanced failsafe does on a fence breach (AFS_GEOFENCE). Absent
    /// (the default): never; it drops the vehicle, so only whoever owns the airspace below
    /// should turn it on. 0 terminates at the fence.
    pub terminate_beyond_m: Option<f64>,
}

impl Default for GeofenceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            radius_m: 500.0,
            ceiling_m: 30.0,
            action: FenceAction::default(),
            give_up_m: 100.0,
            terminate_beyond_m: None,
        }
    }
}

/// What the copter does beyond the geofence while the mission holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FenceAction {
    /// RTL: back to its launch point at its altitude, and land there.
    #[default]
    Rtl,
    /// LAND where it is.
    Land,
}

/// Actuator scalings shared with the autopilots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScalingConfig {
    /// USV `force` profile: MANUAL_CONTROL x, y, r = +-1000 are these |tau_u|, |tau_v| (N),
    /// |tau_r| (N m) (the plant's `usv_tau_max`).
    pub usv_tau_max: [f64; 3],
    /// UAV `attitude` profile: normalised thrust 1 is this force (N) (the plant's
    /// `uav_thrust_max_n`; a real copter: its maximum total thrust).
    pub uav_thrust_max_n: f64,
    /// How the USV `velocity` profile is sent (`turn_rate`: 0x05C7 speed + turn rate from
    /// the look-ahead loop; `course`: 0x09E7 with reverse; `velocity`: 0x0DC7; the last two
    /// send eq 21's velocity as it is and do not hold the formation, see docs/results.md).
    pub rover_velocity: crate::adapters::RoverVelocityMode,
}

impl Default for ScalingConfig {
    fn default() -> Self {
        Self {
            usv_tau_max: [100.0, 80.0, 30.0],
            uav_thrust_max_n: 19.6,
            rover_velocity: crate::adapters::RoverVelocityMode::TurnRate,
        }
    }
}

/// What a stopped boat is left as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UsvStop {
    /// HOLD, armed (it drifts with waves and current).
    Hold,
    /// HOLD, then disarmed once slower than `slow_m_s`.
    #[default]
    Disarm,
    /// RTL: back to its launch point.
    Rtl,
}

/// What a stopped copter does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavStop {
    /// LAND where it is (ArduCopter disarms itself on the ground).
    #[default]
    Land,
    /// RTL: back to its launch point, and land there.
    Rtl,
}

/// Stop and shutdown: what each vehicle is left as, and how long a shutdown waits for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopConfig {
    pub usv: UsvStop,
    pub uav: UavStop,
    /// A boat in HOLD is disarmed once slower than this (m/s), or after `timeouts.mode_s`.
    pub slow_m_s: f64,
    /// Ctrl-C or SIGTERM stop the mission and wait this long (s) for the vehicles before the
    /// service exits (a second Ctrl-C exits at once).
    pub shutdown_wait_s: f64,
}

impl Default for StopConfig {
    fn default() -> Self {
        Self {
            usv: UsvStop::default(),
            uav: UavStop::default(),
            slow_m_s: 0.3,
            shutdown_wait_s: 60.0,
        }
    }
}

/// Recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RecordingConfig {
    /// Directory of the .tlog and the controller CSV; none: no recording.
    pub dir: Option<PathBuf>,
    /// A segment's largest file (MB, 10^6 bytes): the recording moves on to its next segment
    /// (`recorder`) once the .tlog, .csv or .control.jsonl grows past it; none: no limit.
    pub max_file_mb: Option<f64>,
    /// A segment's longest duration (s); none: no limit.
    pub rotate_s: Option<f64>,
    /// The most a recording keeps (MB, all its segments): its oldest segments are deleted
    /// first; none: no limit.
    pub max_total_mb: Option<f64>,
}

/// Controller parameters beyond the mission definition (all optional: the paper's values,
/// but for `rho_regressor` and `rho_excitation_n`, which are the bridge's own unless set).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    pub usv_gains: Option<controller::config::UsvGains>,
    pub uav_gains: Option<controller::config::UavGains>,
    pub funnel: Option<controller::config::FunnelParams>,
    pub usv_limits: Option<controller::config::UsvLimits>,
    pub uav_limits: Option<controller::config::UavLimits>,
    pub case: Option<controller::UavCase>,
    pub follower_target: Option<controller::config::FollowerTarget>,
    /// The look-ahead loop of the Rover `velocity` profile (`rover_velocity = "turn_rate"`).
    pub lookahead: Option<controller::config::LookaheadParams>,
    /// Rate limits of formation changes in flight (default 0.5 m/s for offsets and
    /// altitude).
    pub slew: Option<controller::config::FormationSlew>,
    /// Time constant of the low-pass filter on the finite difference of the leader's
    /// velocity that feeds the followers' d^2 p_d/dt^2 (eq 17) (s); 0 = use zero.
    pub acc_filter_s: f64,
    /// What the velocity error multiplies in the efficiency estimate's law (eq 48):
    /// `feedforward` unless set (the force less its feedback on the error, so that noise on
    /// the velocity is not read as lost efficiency), or `force` (the paper's).
    pub rho_regressor: Option<controller::config::RhoRegressor>,
    /// The least |regressor| (N) for which eq 48 adapts an axis: unless set, a fifth of the
    /// copter's weight (`uav_model`), so that the lateral axes of a hover, which command
    /// only the answers to noise, are not read as losing efficiency; 0 (the paper's):
    /// always.
    pub rho_excitation_n: Option<f64>,
    /// How a waypoint route is made flyable (`controller::route`).
    pub route: RouteParams,
    /// A run (a start or a resume) begins with the boats forming up from where they are:
    /// each follower's slot starts where it stands and moves to its place by a planned
    /// transition, no two boats closer than the minimum separation (`controller::transition`).
    /// Off: the followers converge on their slots by the law alone (the paper's experiment,
    /// the embedded default).
    #[serde(default = "yes")]
    pub assemble: bool,
}

fn yes() -> bool {
    true
}

/// How a waypoint route is made flyable: the corners' radius and the accelerations (the
/// turn-rate and speed limits are `usv_limits`').
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RouteParams {
    /// The smallest radius of a corner's turn, where the legs leave room for it (m).
    pub turn_radius_m: f64,
    /// Largest lateral acceleration in a turn (m/s^2): a turn is flown slower if needed.
    pub lateral_accel_m_s2: f64,
    /// Largest change of speed along the route (m/s^2).
    pub accel_m_s2: f64,
}

impl Default for RouteParams {
    fn default() -> Self {
        Self {
            turn_radius_m: 8.0,
            lateral_accel_m_s2: 0.1,
            accel_m_s2: 0.1,
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub vehicles: Vec<VehicleConfig>,
    /// The mission plane's origin; none: the first fix of any vehicle.
    pub origin: Option<Geo>,
    pub mission: MissionDef,
    pub formation: FormationDef,
    pub controller: ControllerConfig,
    pub gcs: GcsConfig,
    pub streams: StreamConfig,
    pub timeouts: TimeoutConfig,
    pub failsafe: FailsafeConfig,
    pub stop: StopConfig,
    pub scaling: ScalingConfig,
    pub recording: RecordingConfig,
    pub api: ApiConfig,
    /// Serve the HTTP API (the binary does; tests usually do not).
    pub serve_api: bool,
    /// Simulated seconds per service second: the controller's time and steps are scaled by
    /// it (for a plant running faster than real time; 1 for real vehicles).
    pub time_scale: f64,
    /// The built-in plant: when present the service starts it in-process and, if
    /// `vehicles` is empty, connects to every instance (feature `plant`).
    #[cfg(feature = "plant")]
    pub plant: Option<sitl_plant::autopilot::PlantConfig>,
    pub geofence: GeofenceConfig,
}

/// The paper's mission: circle 5 m, 0.1 rad/s, improved profile, velocity/attitude.
pub fn default_mission() -> MissionDef {
    MissionDef {
        reference: ReferenceDef::Circle {
            centre: [0.0, 0.0],
            radius: 5.0,
            omega: 0.1,
            phase: 0.0,
        },
        profile: controller::Profile::Improved,
        usv_actuation: UsvActuation::Velocity,
        uav_actuation: UavActuation::Attitude,
        control_rate_hz: 50.0,
        telemetry_rate_hz: 10.0,
        saturation: true,
    }
}

/// The paper's formation; its boats are 1 m apart (the paper's 20 kg hulls), so its minimum
/// separation is 0.9 m, not the 2 m of a formation written without one.
pub fn default_formation() -> FormationDef {
    FormationDef {
        usv_offsets: vec![[0.0, 0.0], [1.5, 0.0], [-1.5, 0.0], [0.0, 1.0]],
        uav_offset: [0.0, 0.0],
        altitude: 5.0,
        axes: crate::model::FormationAxes::Earth,
        min_separation_m: 0.9,
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            vehicles: Vec::new(),
            origin: None,
            mission: default_mission(),
            formation: default_formation(),
            controller: ControllerConfig {
                acc_filter_s: 0.2,
                assemble: true,
                ..Default::default()
            },
            gcs: GcsConfig::default(),
            streams: StreamConfig::default(),
            timeouts: TimeoutConfig::default(),
            failsafe: FailsafeConfig::default(),
            stop: StopConfig::default(),
            scaling: ScalingConfig::default(),
            recording: RecordingConfig::default(),
            api: ApiConfig::default(),
            serve_api: true,
            time_scale: 1.0,
            #[cfg(feature = "plant")]
            plant: None,
            geofence: GeofenceConfig::default(),
        }
    }
}

/// A configuration that cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {path}: {message}")]
    Read { path: String, message: String },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{field}: {message}")]
    Invalid { field: String, message: String },
}

fn invalid(field: &str, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

impl Config {
    /// Whether the configuration starts the built-in plant.
    #[cfg(feature = "plant")]
    pub fn has_plant(&self) -> bool {
        self.plant.is_some()
    }

    /// Whether the configuration starts the built-in plant (never, built without it).
    #[cfg(not(feature = "plant"))]
    pub fn has_plant(&self) -> bool {
        false
    }

    /// The embedded default: the built-in plant (paper's 4 boats + copter, positions ready
    /// after 2 s) on ephemeral ports, mission origin at the plant's geodetic reference.
    #[cfg(feature = "plant")]
    pub fn embedded() -> Self {
        let plant = sitl_plant::autopilot::PlantConfig {
            base_port: 0,
            ready_after_s: 2.0,
            ..Default::default()
        };
        let home = plant.home;
        let mut c = Self {
            origin: Some(Geo {
                lat_deg: home.lat_deg,
                lon_deg: home.lon_deg,
                alt_m: home.alt_m,
            }),
            plant: Some(plant),
            recording: RecordingConfig {
                dir: Some(PathBuf::from("logs")),
                ..Default::default()
            },
            ..Default::default()
        };
        c.controller.assemble = false;
        c.fly_full_law();
        c
    }

    /// The full paper law over MAVLink (`force` + `attitude` profiles) at 100 Hz, with the
    /// UAV funnel widened to p_inf = 0.2 m per axis (the paper's 0.05 m is left over MAVLink
    /// with the copter's attitude lag; see tests/tests/mission.rs).
    pub fn fly_full_law(&mut self) {
        self.mission.usv_actuation = UsvActuation::Force;
        self.mission.uav_actuation = UavActuation::Attitude;
        self.mission.control_rate_hz = 100.0;
        self.streams.position_hz = 100.0;
        self.controller.funnel = Some(controller::config::FunnelParams {
            p_inf: nalgebra::Vector3::repeat(0.2),
            ..Default::default()
        });
    }

    /// Parses TOML text (`path` names it in errors).
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Checks what the service needs before it starts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.vehicles.is_empty() && !self.has_plant() {
            return Err(invalid("vehicles", "no vehicles and no built-in plant"));
        }
        let mut ids = std::collections::HashSet::new();
        for (i, v) in self.vehicles.iter().enumerate() {
            if v.sysid == 0 || v.sysid == self.gcs.sysid {
                return Err(invalid(
                    &format!("vehicles[{i}].sysid"),
                    "must be 1..=254 and differ from gcs.sysid",
                ));
            }
            if !ids.insert(v.sysid) {
                return Err(invalid(
                    &format!("vehicles[{i}].sysid"),
                    "duplicate system id",
                ));
            }
            // Vehicles on one endpoint share its link, so its signing.
            let signing = (v.signing(i)?, v.signing_link_id);
            for (j, w) in self.vehicles[..i].iter().enumerate() {
                if w.endpoint == v.endpoint && (w.signing(j)?, w.signing_link_id) != signing {
                    return Err(invalid(
                        &format!("vehicles[{i}].signing_key"),
                        format!("vehicle {} is on the same endpoint with other signing (key or link id)", w.sysid),
                    ));
                }
            }
        }
        let usvs = self
            .vehicles
            .iter()
            .filter(|v| v.kind == VehicleKind::Usv)
            .count();
        let uavs = self
            .vehicles
            .iter()
            .filter(|v| v.kind == VehicleKind::Uav)
            .count();
        if !self.vehicles.is_empty() {
            if usvs == 0 {
                return Err(invalid(
                    "vehicles",
                    "at least one USV (the leader) is needed",
                ));
            }
            if uavs > 1 {
                return Err(invalid("vehicles", "at most one UAV"));
            }
            if self.formation.usv_offsets.len() != usvs {
                return Err(invalid(
                    "formation.usv_offsets",
                    format!(
                        "{} offsets for {usvs} USVs",
                        self.formation.usv_offsets.len()
                    ),
                ));
            }
        }
        let limits = &self.api.limits;
        crate::validate::mission(&self.mission, limits)
            .map_err(|e| invalid(&format!("mission.{}", e.field), e.message))?;
        // The offsets' count against the vehicles is checked above.
        let usvs = self.formation.usv_offsets.len();
        crate::validate::formation(&self.formation, usvs, limits)
            .map_err(|e| invalid(&format!("formation.{}", e.field), e.message))?;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.failsafe.stale_s) {
            return Err(invalid("failsafe.stale_s", "must be > 0"));
        }
        if !(pos(self.failsafe.fresh_s) && self.failsafe.fresh_s < self.failsafe.stale_s) {
            return Err(invalid(
                "failsafe.fresh_s",
                "must be > 0 and below failsafe.stale_s",
            ));
        }
        if !pos(self.time_scale) {
            return Err(invalid("time_scale", "must be > 0"));
        }
        let f = &self.failsafe;
        for (name, v) in [
            ("failsafe.usv_max_error_m", f.usv_max_error_m),
            ("failsafe.uav_max_error_m", f.uav_max_error_m),
            ("failsafe.reanchor_window_s", f.reanchor_window_s),
            ("failsafe.usv_max_speed_m_s", f.usv_max_speed_m_s),
            ("failsafe.uav_max_speed_m_s", f.uav_max_speed_m_s),
            ("geofence.radius_m", self.geofence.radius_m),
            ("geofence.ceiling_m", self.geofence.ceiling_m),
        ] {
            if !pos(v) {
                return Err(invalid(name, "must be > 0"));
            }
        }
        if !pos(self.geofence.give_up_m) {
            return Err(invalid("geofence.give_up_m", "must be > 0"));
        }
        if let Some(t) = self.geofence.terminate_beyond_m {
            if !(t.is_finite() && t >= 0.0) {
                return Err(invalid(
                    "geofence.terminate_beyond_m",
                    "must be finite and >= 0",
                ));
            }
        }
        if self.geofence.enabled && self.formation.altitude >= self.geofence.ceiling_m {
            return Err(invalid(
                "geofence.ceiling_m",
                "must be above formation.altitude",
            ));
        }
        for (name, hz) in [
            ("streams.position_hz", self.streams.position_hz),
            ("streams.global_hz", self.streams.global_hz),
            ("streams.status_hz", self.streams.status_hz),
        ] {
            if !pos(hz) {
                return Err(invalid(name, "must be > 0 (Hz)"));
            }
        }
        for (name, v) in [
            ("recording.max_file_mb", self.recording.max_file_mb),
            ("recording.rotate_s", self.recording.rotate_s),
            ("recording.max_total_mb", self.recording.max_total_mb),
        ] {
            if v.is_some_and(|v| !pos(v)) {
                return Err(invalid(name, "must be > 0"));
            }
        }
        if !pos(self.stop.slow_m_s) {
            return Err(invalid("stop.slow_m_s", "must be > 0 (m/s)"));
        }
        if !(self.stop.shutdown_wait_s.is_finite() && self.stop.shutdown_wait_s >= 0.0) {
            return Err(invalid("stop.shutdown_wait_s", "must be >= 0 (s)"));
        }
        if self
            .controller
            .rho_excitation_n
            .is_some_and(|f| !(f.is_finite() && (0.0..=1000.0).contains(&f)))
        {
            return Err(invalid(
                "controller.rho_excitation_n",
                "must be 0..=1000 (N)",
            ));
        }
        if let Some(sl) = self.controller.slew {
            if !pos(sl.offset_m_s) || !pos(sl.altitude_m_s) {
                return Err(invalid("controller.slew", "rates must be > 0 (m/s)"));
            }
        }
        if !self.scaling.usv_tau_max.iter().all(|x| pos(*x)) || !pos(self.scaling.uav_thrust_max_n)
        {
            return Err(invalid("scaling", "every scale must be > 0"));
        }
        let t = &self.timeouts;
        for (name, v) in [
            ("ack_s", t.ack_s),
            ("telemetry_s", t.telemetry_s),
            ("mode_s", t.mode_s),
            ("arm_s", t.arm_s),
            ("param_s", t.param_s),
            ("takeoff_s", t.takeoff_s),
            ("land_s", t.land_s),
        ] {
            if !pos(v) {
                return Err(invalid(&format!("timeouts.{name}"), "must be > 0"));
            }
        }
        if t.command_attempts == 0 {
            return Err(invalid("timeouts.command_attempts", "must be >= 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "plant")]
    #[test]
    fn embedded_default_validates() {
        Config::embedded().validate().unwrap();
    }

    #[test]
    fn a_partly_written_funnel_keeps_the_rest_and_a_typo_is_named() {
        let c = Config::from_toml(
            "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n\
             [formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n\
             [controller]\nfunnel = { p_inf = [0.2, 0.2, 0.2] }\n",
            "t",
        )
        .unwrap();
        let f = c.controller.funnel.unwrap();
        assert_eq!(f.p_inf, nalgebra::Vector3::repeat(0.2));
        assert_eq!(f.t_f, controller::config::FunnelParams::default().t_f);
        let e = Config::from_toml("[controller]\nfunnel = { pinf = [0.2, 0.2, 0.2] }\n", "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("pinf"), "{e}");
    }

    #[test]
    fn toml_with_vehicles() {
        let text = r#"
            serve_api = false
            [[vehicles]]
            sysid = 1
            kind = "usv"
            endpoint = "tcpout://127.0.0.1:5760"
            [[vehicles]]
            sysid = 2
            kind = "uav"
            endpoint = "udpin://127.0.0.1:14550"
            [formation]
            usv_offsets = [[0.0, 0.0]]
            uav_offset = [0.0, 0.0]
            altitude = 4.0
            [mission]
            reference = { kind = "line", start = [0.0, 0.0], heading = 0.0, speed = 0.5 }
            profile = "paper"
            usv_actuation = "force"
            uav_actuation = "velocity"
            control_rate_hz = 100.0
            telemetry_rate_hz = 10.0
            saturation = true
            [failsafe]
            stale_s = 2.0
        "#;
        let c = Config::from_toml(text, "test").unwrap();
        assert_eq!(c.vehicles.len(), 2);
        assert_eq!(c.mission.usv_actuation, UsvActuation::Force);
        assert_eq!(c.failsafe.stale_s, 2.0);
        assert_eq!(c.gcs.sysid, 255);
    }

    #[test]
    fn bad_configs_name_the_field() {
        let text = r#"
            [[vehicles]]
            sysid = 1
            kind = "usv"
            endpoint = "tcpout://127.0.0.1:5760"
            [[vehicles]]
            sysid = 1
            kind = "usv"
            endpoint = "tcpout://127.0.0.1:5770"
        "#;
        let e = Config::from_toml(text, "t").unwrap_err().to_string();
        assert!(e.contains("vehicles[1].sysid"), "{e}");
        let e = Config::from_toml(
            "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"ftp://x:1\"\n",
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown scheme"), "{e}");
    }

    #[test]
    fn fresh_time_must_be_below_the_stale_time() {
        let e = Config::from_toml("[plant]\n[failsafe]\nstale_s = 1.0\nfresh_s = 1.0\n", "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("failsafe.fresh_s"), "{e}");
        let c =
            Config::from_toml("[plant]\n[failsafe]\nstale_s = 1.0\nfresh_s = 0.2\n", "t").unwrap();
        assert_eq!(c.failsafe.fresh_s, 0.2);
    }

    #[test]
    fn lookahead_in_toml() {
        let text = "[plant]\n[controller]\nlookahead = { distance = 1.5 }\n[scaling]\nrover_velocity = \"course\"\n";
        let c = Config::from_toml(text, "t").unwrap();
        assert_eq!(c.controller.lookahead.map(|l| l.distance), Some(1.5));
        assert_eq!(c.controller.lookahead.map(|l| l.crab_filter_s), Some(0.5));
        assert_eq!(
            c.scaling.rover_velocity,
            crate::adapters::RoverVelocityMode::Course
        );
    }

    #[test]
    fn the_efficiency_regressor_is_feedforward_unless_set() {
        use controller::config::RhoRegressor;
        let formation = |text: &str| {
            let c = Config::from_toml(text, "t").unwrap();
            crate::control::formation_config(&c, &c.mission, &c.formation)
                .unwrap()
                .rho_regressor
        };
        assert_eq!(formation("[plant]\n"), RhoRegressor::Feedforward);
        let paper = "[plant]\n[controller]\nrho_regressor = \"force\"\n";
        assert_eq!(formation(paper), RhoRegressor::Force);
        let typo = "[plant]\n[controller]\nrho_regressor = \"forse\"\n";
        let e = Config::from_toml(typo, "t").unwrap_err().to_string();
        assert!(e.contains("rho_regressor") || e.contains("forse"), "{e}");
    }

    #[test]
    fn the_efficiency_excitation_is_a_fifth_of_the_weight_unless_set() {
        let excitation = |text: &str| {
            Config::from_toml(text, "t").map(|c| {
                crate::control::formation_config(&c, &c.mission, &c.formation)
                    .unwrap()
                    .rho_excitation_n
            })
        };
        // The built-in model: 1 kg, g = 9.8.
        let default = excitation("[plant]\n").unwrap();
        assert!((default - 0.2 * 9.8).abs() < 1e-12, "{default}");
        let paper = "[plant]\n[controller]\nrho_excitation_n = 0.0\n";
        assert_eq!(excitation(paper).unwrap(), 0.0);
        for bad in ["-1.0", "nan", "inf", "1e9"] {
            let text = format!("[plant]\n[controller]\nrho_excitation_n = {bad}\n");
            let e = excitation(&text).unwrap_err().to_string();
            assert!(e.contains("controller.rho_excitation_n"), "{bad}: {e}");
        }
    }

    fn one_boat(signing: &str) -> String {
        format!(
            "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"tcpout://127.0.0.1:5760\"\n{signing}\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n"
        )
    }

    #[test]
    fn signing_keys_are_checked_and_never_serialized() {
        let hex = "a1".repeat(32);
        let c = Config::from_toml(
            &one_boat(&format!("signing_key = \"{hex}\"\nsigning_link_id = 7")),
            "t",
        )
        .unwrap();
        assert!(c.vehicles[0].signing(0).unwrap().is_some());
        assert_eq!(c.vehicles[0].signing_link_id, 7);
        let json = serde_json::to_string(&c).unwrap();
        assert!(
            !json.contains(&hex) && !json.contains("signing_key"),
            "{json}"
        );
        assert!(!format!("{c:?}").contains(&hex));
        for (bad, field) in [
            ("signing_key = \"abcd\"", "signing_key"),
            (
                &*format!("signing_key = \"{}zz\"", "0".repeat(62)),
                "signing_key",
            ),
            (
                "signing_key_file = \"/nonexistent/key\"",
                "vehicles[0].signing_key_file",
            ),
            (
                &*format!("signing_key = \"{hex}\"\nsigning_key_file = \"k\""),
                "vehicles[0].signing_key",
            ),
        ] {
            let e = Config::from_toml(&one_boat(bad), "t")
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{bad}: {e}");
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("key");
        std::fs::write(&path, format!("{hex}\n")).unwrap();
        let c = Config::from_toml(
            &one_boat(&format!(
                "signing_key_file = {:?}",
                path.display().to_string()
            )),
            "t",
        )
        .unwrap();
        assert_eq!(
            c.vehicles[0].signing(0).unwrap(),
            Some(SigningKey::from_hex(&hex).unwrap())
        );
    }
}
