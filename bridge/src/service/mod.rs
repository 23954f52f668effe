//! The service: starts the links (and the built-in plant when configured), runs the mission
//! task and returns the [`BridgeHandle`] clients use.
//!
//! The mission task owns its parts (`state.rs`) and routes between them (`task.rs`); each
//! part does one job and knows nothing of the task:
//!
//! * `flight.rs`: the mission in force, the one owner of its definition and formation, with
//!   the plan and the control loop made from them.
//! * [`links`]: the links with their per-link state (sequence, MAVLink version heard).
//! * [`publish`]: status, fault report and telemetry to the clients.
//! * [`passthrough`]: the GCS pass-through's policy (what a ground station may change).
//! * [`plant`]: the built-in plant behind the service (feature `plant`).
//! * [`hooks`]: the optional measurement hooks (`bridge bench`, [`start_probed`]).
//! * the control loop (`crate::control`), the mission run (`crate::mission::run`), the stream
//!   negotiation (`crate::streams`), the failsafes (`crate::failsafe`) and the recorder task
//!   (`crate::recorder`), on the one clock and tick schedule (`crate::clock`).
//!
//! What the task does with them: the control tick (`tick.rs`), the 10 Hz and 1 Hz timers
//! (`housekeeping.rs`), and the clients' requests, one command per file (`cmd/`).

mod cmd;
mod flight;
mod handle;
pub mod hooks;
mod housekeeping;
pub mod links;
pub mod passthrough;
pub mod plant;
pub mod publish;
mod state;
mod task;
mod tick;

pub use handle::{BridgeHandle, Call};
pub use plant::Plant;
pub use state::{StartError, Summary};

use std::path::PathBuf;
use std::sync::Arc;

use tokio::sync::{broadcast, mpsc, watch};
use tokio::task::JoinHandle;

use crate::clock::Clock;
use crate::config::Config;
use crate::model::MissionState;
use hooks::Hooks;

/// A running service.
pub struct Running {
    pub handle: BridgeHandle,
    /// The built-in plant, when the service started it (or was given it).
    pub plant: Option<Plant>,
    /// The vehicles as configured (filled in from the plant in the embedded default).
    pub vehicles: Vec<crate::config::VehicleConfig>,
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
        let armed = |s: &crate::model::Status| s.vehicles.iter().any(|v| v.armed);
        let active = {
            let s = h.status.borrow();
            !matches!(s.state, MissionState::Idle | MissionState::Stopped) || armed(&s)
        };
        if !active {
            return true;
        }
        tracing::info!("stopping the vehicles before exit");
        if let Err(e) = h.request(crate::model::Request::Stop).await {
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
        #[cfg(feature = "plant")]
        if let Some(plant) = self.plant {
            if let Ok(p) = Arc::try_unwrap(plant) {
                p.shutdown().await;
            }
        }
        summary
    }
}

/// The vehicles of a plant: boats `sysid_base + i` on the instance ports, the copter last,
/// each with the plant's signing key of its instance (`PlantConfig::signing`).
#[cfg(feature = "plant")]
pub fn plant_vehicles(
    cfg: &sitl_plant::autopilot::PlantConfig,
    ports: &[u16],
) -> Vec<crate::config::VehicleConfig> {
    use crate::model::VehicleKind;
    ports
        .iter()
        .enumerate()
        .map(|(i, port)| crate::config::VehicleConfig {
            sysid: cfg.sysid_base.saturating_add(i as u8),
            kind: if i < cfg.usvs {
                VehicleKind::Usv
            } else {
                VehicleKind::Uav
            },
            endpoint: crate::link::Endpoint::TcpOut {
                host: "127.0.0.1".into(),
                port: *port,
            },
            // The plant's key for this instance, when it signs.
            signing_key: cfg.signing_key(i).cloned(),
            signing_key_file: None,
            signing_link_id: 0,
        })
        .collect()
}

/// The `/sim` requests of `plant`, checked against the configured vehicles and `[api.limits]`.
#[cfg(feature = "plant")]
fn sim_front(config: &Config, plant: Option<&Plant>) -> Option<crate::sim::SimFront> {
    let fleet = crate::sim::SimFleet::of(&config.vehicles);
    let simulator: Arc<dyn crate::sim::Simulator> = plant?.clone();
    Some(crate::sim::SimFront::new(
        fleet,
        config.api.limits.clone(),
        simulator,
    ))
}

/// No built-in plant, no `/sim` requests.
#[cfg(not(feature = "plant"))]
fn sim_front(_: &Config, _: Option<&Plant>) -> Option<crate::sim::SimFront> {
    None
}

/// Starts the service; with `config.plant` set (and no `plant` given) the built-in plant is
/// spawned in-process first and, if no vehicles are configured, the service connects to
/// every instance over TCP on 127.0.0.1.
pub async fn start(config: Config, plant: Option<Plant>) -> Result<Running, StartError> {
    launch(config, plant, None).await
}

/// [`start`] on `clock` (started by the caller), the measurement hooks `hooks` told of the
/// control path (`bridge bench`, whose probe stamps its own observations on the same clock).
pub async fn start_probed(
    config: Config,
    plant: Option<Plant>,
    clock: Clock,
    hooks: Arc<dyn Hooks>,
) -> Result<Running, StartError> {
    launch(config, plant, Some((clock, hooks))).await
}

#[cfg_attr(not(feature = "plant"), allow(unused_mut, clippy::clone_on_copy))]
async fn launch(
    mut config: Config,
    plant: Option<Plant>,
    probed: Option<(Clock, Arc<dyn Hooks>)>,
) -> Result<Running, StartError> {
    #[cfg(feature = "plant")]
    let plant = match (plant, config.plant.clone()) {
        (Some(p), _) => Some(p),
        (None, Some(pc)) => {
            let handle = sitl_plant::autopilot::spawn_plant(pc.clone()).await?;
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
    let (ev_tx, ev_rx) = mpsc::channel(4096);
    let (telemetry_tx, _) = broadcast::channel(256);
    let service = state::MissionTask::new(
        config.clone(),
        plant.is_some(),
        &ev_tx,
        &shutdown_rx,
        telemetry_tx.clone(),
        probed,
    )
    .await?;
    let p = service.publisher();
    let handle = BridgeHandle {
        requests: req_tx,
        status: p.status.subscribe(),
        mission: p.subscribe_mission(),
        formation: p.subscribe_formation(),
        faults: p.faults.subscribe(),
        telemetry: telemetry_tx.clone(),
        sim: sim_front(&config, plant.as_ref()),
        metrics: service.metrics(),
        unix_start_us: service.clock.unix_start_us(),
    };
    crate::metrics::follow_telemetry(service.metrics(), telemetry_tx.subscribe());
    let tlog = service.recording().map(|r| r.tlog.clone());
    let csv = service.recording().map(|r| r.csv.clone());
    drop(ev_tx);
    let task = tokio::spawn(service.run(ev_rx, req_rx, shutdown_rx));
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
