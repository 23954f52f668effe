//! The USV laws (section 3.1 and docs/control.md's "USV i"): fixed-time backstepping in three loops.
//!
//! * position loop (eqs 19-23): e_p, u_p, the desired body velocity v_d (eq 21) and its
//!   analytic derivative (**R**, docs/control.md);
//! * velocity loop (eqs 24-26): e_v, u_v and the surge/sway force (eq 25 with the coupling
//!   term of eq 56);
//! * yaw loop (**R**, docs/control.md; the paper defines none): the same backstepping form on the heading;
//! * observers: the paper's tracking-error integrators (eqs 27-28) or the improved
//!   prediction-error observer ([`observer`]).
//!
//! The profile picks the observers; the limits (**I**, docs/control.md) apply when `saturation` is on.
//!
//! With [`UsvOutput::SpeedTurnRate`] (the `velocity` profile of a Rover) the position loop
//! runs on a look-ahead point instead and commands a speed and a turn rate
//! ([`lookahead`]); the velocity and yaw loops are then the autopilot's.

pub mod lookahead;
pub mod observer;

use nalgebra::{Matrix2, Vector1, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::angle::wrap_angle;
use crate::config::{
    FormationConfig, LookaheadParams, Profile, UsvGains, UsvLimits, UsvModel, UsvOutput,
};
use crate::reference::{HeadingSample, ReferenceSample};
use crate::sig::{all_finite, sig, sig_dot, sig_smooth, sig_smooth_dot};
use crate::status::UsvStatus;
use crate::types::{UsvCommand, UsvMeasurement};
use observer::{PredictionObserver, TrackingErrorObserver};

/// Desired point p_di with its derivatives (eq 17), and the heading reference.
#[derive(Debug, Clone, Copy)]
pub struct UsvTarget {
    pub point: ReferenceSample,
    pub heading: HeadingSample,
}

/// R1(psi) of eq 22: body (surge, sway) to (north, east).
pub fn r1(psi: f64) -> Matrix2<f64> {
    let (s, c) = psi.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// d/dpsi of R1(psi)^T.
fn r1t_dpsi(psi: f64) -> Matrix2<f64> {
    let (s, c) = psi.sin_cos();
    Matrix2::new(-s, c, -c, -s)
}

/// C(nu) nu of eq 9: [-m22 v r, m11 u r, (m22 - m11) u v].
pub fn coriolis(mass: &Vector3<f64>, nu: &Vector3<f64>) -> Vector3<f64> {
    let (u, v, r) = (nu.x, nu.y, nu.z);
    Vector3::new(-mass.y * v * r, mass.x * u * r, (mass.y - mass.x) * u * v)
}

/// The observers of one profile.
#[derive(Debug, Clone, Serialize, Deserialize)]
enum Observers {
    /// Eqs 27-28 (and the yaw analogue of eq 28).
    Paper {
        position: TrackingErrorObserver<2>,
        velocity: TrackingErrorObserver<2>,
        yaw: TrackingErrorObserver<1>,
    },
    /// Prediction-error observers on p (model R1 [u, v]) and on nu (model eq 6).
    Improved {
        position: PredictionObserver<2>,
        velocity: PredictionObserver<3>,
    },
}

/// One USV's controller.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UsvController {
    model: UsvModel,
    gains: UsvGains,
    limits: Option<UsvLimits>,
    observers: Observers,
    /// Improved: the fractional powers a < 1 of the control terms use [`sig_smooth`] (and
    /// its exact derivative) instead of sig^a, removing the sampled limit cycle.
    smooth: bool,
    guarded: u64,
    /// What the law commands (force, or speed and turn rate).
    #[serde(default)]
    output: UsvOutput,
    #[serde(default)]
    lookahead: LookaheadParams,
    /// The look-ahead loop's filtered crab angle.
    #[serde(default)]
    crab: lookahead::Crab,
}

impl UsvController {
    pub fn new(c: &FormationConfig) -> Self {
        let g = c.usv_gains;
        let observers = match c.profile {
            Profile::Paper => Observers::Paper {
                position: TrackingErrorObserver::new(g.g_p1, g.g_p2, g.mu),
                velocity: TrackingErrorObserver::new(g.g_v1, g.g_v2, g.mu),
                yaw: TrackingErrorObserver::new(g.g_v1, g.g_v2, g.mu),
            },
            Profile::Improved => Observers::Improved {
                position: PredictionObserver::new(c.observer_gains, g.mu),
                velocity: PredictionObserver::new(c.observer_gains, g.mu),
            },
        };
        Self {
            model: c.usv_model,
            gains: g,
            limits: c.saturation.then_some(c.usv_limits),
            observers,
            smooth: c.profile == Profile::Improved,
            guarded: 0,
            output: c.usv_output,
            lookahead: c.lookahead,
            crab: Default::default(),
        }
    }

    /// The control terms' power: sig^a (paper) or its smooth form (improved).
    fn pow(&self, x: f64, a: f64) -> f64 {
        if self.smooth {
            sig_smooth(x, a, self.gains.sig_eps)
        } else {
            sig(x, a)
        }
    }

    /// d/dt of [`Self::pow`]: docs/control.md's regularised derivative (paper) or the exact one.
    fn pow_dot(&self, x: f64, dx: f64, a: f64) -> f64 {
        if self.smooth {
            sig_smooth_dot(x, dx, a, self.gains.sig_eps)
        } else {
            sig_dot(x, dx, a, self.gains.sig_eps)
        }
    }

    fn pow_v(&self, x: &Vector2<f64>, a: f64) -> Vector2<f64> {
        x.map(|xi| self.pow(xi, a))
    }

    fn pow_dot_v(&self, x: &Vector2<f64>, dx: &Vector2<f64>, a: f64) -> Vector2<f64> {
        x.zip_map(dx, |xi, dxi| self.pow_dot(xi, dxi, a))
    }

    /// One step: reads `m`, tracks `target`, writes the command and the loop signals.
    pub fn step(
        &mut self,
        dt: f64,
        m: &UsvMeasurement,
        target: &UsvTarget,
        out: &mut UsvCommand,
        st: &mut UsvStatus,
    ) {
        let (pt, h) = (&target.point, &target.heading);
        let finite_in = all_finite(&[
            m.eta.x, m.eta.y, m.eta.z, m.nu.x, m.nu.y, m.nu.z, m.vel_ne.x, m.vel_ne.y, m.acc_ne.x,
            m.acc_ne.y, pt.p.x, pt.p.y, pt.v.x, pt.v.y, pt.a.x, pt.a.y, h.psi, h.dpsi, h.ddpsi,
        ]);
        if !finite_in {
            self.guard(out, st);
            return;
        }
        if self.output == UsvOutput::SpeedTurnRate {
            self.step_lookahead(dt, m, target, out, st);
            return;
        }
        let g = self.gains;
        let (a1, a2) = (1.0 + g.mu, 1.0 - g.mu);
        let mass = self.model.mass;
        let damp = self.model.damping;
        let psi = m.eta.z;
        let nu2 = Vector2::new(m.nu.x, m.nu.y);
        let r = m.nu.z;
        let rot = r1(psi);
        let rot_t = rot.transpose();

        // Position loop, eqs 19-23.
        let p = m.position();
        let e_p = p - target.point.p;
        let de_p = m.vel_ne - target.point.v;
        let (d_hat_p, d_hat_p_rate, pos_err) = match &mut self.observers {
            Observers::Paper { position, .. } => {
                let rate = position.rate(&e_p);
                (position.d_hat, rate, Vector2::zeros())
            }
            Observers::Improved { position, .. } => {
                let err = position.correct(&p);
                (position.d_hat, position.d_hat_rate, err)
            }
        };
        let u_p = self.pow_v(&e_p, a1) * g.k_p1 + self.pow_v(&e_p, a2) * g.k_p2 + d_hat_p;
        let du_p = self.pow_dot_v(&e_p, &de_p, a1) * g.k_p1
            + self.pow_dot_v(&e_p, &de_p, a2) * g.k_p2
            + d_hat_p_rate;
        // Eq 21 and its analytic derivative (**R**, docs/control.md).
        let w = target.point.v - u_p;
        let mut v_d = rot_t * w;
        let mut dv_d = r1t_dpsi(psi) * w * r + rot_t * (target.point.a - du_p);
        let mut saturated = false;
        if let Some(speed_max) = self.limits.and_then(|l| l.speed_max) {
            let s = v_d.norm();
            if s > speed_max {
                // d/dt (v_max v / |v|) = v_max (dv/|v| - v (v . dv)/|v|^3).
                dv_d = (dv_d - v_d * (v_d.dot(&dv_d) / (s * s))) * (speed_max / s);
                v_d *= speed_max / s;
                saturated = true;
            }
        }

        // Velocity loop, eqs 24-26 and eq 25 with the coupling term of eq 56.
        let e_v = nu2 - v_d;
        let cor = coriolis(&mass, &m.nu);
        let m2 = Vector2::new(mass.x, mass.y);
        let d2 = Vector2::new(damp.x, damp.y);
        let (d_hat_v, d_hat_r) = match &self.observers {
            Observers::Paper { velocity, yaw, .. } => (velocity.d_hat, yaw.d_hat[0]),
            Observers::Improved { velocity, .. } => (
                Vector2::new(velocity.d_hat.x, velocity.d_hat.y),
                velocity.d_hat.z,
            ),
        };
        let u_v = self.pow_v(&e_v, a1) * g.k_v1 + self.pow_v(&e_v, a2) * g.k_v2 + d_hat_v;
        let tau_uv =
            m2.component_mul(&(dv_d - u_v)) + Vector2::new(cor.x, cor.y) + d2.component_mul(&nu2)
                - rot_t * e_p;

        // Yaw loop (**R**, docs/control.md).
        let h = target.heading;
        let e_psi = wrap_angle(psi - h.psi);
        let de_psi = r - h.dpsi;
        let mut r_d = h.dpsi - g.k_p1 * self.pow(e_psi, a1) - g.k_p2 * self.pow(e_psi, a2);
        let mut dr_d = h.ddpsi
            - g.k_p1 * self.pow_dot(e_psi, de_psi, a1)
            - g.k_p2 * self.pow_dot(e_psi, de_psi, a2);
        if let Some(r_max) = self.limits.and_then(|l| l.yaw_rate_max) {
            if r_d.abs() > r_max {
                r_d = r_max.copysign(r_d);
                dr_d = 0.0;
                saturated = true;
            }
        }
        let e_r = r - r_d;
        let tau_r = mass.z
            * (dr_d - g.k_v1 * self.pow(e_r, a1) - g.k_v2 * self.pow(e_r, a2) - d_hat_r)
            + cor.z
            + damp.z * r
            - e_psi;

        // Limits (**I**, docs/control.md).
        let tau_unsat = Vector3::new(tau_uv.x, tau_uv.y, tau_r);
        let mut tau = tau_unsat;
        if let Some(tau_max) = self.limits.and_then(|l| l.tau_max) {
            tau = tau.zip_map(&tau_max, |t, lim| t.clamp(-lim, lim));
            saturated |= tau != tau_unsat;
        }

        if !(tau.iter().chain(v_d.iter()).all(|x| x.is_finite())) {
            // docs/control.md's guard: never a non-finite command, and no state is updated from it.
            self.guard(out, st);
            return;
        }

        // Observer updates: the paper's integrate the tracking errors; the improved ones
        // propagate the model with the applied force.
        match &mut self.observers {
            Observers::Paper {
                position,
                velocity,
                yaw,
            } => {
                let pr = position.rate(&e_p);
                position.advance(dt, &pr);
                let vr = velocity.rate(&e_v);
                velocity.advance(dt, &vr);
                let yr = yaw.rate(&Vector1::new(e_r));
                yaw.advance(dt, &yr);
            }
            Observers::Improved { position, velocity } => {
                position.predict(dt, &pos_err, &(rot * nu2));
                let err = velocity.correct(&m.nu);
                let f = (tau - cor - damp.component_mul(&m.nu)).component_div(&mass);
                velocity.predict(dt, &err, &f);
            }
        }

        *out = UsvCommand {
            tau,
            v_body: v_d,
            v_ne: rot * v_d,
            psi_d: h.psi,
            speed: 0.0,
            turn_rate: 0.0,
        };
        *st = UsvStatus {
            p_d: target.point.p,
            e_p,
            e_v,
            e_psi,
            d_hat_p,
            d_hat_v: Vector3::new(d_hat_v.x, d_hat_v.y, d_hat_r),
            tau_unsat,
            saturated,
        };
    }

    /// Steps whose command was replaced because it was not finite.
    pub fn guarded_steps(&self) -> u64 {
        self.guarded
    }

    /// The safe command: no force, no velocity; the states are left as they were.
    fn guard(&mut self, out: &mut UsvCommand, st: &mut UsvStatus) {
        self.guarded += 1;
        *out = UsvCommand {
            psi_d: out.psi_d,
            ..Default::default()
        };
        st.saturated = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_maps_surge_to_heading() {
        let v = r1(std::f64::consts::FRAC_PI_2) * Vector2::new(1.0, 0.0);
        assert!((v - Vector2::new(0.0, 1.0)).norm() < 1e-12);
        let h = 1e-6;
        let fd = (r1(0.3 + h).transpose() - r1(0.3 - h).transpose()) / (2.0 * h);
        assert!((fd - r1t_dpsi(0.3)).norm() < 1e-8);
    }

    #[test]
    fn coriolis_hand_value() {
        let c = coriolis(&Vector3::new(20.0, 15.0, 5.0), &Vector3::new(1.0, 2.0, 0.5));
        assert_eq!(c, Vector3::new(-15.0, 10.0, -10.0));
    }

    /// At zero error with the desired point moving at the body velocity, the force is the
    /// model's own: tau = C(nu) nu + D nu (and no observer correction yet).
    #[test]
    fn zero_error_gives_the_model_force() {
        for profile in [Profile::Paper, Profile::Improved] {
            let cfg = FormationConfig::paper(profile, crate::UavCase::Case1);
            let mut c = UsvController::new(&cfg);
            let nu = Vector3::new(0.5, 0.0, 0.0);
            let m = UsvMeasurement {
                eta: Vector3::new(1.0, 2.0, 0.0),
                nu,
                vel_ne: Vector2::new(0.5, 0.0),
                acc_ne: Vector2::zeros(),
            };
            let target = UsvTarget {
                point: ReferenceSample {
                    p: Vector2::new(1.0, 2.0),
                    v: Vector2::new(0.5, 0.0),
                    ..Default::default()
                },
                heading: HeadingSample::default(),
            };
            let (mut out, mut st) = (UsvCommand::default(), UsvStatus::default());
            c.step(0.005, &m, &target, &mut out, &mut st);
            let expect =
                coriolis(&cfg.usv_model.mass, &nu) + cfg.usv_model.damping.component_mul(&nu);
            assert!(
                (out.tau - expect).norm() < 1e-12,
                "{profile:?}: {}",
                out.tau
            );
            assert!((out.v_body - Vector2::new(0.5, 0.0)).norm() < 1e-12);
        }
    }

    /// A positive north error asks for a southward velocity and force.
    #[test]
    fn error_is_opposed() {
        let cfg = FormationConfig::paper(Profile::Improved, crate::UavCase::Case1);
        let mut c = UsvController::new(&cfg);
        let m = UsvMeasurement {
            eta: Vector3::new(1.0, 0.0, 0.0),
            ..Default::default()
        };
        let target = UsvTarget {
            point: ReferenceSample::default(),
            heading: HeadingSample::default(),
        };
        let (mut out, mut st) = (UsvCommand::default(), UsvStatus::default());
        c.step(0.005, &m, &target, &mut out, &mut st);
        // u_p = 2 + 1.5 = 3.5, v_d = -3.5 (the smooth power differs by (eps/e)^2 ~ 1e-6).
        assert!((out.v_body.x + 3.5).abs() < 1e-5);
        assert!(out.tau.x < 0.0);
    }
}
