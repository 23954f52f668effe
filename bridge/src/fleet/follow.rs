//! The fleet server on the router: one Zenoh client session that follows every formation's
//! liveliness token, status, fault report, alarms and telemetry (`uavusv/*/...`) into the
//! [`Fleet`] view, passes each telemetry update on to the browsers that follow that formation
//! ([`Follower::telemetry`]), and sends the signed commands ([`Follower::command`]).
//!
//! Zenoh calls the subscribers' callbacks on its own threads: they only parse and hand the
//! sample over (`try_send`: a full queue drops and counts it, it never blocks Zenoh's
//! receiving thread). The session waits for the router however long it takes, so the server
//! answers at once and says the router is unreachable until it is there.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;
use zenoh::sample::{Sample, SampleKind};

use super::view::Fleet;
use crate::broker::{auth, keys};
use crate::model::{AlarmEvent, FaultReport, Status, Telemetry};

/// Updates waiting for the view at most; one more is dropped and counted.
const QUEUE: usize = 8192;
/// How long a command waits for its bridge's answer.
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(5);

/// One formation's telemetry update, as JSON: (formation, update).
pub type TelemetryFrame = (Arc<str>, Arc<str>);

enum Update {
    Alive(String, bool),
    Status(String, Status),
    Faults(String, FaultReport),
    Alarm(String, AlarmEvent),
    Telemetry(String, Arc<str>),
}

/// A bridge's answer to a command: its HTTP status and JSON body.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandAnswer {
    pub status: u16,
    pub body: Vec<u8>,
}

/// The session, the view and the telemetry fan-out.
pub struct Follower {
    pub fleet: Arc<Mutex<Fleet>>,
    pub telemetry: broadcast::Sender<TelemetryFrame>,
    session: watch::Receiver<Option<zenoh::Session>>,
    /// Updates dropped because the view fell behind.
    pub dropped: Arc<AtomicU64>,
}

fn parse(sample: &Sample) -> Option<Update> {
    let key = sample.key_expr().as_str();
    let (name, what) = keys::split(key)?;
    let name = name.to_string();
    if what == "alive" {
        return Some(Update::Alive(name, sample.kind() == SampleKind::Put));
    }
    let bytes = sample.payload().to_bytes();
    fn json<T: serde::de::DeserializeOwned>(b: &[u8]) -> Option<T> {
        serde_json::from_slice(b).ok()
    }
    match what {
        "status" => json(&bytes).map(|s| Update::Status(name, s)),
        "faults" => json(&bytes).map(|f| Update::Faults(name, f)),
        "alarms" => json(&bytes).map(|a| Update::Alarm(name, a)),
        "telemetry" => {
            let text = std::str::from_utf8(&bytes).ok()?;
            Some(Update::Telemetry(name, Arc::from(text)))
        }
        _ => None,
    }
}

impl Follower {
    /// Starts following the routers at `connect` (announcing `lease`).
    pub fn start(
        connect: &[String],
        lease: Duration,
    ) -> Result<Self, crate::broker::SessionConfigError> {
        let cfg = crate::broker::client_config(connect, lease)?;
        let fleet = Arc::new(Mutex::new(Fleet::default()));
        let (telemetry, _) = broadcast::channel(1024);
        let (session_tx, session) = watch::channel(None);
        let dropped = Arc::new(AtomicU64::new(0));
        let (tx, rx) = mpsc::channel(QUEUE);
        tokio::spawn(apply(rx, fleet.clone(), telemetry.clone()));
        tokio::spawn(run(cfg, tx, session_tx, fleet.clone(), dropped.clone()));
        Ok(Self {
            fleet,
            telemetry,
            session,
            dropped,
        })
    }

    /// Sends `command` with `body` to `formation`, signed with `key`; its bridge's answer, or
    /// none when no bridge answered within [`COMMAND_TIMEOUT`] (none is there, or the router
    /// is not).
    pub async fn command(
        &self,
        formation: &str,
        command: &str,
        body: &[u8],
        key: &[u8],
    ) -> Option<CommandAnswer> {
        let session = self.session.borrow().clone()?;
        let attachment = auth::sign(
            key,
            formation,
            command,
            body,
            auth::unix_ms(),
            &auth::nonce(),
        );
        let replies = session
            .get(keys::command(formation, command))
            .payload(body.to_vec())
            .attachment(attachment)
            .timeout(COMMAND_TIMEOUT)
            .await
            .ok()?;
        let reply = replies.recv_async().await.ok()?;
        Some(match reply.result() {
            Ok(sample) => CommandAnswer {
                status: 200,
                body: sample.payload().to_bytes().into_owned(),
            },
            Err(err) => CommandAnswer {
                status: keys::status_of(&err.encoding().to_string()).unwrap_or(502),
                body: err.payload().to_bytes().into_owned(),
            },
        })
    }
}

/// Applies the updates to the view; telemetry also goes to the browsers.
async fn apply(
    mut rx: mpsc::Receiver<Update>,
    fleet: Arc<Mutex<Fleet>>,
    telemetry: broadcast::Sender<TelemetryFrame>,
) {
    while let Some(u) = rx.recv().await {
        let now = Instant::now();
        let Ok(mut f) = fleet.lock() else { return };
        match u {
            Update::Alive(n, alive) => f.liveliness(&n, alive),
            Update::Status(n, s) => f.status(&n, s, now),
            Update::Faults(n, r) => f.faults(&n, r),
            Update::Alarm(n, e) => f.alarm(&n, &e),
            Update::Telemetry(n, text) => {
                if let Ok(t) = serde_json::from_str::<Telemetry>(&text) {
                    f.telemetry(&n, &t, now);
                }
                drop(f);
                let _ = telemetry.send((Arc::from(n.as_str()), text));
            }
        }
    }
}

/// Opens the session, declares the subscribers, then watches the router's presence.
async fn run(
    cfg: zenoh::Config,
    tx: mpsc::Sender<Update>,
    session_tx: watch::Sender<Option<zenoh::Session>>,
    fleet: Arc<Mutex<Fleet>>,
    dropped: Arc<AtomicU64>,
) {
    let session = match zenoh::open(cfg).await {
        Ok(s) => s,
        Err(e) => {
            tracing::error!(error = %e, "fleet: cannot open the session");
            return;
        }
    };
    let hand_over = |tx: mpsc::Sender<Update>, dropped: Arc<AtomicU64>| {
        move |s: Sample| {
            if let Some(u) = parse(&s) {
                if tx.try_send(u).is_err() {
                    dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    };
    let mut keep = Vec::new();
    for what in ["status", "faults", "alarms", "telemetry"] {
        let key = format!("{}/*/{what}", keys::ROOT);
        match session
            .declare_subscriber(key)
            .callback(hand_over(tx.clone(), dropped.clone()))
            .await
        {
            Ok(s) => keep.push(s),
            Err(e) => tracing::error!(error = %e, what, "fleet: cannot subscribe"),
        }
    }
    let alive = session
        .liveliness()
        .declare_subscriber(format!("{}/*/alive", keys::ROOT))
        .history(true)
        .callback(hand_over(tx.clone(), dropped.clone()))
        .await;
    if let Err(e) = &alive {
        tracing::error!(error = %e, "fleet: cannot follow the liveliness tokens");
    }
    tracing::info!("fleet: on the router");
    session_tx.send_replace(Some(session.clone()));
    let mut tick = tokio::time::interval(Duration::from_millis(250));
    loop {
        tick.tick().await;
        let up = session.info().routers_zid().await.next().is_some();
        if let Ok(mut f) = fleet.lock() {
            if f.router_connected != up {
                tracing::info!(connected = up, "fleet: router");
            }
            f.router_connected = up;
        }
        if tx.is_closed() {
            break;
        }
    }
    drop(keep);
    drop(alive);
}
