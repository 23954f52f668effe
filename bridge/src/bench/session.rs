//! One measured mission: the service started with the probe, the mission started once every
//! vehicle has a position and a yaw, then the probe's observations collected for a while.
//! Every wait is bounded.

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::mpsc;
use tokio::time::Instant;

use super::probe::{self, Observation, Probe, Probed};
use crate::config::Config;
use crate::model::{MissionState, Request, Status};
use crate::service::{self, Plant, Running};

/// Why a measured mission did not run.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("service: {0}")]
    Start(#[from] service::StartError),
    #[error("{what} within {secs} s (state {state:?}, {reason})")]
    Timeout {
        what: &'static str,
        secs: u64,
        state: MissionState,
        reason: String,
    },
    #[error("start refused: {0}")]
    Refused(String),
}

/// A running, probed mission.
pub struct Session {
    pub running: Running,
    probe: Arc<Probe>,
    observations: mpsc::UnboundedReceiver<Observation>,
}

/// How long the vehicles may take to report positions, and then to be prepared.
const READY_WAIT: Duration = Duration::from_secs(30);
const RUNNING_WAIT: Duration = Duration::from_secs(60);
/// After the observed span, how long the last ticks' writes are still waited for.
const WRITES_AFTER: Duration = Duration::from_millis(100);

async fn wait_status(
    running: &Running,
    wait: Duration,
    what: &'static str,
    pred: impl Fn(&Status) -> bool,
) -> Result<(), SessionError> {
    let mut rx = running.handle.status.clone();
    let deadline = Instant::now() + wait;
    loop {
        if pred(&rx.borrow_and_update()) {
            return Ok(());
        }
        if !matches!(
            tokio::time::timeout_at(deadline, rx.changed()).await,
            Ok(Ok(()))
        ) {
            let s = rx.borrow();
            return Err(SessionError::Timeout {
                what,
                secs: wait.as_secs(),
                state: s.state,
                reason: s.reason.clone().unwrap_or_default(),
            });
        }
    }
}

impl Session {
    /// Starts the service on `cfg` (with `plant`, or the one `cfg` configures) and the
    /// mission, and waits until it runs.
    pub async fn start(cfg: Config, plant: Option<Plant>) -> Result<Self, SessionError> {
        let Probed {
            running,
            probe,
            observations,
        } = probe::start(cfg, plant).await?;
        wait_status(
            &running,
            READY_WAIT,
            "no position from every vehicle",
            |s| {
                !s.vehicles.is_empty()
                    && s.vehicles
                        .iter()
                        .all(|v| v.position_ned.is_some() && v.yaw.is_some())
            },
        )
        .await?;
        running
            .handle
            .request(Request::Start)
            .await
            .map_err(|e| SessionError::Refused(e.to_string()))?;
        wait_status(&running, RUNNING_WAIT, "not running", |s| {
            s.state == MissionState::Running
        })
        .await?;
        Ok(Self {
            running,
            probe,
            observations,
        })
    }

    /// The observations of the next `span` (those before are dropped), and the writes of
    /// its last ticks for [`WRITES_AFTER`] more.
    pub async fn observe(&mut self, span: Duration) -> Vec<Observation> {
        while self.observations.try_recv().is_ok() {}
        let deadline = Instant::now() + span;
        let mut out = Vec::new();
        while let Ok(Some(o)) = tokio::time::timeout_at(deadline, self.observations.recv()).await {
            out.push(o);
        }
        let deadline = Instant::now() + WRITES_AFTER;
        while let Ok(Some(o)) = tokio::time::timeout_at(deadline, self.observations.recv()).await {
            if matches!(o, Observation::Written { .. }) {
                out.push(o);
            }
        }
        out
    }

    /// Whether the mission is still running.
    pub fn is_running(&self) -> bool {
        self.running.handle.status.borrow().state == MissionState::Running
    }

    /// Frames the registry ingested so far.
    pub fn ingested(&self) -> u64 {
        self.probe.ingested()
    }
}
