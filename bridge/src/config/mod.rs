//! The service's configuration (TOML): vehicles and their endpoints, the mission (reference,
//! profile, actuation, rates), the formation, limits, time-outs, the failsafe, recording,
//! GCS pass-through, the API, and optionally the built-in plant.
//!
//! Every section has defaults; [`Config::embedded`] is the embedded default (the built-in
//! plant with the paper's formation: 4 boats + the copter). See `config/*.toml` for examples.
//!
//! The types here are data. A configuration is loaded and checked by `crate::validate`
//! ([`Config::from_toml`], [`Config::from_file`], [`Config::validate`]: one set of checks for
//! requests and configuration), so this layer imports neither the checks nor the API.
//!
//! By section (every type re-exported here):
//!
//! * `vehicles.rs`: `[[vehicles]]`, `[gcs]` (the bridge's identity, the pass-through),
//!   `[streams]`.
//! * `safety.rs`: `[timeouts]`, `[failsafe]`, `[geofence]`, `[stop]`.
//! * `api.rs`: `[api]` and its `[api.limits]` (the API serves with them, `crate::validate`
//!   checks requests against the limits).
//! * `broker.rs`: `[broker]` (the router the bridge joins, its formation's name, the
//!   commands' key; feature `broker` runs it).
//! * here: the whole [`Config`], `[scaling]`, `[recording]`, `[controller]`, the paper's
//!   mission and formation, the embedded default.

mod api;
mod broker;
mod safety;
mod vehicles;

pub use api::{ApiConfig, Limits};
pub use broker::{BrokerConfig, BrokerKind};
pub use safety::{
    FailsafeConfig, FenceAction, GeofenceConfig, GroundStationLoss, OnLost, StopConfig,
    TimeoutConfig, UavBreach, UavGcsLoss, UavStop, UsvGcsLoss, UsvStop,
};
pub use vehicles::{GcsConfig, StreamConfig, VehicleConfig};

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::geo::Geo;
use crate::model::{FormationDef, MissionDef, ReferenceDef, UavActuation, UsvActuation};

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
    /// With `failsafe.on_lost = "continue"`: the slots coming up to a boat out of the
    /// formation go round it (README). Off by default: on the real rig the wings stepping
    /// aside round a lost leader tracked their ways beyond the route's 0.3 m RMS
    /// (docs/results.md, "The way round a boat out of the formation").
    pub detour: bool,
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
    /// The broker (off unless `[broker] kind` is set).
    pub broker: BrokerConfig,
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
            broker: BrokerConfig::default(),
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

impl ConfigError {
    /// The value of `field` cannot run, and why.
    pub(crate) fn invalid(field: &str, message: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            message: message.into(),
        }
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
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn lookahead_in_toml() {
        let text = "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[controller]\nlookahead = { distance = 1.5 }\n[scaling]\nrover_velocity = \"course\"\n";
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
        assert_eq!(formation("[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n"), RhoRegressor::Feedforward);
        let paper = "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[controller]\nrho_regressor = \"force\"\n";
        assert_eq!(formation(paper), RhoRegressor::Force);
        let typo = "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[controller]\nrho_regressor = \"forse\"\n";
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
        let default = excitation("[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n").unwrap();
        assert!((default - 0.2 * 9.8).abs() < 1e-12, "{default}");
        let paper = "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[controller]\nrho_excitation_n = 0.0\n";
        assert_eq!(excitation(paper).unwrap(), 0.0);
        for bad in ["-1.0", "nan", "inf", "1e9"] {
            let text = format!("[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[controller]\nrho_excitation_n = {bad}\n");
            let e = excitation(&text).unwrap_err().to_string();
            assert!(e.contains("controller.rho_excitation_n"), "{bad}: {e}");
        }
    }
}
