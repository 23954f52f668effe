//! The USV `velocity` profile's three ways of commanding a Rover, compared through the
//! plant's autopilot double without sockets: deterministic, lock-step, in about a second.
//!
//! Each run: the bridge's own controller (`control::build_formation`, the paper's formation
//! and circle, USV speed limit 1 m/s) at 50 Hz; each command through the bridge's own
//! adapter into `sitl_plant::autopilot::Plant::handle` (the same GUIDED setpoint parsing
//! and Rover speed/steering loops the MAVLink tests reach over TCP); the measurement from
//! the plant's state as the bridge's registry builds it (ground velocity rotated into the
//! body axes), with the true acceleration in place of the bridge's filtered one. What the
//! sockets add (latency, the stream's sampling) is measured by `tests/tests/mission.rs`.
//!
//! ```text
//! cargo run --release -p bridge --example rover_velocity_modes
//! ```
//!
//! Prints, per mode and profile, when the formation is first held (every USV error below
//! 0.05 m for 2 s) and the largest and RMS errors over the last 10 s of 40 s.

use bridge::adapters::{self, RoverVelocityMode};
use bridge::config::Config;
use bridge::model::UsvActuation;
use controller::types::{FormationCommand, FormationMeasurement, UsvMeasurement};
use controller::Profile;
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, COMMAND_LONG_DATA};
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::{Plant, PlantConfig};

const USVS: usize = 4;
const RATE_HZ: f64 = 50.0;
const T_END: f64 = 40.0;

fn command(target: u8, command: MavCmd, p1: f32, p2: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        command,
        target_system: target,
        target_component: 1,
        ..Default::default()
    })
}

struct Outcome {
    held_at: Option<f64>,
    max: [f64; USVS],
    rms: [f64; USVS],
}

fn run(mode: RoverVelocityMode, profile: Profile) -> Outcome {
    let pc = PlantConfig {
        ready_after_s: 0.0,
        ..Default::default()
    };
    let mut plant = Plant::new(&pc).expect("plant configuration");
    let mut cfg = Config::embedded();
    cfg.mission.profile = profile;
    cfg.mission.usv_actuation = UsvActuation::Velocity;
    cfg.scaling.rover_velocity = mode;
    cfg.controller.usv_limits = Some(controller::config::UsvLimits {
        speed_max: Some(1.0),
        ..Default::default()
    });
    let mut formation = bridge::control::build_formation(&cfg, &cfg.mission, &cfg.formation)
        .expect("controller configuration");
    let header = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let mut out = Vec::new();
    while plant.time() < 0.05 {
        plant.step(&mut out, &|_| false);
    }
    for v in 0..USVS {
        let id = plant.status(v).expect("boat").sysid;
        let guided = command(id, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 15.0);
        plant.handle(v, 1, &header, &guided, &mut out);
        let arm = command(id, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0);
        plant.handle(v, 1, &header, &arm, &mut out);
        assert!(plant.status(v).expect("boat").armed, "boat {v} did not arm");
    }
    let steps = ((1.0 / RATE_HZ) / plant.dt()).round() as usize;
    let dt = steps as f64 * plant.dt();
    let mut cmd = FormationCommand::default();
    let mut held_since: Option<f64> = None;
    let mut o = Outcome {
        held_at: None,
        max: [0.0; USVS],
        rms: [0.0; USVS],
    };
    let mut n = 0usize;
    let t0 = plant.time();
    while plant.time() - t0 < T_END {
        let t = plant.time() - t0;
        let usvs = (0..USVS)
            .map(|v| {
                let s = plant.status(v).expect("boat");
                let vel = Vector2::new(s.velocity.x, s.velocity.y);
                let body = bridge::geo::ne_to_body(s.yaw, &vel);
                let u = &plant.world.usvs[v];
                UsvMeasurement {
                    eta: Vector3::new(s.position.x, s.position.y, s.yaw),
                    nu: Vector3::new(body.x, body.y, u.state.nu.z),
                    vel_ne: vel,
                    acc_ne: u.acceleration_ne(plant.time(), &plant.world.env),
                }
            })
            .collect();
        let m = FormationMeasurement {
            t,
            usvs,
            uav: Default::default(),
        };
        formation.step(dt, &m, &mut cmd);
        let errors: Vec<f64> = formation
            .status()
            .usvs
            .iter()
            .map(|u| u.e_p.norm())
            .collect();
        if errors.iter().all(|e| *e < 0.05) {
            let since = *held_since.get_or_insert(t);
            if o.held_at.is_none() && t - since >= 2.0 {
                o.held_at = Some(since);
            }
        } else {
            held_since = None;
        }
        if t >= T_END - 10.0 {
            n += 1;
            for (k, e) in errors.iter().enumerate() {
                o.max[k] = o.max[k].max(*e);
                o.rms[k] += e * e;
            }
        }
        for (v, c) in cmd.usvs.iter().enumerate() {
            let id = plant.status(v).expect("boat").sysid;
            let msg = adapters::usv_velocity_command(mode, id, 0, c, m.usvs[v].eta.z);
            plant.handle(v, 1, &header, &msg, &mut out);
        }
        for _ in 0..steps {
            out.clear();
            plant.step(&mut out, &|_| false);
        }
    }
    for r in &mut o.rms {
        *r = (*r / n.max(1) as f64).sqrt();
    }
    o
}

fn main() {
    println!("| mode | profile | held from (s) | max, last 10 s (m) | RMS, last 10 s (m) |");
    println!("|---|---|---|---|---|");
    for mode in [
        RoverVelocityMode::TurnRate,
        RoverVelocityMode::Course,
        RoverVelocityMode::Velocity,
    ] {
        for profile in [Profile::Paper, Profile::Improved] {
            let o = run(mode, profile);
            let held = o.held_at.map_or("never".to_string(), |t| format!("{t:.1}"));
            println!(
                "| {mode:?} | {profile:?} | {held} | {:.4?} | {:.4?} |",
                o.max, o.rms
            );
        }
    }
}
