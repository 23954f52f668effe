//! The MAVLink messages the bridge sends as a GCS: its HEARTBEAT, COMMAND_LONG, stream
//! requests (MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE), parameters and the
//! COMMAND_ACK that refuses a pass-through command; and what a pass-through GCS's message
//! does to a vehicle ([`gcs_access`], the one table of reads and writes).
//! The actuation setpoints are in [`crate::adapters`].

use mavlink::dialects::ardupilotmega::MavParamType;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA,
    COMMAND_LONG_DATA, HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
};

/// Component id of the autopilot (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT: u8 = ardupilot::AUTOPILOT_COMPONENT;

/// How often the bridge sends its heartbeat on every vehicle link: five times a second.
/// A vehicle's own GCS failsafe (FS_GCS_TIMEOUT, 5 s by default) counts only our
/// heartbeats, so their period sets how many in a row a lossy link must lose to trip it: at
/// 1 Hz, four or five (at 20 % frame loss, 0.2 to 1 trips expected per vehicle in ten
/// minutes); at 5 Hz some 24, never in practice. A heartbeat is 21 bytes, a few per cent
/// of the 50 Hz commands beside it.
pub const GCS_HEARTBEAT_PERIOD: std::time::Duration = std::time::Duration::from_millis(200);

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

/// What a GCS pass-through message does to the vehicle it reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GcsAccess {
    /// Reads nothing but the vehicle's state: forwarded from every GCS.
    Read,
    /// Changes the vehicle (arming, mode, setpoints, RC, parameters, mission and fence
    /// uploads, stream rates, ...): forwarded only from a GCS allowed to command
    /// (`[gcs] command_sysids`).
    Write,
}

/// The COMMAND_LONG / COMMAND_INT commands that only ask for something to be sent (the
/// superseded ones too: GCSs still send them).
#[allow(deprecated)]
const READ_COMMANDS: [MavCmd; 5] = [
    MavCmd::MAV_CMD_REQUEST_MESSAGE,
    MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    MavCmd::MAV_CMD_REQUEST_PROTOCOL_VERSION,
    MavCmd::MAV_CMD_GET_HOME_POSITION,
    MavCmd::MAV_CMD_REQUEST_CAMERA_INFORMATION,
];

/// Whether `msg` from a pass-through GCS only reads (parameters, the mission, fence and rally
/// download, logs, one-off message requests, heartbeat, time sync, ping) or changes the
/// vehicle. A list of reads, everything else a write: a message this table does not know
/// (or a frame the dialect cannot decode) is refused from a GCS without the permission.
///
/// REQUEST_DATA_STREAM and MAV_CMD_SET_MESSAGE_INTERVAL are writes: they change the rates the
/// bridge negotiated for its control loop (a GCS asking 2 Hz would starve the 50 Hz loop),
/// and a read-only GCS receives every stream the bridge asked for anyway.
#[allow(deprecated)] // MISSION_REQUEST and PING: older GCSs still send them
pub fn gcs_access(msg: Option<&MavMessage>) -> GcsAccess {
    use MavMessage as M;
    let read = match msg {
        Some(
            M::HEARTBEAT(_)
            | M::PARAM_REQUEST_READ(_)
            | M::PARAM_REQUEST_LIST(_)
            | M::PARAM_EXT_REQUEST_READ(_)
            | M::PARAM_EXT_REQUEST_LIST(_)
            | M::MISSION_REQUEST_LIST(_)
            | M::MISSION_REQUEST(_)
            | M::MISSION_REQUEST_INT(_)
            | M::MISSION_ACK(_)
            | M::LOG_REQUEST_LIST(_)
            | M::LOG_REQUEST_DATA(_)
            | M::LOG_REQUEST_END(_)
            | M::AUTOPILOT_VERSION_REQUEST(_)
            | M::TIMESYNC(_)
            | M::PING(_),
        ) => true,
        Some(M::COMMAND_LONG(c)) => READ_COMMANDS.contains(&c.command),
        Some(M::COMMAND_INT(c)) => READ_COMMANDS.contains(&c.command),
        _ => false,
    };
    if read {
        GcsAccess::Read
    } else {
        GcsAccess::Write
    }
}

/// The commands that change a vehicle's mode or arming (or fly it elsewhere by themselves).
const MODE_OR_ARMING_COMMANDS: [MavCmd; 7] = [
    MavCmd::MAV_CMD_DO_SET_MODE,
    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
    MavCmd::MAV_CMD_NAV_LAND,
    MavCmd::MAV_CMD_NAV_TAKEOFF,
    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MavCmd::MAV_CMD_DO_FLIGHTTERMINATION,
    MavCmd::MAV_CMD_MISSION_START,
];

/// What `msg` changes of a vehicle's mode or arming, by name, if it does (SET_MODE, or one
/// of the commands above).
#[allow(deprecated)] // SET_MODE: superseded, still sent by GCSs
pub fn mode_or_arming_change(msg: &MavMessage) -> Option<String> {
    if let MavMessage::SET_MODE(_) = msg {
        return Some("SET_MODE".into());
    }
    let (cmd, _, _) = command_of(msg)?;
    MODE_OR_ARMING_COMMANDS
        .contains(&cmd)
        .then(|| format!("{cmd:?}"))
}

/// The command of a COMMAND_LONG or COMMAND_INT, and who it targets.
pub fn command_of(msg: &MavMessage) -> Option<(MavCmd, u8, u8)> {
    match msg {
        MavMessage::COMMAND_LONG(c) => Some((c.command, c.target_system, c.target_component)),
        MavMessage::COMMAND_INT(c) => Some((c.command, c.target_system, c.target_component)),
        _ => None,
    }
}

/// COMMAND_ACK `result` for `command` to GCS `target` (system, component).
pub fn command_ack(command: MavCmd, result: MavResult, target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: target.0,
        target_component: target.1,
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

    #[test]
    #[allow(deprecated)] // SET_MODE
    fn a_gcs_reads_parameters_and_requests_messages_but_commands_nothing() {
        use mavlink::dialects::ardupilotmega::{PARAM_REQUEST_LIST_DATA, SET_MODE_DATA};
        assert_eq!(
            gcs_access(Some(&MavMessage::PARAM_REQUEST_LIST(
                PARAM_REQUEST_LIST_DATA::default()
            ))),
            GcsAccess::Read
        );
        assert_eq!(
            gcs_access(Some(&param_request_read(3, "GUID_OPTIONS"))),
            GcsAccess::Read
        );
        assert_eq!(gcs_access(Some(&request_message(3, 148))), GcsAccess::Read);
        assert_eq!(gcs_access(Some(&gcs_heartbeat())), GcsAccess::Read);
        let arm = command_long(3, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
        assert_eq!(gcs_access(Some(&arm)), GcsAccess::Write);
        assert_eq!(
            gcs_access(Some(&set_message_interval(3, 32, 1.0))),
            GcsAccess::Write
        );
        assert_eq!(
            gcs_access(Some(&param_set(3, "GUID_OPTIONS", 0.0))),
            GcsAccess::Write
        );
        assert_eq!(
            gcs_access(Some(&MavMessage::SET_MODE(SET_MODE_DATA::default()))),
            GcsAccess::Write
        );
        assert_eq!(gcs_access(None), GcsAccess::Write);
        assert_eq!(
            mode_or_arming_change(&arm).as_deref(),
            Some("MAV_CMD_COMPONENT_ARM_DISARM")
        );
        assert_eq!(mode_or_arming_change(&request_message(3, 148)), None);
        assert_eq!(
            command_of(&arm),
            Some((MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 3, AUTOPILOT))
        );
    }
}
