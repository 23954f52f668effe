//! The Smith predictor of the control loop: a sample that is `horizon` old shows the vehicle
//! before the commands sent since then took effect. Carried forward with its own velocity
//! (`crate::vehicle_time`), it is carried further here with what those commands add, as the
//! law's own model has it:
//!
//! * the copter (`attitude` profile): eq 10's m dv/dt = rhohat ⊙ F + chat + dhat - m g e3
//!   with the last step's estimates, plus what that model is measured to miss
//!   ([`ModelError`]);
//! * a boat (`force` profile): eq 1's M dnu/dt = tau - D nu, without the Coriolis terms.
//!
//! [`Predictor`] keeps the commands sent over the longest prediction ([`MAX_PREDICTION_S`]).
//! Pure: it takes the times it is given.

use std::collections::VecDeque;

use controller::config::{UavModel, UsvModel};
use controller::status::UavStatus;
use controller::types::UsvMeasurement;
use nalgebra::{Vector2, Vector3};
use tokio::time::{Duration, Instant};

use super::model_error::ModelError;
use crate::vehicle_time::MAX_PREDICTION_S;

/// The commands sent over the longest prediction, and what the copter's model misses.
#[derive(Debug, Clone)]
pub struct Predictor {
    /// The UAV's forces sent (when, force): what acts on the copter between a sample and the
    /// command's effect.
    uav_sent: VecDeque<(Instant, Vector3<f64>)>,
    /// Each boat's tau sent (when, tau), likewise.
    usv_sent: Vec<VecDeque<(Instant, Vector3<f64>)>>,
    /// What the copter's model misses, from its samples: added to the forces' prediction.
    uav_model_error: ModelError,
}

impl Predictor {
    /// A predictor for `usvs` boats and the copter.
    pub fn new(usvs: usize) -> Self {
        Self {
            uav_sent: VecDeque::new(),
            usv_sent: vec![VecDeque::new(); usvs],
            uav_model_error: ModelError::default(),
        }
    }

    /// Forgets what was sent (a new run, or a resume: the vehicles were flown by others).
    pub fn clear(&mut self) {
        self.uav_sent.clear();
        self.uav_model_error.reset();
        for h in &mut self.usv_sent {
            h.clear();
        }
    }

    /// A force sent to the copter at `now`.
    pub fn sent_uav(&mut self, now: Instant, force: Vector3<f64>) {
        remember(&mut self.uav_sent, now, force);
    }

    /// A tau sent to boat `i` (formation order) at `now`.
    pub fn sent_usv(&mut self, i: usize, now: Instant, tau: Vector3<f64>) {
        if let Some(h) = self.usv_sent.get_mut(i) {
            remember(h, now, tau);
        }
    }

    /// What the copter's model is measured to miss (m/s^2).
    pub fn uav_miss(&self) -> Vector3<f64> {
        self.uav_model_error.acc()
    }

    /// What the forces sent over the last `horizon_s` add to the copter's velocity and
    /// position by the time the command computed at `now` takes effect (eq 10's model as
    /// the law knows it, with the estimates `u` of the last step). A sample `horizon_s` old
    /// (lead included) shows the copter before the forces sent since `now - horizon_s` took
    /// effect; each held until the next. With no force sent before the horizon began, the
    /// part before the first is not counted.
    pub fn uav_forced(
        &self,
        u: &UavStatus,
        model: &UavModel,
        now: Instant,
        horizon_s: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        uav_forced(&self.uav_sent, u, model, now, horizon_s)
    }

    /// The copter's sample (stamped `boot_ms` on its clock, taken at `at` on ours, velocity
    /// `v`, as measured) against what the model made of the forces that acted since its
    /// previous sample ([`ModelError`]). The forces that acted up to a sample were sent
    /// until one `lead` (s) before it was taken.
    pub fn observe_uav(
        &mut self,
        at: Instant,
        lead: f64,
        boot_ms: u32,
        v: Vector3<f64>,
        u: &UavStatus,
        model: &UavModel,
    ) {
        let sent = &self.uav_sent;
        self.uav_model_error.update(boot_ms, v, |dt| {
            let to = before(at, lead)?;
            modelled_dv(sent, u, model, before(to, dt)?, to)
        });
    }

    /// A boat's measurement `m` (already carried forward `horizon_s` with its velocity) with
    /// what the tau sent to it over the last `horizon_s` adds by the time the command
    /// computed at `now` takes effect, as the law's model has it (M dnu/dt = tau - D nu,
    /// eq 1 without the Coriolis terms): body velocity, ground velocity, position and
    /// heading.
    pub fn usv_forced(
        &self,
        i: usize,
        m: &UsvMeasurement,
        model: &UsvModel,
        now: Instant,
        horizon_s: f64,
    ) -> UsvMeasurement {
        let mut out = *m;
        let Some(sent) = self.usv_sent.get(i) else {
            return out;
        };
        if model.mass.iter().any(|&x| x <= 0.0) {
            return out;
        }
        let (mut nu, mut dp_body, mut dpsi) = (m.nu, Vector2::zeros(), 0.0);
        for (dt, left, tau) in held(sent, now, horizon_s) {
            let dnu = (tau - model.damping.component_mul(&nu)).component_div(&model.mass) * dt;
            if !dnu.iter().all(|x| x.is_finite()) {
                continue;
            }
            nu += dnu;
            // The part of the velocity the constant-velocity prediction did not carry.
            dp_body += Vector2::new(dnu.x, dnu.y) * left;
            dpsi += dnu.z * left;
        }
        let psi = m.eta.z;
        let (c, sn) = (psi.cos(), psi.sin());
        let rot = |b: Vector2<f64>| Vector2::new(c * b.x - sn * b.y, sn * b.x + c * b.y);
        let dv_ne = rot(Vector2::new(nu.x - m.nu.x, nu.y - m.nu.y));
        let dp_ne = rot(dp_body);
        out.nu = nu;
        out.vel_ne += dv_ne;
        out.eta.x += dp_ne.x;
        out.eta.y += dp_ne.y;
        out.eta.z += dpsi;
        out
    }
}

/// Whether the law's model of the copter is there: a mass, and estimates (before the
/// first step rhohat is 0).
fn modelled(u: &UavStatus, model: &UavModel) -> bool {
    model.mass > 0.0 && u.rho_hat.iter().all(|&r| r > 0.0)
}

/// [`ControlLoop::uav_forced`] on the forces `sent`, the estimates of `u` and `model`.
fn uav_forced(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    u: &UavStatus,
    model: &UavModel,
    now: Instant,
    horizon_s: f64,
) -> (Vector3<f64>, Vector3<f64>) {
    let (mut dv, mut dp) = (Vector3::zeros(), Vector3::zeros());
    if !modelled(u, model) {
        return (dv, dp);
    }
    let acc = |f: &Vector3<f64>| {
        (u.rho_hat.component_mul(f) + u.c_hat + u.d_hat) / model.mass
            - Vector3::new(0.0, 0.0, model.g)
    };
    for (dt, left, f) in held(sent, now, horizon_s) {
        let a = acc(f);
        if a.iter().all(|x| x.is_finite()) {
            dv += a * dt;
            dp += a * dt * left;
        }
    }
    (dv, dp)
}

/// The copter's velocity change from `from` to `to` (send times) on the forces `sent`
/// then, the estimates of `u` and `model` (None: the force in effect at `from` is not
/// known, or there are no estimates yet).
fn modelled_dv(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    u: &UavStatus,
    model: &UavModel,
    from: Instant,
    to: Instant,
) -> Option<Vector3<f64>> {
    let known = sent.front().is_some_and(|(t, _)| *t <= from);
    (known && modelled(u, model)).then(|| {
        let h = to.saturating_duration_since(from).as_secs_f64();
        uav_forced(sent, u, model, to, h).0
    })
}

/// The values `sent` held over the last `horizon_s` before `now`, each until the next:
/// (how long it was held inside the horizon (s), from the middle of that to `now` (s), the
/// value).
fn held(
    sent: &VecDeque<(Instant, Vector3<f64>)>,
    now: Instant,
    horizon_s: f64,
) -> impl Iterator<Item = (f64, f64, &Vector3<f64>)> {
    let start = before(now, horizon_s.clamp(0.0, MAX_PREDICTION_S));
    sent.iter().enumerate().filter_map(move |(k, (at, value))| {
        let until = sent.get(k + 1).map_or(now, |(t, _)| *t).min(now);
        let from = (*at).max(start?);
        (until > from).then(|| {
            let mid = from + (until - from) / 2;
            (
                (until - from).as_secs_f64(),
                now.saturating_duration_since(mid).as_secs_f64(),
                value,
            )
        })
    })
}

/// The instant `s` seconds before `t`, if `s` is a time and the clock goes back that far.
fn before(t: Instant, s: f64) -> Option<Instant> {
    if !(s.is_finite() && s >= 0.0) {
        return None;
    }
    t.checked_sub(Duration::from_secs_f64(s))
}

/// `value` sent at `now` into `sent`; those older than the longest prediction go (but the
/// one in force at its start stays).
fn remember(sent: &mut VecDeque<(Instant, Vector3<f64>)>, now: Instant, value: Vector3<f64>) {
    sent.push_back((now, value));
    let horizon = Duration::from_secs_f64(MAX_PREDICTION_S);
    while sent
        .get(1)
        .is_some_and(|(t, _)| now.saturating_duration_since(*t) > horizon)
    {
        sent.pop_front();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forces_sent_within_the_horizon_carry_the_copter() {
        let model = UavModel { mass: 2.0, g: 9.8 };
        let mut u = UavStatus::default();
        let t0 = Instant::now();
        let now = t0 + Duration::from_millis(100);
        let mut sent = VecDeque::new();
        remember(&mut sent, t0, Vector3::new(1.0, 0.0, 0.0));
        // No step yet, no estimates: nothing is added.
        assert_eq!(
            uav_forced(&sent, &u, &model, now, 0.1),
            (Vector3::zeros(), Vector3::zeros())
        );
        u.rho_hat = Vector3::new(0.5, 0.5, 0.8);
        u.c_hat = Vector3::new(0.0, 0.0, 0.4);
        let hover = Vector3::new(0.0, 0.0, (2.0 * 9.8 - 0.4) / 0.8);
        sent.clear();
        // 2 m/s^2 north (4 N at efficiency 0.5 on 2 kg) for 50 ms, then the hover.
        remember(&mut sent, t0, hover + Vector3::new(8.0, 0.0, 0.0));
        remember(&mut sent, t0 + Duration::from_millis(50), hover);
        let (dv, dp) = uav_forced(&sent, &u, &model, now, 0.1);
        assert!((dv - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-9, "{dv}");
        // Its velocity change acts for the 75 ms left from the middle of the push.
        assert!((dp - Vector3::new(0.0075, 0.0, 0.0)).norm() < 1e-9, "{dp}");
        // A horizon that begins after the push sees only the hover: nothing.
        let (dv, dp) = uav_forced(&sent, &u, &model, now, 0.04);
        assert!(dv.norm() < 1e-9 && dp.norm() < 1e-9, "{dv} {dp}");
        // Older forces than the longest prediction are dropped, but the one in force stays.
        remember(&mut sent, t0 + Duration::from_secs(2), hover);
        let kept: Vec<Instant> = sent.iter().map(|(t, _)| *t).collect();
        assert_eq!(
            kept,
            [t0 + Duration::from_millis(50), t0 + Duration::from_secs(2)]
        );
    }

    #[test]
    fn the_modelled_velocity_change_needs_the_force_in_effect_and_estimates() {
        let model = UavModel { mass: 2.0, g: 9.8 };
        let mut u = UavStatus::default();
        let t0 = Instant::now();
        let ms = |k: u64| t0 + Duration::from_millis(k);
        let mut sent = VecDeque::new();
        remember(&mut sent, t0, Vector3::new(4.0, 0.0, 2.0 * 9.8));
        // No estimates yet.
        assert_eq!(modelled_dv(&sent, &u, &model, ms(10), ms(20)), None);
        u.rho_hat = Vector3::repeat(1.0);
        // 4 N north on 2 kg for 10 ms, the weight balanced.
        let dv = modelled_dv(&sent, &u, &model, ms(10), ms(20)).expect("known");
        assert!((dv - Vector3::new(0.02, 0.0, 0.0)).norm() < 1e-12, "{dv}");
        // An interval that begins before the first force sent is not known.
        let before_first = t0.checked_sub(Duration::from_millis(5)).expect("clock");
        assert_eq!(modelled_dv(&sent, &u, &model, before_first, ms(20)), None);
    }
}
