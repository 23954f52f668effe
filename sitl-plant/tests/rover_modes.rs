//! The boats' modes as ArduPilot Rover (boat frame) runs them (docs/plant-fidelity.md):
//! GUIDED with no target and after its targets time out loiters at the stopping point,
//! LOITER holds position without pilot input, HOLD cuts the motors and drifts, RTL drives
//! home and loiters there. A synchronous plant in a 0.2 m/s current across the boat's
//! heading (it faces north, the current sets east), driven like a ground station.

mod common;

use common::sim::{config, local_ned, Sim, POSITION, VELOCITY};
use mavlink::dialects::ardupilotmega::RoverMode;
use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::PlantConfig;
use sitl_plant::environment::EnvironmentConfig;
use sitl_plant::Signal2;

const GUIDED: u32 = RoverMode::ROVER_MODE_GUIDED as u32;
const LOITER: u32 = RoverMode::ROVER_MODE_LOITER as u32;
const HOLD: u32 = RoverMode::ROVER_MODE_HOLD as u32;
const RTL: u32 = RoverMode::ROVER_MODE_RTL as u32;

/// LOIT_RADIUS (2 m) and a little: how far a loitering boat may be from its point.
const LOITERING_M: f64 = 3.0;

/// One boat (facing north) in a 0.2 m/s current to the east, armed in `mode`.
fn boat_in_current(mode: u32) -> Sim {
    let mut sim = Sim::new(PlantConfig {
        environment: EnvironmentConfig {
            current: Signal2::constant(Vector2::new(0.0, 0.2)),
            ..Default::default()
        },
        ..config(1, false)
    });
    sim.run(1.0);
    sim.set_mode(0, mode);
    sim.arm(0);
    sim
}

/// The boat's greatest distance from `point` over `seconds`.
fn farthest(sim: &mut Sim, point: Vector3<f64>, seconds: f64) -> f64 {
    let mut far: f64 = 0.0;
    let end = sim.t() + seconds;
    sim.run_until(seconds + 1.0, |s| {
        far = far.max((s.status(0).position.xy() - point.xy()).norm());
        s.t() >= end
    });
    far
}

#[test]
fn rover_guided_without_a_target_loiters_at_its_stopping_point() {
    let mut sim = boat_in_current(GUIDED);
    let p0 = sim.status(0).position;
    let far = farthest(&mut sim, p0, 120.0);
    assert!(
        far < LOITERING_M,
        "loitered within {far:.2} m over 2 minutes"
    );
    assert!(sim.status(0).armed && sim.status(0).mode == GUIDED);
}

#[test]
fn rover_guided_target_time_out_loiters_at_the_stopping_point() {
    let mut sim = boat_in_current(GUIDED);
    let north = local_ned(1, VELOCITY, [0.0; 3], [1.5, 0.0, 0.0]);
    for _ in 0..100 {
        sim.send(0, &north);
        sim.run(0.1);
    }
    let s = sim.status(0);
    assert!(s.velocity.x > 1.2, "driving north: {:?}", s.velocity);
    // The last target times out after 3 s; the boat then loiters where it stops (a speed of
    // 0 on its heading would leave it to the current).
    sim.run(2.8);
    assert!(sim.status(0).velocity.x > 1.0, "the target still in force");
    sim.run(10.0);
    let stopped = sim.status(0).position;
    let far = farthest(&mut sim, stopped, 120.0);
    assert!(far < LOITERING_M, "loitered within {far:.2} m");
}

#[test]
fn rover_loiter_holds_position_without_pilot_input_and_hold_drifts() {
    let mut sim = boat_in_current(LOITER);
    let p0 = sim.status(0).position;
    let far = farthest(&mut sim, p0, 120.0);
    assert!(far < LOITERING_M, "LOITER within {far:.2} m over 2 minutes");

    let mut sim = boat_in_current(HOLD);
    let p0 = sim.status(0).position;
    sim.run(60.0);
    let s = sim.status(0);
    let drift = s.position - p0;
    assert!(s.armed, "HOLD keeps it armed");
    assert!(
        (drift.y - 12.0).abs() < 1.0 && drift.x.abs() < 1.0,
        "HOLD drifts with the current: {drift:?}"
    );
    let tau = sim.plant.world.usvs[0].tau;
    assert_eq!(tau, Vector3::zeros(), "throttle and steering cut");
}

#[test]
fn rover_rtl_drives_home_then_loiters() {
    let mut sim = boat_in_current(GUIDED);
    let home = sim.plant.autopilot(0).and_then(|a| a.home).expect("home");
    let origin = sim
        .plant
        .autopilot(0)
        .and_then(|a| a.origin)
        .expect("origin");
    let out = home + Vector3::new(0.0, 30.0, 0.0) - origin;
    sim.send(
        0,
        &local_ned(1, POSITION, [out.x as f32, out.y as f32, 0.0], [0.0; 3]),
    );
    sim.run(40.0);
    let p = sim.status(0).position;
    assert!(
        (p.xy() - (home.xy() + Vector2::new(0.0, 30.0))).norm() < LOITERING_M + 2.0,
        "reached 30 m east of home (within WP_RADIUS), loitering there: {p:?}"
    );
    sim.set_mode(0, RTL);
    assert!(
        sim.run_until(60.0, |s| (s.status(0).position.xy() - home.xy()).norm()
            < 2.0),
        "home"
    );
    let far = farthest(&mut sim, home, 120.0);
    assert!(
        far < LOITERING_M + 2.0,
        "loiters at home: within {far:.2} m"
    );
    assert_eq!(sim.status(0).mode, RTL);
}
