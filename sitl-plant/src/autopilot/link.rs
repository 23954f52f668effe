//! MAVLink framing over tokio byte streams and datagrams, using the `mavlink` crate's parser.
//!
//! * Reading accepts MAVLink 1 and 2 (pymavlink sends v1 until it hears v2). Bytes that are not
//!   a CRC-valid frame of the ardupilotmega dialect are skipped by the parser, which resyncs on
//!   the next start marker; frames that decode to an unknown enum value are counted and
//!   dropped. Only I/O errors (including EOF) end a link.
//! * Writing encodes one message with our header in the version the peer speaks: v2, or v1
//!   for a peer that has only ever sent v1.
//! * An instance with a signing key (`PlantConfig::signing`) signs everything it sends
//!   (MAVLink 2 whatever the peer speaks) and reads only frames signed with its key, newer
//!   than the last of their stream ([`ardupilot::signing`]); the others are dropped and
//!   counted. Stricter than ArduPilot, which once signing is set up still takes a few
//!   messages such as RADIO_STATUS unsigned.

use ardupilot::signing::{Signer, Verifier};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::{AsyncMavlinkReader, MAVLinkMessageRaw, MavHeader, MavlinkReader, MavlinkVersion};
use tokio::io::AsyncRead;

/// Component id the simulated autopilots send from (MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT_COMPONENT: u8 = 1;

/// Why a link stopped or a frame could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("link closed")]
    Closed,
    #[error("i/o error: {0}")]
    Io(#[from] std::io::Error),
    #[error("cannot encode {name}: {message}")]
    Encode { name: &'static str, message: String },
}

/// One received message with its header and the version of its frame.
#[derive(Debug, Clone)]
pub struct Received {
    pub header: MavHeader,
    pub version: MavlinkVersion,
    pub message: MavMessage,
}

/// Reads MAVLink messages (v1 or v2) from a byte stream.
pub struct FrameReader<R> {
    inner: AsyncMavlinkReader<R>,
    /// Set on a signing instance: only frames it accepts are read.
    verifier: Option<Verifier>,
    /// Frames with a valid CRC that did not decode (unknown enum values and the like).
    pub undecodable: u64,
    /// Frames refused by the verifier (unsigned, v1, wrongly signed, replayed).
    pub refused: u64,
}

impl<R: AsyncRead + Unpin> FrameReader<R> {
    pub fn new(source: R, verifier: Option<Verifier>) -> Self {
        Self {
            inner: AsyncMavlinkReader::new(source),
            verifier,
            undecodable: 0,
            refused: 0,
        }
    }

    /// The next decodable (and, signing, accepted) message; skips garbage. Errors only
    /// when the stream fails or ends.
    pub async fn next(&mut self) -> Result<Received, LinkError> {
        loop {
            match self.inner.read_any_raw_message::<MavMessage>().await {
                Ok(raw) if !accepted(self.verifier.as_mut(), &raw) => self.refused += 1,
                Ok(raw) => match decode_raw(&raw) {
                    Some(received) => return Ok(received),
                    None => self.undecodable += 1,
                },
                Err(MessageReadError::Io(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    return Err(LinkError::Closed)
                }
                Err(MessageReadError::Io(e)) => return Err(LinkError::Io(e)),
                Err(MessageReadError::Parse(_)) => self.undecodable += 1,
            }
        }
    }
}

/// Whether `verifier` (when signing) accepts `raw`.
fn accepted(verifier: Option<&mut Verifier>, raw: &MAVLinkMessageRaw) -> bool {
    let Some(v) = verifier else {
        return true;
    };
    let bytes = match raw {
        MAVLinkMessageRaw::V1(r) => r.raw_bytes(),
        MAVLinkMessageRaw::V2(r) => r.raw_bytes(),
    };
    v.check(bytes).is_ok()
}

/// Decodes a CRC-valid raw frame; `None` when its payload does not decode.
fn decode_raw(raw: &MAVLinkMessageRaw) -> Option<Received> {
    let version = raw.version();
    let header = MavHeader {
        system_id: raw.system_id(),
        component_id: raw.component_id(),
        sequence: raw.sequence(),
    };
    <MavMessage as mavlink::Message>::parse(version, raw.message_id(), raw.payload())
        .ok()
        .map(|message| Received {
            header,
            version,
            message,
        })
}

/// Decodes every message in one datagram (v1 or v2) that `verifier` (when signing)
/// accepts; garbage is skipped.
pub fn decode_datagram(bytes: &[u8], mut verifier: Option<&mut Verifier>) -> Vec<Received> {
    let mut out = Vec::new();
    let mut reader = MavlinkReader::new(bytes);
    loop {
        match reader.read_any_raw_message::<MavMessage>() {
            Ok(raw) if !accepted(verifier.as_deref_mut(), &raw) => continue,
            Ok(raw) => out.extend(decode_raw(&raw)),
            Err(MessageReadError::Parse(_)) => continue,
            Err(MessageReadError::Io(_)) => break,
        }
    }
    out
}

/// Encodes `message` from system `system_id` with sequence `sequence` in `version`, or
/// signed (MAVLink 2) by `signer` when given.
pub fn encode(
    version: MavlinkVersion,
    system_id: u8,
    sequence: u8,
    message: &MavMessage,
    signer: Option<&mut Signer>,
    out: &mut Vec<u8>,
) -> Result<(), LinkError> {
    let header = MavHeader {
        system_id: u32::from(system_id),
        component_id: AUTOPILOT_COMPONENT,
        sequence,
    };
    if let Some(signer) = signer {
        signer.encode(header, message, out);
        return Ok(());
    }
    out.clear();
    mavlink::write_versioned_msg(out, version, header, message)
        .map(|_| ())
        .map_err(|e| LinkError::Encode {
            name: mavlink::Message::message_name(message),
            message: e.to_string(),
        })
}

/// The version to answer a peer in: v2 unless it has only ever sent v1.
#[derive(Debug, Default, Clone, Copy)]
pub struct PeerVersion {
    seen_v1: bool,
    seen_v2: bool,
}

impl PeerVersion {
    pub fn observe(&mut self, v: MavlinkVersion) {
        match v {
            MavlinkVersion::V1 => self.seen_v1 = true,
            MavlinkVersion::V2 => self.seen_v2 = true,
        }
    }

    pub fn reply_version(&self) -> MavlinkVersion {
        if self.seen_v1 && !self.seen_v2 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[tokio::test]
    async fn reads_v1_and_v2_through_garbage() {
        // A v1 start marker claiming 9 bytes, then noise: skipped after its CRC fails.
        let mut bytes = vec![0x00, 0xFE, 0x09, 0x13, 0x01, 0x02, 0x03];
        let mut frame = Vec::new();
        encode(MavlinkVersion::V1, 7, 0, &heartbeat(), None, &mut frame).unwrap();
        bytes.extend_from_slice(&frame);
        bytes.extend_from_slice(&[0xAB; 40]);
        encode(MavlinkVersion::V2, 8, 1, &heartbeat(), None, &mut frame).unwrap();
        bytes.extend_from_slice(&frame);
        let mut r = FrameReader::new(&bytes[..], None);
        let a = r.next().await.unwrap();
        assert_eq!((a.header.system_id, a.version), (7, MavlinkVersion::V1));
        let b = r.next().await.unwrap();
        assert_eq!((b.header.system_id, b.version), (8, MavlinkVersion::V2));
        assert!(matches!(r.next().await, Err(LinkError::Closed)));
        let d = decode_datagram(&bytes, None);
        assert_eq!(d.len(), 2);
    }

    #[tokio::test]
    async fn a_signing_reader_takes_only_frames_signed_with_its_key() {
        use ardupilot::signing::SigningKey;
        let key = SigningKey::from_bytes([9; 32]);
        let mut bytes = Vec::new();
        let mut frame = Vec::new();
        encode(MavlinkVersion::V2, 7, 0, &heartbeat(), None, &mut frame).unwrap();
        bytes.extend_from_slice(&frame);
        let mut other = Signer::new(SigningKey::from_bytes([1; 32]), 0);
        encode(
            MavlinkVersion::V2,
            7,
            1,
            &heartbeat(),
            Some(&mut other),
            &mut frame,
        )
        .unwrap();
        bytes.extend_from_slice(&frame);
        let mut ours = Signer::new(key.clone(), 0);
        encode(
            MavlinkVersion::V1,
            8,
            2,
            &heartbeat(),
            Some(&mut ours),
            &mut frame,
        )
        .unwrap();
        bytes.extend_from_slice(&frame);
        bytes.extend_from_slice(&frame); // replayed
        let mut r = FrameReader::new(&bytes[..], Some(Verifier::new(key.clone())));
        let a = r.next().await.unwrap();
        assert_eq!((a.header.system_id, a.version), (8, MavlinkVersion::V2));
        assert!(matches!(r.next().await, Err(LinkError::Closed)));
        assert_eq!(r.refused, 3);
        let mut v = Verifier::new(key);
        assert_eq!(decode_datagram(&bytes, Some(&mut v)).len(), 1);
    }

    #[test]
    fn peer_version() {
        let mut p = PeerVersion::default();
        assert_eq!(p.reply_version(), MavlinkVersion::V2);
        p.observe(MavlinkVersion::V1);
        assert_eq!(p.reply_version(), MavlinkVersion::V1);
        p.observe(MavlinkVersion::V2);
        assert_eq!(p.reply_version(), MavlinkVersion::V2);
    }
}

#[cfg(test)]
mod manual_control_tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::MANUAL_CONTROL_DATA;

    #[tokio::test]
    async fn manual_control_round_trips() {
        let msg = MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
            x: 0,
            y: 500,
            r: -250,
            target: 1,
            ..Default::default()
        });
        let mut frame = Vec::new();
        encode(MavlinkVersion::V2, 255, 0, &msg, None, &mut frame).unwrap();
        let mut r = FrameReader::new(&frame[..], None);
        let got = r.next().await;
        assert!(got.is_ok(), "{got:?} undecodable {}", r.undecodable);
        assert_eq!(got.unwrap().message, msg);
    }
}
