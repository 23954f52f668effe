//! The autopilot's own inner loops, run at the physics rate:
//!
//! * Rover (boat): a speed loop (PI on ground speed along the heading, with the hull's
//!   damping as feed-forward) giving tau_u, a heading loop (P on heading to a yaw-rate
//!   demand, PI on yaw rate) giving tau_r, and a sway loop holding sway speed at zero with
//!   the lateral thruster (tau_v), every output clamped to the configured |tau| limits. This
//!   is what runs behind the `velocity` profile (GUIDED SET_POSITION_TARGET_LOCAL_NED).
//!   A zero speed demand runs ArduPilot Rover's stop controller
//!   (`AR_AttitudeControl::get_throttle_out_stop`): it brakes to ATC_STOP_SPEED (0.1 m/s),
//!   then cuts the throttle and keeps it cut while the demand stays zero, so a stopped boat
//!   drifts (the plant's sideways thruster, if any, stops too). [`RoverDemand::Loiter`] is
//!   Rover LOITER's law (`ModeLoiter::update`): inside LOIT_RADIUS a zero speed on the held
//!   heading, outside it (distance - radius) x LOIT_SPEED_GAIN, reversing to a point behind.
//! * The `force` profile bypasses those loops: [`RoverDemand::Tau`] goes straight to the hull.
//! * Copter: position P to a velocity demand, velocity PI to an acceleration demand, the
//!   acceleration (plus gravity, for the airframe's known mass) to a force vector, tilt- and
//!   thrust-limited, then inverted to roll, pitch and thrust for the yaw target
//!   ([`crate::uav::UavInput::Attitude`], tracked by the plant's first-order attitude lag).
//!   Attitude targets (SET_ATTITUDE_TARGET) skip the outer loops; a climb-rate reading of
//!   the thrust uses the vertical velocity loop only. [`CopterDemand::Trajectory`] follows a
//!   moving reference (a stop, `autopilot::braking`) with its velocity and acceleration fed
//!   forward, optionally with the pilot's climb rate in place of the vertical position.
//!
//! The loops know the nominal model (mass, damping), never the disturbances or faults: an
//! efficiency fault or a bias shows up as tracking error that the integrators fight.

use std::f64::consts::{FRAC_PI_2, PI};

use controller::angle::wrap_angle;
use controller::types::{UavMeasurement, UsvMeasurement};
use nalgebra::{Vector2, Vector3};

use crate::uav::{UavInput, UavParams};
use crate::usv::UsvParams;

/// What the boat's autopilot is asked to do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RoverDemand {
    /// Motors off (disarmed, HOLD).
    Off,
    /// The `force` profile: tau applied as is (after the limits).
    Tau(Vector3<f64>),
    /// Ground speed (m/s, negative = reverse) along a world heading (rad).
    SpeedHeading { speed: f64, heading: f64 },
    /// Ground speed with a yaw-rate demand (rad/s).
    SpeedTurnRate { speed: f64, rate: f64 },
    /// Drive to a world (north, east) point at up to `speed`, stop within `radius`.
    Position {
        ne: Vector2<f64>,
        speed: f64,
        radius: f64,
    },
    /// Rover LOITER about a world (north, east) point: free within `radius`, outside it
    /// (distance - radius) x `gain`, at most `speed_max`.
    Loiter {
        ne: Vector2<f64>,
        radius: f64,
        gain: f64,
        speed_max: f64,
    },
}

/// Limits of the boat's loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoverLimits {
    pub tau_max: Vector3<f64>,
    /// Largest yaw-rate demand (rad/s).
    pub yaw_rate_max: f64,
    /// The hull has a sideways thruster and the sway loop uses it (the paper's fully actuated
    /// boat); without one (ArduPilot's motorboat) tau_v is 0.
    pub sway_thrust: bool,
}

/// The boat's loop states (integrators, the held heading, the stop controller's latch).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoverController {
    i_speed: f64,
    i_rate: f64,
    hold_heading: Option<f64>,
    /// Stopped under a zero speed demand: the throttle stays cut until the demand moves.
    stopped: bool,
}

/// ArduPilot Rover's ATC_STOP_SPEED (m/s): below it a zero speed demand cuts the throttle.
const STOP_SPEED: f64 = 0.1;

/// Gains of the boat's loops (ours; the paper hull's time constants are m/d = 10 s surge,
/// 6 s yaw, so the loops close at about 1 rad/s).
const K_HEADING: f64 = 1.5;
const K_SPEED: f64 = 1.5;
const KI_SPEED: f64 = 0.3;
const K_RATE: f64 = 4.0;
const KI_RATE: f64 = 1.0;
const K_SWAY: f64 = 2.0;

impl RoverController {
    /// Forgets integrators and the held heading.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// tau = [tau_u, tau_v, tau_r] for `demand` at measurement `m`.
    pub fn step(
        &mut self,
        m: &UsvMeasurement,
        hull: &UsvParams,
        demand: RoverDemand,
        lim: &RoverLimits,
        dt: f64,
    ) -> Vector3<f64> {
        let psi = m.eta.z;
        let (speed, rate_demand) = match demand {
            RoverDemand::Off => {
                self.reset();
                return Vector3::zeros();
            }
            RoverDemand::Tau(tau) => {
                self.reset();
                return clamp3(tau, &lim.tau_max);
            }
            RoverDemand::SpeedHeading { speed, heading } => {
                self.hold_heading = Some(heading);
                let err = wrap_angle(heading - psi);
                // Slow down while pointing the wrong way (no driving off sideways).
                (speed * err.cos().max(0.0), K_HEADING * err)
            }
            RoverDemand::SpeedTurnRate { speed, rate } => {
                self.hold_heading = None;
                (speed, rate)
            }
            RoverDemand::Position { ne, speed, radius } => {
                let d = ne - m.eta.xy();
                let dist = d.norm();
                if dist <= radius {
                    let heading = *self.hold_heading.get_or_insert(psi);
                    (0.0, K_HEADING * wrap_angle(heading - psi))
                } else {
                    let heading = d.y.atan2(d.x);
                    self.hold_heading = Some(heading);
                    let err = wrap_angle(heading - psi);
                    let v = speed.min(0.5 * (dist - radius) + 0.3);
                    (v * err.cos().max(0.0), K_HEADING * err)
                }
            }
            RoverDemand::Loiter {
                ne,
                radius,
                gain,
                speed_max,
            } => self.loiter(m, ne, radius, gain, speed_max),
        };
        let rate_d = rate_demand.clamp(-lim.yaw_rate_max, lim.yaw_rate_max);
        let (s, c) = psi.sin_cos();
        let ground_speed = m.vel_ne.x * c + m.vel_ne.y * s;
        // The stop controller: a zero demand brakes to STOP_SPEED, then the throttle is cut
        // (and stays cut while the demand stays zero).
        if speed != 0.0 {
            self.stopped = false;
        } else if ground_speed.abs() <= STOP_SPEED {
            self.stopped = true;
        }
        let e_u = speed - ground_speed;
        let e_r = rate_d - m.nu.z;
        let (mass, damp) = (hull.mass, hull.damping);
        let raw_u = damp.x * speed + mass.x * (K_SPEED * e_u + self.i_speed);
        let raw_r = damp.z * rate_d + mass.z * (K_RATE * e_r + self.i_rate);
        // Integrate only while not saturated (anti-windup).
        if raw_u.abs() < lim.tau_max.x {
            self.i_speed = (self.i_speed + KI_SPEED * e_u * dt).clamp(-2.0, 2.0);
        }
        if raw_r.abs() < lim.tau_max.z {
            self.i_rate = (self.i_rate + KI_RATE * e_r * dt).clamp(-2.0, 2.0);
        }
        let tau_v = if lim.sway_thrust && !self.stopped {
            -mass.y * K_SWAY * m.nu.y
        } else {
            0.0
        };
        let raw_u = if self.stopped {
            self.i_speed = 0.0;
            0.0
        } else {
            raw_u
        };
        clamp3(Vector3::new(raw_u, tau_v, raw_r), &lim.tau_max)
    }

    /// Speed and yaw-rate demands of Rover LOITER about `ne` (`ModeLoiter::update`, LOIT_TYPE
    /// 0: forward or reverse, whichever faces the point).
    fn loiter(
        &mut self,
        m: &UsvMeasurement,
        ne: Vector2<f64>,
        radius: f64,
        gain: f64,
        speed_max: f64,
    ) -> (f64, f64) {
        let psi = m.eta.z;
        let d = ne - m.eta.xy();
        let dist = d.norm();
        if dist <= radius {
            let heading = *self.hold_heading.get_or_insert(psi);
            return (0.0, K_HEADING * wrap_angle(heading - psi));
        }
        let mut heading = d.y.atan2(d.x);
        let mut speed = ((dist - radius) * gain).min(speed_max);
        let mut err = wrap_angle(heading - psi);
        if err.abs() > FRAC_PI_2 {
            heading = wrap_angle(heading + PI);
            err = wrap_angle(heading - psi);
            speed = -speed;
        }
        // 45 degrees off reduces the speed to 75 %, 90 degrees to 50 %.
        speed *= 1.0 - (err.abs() / FRAC_PI_2).min(1.0) * 0.5;
        self.hold_heading = Some(heading);
        (speed, K_HEADING * err)
    }
}

fn clamp3(v: Vector3<f64>, max: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        v.x.clamp(-max.x, max.x),
        v.y.clamp(-max.y, max.y),
        v.z.clamp(-max.z, max.z),
    )
}

/// A copter yaw command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawCmd {
    /// Keep the current yaw target.
    Hold,
    /// Turn to this world yaw (rad), at most at the yaw-rate limit.
    Angle(f64),
    /// Turn at this rate (rad/s).
    Rate(f64),
}

/// The vertical channel of an attitude target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vertical {
    /// Climb rate demand (m/s, up positive).
    ClimbRate(f64),
    /// Normalised thrust, 0..1 of full thrust.
    Thrust(f64),
}

/// What the copter's autopilot is asked to do this step (world axes, altitude up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CopterDemand {
    /// Motors stopped or idling on the ground: no thrust, level.
    Idle,
    /// Go to and hold `p`, with velocity feed-forward `v_ff`.
    Position {
        p: Vector3<f64>,
        v_ff: Vector3<f64>,
        yaw: YawCmd,
    },
    /// Track velocity `v` with acceleration feed-forward `a_ff`.
    Velocity {
        v: Vector3<f64>,
        a_ff: Vector3<f64>,
        yaw: YawCmd,
    },
    /// Track acceleration `a` (gravity compensated by the autopilot).
    Accel { a: Vector3<f64>, yaw: YawCmd },
    /// Hold the horizontal position `ne` and descend at `rate` (m/s, positive down).
    Descend { ne: Vector2<f64>, rate: f64 },
    /// Follow the reference `p`, `v`, `a` (a stop); with `climb`, that climb rate (m/s, up
    /// positive) replaces the vertical reference.
    Trajectory {
        p: Vector3<f64>,
        v: Vector3<f64>,
        a: Vector3<f64>,
        climb: Option<f64>,
        yaw: YawCmd,
    },
    /// Roll and pitch (rad), yaw, and the vertical channel.
    Attitude {
        roll: f64,
        pitch: f64,
        yaw: YawCmd,
        vertical: Vertical,
    },
}

/// Limits of the copter's loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopterLimits {
    pub thrust_max: f64,
    pub tilt_max: f64,
    pub speed_xy: f64,
    pub speed_up: f64,
    pub speed_down: f64,
    pub accel_xy: f64,
    pub yaw_rate_max: f64,
}

/// The copter's loop states.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CopterController {
    i_vel: Vector3<f64>,
    yaw_target: Option<f64>,
}

const KP_XY: f64 = 1.0;
const KV_XY: f64 = 2.5;
const KI_XY: f64 = 0.5;
const KP_Z: f64 = 1.0;
const KV_Z: f64 = 4.0;
const KI_Z: f64 = 1.5;

impl CopterController {
    /// Forgets integrators and the yaw target.
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The current yaw target (the measured yaw before the first command).
    pub fn yaw_target(&self) -> Option<f64> {
        self.yaw_target
    }

    fn update_yaw(&mut self, yaw: YawCmd, m: &UavMeasurement, lim: &CopterLimits, dt: f64) -> f64 {
        let current = *self.yaw_target.get_or_insert(m.yaw);
        let next = match yaw {
            YawCmd::Hold => current,
            YawCmd::Angle(a) => {
                let step = lim.yaw_rate_max * dt;
                current + wrap_angle(a - current).clamp(-step, step)
            }
            YawCmd::Rate(r) => current + r.clamp(-lim.yaw_rate_max, lim.yaw_rate_max) * dt,
        };
        let next = wrap_angle(next);
        self.yaw_target = Some(next);
        next
    }

    /// The attitude input for `demand` at measurement `m`.
    pub fn step(
        &mut self,
        m: &UavMeasurement,
        airframe: &UavParams,
        demand: CopterDemand,
        lim: &CopterLimits,
        dt: f64,
    ) -> UavInput {
        let weight = airframe.mass * airframe.gravity;
        match demand {
            CopterDemand::Idle => {
                self.i_vel = Vector3::zeros();
                let yaw = self.update_yaw(YawCmd::Hold, m, lim, dt);
                UavInput::Attitude {
                    roll: 0.0,
                    pitch: 0.0,
                    yaw,
                    thrust: 0.0,
                }
            }
            CopterDemand::Position { p, v_ff, yaw } => {
                let e = p - m.p;
                let v_xy = clamp_norm(Vector2::new(e.x, e.y) * KP_XY + v_ff.xy(), lim.speed_xy);
                let v_z = (KP_Z * e.z + v_ff.z).clamp(-lim.speed_down, lim.speed_up);
                let v = Vector3::new(v_xy.x, v_xy.y, v_z);
                self.velocity(m, airframe, v, Vector3::zeros(), yaw, lim, dt)
            }
            CopterDemand::Velocity { v, a_ff, yaw } => {
                let v_xy = clamp_norm(v.xy(), lim.speed_xy);
                let v = Vector3::new(v_xy.x, v_xy.y, v.z.clamp(-lim.speed_down, lim.speed_up));
                self.velocity(m, airframe, v, a_ff, yaw, lim, dt)
            }
            CopterDemand::Trajectory {
                p,
                v,
                a,
                climb,
                yaw,
            } => {
                let e = p - m.p;
                let v_xy = clamp_norm(e.xy() * KP_XY + v.xy(), lim.speed_xy);
                let (v_z, a_z) = match climb {
                    Some(c) => (c, 0.0),
                    None => ((KP_Z * e.z + v.z).clamp(-lim.speed_down, lim.speed_up), a.z),
                };
                let v_d = Vector3::new(v_xy.x, v_xy.y, v_z);
                self.velocity(m, airframe, v_d, Vector3::new(a.x, a.y, a_z), yaw, lim, dt)
            }
            CopterDemand::Descend { ne, rate } => {
                let e = ne - m.p.xy();
                let v_xy = clamp_norm(e * KP_XY, lim.speed_xy);
                let v = Vector3::new(v_xy.x, v_xy.y, -rate.abs());
                self.velocity(m, airframe, v, Vector3::zeros(), YawCmd::Hold, lim, dt)
            }
            CopterDemand::Accel { a, yaw } => {
                self.i_vel = Vector3::zeros();
                let yaw = self.update_yaw(yaw, m, lim, dt);
                let f = airframe.mass * (a + Vector3::new(0.0, 0.0, airframe.gravity));
                force_to_attitude(f, yaw, lim)
            }
            CopterDemand::Attitude {
                roll,
                pitch,
                yaw,
                vertical,
            } => {
                let yaw = self.update_yaw(yaw, m, lim, dt);
                let roll = roll.clamp(-lim.tilt_max, lim.tilt_max);
                let pitch = pitch.clamp(-lim.tilt_max, lim.tilt_max);
                let tilt_cos = (roll.cos() * pitch.cos()).max(0.3);
                let thrust = match vertical {
                    Vertical::Thrust(t) => {
                        self.i_vel = Vector3::zeros();
                        t.clamp(0.0, 1.0) * lim.thrust_max
                    }
                    // The caller's climb rate is within its own limits (the guided thrust
                    // reading's WPNAV speeds, the pilot's PILOT_SPEED_UP/DN).
                    Vertical::ClimbRate(c) => {
                        let e = c - m.v.z;
                        self.i_vel.z = (self.i_vel.z + KI_Z * e * dt).clamp(-3.0, 3.0);
                        let a_up = KV_Z * e + self.i_vel.z;
                        (airframe.mass * (a_up + airframe.gravity)) / tilt_cos
                    }
                };
                let _ = weight;
                UavInput::Attitude {
                    roll,
                    pitch,
                    yaw,
                    thrust: thrust.clamp(0.0, lim.thrust_max),
                }
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn velocity(
        &mut self,
        m: &UavMeasurement,
        airframe: &UavParams,
        v_d: Vector3<f64>,
        a_ff: Vector3<f64>,
        yaw: YawCmd,
        lim: &CopterLimits,
        dt: f64,
    ) -> UavInput {
        let yaw = self.update_yaw(yaw, m, lim, dt);
        let e = v_d - m.v;
        let gains_p = Vector3::new(KV_XY, KV_XY, KV_Z);
        let gains_i = Vector3::new(KI_XY, KI_XY, KI_Z);
        self.i_vel += gains_i.component_mul(&e) * dt;
        self.i_vel = Vector3::new(
            self.i_vel.x.clamp(-2.0, 2.0),
            self.i_vel.y.clamp(-2.0, 2.0),
            self.i_vel.z.clamp(-3.0, 3.0),
        );
        let a = gains_p.component_mul(&e) + self.i_vel + a_ff;
        let a_xy = clamp_norm(a.xy(), lim.accel_xy);
        let a = Vector3::new(a_xy.x, a_xy.y, a.z.clamp(-airframe.gravity * 0.8, 8.0));
        let f = airframe.mass * (a + Vector3::new(0.0, 0.0, airframe.gravity));
        force_to_attitude(f, yaw, lim)
    }
}

fn clamp_norm(v: Vector2<f64>, max: f64) -> Vector2<f64> {
    let n = v.norm();
    if n > max && n > 0.0 {
        v * (max / n)
    } else {
        v
    }
}

/// Roll, pitch and thrust that point the thrust along F = [north, east, up] at `yaw`
/// (inverse of [`crate::uav::attitude_force`]); the tilt is limited first, then the thrust,
/// keeping the vertical component where the limits bite.
pub fn force_to_attitude(f: Vector3<f64>, yaw: f64, lim: &CopterLimits) -> UavInput {
    let up = f.z.max(0.0);
    let mut h = f.xy();
    let h_max = up * lim.tilt_max.tan();
    if h.norm() > h_max {
        h = clamp_norm(h, h_max);
    }
    let mut thrust = (h.norm_squared() + up * up).sqrt();
    if thrust > lim.thrust_max {
        // Keep what vertical force we can, spend the rest horizontally.
        let up_kept = up.min(lim.thrust_max);
        let h_left = (lim.thrust_max * lim.thrust_max - up_kept * up_kept)
            .max(0.0)
            .sqrt();
        h = clamp_norm(h, h_left);
        thrust = lim.thrust_max;
    }
    let (s, c) = yaw.sin_cos();
    let forward = c * h.x + s * h.y;
    let right = -s * h.x + c * h.y;
    let (roll, pitch) = if thrust > 1e-9 {
        (
            (right / thrust).clamp(-1.0, 1.0).asin(),
            (-forward).atan2(up),
        )
    } else {
        (0.0, 0.0)
    };
    UavInput::Attitude {
        roll,
        pitch,
        yaw,
        thrust,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::uav::attitude_force;

    fn lim() -> CopterLimits {
        CopterLimits {
            thrust_max: 19.6,
            tilt_max: 30f64.to_radians(),
            speed_xy: 5.0,
            speed_up: 2.5,
            speed_down: 1.5,
            accel_xy: 5.0,
            yaw_rate_max: 1.5,
        }
    }

    #[test]
    fn force_to_attitude_inverts_attitude_force() {
        for (f, yaw) in [
            (Vector3::new(1.0, -2.0, 9.8), 0.3),
            (Vector3::new(0.0, 0.0, 9.8), -2.0),
            (Vector3::new(-3.0, 1.0, 12.0), 1.7),
        ] {
            let UavInput::Attitude {
                roll,
                pitch,
                yaw: y,
                thrust,
            } = force_to_attitude(f, yaw, &lim())
            else {
                panic!("attitude expected");
            };
            let back = attitude_force(roll, pitch, y, thrust);
            assert!((back - f).norm() < 1e-9, "{f} -> {back}");
        }
    }

    #[test]
    fn tilt_and_thrust_limits() {
        let UavInput::Attitude {
            roll,
            pitch,
            thrust,
            ..
        } = force_to_attitude(Vector3::new(50.0, 0.0, 9.8), 0.0, &lim())
        else {
            panic!("attitude expected");
        };
        assert!(pitch.abs() <= 30f64.to_radians() + 1e-9 && roll.abs() < 1e-9);
        assert!(thrust <= 19.6 + 1e-9);
    }

    #[test]
    fn rover_speed_loop_pushes_forward_and_turns_the_right_way() {
        let mut c = RoverController::default();
        let m = UsvMeasurement::default();
        let hull = UsvParams::paper();
        let lim = RoverLimits {
            tau_max: Vector3::new(100.0, 80.0, 30.0),
            yaw_rate_max: 1.0,
            sway_thrust: true,
        };
        let tau = c.step(
            &m,
            &hull,
            RoverDemand::SpeedHeading {
                speed: 1.0,
                heading: 0.5,
            },
            &lim,
            0.005,
        );
        assert!(tau.x > 0.0 && tau.z > 0.0, "{tau}");
        let tau = c.step(
            &m,
            &hull,
            RoverDemand::Tau(Vector3::new(500.0, 0.0, -1.0)),
            &lim,
            0.005,
        );
        assert_eq!(tau, Vector3::new(100.0, 0.0, -1.0));
    }
}
