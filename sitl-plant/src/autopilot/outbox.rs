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
