//! The service: starts the links (and the built-in plant when configured), runs the mission
//! task and returns the [`BridgeHandle`] clients use.
//!
//! One task (the mission task, [`core`]) owns the registry, the mission state machine, the
//! controller and the recorders, and `select!`s over link events, client requests, the
//! control tick, the GCS heartbeat and a 10 Hz housekeeping tick (failsafe, preparation
//! steps, stream requests, status). Nothing is shared by locks; a tick always sees one
//! consistent registry. Every time is `tokio::time`.
//!
//! * [`core`]: the task's state, link events, pass-through, stream requests, status.
//! * [`control`]: the fixed-rate control step and the actuation adapters' dispatch.
//! * [`requests`]: the client requests and the mission transitions.

mod control;
mod core;
mod requests;

pub use control::build_formation;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use sitl_plant::autopilot::{spawn_plant, PlantHandle};
use tokio::sync::{broadcast, mpsc, watch};
use tokio::task::JoinHandle;

use crate::config::{Config, VehicleConfig};
use crate::handle::{BridgeHandle, MissionState, VehicleKind};
use crate::link::Endpoint;
use crate::recorder::Counts;

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error("configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("built-in plant: {0}")]
    Plant(#[from] sitl_plant::autopilot::PlantError),
    #[error("controller: {0}")]
    Controller(String),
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

/// A running service.
pub struct Running {
    pub handle: BridgeHandle,
    /// The built-in plant, when the service started it (or was given it).
    pub plant: Option<Arc<PlantHandle>>,
    /// The vehicles as configured (filled in from the plant in the embedded default).
    pub vehicles: Vec<VehicleConfig>,
    pub tlog: Option<PathBuf>,
    /// The controller's CSV, when recording.
    pub csv: Option<PathBuf>,
    shutdown: watch::Sender<bool>,
    task: JoinHandle<Summary>,
}

impl Running {
    /// The safe stop of a shutdown: the mission's stop (every armed vehicle to its safe
    /// state, `[stop]`), then waits until no step is pending, at most `wait`. Returns
    /// whether every vehicle got there in time.
    pub async fn stop_vehicles(&self, wait: std::time::Duration) -> bool {
        let h = &self.handle;
        let armed = |s: &crate::handle::Status| s.vehicles.iter().any(|v| v.armed);
        let active = {
            let s = h.status.borrow();
            !matches!(s.state, MissionState::Idle | MissionState::Stopped) || armed(&s)
        };
        if !active {
            return true;
        }
        tracing::info!("stopping the vehicles before exit");
        if let Err(e) = h.request(crate::handle::Request::Stop).await {
            tracing::warn!(error = %e, "stop refused");
            return false;
        }
        let mut status = h.status.clone();
        let done = tokio::time::timeout(wait, async {
            loop {
                {
                    let s = status.borrow_and_update();
                    if s.pending.is_empty() {
                        return;
                    }
                }
                if status.changed().await.is_err() {
                    return;
                }
            }
        })
        .await
        .is_ok();
        let s = h.status.borrow();
        if done {
            tracing::info!("vehicles stopped");
        } else {
            tracing::warn!(pending = ?s.pending, "vehicles not stopped in time");
        }
        done
    }

    /// Stops the mission task and the links, flushes the recorders.
    pub async fn shutdown(self) -> Summary {
        let _ = self.shutdown.send(true);
        let summary = self.task.await.unwrap_or_default();
        if let Some(plant) = self.plant {
            if let Ok(p) = Arc::try_unwrap(plant) {
                p.shutdown().await;
            }
        }
        summary
    }
}

/// The vehicles of a plant: boats `sysid_base + i` on the instance ports, the copter last.
pub fn plant_vehicles(
    cfg: &sitl_plant::autopilot::PlantConfig,
    ports: &[u16],
) -> Vec<VehicleConfig> {
    ports
        .iter()
        .enumerate()
        .map(|(i, port)| VehicleConfig {
            sysid: cfg.sysid_base.saturating_add(i as u8),
            kind: if i < cfg.usvs {
                VehicleKind::Usv
            } else {
                VehicleKind::Uav
            },
            endpoint: Endpoint::TcpOut {
                host: "127.0.0.1".into(),
                port: *port,
            },
        })
        .collect()
}

/// Starts the service; with `config.plant` set (and no `plant` given) the built-in plant is
/// spawned in-process first and, if no vehicles are configured, the service connects to
/// every instance over TCP on 127.0.0.1.
pub async fn start(
    mut config: Config,
    plant: Option<Arc<PlantHandle>>,
) -> Result<Running, StartError> {
    let plant = match (plant, config.plant.clone()) {
        (Some(p), _) => Some(p),
        (None, Some(pc)) => {
            let handle = spawn_plant(pc.clone()).await?;
            if config.vehicles.is_empty() {
                config.vehicles = plant_vehicles(&pc, handle.tcp_ports());
            }
            Some(Arc::new(handle))
        }
        (None, None) => None,
    };
    config.validate()?;
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    let (req_tx, req_rx) = mpsc::channel(64);
    let (telemetry_tx, _) = broadcast::channel(256);
    let core = core::Core::new(
        config.clone(),
        plant.clone(),
        shutdown_rx,
        telemetry_tx.clone(),
    )?;
    let handle = BridgeHandle {
        requests: req_tx,
        status: core.status_rx(),
        mission: core.mission_rx(),
        formation: core.formation_rx(),
        faults: core.faults_rx(),
        telemetry: telemetry_tx,
    };
    let tlog = core.tlog_path();
    let csv = core.csv_path.clone();
    let task = tokio::spawn(core.run(req_rx));
    Ok(Running {
        handle,
        plant,
        vehicles: config.vehicles,
        tlog,
        csv,
        shutdown: shutdown_tx,
        task,
    })
}

/// Serves the HTTP API for `handle`; returns the bound address and
/// the dashboard URL (with the token).
pub async fn serve_api(
    handle: BridgeHandle,
    mut api: crate::api::ApiConfig,
) -> std::io::Result<(SocketAddr, String, JoinHandle<std::io::Result<()>>)> {
    let source = api.resolve_token();
    tracing::info!(?source, "API token");
    let (addr, task) = crate::api::serve(handle, api.clone()).await?;
    Ok((addr, api.dashboard_url(addr), task))
}
