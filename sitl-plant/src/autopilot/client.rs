//! # Driving a running plant from other tasks
//!
//! Layout: [`PlantError`] (what can go wrong starting or driving the plant), [`Control`] (the
//! requests the simulation task serves between physics steps) and [`PlantClient`], the
//! cloneable handle that sends them: lock-step advance, inspection, faults and disturbances.
//! The server owns the receiving end; the control socket and in-process users hold clients.

use std::net::SocketAddr;
use std::sync::Arc;

use tokio::sync::{mpsc, oneshot};

use crate::environment::{Environment, EnvironmentConfig};
use crate::uav::UavFaults;
use crate::usv::UsvFaults;

use super::config::ConfigError;
use super::impair::{BadChange, LinkChange, LinkControl, LinkState, LinkTarget};
use super::plant::{Plant, VehicleStatus};

/// Errors starting or driving the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("cannot bind {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("the plant has stopped")]
    Stopped,
    #[error("advance is only available in lock-step mode")]
    NotLockstep,
    #[error("{0}")]
    NoSuchVehicle(String),
    #[error("link change refused: {0}")]
    Link(#[from] BadChange),
}

pub(crate) type PlantFn = Box<dyn FnOnce(&mut Plant) + Send>;

/// A request to the simulation task.
pub(crate) enum Control {
    Advance {
        steps: u64,
        reply: oneshot::Sender<f64>,
    },
    With {
        f: PlantFn,
        reply: oneshot::Sender<()>,
    },
}

/// A cloneable way to drive a running plant (advance, inspect, inject faults) from any task.
#[derive(Clone)]
pub struct PlantClient {
    control: mpsc::Sender<Control>,
    lockstep: bool,
    links: Arc<LinkControl>,
}

impl PlantClient {
    /// A client sending to the simulation task on `control`, changing the links in `links`.
    pub(crate) fn new(
        control: mpsc::Sender<Control>,
        lockstep: bool,
        links: Arc<LinkControl>,
    ) -> Self {
        Self {
            control,
            lockstep,
            links,
        }
    }
}

impl PlantClient {
    /// Whether the plant runs in lock-step.
    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// Lock-step only: runs `steps` physics steps now; returns the simulated time after.
    pub async fn advance(&self, steps: u64) -> Result<f64, PlantError> {
        if !self.lockstep {
            return Err(PlantError::NotLockstep);
        }
        let (reply, rx) = oneshot::channel();
        self.control
            .send(Control::Advance { steps, reply })
            .await
            .map_err(|_| PlantError::Stopped)?;
        rx.await.map_err(|_| PlantError::Stopped)
    }

    /// Runs `f` on the plant inside the simulation task (between steps) and returns its
    /// result: inject faults, change disturbances, read state.
    pub async fn with_plant<R: Send + 'static>(
        &self,
        f: impl FnOnce(&mut Plant) -> R + Send + 'static,
    ) -> Result<R, PlantError> {
        let (tx, rx) = oneshot::channel();
        let (reply, done) = oneshot::channel();
        let f: PlantFn = Box::new(move |plant: &mut Plant| {
            let _ = tx.send(f(plant));
        });
        self.control
            .send(Control::With { f, reply })
            .await
            .map_err(|_| PlantError::Stopped)?;
        done.await.map_err(|_| PlantError::Stopped)?;
        rx.await.map_err(|_| PlantError::Stopped)
    }

    /// Every instance's status.
    pub async fn status(&self) -> Result<Vec<VehicleStatus>, PlantError> {
        self.with_plant(|p| (0..p.vehicle_count()).filter_map(|v| p.status(v)).collect())
            .await
    }

    /// Simulated time (s).
    pub async fn time(&self) -> Result<f64, PlantError> {
        self.with_plant(|p| p.time()).await
    }

    /// Replaces the copter's faults (onsets are in simulated time).
    pub async fn set_uav_faults(&self, faults: UavFaults) -> Result<(), PlantError> {
        self.with_plant(move |p| match p.world.uav.as_mut() {
            Some(uav) => {
                uav.faults = faults;
                Ok(())
            }
            None => Err(PlantError::NoSuchVehicle("the plant has no UAV".into())),
        })
        .await?
    }

    /// Replaces boat `index`'s faults (onsets are in simulated time).
    pub async fn set_usv_faults(&self, index: usize, faults: UsvFaults) -> Result<(), PlantError> {
        self.with_plant(move |p| {
            let count = p.world.usvs.len();
            match p.world.usvs.get_mut(index) {
                Some(usv) => {
                    usv.faults = faults;
                    Ok(())
                }
                None => Err(PlantError::NoSuchVehicle(format!(
                    "no USV {index} (there are {count})"
                ))),
            }
        })
        .await?
    }

    /// Changes the links of `target` from now on (checked: probabilities in [0, 1], delays and
    /// the cut bounded; a refused change changes nothing).
    pub fn set_link(&self, target: LinkTarget, change: &LinkChange) -> Result<(), PlantError> {
        Ok(self
            .links
            .apply(target, change, tokio::time::Instant::now())?)
    }

    /// Instance `vehicle`'s link now.
    pub fn link(&self, vehicle: usize) -> Option<LinkState> {
        self.links.state(vehicle)
    }

    /// Replaces the disturbances (current, USV force disturbance, waves, wind); missing wave
    /// phases are drawn from the plant's seed, so the same call gives the same phases.
    pub async fn set_environment(&self, env: EnvironmentConfig) -> Result<(), PlantError> {
        self.with_plant(move |p| {
            let seed = p.world.env.seed;
            p.world.env = Environment::new(&env, seed);
        })
        .await
    }
}
