//! # tests: end-to-end suites
//!
//! Shared helpers of the end-to-end tests (the suites are in `tests/tests/`): the plant and
//! bridge configurations the suites use, waiting on the bridge's status with a time-out, a
//! TCP proxy whose link can be cut and restored, a fake autopilot that refuses to arm, and
//! ([`referee`]) the formation's errors from real autopilots' own positions, ([`copter`]) the
//! plant's copter followed after a fault, ([`sitl`]) real ArduPilot SITL rigs, ([`remote`]) the
//! `bridge` binary as a child process, seen through its API, ([`procs`]) the broker suites'
//! router and bridges as processes of their own, ([`chromium`]) headless Chromium for the
//! browser suites.
//! Everything binds 127.0.0.1 on ephemeral ports; every wait is bounded.

pub mod chromium;
pub mod copter;
pub mod procs;
pub mod referee;
pub mod remote;
pub mod sitl;

use std::sync::Arc;
use std::time::Duration;

use bridge::config::{Config, VehicleConfig};
use bridge::geo::Geo;
use bridge::link::Endpoint;
use bridge::model::{MissionState, Status, Telemetry};
use bridge::service;
use bridge::service::BridgeHandle;
use sitl_plant::autopilot::{PlantConfig, PlantHandle};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// The plant of the suites: the paper's 4 boats and the copter, ephemeral ports, position
/// estimates ready after 0.5 s, real time.
pub fn plant_config() -> PlantConfig {
    PlantConfig {
        base_port: 0,
        ready_after_s: 0.5,
        ..Default::default()
    }
}

/// Sends the bridge's and the plant's logs to the test's captured output (`RUST_LOG`, else
/// `info`): libtest shows them only for a test that fails, so a failure in CI comes with
/// what the service did. Once per test binary; later calls do nothing.
pub fn capture_logs() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_test_writer()
        .try_init();
}

/// A bridge configuration for `plant` (vehicles filled in by the service from the plant's
/// ports unless given), no API, recording into `dir`.
pub fn bridge_config(plant: &PlantConfig, dir: Option<&std::path::Path>) -> Config {
    let home = plant.home;
    let mut cfg = Config {
        origin: Some(Geo {
            lat_deg: home.lat_deg,
            lon_deg: home.lon_deg,
            alt_m: home.alt_m,
        }),
        serve_api: false,
        recording: bridge::config::RecordingConfig {
            dir: dir.map(|d| d.to_path_buf()),
            ..Default::default()
        },
        ..Config::default()
    };
    // The paper's law converges from where the boats are (what these suites measure); the
    // forming up of a run is tested on its own.
    cfg.controller.assemble = false;
    cfg
}

/// Waits until `pred` holds for the status, at most `timeout`.
pub async fn wait_status(
    handle: &BridgeHandle,
    timeout: Duration,
    pred: impl Fn(&Status) -> bool,
) -> Result<Arc<Status>, Arc<Status>> {
    wait_watched(handle.status.clone(), timeout, pred).await
}

/// Waits until `pred` holds for the status `rx` watches, at most `timeout`; the last status
/// either way.
pub async fn wait_watched(
    mut rx: tokio::sync::watch::Receiver<Arc<Status>>,
    timeout: Duration,
    pred: impl Fn(&Status) -> bool,
) -> Result<Arc<Status>, Arc<Status>> {
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        let s = rx.borrow_and_update().clone();
        if pred(&s) {
            return Ok(s);
        }
        match tokio::time::timeout_at(deadline, rx.changed()).await {
            Ok(Ok(())) => {}
            _ => return Err(rx.borrow().clone()),
        }
    }
}

/// Stops the mission and waits (at most `timeout`) until it is stopped, no step is pending
/// and every vehicle is disarmed; panics with what is left otherwise. The status then.
pub async fn stop_until_disarmed(handle: &BridgeHandle, timeout: Duration) -> Arc<Status> {
    handle
        .request(bridge::model::Request::Stop)
        .await
        .expect("stop");
    wait_status(handle, timeout, |s| {
        s.state == MissionState::Stopped
            && s.pending.is_empty()
            && s.vehicles.iter().all(|v| !v.armed)
    })
    .await
    .unwrap_or_else(|s| {
        panic!(
            "not stopped: {:?}, pending {:?}, {:?}",
            s.state,
            s.pending,
            s.vehicles
                .iter()
                .map(|v| (v.sysid, &v.mode, v.armed))
                .collect::<Vec<_>>()
        )
    })
}

/// The ids of the alarms raised now.
pub fn alarm_ids(handle: &BridgeHandle) -> Vec<String> {
    handle
        .faults
        .borrow()
        .alarms
        .iter()
        .map(|a| a.id.clone())
        .collect()
}

/// Waits for mission state `state`.
pub async fn wait_state(
    handle: &BridgeHandle,
    state: MissionState,
    timeout: Duration,
) -> Result<Arc<Status>, Arc<Status>> {
    wait_status(handle, timeout, |s| s.state == state).await
}

/// Waits (at most `telemetry`) until every vehicle has a position and a yaw, starts the
/// mission (panics if the request is refused) and waits (at most `running`) until it runs;
/// the last status either way. Prints how long each took.
pub async fn start_when_ready(
    handle: &BridgeHandle,
    telemetry: Duration,
    running: Duration,
) -> Result<Arc<Status>, Arc<Status>> {
    let began = tokio::time::Instant::now();
    wait_status(handle, telemetry, |s| {
        // The first status, before the service has published, lists no vehicle.
        !s.vehicles.is_empty()
            && s.vehicles
                .iter()
                .all(|v| v.position_ned.is_some() && v.yaw.is_some())
    })
    .await?;
    let ready = began.elapsed();
    handle
        .request(bridge::model::Request::Start)
        .await
        .expect("start");
    let run = wait_state(handle, MissionState::Running, running).await;
    println!(
        "every position and yaw after {:.2} s, running {:.2} s after the start",
        ready.as_secs_f64(),
        (began.elapsed() - ready).as_secs_f64()
    );
    run
}

/// Starts the service on `cfg` (and `plant`), then the mission as [`start_when_ready`]
/// does (10 s for telemetry, 20 s to run); panics with the status when it does not run.
pub async fn start_mission(cfg: Config, plant: Option<Arc<PlantHandle>>) -> service::Running {
    start_mission_within(cfg, plant, Duration::from_secs(10), Duration::from_secs(20)).await
}

/// [`start_mission`] with `telemetry` for the first position and attitude of every vehicle
/// and `preparation` for the mission to run after the start.
pub async fn start_mission_within(
    cfg: Config,
    plant: Option<Arc<PlantHandle>>,
    telemetry: Duration,
    preparation: Duration,
) -> service::Running {
    capture_logs();
    let running = service::start(cfg, plant).await.expect("service");
    let h = running.handle.clone();
    start_when_ready(&h, telemetry, preparation)
        .await
        .unwrap_or_else(|s| {
            panic!(
                "not running: {:?} {:?} {:#?}",
                s.state, s.reason, s.vehicles
            )
        });
    running
}

/// The plant's vehicles for the bridge with instance `index` reached through a [`Proxy`].
pub async fn vehicles_with_proxy(
    pc: &PlantConfig,
    plant: &PlantHandle,
    index: usize,
) -> (Proxy, Vec<VehicleConfig>) {
    let proxy = Proxy::start(plant.tcp_ports()[index]).await.expect("proxy");
    let mut vehicles = service::plant_vehicles(pc, plant.tcp_ports());
    vehicles[index].endpoint = Endpoint::TcpOut {
        host: "127.0.0.1".into(),
        port: proxy.port,
    };
    (proxy, vehicles)
}

/// Figures of a formation held: all USV errors below `usv_tol` and the UAV inside its
/// funnel with no clip or re-anchor of the funnel, continuously for `hold_for`.
#[derive(Debug, Clone, Default)]
pub struct Held {
    /// Service time when the hold began (s).
    pub since_s: f64,
    /// Service time of the last frame (s).
    pub t_s: f64,
    pub usv_errors: Vec<f64>,
    pub uav_error: [f64; 3],
    pub uav_funnel: [f64; 3],
    pub max_usv_error_while_held: f64,
}

/// The next telemetry update before `deadline` (updates missed by a slow reader skipped), or
/// `None` at the deadline or when the service is gone.
async fn next_frame(
    rx: &mut tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
    deadline: tokio::time::Instant,
) -> Option<Arc<Telemetry>> {
    loop {
        match tokio::time::timeout_at(deadline, rx.recv()).await {
            Ok(Ok(f)) => return Some(f),
            Ok(Err(tokio::sync::broadcast::error::RecvError::Lagged(_))) => continue,
            _ => return None,
        }
    }
}

/// Figures of the formation over a window of telemetry (after it was held).
#[derive(Debug, Clone, Default)]
pub struct Steady {
    pub frames: usize,
    pub usv_max: Vec<f64>,
    pub usv_rms: Vec<f64>,
    /// Largest |e| per UAV axis (m).
    pub uav_max: [f64; 3],
    /// Frames with a USV error at or above the tolerance, the UAV outside its funnel, or a
    /// funnel clip or re-anchor since the frame before.
    pub violations: usize,
    /// Funnel re-anchors and clips during the window.
    pub reanchors: u64,
    pub clips: u64,
}

/// Follows the telemetry for `window` (while running) and returns its figures against
/// `usv_tol`; frames of another state count as violations.
pub async fn steady_state(handle: &BridgeHandle, usv_tol: f64, window: Duration) -> Steady {
    let mut rx = handle.telemetry.subscribe();
    let deadline = tokio::time::Instant::now() + window;
    let mut s = Steady::default();
    let mut sq: Vec<f64> = Vec::new();
    let mut marks = None;
    let mut first = None;
    loop {
        let Some(f) = next_frame(&mut rx, deadline).await else {
            break;
        };
        s.frames += 1;
        if f.state != MissionState::Running {
            s.violations += 1;
            continue;
        }
        let n = f.usvs.len();
        s.usv_max.resize(n, 0.0);
        sq.resize(n, 0.0);
        for (k, u) in f.usvs.iter().enumerate() {
            s.usv_max[k] = s.usv_max[k].max(u.error_m);
            sq[k] += u.error_m * u.error_m;
        }
        if let Some(u) = &f.uav {
            for k in 0..3 {
                s.uav_max[k] = s.uav_max[k].max(u.error[k].abs());
            }
            let (c0, r0) = *first.get_or_insert((u.clips, u.reanchors));
            s.clips = u.clips - c0;
            s.reanchors = u.reanchors - r0;
        }
        let restarted = funnel_restarted(&mut marks, &f);
        if f.usvs.iter().any(|u| u.error_m >= usv_tol) || !uav_inside(&f) || restarted {
            s.violations += 1;
        }
    }
    let n = s.frames.max(1) as f64;
    s.usv_rms = sq.iter().map(|x| (x / n).sqrt()).collect();
    s
}

/// Whether the UAV's funnel clipped or re-anchored since the last frame seen (`marks`):
/// after a re-anchor the funnel starts again from the error, so "inside" alone would hold.
fn funnel_restarted(marks: &mut Option<(u64, u64)>, f: &Telemetry) -> bool {
    let Some(u) = &f.uav else {
        return false;
    };
    let now = (u.clips, u.reanchors);
    let changed = marks.is_some_and(|m| m != now);
    *marks = Some(now);
    changed
}

fn uav_inside(f: &Telemetry) -> bool {
    match &f.uav {
        Some(u) => (0..3).all(|k| u.funnel[k] > 0.0 && u.error[k].abs() < u.funnel[k]),
        None => true,
    }
}

/// Follows the telemetry until the formation is held for `hold_for`, or `timeout`. Returns
/// the figures, or the last frame's when it never held.
pub async fn wait_held(
    handle: &BridgeHandle,
    usv_tol: f64,
    hold_for: Duration,
    timeout: Duration,
) -> Result<Held, Held> {
    let mut rx = handle.telemetry.subscribe();
    let deadline = tokio::time::Instant::now() + timeout;
    let mut since: Option<f64> = None;
    let mut best = Held::default();
    let mut max_err: f64 = 0.0;
    let mut marks = None;
    loop {
        let Some(f) = next_frame(&mut rx, deadline).await else {
            return Err(best);
        };
        if f.state != MissionState::Running || f.usvs.is_empty() {
            continue;
        }
        let errs: Vec<f64> = f.usvs.iter().map(|u| u.error_m).collect();
        let restarted = funnel_restarted(&mut marks, &f);
        let ok = errs.iter().all(|e| *e < usv_tol) && uav_inside(&f) && !restarted;
        best.usv_errors = errs.clone();
        best.t_s = f.t_s;
        if let Some(u) = &f.uav {
            best.uav_error = u.error;
            best.uav_funnel = u.funnel;
        }
        if ok {
            let s = *since.get_or_insert(f.t_s);
            max_err = max_err.max(errs.iter().cloned().fold(0.0, f64::max));
            if f.t_s - s >= hold_for.as_secs_f64() {
                best.since_s = s;
                best.max_usv_error_while_held = max_err;
                return Ok(best);
            }
        } else {
            since = None;
            max_err = 0.0;
        }
    }
}

/// A TCP proxy in front of `target` whose link can be cut (every connection closed, new ones
/// refused) and restored, muted one way (the vehicle's bytes dropped, the bridge's still
/// delivered), or silenced (every byte dropped both ways, the connection kept: a radio link
/// gone quiet).
pub struct Proxy {
    pub port: u16,
    enabled: watch::Sender<bool>,
    muted: watch::Sender<bool>,
    silent: watch::Sender<bool>,
    task: JoinHandle<()>,
}

impl Proxy {
    pub async fn start(target: u16) -> std::io::Result<Self> {
        let listener = TcpListener::bind("127.0.0.1:0").await?;
        let port = listener.local_addr()?.port();
        let (enabled, rx) = watch::channel(true);
        let (muted, mute_rx) = watch::channel(false);
        let (silent, silent_rx) = watch::channel(false);
        let task = tokio::spawn(async move {
            loop {
                let Ok((client, _)) = listener.accept().await else {
                    continue;
                };
                if !*rx.borrow() {
                    drop(client);
                    continue;
                }
                let Ok(upstream) = TcpStream::connect(("127.0.0.1", target)).await else {
                    continue;
                };
                let mut cut = rx.clone();
                let mute = mute_rx.clone();
                let (quiet_up, quiet_down) = (silent_rx.clone(), silent_rx.clone());
                tokio::spawn(async move {
                    let (mut cr, mut cw) = client.into_split();
                    let (mut ur, mut uw) = upstream.into_split();
                    let a = async {
                        let mut buf = vec![0u8; 8192];
                        while let Ok(n) = cr.read(&mut buf).await {
                            if n == 0 {
                                break;
                            }
                            if *quiet_up.borrow() {
                                continue;
                            }
                            if uw.write_all(&buf[..n]).await.is_err() {
                                break;
                            }
                        }
                    };
                    let b = async {
                        let mut buf = vec![0u8; 8192];
                        while let Ok(n) = ur.read(&mut buf).await {
                            if n == 0 {
                                break;
                            }
                            if *mute.borrow() || *quiet_down.borrow() {
                                continue;
                            }
                            if cw.write_all(&buf[..n]).await.is_err() {
                                break;
                            }
                        }
                    };
                    tokio::select! {
                        _ = a => {}
                        _ = b => {}
                        _ = cut.wait_for(|on| !*on) => {}
                    }
                });
            }
        });
        Ok(Self {
            port,
            enabled,
            muted,
            silent,
            task,
        })
    }

    /// Closes every connection and refuses new ones.
    pub fn cut(&self) {
        let _ = self.enabled.send(false);
    }

    /// Accepts connections again.
    pub fn restore(&self) {
        let _ = self.enabled.send(true);
    }

    /// Drops (`true`) or passes again (`false`) what the vehicle sends; the connection and
    /// the other direction stay up.
    pub fn mute_vehicle(&self, muted: bool) {
        let _ = self.muted.send(muted);
    }

    /// Drops (`true`) or passes again (`false`) every byte both ways; the connection stays
    /// up, as a radio link that goes quiet and comes back.
    pub fn silence(&self, silent: bool) {
        let _ = self.silent.send(silent);
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.task.abort();
    }
}

pub mod fake;
