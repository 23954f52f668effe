//! What the guidance loops run this step ([`Demand`]), from the vehicle's mode, arming state
//! and guided target, per vehicle kind: a boat's speed and heading (or turn rate, position,
//! body forces), a copter's position, velocity, acceleration or attitude, its descent.
//!
//! Disarmed, the loops are off (a boat) or idle (a copter); a landed copter stays idle until
//! a takeoff or an attitude target lifts it.

use ardupilot::VehicleKind;
use nalgebra::Vector3;

use super::{
    Autopilot, COPTER_BRAKE, COPTER_GUIDED, COPTER_LAND, COPTER_LOITER, COPTER_RTL, ROVER_GUIDED,
    ROVER_LOITER, ROVER_MANUAL, ROVER_RTL,
};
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
        let hold_at = |p: Option<Vector3<f64>>| RoverDemand::Position {
            ne: p.unwrap_or(kin.p).xy(),
            speed,
            radius,
        };
        match self.mode {
            ROVER_MANUAL => match self.setpoint {
                Setpoint::UsvForce { tau } => RoverDemand::Tau(tau),
                _ => RoverDemand::Off,
            },
            ROVER_LOITER => hold_at(self.anchor),
            ROVER_RTL => hold_at(self.home),
            ROVER_GUIDED => match self.setpoint {
                Setpoint::RoverSpeedHeading { speed, heading } => {
                    RoverDemand::SpeedHeading { speed, heading }
                }
                Setpoint::RoverSpeedTurnRate { speed, rate } => {
                    RoverDemand::SpeedTurnRate { speed, rate }
                }
                Setpoint::RoverPosition { ne } => RoverDemand::Position { ne, speed, radius },
                Setpoint::RoverStop { heading } => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading,
                },
                _ => RoverDemand::SpeedHeading {
                    speed: 0.0,
                    heading: kin.yaw,
                },
            },
            _ => RoverDemand::Off,
        }
    }

    fn copter_demand(&self, kin: &Kinematics) -> CopterDemand {
        if !self.armed {
            return CopterDemand::Idle;
        }
        let attitude_target =
            matches!(self.setpoint, Setpoint::CopterAttitude { .. }) && self.mode == COPTER_GUIDED;
        if kin.on_ground && self.takeoff_alt.is_none() && !attitude_target {
            // Landed: motors idle until a takeoff (or an attitude target) lifts it.
            return CopterDemand::Idle;
        }
        let hold = |p: Option<Vector3<f64>>| CopterDemand::Position {
            p: p.unwrap_or(kin.p),
            v_ff: Vector3::zeros(),
            yaw: YawCmd::Hold,
        };
        let land_rate = self.params.get("LAND_SPEED", 50.0) / 100.0;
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
                _ => hold(self.anchor),
            },
            COPTER_LOITER | COPTER_BRAKE => hold(self.anchor),
            COPTER_LAND => CopterDemand::Descend {
                ne: self.anchor.unwrap_or(kin.p).xy(),
                rate: land_rate,
            },
            COPTER_RTL => {
                let home = self.home.unwrap_or(kin.p);
                if self.rtl_landing {
                    CopterDemand::Descend {
                        ne: home.xy(),
                        rate: land_rate,
                    }
                } else {
                    let rtl_alt = home.z + self.params.get("RTL_ALT", 1500.0) / 100.0;
                    let alt = self.anchor.map_or(kin.p.z, |a| a.z).max(rtl_alt);
                    hold(Some(Vector3::new(home.x, home.y, alt)))
                }
            }
            // STABILIZE / ALT_HOLD without sticks: level, hold the altitude.
            _ => CopterDemand::Attitude {
                roll: 0.0,
                pitch: 0.0,
                yaw: YawCmd::Hold,
                vertical: Vertical::ClimbRate(0.0),
            },
        }
    }
}
