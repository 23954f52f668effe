//! The simulated fleet as autopilots: the dynamics ([`crate::world::World`]) plus one
//! [`Autopilot`] and its inner loops per vehicle, on one simulated clock. Synchronous and
//! deterministic: the same messages at the same simulated times give the same run.
//!
//! Instance order: boats 0..N-1 (world USV i), then the copter (the world's UAV).
//! Each physics step: per vehicle, the autopilot's housekeeping ([`Autopilot::tick`]), its
//! demand through the guidance loops into the world's inputs, one world step, then the
//! telemetry that fell due for vehicles somebody listens to.

use ardupilot::{GeoPlane, VehicleKind};
use controller::angle::wrap_angle;
use controller::types::UsvMeasurement;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use nalgebra::Vector3;

use crate::uav::{UavInput, UavSim};
use crate::world::World;

use super::config::{ConfigError, PlantConfig};
use super::guidance::{CopterController, CopterLimits, RoverController, RoverLimits};
use super::kinematics::Kinematics;
use super::outbox::{Action, ClientId, Dest};
use super::telemetry::{self, View};
use super::vehicle::demand::Demand;
use super::vehicle::Autopilot;

/// A message for the clients of vehicle `vehicle`.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub vehicle: usize,
    pub dest: Dest,
    pub msg: MavMessage,
}

/// A short summary of one vehicle, for tests and the API.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VehicleStatus {
    pub kind: VehicleKind,
    pub sysid: u8,
    pub mode: u32,
    pub armed: bool,
    pub ready: bool,
    /// World position [north, east, up] (m).
    pub position: Vector3<f64>,
    /// World velocity [north, east, up] (m/s).
    pub velocity: Vector3<f64>,
    pub yaw: f64,
}

enum Loops {
    Rover(RoverController),
    Copter(CopterController),
}

/// The whole plant.
pub struct Plant {
    pub world: World,
    autopilots: Vec<Autopilot>,
    loops: Vec<Loops>,
    geo: GeoPlane,
    dt: f64,
    usv_count: usize,
    /// Boats' altitudes read relative to their start until the EKF uses GPS.
    rover_home_alt_quirk: bool,
    /// The boats' sway loop may use a sideways thruster.
    usv_sway_thrust: bool,
    steps: u64,
    actions: Vec<Action>,
    due: Vec<u32>,
}

impl Plant {
    /// Builds the plant from a validated configuration.
    pub fn new(cfg: &PlantConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let world = cfg.build_world();
        let mut autopilots = Vec::new();
        let mut loops = Vec::new();
        for i in 0..cfg.usvs {
            autopilots.push(Autopilot::new(VehicleKind::Rover, i, cfg));
            loops.push(Loops::Rover(RoverController::default()));
        }
        if cfg.uav {
            autopilots.push(Autopilot::new(VehicleKind::Copter, cfg.usvs, cfg));
            loops.push(Loops::Copter(CopterController::default()));
        }
        Ok(Self {
            world,
            autopilots,
            loops,
            geo: GeoPlane::new(cfg.home),
            dt: cfg.dt(),
            usv_count: cfg.usvs,
            rover_home_alt_quirk: cfg.rover_home_alt_quirk,
            usv_sway_thrust: cfg.usv_sway_thrust,
            steps: 0,
            actions: Vec::new(),
            due: Vec::new(),
        })
    }

    /// Number of MAVLink instances.
    pub fn vehicle_count(&self) -> usize {
        self.autopilots.len()
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.world.t
    }

    /// Physics step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The autopilot of instance `v`.
    pub fn autopilot(&self, v: usize) -> Option<&Autopilot> {
        self.autopilots.get(v)
    }

    /// The geodetic plane of the world.
    pub fn geo(&self) -> &GeoPlane {
        &self.geo
    }

    fn kinematics(&self, v: usize) -> Kinematics {
        if v < self.usv_count {
            let u = &self.world.usvs[v];
            let vel = u.velocity_ne(self.world.t, &self.world.env);
            Kinematics {
                p: Vector3::new(u.state.eta.x, u.state.eta.y, 0.0),
                v: Vector3::new(vel.x, vel.y, 0.0),
                yaw: u.state.eta.z,
                on_ground: false,
            }
        } else if let Some(uav) = &self.world.uav {
            Kinematics {
                p: uav.state.p,
                v: uav.state.v,
                yaw: uav.yaw(),
                on_ground: uav.on_ground(),
            }
        } else {
            Kinematics::default()
        }
    }

    /// A summary of instance `v`.
    pub fn status(&self, v: usize) -> Option<VehicleStatus> {
        let ap = self.autopilots.get(v)?;
        let k = self.kinematics(v);
        Some(VehicleStatus {
            kind: ap.kind,
            sysid: ap.sysid,
            mode: ap.mode,
            armed: ap.armed,
            ready: ap.ready,
            position: k.p,
            velocity: k.v,
            yaw: k.yaw,
        })
    }

    fn actuator_fault(&self, v: usize) -> bool {
        let t = self.world.t;
        if v < self.usv_count {
            let f = &self.world.usvs[v].faults.efficiency;
            f.active(t) && f.value != Vector3::repeat(1.0)
        } else if let Some(uav) = &self.world.uav {
            uav.faults.rho_at(t) != Vector3::repeat(1.0)
                || uav.faults.bias_at(t) != Vector3::zeros()
        } else {
            false
        }
    }

    fn view(&self, v: usize) -> View<'_> {
        let ap = &self.autopilots[v];
        let k = self.kinematics(v);
        let (attitude, rates, throttle) = if v < self.usv_count {
            let u = &self.world.usvs[v];
            let tau_max = ap.tau_max().x.max(1e-9);
            let env = &self.world.env;
            let (tilt, tilt_rate) = env.wave_motion.map_or(Default::default(), |w| {
                w.attitude(self.world.t, v, env.seed)
            });
            (
                Vector3::new(tilt.x, tilt.y, u.state.eta.z),
                Vector3::new(tilt_rate.x, tilt_rate.y, u.state.nu.z),
                (u.tau.x.abs() / tau_max).min(1.0),
            )
        } else if let Some(uav) = &self.world.uav {
            (
                uav.state.attitude,
                uav_rates(uav),
                (uav.state.thrust / ap.thrust_max()).clamp(0.0, 1.0),
            )
        } else {
            (Vector3::zeros(), Vector3::zeros(), 0.0)
        };
        View {
            t: self.world.t,
            kind: ap.kind,
            mode: ap.mode,
            armed: ap.armed,
            ready: ap.ready,
            booted: ap.booted,
            gps_fix: ap.gps_fix,
            alt_msl: ap.ready || ap.kind == VehicleKind::Copter || !self.rover_home_alt_quirk,
            home_alt_msl: ap.home_alt_msl,
            on_ground: k.on_ground,
            taking_off: ap.takeoff_in_progress(),
            p: k.p,
            v: k.v,
            attitude,
            rates,
            origin: ap.origin,
            home: ap.home,
            geo: &self.geo,
            actuator_fault: self.actuator_fault(v),
            throttle,
            rc_throttle_pwm: ap.rc_throttle_pwm(),
            critical: ap.critical(),
            fence: ap.fence_report(),
        }
    }

    /// Builds telemetry message `id` of instance `v` now.
    pub fn telemetry(&self, v: usize, id: u32) -> Option<MavMessage> {
        (v < self.autopilots.len())
            .then(|| telemetry::build(id, &self.view(v)))
            .flatten()
    }

    fn flush_actions(&mut self, v: usize, out: &mut Vec<Outgoing>) {
        let actions = std::mem::take(&mut self.actions);
        for a in &actions {
            match a {
                Action::Send { dest, msg } => out.push(Outgoing {
                    vehicle: v,
                    dest: *dest,
                    msg: msg.clone(),
                }),
                Action::Telemetry { dest, id } => {
                    if let Some(msg) = self.telemetry(v, *id) {
                        out.push(Outgoing {
                            vehicle: v,
                            dest: *dest,
                            msg,
                        });
                    }
                }
            }
        }
        self.actions = actions;
        self.actions.clear();
    }

    /// Handles one message from `client` of instance `v`; replies go to `out`.
    pub fn handle(
        &mut self,
        v: usize,
        client: ClientId,
        header: &MavHeader,
        msg: &MavMessage,
        out: &mut Vec<Outgoing>,
    ) {
        if v >= self.autopilots.len() {
            return;
        }
        let kin = self.kinematics(v);
        let t = self.world.t;
        let mut actions = std::mem::take(&mut self.actions);
        self.autopilots[v].handle(t, &kin, client, header, msg, &mut actions);
        self.actions = actions;
        self.flush_actions(v, out);
    }

    /// One physics step. Telemetry is produced for instances with `listening(v)` true.
    pub fn step(&mut self, out: &mut Vec<Outgoing>, listening: &dyn Fn(usize) -> bool) {
        let t = self.world.t;
        let dt = self.dt;
        for v in 0..self.autopilots.len() {
            let kin = self.kinematics(v);
            let mut actions = std::mem::take(&mut self.actions);
            self.autopilots[v].tick(t, &kin, &mut actions);
            self.actions = actions;
            if listening(v) {
                self.flush_actions(v, out);
            } else {
                self.actions.clear();
            }
            let demand = self.autopilots[v].demand(&kin);
            match (&mut self.loops[v], demand) {
                (Loops::Rover(ctrl), Demand::Rover(d)) => {
                    let usv = &self.world.usvs[v];
                    let m: UsvMeasurement = usv.measurement(t, &self.world.env);
                    let lim = RoverLimits {
                        tau_max: self.autopilots[v].tau_max(),
                        yaw_rate_max: self.autopilots[v]
                            .params
                            .get("ATC_STR_RAT_MAX", 60.0)
                            .to_radians(),
                        sway_thrust: self.usv_sway_thrust,
                    };
                    let tau = ctrl.step(&m, &usv.params, d, &lim, dt);
                    // Index checked by construction (v < usv_count).
                    let _ = self.world.set_usv_force(v, tau);
                }
                (Loops::Copter(ctrl), Demand::Copter(d)) => {
                    if let Some(uav) = &self.world.uav {
                        let ap = &self.autopilots[v];
                        let lim = CopterLimits {
                            thrust_max: ap.thrust_max(),
                            tilt_max: (ap.params.get("ANGLE_MAX", 3000.0) / 100.0).to_radians(),
                            speed_xy: ap.params.get("WPNAV_SPEED", 1000.0) / 100.0,
                            speed_up: ap.params.get("WPNAV_SPEED_UP", 250.0) / 100.0,
                            speed_down: ap.params.get("WPNAV_SPEED_DN", 150.0) / 100.0,
                            accel_xy: ap.accel_xy_max(),
                            yaw_rate_max: 1.5,
                        };
                        let input = ctrl.step(&uav.measurement(), &uav.params, d, &lim, dt);
                        // Armed, ArduCopter's motors spin (at MOT_SPIN_ARM on the ground);
                        // disarmed (or terminated) they stop, and their bias with them.
                        let running = ap.armed;
                        let _ = self.world.set_uav_input(input);
                        let _ = self.world.set_uav_motors(running);
                    }
                }
                _ => {}
            }
        }
        self.world.step(dt);
        self.steps += 1;
        let now = self.world.t;
        for v in 0..self.autopilots.len() {
            if !listening(v) {
                continue;
            }
            let mut due = std::mem::take(&mut self.due);
            due.clear();
            self.autopilots[v].streams.due(now, &mut due);
            for &id in &due {
                if let Some(msg) = self.telemetry(v, id) {
                    out.push(Outgoing {
                        vehicle: v,
                        dest: Dest::All,
                        msg,
                    });
                }
            }
            self.due = due;
        }
    }
}

/// Body rates of the lagged attitude (first-order lag: rate = (target - state) / tau).
fn uav_rates(uav: &UavSim) -> Vector3<f64> {
    match uav.input {
        UavInput::Attitude {
            roll, pitch, yaw, ..
        } => {
            let k = 1.0 / uav.params.attitude_tau_s.max(1e-6);
            let a = uav.state.attitude;
            Vector3::new(
                (roll - a.x) * k,
                (pitch - a.y) * k,
                wrap_angle(yaw - a.z) * k,
            )
        }
        UavInput::Force(_) => Vector3::zeros(),
    }
}
