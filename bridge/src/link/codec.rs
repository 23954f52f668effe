//! MAVLink framing: our own frame extractor over a byte buffer (v1 and v2, signed v2 too), the
//! `mavlink` crate's CRC and payload parser, and the encoder.
//!
//! The same [`Decoder`] serves streams (TCP, serial: bytes arrive in arbitrary chunks) and
//! datagrams. A byte that does not start a CRC-valid frame is skipped and counted; a frame
//! whose CRC is valid but whose payload does not decode (an enum value unknown to the
//! dialect) is counted too. Nothing here panics on any input.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const V2_SIGNED: u8 = 0x01;
/// Upper bound of the decoder's buffer; older bytes are dropped (and counted) beyond it.
const MAX_BUFFER: usize = 64 * 1024;

/// One received frame: the raw bytes (for recording and pass-through) and, when it decodes,
/// the message.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub raw: Vec<u8>,
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub message_id: u32,
    pub message: Option<MavMessage>,
}

/// Counters of what the decoder threw away.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Bytes skipped while looking for a frame start (noise, broken frames).
    pub skipped_bytes: u64,
    /// Candidate frames whose CRC did not match (or whose id the dialect does not know).
    pub bad_crc: u64,
    /// CRC-valid frames whose payload did not decode.
    pub undecodable: u64,
    /// Frames decoded.
    pub frames: u64,
}

/// Incremental frame extractor.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    pub stats: DecodeStats,
}

impl Decoder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        if self.buf.len() > MAX_BUFFER {
            let drop = self.buf.len() - MAX_BUFFER;
            self.buf.drain(..drop);
            self.stats.skipped_bytes += drop as u64;
        }
    }

    /// Bytes waiting for the rest of a frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The next complete frame, or `None` when more bytes are needed.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            let start = self.buf.iter().position(|b| *b == STX_V1 || *b == STX_V2);
            match start {
                None => {
                    self.stats.skipped_bytes += self.buf.len() as u64;
                    self.buf.clear();
                    return None;
                }
                Some(s) if s > 0 => {
                    self.stats.skipped_bytes += s as u64;
                    self.buf.drain(..s);
                }
                Some(_) => {}
            }
            match self.try_frame() {
                Try::NeedMore => return None,
                Try::Skip => {
                    // Not a frame here: skip the start byte and look again.
                    self.stats.skipped_bytes += 1;
                    self.buf.drain(..1);
                }
                Try::Frame(len, frame) => {
                    self.buf.drain(..len);
                    match frame.message {
                        Some(_) => self.stats.frames += 1,
                        None => self.stats.undecodable += 1,
                    }
                    return Some(*frame);
                }
            }
        }
    }

    fn try_frame(&mut self) -> Try {
        let b = &self.buf;
        let (version, header_len, len) = match b.first() {
            Some(&STX_V1) => {
                let Some(&plen) = b.get(1) else {
                    return Try::NeedMore;
                };
                (MavlinkVersion::V1, 6usize, 6 + usize::from(plen) + 2)
            }
            Some(&STX_V2) => {
                let (Some(&plen), Some(&incompat)) = (b.get(1), b.get(2)) else {
                    return Try::NeedMore;
                };
                if incompat & !V2_SIGNED != 0 {
                    return Try::Skip;
                }
                let sig = if incompat & V2_SIGNED != 0 { 13 } else { 0 };
                (
                    MavlinkVersion::V2,
                    10usize,
                    10 + usize::from(plen) + 2 + sig,
                )
            }
            _ => return Try::Skip,
        };
        if b.len() < len {
            return Try::NeedMore;
        }
        let plen = usize::from(b[1]);
        let (seq, sys, comp, id) = match version {
            MavlinkVersion::V1 => (b[2], b[3], b[4], u32::from(b[5])),
            MavlinkVersion::V2 => (
                b[4],
                b[5],
                b[6],
                u32::from(b[7]) | (u32::from(b[8]) << 8) | (u32::from(b[9]) << 16),
            ),
        };
        let crc_at = header_len + plen;
        let crc = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
        let extra = MavMessage::extra_crc(id);
        if mavlink::calculate_crc(&b[1..crc_at], extra) != crc {
            self.stats.bad_crc += 1;
            return Try::Skip;
        }
        let payload = &b[header_len..crc_at];
        let message = MavMessage::parse(version, id, payload).ok();
        Try::Frame(
            len,
            Box::new(Frame {
                raw: b[..len].to_vec(),
                version,
                header: MavHeader {
                    system_id: u32::from(sys),
                    component_id: comp,
                    sequence: seq,
                },
                message_id: id,
                message,
            }),
        )
    }
}

enum Try {
    NeedMore,
    Skip,
    Frame(usize, Box<Frame>),
}

/// Encodes `message` with `header` in `version`; `None` if the message cannot be encoded in
/// that version (a v1 frame cannot carry an id above 255).
pub fn encode(version: MavlinkVersion, header: MavHeader, message: &MavMessage) -> Option<Vec<u8>> {
    if version == MavlinkVersion::V1 && message.message_id() > 255 {
        return None;
    }
    let mut out = Vec::with_capacity(280);
    mavlink::write_versioned_msg(&mut out, version, header, message).ok()?;
    Some(out)
}

/// The sequence number and system id of a raw frame (for pass-through routing).
pub fn raw_system_id(raw: &[u8]) -> Option<u8> {
    match raw.first() {
        Some(&STX_V1) => raw.get(3).copied(),
        Some(&STX_V2) => raw.get(5).copied(),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, PARAM_SET_DATA,
    };

    fn heartbeat(mode: u32) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: mode,
            mavtype: MavType::MAV_TYPE_SURFACE_BOAT,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn header(sys: u32, seq: u8) -> MavHeader {
        MavHeader {
            system_id: sys,
            component_id: 1,
            sequence: seq,
        }
    }

    #[test]
    fn decodes_v1_and_v2_in_any_chunking() {
        let mut bytes = encode(MavlinkVersion::V1, header(3, 7), &heartbeat(15)).unwrap();
        bytes.extend(encode(MavlinkVersion::V2, header(4, 8), &heartbeat(4)).unwrap());
        for chunk in [1, 2, 5, 17, bytes.len()] {
            let mut d = Decoder::new();
            let mut got = Vec::new();
            for c in bytes.chunks(chunk) {
                d.push(c);
                while let Some(f) = d.next_frame() {
                    got.push(f);
                }
            }
            assert_eq!(got.len(), 2, "chunk {chunk}");
            assert_eq!(got[0].version, MavlinkVersion::V1);
            assert_eq!(got[0].header.system_id, 3);
            assert_eq!(got[0].header.sequence, 7);
            assert_eq!(got[0].message, Some(heartbeat(15)));
            assert_eq!(got[1].version, MavlinkVersion::V2);
            assert_eq!(got[1].message, Some(heartbeat(4)));
            assert_eq!(got[0].raw.len() + got[1].raw.len(), bytes.len());
            assert_eq!(d.stats.skipped_bytes, 0);
        }
    }

    #[test]
    fn malformed_input_is_skipped_and_counted() {
        let good = encode(MavlinkVersion::V2, header(1, 0), &heartbeat(0)).unwrap();
        let mut corrupt = good.clone();
        let n = corrupt.len();
        corrupt[n - 3] ^= 0x55; // payload byte: CRC fails
        let mut bytes = vec![0x00, 0x13, 0xFE, 0x09, 0x01];
        bytes.extend(&corrupt);
        bytes.extend([0xFD, 0xFF, 0xFF]); // bad incompat flags
        bytes.extend(&good);
        bytes.extend([0xAB; 33]);
        let mut d = Decoder::new();
        d.push(&bytes);
        let mut got = Vec::new();
        while let Some(f) = d.next_frame() {
            got.push(f);
        }
        // The truncated v1 candidate at the start may swallow bytes while waiting; feed more
        // noise to flush it, then check the good frame came through.
        assert!(got.iter().any(|f| f.message == Some(heartbeat(0))));
        assert!(d.stats.skipped_bytes > 0);
        assert!(d.stats.bad_crc >= 1);
    }

    #[test]
    fn random_bytes_never_panic() {
        let mut d = Decoder::new();
        let mut x: u32 = 12345;
        for _ in 0..200_000 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let byte = (x >> 16) as u8;
            // Bias towards start markers to exercise the header paths.
            let byte = if byte.is_multiple_of(7) {
                0xFD
            } else if byte.is_multiple_of(11) {
                0xFE
            } else {
                byte
            };
            d.push(&[byte]);
            while d.next_frame().is_some() {}
        }
        assert!(d.pending() <= MAX_BUFFER);
    }

    #[test]
    fn v1_cannot_carry_large_ids() {
        let msg = MavMessage::PARAM_SET(PARAM_SET_DATA::default());
        assert!(encode(MavlinkVersion::V1, header(255, 0), &msg).is_some());
        let big = MavMessage::default_message_from_id(256).unwrap(); // SETUP_SIGNING
        assert!(encode(MavlinkVersion::V1, header(255, 0), &big).is_none());
        assert!(encode(MavlinkVersion::V2, header(255, 0), &big).is_some());
        let raw = encode(MavlinkVersion::V2, header(42, 0), &big).unwrap();
        assert_eq!(raw_system_id(&raw), Some(42));
    }
}
