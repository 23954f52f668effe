//! The position loop of the `velocity` profile for a boat that takes a forward speed and a
//! turn rate (ArduPilot Rover GUIDED, [`crate::config::UsvOutput::SpeedTurnRate`]).
//!
//! Why not eq 21 as it stands: its desired body velocity has a sway part a Rover cannot
//! fly, and sent as a course and a speed it does not settle (docs/results.md, "The
//! `velocity` profile of the boats").
//!
//! What runs instead: the same fixed-time law (eqs 19-21, with the profile's observer) on
//! the point q = p + L h(psi) a distance L ahead of the boat, h(psi) = [cos psi, sin psi].
//! Its velocity dq/dt = R1(psi) [u, L r] is fully actuated by the speed u and the turn rate
//! r, so eq 21 gives [u_c, L r_c] = R1(psi)^T (dq_d/dt - u_q) with no sway part at all.
//!
//! The desired point of q is q_d = p_d + L h(psi_r) with psi_r = psi_d - beta, beta the
//! filtered crab angle (the direction of the ground velocity in the body axes, atan(v / u))
//! that a current or a side force gives the boat: with psi_r the boat's own point, not only
//! q, reaches p_d (with psi_d it keeps an offset of about L beta). The filter's rate enters
//! dq_d/dt. A filtered measurement rather than a model of current and sway, because its only
//! error is its lag while the crab changes (about L tau dbeta/dt), where a model fitted to
//! the measured sway drifts when the sway also answers a time-varying force.
//!
//! Observers: `paper`, eq 27 on e_q (frozen while a limit clips, **I**, docs/control.md anti-windup);
//! `improved`, the prediction-error observer on q with the model R1(psi) [u, L r] of the
//! measured u and r, so that it estimates the sway the model leaves out.

use nalgebra::Vector2;

use super::{r1, Observers, UsvController, UsvTarget};
use crate::angle::wrap_angle;
use crate::status::UsvStatus;
use crate::types::{UsvCommand, UsvMeasurement};

/// h(psi) = [cos psi, sin psi], the body x axis in the inertial axes.
pub fn heading_vector(psi: f64) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(c, s)
}

/// dh/dpsi = [-sin psi, cos psi], the body y axis.
fn heading_normal(psi: f64) -> Vector2<f64> {
    let (s, c) = psi.sin_cos();
    Vector2::new(-s, c)
}

/// The look-ahead point q = p + L h(psi).
pub fn lookahead_point(p: &Vector2<f64>, psi: f64, distance: f64) -> Vector2<f64> {
    p + heading_vector(psi) * distance
}

/// The crab angle of a measured body ground velocity [u, v]: atan(v / u), or `None` below
/// `min_speed` of |u| (where it is not defined).
pub fn crab_angle(u: f64, v: f64, min_speed: f64) -> Option<f64> {
    (u.abs() >= min_speed).then(|| (v / u).atan())
}

/// The filtered crab angle beta and its rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Crab {
    pub beta: f64,
    pub rate: f64,
}

impl Crab {
    /// One step of the first-order filter (time constant `tau`, limit `max`) towards the
    /// measured crab angle, held while it is not defined.
    pub fn update(&mut self, measured: Option<f64>, tau: f64, max: f64, dt: f64) {
        let Some(b) = measured else {
            self.rate = 0.0;
            return;
        };
        let b = b.clamp(-max, max);
        let step = (b - self.beta) * (dt / (tau.max(0.0) + dt));
        self.rate = if dt > 0.0 { step / dt } else { 0.0 };
        self.beta += step;
    }
}

impl UsvController {
    /// One step of the look-ahead loop; inputs already checked finite.
    pub(super) fn step_lookahead(
        &mut self,
        dt: f64,
        m: &UsvMeasurement,
        target: &UsvTarget,
        out: &mut UsvCommand,
        st: &mut UsvStatus,
    ) {
        let g = self.gains;
        let la = self.lookahead;
        let l = la.distance;
        let (a1, a2) = (1.0 + g.mu, 1.0 - g.mu);
        let psi = m.eta.z;
        let r = m.nu.z;

        self.crab.update(
            crab_angle(m.nu.x, m.nu.y, la.crab_min_speed),
            la.crab_filter_s,
            la.crab_max,
            dt,
        );
        let h = target.heading;
        let psi_r = h.psi - self.crab.beta;
        let dpsi_r = h.dpsi - self.crab.rate;

        let p = m.position();
        let q = lookahead_point(&p, psi, l);
        let q_d = lookahead_point(&target.point.p, psi_r, l);
        let dq_d = target.point.v + heading_normal(psi_r) * (l * dpsi_r);
        let e_q = q - q_d;
        let (d_hat, pos_err) = match &mut self.observers {
            Observers::Paper { position, .. } => (position.d_hat, Vector2::zeros()),
            Observers::Improved { position, .. } => {
                let err = position.correct(&q);
                (position.d_hat, err)
            }
        };
        let [k1, k2] = la.gains.unwrap_or([g.k_p1, g.k_p2]);
        let u_q = self.pow_v(&e_q, a1) * k1 + self.pow_v(&e_q, a2) * k2 + d_hat;
        // Eq 21 on q: [u_c, L r_c] = R1(psi)^T (dq_d/dt - u_q).
        let w = dq_d - u_q;
        let body = r1(psi).transpose() * w;
        let (mut speed, mut turn_rate) = (body.x, body.y / l);
        let mut saturated = false;
        if let Some(limits) = self.limits {
            if let Some(v_max) = limits.speed_max {
                saturated |= speed.abs() > v_max;
                speed = speed.clamp(-v_max, v_max);
            }
        }
        if !la.reverse && speed < 0.0 {
            saturated = true;
            speed = 0.0;
        }
        if let Some(limits) = self.limits {
            if let Some(r_max) = limits.yaw_rate_max {
                saturated |= turn_rate.abs() > r_max;
                turn_rate = turn_rate.clamp(-r_max, r_max);
            }
        }
        if !(speed.is_finite() && turn_rate.is_finite()) {
            self.guard(out, st);
            return;
        }

        match &mut self.observers {
            Observers::Paper { position, .. } => {
                if !saturated {
                    let rate = position.rate(&e_q);
                    position.advance(dt, &rate);
                }
            }
            Observers::Improved { position, .. } => {
                // Model of dq/dt from the measured surge and turn rate (sway left out).
                let f = r1(psi) * Vector2::new(m.nu.x, l * r);
                position.predict(dt, &pos_err, &f);
            }
        }

        let v_body = Vector2::new(speed, l * turn_rate);
        *out = UsvCommand {
            tau: Default::default(),
            v_body,
            v_ne: r1(psi) * v_body,
            psi_d: psi_r,
            speed,
            turn_rate,
        };
        *st = UsvStatus {
            p_d: target.point.p,
            e_p: p - target.point.p,
            e_v: Vector2::new(m.nu.x - speed, l * (r - turn_rate)),
            e_psi: wrap_angle(psi - psi_r),
            d_hat_p: d_hat,
            d_hat_v: Default::default(),
            tau_unsat: Default::default(),
            saturated,
        };
    }

    /// The look-ahead loop's filtered crab angle (rad).
    pub fn crab_angle(&self) -> f64 {
        self.crab.beta
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{FormationConfig, LookaheadParams, Profile, UsvOutput};
    use crate::formation::Formation;
    use crate::types::{FormationCommand, FormationMeasurement};
    use crate::UavCase;
    use nalgebra::Vector3;
    use std::f64::consts::FRAC_PI_4;

    #[test]
    fn point_and_crab_hand_values() {
        let q = lookahead_point(&Vector2::new(1.0, 2.0), std::f64::consts::FRAC_PI_2, 0.5);
        assert!((q - Vector2::new(1.0, 2.5)).norm() < 1e-12);
        // 0.5 m/s north in a 0.5 m/s current to the east: head north-west, and on a
        // reference turning at 0.1 rad/s turn at half of it (|w|^2 = 0.5, w x dw = 0.025).
        assert!((crab_angle(0.5, 0.5, 0.1).unwrap_or(9.0) - FRAC_PI_4).abs() < 1e-12);
        // Reversing with the same sway: the ground velocity is behind-left, beta = -45 deg.
        assert!((crab_angle(-0.5, 0.5, 0.1).unwrap_or(9.0) + FRAC_PI_4).abs() < 1e-12);
        assert_eq!(crab_angle(0.05, 0.5, 0.1), None);
        // The filter: a step of 0.2 rad, tau = 0.5 s, dt = 0.5 s: half-way, at 0.2 rad/s.
        let mut c = Crab::default();
        c.update(Some(0.2), 0.5, 0.5, 0.5);
        assert!(
            (c.beta - 0.1).abs() < 1e-12 && (c.rate - 0.2).abs() < 1e-12,
            "{c:?}"
        );
        c.update(None, 0.5, 0.5, 0.5);
        assert!((c.beta - 0.1).abs() < 1e-12 && c.rate == 0.0, "{c:?}");
        c.update(Some(3.0), 0.0, 0.5, 0.5);
        assert_eq!(c.beta, 0.5);
    }

    /// A boat whose autopilot holds speed and turn rate with first-order lags (surge 0.67 s,
    /// yaw rate 0.25 s, the plant's Rover loops), cannot sway, and drifts in the paper's
    /// current [0.1, -0.05] m/s (a crab of up to 0.22 rad); the controller flies the
    /// paper's circle from the paper's leader start. Returns the largest |e_p| over the last
    /// 10 s of 40 s.
    fn fly_unicycle(profile: Profile, lookahead: LookaheadParams) -> f64 {
        let mut cfg = FormationConfig::paper(profile, UavCase::Case1);
        cfg.offsets = vec![Vector2::zeros()];
        cfg.usv_output = UsvOutput::SpeedTurnRate;
        cfg.lookahead = lookahead;
        cfg.saturation = true;
        cfg.usv_limits.speed_max = Some(1.0);
        let mut f = match Formation::new(cfg) {
            Ok(f) => f,
            Err(e) => panic!("{e}"),
        };
        let current = Vector2::new(0.1, -0.05);
        let (mut p, mut psi, mut u, mut r) = (Vector2::zeros(), 0.0f64, 0.0f64, 0.0f64);
        let dt = 0.02;
        let mut cmd = FormationCommand::default();
        let mut worst = 0.0f64;
        for k in 0..2000 {
            let t = k as f64 * dt;
            let vel = r1(psi) * Vector2::new(u, 0.0) + current;
            let body = r1(psi).transpose() * vel;
            let m = FormationMeasurement {
                t,
                usvs: vec![UsvMeasurement {
                    eta: Vector3::new(p.x, p.y, psi),
                    nu: Vector3::new(body.x, body.y, r),
                    vel_ne: vel,
                    acc_ne: Vector2::zeros(),
                }],
                uav: Default::default(),
            };
            f.step(dt, &m, &mut cmd);
            if t >= 30.0 {
                worst = worst.max(f.status().usvs[0].e_p.norm());
            }
            let c = cmd.usvs[0];
            assert!(
                c.speed.abs() <= 1.0 + 1e-12 && c.tau == Vector3::zeros(),
                "{c:?}"
            );
            u += (c.speed - u) * dt / 0.67;
            r += (c.turn_rate - r) * dt / 0.25;
            p += vel * dt;
            psi += r * dt;
        }
        worst
    }

    #[test]
    fn lagged_unicycle_in_a_current_tracks_the_circle() {
        for profile in [Profile::Paper, Profile::Improved] {
            let worst = fly_unicycle(profile, LookaheadParams::default());
            // The crab filter's lag as the crab turns with the boat (up to 0.22 rad at
            // 0.1 rad/s): about L tau dbeta/dt = 1.1 cm.
            assert!(worst < 0.02, "{profile:?}: {worst} m");
        }
    }

    /// Without the crab angle the look-ahead point is tracked but the boat is not:
    /// the offset is about L beta (up to 0.2 rad of crab here: 0.11 m/s at 0.5 m/s).
    #[test]
    fn without_the_crab_angle_the_boat_keeps_an_offset() {
        let no_crab = LookaheadParams {
            crab_max: 0.0,
            ..Default::default()
        };
        let worst = fly_unicycle(Profile::Improved, no_crab);
        // Measured: 0.22 m.
        assert!(worst > 0.1, "{worst} m");
    }
}
