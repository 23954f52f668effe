//! # What an autopilot wants sent, and to whom
//!
//! Layout: [`ClientId`] and [`Dest`] (every client or the one that asked), [`Action`] (a ready
//! message or a telemetry message to build from the vehicle's state), and the STATUSTEXT
//! helpers [`statustext`] and [`say`].

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity, STATUSTEXT_DATA};

/// Identifies one connected client (a TCP connection or the UDP peer) of a vehicle.
pub type ClientId = u64;

/// Where a reply goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dest {
    /// Every client of the vehicle (HEARTBEAT, STATUSTEXT, PARAM_VALUE, streams).
    All,
    /// Only the client that asked (COMMAND_ACK, requested messages).
    Client(ClientId),
}

/// What the autopilot wants sent.
// Actions live briefly in a reused buffer; boxing every message would cost an allocation each.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Send {
        dest: Dest,
        msg: MavMessage,
    },
    /// A telemetry message built from the vehicle's current state.
    Telemetry {
        dest: Dest,
        id: u32,
    },
}

/// ArduPilot's STATUSTEXT text capacity (bytes per chunk).
const CHUNK: usize = 50;

/// A STATUSTEXT (text cut at 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut end = text.len().min(CHUNK);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text[..end].into(),
        id: 0,
        chunk_seq: 0,
    })
}

/// Queues a STATUSTEXT for every client.
pub fn say(out: &mut Vec<Action>, severity: MavSeverity, text: &str) {
    out.push(Action::Send {
        dest: Dest::All,
        msg: statustext(severity, text),
    });
}

/// Queues a text longer than one STATUSTEXT as ArduPilot sends it: 50-byte chunks sharing
/// the non-zero `id`, numbered by `chunk_seq` (a short text goes out whole with id 0).
pub fn say_chunked(out: &mut Vec<Action>, severity: MavSeverity, text: &str, id: u16) {
    if text.len() <= CHUNK {
        say(out, severity, text);
        return;
    }
    let mut rest = text;
    let mut seq: u8 = 0;
    while !rest.is_empty() {
        let mut end = rest.len().min(CHUNK);
        while !rest.is_char_boundary(end) {
            end -= 1;
        }
        out.push(Action::Send {
            dest: Dest::All,
            msg: MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: rest[..end].into(),
                id,
                chunk_seq: seq,
            }),
        });
        rest = &rest[end..];
        seq = seq.wrapping_add(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_texts_go_out_in_chunks_sharing_an_id() {
        let mut out = Vec::new();
        let text = "Requested rate for message ID 32 too fast. Increase SCHED_LOOP_RATE";
        say_chunked(&mut out, MavSeverity::MAV_SEVERITY_INFO, text, 3);
        let parts: Vec<(String, u16, u8)> = out
            .iter()
            .filter_map(|a| match a {
                Action::Send {
                    msg: MavMessage::STATUSTEXT(s),
                    ..
                } => Some((s.text.to_str().unwrap_or("").to_owned(), s.id, s.chunk_seq)),
                _ => None,
            })
            .collect();
        assert_eq!(parts.len(), 2);
        assert_eq!(
            parts[0].0,
            "Requested rate for message ID 32 too fast. Increas"
        );
        assert_eq!(parts[1], ("e SCHED_LOOP_RATE".to_owned(), 3, 1));
    }
}
