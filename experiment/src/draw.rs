//! The random scenario (`--scenario random`, and every run of `--monte-carlo`): the paper's
//! experiment with its uncertain quantities drawn from one seed.
//!
//! [`ScenarioDraw::new`] draws, from `ChaCha8Rng::seed_from_u64(seed)` in a fixed order:
//!
//! * every USV's initial error: a length uniform in [0, [`MAX_INITIAL_ERROR_M`]] and a
//!   direction uniform on the circle, from its desired point at t = 0 (the leader's is
//!   eta_r(0); a follower's is the *placed* leader plus its offset, as eq 17 uses the measured
//!   leader); headings and the leader's surge as in the paper;
//! * the USV force disturbance delta(t) = c + a ⊙ sin(omega t + phi): constants uniform in
//!   +-[`DELTA_CONSTANT_MAX`], amplitudes uniform in [0, [`DELTA_AMPLITUDE_MAX`]], phases
//!   uniform in [0, 2 pi), the paper's frequencies (0.3, 0.3, 0.2 rad/s);
//! * the ocean current: a speed uniform in [0, [`CURRENT_MAX_M_S`]], a direction uniform;
//! * the UAV wind force: uniform in +-[`WIND_MAX_N`] per axis;
//! * the UAV faults from t = 0: rho uniform in [[`RHO_MIN`], 1] and c uniform in
//!   +-[`BIAS_MAX_N`] per axis.
//!
//! Rationale for the ranges: twice the paper's values for the disturbances and the current
//! (the paper's delta constants are 0.6 and -0.4 N, its amplitudes 0.1, its current 0.11 m/s,
//! its wind 0.05 N), the fault ranges and the 20 m of the issue.
//!
//! [`run_seed`] derives run i's seed of a Monte-Carlo from the master seed: the first word of
//! ChaCha8 stream i of that seed, so that every run is reproducible on its own as
//! `simulate --scenario random --seed <run seed>`.

use std::f64::consts::TAU;

use nalgebra::{Vector2, Vector3};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sitl_plant::environment::{EnvironmentConfig, Sinusoid};
use sitl_plant::{Fault, PaperScenario, Signal2, Signal3, UavFaults};

/// Largest initial distance of a USV from its desired point (m).
pub const MAX_INITIAL_ERROR_M: f64 = 20.0;
/// Largest magnitude of delta's constant part per axis (N, N, N m).
pub const DELTA_CONSTANT_MAX: [f64; 3] = [1.2, 0.8, 0.2];
/// Largest amplitude of delta's sinusoid per axis (N, N, N m).
pub const DELTA_AMPLITUDE_MAX: [f64; 3] = [0.2, 0.2, 0.2];
/// delta's angular frequencies per axis (rad/s): the paper's.
pub const DELTA_OMEGA: [f64; 3] = [0.3, 0.3, 0.2];
/// Largest current speed (m/s).
pub const CURRENT_MAX_M_S: f64 = 0.2;
/// Largest UAV wind force per axis (N).
pub const WIND_MAX_N: f64 = 0.1;
/// Smallest UAV actuator efficiency drawn.
pub const RHO_MIN: f64 = 0.5;
/// Largest UAV actuator bias per axis (N).
pub const BIAS_MAX_N: f64 = 0.2;

/// The seed of run `index` of the Monte-Carlo of `master`.
pub fn run_seed(master: u64, index: u64) -> u64 {
    let mut rng = ChaCha8Rng::seed_from_u64(master);
    rng.set_stream(index);
    rng.next_u64()
}

/// Whether the draw of `seed` has the actuator limits on (its first draw).
pub fn drawn_saturation(seed: u64) -> bool {
    ChaCha8Rng::seed_from_u64(seed).gen_bool(0.5)
}

/// Everything drawn for one random scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioDraw {
    pub seed: u64,
    /// Each USV's initial error from its desired point (north, east), m, leader first.
    pub initial_errors: Vec<Vector2<f64>>,
    pub delta_constant: Vector3<f64>,
    pub delta_amplitude: Vector3<f64>,
    pub delta_phase: Vector3<f64>,
    pub current: Vector2<f64>,
    pub wind: Vector3<f64>,
    pub rho: Vector3<f64>,
    pub bias: Vector3<f64>,
    pub saturation: bool,
}

fn symmetric(rng: &mut ChaCha8Rng, max: f64) -> f64 {
    rng.gen_range(-max..=max)
}

impl ScenarioDraw {
    /// The draw of `seed` for `usv_count` USVs.
    pub fn new(seed: u64, usv_count: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let saturation = rng.gen_bool(0.5);
        let initial_errors = (0..usv_count)
            .map(|_| {
                let r = rng.gen_range(0.0..=MAX_INITIAL_ERROR_M);
                let a = rng.gen_range(0.0..TAU);
                Vector2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let delta_constant = Vector3::from_fn(|k, _| symmetric(&mut rng, DELTA_CONSTANT_MAX[k]));
        let delta_amplitude = Vector3::from_fn(|k, _| rng.gen_range(0.0..=DELTA_AMPLITUDE_MAX[k]));
        let delta_phase = Vector3::from_fn(|_, _| rng.gen_range(0.0..TAU));
        let speed = rng.gen_range(0.0..=CURRENT_MAX_M_S);
        let heading = rng.gen_range(0.0..TAU);
        let current = Vector2::new(speed * heading.cos(), speed * heading.sin());
        let wind = Vector3::from_fn(|_, _| symmetric(&mut rng, WIND_MAX_N));
        let rho = Vector3::from_fn(|_, _| rng.gen_range(RHO_MIN..=1.0));
        let bias = Vector3::from_fn(|_, _| symmetric(&mut rng, BIAS_MAX_N));
        Self {
            seed,
            initial_errors,
            delta_constant,
            delta_amplitude,
            delta_phase,
            current,
            wind,
            rho,
            bias,
            saturation,
        }
    }

    /// The largest initial error over the USVs (m).
    pub fn max_initial_error(&self) -> f64 {
        self.initial_errors
            .iter()
            .map(|e| e.norm())
            .fold(0.0, f64::max)
    }

    /// The environment of the draw.
    pub fn environment(&self) -> EnvironmentConfig {
        let (a, p) = (self.delta_amplitude, self.delta_phase);
        EnvironmentConfig {
            current: Signal2::constant(self.current),
            usv_disturbance: Signal3 {
                constant: self.delta_constant,
                terms: vec![
                    Sinusoid {
                        amplitude: Vector3::new(a.x, a.y, 0.0),
                        omega_rad_s: DELTA_OMEGA[0],
                        phase_rad: Vector3::new(p.x, p.y, 0.0),
                    },
                    Sinusoid {
                        amplitude: Vector3::new(0.0, 0.0, a.z),
                        omega_rad_s: DELTA_OMEGA[2],
                        phase_rad: Vector3::new(0.0, 0.0, p.z),
                    },
                ],
            },
            wind: Signal3::constant(self.wind),
            ..EnvironmentConfig::paper()
        }
    }

    /// Applies the draw to `scenario` (whose offsets and reference0 are the controller's):
    /// the starts, the environment and the UAV faults.
    pub fn apply(&self, scenario: &mut PaperScenario) {
        scenario.seed = self.seed;
        scenario.env = self.environment();
        scenario.initial_error_m = None;
        let leader = scenario.reference0 + self.initial_errors.first().copied().unwrap_or_default();
        for (i, start) in scenario.usv_starts.iter_mut().enumerate() {
            let offset = if i == 0 {
                Vector2::zeros()
            } else {
                scenario.offsets.get(i).copied().unwrap_or_default()
            };
            let e = self.initial_errors.get(i).copied().unwrap_or_default();
            let p = if i == 0 { leader } else { leader + offset + e };
            start.x = p.x;
            start.y = p.y;
        }
        scenario.uav_faults = UavFaults {
            efficiency: Fault::new(self.rho, 0.0),
            bias: Fault::new(self.bias, 0.0),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_in_range() {
        let a = ScenarioDraw::new(42, 4);
        assert_eq!(a, ScenarioDraw::new(42, 4));
        assert_ne!(a, ScenarioDraw::new(43, 4));
        for s in 0..200 {
            let d = ScenarioDraw::new(s, 4);
            assert!(d.max_initial_error() <= MAX_INITIAL_ERROR_M);
            assert!(d.rho.iter().all(|r| (RHO_MIN..=1.0).contains(r)));
            assert!(d.bias.iter().all(|c| c.abs() <= BIAS_MAX_N));
            assert!(d.current.norm() <= CURRENT_MAX_M_S + 1e-12);
        }
        assert_ne!(run_seed(1, 0), run_seed(1, 1));
        assert_ne!(run_seed(1, 0), run_seed(2, 0));
        assert_eq!(run_seed(7, 3), run_seed(7, 3));
        for s in 0..50 {
            assert_eq!(drawn_saturation(s), ScenarioDraw::new(s, 4).saturation);
        }
    }

    #[test]
    fn apply_places_each_usv_its_error_from_its_desired_point() {
        let d = ScenarioDraw::new(5, 4);
        let mut s = PaperScenario::paper(0);
        d.apply(&mut s);
        let leader = s.usv_starts[0].xy();
        assert!((leader - s.reference0 - d.initial_errors[0]).norm() < 1e-12);
        for i in 1..4 {
            let desired = leader + s.offsets[i];
            let e = s.usv_starts[i].xy() - desired;
            assert!((e - d.initial_errors[i]).norm() < 1e-12);
        }
        assert_eq!(s.uav_faults.efficiency.value, d.rho);
    }
}
