//! The UAV laws (section 3.2 and docs/control.md's "UAV"): one translational point mass tracking the
//! formation centre at altitude H_d; the attitude loop is the autopilot's (eq 12 maps force
//! to attitude, [`attitude`]).
//!
//! * [`funnel`]: the performance function (eqs 32-33) and the evolution path (eq 34);
//! * [`transform`]: eps, xi, the log transform z and its Jacobian (eqs 35-40);
//! * [`filter`]: the command filter (eqs 42-43);
//! * [`adaptive`]: rhohat, chat, dhat (eqs 48-50) with the projection of rhohat;
//! * [`ppc`]: the virtual and actual laws (eqs 41, 45): Cases 1 and 2;
//! * [`smc`]: the fixed-time sliding-mode comparison: Case 3;
//! * [`limits`]: force and tilt limits (**I**, docs/control.md);
//! * [`attitude`]: the force-to-attitude inversion (eq 12, repaired).

pub mod adaptive;
pub mod attitude;
pub mod filter;
pub mod funnel;
pub mod limits;
pub mod ppc;
pub mod smc;
pub mod transform;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::{FormationConfig, FunnelParams, Profile, UavCase, UavLimits, UavModel};
use crate::status::UavStatus;
use crate::types::{UavCommand, UavMeasurement};
use adaptive::FaultEstimates;
use funnel::{EvolutionPath, Funnel};
use ppc::PpcLaw;
use smc::SmcLaw;
use transform::Transformed;

/// The UAV's target [p_c + Delta; H_d] (eq 30) with its derivatives.
#[derive(Debug, Clone, Copy, Default)]
pub struct UavTarget {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
}

/// The funnel and the path, started together from the error at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Call {
    /// Time (s, measurement clock) the envelope started.
    pub t0: f64,
    pub funnel: Funnel,
    pub path: EvolutionPath,
}

impl Call {
    pub fn start(t0: f64, e0: &Vector3<f64>, params: &FunnelParams) -> Self {
        Self {
            t0,
            funnel: Funnel::new(e0, params),
            path: EvolutionPath::new(e0, params),
        }
    }
}

/// What a law sees of one step; `t` is the time since the envelope started.
#[derive(Debug, Clone, Copy)]
pub struct LawInput {
    pub t: f64,
    pub e: Vector3<f64>,
    pub v: Vector3<f64>,
    pub target_v: Vector3<f64>,
    pub target_a: Vector3<f64>,
}

/// What a law computes in one step (before the limits).
#[derive(Debug, Clone, Copy)]
pub struct LawOutput {
    pub force: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub s: Vector3<f64>,
    /// The command filter's input alpha (eq 41); zero for Case 3.
    pub alpha: Vector3<f64>,
    pub funnel: Vector3<f64>,
    pub path: Vector3<f64>,
    pub transformed: Transformed,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
enum Law {
    Ppc(PpcLaw),
    Smc(SmcLaw),
}

/// Improved profile: the funnel and the path restart from the current error when any
/// |xi_k| = |eps_k| / p_k reaches this fraction of delta. The paper's scenarios stay below
/// 0.7 (docs/results.md, claim 3), so it changes nothing there.
pub const REANCHOR_XI: f64 = 0.9;

/// The UAV controller of one case and profile.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UavController {
    law: Law,
    model: UavModel,
    funnel_params: FunnelParams,
    limits: Option<UavLimits>,
    /// rho_0 of the sigma-modification (docs/control.md: paper 0, improved 1).
    rho_0: f64,
    /// Freeze the adaptation while the force saturates (improved).
    saturation_aware: bool,
    envelope: Option<Call>,
    /// Re-anchor the envelope when |xi_k| reaches [`REANCHOR_XI`] delta (improved).
    reanchor: bool,
    reanchors: u64,
    clips: u64,
    /// Steps whose command was not finite and was replaced by the hold command.
    guarded: u64,
}

impl UavController {
    pub fn new(c: &FormationConfig) -> Self {
        let ppc = |adapt| {
            let mut l = PpcLaw::new(c.uav_gains, c.uav_model, adapt, c.rho_regressor);
            l.rho_excitation_n = c.rho_excitation_n;
            Law::Ppc(l)
        };
        let law = match c.case {
            UavCase::Case1 => ppc(true),
            UavCase::Case2 => ppc(false),
            UavCase::Case3 => Law::Smc(SmcLaw::new(c.smc_gains, c.uav_gains, c.uav_model)),
        };
        let improved = c.profile == Profile::Improved;
        Self {
            law,
            model: c.uav_model,
            funnel_params: c.funnel,
            limits: c.saturation.then_some(c.uav_limits),
            rho_0: if improved { 1.0 } else { 0.0 },
            saturation_aware: improved,
            envelope: None,
            // Case 3 does not use the funnel; its ratios are only reported against it.
            reanchor: improved && c.case != UavCase::Case3,
            reanchors: 0,
            clips: 0,
            guarded: 0,
        }
    }

    /// Restarts the funnel and the path from the error at the next step.
    pub fn restart(&mut self) {
        self.envelope = None;
    }

    /// The current estimates rhohat, chat, dhat.
    pub fn estimates(&self) -> &FaultEstimates {
        match &self.law {
            Law::Ppc(l) => &l.estimates,
            Law::Smc(l) => &l.estimates,
        }
    }

    /// Steps whose command was replaced because it was not finite.
    pub fn guarded_steps(&self) -> u64 {
        self.guarded
    }

    pub fn step(
        &mut self,
        dt: f64,
        t: f64,
        m: &UavMeasurement,
        target: &UavTarget,
        out: &mut UavCommand,
        st: &mut UavStatus,
    ) {
        let e = m.p - target.p;
        let finite_in = e
            .iter()
            .chain(m.v.iter())
            .chain(target.v.iter())
            .chain(target.a.iter())
            .all(|x| x.is_finite())
            && t.is_finite();
        if !finite_in {
            self.hold(out, st);
            return;
        }
        let mut env = *self
            .envelope
            .get_or_insert_with(|| Call::start(t, &e, &self.funnel_params));
        let mut x = LawInput {
            t: t - env.t0,
            e,
            v: m.v,
            target_v: target.v,
            target_a: target.a,
        };
        let delta = self.funnel_params.delta;
        let mut law_out = self.control(&x, &env, delta);
        if self.reanchor && law_out.transformed.xi.amax() >= REANCHOR_XI * delta {
            // Improved: near the funnel's edge the barrier's gain Psi grows without bound and
            // the law turns bang-bang against the force limits (a growing oscillation, see
            // docs/results.md, "Improved UAV law"). The funnel's guarantee is
            // already lost there, so restart the funnel and the path from the current error
            // (eps = 0 again) and keep the law smooth. A guard clip on this step still counts
            // as a violation; the re-anchor is reported separately.
            self.clips += u64::from(law_out.transformed.clipped);
            self.reanchors += 1;
            env = Call::start(t, &e, &self.funnel_params);
            self.envelope = Some(env);
            x.t = 0.0;
            law_out = self.control(&x, &env, delta);
        }
        let force_unsat = law_out.force;
        let (mut force, saturated) = match &self.limits {
            Some(l) => limits::limit_force(&force_unsat, l),
            None => (force_unsat, false),
        };
        if !(force.iter().all(|f| f.is_finite()) && law_out.velocity.iter().all(|v| v.is_finite()))
        {
            // The guard of docs/control.md: never a non-finite command. Hold altitude on the model.
            self.guarded += 1;
            force = self.hold_force();
            law_out.velocity = Vector3::zeros();
            law_out.s = Vector3::zeros();
        }
        let freeze = self.saturation_aware && saturated;
        match &mut self.law {
            Law::Ppc(l) => l.advance(dt, &law_out, &force, self.rho_0, freeze),
            Law::Smc(l) => l.advance(dt, &law_out, &force, self.rho_0, freeze),
        }
        self.clips += u64::from(law_out.transformed.clipped);
        let est = *self.estimates();
        *out = UavCommand {
            force,
            velocity: law_out.velocity,
        };
        *st = UavStatus {
            t_funnel: x.t,
            target: target.p,
            e,
            path: law_out.path,
            eps: law_out.transformed.eps,
            funnel: law_out.funnel,
            z: law_out.transformed.z,
            s: law_out.s,
            rho_hat: est.rho_hat,
            c_hat: est.c_hat,
            d_hat: est.d_hat,
            force_unsat,
            saturated,
            clips: self.clips,
            reanchors: self.reanchors,
        };
    }

    fn control(&mut self, x: &LawInput, env: &Call, delta: f64) -> LawOutput {
        match &mut self.law {
            Law::Ppc(l) => l.control(x, env, delta),
            Law::Smc(l) => l.control(x, env, delta),
        }
    }

    /// Gravity compensation on the current efficiency estimate: the safe command.
    pub fn hold_force(&self) -> Vector3<f64> {
        let rho_z = self.estimates().rho_hat.z;
        Vector3::new(0.0, 0.0, self.model.mass * self.model.g / rho_z)
    }

    fn hold(&mut self, out: &mut UavCommand, st: &mut UavStatus) {
        self.guarded += 1;
        *out = UavCommand {
            force: self.hold_force(),
            velocity: Vector3::zeros(),
        };
        st.saturated = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{FormationConfig, Profile, RhoRegressor};

    /// A point mass (m dv/dt = F - m g e3, z up, no fault) whose target jumps 5 m in x at
    /// t = 4 s, long after the funnel shrank to p_inf: the error is far outside the funnel
    /// at once. Returns (guard clips, re-anchors, final |e|, every force finite).
    fn jump(profile: Profile) -> (u64, u64, f64, bool) {
        let mut cfg = FormationConfig::paper(profile, UavCase::Case1);
        cfg.saturation = true;
        let mut c = UavController::new(&cfg);
        let (mass, g, dt) = (cfg.uav_model.mass, cfg.uav_model.g, 0.005);
        let mut m = UavMeasurement {
            p: Vector3::new(0.3, -0.2, 4.8),
            ..Default::default()
        };
        let mut target = UavTarget {
            p: Vector3::new(0.0, 0.0, 5.0),
            ..Default::default()
        };
        let (mut out, mut st) = (UavCommand::default(), UavStatus::default());
        let mut finite = true;
        for k in 0..4000 {
            let t = f64::from(k) * dt;
            if k == 800 {
                target.p.x += 5.0;
            }
            c.step(dt, t, &m, &target, &mut out, &mut st);
            finite &= out.force.iter().all(|f| f.is_finite());
            let a = out.force / mass - Vector3::new(0.0, 0.0, g);
            m.p += m.v * dt;
            m.v += a * dt;
        }
        (st.clips, st.reanchors, (m.p - target.p).norm(), finite)
    }

    /// A point mass hovering on its target (no fault, rho = 1) whose measured velocity
    /// carries white noise of `sigma` m/s on every axis (seeded), 60 s at 100 Hz: rhohat
    /// after, and the drift eq 48's bias predicts on a lateral axis, G_rho k2 m sigma^2 T.
    fn hover_with_velocity_noise(regressor: RhoRegressor, sigma: f64) -> (Vector3<f64>, f64) {
        let mut cfg = FormationConfig::paper(Profile::Improved, UavCase::Case1);
        cfg.rho_regressor = regressor;
        let mut c = UavController::new(&cfg);
        let (mass, g, dt, steps) = (cfg.uav_model.mass, cfg.uav_model.g, 0.01, 6000);
        let target = UavTarget {
            p: Vector3::new(0.0, 0.0, 5.0),
            ..Default::default()
        };
        let (mut p, mut v) = (target.p, Vector3::zeros());
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let mut normal = || sitl_plant::autopilot::impair::standard_normal(&mut rng);
        let (mut out, mut st) = (UavCommand::default(), UavStatus::default());
        for k in 0..steps {
            let noise = Vector3::new(normal(), normal(), normal()) * sigma;
            let m = UavMeasurement {
                p,
                v: v + noise,
                ..Default::default()
            };
            c.step(dt, f64::from(k) * dt, &m, &target, &mut out, &mut st);
            let a = out.force / mass - Vector3::new(0.0, 0.0, g);
            p += v * dt;
            v += a * dt;
        }
        let t = f64::from(steps) * dt;
        let predicted = cfg.uav_gains.g_rho * cfg.uav_gains.k2.x * mass * sigma * sigma * t;
        (c.estimates().rho_hat, predicted)
    }

    /// Eq 48 with the force as its regressor reads velocity noise as lost efficiency (the
    /// bias of [`RhoRegressor`]); the feedforward regressor does not.
    #[test]
    fn velocity_noise_drives_rhohat_down_unless_the_regressor_is_feedforward() {
        let sigma = 0.05;
        let (force, predicted) = hover_with_velocity_noise(RhoRegressor::Force, sigma);
        // 0.05 * 8 * 1 * 0.0025 * 60 = 0.06 over the run (the leak takes off a little).
        let lost = 1.0 - force.x.min(force.y);
        assert!(
            lost > 0.5 * predicted && lost < 1.5 * predicted,
            "rhohat {force} lost {lost}, predicted {predicted}"
        );
        let (ff, _) = hover_with_velocity_noise(RhoRegressor::Feedforward, sigma);
        let moved = (ff - Vector3::repeat(1.0)).amax();
        assert!(moved < 0.1 * predicted, "rhohat {ff}: moved {moved}");
    }

    #[test]
    fn improved_reanchors_after_an_error_jump_and_converges() {
        let (clips, reanchors, e, finite) = jump(Profile::Improved);
        assert!(finite);
        // The jump's own step is a violation; after it the law is smooth again.
        assert_eq!(clips, 1, "clips");
        assert!(reanchors >= 1, "reanchors {reanchors}");
        assert!(e < 0.05, "final error {e} m");
    }

    #[test]
    fn paper_profile_clips_on_every_step_outside_the_funnel() {
        let (clips, reanchors, _, finite) = jump(Profile::Paper);
        assert!(finite);
        assert_eq!(reanchors, 0);
        assert!(clips > 10, "clips {clips}");
    }
}
