//! The mission task's state and its loop: link events into the registry (and to the GCS
//! pass-through), our GCS heartbeat, stream requests, the failsafe, the preparation jobs,
//! status publication and recording. The control step is in `control.rs`, requests in
//! `requests.rs`.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use controller::types::FormationCommand;
use controller::Formation;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};
use sitl_plant::autopilot::PlantHandle;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{Duration, Instant, MissedTickBehavior};

use crate::config::Config;
use crate::failsafe::{self, Change};
use crate::frames::MissionFrame;
use crate::handle::{
    Alarm, Envelope, FaultReport, FormationDef, MissionDef, MissionState, Status, TelemetryFrame,
    UavFaults, UsvFaults, VehicleKind, VehicleStatus,
};
use crate::link::{codec, Link, LinkEvent};
use crate::mavmsg::{self, id};
use crate::mission::prepare::{Job, Out, Poll};
use crate::mission::state::{self, Event};
use crate::mission::watch::{self as vehicle_watch, Expect};
use crate::recorder::{Csv, Tlog};
use crate::registry::{Registry, Vehicle};
use crate::streams::Streams;

use super::{StartError, Summary};

/// What the running jobs are for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum JobPurpose {
    /// Preparing (start or resume): all done -> running, one failed -> stopped.
    Prepare { resume: bool },
    /// Best effort (hold modes, stop modes): failures are logged.
    BestEffort,
}

/// The leader's acceleration estimate: a low-pass filtered finite difference of its
/// measured velocity, updated when a new LOCAL_POSITION_NED sample arrives.
#[derive(Debug, Clone, Default)]
pub(super) struct AccFilter {
    last: Option<(Instant, nalgebra::Vector2<f64>)>,
    pub acc: nalgebra::Vector2<f64>,
}

impl AccFilter {
    pub fn update(&mut self, at: Instant, v: nalgebra::Vector2<f64>, tau_s: f64, time_scale: f64) {
        if tau_s <= 0.0 {
            self.acc = nalgebra::Vector2::zeros();
            return;
        }
        if let Some((t0, v0)) = self.last {
            let dt = at.duration_since(t0).as_secs_f64() * time_scale;
            if dt <= 0.0 {
                return;
            }
            let raw = (v - v0) / dt;
            let a = dt / (tau_s + dt);
            self.acc += (raw - self.acc) * a;
        }
        self.last = Some((at, v));
    }

    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

pub(super) struct Core {
    pub cfg: Config,
    pub plant: Option<Arc<PlantHandle>>,
    pub shutdown: watch::Receiver<bool>,
    pub links: Vec<Link>,
    /// Index of the first GCS pass-through link in `links`.
    pub gcs_from: usize,
    pub seq: Vec<u8>,
    /// Links on which only v1 was ever heard (we answer them in v1).
    pub v1_only: Vec<bool>,
    pub v2_seen: Vec<bool>,
    pub events: Option<mpsc::Receiver<LinkEvent>>,
    pub registry: Registry,
    /// USV system ids in formation order (leader first), and the UAV's.
    pub usv_ids: Vec<u8>,
    pub uav_id: Option<u8>,
    // Mission.
    pub state: MissionState,
    pub reason: Option<String>,
    pub since: Instant,
    pub started: Instant,
    pub mission: MissionDef,
    pub formation_def: FormationDef,
    pub formation: Formation,
    pub cmd: FormationCommand,
    pub mission_t: f64,
    pub last_tick: Option<Instant>,
    pub jobs: Vec<Job>,
    pub purpose: JobPurpose,
    pub acc: Vec<AccFilter>,
    pub uav_yaw_hold: Option<f64>,
    /// The waypoint segment the controller's reference is on.
    pub waypoint: Option<usize>,
    pub ticks: u64,
    pub rate_window: (Instant, u64),
    pub control_rate: f64,
    pub next_telemetry: Instant,
    /// Stream negotiation, per vehicle.
    pub streams: HashMap<u8, Streams>,
    /// GPS_GLOBAL_ORIGIN last asked for (it comes once, when the EKF sets its origin).
    pub origin_requested: HashMap<u8, Instant>,
    /// While running: what each vehicle must stay, and since when it is watched.
    pub watch: Vec<Expect>,
    pub watch_since: Instant,
    /// Vehicles that left their prepared state: kept until the next start.
    pub vehicle_alarms: Vec<Alarm>,
    /// When each alarm now raised was first raised (service time, s).
    pub alarm_since: HashMap<String, f64>,
    pub frames_sent: u64,
    // Outputs.
    pub status_tx: watch::Sender<Arc<Status>>,
    pub mission_tx: watch::Sender<Arc<MissionDef>>,
    pub formation_tx: watch::Sender<Arc<FormationDef>>,
    pub faults_tx: watch::Sender<Arc<FaultReport>>,
    pub telemetry_tx: broadcast::Sender<Arc<TelemetryFrame>>,
    pub tlog: Option<Tlog>,
    pub csv: Option<Csv>,
    pub csv_path: Option<PathBuf>,
    pub last_frame: Option<TelemetryFrame>,
    /// The control pause of a stale sample: since when, and why.
    pub paused: Option<(Instant, String)>,
}

impl Core {
    pub fn new(
        cfg: Config,
        plant: Option<Arc<PlantHandle>>,
        shutdown: watch::Receiver<bool>,
        telemetry_tx: broadcast::Sender<Arc<TelemetryFrame>>,
    ) -> Result<Self, StartError> {
        let (ev_tx, ev_rx) = mpsc::channel(4096);
        let frame = cfg.origin.map(MissionFrame::new);
        let mut registry = Registry::new(frame);
        let mut links: Vec<Link> = Vec::new();
        let mut by_endpoint: HashMap<String, usize> = HashMap::new();
        let mut usv_ids = Vec::new();
        let mut uav_id = None;
        for v in &cfg.vehicles {
            let key = v.endpoint.to_string();
            let link = *by_endpoint.entry(key.clone()).or_insert_with(|| {
                let id = links.len();
                links.push(Link::spawn(
                    id,
                    v.endpoint.clone(),
                    ev_tx.clone(),
                    shutdown.clone(),
                ));
                id
            });
            let index = match v.kind {
                VehicleKind::Usv => {
                    usv_ids.push(v.sysid);
                    Some(usv_ids.len() - 1)
                }
                VehicleKind::Uav => {
                    uav_id = Some(v.sysid);
                    None
                }
            };
            let mut vehicle = Vehicle::new(v.sysid, v.kind, index, link, key);
            vehicle.our_sysid = cfg.gcs.sysid;
            registry.add(vehicle);
        }
        let gcs_from = links.len();
        for e in &cfg.gcs.passthrough {
            let id = links.len();
            links.push(Link::spawn(id, e.clone(), ev_tx.clone(), shutdown.clone()));
        }
        let mission = cfg.mission.clone();
        let formation_def = cfg.formation.clone();
        let formation = super::control::build_formation(&cfg, &mission, &formation_def)
            .map_err(StartError::Controller)?;
        let now = Instant::now();
        let n = usv_ids.len();
        let status = Arc::new(Status {
            state: MissionState::Idle,
            reason: None,
            since_s: 0.0,
            t_s: 0.0,
            vehicles: Vec::new(),
            control_rate_hz: 0.0,
            paused: None,
            simulated: plant.is_some(),
            pending: Vec::new(),
        });
        let (tlog, csv, csv_path) = match &cfg.recording.dir {
            Some(dir) => {
                let stamp = crate::recorder::unix_us() / 1_000_000;
                let base = dir.join(format!("bridge-{stamp}"));
                let tlog = Tlog::create(&base.with_extension("tlog"))?;
                let csv_path = base.with_extension("csv");
                let csv = Csv::create(&csv_path, &super::control::csv_header(n, uav_id.is_some()))?;
                tracing::info!(tlog = %tlog.path().display(), "recording");
                (Some(tlog), Some(csv), Some(csv_path))
            }
            None => (None, None, None),
        };
        let link_count = links.len();
        Ok(Self {
            plant,
            shutdown,
            seq: vec![0; link_count],
            v1_only: vec![false; link_count],
            v2_seen: vec![false; link_count],
            links,
            gcs_from,
            events: Some(ev_rx),
            registry,
            usv_ids,
            uav_id,
            state: MissionState::Idle,
            reason: None,
            since: now,
            started: now,
            mission: mission.clone(),
            formation_def: formation_def.clone(),
            formation,
            cmd: FormationCommand::default(),
            mission_t: 0.0,
            last_tick: None,
            jobs: Vec::new(),
            purpose: JobPurpose::BestEffort,
            acc: vec![AccFilter::default(); n],
            uav_yaw_hold: None,
            waypoint: None,
            ticks: 0,
            rate_window: (now, 0),
            control_rate: 0.0,
            next_telemetry: now,
            streams: HashMap::new(),
            origin_requested: HashMap::new(),
            watch: Vec::new(),
            watch_since: now,
            vehicle_alarms: Vec::new(),
            alarm_since: HashMap::new(),
            frames_sent: 0,
            status_tx: watch::channel(status).0,
            mission_tx: watch::channel(Arc::new(mission)).0,
            formation_tx: watch::channel(Arc::new(formation_def)).0,
            faults_tx: watch::channel(Arc::new(FaultReport::default())).0,
            telemetry_tx,
            tlog,
            csv,
            csv_path,
            last_frame: None,
            paused: None,
            cfg,
        })
    }

    pub fn status_rx(&self) -> watch::Receiver<Arc<Status>> {
        self.status_tx.subscribe()
    }
    pub fn mission_rx(&self) -> watch::Receiver<Arc<MissionDef>> {
        self.mission_tx.subscribe()
    }
    pub fn formation_rx(&self) -> watch::Receiver<Arc<FormationDef>> {
        self.formation_tx.subscribe()
    }
    pub fn faults_rx(&self) -> watch::Receiver<Arc<FaultReport>> {
        self.faults_tx.subscribe()
    }
    pub fn tlog_path(&self) -> Option<PathBuf> {
        self.tlog.as_ref().map(|t| t.path().to_path_buf())
    }

    fn control_interval(&self) -> tokio::time::Interval {
        let period = Duration::from_secs_f64(1.0 / self.mission.control_rate_hz.clamp(1.0, 200.0));
        let mut i = tokio::time::interval(period);
        i.set_missed_tick_behavior(MissedTickBehavior::Skip);
        i
    }

    /// The task.
    pub async fn run(mut self, mut requests: mpsc::Receiver<Envelope>) -> Summary {
        let Some(mut events) = self.events.take() else {
            return Summary::default();
        };
        let mut control = self.control_interval();
        let mut control_period = self.mission.control_rate_hz;
        let mut heartbeat = tokio::time::interval(Duration::from_secs(1));
        heartbeat.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut house = tokio::time::interval(Duration::from_millis(100));
        house.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut flush = tokio::time::interval(Duration::from_secs(1));
        flush.set_missed_tick_behavior(MissedTickBehavior::Skip);
        let mut shutdown = self.shutdown.clone();
        loop {
            tokio::select! {
                biased;
                _ = shutdown.changed() => break,
                Some(ev) = events.recv() => {
                    self.on_link_event(ev);
                    // Drain what else is queued, bounded, so a tick sees fresh telemetry.
                    for _ in 0..256 {
                        match events.try_recv() {
                            Ok(ev) => self.on_link_event(ev),
                            Err(_) => break,
                        }
                    }
                }
                Some((req, reply)) = requests.recv() => {
                    let verdict = self.on_request(req).await;
                    let _ = reply.send(verdict);
                    if self.mission.control_rate_hz != control_period {
                        control_period = self.mission.control_rate_hz;
                        control = self.control_interval();
                    }
                }
                _ = control.tick() => self.on_tick(),
                _ = heartbeat.tick() => self.send_heartbeats(),
                _ = house.tick() => self.housekeeping(),
                _ = flush.tick() => {
                    if let Some(t) = self.tlog.as_mut() { t.flush(); }
                    if let Some(c) = self.csv.as_mut() { c.flush(); }
                }
            }
        }
        if let Some(t) = self.tlog.as_mut() {
            t.flush();
        }
        if let Some(c) = self.csv.as_mut() {
            c.flush();
        }
        Summary {
            tlog: self.tlog_path(),
            csv: self.csv_path.clone(),
            recorded: self.tlog.as_ref().map(|t| t.counts).unwrap_or_default(),
            frames_sent: self.frames_sent,
        }
    }

    /// Service time (s).
    pub fn t_s(&self, now: Instant) -> f64 {
        now.duration_since(self.started).as_secs_f64()
    }

    /// time_boot_ms field of our setpoints.
    pub fn boot_ms(&self) -> u32 {
        (Instant::now().duration_since(self.started).as_millis() & 0xFFFF_FFFF) as u32
    }

    fn on_link_event(&mut self, ev: LinkEvent) {
        match ev {
            LinkEvent::Frame { link, frame } => {
                if let Some(t) = self.tlog.as_mut() {
                    t.write(&frame.raw, true);
                }
                match frame.version {
                    MavlinkVersion::V1 => {
                        if !self.v2_seen[link] {
                            self.v1_only[link] = true;
                        }
                    }
                    MavlinkVersion::V2 => {
                        self.v2_seen[link] = true;
                        self.v1_only[link] = false;
                    }
                }
                if link < self.gcs_from {
                    self.registry.ingest(&frame, Instant::now());
                    // Pass-through: every vehicle frame to every GCS.
                    if self.gcs_from < self.links.len() {
                        let raw = Arc::new(frame.raw);
                        for l in &self.links[self.gcs_from..] {
                            l.send(raw.clone());
                        }
                    }
                } else {
                    self.route_from_gcs(*frame);
                }
            }
            LinkEvent::Connected { link } => {
                tracing::info!(link, endpoint = %self.links[link].endpoint, "link up");
                // Ask for streams again on this link.
                let ids: Vec<u8> = self
                    .registry
                    .vehicles
                    .iter()
                    .filter(|v| v.link == link)
                    .map(|v| v.sysid)
                    .collect();
                for id in ids {
                    if let Some(s) = self.streams.get_mut(&id) {
                        s.reset();
                    }
                    self.origin_requested.remove(&id);
                }
            }
            LinkEvent::Disconnected { link, reason } => {
                tracing::warn!(link, endpoint = %self.links[link].endpoint, %reason, "link down");
            }
        }
    }

    /// A GCS's frame goes to the vehicle it targets (all vehicle links when broadcast).
    fn route_from_gcs(&mut self, frame: crate::link::Frame) {
        let target = frame.message.as_ref().and_then(|m| m.target_system_id());
        let raw = Arc::new(frame.raw);
        let links: Vec<usize> = match target {
            Some(t) if t != 0 => self.registry.get(t).map(|v| v.link).into_iter().collect(),
            _ => (0..self.gcs_from).collect(),
        };
        for l in links {
            self.links[l].send(raw.clone());
        }
    }

    /// Encodes `msg` from us and sends it on `link`; recorded when sent.
    pub fn send_on(&mut self, link: usize, msg: &MavMessage) {
        let Some(l) = self.links.get(link) else {
            return;
        };
        let version = if self.v1_only[link] && msg.message_id() <= 255 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        };
        let header = MavHeader {
            system_id: u32::from(self.cfg.gcs.sysid),
            component_id: self.cfg.gcs.component,
            sequence: self.seq[link],
        };
        let Some(raw) = codec::encode(version, header, msg) else {
            tracing::warn!(message = msg.message_name(), "cannot encode");
            return;
        };
        let raw = Arc::new(raw);
        if l.send(raw.clone()) {
            self.seq[link] = self.seq[link].wrapping_add(1);
            self.frames_sent += 1;
            if let Some(t) = self.tlog.as_mut() {
                t.write(&raw, false);
            }
        }
    }

    /// Sends `msg` to vehicle `sysid`.
    pub fn send_to(&mut self, sysid: u8, msg: &MavMessage) {
        if let Some(link) = self.registry.get(sysid).map(|v| v.link) {
            self.send_on(link, msg);
        }
    }

    fn send_heartbeats(&mut self) {
        let hb = mavmsg::gcs_heartbeat();
        for link in 0..self.gcs_from {
            self.send_on(link, &hb);
        }
    }

    /// The streams every vehicle is asked for: (message id, Hz).
    fn wanted_streams(&self) -> Vec<(u32, f64)> {
        let s = &self.cfg.streams;
        vec![
            (id::LOCAL_POSITION_NED, s.position_hz),
            (id::ATTITUDE, s.position_hz),
            (id::GLOBAL_POSITION_INT, s.global_hz),
            (id::SYS_STATUS, s.status_hz),
            (id::GPS_RAW_INT, s.status_hz),
            (id::EKF_STATUS_REPORT, s.status_hz),
            (id::EXTENDED_SYS_STATE, s.status_hz),
        ]
    }

    /// Negotiates each heard vehicle's streams (one request in flight per vehicle) and asks
    /// for its EKF origin until it has one (every 5 s).
    fn request_streams(&mut self, now: Instant) {
        let wanted = self.wanted_streams();
        let mut todo = Vec::new();
        for v in &self.registry.vehicles {
            let Some(hb) = v.last_heartbeat else { continue };
            if now.duration_since(hb) > Duration::from_secs(3) {
                continue;
            }
            let streams = self
                .streams
                .entry(v.sysid)
                .or_insert_with(|| Streams::new(&wanted));
            if let Some((mid, hz)) = streams.poll(v, now) {
                todo.push(mavmsg::set_message_interval(v.sysid, mid, hz));
            }
            let asked = self.origin_requested.get(&v.sysid);
            if v.gps_origin.is_none()
                && asked.is_none_or(|t| now.duration_since(*t) >= Duration::from_secs(5))
            {
                self.origin_requested.insert(v.sysid, now);
                todo.push(mavmsg::request_message(v.sysid, id::GPS_GLOBAL_ORIGIN));
            }
        }
        for msg in todo {
            if let Some(t) = msg.target_system_id() {
                self.send_to(t, &msg);
            }
        }
    }

    /// While running: a vehicle that left its prepared state holds the mission, with an
    /// alarm that stays until the next start.
    fn watch_vehicles(&mut self, now: Instant) {
        if self.state != MissionState::Running {
            return;
        }
        let found = self.watch.iter().find_map(|e| {
            let v = self.registry.get(e.sysid)?;
            vehicle_watch::check(e, v, self.watch_since)
        });
        if let Some(w) = found {
            tracing::warn!(alarm = %w.id, reason = %w.message, "vehicle left its prepared state");
            let t = self.t_s(now);
            self.vehicle_alarms.retain(|a| a.id != w.id);
            self.vehicle_alarms.push(Alarm {
                id: w.id,
                message: w.message.clone(),
                since_s: t,
            });
            self.transition(Event::Failsafe, Some(format!("failsafe: {}", w.message)));
        }
    }

    fn housekeeping(&mut self) {
        let now = Instant::now();
        self.request_streams(now);
        let stale = Duration::from_secs_f64(self.cfg.failsafe.stale_s);
        for change in failsafe::check(&mut self.registry, now, stale) {
            match change {
                Change::Lost { sysid, reason } => {
                    tracing::warn!(sysid, %reason, "vehicle lost");
                    if self.purpose == JobPurpose::BestEffort {
                        // Commands to a lost link would only land, stale, when it returns.
                        self.jobs.retain(|j| j.sysid != sysid);
                    }
                    if matches!(self.state, MissionState::Running | MissionState::Preparing) {
                        let why = format!("failsafe: vehicle {sysid} lost ({reason})");
                        self.transition(Event::Failsafe, Some(why));
                    }
                }
                Change::Back { sysid } => {
                    tracing::info!(sysid, "vehicle back; resume to continue");
                    if self.state == MissionState::Holding && self.purpose == JobPurpose::BestEffort
                    {
                        self.hold_job_for(sysid);
                    }
                }
            }
        }
        self.watch_vehicles(now);
        self.poll_jobs(now);
        self.publish_status(now);
    }

    /// Advances the preparation (or hold/stop) jobs.
    pub fn poll_jobs(&mut self, now: Instant) {
        if self.jobs.is_empty() {
            return;
        }
        let mut outs: Vec<(u8, Out)> = Vec::new();
        let mut failure = None;
        let mut all_done = true;
        let t = self.cfg.timeouts.clone();
        for job in &mut self.jobs {
            let Some(v) = self.registry.get(job.sysid) else {
                continue;
            };
            let mut out = Vec::new();
            match job.poll(v, v.height(), now, &t, &mut out) {
                Poll::Done => {}
                Poll::Busy => all_done = false,
                Poll::Failed(why) => {
                    all_done = false;
                    failure.get_or_insert(why);
                }
            }
            outs.extend(out.into_iter().map(|o| (job.sysid, o)));
        }
        for (sysid, o) in outs {
            let msg = match o {
                Out::Command { cmd, params } => mavmsg::command_long(sysid, cmd, params),
                Out::ParamRead { name } => mavmsg::param_request_read(sysid, name),
                Out::ParamSet { name, value } => mavmsg::param_set(sysid, name, value),
            };
            self.send_to(sysid, &msg);
        }
        match self.purpose {
            JobPurpose::Prepare { resume } => {
                if let Some(why) = failure {
                    self.jobs.clear();
                    if self.state == MissionState::Preparing {
                        self.transition(Event::PrepFailed, Some(why));
                    }
                } else if all_done {
                    self.jobs.clear();
                    if self.state == MissionState::Preparing {
                        self.enter_running(resume);
                    }
                }
            }
            JobPurpose::BestEffort => {
                if let Some(why) = failure {
                    tracing::warn!(reason = %why, "hold/stop step failed");
                    self.jobs.retain(|j| j.failure().is_none());
                }
                if all_done {
                    self.jobs.clear();
                }
            }
        }
    }

    /// Applies a mission event; logs the transition.
    pub fn transition(&mut self, event: Event, reason: Option<String>) -> bool {
        match state::next(self.state, event) {
            Ok(next) => {
                tracing::info!(from = ?self.state, to = ?next, ?event, reason = reason.as_deref().unwrap_or(""), "mission transition");
                let entering_hold =
                    next == MissionState::Holding && self.state != MissionState::Holding;
                self.state = next;
                self.reason = reason;
                self.since = Instant::now();
                if entering_hold {
                    self.start_hold_jobs();
                }
                if event == Event::Stop {
                    self.start_stop_jobs();
                }
                self.publish_status(Instant::now());
                true
            }
            Err(why) => {
                tracing::debug!(state = ?self.state, ?event, why, "transition refused");
                false
            }
        }
    }

    pub fn vehicle_status(&self, now: Instant) -> Vec<VehicleStatus> {
        self.registry
            .vehicles
            .iter()
            .map(|v| {
                let mode = v
                    .custom_mode
                    .map(|m| crate::firmware::mode_name(v.kind, m))
                    .unwrap_or_else(|| "UNKNOWN".into());
                let pos = v.position_ned(self.registry.frame.as_ref());
                let connected = self
                    .links
                    .get(v.link)
                    .is_some_and(|l| l.counters.is_connected());
                VehicleStatus {
                    sysid: v.sysid,
                    kind: v.kind,
                    index: v.index,
                    mode,
                    custom_mode: v.custom_mode.unwrap_or(0),
                    armed: v.armed,
                    link: v.link_health(now, connected),
                    position_ned: pos.map(|(p, _)| [p.x, p.y, p.z]),
                    yaw: v.yaw(),
                }
            })
            .collect()
    }

    pub fn publish_status(&mut self, now: Instant) {
        // Control rate achieved over the last second.
        let (w0, n0) = self.rate_window;
        let dt = now.duration_since(w0).as_secs_f64();
        if dt >= 1.0 {
            self.control_rate = (self.ticks - n0) as f64 / dt;
            self.rate_window = (now, self.ticks);
        }
        let status = Status {
            state: self.state,
            reason: self.reason.clone(),
            since_s: self.t_s(self.since),
            t_s: self.t_s(now),
            vehicles: self.vehicle_status(now),
            control_rate_hz: if self.state == MissionState::Running {
                self.control_rate
            } else {
                0.0
            },
            paused: self
                .paused
                .as_ref()
                .filter(|_| self.state == MissionState::Running)
                .map(|(_, why)| why.clone()),
            simulated: self.plant.is_some(),
            pending: self.jobs.iter().filter_map(Job::describe).collect(),
        };
        // Faults first: a client woken by the new state finds its alarm already there.
        let report = self.fault_report(now);
        self.faults_tx.send_replace(Arc::new(report));
        self.status_tx.send_replace(Arc::new(status));
    }

    fn fault_report(&mut self, now: Instant) -> FaultReport {
        let st = self.formation.status();
        let u = &st.uav;
        let v3 = |v: nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        let uav = UavFaults {
            rho_hat: v3(u.rho_hat),
            c_hat: v3(u.c_hat),
            d_hat: v3(u.d_hat),
            c_plus_d_hat: v3(u.c_hat + u.d_hat),
            rho_threshold: 0.95,
            bias_threshold: 0.5,
            identifiable: self.mission.uav_actuation == crate::handle::UavActuation::Attitude,
        };
        let usvs = st
            .usvs
            .iter()
            .zip(&self.usv_ids)
            .enumerate()
            .map(|(i, (s, &sysid))| UsvFaults {
                sysid,
                index: i,
                d_hat_p: [s.d_hat_p.x, s.d_hat_p.y],
                d_hat_v: v3(s.d_hat_v),
            })
            .collect();
        let mut alarms = Vec::new();
        let t = self.t_s(now);
        if self.state == MissionState::Running && self.uav_id.is_some() && uav.identifiable {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                if uav.rho_hat[k] < uav.rho_threshold && uav.rho_hat[k] > 0.0 {
                    alarms.push(Alarm {
                        id: format!("uav.efficiency.{axis}"),
                        message: format!(
                            "efficiency estimate {:.3} below {:.2} on {axis}",
                            uav.rho_hat[k], uav.rho_threshold
                        ),
                        since_s: t,
                    });
                }
                if uav.c_plus_d_hat[k].abs() > uav.bias_threshold {
                    alarms.push(Alarm {
                        id: format!("uav.bias.{axis}"),
                        message: format!(
                            "bias estimate {:.3} N beyond {:.2} N on {axis}",
                            uav.c_plus_d_hat[k], uav.bias_threshold
                        ),
                        since_s: t,
                    });
                }
            }
        }
        if let (Some((since, why)), MissionState::Running) = (&self.paused, self.state) {
            alarms.push(Alarm {
                id: "control.paused".into(),
                message: format!("control paused, neutral commands: {why}"),
                since_s: self.t_s(*since),
            });
        }
        for v in &self.registry.vehicles {
            if v.lost {
                alarms.push(Alarm {
                    id: format!("link.{}", v.sysid),
                    message: format!(
                        "vehicle {} lost: {}",
                        v.sysid,
                        v.staleness(now, Duration::from_secs_f64(self.cfg.failsafe.stale_s))
                            .unwrap_or_default()
                    ),
                    since_s: t,
                });
            }
        }
        alarms.extend(self.vehicle_alarms.iter().cloned());
        // Each alarm's start is when it was first raised, not this report's time.
        let since = &mut self.alarm_since;
        since.retain(|id, _| alarms.iter().any(|a| &a.id == id));
        for a in &mut alarms {
            a.since_s = *since.entry(a.id.clone()).or_insert(a.since_s);
        }
        FaultReport { uav, usvs, alarms }
    }
}
