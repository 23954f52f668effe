//! The commands' authentication, sans-IO: an HMAC-SHA256 over the formation, the command, a
//! timestamp, a nonce and the body, with the formation's key (`[broker] key`, else the API
//! token), carried in the query's attachment. The key itself never travels.
//!
//! The attachment is one line of text:
//!
//! ```text
//! uavusv-hmac-v1 <unix ms> <nonce> <mac, 64 hex digits>
//! mac = HMAC-SHA256(key, "uavusv-cmd-v1\n<formation>\n<command>\n<unix ms>\n<nonce>\n" + body)
//! ```
//!
//! The nonce is 16 to 64 characters of `[0-9A-Za-z_-]` (the bridge's own clients send 32 hex
//! digits from the operating system's random source). [`Verifier::check`] refuses, and
//! changes nothing for: no attachment (`unauthenticated`), an attachment that is not the
//! line above (`malformed`), a MAC that is not the key's (`bad_signature`), a timestamp
//! further than the replay window from our clock (`stale`), a nonce seen within the window
//! (`replayed`), and, with more than [`MAX_NONCES`] commands in one window, any but a Stop
//! (`busy`: a Stop from an authenticated caller is always taken). Only a command whose MAC
//! is the key's is remembered, so nobody without the key can fill the memory.

use std::collections::{HashMap, VecDeque};

use hmac::{KeyInit, Mac};
use rand::RngCore;
use sha2::Sha256;

type HmacSha256 = hmac::Hmac<Sha256>;

/// The attachment's first word.
pub const SCHEME: &str = "uavusv-hmac-v1";
/// The first line of the signed message.
const DOMAIN: &str = "uavusv-cmd-v1";
/// Nonces remembered at most (one window's worth of commands).
pub const MAX_NONCES: usize = 4096;

/// Why a command was refused before it reached the mission task.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// No attachment.
    Unauthenticated,
    /// An attachment that is not `uavusv-hmac-v1 <ms> <nonce> <mac>`.
    Malformed(String),
    /// A MAC that is not the key's over this formation, command and body.
    BadSignature,
    /// A timestamp further than the window from our clock (by this many ms).
    Stale { skew_ms: i64 },
    /// A nonce seen within the window.
    Replayed,
    /// Too many commands within one window (not a Stop).
    Busy,
}

impl Refusal {
    /// Its index in `crate::metrics::BROKER_REFUSALS` (the label of its counter).
    pub fn index(&self) -> usize {
        match self {
            Refusal::Unauthenticated => 0,
            Refusal::Malformed(_) => 1,
            Refusal::BadSignature => 2,
            Refusal::Stale { .. } => 3,
            Refusal::Replayed => 4,
            Refusal::Busy => 5,
        }
    }

    /// In plain words, for the reply.
    pub fn message(&self) -> String {
        match self {
            Refusal::Unauthenticated => format!(
                "unauthenticated: the command carries no attachment ({SCHEME} <unix ms> \
                 <nonce> <HMAC-SHA256 with the formation's key>)"
            ),
            Refusal::Malformed(why) => format!("malformed attachment: {why}"),
            Refusal::BadSignature => {
                "wrong signature: not signed with this formation's key".to_string()
            }
            Refusal::Stale { skew_ms } => format!(
                "stale: the command's timestamp is {:.1} s from this bridge's clock",
                *skew_ms as f64 / 1000.0
            ),
            Refusal::Replayed => "replayed: this nonce was seen before".to_string(),
            Refusal::Busy => {
                "busy: too many commands within the replay window (Stop is still taken)".into()
            }
        }
    }
}

/// The signed message of a command.
fn mac_of(
    key: &[u8],
    formation: &str,
    command: &str,
    ts_ms: u64,
    nonce: &str,
    body: &[u8],
) -> HmacSha256 {
    // HMAC takes a key of any length.
    let mut m = <HmacSha256 as KeyInit>::new_from_slice(key)
        .unwrap_or_else(|_| <HmacSha256 as KeyInit>::new(&Default::default()));
    m.update(format!("{DOMAIN}\n{formation}\n{command}\n{ts_ms}\n{nonce}\n").as_bytes());
    m.update(body);
    m
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Option<Vec<u8>> {
    if !s.len().is_multiple_of(2) {
        return None;
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(s.get(i..i + 2)?, 16).ok())
        .collect()
}

/// A fresh nonce: 128 bits from the operating system's random source, as 32 hex digits.
pub fn nonce() -> String {
    let mut b = [0u8; 16];
    rand::rngs::OsRng.fill_bytes(&mut b);
    hex(&b)
}

/// Milliseconds since the Unix epoch, by the wall clock.
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// The attachment of `command` with `body` to `formation`, signed with `key` at `ts_ms`.
pub fn sign(
    key: &[u8],
    formation: &str,
    command: &str,
    body: &[u8],
    ts_ms: u64,
    nonce: &str,
) -> String {
    let tag = mac_of(key, formation, command, ts_ms, nonce, body)
        .finalize()
        .into_bytes();
    format!("{SCHEME} {ts_ms} {nonce} {}", hex(&tag))
}

fn nonce_ok(n: &str) -> bool {
    (16..=64).contains(&n.len())
        && n.bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_'))
}

/// One formation's check of its commands: its key, the window, the nonces seen in it.
pub struct Verifier {
    key: Vec<u8>,
    formation: String,
    window_ms: u64,
    /// Nonces seen, with their timestamps, oldest first.
    seen: VecDeque<(u64, String)>,
    index: HashMap<String, u64>,
}

impl std::fmt::Debug for Verifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Verifier")
            .field("formation", &self.formation)
            .field("window_ms", &self.window_ms)
            .field("seen", &self.seen.len())
            .finish_non_exhaustive()
    }
}

impl Verifier {
    pub fn new(key: &[u8], formation: &str, window_s: f64) -> Self {
        Self {
            key: key.to_vec(),
            formation: formation.to_string(),
            window_ms: (window_s * 1000.0) as u64,
            seen: VecDeque::new(),
            index: HashMap::new(),
        }
    }

    /// Nonces remembered now.
    pub fn remembered(&self) -> usize {
        self.seen.len()
    }

    /// Whether `command` with `body` and `attachment` is authentic and new at `now_ms`; if so
    /// its nonce is remembered. `stop`: the command is a Stop (taken even when busy).
    pub fn check(
        &mut self,
        command: &str,
        body: &[u8],
        attachment: Option<&str>,
        now_ms: u64,
        stop: bool,
    ) -> Result<(), Refusal> {
        let att = attachment.ok_or(Refusal::Unauthenticated)?;
        let mut words = att.split_ascii_whitespace();
        let malformed = |why: &str| Refusal::Malformed(why.to_string());
        if words.next() != Some(SCHEME) {
            return Err(malformed(&format!("it must begin with {SCHEME}")));
        }
        let ts_ms: u64 = words
            .next()
            .and_then(|w| w.parse().ok())
            .ok_or_else(|| malformed("no timestamp (unix ms)"))?;
        let nonce = words
            .next()
            .filter(|n| nonce_ok(n))
            .ok_or_else(|| malformed("no nonce (16 to 64 of [0-9A-Za-z_-])"))?;
        let tag = words
            .next()
            .and_then(unhex)
            .filter(|t| t.len() == 32)
            .ok_or_else(|| malformed("no MAC (64 hex digits)"))?;
        if words.next().is_some() {
            return Err(malformed("more than four words"));
        }
        mac_of(&self.key, &self.formation, command, ts_ms, nonce, body)
            .verify_slice(&tag)
            .map_err(|_| Refusal::BadSignature)?;
        let skew_ms = ts_ms as i64 - now_ms as i64;
        if skew_ms.unsigned_abs() > self.window_ms {
            return Err(Refusal::Stale { skew_ms });
        }
        self.forget_before(now_ms.saturating_sub(self.window_ms));
        if self.index.contains_key(nonce) {
            return Err(Refusal::Replayed);
        }
        if self.seen.len() >= MAX_NONCES {
            if !stop {
                return Err(Refusal::Busy);
            }
            // A Stop makes room: the oldest nonce goes (its timestamp still in the window,
            // so a replay of it would be taken again; a Stop only ever stops).
            if let Some((_, n)) = self.seen.pop_front() {
                self.index.remove(&n);
            }
        }
        self.seen.push_back((ts_ms, nonce.to_string()));
        self.index.insert(nonce.to_string(), ts_ms);
        Ok(())
    }

    /// Forgets the nonces of timestamps before `t_ms` (a command that old is stale anyway).
    fn forget_before(&mut self, t_ms: u64) {
        // Timestamps come in any order within the window: look at each.
        if self.seen.iter().all(|(ts, _)| *ts >= t_ms) {
            return;
        }
        let index = &mut self.index;
        self.seen.retain(|(ts, n)| {
            let keep = *ts >= t_ms;
            if !keep {
                index.remove(n);
            }
            keep
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEY: &[u8] = b"0123456789abcdef-formation-key";
    const NOW: u64 = 1_800_000_000_000;

    fn v() -> Verifier {
        Verifier::new(KEY, "alpha", 30.0)
    }

    #[test]
    fn hmac_is_rfc_4231() {
        // RFC 4231, test case 2.
        let mut m = <HmacSha256 as KeyInit>::new_from_slice(b"Jefe").unwrap();
        m.update(b"what do ya want for nothing?");
        assert_eq!(
            hex(&m.finalize().into_bytes()),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }

    #[test]
    fn a_signed_command_is_taken_once() {
        let mut v = v();
        let body = br#"{"usv_offsets":[[0,0]],"uav_offset":[0,0],"altitude":5}"#;
        let n = nonce();
        let att = sign(KEY, "alpha", "formation", body, NOW, &n);
        assert_eq!(
            v.check("formation", body, Some(&att), NOW + 10, false),
            Ok(())
        );
        assert_eq!(
            v.check("formation", body, Some(&att), NOW + 20, false),
            Err(Refusal::Replayed)
        );
        assert_eq!(v.remembered(), 1);
    }

    #[test]
    fn forgeries_and_old_commands_are_refused_and_not_remembered() {
        let mut v = v();
        let body = b"";
        let n = nonce();
        assert_eq!(
            v.check("start", body, None, NOW, false),
            Err(Refusal::Unauthenticated)
        );
        let wrong = sign(b"not-the-key-at-all!!", "alpha", "start", body, NOW, &n);
        assert_eq!(
            v.check("start", body, Some(&wrong), NOW, false),
            Err(Refusal::BadSignature)
        );
        // Signed for another formation, another command or another body.
        for att in [
            sign(KEY, "beta", "start", body, NOW, &n),
            sign(KEY, "alpha", "stop", body, NOW, &n),
            sign(KEY, "alpha", "start", b"{}", NOW, &n),
        ] {
            assert_eq!(
                v.check("start", body, Some(&att), NOW, false),
                Err(Refusal::BadSignature)
            );
        }
        let old = sign(KEY, "alpha", "start", body, NOW - 31_000, &n);
        assert_eq!(
            v.check("start", body, Some(&old), NOW, false),
            Err(Refusal::Stale { skew_ms: -31_000 })
        );
        let future = sign(KEY, "alpha", "start", body, NOW + 31_000, &n);
        assert!(matches!(
            v.check("start", body, Some(&future), NOW, false),
            Err(Refusal::Stale { .. })
        ));
        for bad in [
            "",
            "bearer x",
            "uavusv-hmac-v1 x y z",
            "uavusv-hmac-v1 1 short 00",
        ] {
            assert!(
                matches!(
                    v.check("start", body, Some(bad), NOW, false),
                    Err(Refusal::Malformed(_))
                ),
                "{bad}"
            );
        }
        assert_eq!(v.remembered(), 0);
        // The genuine one still goes through after all that.
        let ok = sign(KEY, "alpha", "start", body, NOW, &n);
        assert_eq!(v.check("start", body, Some(&ok), NOW, false), Ok(()));
    }

    #[test]
    fn nonces_are_forgotten_after_the_window_and_stop_is_taken_when_busy() {
        let mut v = v();
        for i in 0..MAX_NONCES {
            let att = sign(KEY, "alpha", "hold", b"", NOW, &format!("nonce-{i:012}"));
            assert_eq!(v.check("hold", b"", Some(&att), NOW, false), Ok(()));
        }
        let att = sign(KEY, "alpha", "hold", b"", NOW, &nonce());
        assert_eq!(
            v.check("hold", b"", Some(&att), NOW, false),
            Err(Refusal::Busy)
        );
        let att = sign(KEY, "alpha", "stop", b"", NOW, &nonce());
        assert_eq!(v.check("stop", b"", Some(&att), NOW, true), Ok(()));
        assert_eq!(v.remembered(), MAX_NONCES);
        // A window later every nonce has gone.
        let later = NOW + 31_000;
        let att = sign(KEY, "alpha", "hold", b"", later, &nonce());
        assert_eq!(v.check("hold", b"", Some(&att), later, false), Ok(()));
        assert_eq!(v.remembered(), 1);
    }

    #[test]
    fn refusal_labels_match_the_metrics() {
        for (r, label) in [
            (Refusal::Unauthenticated, "unauthenticated"),
            (Refusal::Malformed(String::new()), "malformed"),
            (Refusal::BadSignature, "bad_signature"),
            (Refusal::Stale { skew_ms: 0 }, "stale"),
            (Refusal::Replayed, "replayed"),
            (Refusal::Busy, "busy"),
        ] {
            assert_eq!(crate::metrics::BROKER_REFUSALS[r.index()], label);
        }
    }
}
