//! The GCS pass-through's policy, sans-IO: what becomes of a frame a ground station sends on
//! a pass-through link. It goes to the vehicle it targets (every vehicle when broadcast),
//! unless it changes a vehicle (`mavmsg::gcs_access`) and its sender is not one of
//! `[gcs] command_sysids`: then it is refused and counted (`gcs_refused` in the status), and
//! a command is answered COMMAND_ACK `MAV_RESULT_DENIED` from the vehicle it targeted, so the
//! ground station stops waiting for that vehicle's answer. A change of mode or arming that
//! goes through is named, for the mission run to hold on (`MissionRun::outside_command`).
//!
//! The mission task acts on the [`Verdict`] (forwards, records, holds); every frame from the
//! vehicles goes to every pass-through link, which needs no policy.

use mavlink::dialects::ardupilotmega::MavResult;
use mavlink::{MavHeader, Message};

use crate::config::GcsConfig;
use crate::link::{codec, Frame};
use crate::mavmsg::{self, GcsAccess};

/// What becomes of a ground station's frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Forwarded to vehicle `target` (none: every vehicle link); `outside`: the change of
    /// mode or arming it asks for, and from whom.
    Forward {
        target: Option<u8>,
        outside: Option<String>,
    },
    /// Refused (and counted); `ack`: the encoded COMMAND_ACK DENIED to answer on its link.
    Refused { ack: Option<Vec<u8>> },
}

/// The pass-through's policy and its count of refusals.
#[derive(Debug, Clone)]
pub struct Passthrough {
    /// Ground stations allowed to change a vehicle.
    command_sysids: Vec<u8>,
    /// Our own system id: a refused command to no known vehicle is answered from it.
    our_sysid: u8,
    refused: u64,
}

impl Passthrough {
    pub fn new(gcs: &GcsConfig) -> Self {
        Self {
            command_sysids: gcs.command_sysids.clone(),
            our_sysid: gcs.sysid,
            refused: 0,
        }
    }

    /// Frames refused so far (a write from a GCS not allowed to command).
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// The verdict on `frame` from a ground station on `link`; `is_vehicle` tells the
    /// configured vehicles' system ids.
    pub fn judge(
        &mut self,
        link: usize,
        frame: &Frame,
        is_vehicle: impl Fn(u8) -> bool,
    ) -> Verdict {
        let sender = frame.header.system_id;
        let allowed = self
            .command_sysids
            .iter()
            .any(|id| u32::from(*id) == sender);
        if !allowed && mavmsg::gcs_access(frame.message.as_ref()) == GcsAccess::Write {
            return Verdict::Refused {
                ack: self.refuse(link, frame, is_vehicle),
            };
        }
        let target = frame
            .message
            .as_ref()
            .and_then(|m| m.target_system_id())
            .filter(|&t| t != 0);
        let outside = frame
            .message
            .as_ref()
            .and_then(mavmsg::mode_or_arming_change)
            .map(|what| format!("{what} from ground station {sender}"));
        Verdict::Forward { target, outside }
    }

    /// A pass-through write from a GCS without the permission: counted, not forwarded; a
    /// command is answered COMMAND_ACK DENIED from the vehicle it targets (the answer
    /// encoded here, in the frame's own MAVLink version).
    fn refuse(
        &mut self,
        link: usize,
        frame: &Frame,
        is_vehicle: impl Fn(u8) -> bool,
    ) -> Option<Vec<u8>> {
        self.refused += 1;
        let Some(msg) = frame.message.as_ref() else {
            tracing::debug!(
                link,
                id = frame.message_id,
                "pass-through: undecoded frame refused"
            );
            return None;
        };
        let Some((cmd, target, component)) = mavmsg::command_of(msg) else {
            tracing::debug!(
                link,
                message = msg.message_name(),
                "pass-through: read-only GCS, refused"
            );
            return None;
        };
        tracing::warn!(link, gcs = frame.header.system_id, command = ?cmd, target, "pass-through: command from a read-only GCS refused");
        let from = if is_vehicle(target) {
            target
        } else {
            self.our_sysid
        };
        let header = MavHeader {
            system_id: from.into(),
            component_id: if component == 0 {
                mavmsg::AUTOPILOT
            } else {
                component
            },
            sequence: 0,
        };
        let to = (
            u8::try_from(frame.header.system_id).unwrap_or(0),
            frame.header.component_id,
        );
        let ack = mavmsg::command_ack(cmd, MavResult::MAV_RESULT_DENIED, to);
        codec::encode(frame.version, header, &ack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::Decoder;
    use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage};
    use mavlink::MavlinkVersion;

    /// `msg` as it arrives from ground station `gcs`.
    fn from_gcs(gcs: u8, msg: &MavMessage) -> Frame {
        let header = MavHeader {
            system_id: gcs.into(),
            component_id: 190,
            sequence: 7,
        };
        let raw = codec::encode(MavlinkVersion::V2, header, msg).unwrap();
        let mut d = Decoder::new();
        d.push(&raw);
        d.next_frame().unwrap()
    }

    fn policy(command_sysids: Vec<u8>) -> Passthrough {
        Passthrough::new(&GcsConfig {
            command_sysids,
            ..GcsConfig::default()
        })
    }

    fn arm(target: u8) -> MavMessage {
        mavmsg::command_long(
            target,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    #[test]
    fn a_read_only_ground_station_reads_and_its_commands_are_denied_from_the_vehicle() {
        let mut p = policy(Vec::new());
        let vehicles = |id: u8| id == 2;
        let heartbeat = from_gcs(200, &mavmsg::gcs_heartbeat());
        assert_eq!(
            p.judge(0, &heartbeat, vehicles),
            Verdict::Forward {
                target: None,
                outside: None
            }
        );
        let Verdict::Refused { ack: Some(ack) } = p.judge(0, &from_gcs(200, &arm(2)), vehicles)
        else {
            panic!("a command from a read-only GCS is refused and answered");
        };
        assert_eq!(p.refused(), 1);
        let mut d = Decoder::new();
        d.push(&ack);
        let f = d.next_frame().unwrap();
        assert_eq!(f.header.system_id, 2, "denied from the vehicle it targeted");
        let Some(MavMessage::COMMAND_ACK(a)) = f.message else {
            panic!("not an ack: {:?}", f.message);
        };
        assert_eq!(a.result, MavResult::MAV_RESULT_DENIED);
        assert_eq!((a.target_system, a.target_component), (200, 190));
        // To a vehicle it does not know: denied from us.
        let Verdict::Refused { ack: Some(ack) } = p.judge(0, &from_gcs(200, &arm(9)), vehicles)
        else {
            panic!("refused and answered");
        };
        let mut d = Decoder::new();
        d.push(&ack);
        assert_eq!(d.next_frame().unwrap().header.system_id, 255);
        assert_eq!(p.refused(), 2);
    }

    #[test]
    fn an_allowed_ground_station_commands_and_its_mode_change_is_named() {
        let mut p = policy(vec![250]);
        let v = p.judge(0, &from_gcs(250, &arm(2)), |id| id == 2);
        assert_eq!(
            v,
            Verdict::Forward {
                target: Some(2),
                outside: Some("MAV_CMD_COMPONENT_ARM_DISARM from ground station 250".into())
            }
        );
        assert_eq!(p.refused(), 0);
    }
}
