//! The mission task's state: every part it owns (the clock, the links, the registry, the
//! stream negotiation, the mission in force with its plan and control loop, the run, the
//! publisher, the recorder, the pass-through's policy, the measurement hooks), built at
//! start, and what every handler does with them: record, send, change the mission's state,
//! publish. The router (`task.rs`), the control tick (`tick.rs`), the housekeeping
//! (`housekeeping.rs`) and the commands (`cmd/`) act on it through `&mut`; it imports none
//! of them.

use std::path::PathBuf;
use std::sync::Arc;

use controller::record::{Columns, StepRow};
use mavlink::dialects::ardupilotmega::MavMessage;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{Duration, Instant};

use crate::config::Config;
use crate::link::{LinkEvent, WriteHook};
use crate::metrics::ServiceMetrics;
use crate::mission::plan::{fleet, Roles};
use crate::mission::run::MissionRun;
use crate::mission::state::Event;
use crate::model::Telemetry;
use crate::recorder::{ControlEvent, Counts, Recorder, Stamped};
use crate::registry::Registry;
use crate::streams::Negotiation;

use super::flight::Flight;
use super::hooks::{Hooks, Sent};
use super::links::Links;
use super::passthrough::Passthrough;
use super::publish::{Publisher, View};
use crate::clock::ticker::Ticker;
use crate::clock::Clock;

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[cfg(feature = "plant")]
    #[error("built-in plant: {0}")]
    Plant(#[from] sitl_plant::autopilot::PlantError),
    #[error("controller: {0}")]
    Controller(#[from] controller::formation::ConfigError),
    #[error("recording: {0}")]
    Recording(#[from] std::io::Error),
}

/// What the service did, when it stops.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub tlog: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    /// Frames written to the tlog.
    pub recorded: Counts,
    /// Frames the bridge sent itself (heartbeats, commands, setpoints), all links.
    pub frames_sent: u64,
}

/// The mission task: the parts it owns. Its fields are the service's own (`pub(super)`):
/// the router, the tick, the housekeeping and the commands act on them.
pub(super) struct MissionTask {
    /// The configuration, checked (`Config::validate`).
    pub(super) cfg: Config,
    pub(super) clock: Clock,
    pub(super) links: Links,
    /// The vehicles' latest state, fed by every frame of theirs.
    pub(super) registry: Registry,
    pub(super) streams: Negotiation,
    /// The mission in force: the one owner of its definition and formation, with its plan
    /// and control loop.
    pub(super) flight: Flight,
    /// The mission's state, its jobs, watch and alarms.
    pub(super) run: MissionRun,
    pub(super) publisher: Publisher,
    /// The recording task's front; none when not recording.
    pub(super) recorder: Option<Recorder>,
    /// Inbound frames recorded so far (the control log's position in the tlog).
    pub(super) frames_in: u64,
    /// The built-in plant runs in this process (`status.simulated`).
    pub(super) simulated: bool,
    /// The commands of one tick (kept to reuse its storage).
    pub(super) commands: Vec<(u8, MavMessage)>,
    /// The boats in the formation at the tick under way (a buffer).
    pub(super) in_formation: Vec<u8>,
    /// The frames of one tick's commands, recorded once all are sent (storage reused).
    pub(super) sent: Vec<Arc<Vec<u8>>>,
    /// The CSV row of a step (kept to reuse its storage).
    pub(super) row: StepRow,
    /// The GCS pass-through's policy and its count of refusals.
    pub(super) passthrough: Passthrough,
    /// The measurement hooks (`bridge bench`); none otherwise.
    pub(super) hooks: Option<Arc<dyn Hooks>>,
    /// The probed commands of the tick under way.
    pub(super) probed: Vec<Sent>,
    /// What the metrics count (atomics only; `crate::metrics`).
    pub(super) metrics: Arc<ServiceMetrics>,
}

/// The controller CSV's columns for the vehicles of `roles` (no plant truth live).
fn csv_columns(roles: &Roles) -> Columns {
    Columns {
        usvs: roles.usvs.len(),
        uav: roles.uav.is_some(),
        truth: false,
    }
}

impl MissionTask {
    pub(super) async fn new(
        cfg: Config,
        simulated: bool,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
        telemetry: broadcast::Sender<Arc<Telemetry>>,
        probed: Option<(Clock, Arc<dyn Hooks>)>,
    ) -> Result<Self, StartError> {
        // A probed service runs on the clock its observer stamps on.
        let (clock, hooks) = match probed {
            Some((clock, h)) => (clock, Some(h)),
            None => (Clock::start(), None),
        };
        let now = clock.now();
        let writes = hooks.clone().map(|h| h as Arc<dyn WriteHook>);
        let (links, link_of) = Links::spawn_probed(&cfg, events, shutdown, writes)?;
        let (mut registry, roles) = fleet(&cfg, &cfg.mission, &link_of);
        registry.timesync_epoch = Some(clock.at_us(0));
        let flight = Flight::new(&cfg, roles.clone())?;
        let recorder = match &cfg.recording.dir {
            Some(dir) => {
                let stamp = clock.unix_start_us() / 1_000_000;
                let mut header = Vec::new();
                csv_columns(&roles).write_header(&mut header)?;
                let base = dir.join(format!("bridge-{stamp}"));
                let rotation = crate::recorder::Rotation::of(&cfg.recording);
                let r = Recorder::create(&base, &header, rotation).await?;
                tracing::info!(tlog = %r.paths().tlog.display(), "recording");
                Some(r)
            }
            None => None,
        };
        let metrics = Arc::new(ServiceMetrics::new(
            links.metrics(),
            recorder.as_ref().map(Recorder::drops).unwrap_or_default(),
        ));
        let publisher = Publisher::new(
            flight.mission().clone(),
            flight.formation().clone(),
            telemetry,
            simulated,
            now,
        );
        let mut s = Self {
            streams: Negotiation::new(crate::streams::wanted(&cfg.streams)),
            flight,
            run: MissionRun::new(now),
            clock,
            links,
            registry,
            publisher,
            recorder,
            frames_in: 0,
            simulated,
            commands: Vec::new(),
            in_formation: Vec::new(),
            sent: Vec::new(),
            row: StepRow::new(csv_columns(&roles)),
            passthrough: Passthrough::new(&cfg.gcs),
            cfg,
            hooks,
            probed: Vec::new(),
            metrics,
        };
        let header = ControlEvent::Header {
            unix_start_us: s.clock.unix_start_us(),
            config: Box::new(s.cfg.clone()),
            roles,
        };
        s.record_event(now, header);
        s.record_mission(now);
        Ok(s)
    }

    pub(super) fn publisher(&self) -> &Publisher {
        &self.publisher
    }

    pub(super) fn metrics(&self) -> Arc<ServiceMetrics> {
        self.metrics.clone()
    }

    pub(super) fn recording(&self) -> Option<&crate::recorder::Paths> {
        self.recorder.as_ref().map(Recorder::paths)
    }

    /// A control-log event at `now`, with the count of inbound frames recorded before it
    /// (where a replay applies it).
    pub(super) fn record_event(&mut self, now: Instant, event: ControlEvent) {
        let t_us = self.clock.us(now);
        let frames_in = self.frames_in;
        if let Some(r) = self.recorder.as_mut() {
            r.event(Stamped {
                t_us,
                frames_in,
                event,
            });
        }
    }

    /// The mission and formation in force, to the control log.
    pub(super) fn record_mission(&mut self, now: Instant) {
        let e = ControlEvent::Mission {
            mission: Box::new(self.flight.mission().clone()),
            formation: self.flight.formation().clone(),
        };
        self.record_event(now, e);
    }

    /// Encodes `msg` from us and sends it on `link` (recorded at `now`); the frame queued.
    pub(super) fn send_on(
        &mut self,
        link: usize,
        msg: &MavMessage,
        now: Instant,
    ) -> Option<Arc<Vec<u8>>> {
        let raw = self.links.send(link, msg)?;
        self.record_sent(now, raw.clone());
        Some(raw)
    }

    /// A frame we sent at `now`, to the recording.
    pub(super) fn record_sent(&mut self, now: Instant, raw: Arc<Vec<u8>>) {
        if let Some(r) = self.recorder.as_mut() {
            r.frame(self.clock.unix_us(now), raw, false);
        }
    }

    /// Sends `msg` to vehicle `sysid`; the link and the frame queued.
    pub(super) fn send_to(
        &mut self,
        sysid: u8,
        msg: &MavMessage,
        now: Instant,
    ) -> Option<(usize, Arc<Vec<u8>>)> {
        let link = self.registry.get(sysid).map(|v| v.link)?;
        self.send_on(link, msg, now).map(|raw| (link, raw))
    }

    /// Every vehicle is prepared: the control loop takes over, and each vehicle is watched.
    pub(super) fn enter_running(&mut self, resume: bool, now: Instant) {
        self.record_event(now, ControlEvent::Running { resume });
        self.flight
            .control_mut()
            .enter_running(resume, &self.registry);
        self.run.enter_running(
            self.flight.plan(),
            &self.registry,
            resume,
            now,
            self.flight.control().ticks(),
        );
        self.publish(now);
    }

    /// Applies a mission event and publishes the new state.
    pub(super) fn transition(
        &mut self,
        event: Event,
        reason: Option<String>,
        now: Instant,
    ) -> bool {
        let ok = self
            .run
            .transition(event, reason, now, self.flight.plan(), &self.registry);
        if ok {
            self.publish(now);
        }
        ok
    }

    /// The status and the fault report of `now`, to the clients.
    pub(super) fn publish(&mut self, now: Instant) {
        let view = View {
            now,
            t_s: self.clock.t_s(now),
            state: self.run.state(),
            reason: self.run.reason(),
            since_s: self.clock.t_s(self.run.since()),
            registry: &self.registry,
            links: &self.links,
            control: self.flight.control(),
            roles: &self.flight.plan().roles,
            pending: self.run.pending(),
            vehicle_alarms: self.run.vehicle_alarms(),
            simulated: self.simulated,
            stale_s: self.cfg.failsafe.stale_s,
            gcs_refused: self.passthrough.refused(),
            out: self.run.out(),
        };
        self.publisher.publish(&view);
    }

    /// The control tick's schedule at the mission's rate.
    pub(super) fn control_interval(&self) -> Ticker {
        let hz = self.flight.mission().control_rate_hz.clamp(1.0, 200.0);
        Ticker::new(Duration::from_secs_f64(1.0 / hz), self.clock.ticks())
    }
}
