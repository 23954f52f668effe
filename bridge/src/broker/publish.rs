//! The publications: a collector task follows the service's published state (the status and
//! fault report `watch` channels, the telemetry `broadcast`), makes each publication's JSON
//! and hands it to the sender over a bounded queue ([`Outgoing`]); a full queue drops it and
//! counts. The sender puts them on the router. Neither is the mission task, which only ever
//! replaces a `watch` value or does a non-blocking `broadcast::send`: nothing there waits on
//! the broker.
//!
//! When: the status at 1 Hz and at once on every change of the mission's state; each
//! vehicle with every new status, at most [`VEHICLE_HZ`]; the fault report at 1 Hz; an alarm
//! event for each alarm the fault report raises or clears, as it is seen; each telemetry
//! update as the service makes it (the mission's `telemetry_rate_hz`), its attachment
//! `seq=<n>;t_us=<us>`: a sequence number (a gap is an update lost) and the Unix time of the
//! control tick that made it (a subscriber's latency from the tick).

use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{Duration, Instant, MissedTickBehavior};
use zenoh::bytes::Encoding;

use super::keys;
use crate::metrics::ServiceMetrics;
use crate::model::{alarm_changes, Alarm, MissionState};
use crate::service::BridgeHandle;

/// The most vehicle publications per second, per vehicle.
pub const VEHICLE_HZ: f64 = 10.0;

/// One publication, its JSON made.
#[derive(Debug)]
pub enum Outgoing {
    Status(Vec<u8>),
    /// With its attachment: `seq=<n>;t_us=<Unix time of the control tick, us>`.
    Telemetry(Vec<u8>, String),
    Faults(Vec<u8>),
    Alarm(Vec<u8>),
    Vehicle(u8, Vec<u8>),
}

/// The collector's side of the queue: drops and counts when full.
struct Queue {
    tx: mpsc::Sender<Outgoing>,
    metrics: Arc<ServiceMetrics>,
}

impl Queue {
    /// False once the sender is gone.
    fn push(&self, o: Outgoing) -> bool {
        match self.tx.try_send(o) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.metrics
                    .broker
                    .dropped_full
                    .fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        }
    }

    fn json<T: serde::Serialize>(&self, v: &T, make: impl FnOnce(Vec<u8>) -> Outgoing) -> bool {
        match serde_json::to_vec(v) {
            Ok(bytes) => self.push(make(bytes)),
            Err(e) => {
                tracing::warn!(error = %e, "broker: cannot encode a publication");
                true
            }
        }
    }
}

/// Follows `handle` until it closes or `shutdown`, into `tx`.
pub async fn collect(
    handle: BridgeHandle,
    tx: mpsc::Sender<Outgoing>,
    mut shutdown: watch::Receiver<bool>,
) {
    let q = Queue {
        tx,
        metrics: handle.metrics.clone(),
    };
    let mut status = handle.status.clone();
    let mut faults = handle.faults.clone();
    let mut telemetry = handle.telemetry.subscribe();
    let mut second = tokio::time::interval(Duration::from_secs(1));
    second.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut last_state: Option<MissionState> = None;
    let mut alarms: Vec<Alarm> = faults.borrow().alarms.clone();
    let vehicle_period = Duration::from_secs_f64(1.0 / VEHICLE_HZ);
    let mut telemetry_seq: u64 = 0;
    let mut vehicle_at: HashMap<u8, Instant> = HashMap::new();
    loop {
        let alive = tokio::select! {
            _ = shutdown.changed() => false,
            _ = second.tick() => {
                let s = status.borrow().clone();
                last_state = Some(s.state);
                let f = faults.borrow().clone();
                q.json(&*s, Outgoing::Status) && q.json(&*f, Outgoing::Faults)
            }
            changed = status.changed() => {
                if changed.is_err() {
                    false
                } else {
                    let s = status.borrow_and_update().clone();
                    let mut ok = true;
                    if last_state != Some(s.state) {
                        last_state = Some(s.state);
                        ok &= q.json(&*s, Outgoing::Status);
                    }
                    let now = Instant::now();
                    for v in &s.vehicles {
                        let due = vehicle_at
                            .get(&v.sysid)
                            .is_none_or(|at| now.duration_since(*at) >= vehicle_period);
                        if due {
                            vehicle_at.insert(v.sysid, now);
                            ok &= q.json(v, |b| Outgoing::Vehicle(v.sysid, b));
                        }
                    }
                    ok
                }
            }
            changed = faults.changed() => {
                if changed.is_err() {
                    false
                } else {
                    let f = faults.borrow_and_update().clone();
                    let t_s = status.borrow().t_s;
                    let mut ok = true;
                    for e in alarm_changes(&alarms, &f.alarms, t_s) {
                        ok &= q.json(&e, Outgoing::Alarm);
                    }
                    alarms = f.alarms.clone();
                    ok
                }
            }
            frame = telemetry.recv() => match frame {
                Ok(t) => {
                    let tick_us = handle.unix_start_us + (t.t_s * 1e6).round() as u64;
                    let att = format!("seq={telemetry_seq};t_us={tick_us}");
                    telemetry_seq += 1;
                    q.json(&*t, |b| Outgoing::Telemetry(b, att))
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    q.metrics.broker.dropped_lagged.fetch_add(n, Ordering::Relaxed);
                    true
                }
                Err(broadcast::error::RecvError::Closed) => false,
            },
        };
        if !alive {
            return;
        }
    }
}

/// The publishers of one formation's fixed keys, and one per vehicle as they appear.
pub struct Publishers {
    formation: String,
    status: zenoh::pubsub::Publisher<'static>,
    telemetry: zenoh::pubsub::Publisher<'static>,
    faults: zenoh::pubsub::Publisher<'static>,
    alarms: zenoh::pubsub::Publisher<'static>,
    vehicles: HashMap<u8, zenoh::pubsub::Publisher<'static>>,
}

async fn declare(
    session: &zenoh::Session,
    key: String,
    schema: &str,
) -> zenoh::Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key)
        .encoding(Encoding::from(keys::json_schema(schema)))
        .await
}

impl Publishers {
    pub async fn declare(session: &zenoh::Session, formation: &str) -> zenoh::Result<Self> {
        let k = |what: &str| keys::key(formation, what);
        Ok(Self {
            formation: formation.to_string(),
            status: declare(session, k("status"), "Status").await?,
            telemetry: declare(session, k("telemetry"), "Telemetry").await?,
            faults: declare(session, k("faults"), "FaultReport").await?,
            alarms: declare(session, k("alarms"), "AlarmEvent").await?,
            vehicles: HashMap::new(),
        })
    }

    /// Puts `o` on the router (lost, without an error, while the router is away).
    pub async fn put(&mut self, session: &zenoh::Session, o: Outgoing) -> zenoh::Result<()> {
        match o {
            Outgoing::Status(b) => self.status.put(b).await,
            Outgoing::Telemetry(b, att) => self.telemetry.put(b).attachment(att).await,
            Outgoing::Faults(b) => self.faults.put(b).await,
            Outgoing::Alarm(b) => self.alarms.put(b).await,
            Outgoing::Vehicle(id, b) => {
                if !self.vehicles.contains_key(&id) {
                    let key = keys::vehicle(&self.formation, id);
                    let p = declare(session, key, "VehicleStatus").await?;
                    self.vehicles.insert(id, p);
                }
                match self.vehicles.get(&id) {
                    Some(p) => p.put(b).await,
                    None => Ok(()),
                }
            }
        }
    }
}
