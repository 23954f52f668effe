//! The first-order command filter of eqs 42-43: tau_f d(alpha_f)/dt + alpha_f = alpha,
//! alpha_f(0) = alpha(0).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandFilter {
    pub tau_f: f64,
    pub alpha_f: Option<Vector3<f64>>,
}

impl CommandFilter {
    pub fn new(tau_f: f64) -> Self {
        Self {
            tau_f,
            alpha_f: None,
        }
    }

    /// Eq 42: alpha_f and d(alpha_f)/dt = (alpha - alpha_f)/tau_f for the input `alpha`
    /// (alpha_f starts at alpha on the first call).
    pub fn output(&mut self, alpha: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let af = *self.alpha_f.get_or_insert(*alpha);
        (af, (alpha - af) / self.tau_f)
    }

    /// Advances the filter over `dt` with `alpha` held: the exact solution of eq 42, stable
    /// for any dt.
    pub fn advance(&mut self, dt: f64, alpha: &Vector3<f64>) {
        if let Some(af) = self.alpha_f.as_mut() {
            let decay = (-dt / self.tau_f).exp();
            *af = alpha + (*af - alpha) * decay;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_its_input_and_decays_at_tau() {
        let mut f = CommandFilter::new(0.1);
        let a0 = Vector3::new(1.0, 2.0, 3.0);
        let (af, daf) = f.output(&a0);
        assert_eq!(af, a0);
        assert_eq!(daf, Vector3::zeros());
        // Step to zero: after one tau the output is e^-1 of the start.
        let zero = Vector3::zeros();
        for _ in 0..20 {
            f.advance(0.005, &zero);
        }
        let (af, daf) = f.output(&zero);
        assert!((af - a0 * (-1f64).exp()).norm() < 1e-12);
        assert!((daf + af / 0.1).norm() < 1e-12);
    }
}
