//! The clients' handle on a running service (the HTTP/WebSocket API, the tests).
//!
//! Mutating requests go to the mission task as [`Request`] messages with a reply channel
//! (never by sharing a lock with the control loop); state comes back as snapshots on `watch`
//! channels and as a `broadcast` telemetry stream, which a slow client can only lag behind,
//! never block. Requests to the built-in plant ([`SimRequest`]) go to its [`SimFront`], not
//! to the mission task.

use std::sync::Arc;

use tokio::sync::{broadcast, mpsc, oneshot, watch};

use crate::metrics::ServiceMetrics;
use crate::model::{
    FaultReport, FormationDef, MissionDef, Request, RequestError, SimRequest, Status, Telemetry,
};
use crate::sim::SimFront;

/// A request with its reply channel.
pub type Call = (Request, oneshot::Sender<Result<(), RequestError>>);

/// The clients' handle on a running service. Cheap to clone.
#[derive(Clone)]
pub struct BridgeHandle {
    pub requests: mpsc::Sender<Call>,
    pub status: watch::Receiver<Arc<Status>>,
    pub mission: watch::Receiver<Arc<MissionDef>>,
    pub formation: watch::Receiver<Arc<FormationDef>>,
    pub faults: watch::Receiver<Arc<FaultReport>>,
    pub telemetry: broadcast::Sender<Arc<Telemetry>>,
    /// The built-in plant's `/sim` requests; none when the service runs without it.
    pub sim: Option<SimFront>,
    /// What the service counts (`GET /api/v1/metrics`; the broker adds its own counts).
    pub metrics: Arc<ServiceMetrics>,
    /// The Unix time (us) of service time 0: a status's or telemetry's `t_s` happened at
    /// this plus `t_s` (the broker stamps its telemetry so).
    pub unix_start_us: u64,
}

impl BridgeHandle {
    /// Sends `request` to the mission task and waits for its verdict.
    pub async fn request(&self, request: Request) -> Result<(), RequestError> {
        let (tx, rx) = oneshot::channel();
        self.requests
            .send((request, tx))
            .await
            .map_err(|_| RequestError::Unavailable)?;
        rx.await.map_err(|_| RequestError::Unavailable)?
    }

    /// Sends `request` to the built-in plant and waits for its verdict (`NotSimulated`
    /// without the plant).
    pub async fn sim_request(&self, request: SimRequest) -> Result<(), RequestError> {
        match &self.sim {
            Some(front) => front.request(request).await,
            None => Err(RequestError::NotSimulated),
        }
    }
}
