//! The adaptive laws of eqs 48-50 (diagonal, **R**, docs/control.md) with the projection of rhohat.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::UavGains;

/// rhohat, chat, dhat per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultEstimates {
    pub rho_hat: Vector3<f64>,
    pub c_hat: Vector3<f64>,
    pub d_hat: Vector3<f64>,
}

impl Default for FaultEstimates {
    /// Initial rhohat = 1, chat = dhat = 0.
    fn default() -> Self {
        Self {
            rho_hat: Vector3::repeat(1.0),
            c_hat: Vector3::zeros(),
            d_hat: Vector3::zeros(),
        }
    }
}

/// Projection of a value onto [lo, hi]: the estimate never leaves the interval, and the
/// update that pushes it outward at a bound is dropped.
#[inline]
pub fn project(value: f64, lo: f64, hi: f64) -> f64 {
    value.clamp(lo, hi)
}

impl FaultEstimates {
    /// One Euler step of
    /// eq 48: d(rhohat)/dt = G_rho s ⊙ F - S_rho (rhohat - rho_0), projected onto
    /// [rho_min, rho_max];
    /// eq 49: d(chat)/dt = G_c s - S_c chat;
    /// eq 50: d(dhat)/dt = G_d s - S_d dhat.
    /// `s` is the velocity error (eq 44) or Case 3's sliding variable, `force` the regressor
    /// of eq 48: the applied F, or what [`crate::config::RhoRegressor`] makes of it.
    pub fn update(
        &mut self,
        dt: f64,
        s: &Vector3<f64>,
        force: &Vector3<f64>,
        g: &UavGains,
        rho_0: f64,
    ) {
        let d_rho = s.component_mul(force) * g.g_rho - (self.rho_hat.add_scalar(-rho_0)) * g.s_rho;
        let d_c = s * g.g_c - self.c_hat * g.s_c;
        let d_d = s * g.g_d - self.d_hat * g.s_d;
        let next = Self {
            rho_hat: (self.rho_hat + d_rho * dt).map(|r| project(r, g.rho_min, g.rho_max)),
            c_hat: self.c_hat + d_c * dt,
            d_hat: self.d_hat + d_d * dt,
        };
        // A non-finite update (from a non-finite input) is dropped, never stored.
        if next
            .rho_hat
            .iter()
            .chain(next.c_hat.iter())
            .chain(next.d_hat.iter())
            .all(|x| x.is_finite())
        {
            *self = next;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_hand_values() {
        assert_eq!(project(0.1, 0.2, 2.0), 0.2);
        assert_eq!(project(2.5, 0.2, 2.0), 2.0);
        assert_eq!(project(0.9, 0.2, 2.0), 0.9);
    }

    #[test]
    fn update_hand_values() {
        let g = UavGains::default();
        let mut e = FaultEstimates::default();
        let s = Vector3::new(0.0, 0.0, -1.0);
        let f = Vector3::new(0.0, 0.0, 10.0);
        e.update(0.01, &s, &f, &g, 1.0);
        // rho_z: 1 + 0.01 (0.05 * -10 - 0.001 * 0) = 0.995.
        assert!((e.rho_hat.z - 0.995).abs() < 1e-15);
        assert!((e.c_hat.z + 0.01 * 0.5).abs() < 1e-15);
        assert!((e.d_hat.z + 0.01).abs() < 1e-15);
        // rho_0 = 0 (paper): the sigma-modification pulls towards zero.
        let mut p = FaultEstimates::default();
        p.update(0.01, &Vector3::zeros(), &Vector3::zeros(), &g, 0.0);
        assert!((p.rho_hat.x - (1.0 - 0.01 * 0.001)).abs() < 1e-15);
    }

    #[test]
    fn projection_holds_rho_hat_inside_its_interval() {
        let g = UavGains::default();
        let mut e = FaultEstimates::default();
        for _ in 0..10_000 {
            e.update(
                0.01,
                &Vector3::repeat(-10.0),
                &Vector3::repeat(10.0),
                &g,
                0.0,
            );
        }
        assert_eq!(e.rho_hat, Vector3::repeat(g.rho_min));
        for _ in 0..10_000 {
            e.update(
                0.01,
                &Vector3::repeat(10.0),
                &Vector3::repeat(10.0),
                &g,
                0.0,
            );
        }
        assert_eq!(e.rho_hat, Vector3::repeat(g.rho_max));
    }

    #[test]
    fn nonfinite_input_leaves_the_estimates_unchanged() {
        let g = UavGains::default();
        let mut e = FaultEstimates::default();
        let before = e;
        e.update(
            0.01,
            &Vector3::new(f64::NAN, 0.0, 0.0),
            &Vector3::zeros(),
            &g,
            1.0,
        );
        assert_eq!(e, before);
    }
}
