//! The prescribed-performance law of section 3.2 (Cases 1 and 2).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::adaptive::FaultEstimates;
use super::filter::CommandFilter;
use super::transform::transform;
use super::{Call, LawInput, LawOutput};
use crate::config::{RhoRegressor, UavGains, UavModel};

/// Eqs 41-45 with the adaptive laws of eqs 48-50.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PpcLaw {
    pub gains: UavGains,
    pub model: UavModel,
    pub filter: CommandFilter,
    pub estimates: FaultEstimates,
    /// Case 2 holds the estimates at rhohat = 1, chat = dhat = 0.
    pub adapt: bool,
    /// What s multiplies in eq 48.
    #[serde(default)]
    pub rho_regressor: RhoRegressor,
    /// An axis whose |regressor| is below this (N) is not adapted by eq 48.
    #[serde(default)]
    pub rho_excitation_n: f64,
}

impl PpcLaw {
    pub fn new(gains: UavGains, model: UavModel, adapt: bool, rho_regressor: RhoRegressor) -> Self {
        Self {
            filter: CommandFilter::new(gains.tau_f),
            gains,
            model,
            estimates: FaultEstimates::default(),
            adapt,
            rho_regressor,
            rho_excitation_n: 0.0,
        }
    }

    /// The command of one step (before the limits) and the filter's input for `advance`.
    pub fn control(&mut self, x: &LawInput, env: &Call, delta: f64) -> LawOutput {
        let g = &self.gains;
        let m = self.model.mass;
        let (p, dp) = env.funnel.eval(x.t);
        let (y, dy, _) = env.path.eval(x.t);
        let tr = transform(&x.e, &y, &p, &dp, delta);
        // Eq 41: alpha = -K1 Psi^-1 z + dY/dt + Pi + [dp_c/dt; 0].
        let alpha = -g.k1.component_mul(&tr.z).component_div(&tr.r) + dy + tr.pi + x.target_v;
        // Eqs 42, 44.
        let (alpha_f, d_alpha_f) = self.filter.output(&alpha);
        let s = x.v - alpha_f;
        // Eq 45 with gravity inside the bracket (**R**, docs/control.md): F = rhohat^-1 ⊙ [...].
        let est = &self.estimates;
        let bracket = (-g.k2.component_mul(&s) + d_alpha_f) * m
            - est.c_hat
            - est.d_hat
            - tr.r.component_mul(&tr.z)
            + Vector3::new(0.0, 0.0, m * self.model.g);
        LawOutput {
            force: bracket.component_div(&est.rho_hat),
            velocity: alpha_f,
            s,
            alpha,
            funnel: p,
            path: y,
            transformed: tr,
        }
    }

    /// Advances the filter and, unless frozen, the adaptive laws with the applied force.
    pub fn advance(
        &mut self,
        dt: f64,
        out: &LawOutput,
        applied: &Vector3<f64>,
        rho_0: f64,
        freeze: bool,
    ) {
        self.filter.advance(dt, &out.alpha);
        if self.adapt && !freeze {
            let regressor = self.regressor(&out.s, applied);
            self.estimates
                .update(dt, &out.s, &regressor, &self.gains, rho_0);
        }
    }

    /// What s multiplies in eq 48 ([`RhoRegressor`]), from the applied force; zero on an
    /// axis below [`Self::rho_excitation_n`].
    fn regressor(&self, s: &Vector3<f64>, applied: &Vector3<f64>) -> Vector3<f64> {
        let r = match self.rho_regressor {
            RhoRegressor::Force => *applied,
            RhoRegressor::Feedforward => {
                let feedback = self.gains.k2.component_mul(s) * self.model.mass;
                applied + feedback.component_div(&self.estimates.rho_hat)
            }
        };
        r.map(|x| {
            if x.abs() < self.rho_excitation_n {
                0.0
            } else {
                x
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FunnelParams;

    fn law() -> PpcLaw {
        PpcLaw::new(
            UavGains::default(),
            UavModel::default(),
            true,
            RhoRegressor::Force,
        )
    }

    #[test]
    fn the_feedforward_regressor_is_the_force_less_its_feedback_on_s() {
        let mut l = law();
        l.estimates.rho_hat = Vector3::new(0.5, 1.0, 2.0);
        let s = Vector3::new(0.1, -0.2, 0.3);
        let applied = Vector3::new(1.0, 2.0, 9.8);
        assert_eq!(l.regressor(&s, &applied), applied);
        l.rho_regressor = RhoRegressor::Feedforward;
        // k2 = [8, 8, 4], m = 1: + [0.8 / 0.5, -1.6 / 1, 1.2 / 2].
        let want = applied + Vector3::new(1.6, -1.6, 0.6);
        assert!((l.regressor(&s, &applied) - want).norm() < 1e-12);
    }

    #[test]
    fn an_axis_below_the_excitation_is_not_adapted() {
        let mut l = law();
        l.rho_regressor = RhoRegressor::Feedforward;
        l.rho_excitation_n = 1.0;
        // x: 0.5 - 0.8 = -0.3 N, below 1 N; y: 2 + 1.6 = 3.6 N; z: 9.8 - 1.2 = 8.6 N.
        let s = Vector3::new(-0.1, 0.2, -0.3);
        let applied = Vector3::new(0.5, 2.0, 9.8);
        let r = l.regressor(&s, &applied);
        assert_eq!(r.x, 0.0);
        assert!(
            (r.y - 3.6).abs() < 1e-12 && (r.z - 8.6).abs() < 1e-12,
            "{r:?}"
        );
        // Through the adaptive law: rhohat_x only leaks (it is at rho_0, so it stays).
        let x = input(Vector3::zeros(), Vector3::zeros());
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        let before = l.estimates.rho_hat;
        l.advance(0.01, &LawOutput { s, ..out }, &applied, 1.0, false);
        assert_eq!(l.estimates.rho_hat.x, before.x);
        assert!(l.estimates.rho_hat.y != before.y && l.estimates.rho_hat.z != before.z);
    }

    fn input(e: Vector3<f64>, v: Vector3<f64>) -> LawInput {
        LawInput {
            t: 0.0,
            e,
            v,
            target_v: Vector3::zeros(),
            target_a: Vector3::zeros(),
        }
    }

    #[test]
    fn on_target_at_rest_the_law_is_gravity_compensation() {
        let mut l = law();
        let x = input(Vector3::zeros(), Vector3::zeros());
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        assert!((out.force - Vector3::new(0.0, 0.0, 9.8)).norm() < 1e-12);
        assert_eq!(out.s, Vector3::zeros());
    }

    /// e(0) = [1, 0, 0] at rest: Y(0) = e(0) so eps = z = 0 and Pi = 0; alpha = dY/dt(0) =
    /// -n e0 / T_c = [-2/3, 0, 0]; alpha_f = alpha; s = v - alpha_f = [2/3, 0, 0];
    /// F_x = m (-K2 s) = -8 * 2/3; F_z = m g.
    #[test]
    fn first_step_hand_values() {
        let mut l = law();
        let x = input(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros());
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        assert!((out.alpha - Vector3::new(-2.0 / 3.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((out.s - Vector3::new(2.0 / 3.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((out.force - Vector3::new(-16.0 / 3.0, 0.0, 9.8)).norm() < 1e-12);
        assert_eq!(out.funnel, Vector3::new(1.5, 0.5, 0.5));
    }

    /// The efficiency estimate divides the bracket (eq 45).
    #[test]
    fn rho_hat_scales_the_force() {
        let mut l = law();
        l.estimates.rho_hat = Vector3::repeat(0.5);
        let x = input(Vector3::zeros(), Vector3::zeros());
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        assert!((out.force.z - 19.6).abs() < 1e-12);
    }
}
