//! The actuation profiles, one type per vehicle kind (docs/design.md, "Actuation profiles").
//!
//! A profile is everything that depends on how a vehicle is flown: which output the
//! controller computes for it, the mode it is flown in, the MAVLink message its command
//! becomes ([`crate::adapters`] encodes them), its neutral command during a control pause,
//! and what its command means in the telemetry. The mission definition and the
//! configuration choose it once ([`UsvProfile::from_config`], [`UavProfile::from_config`]);
//! nothing else matches on the user's switches.

use controller::config::UsvOutput;
use controller::types::{UavCommand, UsvCommand};
use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::adapters::{self, RoverVelocityMode};
use crate::config::ScalingConfig;
use crate::firmware::{self, Mode};
use crate::model::{MissionDef, UavActuation, UsvActuation, UsvCommandTelemetry};

/// How the boats are flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "profile")]
pub enum UsvProfile {
    /// Rover GUIDED, SET_POSITION_TARGET_LOCAL_NED; `mode` says which of its forms.
    Velocity { mode: RoverVelocityMode },
    /// Rover MANUAL, MANUAL_CONTROL normalised against `tau_max` [N, N, N m].
    Force { tau_max: [f64; 3] },
}

impl UsvProfile {
    /// The profile of `mission.usv_actuation`, with the scalings of `s`.
    pub fn from_config(mission: &MissionDef, s: &ScalingConfig) -> Self {
        match mission.usv_actuation {
            UsvActuation::Velocity => Self::Velocity {
                mode: s.rover_velocity,
            },
            UsvActuation::Force => Self::Force {
                tau_max: s.usv_tau_max,
            },
        }
    }

    /// What the controller computes for this profile.
    pub fn controller_output(&self) -> UsvOutput {
        match self {
            // The look-ahead loop's forward speed and turn rate.
            Self::Velocity {
                mode: RoverVelocityMode::TurnRate,
            } => UsvOutput::SpeedTurnRate,
            // The paper's full law: eq 25's force, with eq 21's velocity beside it (the
            // `course` and `velocity` forms send the latter).
            _ => UsvOutput::Force,
        }
    }

    /// The mode a controlled boat is flown in.
    pub fn guided_mode(&self) -> Mode {
        match self {
            Self::Velocity { .. } => firmware::ROVER_GUIDED,
            Self::Force { .. } => firmware::ROVER_MANUAL,
        }
    }

    /// The controller's command `c` to boat `target` at heading `psi`.
    pub fn command(&self, target: u8, boot_ms: u32, c: &UsvCommand, psi: f64) -> MavMessage {
        match self {
            Self::Velocity { mode } => {
                adapters::usv_velocity_command(*mode, target, boot_ms, c, psi)
            }
            Self::Force { tau_max } => adapters::usv_force(target, &c.tau, tau_max),
        }
    }

    /// The command of a control pause: stand still (zero speed and turn rate, or zero force).
    pub fn neutral(&self, target: u8, boot_ms: u32) -> MavMessage {
        match self {
            Self::Velocity { .. } => adapters::usv_speed_turn_rate(target, boot_ms, 0.0, 0.0),
            Self::Force { tau_max } => adapters::usv_force(target, &Vector3::zeros(), tau_max),
        }
    }

    /// The command as the telemetry shows it.
    pub fn telemetry(&self, c: &UsvCommand) -> UsvCommandTelemetry {
        match self {
            Self::Velocity {
                mode: RoverVelocityMode::TurnRate,
            } => UsvCommandTelemetry::SpeedTurnRate {
                speed: c.speed,
                turn_rate: c.turn_rate,
                psi_r: c.psi_d,
            },
            Self::Velocity { .. } => UsvCommandTelemetry::Velocity {
                u: c.v_body.x,
                v: c.v_body.y,
                psi_d: c.psi_d,
            },
            Self::Force { .. } => UsvCommandTelemetry::Force {
                tau_u: c.tau.x,
                tau_v: c.tau.y,
                tau_r: c.tau.z,
            },
        }
    }
}

/// How the copter is flown (always in Copter GUIDED).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "profile")]
pub enum UavProfile {
    /// SET_ATTITUDE_TARGET from the force F (eq 12), thrust normalised against
    /// `thrust_max_n`; needs GUID_OPTIONS' thrust bit.
    Attitude { thrust_max_n: f64 },
    /// SET_POSITION_TARGET_LOCAL_NED with the outer loop's velocity alpha_f.
    Velocity,
}

impl UavProfile {
    /// The profile of `mission.uav_actuation`, with the scalings of `s`.
    pub fn from_config(mission: &MissionDef, s: &ScalingConfig) -> Self {
        match mission.uav_actuation {
            UavActuation::Attitude => Self::Attitude {
                thrust_max_n: s.uav_thrust_max_n,
            },
            UavActuation::Velocity => Self::Velocity,
        }
    }

    /// The mode the copter is flown in.
    pub fn guided_mode(&self) -> Mode {
        firmware::COPTER_GUIDED
    }

    /// Whether the copter needs GUID_OPTIONS' thrust bit (set while prepared, cleared when
    /// stopped).
    pub fn thrust_is_thrust(&self) -> bool {
        matches!(self, Self::Attitude { .. })
    }

    /// Whether the efficiency and bias estimates see the actuators: only when the bridge
    /// commands thrust (in `velocity` the autopilot closes the thrust loop, and the
    /// estimates absorb its errors instead).
    pub fn faults_identifiable(&self) -> bool {
        matches!(self, Self::Attitude { .. })
    }

    /// The controller's command to copter `target`, yaw held at `yaw`.
    pub fn command(&self, target: u8, boot_ms: u32, c: &UavCommand, yaw: f64) -> MavMessage {
        match self {
            Self::Attitude { thrust_max_n } => {
                adapters::uav_attitude(target, boot_ms, &c.force, yaw, *thrust_max_n)
            }
            Self::Velocity => adapters::uav_velocity(target, boot_ms, &c.velocity),
        }
    }

    /// The command of a control pause: hover (`hold_force` balances the weight as the
    /// adaptive law last estimated it), or zero velocity.
    pub fn neutral(
        &self,
        target: u8,
        boot_ms: u32,
        hold_force: &Vector3<f64>,
        yaw: f64,
    ) -> MavMessage {
        match self {
            Self::Attitude { thrust_max_n } => {
                adapters::uav_attitude(target, boot_ms, hold_force, yaw, *thrust_max_n)
            }
            Self::Velocity => adapters::uav_velocity(target, boot_ms, &Vector3::zeros()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mission(usv: UsvActuation, uav: UavActuation) -> MissionDef {
        MissionDef {
            usv_actuation: usv,
            uav_actuation: uav,
            ..crate::config::default_mission()
        }
    }

    #[test]
    fn each_switch_pair_is_one_profile() {
        let s = ScalingConfig::default();
        let m = mission(UsvActuation::Force, UavActuation::Velocity);
        let usv = UsvProfile::from_config(&m, &s);
        assert_eq!(
            usv,
            UsvProfile::Force {
                tau_max: s.usv_tau_max
            }
        );
        assert_eq!(usv.guided_mode(), firmware::ROVER_MANUAL);
        assert_eq!(usv.controller_output(), UsvOutput::Force);
        let uav = UavProfile::from_config(&m, &s);
        assert_eq!(uav, UavProfile::Velocity);
        assert!(!uav.thrust_is_thrust() && !uav.faults_identifiable());
        let m = mission(UsvActuation::Velocity, UavActuation::Attitude);
        let usv = UsvProfile::from_config(&m, &s);
        assert_eq!(usv.controller_output(), UsvOutput::SpeedTurnRate);
        assert_eq!(usv.guided_mode(), firmware::ROVER_GUIDED);
        assert!(UavProfile::from_config(&m, &s).faults_identifiable());
    }

    #[test]
    fn neutral_commands_stand_still() {
        let usv = UsvProfile::Velocity {
            mode: RoverVelocityMode::TurnRate,
        };
        match usv.neutral(2, 0) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!((sp.vx, sp.vy, sp.yaw_rate), (0.0, 0.0, 0.0))
            }
            other => panic!("{other:?}"),
        }
        let force = UsvProfile::Force {
            tau_max: [100.0, 80.0, 30.0],
        };
        match force.neutral(2, 0) {
            MavMessage::MANUAL_CONTROL(m) => assert_eq!((m.x, m.y, m.r), (0, 0, 0)),
            other => panic!("{other:?}"),
        }
        match UavProfile::Velocity.neutral(5, 0, &Vector3::new(0.0, 0.0, 9.8), 0.0) {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
                assert_eq!((sp.vx, sp.vy, sp.vz), (0.0, 0.0, 0.0))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn telemetry_names_what_the_command_is() {
        let c = UsvCommand {
            speed: 0.5,
            turn_rate: 0.1,
            ..Default::default()
        };
        let usv = UsvProfile::Velocity {
            mode: RoverVelocityMode::TurnRate,
        };
        let json = serde_json::to_value(usv.telemetry(&c)).expect("serialises");
        assert_eq!(json["kind"], "speed_turn_rate");
        assert_eq!(json["speed"], 0.5);
    }
}
