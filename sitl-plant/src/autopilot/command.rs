//! # Commands: COMMAND_LONG / COMMAND_INT in, COMMAND_ACK out
//!
//! Layout:
//!
//! * [`Command`]: the command number and its seven parameters, from either message (COMMAND_INT
//!   x and y are carried as parameters 5 and 6).
//! * [`Request`]: what the command asks, decoded from the parameters the way ArduPilot reads
//!   them (DO_SET_MODE param1 needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and param2 is the custom
//!   mode; ARM_DISARM param2 = 21196 forces; SET_MESSAGE_INTERVAL -1 stops, 0 restores the
//!   default; DO_FLIGHTTERMINATION param1 > 0.5 terminates).
//! * [`ack`]: the COMMAND_ACK every command is answered with, to the client that asked.
//!
//! The vehicle state machine executes a [`Request`] and picks the result.

// GET_MESSAGE_INTERVAL, REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION are deprecated in
// MAVLink but ground stations still send them and ArduPilot answers them.
#![allow(deprecated)]

use ardupilot::FORCE_ARM_MAGIC;
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavModeFlag, MavResult, COMMAND_ACK_DATA, COMMAND_INT_DATA,
    COMMAND_LONG_DATA,
};
use mavlink::MavHeader;

/// A command from COMMAND_LONG or COMMAND_INT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub cmd: MavCmd,
    pub p: [f32; 7],
}

impl Command {
    pub fn from_long(c: &COMMAND_LONG_DATA) -> Self {
        Self {
            cmd: c.command,
            p: [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ],
        }
    }

    pub fn from_int(c: &COMMAND_INT_DATA) -> Self {
        Self {
            cmd: c.command,
            p: [
                c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
            ],
        }
    }

    /// What the command asks.
    pub fn request(&self) -> Request {
        let p = &self.p;
        match self.cmd {
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let custom = u32::from(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits());
                Request::SetMode(((p[0] as u32) & custom != 0).then_some(p[1] as u32))
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = p[1] == FORCE_ARM_MAGIC;
                if p[0] == 1.0 {
                    Request::Arm { force }
                } else if p[0] == 0.0 {
                    Request::Disarm { force }
                } else {
                    Request::ArmInvalid
                }
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => Request::Takeoff {
                alt: f64::from(p[6]),
            },
            MavCmd::MAV_CMD_NAV_LAND => Request::Land,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => Request::ReturnToLaunch,
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => Request::SetMessageInterval {
                id: p[0] as u32,
                interval_us: p[1],
            },
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => Request::GetMessageInterval { id: p[0] as u32 },
            MavCmd::MAV_CMD_REQUEST_MESSAGE => Request::RequestMessage { id: p[0] as u32 },
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Request::AutopilotCapabilities,
            MavCmd::MAV_CMD_GET_HOME_POSITION => Request::HomePosition,
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => Request::ChangeSpeed { speed: p[1] },
            MavCmd::MAV_CMD_DO_FLIGHTTERMINATION => Request::FlightTermination {
                terminate: p[0] > 0.5,
            },
            other => Request::Unsupported(other),
        }
    }
}

/// What a command asks of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// DO_SET_MODE: the custom mode, `None` without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.
    SetMode(Option<u32>),
    Arm {
        force: bool,
    },
    Disarm {
        force: bool,
    },
    /// ARM_DISARM with param1 neither 0 nor 1.
    ArmInvalid,
    /// NAV_TAKEOFF to `alt` m above home.
    Takeoff {
        alt: f64,
    },
    Land,
    ReturnToLaunch,
    /// SET_MESSAGE_INTERVAL: < 0 stops, 0 restores the default, > 0 is the interval (us).
    SetMessageInterval {
        id: u32,
        interval_us: f32,
    },
    GetMessageInterval {
        id: u32,
    },
    RequestMessage {
        id: u32,
    },
    AutopilotCapabilities,
    HomePosition,
    /// DO_CHANGE_SPEED param2 (m/s).
    ChangeSpeed {
        speed: f32,
    },
    /// DO_FLIGHTTERMINATION: param1 > 0.5 terminates.
    FlightTermination {
        terminate: bool,
    },
    Unsupported(MavCmd),
}

/// The COMMAND_ACK of `command` for the sender of `header`.
pub fn ack(header: &MavHeader, command: MavCmd, result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        // MAVLink 2 headers carry 8-bit system ids; the field is wider in the crate.
        target_system: header.system_id.min(255) as u8,
        target_component: header.component_id,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn long(command: MavCmd, p1: f32, p2: f32) -> Command {
        Command::from_long(&COMMAND_LONG_DATA {
            command,
            param1: p1,
            param2: p2,
            ..Default::default()
        })
    }

    #[test]
    fn decodes_like_ardupilot() {
        assert_eq!(
            long(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 15.0).request(),
            Request::SetMode(Some(15))
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_DO_SET_MODE, 0.0, 15.0).request(),
            Request::SetMode(None)
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, FORCE_ARM_MAGIC).request(),
            Request::Arm { force: true }
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 2.0, 0.0).request(),
            Request::ArmInvalid
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, 1.0, 0.0).request(),
            Request::FlightTermination { terminate: true }
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_DO_FLIGHTTERMINATION, 0.0, 0.0).request(),
            Request::FlightTermination { terminate: false }
        );
        assert_eq!(
            long(MavCmd::MAV_CMD_DO_SET_SERVO, 1.0, 1500.0).request(),
            Request::Unsupported(MavCmd::MAV_CMD_DO_SET_SERVO)
        );
    }
}
