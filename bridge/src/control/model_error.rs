//! What the copter's model misses, measured: the Smith predictor (`control::predictor`)
//! carries a delayed sample forward with the law's own model (eq 10 with the last step's
//! estimates: m dv/dt = rhohat ⊙ F + chat + dhat - m g e3). Where those estimates are off,
//! so is the prediction, and the law's velocity error `s` is then taken on the prediction:
//! the adaptive laws (eqs 48-50) integrate the prediction's own error and drift further.
//! On z the weight amplifies it: F_z is about m g, so a small error in rhohat_z is a large
//! error in the predicted acceleration (figures: docs/reliability.md, "Lossy links").
//!
//! [`ModelError`] breaks that loop with the samples themselves: between two consecutive
//! samples of the copter (dated on its own clock) the model, fed the forces that acted
//! then, predicts a velocity change; the measured change less the predicted one, per
//! second, is what the model misses. Its low-pass mean is added over the prediction's
//! horizon. It depends on samples and sent forces only, never on the prediction, so it
//! cannot feed itself; with the estimates right it is zero.

use nalgebra::Vector3;

/// The time constant of the mean (s): many sample periods (10-20 ms), so one frame's
/// rounding of its millisecond stamp averages out; well below the seconds over which the
/// estimates drift.
pub const MODEL_ERROR_TAU_S: f64 = 0.5;

/// Two samples further apart than this (s) are not compared: too many frames were lost
/// between them for the forces of the interval to be known well (and the force history
/// holds only the prediction's horizon).
pub const MODEL_ERROR_MAX_GAP_S: f64 = 0.2;

/// Bound of the mean (m/s^2): an estimate of what the model misses beyond twice gravity
/// is a measurement fault, not a model error.
pub const MODEL_ERROR_MAX: f64 = 2.0 * 9.81;

/// The mean acceleration the copter's model misses (measured less modelled, m/s^2, the
/// controller's axes).
#[derive(Debug, Clone, Default)]
pub struct ModelError {
    /// The last sample compared: its stamp on the vehicle's clock (ms), velocity.
    last: Option<(u32, Vector3<f64>)>,
    acc: Vector3<f64>,
}

impl ModelError {
    /// The current mean.
    pub fn acc(&self) -> Vector3<f64> {
        self.acc
    }

    /// A sample stamped `boot_ms` with velocity `v`. `modelled(dt)` is the model's velocity
    /// change over the `dt` seconds that end at this sample (None: not known, and the pair
    /// is not compared). A sample already seen (same stamp) changes nothing; a vehicle that
    /// stamps nothing (0) is not compared.
    pub fn update(
        &mut self,
        boot_ms: u32,
        v: Vector3<f64>,
        modelled: impl FnOnce(f64) -> Option<Vector3<f64>>,
    ) {
        if boot_ms == 0 || !v.iter().all(|x| x.is_finite()) {
            self.last = None;
            return;
        }
        let previous = self.last.replace((boot_ms, v));
        let Some((ms0, v0)) = previous else { return };
        if boot_ms == ms0 {
            return;
        }
        // An older stamp (a restart) or a long gap: start again from this sample.
        let dt = f64::from(boot_ms.wrapping_sub(ms0)) / 1000.0;
        if boot_ms < ms0 || dt > MODEL_ERROR_MAX_GAP_S {
            return;
        }
        let Some(dv_model) = modelled(dt) else { return };
        let raw = ((v - v0) - dv_model) / dt;
        if !raw.iter().all(|x| x.is_finite()) {
            return;
        }
        let a = dt / (MODEL_ERROR_TAU_S + dt);
        self.acc += (raw - self.acc) * a;
        let n = self.acc.norm();
        if n > MODEL_ERROR_MAX {
            self.acc *= MODEL_ERROR_MAX / n;
        }
    }

    /// Forgets the samples and the mean (a new run).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A copter that accelerates 1 m/s^2 upward more than its model says, sampled every
    /// 10 ms: the mean approaches 1 m/s^2 with the filter's time constant.
    #[test]
    fn a_constant_miss_is_measured() {
        let mut e = ModelError::default();
        let mut v = Vector3::zeros();
        let modelled = Vector3::new(0.2, 0.0, 0.0);
        for k in 1..=300u32 {
            e.update(10 * k, v, |dt| Some(modelled * dt / 0.01));
            v += modelled + Vector3::new(0.0, 0.0, 0.01);
        }
        // 3 s = 6 time constants: within 0.3 % of 1 m/s^2.
        let a = e.acc();
        assert!((a.z - 1.0).abs() < 3e-3 && a.x.abs() < 1e-9, "{a}");
    }

    #[test]
    fn a_sample_seen_again_a_gap_or_no_model_changes_nothing() {
        let mut e = ModelError::default();
        e.update(100, Vector3::zeros(), |_| Some(Vector3::zeros()));
        e.update(110, Vector3::new(0.0, 0.0, 0.1), |_| Some(Vector3::zeros()));
        let after_one = e.acc();
        assert!(after_one.z > 0.0);
        // The same stamp again (the sample read by the next tick).
        e.update(110, Vector3::new(0.0, 0.0, 5.0), |_| Some(Vector3::zeros()));
        assert_eq!(e.acc(), after_one);
        // No model for the interval.
        e.update(120, Vector3::new(0.0, 0.0, 5.0), |_| None);
        assert_eq!(e.acc(), after_one);
        // A gap longer than the bound.
        e.update(
            500,
            Vector3::new(0.0, 0.0, 50.0),
            |_| Some(Vector3::zeros()),
        );
        assert_eq!(e.acc(), after_one);
        // A restart (older stamp), a non-finite velocity, no stamp.
        e.update(
            10,
            Vector3::new(0.0, 0.0, -50.0),
            |_| Some(Vector3::zeros()),
        );
        e.update(20, Vector3::new(0.0, 0.0, f64::NAN), |_| {
            Some(Vector3::zeros())
        });
        e.update(0, Vector3::zeros(), |_| Some(Vector3::zeros()));
        e.update(0, Vector3::new(0.0, 0.0, 9.0), |_| Some(Vector3::zeros()));
        assert_eq!(e.acc(), after_one);
    }

    #[test]
    fn the_mean_is_bounded() {
        let mut e = ModelError::default();
        for k in 1..=1000u32 {
            e.update(10 * k, Vector3::new(0.0, 0.0, f64::from(k) * 10.0), |_| {
                Some(Vector3::zeros())
            });
        }
        assert!((e.acc().norm() - MODEL_ERROR_MAX).abs() < 1e-9);
    }
}
