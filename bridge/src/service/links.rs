//! The service's links: one [`Link`] per distinct vehicle endpoint, then the GCS
//! pass-through endpoints, each with its own outbound state (our sequence number, the MAVLink
//! version its peer speaks, its signer when it signs) and its inbox. Encodes what the service
//! sends as the GCS (system and component id from `[gcs]`; signed MAVLink 2 on a signing
//! link), takes the links' frames in turn ([`Links::take`]) and routes the pass-through's
//! frames.
//!
//! A vehicle link admits only the system ids of the vehicles configured on its endpoint
//! (`crate::link::admit`), and, when they have a signing key, only frames signed with it.

use std::collections::HashMap;
use std::sync::Arc;

use ardupilot::signing::Signer;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use tokio::sync::{mpsc, watch, Notify};

use crate::config::{Config, ConfigError};
use crate::link::{
    codec, Endpoint, Frame, Inbox, Link, LinkCounters, LinkEvent, Policy, WriteHook,
};
use crate::model::LinkRefusals;

/// Frames taken from one link per turn: a frame of another link waits behind at most this
/// many of each link.
pub const FRAMES_PER_TURN: usize = 32;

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
    inbox: Arc<Inbox>,
    seq: u8,
    heard: Heard,
    /// Set on a signing link: everything we send is signed MAVLink 2.
    signer: Option<Signer>,
}

/// Every link of the service.
pub struct Links {
    slots: Vec<Slot>,
    /// Index of the first GCS pass-through link.
    gcs_from: usize,
    header: (u8, u8),
    frames_sent: u64,
    /// Wakes the service when any inbox receives.
    ready: Arc<Notify>,
    /// The link [`Links::take`] starts its next round at.
    next_turn: usize,
}

impl Links {
    /// Starts the links of `cfg`: returns them and the link index of each configured vehicle
    /// (vehicles on one endpoint share its link, its admission and its signing key).
    pub fn spawn(
        cfg: &Config,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
    ) -> Result<(Self, Vec<usize>), ConfigError> {
        Self::spawn_probed(cfg, events, shutdown, None)
    }

    /// [`Links::spawn`], each link reporting its writes to `writes` when given.
    pub fn spawn_probed(
        cfg: &Config,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
        writes: Option<Arc<dyn WriteHook>>,
    ) -> Result<(Self, Vec<usize>), ConfigError> {
        let ready = Arc::new(Notify::new());
        let mut slots: Vec<Slot> = Vec::new();
        let spawn = |slots: &mut Vec<Slot>, e: &Endpoint, policy: Policy, link_id: u8| {
            let id = slots.len();
            let signer = policy.key.clone().map(|k| Signer::new(k, link_id));
            let inbox = Arc::new(Inbox::new(ready.clone()));
            slots.push(Slot {
                link: Link::spawn(
                    id,
                    e.clone(),
                    policy,
                    inbox.clone(),
                    events.clone(),
                    shutdown.clone(),
                    writes.clone(),
                ),
                inbox,
                seq: 0,
                heard: Heard::Nothing,
                signer,
            });
            id
        };
        // The vehicles of each endpoint, in order of first appearance.
        let mut by_endpoint: HashMap<String, usize> = HashMap::new();
        let mut endpoints: Vec<(Endpoint, Policy, u8)> = Vec::new();
        let mut of_vehicle = Vec::with_capacity(cfg.vehicles.len());
        for (i, v) in cfg.vehicles.iter().enumerate() {
            let key = v.endpoint.to_string();
            let id = *by_endpoint.entry(key).or_insert_with(|| {
                endpoints.push((v.endpoint.clone(), Policy::default(), v.signing_link_id));
                endpoints.len() - 1
            });
            let policy = &mut endpoints[id].1;
            policy.sysids.push(v.sysid);
            // Validation made the vehicles of one endpoint agree on the key.
            if let Some(k) = v.signing(i)? {
                policy.key = Some(k);
            }
            of_vehicle.push(id);
        }
        for (e, policy, link_id) in endpoints {
            if policy.key.is_some() {
                tracing::info!(endpoint = %e, link_id, "link signs (MAVLink 2 signing)");
            }
            spawn(&mut slots, &e, policy, link_id);
        }
        let gcs_from = slots.len();
        for e in &cfg.gcs.passthrough {
            spawn(&mut slots, e, Policy::default(), 0);
        }
        let links = Self {
            slots,
            gcs_from,
            header: (cfg.gcs.sysid, cfg.gcs.component),
            frames_sent: 0,
            ready,
            next_turn: 0,
        };
        Ok((links, of_vehicle))
    }

    /// What wakes the service when frames wait.
    pub fn ready(&self) -> Arc<Notify> {
        self.ready.clone()
    }

    /// Takes waiting frames of every link in turn, at most [`FRAMES_PER_TURN`] of each
    /// (starting one link further each call), into `out`; true when frames are left.
    pub fn take(&mut self, out: &mut Vec<(usize, Box<Frame>)>) -> bool {
        let n = self.slots.len();
        let mut left = false;
        let mut batch = Vec::with_capacity(FRAMES_PER_TURN);
        for k in 0..n {
            let link = (self.next_turn + k) % n;
            left |= self.slots[link].inbox.take(FRAMES_PER_TURN, &mut batch);
            out.extend(batch.drain(..).map(|f| (link, f)));
        }
        self.next_turn = if n == 0 { 0 } else { (self.next_turn + 1) % n };
        left
    }

    /// Every link's shared counters, for the metrics (`crate::metrics`).
    pub fn metrics(&self) -> Vec<crate::metrics::LinkMetrics> {
        self.slots
            .iter()
            .enumerate()
            .map(|(index, s)| crate::metrics::LinkMetrics {
                index,
                endpoint: s.link.endpoint.to_string(),
                gcs: index >= self.gcs_from,
                counters: s.link.counters.clone(),
            })
            .collect()
    }

    /// The counters of `link`.
    pub fn counters(&self, link: usize) -> Option<&LinkCounters> {
        self.slots.get(link).map(|s| &*s.link.counters)
    }

    /// What `link` refused and dropped, for the link health.
    pub fn refusals(&self, link: usize) -> LinkRefusals {
        let Some(s) = self.slots.get(link) else {
            return LinkRefusals::default();
        };
        let c = &s.link.counters;
        let get = LinkCounters::get;
        LinkRefusals {
            signed: s.signer.is_some(),
            foreign: get(&c.foreign),
            oversize: get(&c.oversize),
            unsigned: get(&c.unsigned),
            v1: get(&c.v1),
            bad_signature: get(&c.bad_signature),
            replayed: get(&c.replayed),
            inbox_dropped: get(&c.inbox_dropped),
        }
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
        let raw = match s.signer.as_mut() {
            Some(signer) => {
                let mut raw = Vec::with_capacity(280);
                signer.encode(header, msg, &mut raw);
                raw
            }
            None => {
                let Some(raw) = codec::encode(version, header, msg) else {
                    tracing::warn!(message = msg.message_name(), "cannot encode");
                    return None;
                };
                raw
            }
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
