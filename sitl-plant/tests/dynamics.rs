//! World-level tests of the plant: determinism, the paper scenario, the initial-error placement,
//! scaling to 100 boats, and the `FormationPlant` interface the experiment loop uses.

use controller::experiment::FormationPlant;
use controller::types::{FormationCommand, FormationMeasurement, UavCommand, UsvCommand};
use nalgebra::{Vector2, Vector3};
use sitl_plant::environment::WaveSpec;
use sitl_plant::scenario::{
    initial_error_starts, FleetLayout, FleetScenario, PaperScenario, PAPER_OFFSETS,
    PAPER_REFERENCE_AT_0, PAPER_USV_STARTS,
};
use sitl_plant::uav::UavInput;
use sitl_plant::World;

fn wavy_paper(seed: u64) -> World {
    let mut s = PaperScenario::paper(seed);
    s.env.waves = vec![
        WaveSpec {
            amplitude: Vector3::new(0.3, 0.2, 0.05),
            omega_rad_s: 0.9,
            phase_rad: None,
        },
        WaveSpec {
            amplitude: Vector3::new(0.1, 0.15, 0.02),
            omega_rad_s: 1.7,
            phase_rad: None,
        },
    ];
    s.build()
}

fn drive(world: &mut World, steps: usize) {
    for k in 0..steps {
        for i in 0..world.usvs.len() {
            let tau = Vector3::new(1.0 + 0.1 * i as f64, 0.2, 0.05 * (k as f64 * 0.01).sin());
            world.set_usv_force(i, tau).unwrap();
        }
        world
            .set_uav_input(UavInput::Force(Vector3::new(0.1, -0.1, 10.8)))
            .unwrap();
        world.step(0.005);
    }
}

fn bits(world: &World) -> Vec<u64> {
    let mut out = vec![world.t.to_bits()];
    for u in &world.usvs {
        out.extend(
            u.state
                .eta
                .iter()
                .chain(u.state.nu.iter())
                .map(|x| x.to_bits()),
        );
    }
    if let Some(uav) = &world.uav {
        out.extend(
            uav.state
                .p
                .iter()
                .chain(uav.state.v.iter())
                .map(|x| x.to_bits()),
        );
    }
    out
}

#[test]
fn same_seed_is_bit_identical_different_seed_differs() {
    let mut a = wavy_paper(42);
    let mut b = wavy_paper(42);
    let mut c = wavy_paper(43);
    drive(&mut a, 1000);
    drive(&mut b, 1000);
    drive(&mut c, 1000);
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
    // Only the USVs feel the waves; they are what differs.
    assert_ne!(a.usvs[0].state.eta, c.usvs[0].state.eta);
}

#[test]
fn paper_scenario_values() {
    let w = PaperScenario::paper(0).build();
    assert_eq!(w.usvs.len(), 4);
    for (usv, start) in w.usvs.iter().zip(PAPER_USV_STARTS) {
        assert_eq!(usv.state.eta, Vector3::from(start));
    }
    assert_eq!(w.usvs[0].state.nu, Vector3::new(0.5, 0.0, 0.0));
    assert_eq!(w.usvs[1].state.nu, Vector3::zeros());
    assert_eq!(w.usvs[0].params.mass, Vector3::new(20.0, 15.0, 5.0));
    assert_eq!(w.usvs[0].params.damping, Vector3::new(2.0, 1.5, 0.8));
    let uav = w.uav.as_ref().unwrap();
    assert_eq!(uav.state.p, Vector3::new(2.0, 2.0, 5.0));
    assert_eq!(uav.state.v, Vector3::new(0.0, 0.0, -0.5));
    assert!(!uav.params.ground);
    let truth = w.truth();
    assert_eq!(truth.uav_rho, Vector3::repeat(0.9));
    assert_eq!(truth.uav_bias, Vector3::repeat(0.05));
    let m = w.usv_measurement(0).unwrap();
    assert!((m.vel_ne - Vector2::new(0.6, -0.05)).norm() < 1e-15);
    let d = w.usv_true_disturbance(0).unwrap();
    assert_eq!(d.current_ne, Vector2::new(0.1, -0.05));
    assert!((d.accel_body - Vector3::new(0.6 / 20.0, -0.3 / 15.0, 0.0)).norm() < 1e-15);
    assert!(w.usv_measurement(4).is_none());
}

#[test]
fn initial_error_places_every_usv_e_from_its_desired_point() {
    let starts: Vec<Vector2<f64>> = PAPER_USV_STARTS
        .iter()
        .map(|s| Vector2::new(s[0], s[1]))
        .collect();
    let offsets: Vec<Vector2<f64>> = PAPER_OFFSETS.iter().map(|o| Vector2::from(*o)).collect();
    let r0 = Vector2::from(PAPER_REFERENCE_AT_0);
    for e in [1.0, 5.0, 20.0, 100.0] {
        let placed = initial_error_starts(e, &starts, &offsets, r0);
        assert_eq!(placed.len(), 4);
        assert!(((placed[0] - r0).norm() - e).abs() < 1e-12 * e.max(1.0));
        // The leader lies towards its paper start, [0, 0]: on the -x side of eta_r(0).
        assert!((placed[0] - Vector2::new(5.0 - e, 0.0)).norm() < 1e-12 * e);
        for i in 1..4 {
            let desired = placed[0] + offsets[i];
            let err = placed[i] - desired;
            assert!(
                (err.norm() - e).abs() < 1e-12 * e.max(1.0),
                "E = {e}, i = {i}"
            );
            // Along the paper's initial error direction.
            let paper_err = starts[i] - (starts[0] + offsets[i]);
            assert!((err.normalize() - paper_err.normalize()).norm() < 1e-12);
        }
        // Through the scenario too, headings kept.
        let w = PaperScenario::with_initial_error(0, e).build();
        for (usv, p) in w.usvs.iter().zip(&placed) {
            assert_eq!(usv.state.eta.xy(), *p);
            assert_eq!(usv.state.eta.z, 0.0);
        }
    }
}

#[test]
fn initial_error_zero_paper_error_goes_plus_x() {
    let starts = [Vector2::new(5.0, 0.0), Vector2::new(6.0, 0.0)];
    let offsets = [Vector2::zeros(), Vector2::new(1.0, 0.0)];
    let placed = initial_error_starts(2.0, &starts, &offsets, Vector2::new(5.0, 0.0));
    assert_eq!(placed[0], Vector2::new(7.0, 0.0));
    assert_eq!(placed[1], Vector2::new(10.0, 0.0));
}

#[test]
fn hundred_boats_step_and_stay_finite() {
    let mut fleet = FleetScenario::new(100);
    fleet.layout = FleetLayout::Grid { columns: 10 };
    fleet.spacing_m = 3.0;
    fleet.env = sitl_plant::EnvironmentConfig::paper();
    fleet.env.waves = vec![WaveSpec {
        amplitude: Vector3::new(0.3, 0.2, 0.05),
        omega_rad_s: 0.9,
        phase_rad: None,
    }];
    let mut w = fleet.build();
    assert_eq!(w.usvs.len(), 100);
    assert_eq!(w.usvs[99].state.eta.xy(), Vector2::new(27.0, 27.0));
    let uav = w.uav.as_ref().unwrap();
    assert!(uav.params.ground && uav.on_ground());
    assert_eq!(uav.state.p, Vector3::new(-5.0, 0.0, 0.0));
    drive(&mut w, 2000);
    assert!(w.is_finite());
    assert!((w.t - 10.0).abs() < 1e-9);
}

#[test]
fn formation_plant_interface() {
    let mut w = PaperScenario::paper(1).build();
    assert_eq!(w.usv_count(), 4);
    let mut m = FormationMeasurement::default();
    w.measure(&mut m);
    assert_eq!(m.usvs.len(), 4);
    assert_eq!(m.t, 0.0);
    assert_eq!(m.uav.p, Vector3::new(2.0, 2.0, 5.0));
    let tau = Vector3::new(1.0, -0.5, 0.1);
    let cmd = FormationCommand {
        usvs: vec![
            UsvCommand {
                tau,
                ..Default::default()
            };
            4
        ],
        uav: UavCommand {
            force: Vector3::new(0.0, 0.0, 9.8),
            ..Default::default()
        },
    };
    FormationPlant::step(&mut w, 0.005, &cmd);
    assert_eq!(w.usvs[2].tau, tau);
    assert_eq!(
        w.uav.as_ref().unwrap().input,
        UavInput::Force(Vector3::new(0.0, 0.0, 9.8))
    );
    w.measure(&mut m);
    assert!((m.t - 0.005).abs() < 1e-15);
    for (i, usv) in m.usvs.iter().enumerate() {
        assert_eq!(*usv, w.usv_measurement(i).unwrap());
    }
    // The measured acceleration is that of the dynamics under the held input.
    let a0 = m.usvs[1].acc_ne;
    let v0 = m.usvs[1].vel_ne;
    let h = 1e-5;
    w.step(h);
    let v1 = w.usv_measurement(1).unwrap().vel_ne;
    assert!(((v1 - v0) / h - a0).norm() < 1e-4);
}

#[test]
fn attitude_input_through_the_world() {
    let mut w = FleetScenario::new(1).build();
    w.set_uav_input(UavInput::Attitude {
        roll: 0.0,
        pitch: -0.1,
        yaw: 0.5,
        thrust: 12.0,
    })
    .unwrap();
    for _ in 0..400 {
        w.step(0.005);
    }
    let m = w.uav_measurement().unwrap();
    assert!(m.p.z > 0.5, "lifted off");
    assert!((m.yaw - 0.5).abs() < 1e-6);
    // Nose down facing yaw 0.5: moving along heading 0.5.
    let heading = m.v.y.atan2(m.v.x);
    assert!((heading - 0.5).abs() < 0.05, "{heading}");
    let mut none = World::default();
    assert!(none
        .set_uav_input(UavInput::Force(Vector3::zeros()))
        .is_err());
    assert!(none.set_usv_force(0, Vector3::zeros()).is_err());
    assert!(none.uav_measurement().is_none());
}

#[test]
fn scenarios_roundtrip_through_toml() {
    let paper = PaperScenario::with_initial_error(3, 5.0);
    let s = toml::to_string(&paper).unwrap();
    let back: PaperScenario = toml::from_str(&s).unwrap();
    assert_eq!(paper, back);
    let mut fleet = FleetScenario::new(9);
    fleet.layout = FleetLayout::Grid { columns: 3 };
    let s = toml::to_string(&fleet).unwrap();
    let back: FleetScenario = toml::from_str(&s).unwrap();
    assert_eq!(fleet, back);
    // A world (the run-time state) serialises too.
    let w = wavy_paper(5);
    let s = serde_json::to_string(&w).unwrap();
    let back: World = serde_json::from_str(&s).unwrap();
    assert_eq!(w, back);
}

#[test]
fn closed_loop_with_the_paper_controller_stays_finite() {
    use controller::{Formation, FormationConfig, Profile, UavCase};
    let Ok(mut formation) = Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1))
    else {
        panic!("paper config rejected");
    };
    let mut world = PaperScenario::paper(0).build();
    let mut worst = 0.0f64;
    controller::experiment::run(&mut world, &mut formation, 0.005, 400, |s| {
        worst = worst.max(s.command.uav.force.norm());
    });
    assert!(world.is_finite());
    assert!(worst.is_finite());
}
