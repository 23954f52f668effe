//! The lock-step rig: the plant's autopilot double (`sitl_plant::autopilot::Plant`) and
//! the bridge's own parts between it and the control loop, with no socket and no thread.
//!
//! Time is a synthetic clock in whole microseconds ([`crate::clock::Clock`], the
//! replay's), advanced one physics step at a time. Every message the plant sends is
//! encoded as its vehicle's MAVLink 2 frame, decoded by the bridge's codec and ingested
//! into the bridge's registry at the step's time; what the bridge sends goes into
//! `Plant::handle` at once (the plant's replies are ingested at the same instant). On this
//! path run the bridge's own stream negotiation (`crate::streams`, 10 Hz), link-loss
//! failsafe (`crate::failsafe::check`, 10 Hz), heartbeat and TIMESYNC (1 Hz), and, at the
//! mission's control rate, the stale-sample check and [`ControlLoop::tick`] with its
//! prediction and actuation profiles. A boat's lost link is both directions cut: its
//! frames are not made and nothing reaches it.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use sitl_plant::autopilot::plant::Outgoing;
use sitl_plant::autopilot::{Plant, PlantConfig};
use tokio::time::{Duration, Instant};

use super::ScenarioError;
use crate::clock::Clock;
use crate::config::Config;
use crate::control::{ControlLoop, Tick};
use crate::failsafe::{self, Change};
use crate::link::codec::{encode, Decoder};
use crate::mavmsg;
use crate::mission::plan::{fleet, Plan, Roles};
use crate::mission::prepare::Out;
use crate::registry::Registry;
use crate::streams::{self, Negotiation};

/// The plant's client id for the bridge.
const CLIENT: u64 = 1;
/// Housekeeping (streams, link loss, jobs, the guard), heartbeat and TIMESYNC periods (us),
/// as the service's.
const HOUSEKEEPING_US: u64 = 100_000;
const HEARTBEAT_US: u64 = mavmsg::GCS_HEARTBEAT_PERIOD.as_micros() as u64;
const TIMESYNC_US: u64 = 1_000_000;

/// What fell due at a physics step.
#[derive(Debug, Clone, Copy, Default)]
pub struct Due {
    pub housekeeping: bool,
    pub tick: bool,
}

/// The plant and the bridge's parts, on one synthetic clock.
pub struct Rig {
    pub plant: Plant,
    pub cfg: Config,
    pub registry: Registry,
    pub roles: Roles,
    pub plan: Plan,
    pub control: ControlLoop,
    streams: Negotiation,
    clock: Clock,
    /// Now, from the plant's start (us).
    us: u64,
    step_us: u64,
    tick_us: u64,
    next_tick_us: u64,
    /// Each plant instance's link, up or cut.
    link_up: Vec<bool>,
    /// Each instance's system id, and its frames' sequence.
    sysids: Vec<u8>,
    seq: Vec<u8>,
    decoder: Decoder,
    out: Vec<Outgoing>,
    commands: Vec<(u8, MavMessage)>,
    ours: MavHeader,
}

impl Rig {
    /// The rig of the bridge configured by `cfg` and the plant by `pc`.
    pub fn new(cfg: Config, pc: &PlantConfig) -> Result<Self, ScenarioError> {
        let plant = Plant::new(pc).map_err(|e| ScenarioError::Plant(e.to_string()))?;
        let (mut registry, roles) = fleet(&cfg, &cfg.mission, &[]);
        let clock = Clock::replaying(0);
        registry.timesync_epoch = Some(clock.at_us(0));
        let control = ControlLoop::new(&cfg, &cfg.mission, &cfg.formation, roles.clone())?;
        let plan = Plan::of(&cfg, &cfg.mission, roles.clone());
        let n = plant.vehicle_count();
        let sysids = (0..n)
            .map(|v| plant.status(v).map_or(0, |s| s.sysid))
            .collect();
        let step_us = (plant.dt() * 1e6).round() as u64;
        let tick_us = (1e6 / cfg.mission.control_rate_hz).round() as u64;
        Ok(Self {
            streams: Negotiation::new(streams::wanted(&cfg.streams)),
            ours: MavHeader {
                system_id: u32::from(cfg.gcs.sysid),
                component_id: cfg.gcs.component,
                sequence: 0,
            },
            plant,
            registry,
            roles,
            plan,
            control,
            clock,
            us: 0,
            step_us: step_us.max(1),
            tick_us: tick_us.max(1),
            next_tick_us: 0,
            link_up: vec![true; n],
            sysids,
            seq: vec![0; n],
            decoder: Decoder::new(),
            out: Vec::new(),
            commands: Vec::new(),
            cfg,
        })
    }

    /// Now, on the bridge's clock.
    pub fn now(&self) -> Instant {
        self.clock.at_us(self.us)
    }

    /// Seconds from the plant's start.
    pub fn t_s(&self) -> f64 {
        self.us as f64 * 1e-6
    }

    fn instance(&self, sysid: u8) -> Option<usize> {
        self.sysids.iter().position(|s| *s == sysid)
    }

    /// Cuts (`up` false) or restores the link of vehicle `sysid`, both ways.
    pub fn set_link(&mut self, sysid: u8, up: bool) {
        if let Some(v) = self.instance(sysid) {
            self.link_up[v] = up;
        }
    }

    /// The plant's messages in `self.out`, as frames into the registry at now.
    fn ingest(&mut self) {
        let now = self.now();
        for o in self.out.drain(..) {
            let Some(&sysid) = self.sysids.get(o.vehicle) else {
                continue;
            };
            if !self.link_up[o.vehicle] {
                continue;
            }
            let header = MavHeader {
                system_id: u32::from(sysid),
                component_id: ardupilot::AUTOPILOT_COMPONENT,
                sequence: self.seq[o.vehicle],
            };
            self.seq[o.vehicle] = self.seq[o.vehicle].wrapping_add(1);
            let Some(raw) = encode(MavlinkVersion::V2, header, &o.msg) else {
                continue;
            };
            self.decoder.push(&raw);
            while let Some(frame) = self.decoder.next_frame() {
                self.registry.ingest(&frame, now);
            }
        }
    }

    /// Sends `msg` to vehicle `sysid` (dropped while its link is cut).
    pub fn send(&mut self, sysid: u8, msg: &MavMessage) {
        let Some(v) = self.instance(sysid) else {
            return;
        };
        if !self.link_up[v] {
            return;
        }
        self.plant.handle(v, CLIENT, &self.ours, msg, &mut self.out);
        self.ours.sequence = self.ours.sequence.wrapping_add(1);
        self.ingest();
    }

    /// What a preparation step wants sent, as the service's housekeeping sends it.
    pub fn send_out(&mut self, sysid: u8, o: Out) {
        let msg = o.message(sysid, self.clock.boot_ms(self.now()));
        self.send(sysid, &msg);
    }

    /// One physics step, its telemetry ingested, and our heartbeat and TIMESYNC when due;
    /// returns what else fell due.
    pub fn step(&mut self) -> Due {
        let up = &self.link_up;
        self.plant
            .step(&mut self.out, &|v| up.get(v) == Some(&true));
        self.us += self.step_us;
        self.ingest();
        if self.us % HEARTBEAT_US < self.step_us {
            self.heartbeat();
        }
        if self.us % TIMESYNC_US < self.step_us {
            self.timesync();
        }
        let tick = self.us >= self.next_tick_us;
        if tick {
            self.next_tick_us += self.tick_us;
        }
        Due {
            housekeeping: self.us % HOUSEKEEPING_US < self.step_us,
            tick,
        }
    }

    fn heartbeat(&mut self) {
        let hb = mavmsg::gcs_heartbeat();
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        for id in ids {
            self.send(id, &hb);
        }
    }

    fn timesync(&mut self) {
        let (now, epoch) = (self.now(), self.clock.at_us(0));
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        for id in ids {
            self.send(id, &crate::timesync::request(id, epoch, now));
        }
    }

    /// The 10 Hz housekeeping's streams and link-loss failsafe: the changes of link state.
    pub fn housekeeping(&mut self) -> Vec<Change> {
        let now = self.now();
        for ask in self.streams.poll(&self.registry, now) {
            let (sysid, msg) = ask.message();
            self.send(sysid, &msg);
        }
        let stale = Duration::from_secs_f64(self.cfg.failsafe.stale_s);
        failsafe::check(&mut self.registry, now, stale)
    }

    /// The control tick: the stale-sample check over the vehicles in the formation (`out`:
    /// the boats out of it), the control loop's step, its commands sent.
    pub fn tick(&mut self, out: &[u8]) -> Tick {
        let now = self.now();
        let boats: Vec<u8> = self
            .roles
            .usvs
            .iter()
            .copied()
            .filter(|id| !out.contains(id))
            .collect();
        let fresh = failsafe::freshness(
            &self.registry,
            &boats,
            self.roles.uav.filter(|id| !out.contains(id)),
            &self.streams,
            &self.cfg.failsafe,
            now,
        );
        let mut commands = std::mem::take(&mut self.commands);
        commands.clear();
        let tick = self.control.tick(
            now,
            self.clock.boot_ms(now),
            &self.registry,
            &fresh,
            &mut commands,
        );
        for (id, msg) in &commands {
            self.send(*id, msg);
        }
        self.commands = commands;
        tick
    }

    /// The boats' true positions (north, east), formation order.
    pub fn boat_positions(&self, into: &mut Vec<[f64; 2]>) {
        into.clear();
        for id in &self.roles.usvs {
            if let Some(u) = self
                .instance(*id)
                .and_then(|v| self.plant.world.usvs.get(v))
            {
                into.push([u.state.eta.x, u.state.eta.y]);
            }
        }
    }
}
