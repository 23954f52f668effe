//! A route with corners, in both offset axes, with a formation change, flown through the
//! plant's autopilot double without sockets (deterministic, lock-step): the bridge's own
//! controller with `config/ardupilot-sitl.toml`'s boat settings (look-ahead gains, limits),
//! each command through the bridge's adapter into the plant's Rover GUIDED loops.
//!
//! ```text
//! cargo run --release -p bridge --example route_envelope
//! ```
//!
//! Prints per run the followers' RMS and max error from the moment the formation is first
//! held until the end, the smallest distance between two boats, and the formation change's
//! settling time.

use bridge::adapters::{self, RoverVelocityMode};
use bridge::config::Config;
use bridge::model::{FormationAxes, FormationDef, ReferenceDef, UsvActuation};
use controller::types::{FormationCommand, FormationMeasurement, UsvMeasurement};
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, COMMAND_LONG_DATA};
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::{Plant, PlantConfig};

const USVS: usize = 4;
const RATE_HZ: f64 = 50.0;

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

struct Run {
    name: &'static str,
    /// The rig's circle instead of the square.
    circle: bool,
    axes: FormationAxes,
    offsets: [[f64; 2]; 4],
    change: Option<(f64, [[f64; 2]; 4])>,
    t_end: f64,
}

fn fly(run: &Run) {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut cfg =
        Config::from_file(&repo.join("config/ardupilot-sitl.toml")).expect("the rig's config");
    let side = 30.0;
    let (x0, y0) = (-side / 2.0, -side / 2.0);
    cfg.mission.reference = if run.circle {
        cfg.mission.reference.clone()
    } else {
        ReferenceDef::Waypoints {
            points: vec![
                [x0, y0],
                [x0 + side, y0],
                [x0 + side, y0 + side],
                [x0, y0 + side],
                [x0, y0],
                [x0 + side, y0],
            ],
            speed: 0.7,
        }
    };
    cfg.mission.usv_actuation = UsvActuation::Velocity;
    cfg.formation = FormationDef {
        usv_offsets: run.offsets.to_vec(),
        uav_offset: [0.0, 0.0],
        altitude: 12.0,
        axes: run.axes,
        min_separation_m: 2.0,
    };
    let pc = PlantConfig {
        ready_after_s: 0.0,
        gps_fix_after_s: 0.0,
        startup_mode_after_s: 0.0,
        usv_sway_thrust: false,
        usv_starts: (0..USVS)
            .map(|i| {
                let (sx, sy) = if run.circle { (10.0, 0.0) } else { (x0, y0) };
                Vector3::new(sx + run.offsets[i][0], sy + run.offsets[i][1], 0.0)
            })
            .collect(),
        ..Default::default()
    };
    let mut plant = Plant::new(&pc).expect("plant configuration");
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
        let s = plant.status(v).expect("boat");
        assert!(s.armed, "boat {v} did not arm");
    }
    let steps = ((1.0 / RATE_HZ) / plant.dt()).round() as usize;
    let dt = steps as f64 * plant.dt();
    let mut cmd = FormationCommand::default();
    let t0 = plant.time();
    let (mut sum2, mut max, mut n) = ([0.0; USVS], [0.0f64; USVS], 0usize);
    let mut min_sep = f64::INFINITY;
    let mut held_since: Option<f64> = None;
    let mut held: Option<f64> = None;
    let mut changed: Option<f64> = None;
    let mut settled: Option<f64> = None;
    let mut in_slot_since: Option<f64> = None;
    while plant.time() - t0 < run.t_end {
        let t = plant.time() - t0;
        if let Some((at, offsets)) = run.change {
            if changed.is_none() && t >= at {
                formation
                    .set_formation(
                        offsets.iter().map(|o| Vector2::from(*o)).collect(),
                        Vector2::zeros(),
                        12.0,
                    )
                    .expect("the change is planned");
                changed = Some(t);
            }
        }
        let usvs: Vec<UsvMeasurement> = (0..USVS)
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
        for i in 0..USVS {
            for j in i + 1..USVS {
                min_sep = min_sep.min((usvs[i].position() - usvs[j].position()).norm());
            }
        }
        let m = FormationMeasurement {
            t,
            usvs,
            uav: Default::default(),
        };
        formation.step(dt, &m, &mut cmd);
        if std::env::var_os("ROUTE_DEBUG").is_some()
            && (t * RATE_HZ).round() as i64 % (5 * RATE_HZ as i64) == 0
        {
            let st = formation.status();
            eprintln!(
                "t {t:6.1} ref {:?} lead at {:?} pd {:?} | f1 at {:?} pd {:?} | cmd0 speed {:.2} turn {:.2} | cmd1 speed {:.2} turn {:.2}",
                formation.config().reference.sample(t).p.as_slice(),
                m.usvs[0].position().as_slice(),
                st.usvs[0].p_d.as_slice(),
                m.usvs[1].position().as_slice(),
                st.usvs[1].p_d.as_slice(),
                cmd.usvs[0].speed, cmd.usvs[0].turn_rate, cmd.usvs[1].speed, cmd.usvs[1].turn_rate,
            );
        }
        let errors: Vec<f64> = formation
            .status()
            .usvs
            .iter()
            .map(|u| u.e_p.norm())
            .collect();
        if held.is_none() {
            if errors.iter().all(|e| *e < 1.0) {
                let since = *held_since.get_or_insert(t);
                if t - since >= 10.0 {
                    held = Some(since);
                }
            } else {
                held_since = None;
            }
        } else {
            n += 1;
            for (k, e) in errors.iter().enumerate() {
                max[k] = max[k].max(*e);
                sum2[k] += e * e;
            }
        }
        if let (Some(c), None) = (changed, settled) {
            let goal_reached = formation.transition().is_none();
            if goal_reached && errors.iter().all(|e| *e < 1.0) {
                let since = *in_slot_since.get_or_insert(t);
                if t - since >= 10.0 {
                    settled = Some(since - c);
                }
            } else {
                in_slot_since = None;
            }
        }
        for (v, c) in cmd.usvs.iter().enumerate() {
            let id = plant.status(v).expect("boat").sysid;
            let msg = adapters::usv_velocity_command(
                RoverVelocityMode::TurnRate,
                id,
                0,
                c,
                m.usvs[v].eta.z,
            );
            plant.handle(v, 1, &header, &msg, &mut out);
        }
        for _ in 0..steps {
            out.clear();
            plant.step(&mut out, &|_| false);
        }
    }
    let rms: Vec<f64> = sum2.iter().map(|s| (s / n.max(1) as f64).sqrt()).collect();
    println!(
        "{}: held from {} s; then followers RMS {:.3?} m, max {:.3?} m; boats never closer than {min_sep:.2} m; change settled {}",
        run.name,
        held.map_or("never".into(), |h| format!("{h:.1}")),
        &rms[1..],
        &max[1..],
        settled.map_or("-".into(), |s| format!("{s:.1} s after the request"))
    );
}

fn main() {
    let v = [[0.0, 0.0], [-5.0, -4.0], [-5.0, 4.0], [-10.0, 0.0]];
    let abreast = [[0.0, 0.0], [0.0, -5.0], [0.0, 5.0], [0.0, 10.0]];
    for run in [
        Run {
            name: "the rig's circle, V, earth axes",
            circle: true,
            axes: FormationAxes::Earth,
            offsets: v,
            change: None,
            t_end: 180.0,
        },
        Run {
            circle: false,
            name: "square, V, earth axes",
            axes: FormationAxes::Earth,
            offsets: v,
            change: None,
            t_end: 240.0,
        },
        Run {
            circle: false,
            name: "square, V, leader axes",
            axes: FormationAxes::Leader,
            offsets: v,
            change: None,
            t_end: 240.0,
        },
        Run {
            circle: false,
            name: "square, V to line abreast at 80 s, earth axes",
            axes: FormationAxes::Earth,
            offsets: v,
            change: Some((80.0, abreast)),
            t_end: 240.0,
        },
        Run {
            circle: false,
            name: "square, V behind to V ahead at 80 s, leader axes",
            axes: FormationAxes::Leader,
            offsets: v,
            change: Some((80.0, [[0.0, 0.0], [5.0, -4.0], [5.0, 4.0], [10.0, 0.0]])),
            t_end: 240.0,
        },
    ] {
        fly(&run);
    }
}
