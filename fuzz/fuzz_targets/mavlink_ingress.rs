//! The MAVLink ingress: bytes as a link delivers them, in arbitrary chunks, through
//! `bridge::link::Decoder` and every frame that comes out into the registry (four configured
//! vehicles, no mission origin yet, so the origin paths run too).
//!
//! The input is a script of operations, so that the fuzzer reaches the registry with frames
//! whose CRC is valid (random bytes almost never are): `0x00 len bytes...` pushes raw bytes;
//! any other op builds a frame (v1 or v2, signed or not) from the next bytes — system,
//! component, sequence, message id, payload — with its correct CRC, then pushes it, possibly
//! cut in two pushes. Checked: no panic, the decoder's counters agree with what it returned,
//! its buffer stays bounded.

#![no_main]

use bridge::model::VehicleKind;
use bridge::link::Decoder;
use bridge::registry::{Registry, Vehicle};
use libfuzzer_sys::fuzz_target;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::Message;
use tokio::time::{Duration, Instant};

/// The decoder's buffer bound (`link::codec`) plus the largest single push here.
const MAX_PENDING: usize = 64 * 1024 + 512;

struct Script<'a>(&'a [u8]);

impl Script<'_> {
    fn byte(&mut self) -> Option<u8> {
        let (b, rest) = self.0.split_first()?;
        self.0 = rest;
        Some(*b)
    }
    fn take(&mut self, n: usize) -> &[u8] {
        let n = n.min(self.0.len());
        let (a, rest) = self.0.split_at(n);
        self.0 = rest;
        a
    }
}

/// A frame with a valid CRC: `flags` bit 0 = v2, bit 1 = signed (v2).
fn build(flags: u8, sys: u8, comp: u8, seq: u8, id: u32, payload: &[u8]) -> Vec<u8> {
    let v2 = flags & 1 != 0;
    let mut f = Vec::with_capacity(payload.len() + 25);
    if v2 {
        let signed = flags & 2 != 0;
        f.extend([0xFD, payload.len() as u8, u8::from(signed), 0, seq, sys, comp]);
        f.extend(&id.to_le_bytes()[..3]);
    } else {
        f.extend([0xFE, payload.len() as u8, seq, sys, comp, id as u8]);
    }
    f.extend(payload);
    let id = if v2 { id } else { id & 0xFF };
    let crc = mavlink::calculate_crc(&f[1..], MavMessage::extra_crc(id));
    f.extend(crc.to_le_bytes());
    if v2 && flags & 2 != 0 {
        f.extend([0u8; 13]);
    }
    f
}

fuzz_target!(|data: &[u8]| {
    let mut registry = Registry::new(None);
    for (i, (sysid, kind)) in [
        (1, VehicleKind::Usv),
        (2, VehicleKind::Usv),
        (3, VehicleKind::Usv),
        (5, VehicleKind::Uav),
    ]
    .into_iter()
    .enumerate()
    {
        let index = (kind == VehicleKind::Usv).then_some(i);
        registry.add(Vehicle::new(sysid, kind, index, 0, "fuzz".into()));
    }
    let t0 = Instant::now();
    let mut now = t0;
    let mut d = Decoder::new();
    let mut returned = 0u64;
    let mut s = Script(data);
    let mut ingest = |d: &mut Decoder, bytes: &[u8], now: Instant| {
        d.push(bytes);
        assert!(d.pending() <= MAX_PENDING, "pending {}", d.pending());
        while let Some(frame) = d.next_frame() {
            returned += 1;
            assert!(frame.raw.len() >= 8);
            if let Some(m) = &frame.message {
                assert_eq!(m.message_id(), frame.message_id);
            }
            registry.ingest(&frame, now);
        }
    };
    while let Some(op) = s.byte() {
        now += Duration::from_millis(u64::from(op & 0x3F));
        if op == 0 {
            let n = usize::from(s.byte().unwrap_or(0));
            let raw = s.take(n).to_vec();
            ingest(&mut d, &raw, now);
            continue;
        }
        let head = s.take(7);
        let [sys, comp, seq, id0, id1, id2, len] = <[u8; 7]>::try_from(head).unwrap_or([0; 7]);
        let id = u32::from_le_bytes([id0, id1, id2 & 0x01, 0]);
        let payload = s.take(usize::from(len)).to_vec();
        let frame = build(op >> 6, sys, comp, seq, id, &payload);
        let cut = usize::from(op & 0x0F).min(frame.len());
        ingest(&mut d, &frame[..cut], now);
        ingest(&mut d, &frame[cut..], now);
    }
    let st = d.stats;
    assert_eq!(st.frames + st.undecodable, returned);
    for v in &registry.vehicles {
        let _ = v.link_health(now, true);
        let _ = v.staleness(now, Duration::from_secs(1));
        let _ = v.position_ned(registry.plane.as_ref());
        let _ = registry.snapshot_usv(v.sysid);
        let _ = registry.snapshot_uav(v.sysid);
    }
});
