//! The environment the vehicles move in, and the actuator faults injected into them.
//!
//! * Ocean current V_c(t) (inertial north/east, m/s): the USV position-loop disturbance of the
//!   USV kinematics of docs/control.md (the paper's eq 4 has none).
//! * USV body force disturbance delta(t) (N, N, N m) of the USV dynamics (eq 6), plus waves as a
//!   sum of sinusoids added to it. Wave phases not given are drawn once from the seed.
//! * UAV wind force d_w(t) (N, north/east/up) of the UAV dynamics (eq 10).
//! * Sea state of a real rig (off in the paper scenario): the boats roll and pitch on the
//!   waves ([`WaveMotion`], reported in ATTITUDE; the dynamics stay 3-DOF), and a mean wave
//!   drift force (world axes) pushes them, which with little sideways drag opens a growing
//!   gap between heading and course.
//! * Faults with onset times: before the onset the healthy value applies.
//!
//! Everything is a plain `pub` field so it can be changed at run time; every type is serde.

use nalgebra::{SVector, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// One sinusoidal term `amplitude[k] sin(omega t + phase[k])` per axis k.
///
/// A cosine is a sine with phase pi/2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sinusoid<const N: usize> {
    /// Amplitude per axis (unit of the signal).
    pub amplitude: SVector<f64, N>,
    /// Angular frequency (rad/s).
    pub omega_rad_s: f64,
    /// Phase per axis (rad).
    pub phase_rad: SVector<f64, N>,
}

impl<const N: usize> Sinusoid<N> {
    /// A term with the same phase on every axis.
    pub fn new(amplitude: SVector<f64, N>, omega_rad_s: f64, phase_rad: f64) -> Self {
        Self {
            amplitude,
            omega_rad_s,
            phase_rad: SVector::<f64, N>::repeat(phase_rad),
        }
    }

    /// Value at time t.
    ///
    /// Rationale: the sines are most of the plant's cost; an axis with zero amplitude
    /// contributes a zero (its sine is not evaluated), and axes with the same phase (bit for
    /// bit) share one sine: the same values as `amplitude[k] sin(omega t + phase[k])` per
    /// axis, but for the sign of a zero.
    pub fn value(&self, t: f64) -> SVector<f64, N> {
        let mut sines = SVector::<f64, N>::zeros();
        let mut out = SVector::<f64, N>::zeros();
        for k in 0..N {
            let a = self.amplitude[k];
            if a == 0.0 {
                continue;
            }
            let phase = self.phase_rad[k];
            let shared = (0..k).find(|&j| {
                self.amplitude[j] != 0.0 && self.phase_rad[j].to_bits() == phase.to_bits()
            });
            sines[k] = match shared {
                Some(j) => sines[j],
                None => (self.omega_rad_s * t + phase).sin(),
            };
            out[k] = a * sines[k];
        }
        out
    }

    /// Time derivative at time t.
    pub fn rate(&self, t: f64) -> SVector<f64, N> {
        SVector::<f64, N>::from_fn(|k, _| {
            self.amplitude[k] * self.omega_rad_s * (self.omega_rad_s * t + self.phase_rad[k]).cos()
        })
    }
}

/// A vector signal: a constant plus a sum of sinusoids.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Signal<const N: usize> {
    /// Constant part.
    pub constant: SVector<f64, N>,
    /// Sinusoidal terms (may be empty).
    #[serde(default)]
    pub terms: Vec<Sinusoid<N>>,
}

impl<const N: usize> Default for Signal<N> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const N: usize> Signal<N> {
    /// The zero signal.
    pub fn zero() -> Self {
        Self::constant(SVector::<f64, N>::zeros())
    }

    /// A constant signal.
    pub fn constant(value: SVector<f64, N>) -> Self {
        Self {
            constant: value,
            terms: Vec::new(),
        }
    }

    /// Value at time t (no allocation).
    pub fn value(&self, t: f64) -> SVector<f64, N> {
        self.terms
            .iter()
            .fold(self.constant, |acc, term| acc + term.value(t))
    }

    /// Time derivative at time t.
    pub fn rate(&self, t: f64) -> SVector<f64, N> {
        self.terms
            .iter()
            .fold(SVector::<f64, N>::zeros(), |acc, term| acc + term.rate(t))
    }
}

/// Planar signal (the ocean current).
pub type Signal2 = Signal<2>;
/// Three-axis signal (USV force disturbance, UAV wind).
pub type Signal3 = Signal<3>;

/// One wave component as configured: body-frame force amplitude per axis (N, N, N m),
/// angular frequency, and an optional phase (drawn from the seed when absent).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveSpec {
    /// Force amplitude per body axis (surge N, sway N, yaw N m).
    pub amplitude: Vector3<f64>,
    /// Angular frequency (rad/s).
    pub omega_rad_s: f64,
    /// Phase (rad), the same on every axis; `None` draws one uniformly in [0, 2 pi) from the seed.
    #[serde(default)]
    pub phase_rad: Option<f64>,
}

/// The configuration an [`Environment`] is built from (TOML-friendly: wave phases optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct EnvironmentConfig {
    /// Ocean current V_c (north, east), m/s.
    #[serde(default)]
    pub current: Signal2,
    /// USV body force disturbance delta (surge N, sway N, yaw N m), without waves.
    #[serde(default)]
    pub usv_disturbance: Signal3,
    /// Wave components added to delta.
    #[serde(default)]
    pub waves: Vec<WaveSpec>,
    /// UAV wind force d_w (north, east, up), N.
    #[serde(default)]
    pub wind: Signal3,
    /// Roll and pitch of the boats on the waves (none: level).
    #[serde(default)]
    pub wave_motion: Option<WaveMotion>,
    /// Mean wave drift force on every boat, world axes (north, east), N.
    #[serde(default)]
    pub wave_drift_n: Vector2<f64>,
}

/// The boats' rolling and pitching on the waves: roll = roll_rad sin(omega t + phi_k),
/// pitch = pitch_rad cos(omega t + phi_k), phi_k per boat from the seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WaveMotion {
    /// Roll amplitude (rad).
    pub roll_rad: f64,
    /// Pitch amplitude (rad).
    pub pitch_rad: f64,
    /// Angular frequency (rad/s).
    pub omega_rad_s: f64,
}

impl WaveMotion {
    /// Roll, pitch and their rates of boat `k` at `t` (rad, rad/s), `seed` the environment's.
    pub fn attitude(&self, t: f64, k: usize, seed: u64) -> (Vector2<f64>, Vector2<f64>) {
        // Per-boat phase: the golden angle apart, offset by the seed (deterministic).
        let phi = (k as f64) * 2.399_963_229_728_653 + (seed % 1000) as f64 * 0.001 * TAU;
        let a = self.omega_rad_s * t + phi;
        let (s, c) = a.sin_cos();
        let w = self.omega_rad_s;
        (
            Vector2::new(self.roll_rad * s, self.pitch_rad * c),
            Vector2::new(self.roll_rad * w * c, -self.pitch_rad * w * s),
        )
    }
}

impl EnvironmentConfig {
    /// The sea of a real ArduPilot SITL rig (the motorboat with SIM_WAVE_ENABLE): boats roll
    /// and pitch by about 0.05 deg over tens of seconds (ArduPilot's motorboat at rest reads
    /// roll 0.01..0.11 deg, pitch 0.00..0.10 deg), and a 0.05 N mean drift force (east)
    /// that, with the rig hull's sway damping, opens the heading-course gap the rig shows
    /// (about 2.6 deg after 30 s and 12 deg after 300 s at 2 m/s).
    pub fn rig() -> Self {
        Self {
            wave_motion: Some(WaveMotion {
                roll_rad: 0.05_f64.to_radians(),
                pitch_rad: 0.05_f64.to_radians(),
                omega_rad_s: TAU / 40.0,
            }),
            wave_drift_n: Vector2::new(0.0, 0.05),
            ..Self::default()
        }
    }

    /// The paper scenario's environment (docs/control.md): V_c = [0.1, -0.05],
    /// delta(t) = [0.6 + 0.1 sin 0.3t, -0.4 + 0.1 cos 0.3t, 0.1 sin 0.2t], d_w = [0.05, -0.05,
    /// -0.05], no waves. The current and delta are "not given" by the paper (docs/control.md's values).
    pub fn paper() -> Self {
        Self {
            current: Signal2::constant(Vector2::new(0.1, -0.05)),
            usv_disturbance: paper_usv_disturbance(),
            waves: Vec::new(),
            wind: Signal3::constant(Vector3::new(0.05, -0.05, -0.05)),
            wave_motion: None,
            wave_drift_n: Vector2::zeros(),
        }
    }
}

/// delta(t) = [0.6 + 0.1 sin 0.3t, -0.4 + 0.1 cos 0.3t, 0.1 sin 0.2t] as constant + sinusoids
/// (the cosine is a sine with phase pi/2).
pub fn paper_usv_disturbance() -> Signal3 {
    Signal3 {
        constant: Vector3::new(0.6, -0.4, 0.0),
        terms: vec![
            Sinusoid {
                amplitude: Vector3::new(0.1, 0.1, 0.0),
                omega_rad_s: 0.3,
                phase_rad: Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
            },
            Sinusoid::new(Vector3::new(0.0, 0.0, 0.1), 0.2, 0.0),
        ],
    }
}

/// The environment shared by all vehicles, with wave phases resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Environment {
    /// Seed the wave phases were drawn from.
    pub seed: u64,
    /// Ocean current V_c (north, east), m/s.
    pub current: Signal2,
    /// USV body force disturbance delta without waves.
    pub usv_disturbance: Signal3,
    /// Waves, phases resolved, added to delta.
    pub waves: Vec<Sinusoid<3>>,
    /// UAV wind force d_w (north, east, up), N.
    pub wind: Signal3,
    /// Roll and pitch of the boats on the waves.
    #[serde(default)]
    pub wave_motion: Option<WaveMotion>,
    /// Mean wave drift force on every boat, world axes (north, east), N.
    #[serde(default)]
    pub wave_drift_n: Vector2<f64>,
}

impl Environment {
    /// A calm environment: no current, no disturbance, no waves, no wind.
    pub fn calm() -> Self {
        Self::default()
    }

    /// Builds the environment; wave phases not given are drawn from `seed`, once, here.
    pub fn new(config: &EnvironmentConfig, seed: u64) -> Self {
        let mut env = Self {
            seed,
            current: config.current.clone(),
            usv_disturbance: config.usv_disturbance.clone(),
            waves: Vec::new(),
            wind: config.wind.clone(),
            wave_motion: config.wave_motion,
            wave_drift_n: config.wave_drift_n,
        };
        env.set_waves(&config.waves);
        env
    }

    /// Replaces the waves; missing phases are drawn from `self.seed` in component order, so the
    /// same specs and seed always give the same phases.
    pub fn set_waves(&mut self, specs: &[WaveSpec]) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.waves = specs
            .iter()
            .map(|spec| {
                let phase = match spec.phase_rad {
                    Some(p) => p,
                    None => rng.gen_range(0.0..std::f64::consts::TAU),
                };
                Sinusoid::new(spec.amplitude, spec.omega_rad_s, phase)
            })
            .collect();
    }

    /// V_c(t), north/east (m/s).
    pub fn current_at(&self, t: f64) -> Vector2<f64> {
        self.current.value(t)
    }

    /// dV_c/dt (m/s^2).
    pub fn current_rate_at(&self, t: f64) -> Vector2<f64> {
        self.current.rate(t)
    }

    /// delta(t) + waves(t), body axes (N, N, N m).
    pub fn usv_force_at(&self, t: f64) -> Vector3<f64> {
        self.waves
            .iter()
            .fold(self.usv_disturbance.value(t), |acc, w| acc + w.value(t))
    }

    /// d_w(t), north/east/up (N).
    pub fn wind_at(&self, t: f64) -> Vector3<f64> {
        self.wind.value(t)
    }

    /// Everything the dynamics read of the environment at `t`, evaluated once.
    pub fn sample(&self, t: f64) -> EnvSample {
        EnvSample {
            current: self.current_at(t),
            usv_force: self.usv_force_at(t),
            usv_drift: self.wave_drift_n,
            wind: self.wind_at(t),
        }
    }

    /// Samples at RK4's three distinct stage times t, t + dt/2 and t + dt.
    ///
    /// Rationale: the environment is shared by every vehicle, and its sinusoids cost more than
    /// the dynamics; evaluating it three times per step instead of four times per vehicle
    /// halved the plant's share of the 30-s run (docs/performance.md).
    pub fn stage_samples(&self, t: f64, dt: f64) -> [EnvSample; 3] {
        self.stage_samples_from(self.sample(t), t, dt)
    }

    /// [`Environment::stage_samples`] with the sample at `t` already taken (`now`).
    pub fn stage_samples_from(&self, now: EnvSample, t: f64, dt: f64) -> [EnvSample; 3] {
        [now, self.sample(t + 0.5 * dt), self.sample(t + dt)]
    }
}

/// The environment at one instant, as the vehicle dynamics read it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvSample {
    /// V_c (north, east), m/s.
    pub current: Vector2<f64>,
    /// delta + waves, body axes (N, N, N m).
    pub usv_force: Vector3<f64>,
    /// Mean wave drift force, world axes (north, east), N.
    pub usv_drift: Vector2<f64>,
    /// d_w (north, east, up), N.
    pub wind: Vector3<f64>,
}

/// A fault with an onset time: `value` applies from `onset_s` on, the healthy value before.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fault<T> {
    /// The faulty value.
    pub value: T,
    /// Onset time (s, plant time).
    pub onset_s: f64,
}

impl<T: Copy> Fault<T> {
    /// A fault active from `onset_s`.
    pub fn new(value: T, onset_s: f64) -> Self {
        Self { value, onset_s }
    }

    /// The value in force at time t given the healthy value.
    pub fn at(&self, t: f64, healthy: T) -> T {
        if t >= self.onset_s {
            self.value
        } else {
            healthy
        }
    }

    /// Whether the fault is active at time t.
    pub fn active(&self, t: f64) -> bool {
        t >= self.onset_s
    }
}

/// A per-axis efficiency fault (1 = healthy); the default is healthy.
pub type EfficiencyFault = Fault<Vector3<f64>>;

impl Fault<Vector3<f64>> {
    /// Efficiency 1 on every axis (no fault).
    pub fn healthy_efficiency() -> Self {
        Self::new(Vector3::repeat(1.0), 0.0)
    }

    /// Zero bias on every axis (no fault).
    pub fn healthy_bias() -> Self {
        Self::new(Vector3::zeros(), 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_delta_matches_closed_form() {
        let env = Environment::new(&EnvironmentConfig::paper(), 1);
        for &t in &[0.0, 0.7, 3.3, 12.0, 29.9] {
            let d = env.usv_force_at(t);
            let f: f64 = t;
            let want = Vector3::new(
                0.6 + 0.1 * (0.3 * f).sin(),
                -0.4 + 0.1 * (0.3 * f).cos(),
                0.1 * (0.2 * f).sin(),
            );
            assert!((d - want).norm() < 1e-14, "t = {t}: {d} vs {want}");
        }
        assert_eq!(env.current_at(5.0), Vector2::new(0.1, -0.05));
        assert_eq!(env.wind_at(5.0), Vector3::new(0.05, -0.05, -0.05));
    }

    #[test]
    fn sinusoid_value_is_the_closed_form_bit_for_bit() {
        let terms = [
            Sinusoid {
                amplitude: Vector3::new(0.1, 0.1, 0.0),
                omega_rad_s: 0.3,
                phase_rad: Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
            },
            Sinusoid {
                amplitude: Vector3::new(0.2, -0.3, 0.4),
                omega_rad_s: 1.7,
                phase_rad: Vector3::new(0.5, 0.5, 2.0),
            },
        ];
        for term in terms {
            for t in [0.0, 0.005, 1.3, 29.995] {
                let v = term.value(t);
                for k in 0..3 {
                    let want = term.amplitude[k] * (term.omega_rad_s * t + term.phase_rad[k]).sin();
                    assert!(v[k] == want, "t {t} axis {k}: {} vs {want}", v[k]);
                }
            }
        }
    }

    #[test]
    fn signal_rate_is_derivative() {
        let s = paper_usv_disturbance();
        let t = 1.3;
        let h = 1e-6;
        let fd = (s.value(t + h) - s.value(t - h)) / (2.0 * h);
        assert!((fd - s.rate(t)).norm() < 1e-9);
    }

    #[test]
    fn fault_onset() {
        let f = Fault::new(Vector3::repeat(0.9), 2.0);
        assert_eq!(f.at(1.999, Vector3::repeat(1.0)), Vector3::repeat(1.0));
        assert_eq!(f.at(2.0, Vector3::repeat(1.0)), Vector3::repeat(0.9));
        assert!(!f.active(0.0) && f.active(5.0));
    }

    #[test]
    fn wave_phases_come_from_seed() {
        let specs = [
            WaveSpec {
                amplitude: Vector3::new(0.2, 0.1, 0.01),
                omega_rad_s: 0.8,
                phase_rad: None,
            },
            WaveSpec {
                amplitude: Vector3::new(0.1, 0.0, 0.0),
                omega_rad_s: 1.3,
                phase_rad: Some(0.5),
            },
        ];
        let cfg = EnvironmentConfig {
            waves: specs.to_vec(),
            ..Default::default()
        };
        let a = Environment::new(&cfg, 7);
        let b = Environment::new(&cfg, 7);
        let c = Environment::new(&cfg, 8);
        assert_eq!(a, b);
        assert_ne!(a.waves[0].phase_rad, c.waves[0].phase_rad);
        assert_eq!(a.waves[1].phase_rad, Vector3::repeat(0.5));
        assert_eq!(c.waves[1].phase_rad, Vector3::repeat(0.5));
    }

    #[test]
    fn config_roundtrips_through_json() {
        let cfg = EnvironmentConfig::paper();
        let s = serde_json::to_string(&cfg).unwrap();
        let back: EnvironmentConfig = serde_json::from_str(&s).unwrap();
        assert_eq!(cfg, back);
    }
}
