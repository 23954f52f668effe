//! The plant's endpoints and its simulation task, on tokio.
//!
//! * One TCP listener per instance (`base_port + 10 i`, or an ephemeral port with base 0),
//!   serving any number of clients at once; clients come and go freely. Each client gets
//!   every broadcast message (telemetry, STATUSTEXT, PARAM_VALUE) and the replies to its own
//!   requests (COMMAND_ACK, requested messages), encoded in the version it speaks.
//! * Optional UDP output per instance: sends to `HOST:PORT + 10 i` and takes what comes back
//!   on the same socket as one more client.
//! * One simulation task owns the [`Plant`]: it takes inbound messages from every client,
//!   advances the physics on the clock (real time x speed-up, or lock-step through
//!   [`PlantHandle::advance`]), and publishes outgoing messages on one broadcast channel per
//!   instance. No locks are shared; clients that fall behind skip messages (they are told by
//!   the channel and carry on).
//! * Every client connection (its tasks in [`super::connection`]) runs its frames through
//!   the vehicle's link impairment ([`super::impair`]), a change applying at once.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::{broadcast, mpsc, watch};
use tokio::task::JoinHandle;

use super::client::Control;
use super::clock::{Clock, ClockMode};
use super::config::PlantConfig;
use super::connection::{accept_loop, udp_loop, Inbound, Link};
use super::impair::{Impairer, LinkControl};
use super::plant::{Outgoing, Plant};

pub use super::client::{PlantClient, PlantError};

/// Capacity of each instance's broadcast channel (messages).
const BROADCAST_CAPACITY: usize = 4096;
/// Capacity of the inbound channel shared by all clients.
const INBOUND_CAPACITY: usize = 4096;

/// Ordinal of a vehicle's UDP output among its connections (TCP clients count from 0).
const UDP_ORDINAL: u64 = 1 << 31;

/// A running plant: its bound ports and the means to drive and stop it.
pub struct PlantHandle {
    tcp_ports: Vec<u16>,
    udp_local: Vec<SocketAddr>,
    control_addr: Option<SocketAddr>,
    client: PlantClient,
    shutdown: watch::Sender<bool>,
    sim: Option<JoinHandle<()>>,
    tasks: Vec<JoinHandle<()>>,
}

impl std::ops::Deref for PlantHandle {
    type Target = PlantClient;

    fn deref(&self) -> &PlantClient {
        &self.client
    }
}

impl PlantHandle {
    /// TCP port of each instance (boats first, the copter last).
    pub fn tcp_ports(&self) -> &[u16] {
        &self.tcp_ports
    }

    /// Local address of each instance's UDP output socket (empty without `udp_out`).
    pub fn udp_local_addrs(&self) -> &[SocketAddr] {
        &self.udp_local
    }

    /// Address of the JSON control socket, if configured.
    pub fn control_addr(&self) -> Option<SocketAddr> {
        self.control_addr
    }

    /// A cloneable client for other tasks.
    pub fn client(&self) -> PlantClient {
        self.client.clone()
    }

    /// Stops every task and waits for the simulation task.
    pub async fn shutdown(mut self) {
        let _ = self.shutdown.send(true);
        if let Some(sim) = self.sim.take() {
            let _ = sim.await;
        }
        for t in self.tasks.drain(..) {
            t.abort();
        }
    }
}

impl Drop for PlantHandle {
    fn drop(&mut self) {
        let _ = self.shutdown.send(true);
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Builds the plant, binds its endpoints and starts it on the current tokio runtime.
pub async fn spawn_plant(cfg: PlantConfig) -> Result<PlantHandle, PlantError> {
    let plant = Plant::new(&cfg)?;
    let n = plant.vehicle_count();
    let (shutdown, shutdown_rx) = watch::channel(false);
    let (inbound_tx, inbound_rx) = mpsc::channel::<Inbound>(INBOUND_CAPACITY);
    let (control_tx, control_rx) = mpsc::channel::<Control>(64);
    let outbound: Vec<broadcast::Sender<Arc<Outgoing>>> = (0..n)
        .map(|_| broadcast::channel(BROADCAST_CAPACITY).0)
        .collect();
    let client_ids = Arc::new(AtomicU64::new(1));
    let sysids = (0..n)
        .map(|v| plant.autopilot(v).map_or(0, |a| a.sysid))
        .collect();
    let links = Arc::new(LinkControl::new(sysids, cfg.link, cfg.seed));
    let mut tasks = Vec::new();
    let mut tcp_ports = Vec::new();
    for (v, tx) in outbound.iter().enumerate() {
        let port = if cfg.base_port == 0 {
            0
        } else {
            cfg.base_port + 10 * v as u16
        };
        let addr = SocketAddr::new(cfg.bind, port);
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| PlantError::Bind { addr, source })?;
        let local = listener
            .local_addr()
            .map_err(|source| PlantError::Bind { addr, source })?;
        tcp_ports.push(local.port());
        let sysid = plant.autopilot(v).map_or(0, |a| a.sysid);
        tasks.push(tokio::spawn(accept_loop(
            listener,
            v,
            sysid,
            links.clone(),
            cfg.signing_key(v).cloned(),
            inbound_tx.clone(),
            tx.clone(),
            client_ids.clone(),
            shutdown_rx.clone(),
        )));
    }
    let mut udp_local = Vec::new();
    if let Some(target) = cfg.udp_out {
        for (v, tx) in outbound.iter().enumerate() {
            let mut dest = target;
            dest.set_port(target.port().saturating_add(10 * v as u16));
            let bind_addr: SocketAddr = if dest.is_ipv4() {
                SocketAddr::new(cfg.bind, 0)
            } else {
                "[::1]:0".parse().map_err(|_| PlantError::Stopped)?
            };
            let socket = UdpSocket::bind(bind_addr)
                .await
                .map_err(|source| PlantError::Bind {
                    addr: bind_addr,
                    source,
                })?;
            udp_local.push(socket.local_addr().unwrap_or(bind_addr));
            let sysid = plant.autopilot(v).map_or(0, |a| a.sysid);
            let client = client_ids.fetch_add(1, Ordering::Relaxed);
            let link = Link::new(
                links.subscribe(v).ok_or(PlantError::Stopped)?,
                Impairer::new(links.rng(v, false, UDP_ORDINAL)),
                Impairer::new(links.rng(v, true, UDP_ORDINAL)),
                sysid,
                cfg.signing_key(v).cloned(),
            );
            tasks.push(tokio::spawn(udp_loop(
                socket,
                dest,
                v,
                cfg.signing_key(v).cloned(),
                client,
                link,
                inbound_tx.clone(),
                tx.subscribe(),
                shutdown_rx.clone(),
            )));
        }
    }
    let mode = if cfg.lockstep {
        ClockMode::Lockstep
    } else {
        ClockMode::RealTime {
            speedup: cfg.speedup,
        }
    };
    let clock = Clock::new(mode, cfg.dt());
    let sim = tokio::spawn(sim_loop(
        plant,
        clock,
        cfg.wait_for_client,
        inbound_rx,
        control_rx,
        outbound,
        shutdown_rx.clone(),
    ));
    let client = PlantClient::new(control_tx, cfg.lockstep, links);
    let mut control_addr = None;
    if let Some(port) = cfg.control_port {
        let addr = SocketAddr::new(cfg.bind, port);
        let listener = TcpListener::bind(addr)
            .await
            .map_err(|source| PlantError::Bind { addr, source })?;
        control_addr = Some(
            listener
                .local_addr()
                .map_err(|source| PlantError::Bind { addr, source })?,
        );
        tasks.push(tokio::spawn(super::control::serve(
            listener,
            client.clone(),
            shutdown_rx.clone(),
        )));
    }
    Ok(PlantHandle {
        tcp_ports,
        udp_local,
        control_addr,
        client,
        shutdown,
        sim: Some(sim),
        tasks,
    })
}

fn publish(outbound: &[broadcast::Sender<Arc<Outgoing>>], out: &mut Vec<Outgoing>) {
    for o in out.drain(..) {
        if let Some(tx) = outbound.get(o.vehicle) {
            // No receivers is fine: nobody is listening.
            let _ = tx.send(Arc::new(o));
        }
    }
}

async fn sim_loop(
    mut plant: Plant,
    mut clock: Clock,
    wait_for_client: bool,
    mut inbound: mpsc::Receiver<Inbound>,
    mut control: mpsc::Receiver<Control>,
    outbound: Vec<broadcast::Sender<Arc<Outgoing>>>,
    mut shutdown: watch::Receiver<bool>,
) {
    let realtime = matches!(clock.mode(), ClockMode::RealTime { .. });
    let mut ticker = tokio::time::interval(clock.wake_period());
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut out = Vec::new();
    let mut lag = LagReport::default();
    let mut started = !wait_for_client;
    let listening_of = |outbound: &[broadcast::Sender<Arc<Outgoing>>]| {
        outbound
            .iter()
            .map(|tx| tx.receiver_count() > 0)
            .collect::<Vec<bool>>()
    };
    loop {
        tokio::select! {
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    break;
                }
            }
            Some(m) = inbound.recv() => {
                plant.handle(m.vehicle, m.client, &m.header, &m.msg, &mut out);
                // Drain what else is queued, bounded.
                for _ in 0..256 {
                    match inbound.try_recv() {
                        Ok(m) => plant.handle(m.vehicle, m.client, &m.header, &m.msg, &mut out),
                        Err(_) => break,
                    }
                }
                publish(&outbound, &mut out);
            }
            Some(c) = control.recv() => {
                match c {
                    Control::Advance { steps, reply } => {
                        let listening = listening_of(&outbound);
                        for _ in 0..steps {
                            plant.step(&mut out, &|v| listening.get(v).copied().unwrap_or(false));
                            publish(&outbound, &mut out);
                        }
                        let _ = reply.send(plant.time());
                    }
                    Control::With { f, reply } => {
                        f(&mut plant);
                        let _ = reply.send(());
                    }
                }
            }
            _ = ticker.tick(), if realtime => {
                if !started {
                    if outbound.iter().all(|tx| tx.receiver_count() == 0) {
                        continue;
                    }
                    // The first client: simulated time starts now.
                    started = true;
                    clock = Clock::new(clock.mode(), plant.dt());
                }
                let steps = clock.steps_due(Instant::now());
                lag.report(clock.steps_dropped(), plant.dt());
                let listening = listening_of(&outbound);
                for _ in 0..steps {
                    plant.step(&mut out, &|v| listening.get(v).copied().unwrap_or(false));
                }
                publish(&outbound, &mut out);
            }
        }
    }
}

/// Tells the operator when the real-time simulation dropped a backlog: simulated time then
/// lags wall time for good, and what the vehicles stamp (time_boot_ms) falls behind, as
/// ArduPilot SITL's does on a slow host. At most once per [`LagReport::EVERY`], with the
/// total.
#[derive(Debug, Default)]
struct LagReport {
    reported_steps: u64,
    last: Option<Instant>,
}

impl LagReport {
    const EVERY: Duration = Duration::from_secs(10);

    fn report(&mut self, steps_dropped: u64, dt: f64) {
        if steps_dropped <= self.reported_steps
            || self.last.is_some_and(|t| t.elapsed() < Self::EVERY)
        {
            return;
        }
        tracing::warn!(
            lost_s = (steps_dropped - self.reported_steps) as f64 * dt,
            total_lost_s = steps_dropped as f64 * dt,
            "simulation fell behind wall time (the host is busy); the backlog was dropped"
        );
        self.reported_steps = steps_dropped;
        self.last = Some(Instant::now());
    }
}
