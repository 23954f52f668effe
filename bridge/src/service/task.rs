//! The mission task: owns the parts and routes between them, as in the data-flow diagram of
//! docs/architecture.md:
//!
//! ```text
//! links --frames--> registry --snapshot--> control loop --commands--> links
//!   |                  |  \--------------> mission run (jobs, watch) --commands--> links
//!   |                  \--> failsafe (lost, stale) --events--> mission run, control loop
//!   \--every frame in and out, control events--> recorder task
//! registry, run, control loop --> publisher --> status, faults, telemetry (clients)
//! clients --requests--> mission run, control loop
//! ```
//!
//! One task, so a tick always sees one consistent registry and nothing is shared by locks.
//! Every time comes from the one [`Clock`]. Nothing here waits on I/O: the links and the
//! recorder are their own tasks, and requests to the built-in plant never come here
//! (`crate::sim`).

use std::path::PathBuf;
use std::sync::Arc;

use controller::record::{Columns, StepRow};
use mavlink::dialects::ardupilotmega::{MavMessage, MavResult, GPS_GLOBAL_ORIGIN_DATA};
use mavlink::{MavHeader, Message, MessageData};
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use tokio::time::{Duration, Instant, MissedTickBehavior};

use crate::config::Config;
use crate::failsafe::{self, Change};
use crate::link::{codec, Frame, LinkEvent};
use crate::mavmsg::{self, GcsAccess};
use crate::mission::plan::{fleet, roles_of, Plan, Roles};
use crate::mission::prepare::Out;
use crate::mission::run::{MissionRun, Outcome};
use crate::mission::state::Event;
use crate::model::{FormationDef, MissionDef, MissionState, Request, RequestError, Telemetry};
use crate::recorder::{ControlEvent, Counts, Recorder, Stamped};
use crate::registry::Registry;
use crate::streams::{Ask, Negotiation};
use crate::validate;

use super::clock::Clock;
use super::handle::Call;
use super::links::Links;
use super::probe::{self, Observation, Probe};
use super::publish::{self, Publisher, View};
use super::ticker::Ticker;
use crate::control::{ControlLoop, Tick};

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

fn conflict(state: MissionState, message: impl Into<String>) -> RequestError {
    RequestError::Conflict {
        state,
        message: message.into(),
    }
}

fn invalid_mission(message: String) -> RequestError {
    RequestError::Invalid {
        field: "mission".into(),
        message,
    }
}

pub(super) struct Service {
    cfg: Config,
    clock: Clock,
    links: Links,
    registry: Registry,
    streams: Negotiation,
    plan: Plan,
    run: MissionRun,
    mission: MissionDef,
    formation: FormationDef,
    control: ControlLoop,
    publisher: Publisher,
    recorder: Option<Recorder>,
    /// Inbound frames recorded so far (the control log's position in the tlog).
    frames_in: u64,
    /// The built-in plant runs in this process (`status.simulated`).
    simulated: bool,
    /// The commands of one tick (kept to reuse its storage).
    commands: Vec<(u8, MavMessage)>,
    /// The frames of one tick's commands, recorded once all are sent (storage reused).
    sent: Vec<Arc<Vec<u8>>>,
    /// The CSV row of a step (kept to reuse its storage).
    row: StepRow,
    /// Pass-through frames refused (a write from a GCS not allowed to command).
    gcs_refused: u64,
    /// The measurement hooks (`bridge bench`); none otherwise.
    probe: Option<Arc<Probe>>,
    /// The probed commands of the tick under way.
    probed: Vec<probe::Sent>,
}

/// A CSV line of the paper's formation is about 2.5 KiB.
const CSV_LINE_BYTES: usize = 4096;

/// The controller CSV's columns for the vehicles of `roles` (no plant truth live).
fn csv_columns(roles: &Roles) -> Columns {
    Columns {
        usvs: roles.usvs.len(),
        uav: roles.uav.is_some(),
        truth: false,
    }
}

impl Service {
    pub async fn new(
        cfg: Config,
        simulated: bool,
        events: &mpsc::Sender<LinkEvent>,
        shutdown: &watch::Receiver<bool>,
        telemetry: broadcast::Sender<Arc<Telemetry>>,
        observer: Option<mpsc::UnboundedSender<Observation>>,
    ) -> Result<Self, StartError> {
        let clock = Clock::start();
        let now = clock.now();
        let probe = observer.map(|tx| Arc::new(Probe::new(clock, tx)));
        let (links, link_of) = Links::spawn_probed(&cfg, events, shutdown, probe.clone())?;
        let mission = cfg.mission.clone();
        let formation = cfg.formation.clone();
        let (mut registry, roles) = fleet(&cfg, &mission, &link_of);
        registry.timesync_epoch = Some(clock.at_us(0));
        let control = ControlLoop::new(&cfg, &mission, &formation, roles.clone())?;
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
        let publisher = Publisher::new(
            mission.clone(),
            formation.clone(),
            telemetry,
            simulated,
            now,
        );
        let mut s = Self {
            streams: Negotiation::new(crate::streams::wanted(&cfg.streams)),
            plan: Plan::of(&cfg, &mission, &formation, roles.clone()),
            run: MissionRun::new(now),
            clock,
            links,
            registry,
            mission,
            formation,
            control,
            publisher,
            recorder,
            frames_in: 0,
            simulated,
            commands: Vec::new(),
            sent: Vec::new(),
            row: StepRow::new(csv_columns(&roles)),
            gcs_refused: 0,
            cfg,
            probe,
            probed: Vec::new(),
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

    pub fn publisher(&self) -> &Publisher {
        &self.publisher
    }

    pub fn probe(&self) -> Option<Arc<Probe>> {
        self.probe.clone()
    }

    pub fn recording(&self) -> Option<&crate::recorder::Paths> {
        self.recorder.as_ref().map(Recorder::paths)
    }

    fn control_interval(&self) -> Ticker {
        let hz = self.mission.control_rate_hz.clamp(1.0, 200.0);
        Ticker::new(Duration::from_secs_f64(1.0 / hz), self.clock.ticks())
    }

    /// The task: until `shutdown`, routes link events, client requests and the timers.
    pub async fn run(
        mut self,
        mut events: mpsc::Receiver<LinkEvent>,
        mut requests: mpsc::Receiver<Call>,
        mut shutdown: watch::Receiver<bool>,
    ) -> Summary {
        let mut control = self.control_interval();
        let mut control_hz = self.mission.control_rate_hz;
        let mut heartbeat = tokio::time::interval(Duration::from_secs(1));
        heartbeat.set_missed_tick_behavior(MissedTickBehavior::Skip);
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
                    if self.mission.control_rate_hz != control_hz {
                        control_hz = self.mission.control_rate_hz;
                        control = self.control_interval();
                    }
                }
                _ = heartbeat.tick() => self.send_heartbeats(),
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

    fn record_event(&mut self, now: Instant, event: ControlEvent) {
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

    fn record_mission(&mut self, now: Instant) {
        let e = ControlEvent::Mission {
            mission: Box::new(self.mission.clone()),
            formation: self.formation.clone(),
        };
        self.record_event(now, e);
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

    fn on_frame(&mut self, link: usize, mut frame: Frame) {
        let now = self.clock.now();
        self.links.heard(link, frame.version);
        let gcs = self.links.is_gcs(link);
        if !gcs {
            let ingested = self.registry.ingest(&frame, now);
            if let (Some(p), Some(_)) = (&self.probe, ingested) {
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
        // A GCS's frame goes to the vehicle it targets (all vehicle links when broadcast);
        // one that changes a vehicle only from a GCS allowed to command.
        let sender = frame.header.system_id;
        let allowed = self
            .cfg
            .gcs
            .command_sysids
            .iter()
            .any(|id| u32::from(*id) == sender);
        if !allowed && mavmsg::gcs_access(frame.message.as_ref()) == GcsAccess::Write {
            self.refuse_gcs(link, &frame, now);
            return;
        }
        let target = frame.message.as_ref().and_then(|m| m.target_system_id());
        if let Some(what) = frame
            .message
            .as_ref()
            .and_then(mavmsg::mode_or_arming_change)
        {
            let t_s = self.clock.t_s(now);
            let what = format!("{what} from ground station {sender}");
            let ids: Vec<u8> = match target {
                Some(t) if t != 0 => vec![t],
                _ => self.registry.vehicles.iter().map(|v| v.sysid).collect(),
            };
            for id in ids {
                let (plan, reg) = (&self.plan, &self.registry);
                if self.run.outside_command(id, &what, plan, reg, now, t_s) {
                    self.publish(now);
                }
            }
        }
        match target {
            Some(t) if t != 0 => {
                if let Some(v) = self.registry.get(t) {
                    self.links.forward(v.link, raw);
                }
            }
            _ => {
                for l in self.links.vehicle_links() {
                    self.links.forward(l, raw.clone());
                }
            }
        }
    }

    /// A pass-through write from a GCS without the permission: counted, not forwarded; a
    /// command is answered COMMAND_ACK DENIED from the vehicle it targets (so the GCS stops
    /// waiting for that vehicle's answer).
    fn refuse_gcs(&mut self, link: usize, frame: &Frame, now: Instant) {
        self.gcs_refused += 1;
        let Some(msg) = frame.message.as_ref() else {
            tracing::debug!(
                link,
                id = frame.message_id,
                "pass-through: undecoded frame refused"
            );
            return;
        };
        let Some((cmd, target, component)) = mavmsg::command_of(msg) else {
            tracing::debug!(
                link,
                message = msg.message_name(),
                "pass-through: read-only GCS, refused"
            );
            return;
        };
        tracing::warn!(link, gcs = frame.header.system_id, command = ?cmd, target, "pass-through: command from a read-only GCS refused");
        let from = if self.registry.get(target).is_some() {
            target
        } else {
            self.cfg.gcs.sysid
        };
        let header = MavHeader {
            system_id: from.into(),
            component_id: if component == 0 {
                mavmsg::AUTOPILOT
            } else {
                component
            },
            sequence: 0,
        };
        let to = (
            u8::try_from(frame.header.system_id).unwrap_or(0),
            frame.header.component_id,
        );
        let ack = mavmsg::command_ack(cmd, MavResult::MAV_RESULT_DENIED, to);
        if let Some(raw) = codec::encode(frame.version, header, &ack) {
            let raw = Arc::new(raw);
            if let Some(r) = self.recorder.as_mut() {
                r.frame(self.clock.unix_us(now), raw.clone(), false);
            }
            self.links.forward(link, raw);
        }
    }

    /// Encodes `msg` from us and sends it on `link` (recorded at `now`); the frame queued.
    fn send_on(&mut self, link: usize, msg: &MavMessage, now: Instant) -> Option<Arc<Vec<u8>>> {
        let raw = self.links.send(link, msg)?;
        self.record_sent(now, raw.clone());
        Some(raw)
    }

    /// A frame we sent at `now`, to the recording.
    fn record_sent(&mut self, now: Instant, raw: Arc<Vec<u8>>) {
        if let Some(r) = self.recorder.as_mut() {
            r.frame(self.clock.unix_us(now), raw, false);
        }
    }

    /// Sends `msg` to vehicle `sysid`; the link and the frame queued.
    fn send_to(
        &mut self,
        sysid: u8,
        msg: &MavMessage,
        now: Instant,
    ) -> Option<(usize, Arc<Vec<u8>>)> {
        let link = self.registry.get(sysid).map(|v| v.link)?;
        self.send_on(link, msg, now).map(|raw| (link, raw))
    }

    /// Our heartbeat on every vehicle link, and a TIMESYNC request to every vehicle (its
    /// answer is the link's round trip, `crate::timesync`).
    fn send_heartbeats(&mut self) {
        let now = self.clock.now();
        let hb = mavmsg::gcs_heartbeat();
        for link in self.links.vehicle_links() {
            self.send_on(link, &hb, now);
        }
        let epoch = self.clock.at_us(0);
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        for sysid in ids {
            self.send_to(sysid, &crate::timesync::request(sysid, epoch, now), now);
        }
    }

    /// The control tick the ticker scheduled at `scheduled`: computes and sends the
    /// commands; what [`Self::after_tick`] records and publishes, when it stepped or paused.
    fn on_tick(&mut self, scheduled: Instant) -> Option<(Tick, Instant)> {
        let now = self.clock.now();
        let t_s = self.clock.t_s(now);
        let state = self.run.state();
        if state != MissionState::Running {
            if self
                .publisher
                .telemetry_due(now, self.mission.telemetry_rate_hz)
            {
                let frame = publish::idle_telemetry(&self.registry, &self.plan.roles, state, t_s);
                self.publisher.send_telemetry(frame);
            }
            return None;
        }
        let roles = &self.plan.roles;
        let ids = roles.usvs.iter().chain(roles.uav.iter()).copied();
        let stale =
            failsafe::stale_sample(&self.registry, ids, &self.streams, &self.cfg.failsafe, now);
        let event = ControlEvent::Tick {
            stale: stale.clone(),
        };
        let mut out = std::mem::take(&mut self.commands);
        let tick = self.control.tick(
            now,
            self.clock.boot_ms(now),
            &self.registry,
            stale,
            &mut out,
        );
        // Every command on its way before any is recorded: a record can wake the recorder
        // task on another thread, which the commands need not wait for.
        let mut sent = std::mem::take(&mut self.sent);
        for (id, msg) in out.drain(..) {
            let Some(v) = self.registry.get(id) else {
                continue;
            };
            let (link, sample_at) = (v.link, v.local.map(|l| l.at));
            let Some(raw) = self.links.send(link, &msg) else {
                continue;
            };
            if let Some(p) = &self.probe {
                self.probed.push(probe::Sent {
                    link,
                    seq: probe::sequence(&raw).unwrap_or_default(),
                    sample_us: sample_at.map(|at| p.us(at)),
                });
            }
            sent.push(raw);
        }
        self.commands = out;
        self.record_event(now, event);
        for raw in sent.drain(..) {
            self.record_sent(now, raw);
        }
        self.sent = sent;
        if let Some(p) = &self.probe {
            p.tick(scheduled, now, std::mem::take(&mut self.probed));
        }
        match tick {
            Tick::Skipped(why) => {
                tracing::debug!(%why, "tick skipped");
                None
            }
            Tick::Stepped | Tick::Paused => Some((tick, now)),
        }
    }

    /// The bookkeeping of a tick that stepped or paused at `now`: the control log's row and
    /// the telemetry.
    fn after_tick(&mut self, (tick, now): (Tick, Instant)) {
        if tick == Tick::Stepped {
            if let Some(r) = self.recorder.as_mut() {
                self.row.fill_from_sample(&self.control.sample());
                let mut line = Vec::with_capacity(CSV_LINE_BYTES);
                if self.row.write_csv(&mut line).is_ok() {
                    r.row(line);
                }
            }
        }
        if self
            .publisher
            .telemetry_due(now, self.mission.telemetry_rate_hz)
        {
            let t_s = self.clock.t_s(now);
            self.publisher.send_telemetry(self.control.telemetry(t_s));
        }
    }

    fn housekeeping(&mut self) {
        let now = self.clock.now();
        for ask in self.streams.poll(&self.registry, now) {
            let (sysid, msg) = match ask {
                Ask::Interval { sysid, id, hz } => {
                    (sysid, mavmsg::set_message_interval(sysid, id, hz))
                }
                Ask::Origin { sysid } => (
                    sysid,
                    mavmsg::request_message(sysid, GPS_GLOBAL_ORIGIN_DATA::ID),
                ),
            };
            self.send_to(sysid, &msg, now);
        }
        let stale = Duration::from_secs_f64(self.cfg.failsafe.stale_s);
        for change in failsafe::check(&mut self.registry, now, stale) {
            match change {
                Change::Lost { sysid, reason } => {
                    tracing::warn!(sysid, %reason, "vehicle lost");
                    self.run.on_lost(sysid);
                    if matches!(
                        self.run.state(),
                        MissionState::Running | MissionState::Preparing
                    ) {
                        let why = format!("failsafe: vehicle {sysid} lost ({reason})");
                        self.transition(Event::Failsafe, Some(why), now);
                    }
                }
                Change::Back { sysid } => {
                    tracing::info!(sysid, "vehicle back; resume to continue");
                    self.run.on_back(sysid, &self.plan);
                }
            }
        }
        if let Some(why) = self.run.watch(&self.registry, self.clock.t_s(now)) {
            self.transition(Event::Failsafe, Some(why), now);
        }
        let limits = (&self.cfg.geofence, &self.cfg.failsafe);
        let t_s = self.clock.t_s(now);
        if self.run.guard(
            &self.registry,
            self.control.status(),
            self.control.ticks(),
            limits,
            &self.plan,
            now,
            t_s,
        ) {
            self.publish(now);
        }
        let mut outs = Vec::new();
        let outcome = self.run.poll_jobs(
            &self.registry,
            now,
            &self.cfg.timeouts,
            &self.plan,
            &mut outs,
        );
        for (sysid, o) in outs {
            let msg = match o {
                Out::Command { cmd, params } => mavmsg::command_long(sysid, cmd, params),
                Out::ParamRead { name } => mavmsg::param_request_read(sysid, name),
                Out::ParamSet { name, value } => mavmsg::param_set(sysid, name, value),
            };
            self.send_to(sysid, &msg, now);
        }
        if let Outcome::Prepared { resume } = outcome {
            self.enter_running(resume, now);
        }
        self.publish(now);
    }

    /// Every vehicle is prepared: the control loop takes over, and each vehicle is watched.
    fn enter_running(&mut self, resume: bool, now: Instant) {
        self.record_event(now, ControlEvent::Running { resume });
        self.control.enter_running(resume, &self.registry);
        self.run.enter_running(
            &self.plan,
            &self.registry,
            resume,
            now,
            self.control.ticks(),
        );
        self.publish(now);
    }

    /// Applies a mission event and publishes the new state.
    fn transition(&mut self, event: Event, reason: Option<String>, now: Instant) -> bool {
        let ok = self
            .run
            .transition(event, reason, now, &self.plan, &self.registry);
        if ok {
            self.publish(now);
        }
        ok
    }

    fn publish(&mut self, now: Instant) {
        let view = View {
            now,
            t_s: self.clock.t_s(now),
            state: self.run.state(),
            reason: self.run.reason(),
            since_s: self.clock.t_s(self.run.since()),
            registry: &self.registry,
            links: &self.links,
            control: &self.control,
            roles: &self.plan.roles,
            pending: self.run.pending(),
            vehicle_alarms: self.run.vehicle_alarms(),
            simulated: self.simulated,
            stale_s: self.cfg.failsafe.stale_s,
            gcs_refused: self.gcs_refused,
        };
        self.publisher.publish(&view);
    }

    fn allowed(&self, event: Event) -> Result<(), RequestError> {
        self.run
            .allowed(event)
            .map_err(|why| conflict(self.run.state(), why))
    }

    /// A client request: checked (bad values -> `Invalid` naming the field, nothing changes;
    /// wrong state -> `Conflict`), then applied.
    fn on_request(&mut self, req: Request, reply: oneshot::Sender<Result<(), RequestError>>) {
        tracing::info!(request = ?req, state = ?self.run.state(), "request");
        let now = self.clock.now();
        let _ = reply.send(self.apply(req, now));
    }

    fn apply(&mut self, req: Request, now: Instant) -> Result<(), RequestError> {
        match req {
            Request::Start => {
                self.allowed(Event::Start)?;
                let roles = roles_of(&self.cfg, &self.mission);
                self.control = ControlLoop::new(&self.cfg, &self.mission, &self.formation, roles)
                    .map_err(|e| invalid_mission(e.to_string()))?;
                self.record_mission(now);
                self.transition(Event::Start, Some("operator start".into()), now);
                self.run.start_preparing(&self.plan, &self.registry, false);
                Ok(())
            }
            Request::Hold => {
                self.allowed(Event::Hold)?;
                if self.run.state() != MissionState::Holding {
                    self.transition(Event::Hold, Some("operator hold".into()), now);
                }
                Ok(())
            }
            Request::Resume => {
                self.allowed(Event::Resume)?;
                if let Some(v) = self.registry.vehicles.iter().find(|v| v.lost) {
                    return Err(conflict(
                        self.run.state(),
                        format!("vehicle {} is still lost", v.sysid),
                    ));
                }
                self.transition(Event::Resume, Some("operator resume".into()), now);
                self.run.start_preparing(&self.plan, &self.registry, true);
                Ok(())
            }
            Request::Stop => {
                self.allowed(Event::Stop)?;
                self.transition(Event::Stop, Some("operator stop".into()), now);
                Ok(())
            }
            Request::SetMission(def) => {
                validate::mission(&def, &self.cfg.api.limits)?;
                if !matches!(self.run.state(), MissionState::Idle | MissionState::Stopped) {
                    return Err(conflict(
                        self.run.state(),
                        "the mission can only be changed when idle or stopped",
                    ));
                }
                let roles = roles_of(&self.cfg, &def);
                self.control = ControlLoop::new(&self.cfg, &def, &self.formation, roles.clone())
                    .map_err(|e| invalid_mission(e.to_string()))?;
                self.plan = Plan::of(&self.cfg, &def, &self.formation, roles);
                self.mission = def.clone();
                self.record_mission(now);
                self.publisher.mission.send_replace(Arc::new(def));
                Ok(())
            }
            Request::SetFormation(def) => {
                let usvs = self.plan.roles.usvs.len();
                validate::formation(&def, usvs, &self.cfg.api.limits)?;
                // Live: the controller keeps its states; the mission time and the reference
                // continue.
                self.control
                    .set_formation(&def)
                    .map_err(|e| RequestError::Invalid {
                        field: "formation".into(),
                        message: e.to_string(),
                    })?;
                self.record_event(
                    now,
                    ControlEvent::Formation {
                        formation: def.clone(),
                    },
                );
                self.plan.altitude = def.altitude;
                self.formation = def.clone();
                self.publisher.formation.send_replace(Arc::new(def));
                Ok(())
            }
        }
    }
}
