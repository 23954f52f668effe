//! MAVLink framing: our own frame extractor over a byte buffer (v1 and v2, signed v2 too), the
//! `mavlink` crate's CRC and payload parser, and the encoder.
//!
//! The same [`Decoder`] serves streams (TCP, serial: bytes arrive in arbitrary chunks) and
//! datagrams. A byte that does not start a CRC-valid frame is skipped and counted; a frame
//! whose CRC is valid but whose payload does not decode (an enum value unknown to the
//! dialect) is counted too, and so is one whose payload is longer than its message's
//! longest ([`max_payload_len`]), which is dropped. [`layout`] is the one statement of the
//! frame lengths. Nothing here panics on any input.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const V2_SIGNED: u8 = ardupilot::signing::IFLAG_SIGNED;
const SIGNATURE_LEN: usize = ardupilot::signing::SIGNATURE_LEN;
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
    /// CRC-valid frames whose payload is longer than their message's (refused).
    pub oversize: u64,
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

    /// Discards the bytes waiting for the rest of a frame (a datagram's incomplete tail);
    /// how many. The buffer keeps its memory for the next datagram.
    pub fn discard_pending(&mut self) -> usize {
        let n = self.buf.len();
        self.buf.clear();
        n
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
                Try::Drop(len) => {
                    self.buf.drain(..len);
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
        let l = match layout(b) {
            Ok(l) => l,
            Err(LayoutError::Short) => return Try::NeedMore,
            Err(LayoutError::NotAFrame) => return Try::Skip,
        };
        if b.len() < l.len {
            return Try::NeedMore;
        }
        let (seq, sys, comp, id) = match l.version {
            MavlinkVersion::V1 => (b[2], b[3], b[4], u32::from(b[5])),
            MavlinkVersion::V2 => (
                b[4],
                b[5],
                b[6],
                u32::from(b[7]) | (u32::from(b[8]) << 8) | (u32::from(b[9]) << 16),
            ),
        };
        let crc_at = l.header_len + l.payload_len;
        let crc = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
        let extra = MavMessage::extra_crc(id);
        if mavlink::calculate_crc(&b[1..crc_at], extra) != crc {
            self.stats.bad_crc += 1;
            return Try::Skip;
        }
        // A CRC-valid frame longer than its message: refused whole (the parser would read
        // the start and ignore the rest).
        if max_payload_len(id).is_none_or(|max| l.payload_len > max) {
            self.stats.oversize += 1;
            return Try::Drop(l.len);
        }
        let payload = &b[l.header_len..crc_at];
        let message = MavMessage::parse(l.version, id, payload).ok();
        Try::Frame(
            l.len,
            Box::new(Frame {
                raw: b[..l.len].to_vec(),
                version: l.version,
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

/// Where the parts of one frame are, read from its first three bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub version: MavlinkVersion,
    /// Bytes before the payload, the start byte included (6 in v1, 10 in v2).
    pub header_len: usize,
    pub payload_len: usize,
    /// A MAVLink 2 frame with a signature (13 bytes after the CRC).
    pub signed: bool,
    /// The whole frame's length.
    pub len: usize,
}

/// Why [`layout`] found no frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("fewer than the three bytes that give a frame's length")]
    Short,
    #[error("not a frame start (or incompatibility flags we do not know)")]
    NotAFrame,
}

/// The layout of the frame that starts at `head[0]`: the one statement of MAVLink's frame
/// lengths (v1: 6 + payload + 2; v2: 10 + payload + 2, + 13 when signed), used by the
/// decoder, the replay's tlog reader and the tests.
pub fn layout(head: &[u8]) -> Result<Layout, LayoutError> {
    let (Some(&stx), Some(&plen)) = (head.first(), head.get(1)) else {
        return Err(match head.first() {
            None | Some(&STX_V1) | Some(&STX_V2) => LayoutError::Short,
            Some(_) => LayoutError::NotAFrame,
        });
    };
    let payload_len = usize::from(plen);
    match stx {
        STX_V1 => Ok(Layout {
            version: MavlinkVersion::V1,
            header_len: 6,
            payload_len,
            signed: false,
            len: 6 + payload_len + 2,
        }),
        STX_V2 => {
            let incompat = *head.get(2).ok_or(LayoutError::Short)?;
            if incompat & !V2_SIGNED != 0 {
                return Err(LayoutError::NotAFrame);
            }
            let signed = incompat & V2_SIGNED != 0;
            let sig = if signed { SIGNATURE_LEN } else { 0 };
            Ok(Layout {
                version: MavlinkVersion::V2,
                header_len: 10,
                payload_len,
                signed,
                len: 10 + payload_len + 2 + sig,
            })
        }
        _ => Err(LayoutError::NotAFrame),
    }
}

/// The longest payload message `id` has: the dialect's `MessageData::ENCODED_LEN`
/// (extensions included); `None` for an id the dialect does not know.
pub fn max_payload_len(id: u32) -> Option<usize> {
    // The dialect has no table of lengths by id. A v2 encoding writes every field (the
    // extensions too) before it cuts trailing zeros from the length it returns, so the
    // bytes it wrote are those equal in two buffers filled with different bytes beforehand.
    let message = MavMessage::default_message_from_id(id)?;
    let mut a = [0xAAu8; 255];
    let mut b = [0x55u8; 255];
    message.ser(MavlinkVersion::V2, &mut a);
    message.ser(MavlinkVersion::V2, &mut b);
    Some(a.iter().zip(&b).take_while(|(x, y)| x == y).count())
}

enum Try {
    NeedMore,
    Skip,
    /// A whole frame refused (counted): its bytes are dropped.
    Drop(usize),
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

/// The sequence number of a raw frame (v2: byte 4, v1: byte 2).
pub fn raw_sequence(raw: &[u8]) -> Option<u8> {
    match raw.first() {
        Some(&STX_V1) => raw.get(2).copied(),
        Some(&STX_V2) => raw.get(4).copied(),
        _ => None,
    }
}

/// The system id of a raw frame (for pass-through routing).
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

    #[test]
    fn sequence_of_v1_and_v2_frames() {
        assert_eq!(raw_sequence(&[0xFD, 9, 0, 0, 42, 1, 1]), Some(42));
        assert_eq!(raw_sequence(&[0xFE, 9, 7, 1, 1]), Some(7));
        assert_eq!(raw_sequence(&[0x00, 1, 2]), None);
        assert_eq!(raw_sequence(&[0xFD, 9]), None);
    }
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
    fn payload_limits_are_the_dialects_encoded_lengths() {
        use mavlink::dialects::ardupilotmega::{COMMAND_ACK_DATA, LOCAL_POSITION_NED_DATA};
        use mavlink::MessageData;
        assert_eq!(
            max_payload_len(HEARTBEAT_DATA::ID),
            Some(HEARTBEAT_DATA::ENCODED_LEN)
        );
        assert_eq!(
            max_payload_len(COMMAND_ACK_DATA::ID),
            Some(COMMAND_ACK_DATA::ENCODED_LEN)
        );
        assert_eq!(
            max_payload_len(LOCAL_POSITION_NED_DATA::ID),
            Some(LOCAL_POSITION_NED_DATA::ENCODED_LEN)
        );
        assert_eq!(max_payload_len(60_000), None);
    }

    #[test]
    fn an_oversize_payload_is_refused_and_counted() {
        // A HEARTBEAT with a 255-byte payload and a valid CRC, then a good frame.
        let mut f = vec![0xFD, 255, 0, 0, 0, 1, 1, 0, 0, 0];
        f.extend([0x11u8; 255]);
        let crc = mavlink::calculate_crc(&f[1..], MavMessage::extra_crc(0));
        f.extend(crc.to_le_bytes());
        f.extend(encode(MavlinkVersion::V2, header(1, 1), &heartbeat(3)).unwrap());
        let mut d = Decoder::new();
        d.push(&f);
        let got = d.next_frame().expect("the good frame");
        assert_eq!(got.message, Some(heartbeat(3)));
        assert!(d.next_frame().is_none());
        assert_eq!(d.stats.oversize, 1);
        assert_eq!(d.stats.skipped_bytes, 0);
    }

    #[test]
    fn layout_gives_every_frame_length() {
        let v1 = encode(MavlinkVersion::V1, header(1, 0), &heartbeat(0)).unwrap();
        let v2 = encode(MavlinkVersion::V2, header(1, 0), &heartbeat(0)).unwrap();
        assert_eq!(layout(&v1).map(|l| l.len), Ok(v1.len()));
        assert_eq!(layout(&v2).map(|l| l.len), Ok(v2.len()));
        let mut signed = Vec::new();
        ardupilot::signing::Signer::new(ardupilot::signing::SigningKey::from_bytes([1; 32]), 0)
            .encode(header(1, 0), &heartbeat(1), &mut signed);
        let l = layout(&signed).unwrap();
        assert!(l.signed);
        assert_eq!(l.len, signed.len());
        assert_eq!(layout(&[0xFD, 9]), Err(LayoutError::Short));
        assert_eq!(layout(&[]), Err(LayoutError::Short));
        assert_eq!(layout(&[0x00]), Err(LayoutError::NotAFrame));
        assert_eq!(layout(&[0xFD, 9, 0x04]), Err(LayoutError::NotAFrame));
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
