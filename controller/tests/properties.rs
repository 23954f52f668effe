//! Property: no finite input ever yields a non-finite command (docs/control.md, the guards **R**), in every
//! case and profile, with and without limits, over many steps from arbitrary states.

use controller::types::{FormationCommand, FormationMeasurement, UavMeasurement, UsvMeasurement};
use controller::{Formation, FormationConfig, Profile, UavCase};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

/// Finite values over many orders of magnitude, extremes included.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -10.0..10.0f64,
        -1e4..1e4f64,
        (-300i32..300).prop_map(|e| 10f64.powi(e)),
        (-300i32..300).prop_map(|e| -(10f64.powi(e))),
        Just(0.0),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(f64::MIN_POSITIVE),
    ]
}

fn v2() -> impl Strategy<Value = Vector2<f64>> {
    (finite(), finite()).prop_map(|(a, b)| Vector2::new(a, b))
}

fn v3() -> impl Strategy<Value = Vector3<f64>> {
    (finite(), finite(), finite()).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn usv() -> impl Strategy<Value = UsvMeasurement> {
    (v3(), v3(), v2(), v2()).prop_map(|(eta, nu, vel_ne, acc_ne)| UsvMeasurement {
        eta,
        nu,
        vel_ne,
        acc_ne,
    })
}

fn measurement() -> impl Strategy<Value = FormationMeasurement> {
    (
        0.0..100.0f64,
        prop::collection::vec(usv(), 4),
        v3(),
        v3(),
        finite(),
    )
        .prop_map(|(t, usvs, p, v, yaw)| FormationMeasurement {
            t,
            usvs,
            uav: UavMeasurement { p, v, yaw },
        })
}

fn all_finite(c: &FormationCommand) -> bool {
    let usv_ok = c.usvs.iter().all(|u| {
        u.tau
            .iter()
            .chain(u.v_body.iter())
            .chain(u.v_ne.iter())
            .all(|x| x.is_finite())
            && u.psi_d.is_finite()
    });
    usv_ok
        && c.uav
            .force
            .iter()
            .chain(c.uav.velocity.iter())
            .all(|x| x.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn finite_inputs_give_finite_commands(
        seq in prop::collection::vec(measurement(), 1..6),
        case in prop_oneof![Just(UavCase::Case1), Just(UavCase::Case2), Just(UavCase::Case3)],
        profile in prop_oneof![Just(Profile::Paper), Just(Profile::Improved)],
        saturation in any::<bool>(),
    ) {
        let mut config = FormationConfig::paper(profile, case);
        config.saturation = saturation;
        let mut f = Formation::new(config).expect("valid");
        let mut cmd = FormationCommand::default();
        let mut t = 0.0;
        for mut m in seq {
            // Time moves forward, as it does on a vehicle.
            t += m.t * 1e-2;
            m.t = t;
            f.step(0.005, &m, &mut cmd);
            prop_assert!(all_finite(&cmd), "non-finite command {cmd:?} for {m:?}");
        }
    }

    /// After arbitrary finite inputs, a sane measurement still yields a finite command: no
    /// internal state was poisoned.
    #[test]
    fn states_are_never_poisoned(m in measurement()) {
        let mut f = Formation::new(FormationConfig::paper(Profile::Improved, UavCase::Case1))
            .expect("valid");
        let mut cmd = FormationCommand::default();
        f.step(0.005, &m, &mut cmd);
        let sane = FormationMeasurement {
            t: m.t + 0.005,
            usvs: vec![UsvMeasurement::default(); 4],
            uav: UavMeasurement { p: Vector3::new(0.0, 0.0, 5.0), ..Default::default() },
        };
        f.step(0.005, &sane, &mut cmd);
        prop_assert!(all_finite(&cmd));
    }
}

#[test]
fn nan_measurements_give_the_safe_command() {
    let mut f =
        Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
    let mut cmd = FormationCommand::default();
    let m = FormationMeasurement {
        t: 0.0,
        usvs: vec![
            UsvMeasurement {
                eta: Vector3::new(f64::NAN, 0.0, 0.0),
                ..Default::default()
            };
            4
        ],
        uav: UavMeasurement {
            p: Vector3::new(0.0, f64::INFINITY, 5.0),
            ..Default::default()
        },
    };
    f.step(0.005, &m, &mut cmd);
    assert!(all_finite(&cmd));
    assert!(cmd.usvs.iter().all(|u| u.tau == Vector3::zeros()));
    // The UAV holds altitude on the model: m g / rhohat_z = 9.8 N up.
    assert!((cmd.uav.force - Vector3::new(0.0, 0.0, 9.8)).norm() < 1e-12);
}
