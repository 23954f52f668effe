//! The USV disturbance observers.
//!
//! * [`TrackingErrorObserver`]: the paper's eqs 27-28, an integrator of the *tracking error*
//!   (`paper` profile).
//! * [`PredictionObserver`]: the `improved` profile's fixed-time disturbance observer driven by
//!   the *model prediction error* (**I**, docs/control.md): its error dynamics contain neither the control
//!   input nor the tracking error, so its transient does not depend on the initial error.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::config::PredictionObserverGains;
use crate::sig::sig_v;

/// Eqs 27-28: d(dhat)/dt = g1 sig^beta1(e) + g2 sig^beta2(e), e the loop's tracking error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackingErrorObserver<const N: usize> {
    pub d_hat: SVector<f64, N>,
    pub g1: f64,
    pub g2: f64,
    pub beta1: f64,
    pub beta2: f64,
}

impl<const N: usize> TrackingErrorObserver<N> {
    pub fn new(g1: f64, g2: f64, mu: f64) -> Self {
        Self {
            d_hat: SVector::zeros(),
            g1,
            g2,
            beta1: 1.0 + 0.5 * mu,
            beta2: 1.0 - 0.5 * mu,
        }
    }

    /// Eq 27 / 28: d(dhat)/dt for the tracking error `e`.
    pub fn rate(&self, e: &SVector<f64, N>) -> SVector<f64, N> {
        sig_v(e, self.beta1) * self.g1 + sig_v(e, self.beta2) * self.g2
    }

    /// Integrates dhat over `dt` with the rate of [`Self::rate`] (forward Euler).
    pub fn advance(&mut self, dt: f64, rate: &SVector<f64, N>) {
        self.d_hat += rate * dt;
    }
}

/// Fixed-time disturbance observer on a measured state x with model dx/dt = f + d:
///
/// dxhat/dt = f + dhat + l1 sig^beta1(x - xhat) + l2 sig^beta2(x - xhat),
/// d(dhat)/dt = l3 sig^(2 beta1 - 1)(x - xhat) + l4 sig^(2 beta2 - 1)(x - xhat).
///
/// `f` is the model's prediction from the *applied* input (after saturation), so the
/// observer cannot wind up while the actuators saturate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PredictionObserver<const N: usize> {
    pub x_hat: SVector<f64, N>,
    pub d_hat: SVector<f64, N>,
    /// d(dhat)/dt of the last update (a feed-forward term of the virtual law's derivative).
    pub d_hat_rate: SVector<f64, N>,
    pub gains: PredictionObserverGains,
    pub beta1: f64,
    pub beta2: f64,
    initialised: bool,
}

impl<const N: usize> PredictionObserver<N> {
    pub fn new(gains: PredictionObserverGains, mu: f64) -> Self {
        Self {
            x_hat: SVector::zeros(),
            d_hat: SVector::zeros(),
            d_hat_rate: SVector::zeros(),
            gains,
            beta1: 1.0 + 0.5 * mu,
            beta2: 1.0 - 0.5 * mu,
            initialised: false,
        }
    }

    /// Starts the observer on the first measurement (zero prediction error, dhat = 0).
    pub fn initialise(&mut self, x: &SVector<f64, N>) {
        if !self.initialised {
            self.x_hat = *x;
            self.initialised = true;
        }
    }

    /// Reads the prediction error of the measurement `x` and sets the estimate's rate.
    pub fn correct(&mut self, x: &SVector<f64, N>) -> SVector<f64, N> {
        self.initialise(x);
        let g = &self.gains;
        let err = x - self.x_hat;
        self.d_hat_rate =
            sig_v(&err, 2.0 * self.beta1 - 1.0) * g.l3 + sig_v(&err, 2.0 * self.beta2 - 1.0) * g.l4;
        err
    }

    /// Propagates xhat and dhat over `dt` with the model prediction `f` of the applied input.
    pub fn predict(&mut self, dt: f64, err: &SVector<f64, N>, f: &SVector<f64, N>) {
        let g = &self.gains;
        let x_rate = f + self.d_hat + sig_v(err, self.beta1) * g.l1 + sig_v(err, self.beta2) * g.l2;
        self.x_hat += x_rate * dt;
        self.d_hat += self.d_hat_rate * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn tracking_error_observer_rate_hand_value() {
        let o = TrackingErrorObserver::<2>::new(1.0, 1.0, 0.5);
        // beta1 = 1.25, beta2 = 0.75: 16^1.25 + 16^0.75 = 32 + 8.
        let r = o.rate(&Vector2::new(16.0, -16.0));
        assert!((r - Vector2::new(40.0, -40.0)).norm() < 1e-12);
    }

    #[test]
    fn prediction_observer_converges_to_a_constant_disturbance() {
        // x' = f + d with f = -x, d = 0.7; explicit Euler truth at the same rate.
        let mut o = PredictionObserver::<1>::new(PredictionObserverGains::default(), 0.5);
        let d = 0.7;
        let dt = 0.005;
        let mut x = nalgebra::SVector::<f64, 1>::new(2.0);
        for _ in 0..1000 {
            let err = o.correct(&x);
            let f = -x;
            o.predict(dt, &err, &f);
            x += (f + nalgebra::SVector::<f64, 1>::new(d)) * dt;
        }
        assert!((o.d_hat[0] - d).abs() < 1e-3, "dhat = {}", o.d_hat[0]);
    }
}
