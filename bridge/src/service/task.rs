//! The mission task's router: one task owns every part ([`MissionTask`], `state.rs`) and
//! routes between them, as in the data-flow diagram of docs/architecture.md:
//!
//! ```text
//! links --frames--> registry --snapshot--> control loop --commands--> links
//!   |                  |  \--------------> mission run (jobs, watch) --commands--> links
//!   |                  \--> failsafe (lost, stale) --events--> mission run, control loop
//!   |--GCS frames--> pass-through policy --forwarded, refused--> links
//!   \--every frame in and out, control events--> recorder task
//! registry, run, control loop --> publisher --> status, faults, telemetry (clients)
//! clients --requests--> commands (`cmd/`) --> mission run, control loop
//! ```
//!
//! One task, so a tick always sees one consistent registry and nothing is shared by locks.
//! Every time comes from the one clock. Nothing here waits on I/O: the links and the recorder
//! are their own tasks, and requests to the built-in plant never come here (`crate::sim`).
//! What each route does lives beside it: the control tick in `tick.rs`, the timers in
//! `housekeeping.rs`, the pass-through's policy in `passthrough.rs`, each request in its
//! command (`cmd/`).

use std::sync::Arc;

use tokio::sync::{mpsc, oneshot, watch};
use tokio::time::{Duration, MissedTickBehavior};

use crate::link::{Frame, LinkEvent};
use crate::model::{Request, RequestError};

use super::cmd;
use super::handle::Call;
use super::passthrough::Verdict;
use super::state::{MissionTask, Summary};

impl MissionTask {
    /// The task: until `shutdown`, routes link events, client requests and the timers.
    pub(super) async fn run(
        mut self,
        mut events: mpsc::Receiver<LinkEvent>,
        mut requests: mpsc::Receiver<Call>,
        mut shutdown: watch::Receiver<bool>,
    ) -> Summary {
        let mut control = self.control_interval();
        let mut control_hz = self.flight.mission().control_rate_hz;
        let mut heartbeat = tokio::time::interval(crate::mavmsg::GCS_HEARTBEAT_PERIOD);
        heartbeat.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut timesync = tokio::time::interval(Duration::from_secs(1));
        timesync.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut house = tokio::time::interval(Duration::from_millis(100));
        house.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let ready = self.links.ready();
        let mut frames = Vec::new();
        loop {
            // Frames come last: the timers and requests are ready only now and then, and
            // a link that floods the service must not hold them back. The links' frames are
            // taken in turn, a few of each link at a time (`Links::take`), so one link's
            // flood does not delay another's telemetry.
            tokio::select! {
                biased;
                _ = shutdown.changed() => break,
                scheduled = control.tick() => {
                    if let Some(done) = self.on_tick(scheduled) {
                        // Client links wrote their commands already (`link::direct`);
                        // the link tasks of servers and serial ports the commands woke are
                        // queued on this thread: they write theirs before the tick's
                        // bookkeeping.
                        tokio::task::yield_now().await;
                        self.after_tick(done);
                    }
                }
                Some(ev) = events.recv() => self.on_link_event(ev),
                Some((req, reply)) = requests.recv() => {
                    self.on_request(req, reply);
                    if self.flight.mission().control_rate_hz != control_hz {
                        control_hz = self.flight.mission().control_rate_hz;
                        control = self.control_interval();
                    }
                }
                _ = heartbeat.tick() => self.send_heartbeat(),
                _ = timesync.tick() => self.send_timesync(),
                _ = house.tick() => self.housekeeping(),
                _ = ready.notified() => {
                    let left = self.links.take(&mut frames);
                    for (link, frame) in frames.drain(..) {
                        self.on_frame(link, *frame);
                    }
                    if left {
                        // Come back for the rest after the other branches had their turn,
                        // and give the thread back first: a ready `Notify` never makes the
                        // task wait (it spends no cooperative budget), so under a flood
                        // this loop would otherwise keep its worker thread for as long as
                        // the flood lasts, and the tasks queued on that thread (the other
                        // links, an in-process plant) would wait with it.
                        ready.notify_one();
                        tokio::task::yield_now().await;
                    }
                }
            }
        }
        let mut summary = Summary {
            tlog: self.recording().map(|p| p.tlog.clone()),
            csv: self.recording().map(|p| p.csv.clone()),
            frames_sent: self.links.frames_sent(),
            ..Summary::default()
        };
        if let Some(r) = self.recorder.take() {
            summary.recorded = r.close().await;
        }
        summary
    }

    fn on_link_event(&mut self, ev: LinkEvent) {
        match ev {
            LinkEvent::Connected { link } => {
                if let Some(e) = self.links.endpoint(link) {
                    tracing::info!(link, endpoint = %e, "link up");
                }
                // Streams are asked for again on this link.
                let ids: Vec<u8> = self
                    .registry
                    .vehicles
                    .iter()
                    .filter(|v| v.link == link)
                    .map(|v| v.sysid)
                    .collect();
                for id in ids {
                    self.streams.reset(id);
                }
            }
            LinkEvent::Disconnected { link, reason } => {
                if let Some(e) = self.links.endpoint(link) {
                    tracing::warn!(link, endpoint = %e, %reason, "link down");
                }
            }
        }
    }

    /// A frame from `link`: a vehicle's is ingested, recorded and passed to every ground
    /// station; a ground station's is recorded and judged by the pass-through's policy.
    fn on_frame(&mut self, link: usize, mut frame: Frame) {
        let now = self.clock.now();
        self.links.heard(link, frame.version);
        let gcs = self.links.is_gcs(link);
        if !gcs {
            let ingested = self.registry.ingest(&frame, now);
            if let (Some(p), Some(_)) = (&self.hooks, ingested) {
                p.ingest();
            }
        }
        let raw = Arc::new(std::mem::take(&mut frame.raw));
        if let Some(r) = self.recorder.as_mut() {
            r.frame(self.clock.unix_us(now), raw.clone(), true);
            self.frames_in += 1;
        }
        if !gcs {
            // Pass-through: every vehicle frame to every GCS.
            if self.links.has_gcs() {
                self.links.forward_to_gcs(&raw);
            }
            return;
        }
        let registry = &self.registry;
        let verdict = self
            .passthrough
            .judge(link, &frame, |id| registry.get(id).is_some());
        let (target, outside) = match verdict {
            Verdict::Refused { ack } => {
                if let Some(ack) = ack {
                    let ack = Arc::new(ack);
                    self.record_sent(now, ack.clone());
                    self.links.forward(link, ack);
                }
                return;
            }
            Verdict::Forward { target, outside } => (target, outside),
        };
        if let Some(what) = outside {
            let t_s = self.clock.t_s(now);
            let ids: Vec<u8> = match target {
                Some(t) => vec![t],
                None => self.registry.vehicles.iter().map(|v| v.sysid).collect(),
            };
            for id in ids {
                let (plan, reg) = (self.flight.plan(), &self.registry);
                if self.run.outside_command(id, &what, plan, reg, now, t_s) {
                    self.publish(now);
                }
            }
        }
        match target {
            Some(t) => {
                if let Some(v) = self.registry.get(t) {
                    self.links.forward(v.link, raw);
                }
            }
            None => {
                for l in self.links.vehicle_links() {
                    self.links.forward(l, raw.clone());
                }
            }
        }
    }

    /// A client request, handed to its command (`cmd/`): checked (bad values -> `Invalid`
    /// naming the field, nothing changes; wrong state -> `Conflict`), then applied.
    fn on_request(&mut self, req: Request, reply: oneshot::Sender<Result<(), RequestError>>) {
        tracing::info!(request = ?req, state = ?self.run.state(), "request");
        let now = self.clock.now();
        let _ = reply.send(cmd::apply(self, req, now));
    }
}
