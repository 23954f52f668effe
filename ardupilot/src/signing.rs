//! MAVLink 2 message signing (mavlink.io/en/guide/message_signing.html) on raw frames, as
//! both ends of a vehicle link do it: the bridge and the plant sign what they send and check
//! what they receive with the same [`Signer`] and [`Verifier`].
//!
//! Layout: [`SigningKey`] (the 32-byte secret, hex in configurations, never printed),
//! [`timestamp_now`] (10 us units since 2015-01-01 00:00 UTC), [`Signer`] (a signed v2
//! frame from a message; timestamps monotonic per signer), [`Verifier`] (accepts a frame or
//! says why not: [`Rejection`]).
//!
//! The signature itself (SHA-256 over key, header, payload, CRC, link id and timestamp, the
//! first 6 bytes) is the `mavlink` crate's (`MAVLinkV2MessageRaw::calculate_signature`); the
//! acceptance rules are here because the crate's `SigningData` answers only yes or no, and
//! a link counts each reason apart. The rules are the specification's: a stream is
//! (link id, system id, component id); a frame is accepted when its signature is right and its
//! timestamp is newer than the last accepted of its stream, and a stream's first frame when
//! its timestamp is at most one minute older than the newest timestamp known (the local
//! clock or any accepted frame). Unsigned and MAVLink 1 frames are refused: once a link
//! signs, it is strict (ArduPilot lets a few messages such as RADIO_STATUS through
//! unsigned; neither end here needs that).

use std::collections::HashMap;
use std::time::{SystemTime, UNIX_EPOCH};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader};

/// Bytes a signature adds to a MAVLink 2 frame: link id, 6-byte timestamp, 6-byte signature.
pub const SIGNATURE_LEN: usize = 13;
/// The incompatibility flag of a signed frame.
pub const IFLAG_SIGNED: u8 = 0x01;
/// The signing timestamp's epoch, 2015-01-01 00:00:00 UTC, in Unix seconds.
pub const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// How much older than the newest known timestamp a new stream's first frame may be (10 us
/// units): one minute.
pub const NEW_STREAM_WINDOW: u64 = 60 * 100_000;

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
/// Header bytes of a MAVLink 2 frame, start byte included.
const V2_HEADER: usize = 10;
const CRC_LEN: usize = 2;
/// The `mavlink` crate's raw frame buffer size.
const MAX_FRAME: usize = mavlink::consts::MAX_FRAME_SIZE;

/// A 32-byte signing secret. `Debug` does not show it and it has no `Display`: the key is
/// never printed, logged or served.
#[derive(Clone, PartialEq, Eq, serde::Deserialize)]
#[serde(try_from = "String")]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

/// Why a key could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("expected 64 hex digits (32 bytes), got {0} characters")]
    Length(usize),
    #[error("not a hex digit at character {0}")]
    Hex(usize),
    #[error("cannot read the key file: {0}")]
    Read(String),
}

impl SigningKey {
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// The key from 64 hex digits (surrounding white space ignored).
    pub fn from_hex(text: &str) -> Result<Self, KeyError> {
        let text = text.trim();
        if text.len() != 64 || !text.is_ascii() {
            return Err(KeyError::Length(text.chars().count()));
        }
        let mut key = [0u8; 32];
        for (i, pair) in text.as_bytes().chunks(2).enumerate() {
            let digit = |k: usize| {
                char::from(pair[k])
                    .to_digit(16)
                    .ok_or(KeyError::Hex(2 * i + k))
            };
            // Two hex digits make at most 255.
            key[i] = (digit(0)? * 16 + digit(1)?) as u8;
        }
        Ok(Self(key))
    }

    /// The key from a file holding its 64 hex digits.
    pub fn from_file(path: &std::path::Path) -> Result<Self, KeyError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| KeyError::Read(format!("{}: {e}", path.display())))?;
        Self::from_hex(&text)
    }

    fn bytes(&self) -> &[u8; 32] {
        &self.0
    }
}

impl TryFrom<String> for SigningKey {
    type Error = KeyError;

    fn try_from(text: String) -> Result<Self, KeyError> {
        Self::from_hex(&text)
    }
}

/// The signing timestamp of `t`: 10 us units since 2015-01-01 00:00 UTC (0 before it).
pub fn timestamp_at(t: SystemTime) -> u64 {
    let us = t
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros())
        .saturating_sub(u128::from(SIGNING_EPOCH_UNIX_S) * 1_000_000);
    u64::try_from(us / 10).unwrap_or(u64::MAX)
}

/// The signing timestamp now.
pub fn timestamp_now() -> u64 {
    timestamp_at(SystemTime::now())
}

/// `frame` in the `mavlink` crate's raw type, when it is one whole MAVLink 2 frame.
fn raw_v2(frame: &[u8]) -> Option<MAVLinkV2MessageRaw> {
    if frame.len() > MAX_FRAME || frame.len() < V2_HEADER + CRC_LEN {
        return None;
    }
    let mut bytes = [0u8; MAX_FRAME];
    bytes[..frame.len()].copy_from_slice(frame);
    Some(MAVLinkV2MessageRaw::from_bytes_unparsed(bytes))
}

/// Signs what one end sends on one link.
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    /// The last timestamp used: the next is newer even when the clock is not.
    last: u64,
}

impl Signer {
    pub fn new(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last: 0,
        }
    }

    /// Encodes `message` with `header` as a signed MAVLink 2 frame into `out`.
    pub fn encode(&mut self, header: MavHeader, message: &MavMessage, out: &mut Vec<u8>) {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, message);
        let t = timestamp_now().max(self.last.saturating_add(1));
        self.last = t;
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&t.to_le_bytes()[..6]);
        *raw.signature_link_id_mut() = self.link_id;
        let mut signature = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut signature);
        raw.signature_value_mut().copy_from_slice(&signature);
        out.clear();
        out.extend_from_slice(raw.raw_bytes());
    }
}

/// Why a frame was refused on a signed link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Rejection {
    #[error("a MAVLink 1 frame (cannot be signed)")]
    V1,
    #[error("an unsigned frame")]
    Unsigned,
    #[error("a wrong signature (another key, or altered)")]
    BadSignature,
    #[error("a replayed frame (timestamp not newer than its stream's last)")]
    Replayed,
    #[error("a new stream more than a minute older than the newest timestamp")]
    Stale,
}

/// Checks what one end receives on one link.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: SigningKey,
    /// The last accepted timestamp of each (link id, system id, component id).
    streams: HashMap<(u8, u8, u8), u64>,
    /// The newest timestamp accepted.
    newest: u64,
}

impl Verifier {
    pub fn new(key: SigningKey) -> Self {
        Self {
            key,
            streams: HashMap::new(),
            newest: 0,
        }
    }

    /// Accepts `frame` (one whole frame) now, or says why not.
    pub fn check(&mut self, frame: &[u8]) -> Result<(), Rejection> {
        self.check_at(frame, timestamp_now())
    }

    /// Accepts `frame` with the local clock at signing timestamp `now`, or says why not.
    pub fn check_at(&mut self, frame: &[u8], now: u64) -> Result<(), Rejection> {
        match frame.first() {
            Some(&STX_V2) => {}
            Some(&STX_V1) => return Err(Rejection::V1),
            _ => return Err(Rejection::Unsigned),
        }
        let signed = frame.get(2).is_some_and(|f| f & IFLAG_SIGNED != 0);
        let payload = frame.get(1).map_or(0, |&n| usize::from(n));
        if !signed {
            return Err(Rejection::Unsigned);
        }
        if frame.len() != V2_HEADER + payload + CRC_LEN + SIGNATURE_LEN {
            return Err(Rejection::BadSignature);
        }
        let raw = raw_v2(frame).ok_or(Rejection::BadSignature)?;
        let mut signature = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut signature);
        if signature != raw.signature_value() {
            return Err(Rejection::BadSignature);
        }
        let t = raw.signature_timestamp();
        let stream = (raw.signature_link_id(), frame[5], frame[6]);
        match self.streams.get(&stream) {
            Some(&last) if t <= last => return Err(Rejection::Replayed),
            Some(_) => {}
            None => {
                if t.saturating_add(NEW_STREAM_WINDOW) < self.newest.max(now) {
                    return Err(Rejection::Stale);
                }
            }
        }
        self.streams.insert(stream, t);
        self.newest = self.newest.max(t);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::HEARTBEAT_DATA;

    fn key(b: u8) -> SigningKey {
        SigningKey::from_bytes([b; 32])
    }

    fn header() -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        }
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    #[test]
    fn keys_parse_from_hex_only() {
        let hex = "00ff".repeat(16);
        let k = SigningKey::from_hex(&format!(" {hex}\n")).unwrap();
        assert_eq!(k.bytes()[1], 0xff);
        assert_eq!(SigningKey::from_hex("abc"), Err(KeyError::Length(3)));
        let bad = format!("{}zz", "0".repeat(62));
        assert_eq!(SigningKey::from_hex(&bad), Err(KeyError::Hex(62)));
        assert_eq!(format!("{k:?}"), "SigningKey(..)");
    }

    #[test]
    fn timestamps_count_from_2015_in_10_us() {
        let t = UNIX_EPOCH + std::time::Duration::from_secs(SIGNING_EPOCH_UNIX_S + 1);
        assert_eq!(timestamp_at(t), 100_000);
        assert_eq!(timestamp_at(UNIX_EPOCH), 0);
    }

    #[test]
    fn signed_frames_verify_once_and_only_with_the_key() {
        let mut signer = Signer::new(key(7), 3);
        let mut a = Vec::new();
        signer.encode(header(), &heartbeat(), &mut a);
        let mut b = Vec::new();
        signer.encode(header(), &heartbeat(), &mut b);
        assert_eq!(a.len(), V2_HEADER + 9 + CRC_LEN + SIGNATURE_LEN);
        let mut v = Verifier::new(key(7));
        assert_eq!(v.check(&a), Ok(()));
        assert_eq!(v.check(&a), Err(Rejection::Replayed));
        assert_eq!(v.check(&b), Ok(()));
        assert_eq!(
            Verifier::new(key(8)).check(&a),
            Err(Rejection::BadSignature)
        );
        let mut altered = a.clone();
        altered[12] ^= 1;
        assert_eq!(
            Verifier::new(key(7)).check(&altered),
            Err(Rejection::BadSignature)
        );
        // A new stream an hour old is refused; one second old is accepted.
        let t = raw_v2(&a).unwrap().signature_timestamp();
        let mut fresh = Verifier::new(key(7));
        assert_eq!(fresh.check_at(&a, t + 360_000_000), Err(Rejection::Stale));
        assert_eq!(fresh.check_at(&a, t + 100_000), Ok(()));
    }

    #[test]
    fn unsigned_and_v1_frames_are_refused() {
        let mut v2 = Vec::new();
        mavlink::write_versioned_msg(&mut v2, mavlink::MavlinkVersion::V2, header(), &heartbeat())
            .unwrap();
        let mut v1 = Vec::new();
        mavlink::write_versioned_msg(&mut v1, mavlink::MavlinkVersion::V1, header(), &heartbeat())
            .unwrap();
        let mut v = Verifier::new(key(1));
        assert_eq!(v.check(&v2), Err(Rejection::Unsigned));
        assert_eq!(v.check(&v1), Err(Rejection::V1));
        assert_eq!(v.check(&[]), Err(Rejection::Unsigned));
        assert_eq!(v.check(&[0xFD, 0, 1]), Err(Rejection::BadSignature));
    }
}
