//! The service's links: one [`Link`] per distinct vehicle endpoint, then the GCS
//! pass-through endpoints, each with its own outbound state (our sequence number, the MAVLink
//! version its peer speaks). Encodes what the service sends as the GCS (system and component
//! id from `[gcs]`) and routes the pass-through's frames.

use std::collections::HashMap;
use std::sync::Arc;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use tokio::sync::{mpsc, watch};

use crate::config::Config;
use crate::link::{codec, Endpoint, Link, LinkEvent};

use super::probe::Probe;

/// What was heard on a link, which decides the version we answer in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum Heard {
    #[default]
    Nothing,
    /// Only v1 so far: we answer in v1 (where the message fits it).
    V1Only,
    V2,
}

/// One link and our outbound state on it.
struct Slot {
    link: Link,
    seq: u8,
    heard: Heard,
}

/// Every link of the service.
pub struct Links {
    slots: Vec<Slot>,
    /// Index of the first GCS pass-through link.
    gcs_from: usize,
    header: (u8, u8),
    frames_sent: u64,
}

impl Links {
    /// Starts the links of `cfg`: returns them and the link index of each configured vehicle
    /// (vehicles on one endpoint share its link).
    pub fn spawn(
        cfg: &Config,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
    ) -> (Self, Vec<usize>) {
        Self::spawn_probed(cfg, events, shutdown, None)
    }

    /// [`Links::spawn`], each link reporting its writes to `probe` when given.
    pub fn spawn_probed(
        cfg: &Config,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
        probe: Option<Arc<Probe>>,
    ) -> (Self, Vec<usize>) {
        let mut slots: Vec<Slot> = Vec::new();
        let mut by_endpoint: HashMap<String, usize> = HashMap::new();
        let spawn = |slots: &mut Vec<Slot>, e: &Endpoint| {
            let id = slots.len();
            slots.push(Slot {
                link: Link::spawn_probed(
                    id,
                    e.clone(),
                    events.clone(),
                    shutdown.clone(),
                    probe.clone(),
                ),
                seq: 0,
                heard: Heard::Nothing,
            });
            id
        };
        let mut of_vehicle = Vec::with_capacity(cfg.vehicles.len());
        for v in &cfg.vehicles {
            let key = v.endpoint.to_string();
            let id = match by_endpoint.get(&key) {
                Some(id) => *id,
                None => {
                    let id = spawn(&mut slots, &v.endpoint);
                    by_endpoint.insert(key, id);
                    id
                }
            };
            of_vehicle.push(id);
        }
        let gcs_from = slots.len();
        for e in &cfg.gcs.passthrough {
            spawn(&mut slots, e);
        }
        let links = Self {
            slots,
            gcs_from,
            header: (cfg.gcs.sysid, cfg.gcs.component),
            frames_sent: 0,
        };
        (links, of_vehicle)
    }

    /// Whether `link` is a GCS pass-through link.
    pub fn is_gcs(&self, link: usize) -> bool {
        link >= self.gcs_from
    }

    /// The vehicle links' indices.
    pub fn vehicle_links(&self) -> std::ops::Range<usize> {
        0..self.gcs_from
    }

    pub fn endpoint(&self, link: usize) -> Option<&Endpoint> {
        self.slots.get(link).map(|s| &s.link.endpoint)
    }

    pub fn is_connected(&self, link: usize) -> bool {
        self.slots
            .get(link)
            .is_some_and(|s| s.link.counters.is_connected())
    }

    /// Frames the service sent itself, all links.
    pub fn frames_sent(&self) -> u64 {
        self.frames_sent
    }

    /// Notes the version of a frame heard on `link`.
    pub fn heard(&mut self, link: usize, version: MavlinkVersion) {
        let Some(s) = self.slots.get_mut(link) else {
            return;
        };
        s.heard = match (version, s.heard) {
            (MavlinkVersion::V2, _) => Heard::V2,
            (MavlinkVersion::V1, Heard::V2) => Heard::V2,
            (MavlinkVersion::V1, _) => Heard::V1Only,
        };
    }

    /// Encodes `msg` from us and queues it on `link`; the encoded frame when it was queued
    /// (for the recorder).
    pub fn send(&mut self, link: usize, msg: &MavMessage) -> Option<Arc<Vec<u8>>> {
        let (system, component) = self.header;
        let s = self.slots.get_mut(link)?;
        let version = if s.heard == Heard::V1Only && msg.message_id() <= 255 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        };
        let header = MavHeader {
            system_id: u32::from(system),
            component_id: component,
            sequence: s.seq,
        };
        let Some(raw) = codec::encode(version, header, msg) else {
            tracing::warn!(message = msg.message_name(), "cannot encode");
            return None;
        };
        let raw = Arc::new(raw);
        if !s.link.send(raw.clone()) {
            return None;
        }
        s.seq = s.seq.wrapping_add(1);
        self.frames_sent += 1;
        Some(raw)
    }

    /// Queues a frame as it is (pass-through) on `link`.
    pub fn forward(&self, link: usize, raw: Arc<Vec<u8>>) {
        if let Some(s) = self.slots.get(link) {
            s.link.send(raw);
        }
    }

    /// A vehicle's frame to every GCS pass-through link.
    pub fn forward_to_gcs(&self, raw: &Arc<Vec<u8>>) {
        for s in &self.slots[self.gcs_from..] {
            s.link.send(raw.clone());
        }
    }

    pub fn has_gcs(&self) -> bool {
        self.gcs_from < self.slots.len()
    }
}
