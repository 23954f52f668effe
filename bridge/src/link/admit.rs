//! Which received frames a link lets through to the service.
//!
//! A vehicle link carries the vehicles configured on it (`[[vehicles]]` system id and
//! endpoint) and nobody else: a frame claiming any other system id (another vehicle of the
//! fleet, a GCS, a stranger) is refused, whatever it says, so that a frame counts only for
//! the vehicle whose link it came on. When the link signs (MAVLink 2 signing, a key in the
//! vehicle's configuration) a frame must also be signed with that key and newer than the
//! last of its stream ([`ardupilot::signing::Verifier`]). A GCS pass-through link admits
//! everything (its frames are routed by target, not applied).
//!
//! Each refusal is counted by reason on the link's [`LinkCounters`] (published in the link
//! health) and logged at WARN once per new offender (link, system id, component id,
//! reason); beyond [`MAX_OFFENDERS`] distinct offenders only a summary every
//! [`SUMMARY_EVERY`].
//!
//! Components: frames of the link's own system id from another component (a camera, a
//! gimbal, a companion computer) are admitted here (recorded, forwarded to the GCS); the
//! registry applies only the autopilot's (`crate::registry`).

use std::collections::HashSet;
use std::sync::atomic::Ordering;

use ardupilot::signing::{Rejection, SigningKey, Verifier};
use tokio::time::{Duration, Instant};

use super::{Frame, LinkCounters};

/// Distinct offenders logged one by one; after that, summaries.
pub const MAX_OFFENDERS: usize = 64;
/// How often the summary of further offenders is logged.
pub const SUMMARY_EVERY: Duration = Duration::from_secs(10);

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    #[error("system id {sysid} is not a vehicle of this link")]
    Foreign { sysid: u8 },
    #[error("signing: {0}")]
    Signing(Rejection),
}

impl Refusal {
    /// Counts this refusal on `c`.
    fn count(&self, c: &LinkCounters) {
        let counter = match self {
            Refusal::Foreign { .. } => &c.foreign,
            Refusal::Signing(Rejection::Unsigned) => &c.unsigned,
            Refusal::Signing(Rejection::V1) => &c.v1,
            Refusal::Signing(Rejection::BadSignature) => &c.bad_signature,
            Refusal::Signing(Rejection::Replayed | Rejection::Stale) => &c.replayed,
        };
        counter.fetch_add(1, Ordering::Relaxed);
    }
}

/// What a vehicle link admits.
#[derive(Debug, Clone, Default)]
pub struct Policy {
    /// The system ids of the vehicles on the link; empty: admit every system (a GCS link).
    pub sysids: Vec<u8>,
    /// The link's signing key: when set, only frames signed with it are admitted.
    pub key: Option<SigningKey>,
}

/// The admission state of one link.
#[derive(Debug)]
pub struct Admission {
    sysids: Vec<u8>,
    verifier: Option<Verifier>,
    offenders: HashSet<(u8, u8, &'static str)>,
    unlogged: u64,
    summary_at: Option<Instant>,
}

impl Admission {
    pub fn new(policy: Policy) -> Self {
        Self {
            sysids: policy.sysids,
            verifier: policy.key.map(Verifier::new),
            offenders: HashSet::new(),
            unlogged: 0,
            summary_at: None,
        }
    }

    /// Whether the link checks signatures.
    pub fn signs(&self) -> bool {
        self.verifier.is_some()
    }

    /// Admits `frame`, or refuses it (counted on `counters` and logged as above).
    pub fn check(
        &mut self,
        link: usize,
        frame: &Frame,
        counters: &LinkCounters,
    ) -> Result<(), Refusal> {
        let r = self.verdict(frame);
        if let Err(refusal) = r {
            refusal.count(counters);
            self.log(link, frame, refusal);
        }
        r
    }

    fn verdict(&mut self, frame: &Frame) -> Result<(), Refusal> {
        let sysid = u8::try_from(frame.header.system_id).unwrap_or(0);
        if !self.sysids.is_empty() && !self.sysids.contains(&sysid) {
            return Err(Refusal::Foreign { sysid });
        }
        match self.verifier.as_mut() {
            Some(v) => v.check(&frame.raw).map_err(Refusal::Signing),
            None => Ok(()),
        }
    }

    fn log(&mut self, link: usize, frame: &Frame, refusal: Refusal) {
        let sysid = u8::try_from(frame.header.system_id).unwrap_or(0);
        let component = frame.header.component_id;
        let kind = match refusal {
            Refusal::Foreign { .. } => "foreign",
            Refusal::Signing(Rejection::Unsigned) => "unsigned",
            Refusal::Signing(Rejection::V1) => "v1",
            Refusal::Signing(Rejection::BadSignature) => "bad signature",
            Refusal::Signing(Rejection::Replayed | Rejection::Stale) => "replayed",
        };
        let key = (sysid, component, kind);
        if self.offenders.contains(&key) {
            return;
        }
        if self.offenders.len() < MAX_OFFENDERS {
            self.offenders.insert(key);
            tracing::warn!(link, sysid, component, message_id = frame.message_id, %refusal, "frame refused");
            return;
        }
        self.unlogged += 1;
        let now = Instant::now();
        if self
            .summary_at
            .is_none_or(|t| now.duration_since(t) >= SUMMARY_EVERY)
        {
            tracing::warn!(
                link,
                refused = self.unlogged,
                "frames refused from further offenders"
            );
            self.summary_at = Some(now);
            self.unlogged = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::codec::{encode, Decoder};
    use ardupilot::signing::Signer;
    use mavlink::dialects::ardupilotmega::{MavMessage, HEARTBEAT_DATA};
    use mavlink::{MavHeader, MavlinkVersion};

    fn frame_of(raw: &[u8]) -> Frame {
        let mut d = Decoder::new();
        d.push(raw);
        d.next_frame().expect("a frame")
    }

    fn header(sysid: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(sysid),
            component_id: 1,
            sequence: 0,
        }
    }

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    #[test]
    fn only_the_links_vehicles_are_admitted() {
        let c = LinkCounters::default();
        let mut a = Admission::new(Policy {
            sysids: vec![1],
            key: None,
        });
        let own = encode(MavlinkVersion::V2, header(1), &heartbeat()).unwrap();
        let other = encode(MavlinkVersion::V2, header(2), &heartbeat()).unwrap();
        assert_eq!(a.check(0, &frame_of(&own), &c), Ok(()));
        assert_eq!(
            a.check(0, &frame_of(&other), &c),
            Err(Refusal::Foreign { sysid: 2 })
        );
        assert_eq!(LinkCounters::get(&c.foreign), 1);
        // A GCS link admits every system.
        let mut open = Admission::new(Policy::default());
        assert_eq!(open.check(1, &frame_of(&other), &c), Ok(()));
    }

    #[test]
    fn a_signing_link_counts_each_refusal() {
        let c = LinkCounters::default();
        let key = SigningKey::from_bytes([3; 32]);
        let mut a = Admission::new(Policy {
            sysids: vec![1],
            key: Some(key.clone()),
        });
        let mut signed = Vec::new();
        Signer::new(key, 0).encode(header(1), &heartbeat(), &mut signed);
        let mut forged = Vec::new();
        Signer::new(SigningKey::from_bytes([4; 32]), 0).encode(
            header(1),
            &heartbeat(),
            &mut forged,
        );
        let unsigned = encode(MavlinkVersion::V2, header(1), &heartbeat()).unwrap();
        let v1 = encode(MavlinkVersion::V1, header(1), &heartbeat()).unwrap();
        assert_eq!(a.check(0, &frame_of(&signed), &c), Ok(()));
        assert!(a.check(0, &frame_of(&signed), &c).is_err());
        assert!(a.check(0, &frame_of(&forged), &c).is_err());
        assert!(a.check(0, &frame_of(&unsigned), &c).is_err());
        assert!(a.check(0, &frame_of(&v1), &c).is_err());
        let got = [&c.replayed, &c.bad_signature, &c.unsigned, &c.v1].map(LinkCounters::get);
        assert_eq!(got, [1, 1, 1, 1]);
    }
}
