//! The plant's configuration: vehicles, endpoints, clock, autopilot behaviour, the world's
//! initial state, disturbances and faults. TOML-friendly (every field has a default), and
//! overridable from the command line.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

use ardupilot::signing::SigningKey;
use ardupilot::Geo;
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::impair::{BadChange, Impairment, LinkChange};
use crate::environment::EnvironmentConfig;
use crate::scenario::{FleetScenario, PAPER_UAV_START_P, PAPER_USV_STARTS};
use crate::uav::{UavFaults, UavParams, UavSim, UavState};
use crate::usv::{UsvFaults, UsvParams, UsvSim, UsvState};
use crate::world::World;
use crate::Environment;

/// Where a vehicle's MAVLink local NED (LOCAL_POSITION_NED) has its origin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LocalOrigin {
    /// Like ArduPilot: where the vehicle was when its position estimate became ready, so
    /// origins of different vehicles differ (GPS_GLOBAL_ORIGIN tells where).
    #[default]
    Ekf,
    /// The world axes's origin (the geodetic reference `home`) for every vehicle.
    World,
}

/// Where the RC throttle stick of the copter sits. ArduPilot SITL with no transmitter
/// connected feeds its RC inputs their defaults: the copter's throttle (channel 3) at 1000,
/// its RC3_MIN, a valid stick at the bottom; the boats' at 1500, neutral.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ThrottleStick {
    /// No transmitter, like SITL: the throttle at its minimum, so the copter's modes that
    /// take the climb rate from the pilot descend (at PILOT_SPEED_DN), and an armed copter
    /// on the ground counts as throttle-zero (it auto-disarms after DISARM_DELAY).
    #[default]
    Low,
    /// A pilot holding the throttle at mid-stick (1500, inside the dead band): those modes
    /// hold their altitude, STABILIZE gives about hover thrust, and the ground auto-disarm
    /// does not run.
    Mid,
}

impl ThrottleStick {
    /// The channel-3 PWM the copter reads (RC_CHANNELS.chan3_raw).
    pub fn pwm(self) -> u16 {
        match self {
            ThrottleStick::Low => 1000,
            ThrottleStick::Mid => 1500,
        }
    }
}

/// The MAVLink 2 signing key of instance `instance` (boats first, the copter last).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct InstanceSigning {
    pub instance: usize,
    pub key: SigningKey,
}

/// A fault on USV `index`, from the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvFaultSpec {
    pub index: usize,
    pub faults: UsvFaults,
}

/// Everything the plant is built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PlantConfig {
    /// Number of simulated boats (ArduPilot Rover, boat frame).
    pub usvs: usize,
    /// Whether to simulate the copter (ArduPilot Copter, quad), the last instance.
    pub uav: bool,
    /// Address the TCP servers bind (127.0.0.1 unless configured otherwise).
    pub bind: IpAddr,
    /// Instance i listens on `base_port + 10 i`; 0 gives every instance an ephemeral port
    /// (the bound ports are in [`crate::autopilot::PlantHandle::tcp_ports`]).
    pub base_port: u16,
    /// Optional UDP output: instance i sends to `HOST:PORT + 10 i` and reads replies there.
    pub udp_out: Option<SocketAddr>,
    /// Optional JSON-lines control socket on `bind` (0 = ephemeral): status, lock-step
    /// advance, faults and disturbances at run time (see `autopilot::control`).
    pub control_port: Option<u16>,
    /// Physics rate (Hz).
    pub physics_hz: f64,
    /// Real-time factor (1 = real time).
    pub speedup: f64,
    /// Advance only when told (tests).
    pub lockstep: bool,
    /// Like ArduPilot SITL: simulated time stands still until the first client connects
    /// (real-time mode only).
    pub wait_for_client: bool,
    /// Seed of everything random (wave phases).
    pub seed: u64,
    /// MAVLink system id of instance 0; instance i has `sysid_base + i`.
    pub sysid_base: u8,
    /// Simulated seconds after start before a vehicle has a position estimate: the moment
    /// ArduPilot says "EKF3 IMU0 is using GPS" (40-45 s on the real firmware). Arming is
    /// refused until then; GPS_GLOBAL_ORIGIN and LOCAL_POSITION_NED appear then.
    pub ready_after_s: f64,
    /// Simulated seconds after start of the first GPS fix (capped at `ready_after_s`). Before
    /// it GLOBAL_POSITION_INT is sent with lat = lon = alt = relative_alt = 0 and GPS_RAW_INT
    /// has no fix, like ArduPilot (whose GPS fixes about 10 s after start, 30 s before its EKF
    /// uses it; 2 s here against the 8 s `ready_after_s`).
    pub gps_fix_after_s: f64,
    /// Simulated seconds after start when the firmware finishes booting and applies its
    /// start-up mode (Rover: INITIAL_MODE; Copter: STABILIZE), undoing any mode set before.
    /// ArduPilot SITL does this about 1.3 s after its first client connects ("ArduPilot
    /// Ready"). Until then Rover reports mode INITIALISING (16).
    pub startup_mode_after_s: f64,
    /// Rover's SCHED_LOOP_RATE (Hz). SET_MESSAGE_INTERVAL faster than 0.8 x this is refused
    /// (DENIED + "Requested rate for message ID <id> too fast. Increase SCHED_LOOP_RATE").
    /// The firmware default is 50 (streams up to 40 Hz); the embedded plant runs the boats at
    /// 200 so that the bridge's 100 Hz streams are granted.
    pub rover_sched_loop_rate: u16,
    /// Copter's SCHED_LOOP_RATE (Hz); the firmware default 400 grants up to 333 Hz.
    pub copter_sched_loop_rate: u16,
    /// Copter's DISARM_DELAY (s): an armed copter on the ground with its throttle at zero
    /// disarms itself after this long ("Disarming motors"); 0 never. ArduCopter's default is
    /// 10.
    pub copter_disarm_delay_s: f64,
    /// The copter's RC throttle stick: `low` (no transmitter, like SITL) or `mid` (a pilot
    /// holding it at mid-stick).
    pub copter_throttle_stick: ThrottleStick,
    /// Like ArduPilot Rover, a boat takes home at its GPS fix and moves it to where it is
    /// every 5 s while disarmed, with the altitude it reads then: relative to where it started
    /// (about 0) until the EKF uses GPS, above sea level after. A boat armed within 5 s of
    /// the EKF using GPS (as a ground station arming as soon as it can does) keeps a home at
    /// about 0 m, so its GLOBAL_POSITION_INT.relative_alt reads the home's height above sea
    /// level (about +584 m at the default home). `false`: the same home updates, with the
    /// altitude read above sea level from the fix on, so relative_alt is the height above
    /// home.
    pub rover_home_alt_quirk: bool,
    /// The boats have a sideways thruster that the autopilot's sway loop uses (the paper's
    /// fully actuated hull, `force` profile included). `false`: like ArduPilot's motorboat,
    /// guided modes drive surge and yaw only, so nothing holds the sway speed at zero.
    pub usv_sway_thrust: bool,
    /// The geodetic point of the world axes's origin.
    pub home: Geo,
    pub local_origin: LocalOrigin,
    /// The `force` profile's full-scale force per axis |tau_u|, |tau_v| (N), |tau_r| (N m):
    /// MANUAL_CONTROL x, y, r = +-1000 map to these.
    pub usv_tau_max: Vector3<f64>,
    /// Copter thrust at normalised thrust 1 (N); hover of the 1 kg airframe is 0.5.
    pub uav_thrust_max_n: f64,
    /// Guided target time-out (s): the copter's GUID_TIMEOUT at start (its velocity,
    /// acceleration and attitude targets time out after it; a PARAM_SET of GUID_TIMEOUT
    /// wins), and the boats' fixed time-out of their speed, heading and turn-rate targets
    /// (hard-coded 3 s in ArduPilot Rover, which has no such parameter). Default 3.
    #[serde(alias = "velocity_timeout_s")]
    pub guided_timeout_s: f64,
    /// MANUAL_CONTROL (force profile) time-out (s), like ArduPilot's RC_OVERRIDE_TIME.
    pub manual_timeout_s: f64,
    /// Boat starting poses [north, east, yaw]; missing ones continue the fleet layout.
    pub usv_starts: Vec<Vector3<f64>>,
    /// Copter pad position [north, east] (it starts landed, disarmed).
    pub uav_start: Vector2<f64>,
    pub usv_params: UsvParams,
    pub uav_params: UavParams,
    pub environment: EnvironmentConfig,
    pub usv_faults: Vec<UsvFaultSpec>,
    pub uav_faults: UavFaults,
    /// Every vehicle's link impairment at start, both directions (`[link]`, see
    /// `autopilot::impair`; a perfect link by default); changeable at run time.
    pub link: Impairment,
    /// MAVLink 2 signing: an instance with a key signs what it sends and reads only frames
    /// signed with it (`autopilot::link`). Never serialized (the key is not printed or
    /// recorded).
    #[serde(skip_serializing)]
    pub signing: Vec<InstanceSigning>,
}

impl Default for PlantConfig {
    /// The paper's 4 boats (its initial poses, at rest) and the copter landed at the paper's
    /// horizontal start, calm water, no faults, real time at 200 Hz on 127.0.0.1:5760 + 10 i.
    fn default() -> Self {
        Self {
            usvs: 4,
            uav: true,
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: 5760,
            udp_out: None,
            control_port: None,
            physics_hz: 200.0,
            speedup: 1.0,
            lockstep: false,
            wait_for_client: false,
            seed: 0,
            sysid_base: 1,
            ready_after_s: 8.0,
            gps_fix_after_s: 2.0,
            startup_mode_after_s: 1.0,
            rover_sched_loop_rate: 200,
            copter_sched_loop_rate: 400,
            copter_disarm_delay_s: 10.0,
            copter_throttle_stick: ThrottleStick::Low,
            rover_home_alt_quirk: true,
            usv_sway_thrust: true,
            home: Geo::default(),
            local_origin: LocalOrigin::Ekf,
            usv_tau_max: Vector3::new(100.0, 80.0, 30.0),
            uav_thrust_max_n: 19.6,
            guided_timeout_s: 3.0,
            manual_timeout_s: 3.0,
            usv_starts: PAPER_USV_STARTS.iter().map(|s| Vector3::from(*s)).collect(),
            uav_start: Vector2::new(PAPER_UAV_START_P[0], PAPER_UAV_START_P[1]),
            usv_params: UsvParams::paper(),
            uav_params: UavParams::paper(),
            environment: EnvironmentConfig::default(),
            usv_faults: Vec::new(),
            uav_faults: UavFaults::default(),
            link: Impairment::default(),
            signing: Vec::new(),
        }
    }
}

/// A configuration that cannot be run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ConfigError {
    #[error("no vehicles: need at least one USV or the UAV")]
    NoVehicles,
    #[error("too many vehicles ({0}): system ids must stay below 255")]
    TooManyVehicles(usize),
    #[error("{field} must be a positive (or, for times, non-negative) finite number, got {value}")]
    NotPositive { field: &'static str, value: f64 },
    #[error("base_port {base} + 10 x {count} instances exceeds 65535")]
    PortRange { base: u16, count: usize },
    #[error("{field} names instance {index}, but there are {count}")]
    NoSuchInstance {
        field: &'static str,
        index: usize,
        count: usize,
    },
    #[error("usv_faults names USV {index}, but there are {count}")]
    NoSuchUsv { index: usize, count: usize },
    #[error("cannot read config file {path}: {message}")]
    File { path: String, message: String },
    #[error("link: {0}")]
    Link(#[from] BadChange),
}

/// Sway damping of a rig boat's hull (N s/m): ArduPilot's motorboat model has almost no
/// sideways drag (the paper's hull has 1.5).
pub const RIG_SWAY_DAMPING: f64 = 0.1;

impl PlantConfig {
    /// The signing key of instance `instance`, if it signs.
    pub fn signing_key(&self, instance: usize) -> Option<&SigningKey> {
        self.signing
            .iter()
            .find(|s| s.instance == instance)
            .map(|s| &s.key)
    }

    /// This configuration on the sea of a real ArduPilot SITL rig: waves that roll and pitch
    /// the boats, a mean wave drift force, and hulls with little sideways drag
    /// and no sideways thruster ([`EnvironmentConfig::rig`], [`RIG_SWAY_DAMPING`],
    /// `usv_sway_thrust` false).
    pub fn with_rig_sea(mut self) -> Self {
        self.environment = EnvironmentConfig::rig();
        self.usv_params.damping.y = RIG_SWAY_DAMPING;
        self.usv_sway_thrust = false;
        self
    }

    /// Parses a TOML configuration (missing fields take their defaults).
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// Reads a TOML configuration file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Number of MAVLink instances (boats, then the copter).
    pub fn vehicle_count(&self) -> usize {
        self.usvs + usize::from(self.uav)
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        1.0 / self.physics_hz
    }

    /// Checks that the configuration can run.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let n = self.vehicle_count();
        if n == 0 {
            return Err(ConfigError::NoVehicles);
        }
        if usize::from(self.sysid_base) + n > 255 {
            return Err(ConfigError::TooManyVehicles(n));
        }
        if let Some(s) = self.signing.iter().find(|s| s.instance >= n) {
            return Err(ConfigError::NoSuchInstance {
                field: "signing",
                index: s.instance,
                count: n,
            });
        }
        for (field, value) in [
            ("physics_hz", self.physics_hz),
            ("speedup", self.speedup),
            ("uav_thrust_max_n", self.uav_thrust_max_n),
            ("guided_timeout_s", self.guided_timeout_s),
            ("manual_timeout_s", self.manual_timeout_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConfigError::NotPositive { field, value });
            }
        }
        for (field, value) in [
            ("ready_after_s", self.ready_after_s),
            ("gps_fix_after_s", self.gps_fix_after_s),
            ("startup_mode_after_s", self.startup_mode_after_s),
            ("copter_disarm_delay_s", self.copter_disarm_delay_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::NotPositive { field, value });
            }
        }
        for (field, value) in [
            ("rover_sched_loop_rate", self.rover_sched_loop_rate),
            ("copter_sched_loop_rate", self.copter_sched_loop_rate),
        ] {
            if value == 0 {
                return Err(ConfigError::NotPositive {
                    field,
                    value: f64::from(value),
                });
            }
        }
        if self
            .usv_tau_max
            .iter()
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(ConfigError::NotPositive {
                field: "usv_tau_max",
                value: self.usv_tau_max.min(),
            });
        }
        if self.base_port != 0 && usize::from(self.base_port) + 10 * (n - 1) > 65535 {
            return Err(ConfigError::PortRange {
                base: self.base_port,
                count: n,
            });
        }
        for spec in &self.usv_faults {
            if spec.index >= self.usvs {
                return Err(ConfigError::NoSuchUsv {
                    index: spec.index,
                    count: self.usvs,
                });
            }
        }
        LinkChange::from(self.link).check()?;
        Ok(())
    }

    /// The starting pose of boat k: `usv_starts[k]`, else a 10-column grid 2 m apart north of
    /// the configured starts.
    pub fn usv_start(&self, k: usize) -> Vector3<f64> {
        if let Some(s) = self.usv_starts.get(k) {
            return *s;
        }
        let extra = k - self.usv_starts.len();
        let fleet = FleetScenario {
            layout: crate::scenario::FleetLayout::Grid { columns: 10 },
            spacing_m: 2.0,
            origin: Vector2::new(
                self.usv_starts.iter().map(|s| s.x).fold(0.0_f64, f64::max) + 4.0,
                0.0,
            ),
            ..FleetScenario::default()
        };
        let p = fleet.position(extra);
        Vector3::new(p.x, p.y, 0.0)
    }

    /// Builds the world at t = 0: boats at rest at their starts, the copter landed on its pad.
    pub fn build_world(&self) -> World {
        let usvs = (0..self.usvs)
            .map(|k| {
                let mut sim = UsvSim::new(
                    self.usv_params,
                    UsvState::new(self.usv_start(k), Vector3::zeros()),
                );
                if let Some(spec) = self.usv_faults.iter().find(|s| s.index == k) {
                    sim.faults = spec.faults;
                }
                sim
            })
            .collect();
        let uav = self.uav.then(|| {
            let mut params = self.uav_params;
            params.ground = true;
            let p = Vector3::new(self.uav_start.x, self.uav_start.y, 0.0);
            let mut sim = UavSim::new(params, UavState::new(p, Vector3::zeros()));
            sim.faults = self.uav_faults;
            // The rotors push at most what the autopilot's full throttle commands.
            sim.rotors.thrust_max = Some(self.uav_thrust_max_n);
            sim
        });
        World::new(usvs, uav, Environment::new(&self.environment, self.seed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_toml_overrides() {
        let c = PlantConfig::default();
        c.validate().unwrap();
        assert_eq!(c.vehicle_count(), 5);
        let c = PlantConfig::from_toml("usvs = 2\nuav = false\nready_after_s = 0.5\n").unwrap();
        assert_eq!((c.usvs, c.uav, c.ready_after_s), (2, false, 0.5));
        let c =
            PlantConfig::from_toml("velocity_timeout_s = 2.0\ncopter_throttle_stick = \"mid\"\n")
                .unwrap();
        assert_eq!(c.guided_timeout_s, 2.0);
        assert_eq!(c.copter_throttle_stick, ThrottleStick::Mid);
        assert_eq!(c.physics_hz, 200.0);
        let bad = PlantConfig {
            usvs: 0,
            uav: false,
            ..PlantConfig::default()
        };
        assert_eq!(bad.validate(), Err(ConfigError::NoVehicles));
    }

    #[test]
    fn disturbances_and_faults_from_toml() {
        let text = r#"
            usvs = 2
            seed = 7
            [environment]
            current = { constant = [0.1, -0.05] }
            wind = { constant = [0.05, -0.05, -0.05] }
            [[environment.waves]]
            amplitude = [0.2, 0.1, 0.01]
            omega_rad_s = 0.8
            [uav_faults]
            efficiency = { value = [0.9, 0.9, 0.9], onset_s = 10.0 }
            bias = { value = [0.05, 0.05, 0.05], onset_s = 10.0 }
            [[usv_faults]]
            index = 1
            faults = { efficiency = { value = [0.5, 1.0, 1.0], onset_s = 5.0 } }
        "#;
        let c = PlantConfig::from_toml(text).unwrap();
        c.validate().unwrap();
        let w = c.build_world();
        assert_eq!(w.env.waves.len(), 1);
        assert_eq!(w.env.current_at(0.0), Vector2::new(0.1, -0.05));
        assert_eq!(w.usvs[1].faults.efficiency.onset_s, 5.0);
        let uav = w.uav.as_ref().unwrap();
        assert_eq!(uav.faults.rho_at(11.0), Vector3::repeat(0.9));
        assert_eq!(uav.faults.rho_at(9.0), Vector3::repeat(1.0));
        // Deterministic given the seed.
        assert_eq!(c.build_world(), w);
    }

    #[test]
    fn world_has_paper_starts_then_grid() {
        let c = PlantConfig {
            usvs: 6,
            ..PlantConfig::default()
        };
        let w = c.build_world();
        assert_eq!(w.usvs.len(), 6);
        assert_eq!(w.usvs[1].state.eta, Vector3::new(1.0, 1.0, 0.0));
        assert_eq!(w.usvs[4].state.eta, Vector3::new(6.0, 0.0, 0.0));
        assert_eq!(w.usvs[5].state.eta, Vector3::new(6.0, 2.0, 0.0));
        let uav = w.uav.as_ref().unwrap();
        assert!(uav.on_ground());
    }
}
