//! The built-in plant's face to its clients: `/sim` requests (faults, disturbances, link
//! impairment), checked once against the configured fleet and applied to the plant, never
//! through the mission task (nothing of a `/sim` request is the mission's).
//!
//! A [`SimFront`] sits in the clients' handle (`crate::service::BridgeHandle::sim`) when the
//! service runs the built-in plant, and is absent otherwise (the API answers 404). It checks
//! each request with `crate::validate` against what the configuration fixes (the number of
//! boats, whether there is a copter, the vehicles' system ids), then has its [`Simulator`]
//! apply it in a task of its own, so a client that goes away cannot leave a change half made.
//!
//! * `plant.rs`: the built-in plant as a [`Simulator`] (feature `plant`).

#[cfg(feature = "plant")]
mod plant;

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;

use crate::config::{Limits, VehicleConfig};
use crate::model::{RequestError, SimRequest, VehicleKind};
use crate::validate;

/// The verdict of a request being applied.
pub type Applied<'a> = Pin<Box<dyn Future<Output = Result<(), RequestError>> + Send + 'a>>;

/// What applies a checked `/sim` request: the built-in plant, or a test's stand-in for it.
pub trait Simulator: Send + Sync {
    fn apply(&self, request: SimRequest) -> Applied<'_>;
}

/// What a `/sim` request may target: the configured vehicles (static while the service
/// runs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimFleet {
    /// Boats, in formation order (`usv_efficiency.index` counts them).
    pub usvs: usize,
    /// Whether there is a copter (a UAV fault needs one).
    pub uav: bool,
    /// Every vehicle's system id (`vehicle` of a link change).
    pub sysids: Vec<u8>,
}

impl SimFleet {
    /// The fleet of the configured `vehicles`.
    pub fn of(vehicles: &[VehicleConfig]) -> Self {
        Self {
            usvs: vehicles
                .iter()
                .filter(|v| v.kind == VehicleKind::Usv)
                .count(),
            uav: vehicles.iter().any(|v| v.kind == VehicleKind::Uav),
            sysids: vehicles.iter().map(|v| v.sysid).collect(),
        }
    }
}

/// The checks and the simulator of `/sim` requests. Cheap to clone.
#[derive(Clone)]
pub struct SimFront {
    fleet: Arc<SimFleet>,
    limits: Arc<Limits>,
    simulator: Arc<dyn Simulator>,
}

impl std::fmt::Debug for SimFront {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimFront")
            .field("fleet", &self.fleet)
            .finish_non_exhaustive()
    }
}

impl SimFront {
    /// Requests for `simulator`, checked against `fleet` and `limits` (`[api.limits]`).
    pub fn new(fleet: SimFleet, limits: Limits, simulator: Arc<dyn Simulator>) -> Self {
        Self {
            fleet: Arc::new(fleet),
            limits: Arc::new(limits),
            simulator,
        }
    }

    /// Checks `request` (bad values or targets -> `Invalid` naming the field, nothing
    /// changes), then applies it in a task of its own and returns its verdict.
    pub async fn request(&self, request: SimRequest) -> Result<(), RequestError> {
        tracing::info!(?request, "sim request");
        self.check(&request)?;
        let simulator = self.simulator.clone();
        tokio::spawn(async move { simulator.apply(request).await })
            .await
            .unwrap_or(Err(RequestError::Unavailable))
    }

    /// The one check of a `/sim` request.
    fn check(&self, request: &SimRequest) -> Result<(), RequestError> {
        let (fleet, limits) = (&*self.fleet, &*self.limits);
        match request {
            SimRequest::Faults(f) => validate::sim_faults(f, fleet.usvs, fleet.uav, limits)?,
            SimRequest::Disturbances(d) => validate::sim_disturbances(d, limits)?,
            SimRequest::Link(l) => validate::sim_link(l, &fleet.sysids, limits)?,
        }
        Ok(())
    }
}
