//! The MAVLink messages the bridge sends as a GCS: its HEARTBEAT, COMMAND_LONG, stream
//! requests (MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE) and parameters.
//! The actuation setpoints are in [`crate::adapters`].

use mavlink::dialects::ardupilotmega::MavParamType;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavState, MavType, COMMAND_LONG_DATA,
    HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};

/// Component id of the autopilot (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT: u8 = ardupilot::AUTOPILOT_COMPONENT;

/// The GCS heartbeat (MAV_TYPE_GCS, no autopilot).
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// COMMAND_LONG to `target`'s autopilot.
pub fn command_long(target: u8, cmd: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: cmd,
        target_system: target,
        target_component: AUTOPILOT,
        confirmation: 0,
    })
}

/// MAV_CMD_SET_MESSAGE_INTERVAL (511): stream message `id` at `hz`.
pub fn set_message_interval(target: u8, id: u32, hz: f64) -> MavMessage {
    let interval_us = (1e6 / hz.max(1e-3)).round() as f32;
    command_long(
        target,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// MAV_CMD_REQUEST_MESSAGE (512): send message `id` once.
pub fn request_message(target: u8, id: u32) -> MavMessage {
    command_long(
        target,
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

fn param_id(name: &str) -> mavlink::types::CharArray<16> {
    name.into()
}

pub fn param_request_read(target: u8, name: &str) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: target,
        target_component: AUTOPILOT,
        param_id: param_id(name),
    })
}

pub fn param_set(target: u8, name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system: target,
        target_component: AUTOPILOT,
        param_id: param_id(name),
        param_type: MavParamType::MAV_PARAM_TYPE_INT32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builders() {
        match set_message_interval(2, 32, 50.0) {
            MavMessage::COMMAND_LONG(c) => {
                assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
                assert_eq!((c.param1, c.param2, c.target_system), (32.0, 20_000.0, 2));
            }
            other => panic!("{other:?}"),
        }
        match param_set(5, "GUID_OPTIONS", 8.0) {
            MavMessage::PARAM_SET(p) => {
                assert_eq!(p.param_id.to_str().unwrap(), "GUID_OPTIONS");
                assert_eq!(p.param_value, 8.0);
            }
            other => panic!("{other:?}"),
        }
        assert!(
            matches!(gcs_heartbeat(), MavMessage::HEARTBEAT(h) if h.mavtype == MavType::MAV_TYPE_GCS)
        );
    }
}
