//! What the guidance loops run this step ([`Demand`]), from the vehicle's mode, arming state
//! and guided target, per vehicle kind: a boat's speed and heading (or turn rate, position,
//! loiter, body forces), a copter's position, velocity, acceleration, stop or attitude, its
//! descent.
//!
//! Disarmed, the loops are off (a boat) or idle (a copter); a landed copter stays idle until
//! a takeoff or an attitude target lifts it. Rover HOLD cuts throttle and steering (the boat
//! drifts). Copter LOITER and ALT_HOLD take their climb rate from the pilot's throttle stick;
//! STABILIZE its thrust (the stick at the bottom: the motors at their minimum).

use ardupilot::VehicleKind;
use nalgebra::{Vector2, Vector3};

use super::copter::RtlStage;
use super::{
    Autopilot, COPTER_ALT_HOLD, COPTER_BRAKE, COPTER_GUIDED, COPTER_LAND, COPTER_LOITER,
    COPTER_RTL, COPTER_STABILIZE, ROVER_GUIDED, ROVER_LOITER, ROVER_MANUAL, ROVER_RTL,
};
use crate::autopilot::braking::Stopping;
use crate::autopilot::config::ThrottleStick;
use crate::autopilot::guidance::{CopterDemand, RoverDemand, Vertical, YawCmd};
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::setpoint::Setpoint;

/// What the guidance loops run this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    Rover(RoverDemand),
    Copter(CopterDemand),
}

impl Autopilot {
    /// What the loops should do now.
    pub fn demand(&self, kin: &Kinematics) -> Demand {
        match self.kind {
            VehicleKind::Rover => Demand::Rover(self.rover_demand(kin)),
            VehicleKind::Copter => Demand::Copter(self.copter_demand(kin)),
        }
    }

    fn rover_demand(&self, kin: &Kinematics) -> RoverDemand {
        if !self.armed {
            return RoverDemand::Off;
        }
        let speed = self.params.get("WP_SPEED", 3.0);
        let radius = self.params.get("WP_RADIUS", 2.0);
        let loiter = |ne: Vector2<f64>| RoverDemand::Loiter {
            ne,
            radius: self.params.get("LOIT_RADIUS", 2.0),
            gain: self.params.get("LOIT_SPEED_GAIN", 0.5),
            speed_max: speed,
        };
        let here = self.anchor.unwrap_or(kin.p).xy();
        match self.mode {
            ROVER_MANUAL => match self.setpoint {
                Setpoint::UsvForce { tau } => RoverDemand::Tau(tau),
                _ => RoverDemand::Off,
            },
            ROVER_LOITER => loiter(here),
            ROVER_RTL => match self.rover_rtl_loiter {
                Some(ne) => loiter(ne),
                None => RoverDemand::Position {
                    ne: self.home.unwrap_or(kin.p).xy(),
                    speed,
                    radius,
                },
            },
            ROVER_GUIDED => match self.setpoint {
                Setpoint::RoverSpeedHeading { speed, heading } => {
                    RoverDemand::SpeedHeading { speed, heading }
                }
                Setpoint::RoverSpeedTurnRate { speed, rate } => {
                    RoverDemand::SpeedTurnRate { speed, rate }
                }
                Setpoint::RoverPosition { ne } => RoverDemand::Position { ne, speed, radius },
                Setpoint::RoverLoiter { ne } => loiter(ne),
                _ => loiter(here),
            },
            // HOLD (and anything else): throttle and steering cut.
            _ => RoverDemand::Off,
        }
    }

    fn copter_demand(&self, kin: &Kinematics) -> CopterDemand {
        if !self.armed {
            return CopterDemand::Idle;
        }
        if kin.on_ground && self.takeoff_alt.is_none() && !self.attitude_target_lifts() {
            // Landed: motors idle until a takeoff (or an attitude target) lifts it.
            return CopterDemand::Idle;
        }
        let hold = |p: Vector3<f64>| CopterDemand::Position {
            p,
            v_ff: Vector3::zeros(),
            yaw: YawCmd::Hold,
        };
        let stop = |s: &Stopping, climb: Option<f64>| {
            let (p, v, a) = s.at(self.now);
            CopterDemand::Trajectory {
                p,
                v,
                a,
                climb,
                yaw: YawCmd::Hold,
            }
        };
        let level = |vertical: Vertical| CopterDemand::Attitude {
            roll: 0.0,
            pitch: 0.0,
            yaw: YawCmd::Hold,
            vertical,
        };
        let here = self.anchor.unwrap_or(kin.p);
        match self.mode {
            COPTER_GUIDED => match self.setpoint {
                Setpoint::CopterPosition { p, v_ff, yaw } => {
                    CopterDemand::Position { p, v_ff, yaw }
                }
                Setpoint::CopterVelocity { v, a_ff, yaw } => {
                    CopterDemand::Velocity { v, a_ff, yaw }
                }
                Setpoint::CopterAccel { a, yaw } => CopterDemand::Accel { a, yaw },
                Setpoint::CopterAttitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                } => CopterDemand::Attitude {
                    roll,
                    pitch,
                    yaw,
                    vertical,
                },
                Setpoint::CopterStop(s) => stop(&s, None),
                _ => hold(here),
            },
            // A takeoff in LOITER climbs under the takeoff's own target.
            COPTER_LOITER if self.takeoff_alt.is_some() => hold(here),
            COPTER_LOITER => {
                let climb =
                    (self.throttle_stick == ThrottleStick::Low).then(|| self.pilot_climb_now());
                match &self.hold {
                    Some(s) => stop(s, climb),
                    None => hold(here),
                }
            }
            COPTER_BRAKE => match &self.hold {
                Some(s) => stop(s, None),
                None => hold(here),
            },
            COPTER_ALT_HOLD => level(Vertical::ClimbRate(self.pilot_climb_now())),
            COPTER_STABILIZE => match self.throttle_stick {
                // Throttle at the bottom: the motors at their minimum, it falls.
                ThrottleStick::Low => level(Vertical::Thrust(0.0)),
                // Mid-stick is about hover thrust: the altitude roughly held.
                ThrottleStick::Mid => level(Vertical::ClimbRate(0.0)),
            },
            COPTER_LAND => {
                if self.land_pause_until.is_some_and(|u| self.now < u) {
                    hold(here)
                } else {
                    CopterDemand::Descend {
                        ne: here.xy(),
                        rate: self.land_rate(kin.p.z),
                    }
                }
            }
            COPTER_RTL => {
                let home = self.home.unwrap_or(kin.p);
                match self.rtl {
                    Some(RtlStage::Climb { target }) | Some(RtlStage::Return { target }) => {
                        hold(target)
                    }
                    Some(RtlStage::Loiter { at, .. }) => hold(at),
                    Some(RtlStage::Land) | None => CopterDemand::Descend {
                        ne: home.xy(),
                        rate: self.land_rate(kin.p.z),
                    },
                }
            }
            _ => level(Vertical::ClimbRate(0.0)),
        }
    }
}
