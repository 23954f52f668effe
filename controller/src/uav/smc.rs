//! Case 3: a fixed-time sliding-mode controller without PPC. The paper gives no law; this is
//! the standard non-singular design docs/control.md asks for:
//!
//! * sliding variable sigma = de/dt + l1 sig^1.5(e) + l2 phi(e), with phi a C1-patched
//!   sig^0.5: phi(e) = sig^0.5(e) for |e| >= e0, and (3/2) e0^(-1/2) e - (1/2) e0^(-3/2) e|e|
//!   inside (value and slope match at |e| = e0; phi' stays bounded, so no singularity);
//! * reaching law d(sigma)/dt = -k1 sig^1.5(sigma) - k2 sig^0.5(sigma) - k3 sgn(sigma)
//!   (the sgn term is what chatters);
//! * the same adaptive laws (48-50) with s replaced by sigma.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::adaptive::FaultEstimates;
use super::transform::transform;
use super::{Call, LawInput, LawOutput};
use crate::config::{SmcGains, UavGains, UavModel};
use crate::sig::{sgn, sig};

/// phi(e): sig^0.5 patched to a C1 odd polynomial on |e| < e0.
pub fn phi(e: f64, e0: f64) -> f64 {
    if e.abs() >= e0 {
        sig(e, 0.5)
    } else {
        1.5 / e0.sqrt() * e - 0.5 / (e0 * e0.sqrt()) * e * e.abs()
    }
}

/// d(phi)/de.
pub fn phi_slope(e: f64, e0: f64) -> f64 {
    if e.abs() >= e0 {
        0.5 / e.abs().sqrt()
    } else {
        1.5 / e0.sqrt() - e.abs() / (e0 * e0.sqrt())
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SmcLaw {
    pub smc: SmcGains,
    pub gains: UavGains,
    pub model: UavModel,
    pub estimates: FaultEstimates,
}

impl SmcLaw {
    pub fn new(smc: SmcGains, gains: UavGains, model: UavModel) -> Self {
        Self {
            smc,
            gains,
            model,
            estimates: FaultEstimates::default(),
        }
    }

    pub fn control(&mut self, x: &LawInput, env: &Call, delta: f64) -> LawOutput {
        let g = &self.smc;
        let m = self.model.mass;
        let de = x.v - x.target_v;
        let mut sigma = Vector3::zeros();
        let mut reach = Vector3::zeros();
        let mut shape_rate = Vector3::zeros();
        let mut velocity = Vector3::zeros();
        for k in 0..3 {
            let e = x.e[k];
            let shape = g.l1[k] * sig(e, 1.5) + g.l2[k] * phi(e, g.phi_eps);
            sigma[k] = de[k] + shape;
            // The velocity at which sigma = 0, for the `velocity` actuation profile.
            velocity[k] = x.target_v[k] - shape;
            reach[k] = -g.k1[k] * sig(sigma[k], 1.5)
                - g.k2[k] * sig(sigma[k], 0.5)
                - g.k3[k] * sgn(sigma[k]);
            // d/dt (l1 sig^1.5(e) + l2 phi(e)) = (1.5 l1 |e|^0.5 + l2 phi'(e)) de/dt.
            shape_rate[k] =
                (1.5 * g.l1[k] * e.abs().sqrt() + g.l2[k] * phi_slope(e, g.phi_eps)) * de[k];
        }
        // m d2e/dt2 = rho F + c + d - m g e3 - m a_target: choose F so that
        // d(sigma)/dt = reach.
        let est = &self.estimates;
        let bracket = (reach + x.target_a - shape_rate) * m - est.c_hat - est.d_hat
            + Vector3::new(0.0, 0.0, m * self.model.g);
        // Reported against the same funnel and path as Case 1 (it does not use them).
        let (p, dp) = env.funnel.eval(x.t);
        let (y, _, _) = env.path.eval(x.t);
        LawOutput {
            force: bracket.component_div(&est.rho_hat),
            velocity,
            s: sigma,
            alpha: Vector3::zeros(),
            funnel: p,
            path: y,
            transformed: transform(&x.e, &y, &p, &dp, delta),
        }
    }

    pub fn advance(
        &mut self,
        dt: f64,
        out: &LawOutput,
        applied: &Vector3<f64>,
        rho_0: f64,
        freeze: bool,
    ) {
        if !freeze {
            self.estimates
                .update(dt, &out.s, applied, &self.gains, rho_0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi_is_c1_at_the_patch() {
        let e0 = 0.01;
        for &s in &[1.0, -1.0] {
            let at = s * e0;
            assert!((phi(at * (1.0 - 1e-12), e0) - sig(at, 0.5)).abs() < 1e-9);
            assert!((phi_slope(at * (1.0 - 1e-12), e0) - 0.5 / e0.sqrt()).abs() < 1e-6);
        }
        assert_eq!(phi(0.0, e0), 0.0);
        // Slope at 0: 1.5 / sqrt(e0) = 15.
        assert!((phi_slope(0.0, e0) - 15.0).abs() < 1e-12);
        let h = 1e-7;
        let fd = (phi(0.004 + h, e0) - phi(0.004 - h, e0)) / (2.0 * h);
        assert!((fd - phi_slope(0.004, e0)).abs() < 1e-5);
    }
}

#[cfg(test)]
mod law_tests {
    use super::*;
    use crate::config::FunnelParams;

    #[test]
    fn on_target_at_rest_the_law_is_gravity_compensation() {
        let mut l = SmcLaw::new(
            SmcGains::default(),
            UavGains::default(),
            UavModel::default(),
        );
        let x = LawInput {
            t: 0.0,
            e: Vector3::zeros(),
            v: Vector3::zeros(),
            target_v: Vector3::zeros(),
            target_a: Vector3::zeros(),
        };
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        assert!((out.force - Vector3::new(0.0, 0.0, 9.8)).norm() < 1e-12);
    }

    /// sigma = de/dt + l1 sig^1.5(e) + l2 phi(e); at e = [1, 0, 0], v = 0:
    /// sigma_x = 1 + 1.5 = 2.5, reach = -2 * 2.5^1.5 - 2 * 2.5^0.5 - 0.3, shape rate 0,
    /// F_x = m reach.
    #[test]
    fn hand_values() {
        let mut l = SmcLaw::new(
            SmcGains::default(),
            UavGains::default(),
            UavModel::default(),
        );
        let x = LawInput {
            t: 0.0,
            e: Vector3::new(1.0, 0.0, 0.0),
            v: Vector3::zeros(),
            target_v: Vector3::zeros(),
            target_a: Vector3::zeros(),
        };
        let env = Call::start(0.0, &x.e, &FunnelParams::default());
        let out = l.control(&x, &env, 1.0);
        assert!((out.s.x - 2.5).abs() < 1e-12);
        let reach = -2.0 * 2.5f64.powf(1.5) - 2.0 * 2.5f64.sqrt() - 0.3;
        assert!((out.force.x - reach).abs() < 1e-12);
        assert!((out.velocity.x + 2.5).abs() < 1e-12);
    }
}
