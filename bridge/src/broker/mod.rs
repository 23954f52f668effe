//! The broker (feature `broker`): the bridge on a Zenoh router, as a client, under
//! `uavusv/<formation>/` (the layout: [`keys`]). It publishes what the service already
//! publishes to its own clients, answers signed commands as the HTTP API does, and holds a
//! liveliness token while it runs; `bridge fleet` (`crate::fleet`) is its view of every
//! formation on a router, `bridge router` ([`router`]) a router for a bench or a test.
//!
//! Nothing here runs on the mission task or makes it wait: the broker's tasks read the
//! service's `watch` and `broadcast` channels (`publish.rs`, behind a bounded queue that
//! drops and counts) and send it requests through the handle like any client
//! (`commands.rs`). The router may be down when the bridge starts or go away while it flies:
//! the session waits for it and comes back by itself (`session.rs`), publications in between
//! are lost (counted only before the first connection), the mission flies on.
//!
//! * [`keys`]: the key layout, the encodings, a formation's name from the host's.
//! * [`auth`]: the commands' HMAC, timestamp and nonce, sans-IO.
//! * `session.rs`: the client's and the router's Zenoh configuration.
//! * `publish.rs`: the collector and the publishers.
//! * `commands.rs`: the queryable: authenticate, parse as the API, request, reply.
//! * [`router`]: `bridge router`.

pub mod auth;
mod commands;
pub mod keys;
mod publish;
pub mod router;
mod session;

pub use commands::request_of;
pub use session::{client_config, router_config, SessionConfigError};

use std::sync::atomic::Ordering;
use std::time::Duration;

use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use crate::config::BrokerConfig;
use crate::service::BridgeHandle;

/// Why the broker could not start (the service runs on without it only if the caller says
/// so: `bridge serve` stops with the error).
#[derive(Debug, thiserror::Error)]
pub enum BrokerError {
    #[error("{0}")]
    Config(#[from] SessionConfigError),
    #[error("broker.key_file {path}: {message}")]
    KeyFile { path: String, message: String },
    #[error("no key for the broker's commands: set [broker] key or the API token")]
    NoKey,
}

/// A running broker.
pub struct Broker {
    /// The formation's name, as published.
    pub formation: String,
    shutdown: watch::Sender<bool>,
    task: JoinHandle<()>,
}

/// The formation's name of `cfg`: its own, else the host's (made to fit a key).
pub fn formation_name(cfg: &BrokerConfig) -> String {
    cfg.formation
        .clone()
        .unwrap_or_else(|| keys::name_from_host(&keys::host_name().unwrap_or_default()))
}

/// The commands' key of `cfg`: `key`, the first line of `key_file`, else `api_token`.
pub fn command_key(cfg: &BrokerConfig, api_token: Option<&str>) -> Result<String, BrokerError> {
    if let Some(k) = &cfg.key {
        return Ok(k.trim().to_string());
    }
    if let Some(path) = &cfg.key_file {
        let text = std::fs::read_to_string(path).map_err(|e| BrokerError::KeyFile {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let k = text.lines().next().unwrap_or_default().trim().to_string();
        if k.len() < 16 {
            return Err(BrokerError::KeyFile {
                path: path.display().to_string(),
                message: "the key (its first line) must have at least 16 characters".into(),
            });
        }
        return Ok(k);
    }
    api_token
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(str::to_string)
        .ok_or(BrokerError::NoKey)
}

/// Starts the broker of `handle`'s service: publications, commands signed with `key`, the
/// liveliness token. Returns at once; the session opens when the router is there.
pub fn start(handle: BridgeHandle, cfg: &BrokerConfig, key: &str) -> Result<Broker, BrokerError> {
    let formation = formation_name(cfg);
    let lease = Duration::try_from_secs_f64(cfg.lease_s).unwrap_or(Duration::from_secs(2));
    let zcfg = client_config(&cfg.connect, lease)?;
    let (shutdown, shutdown_rx) = watch::channel(false);
    let (tx, rx) = mpsc::channel(cfg.queue.max(1));
    handle.metrics.broker.enabled.store(true, Ordering::Relaxed);
    tokio::spawn(publish::collect(handle.clone(), tx, shutdown_rx.clone()));
    let verifier = auth::Verifier::new(key.as_bytes(), &formation, cfg.replay_window_s);
    let run = Run {
        handle,
        formation: formation.clone(),
        connect: cfg.connect.clone(),
    };
    let task = tokio::spawn(run.run(zcfg, rx, verifier, shutdown_rx));
    Ok(Broker {
        formation,
        shutdown,
        task,
    })
}

impl Broker {
    /// Withdraws the liveliness token and closes the session (at most 2 s).
    pub async fn shutdown(self) {
        let _ = self.shutdown.send(true);
        let _ = tokio::time::timeout(Duration::from_secs(2), self.task).await;
    }
}

/// The session's task.
struct Run {
    handle: BridgeHandle,
    formation: String,
    connect: Vec<String>,
}

impl Run {
    async fn run(
        self,
        zcfg: zenoh::Config,
        mut rx: mpsc::Receiver<publish::Outgoing>,
        verifier: auth::Verifier,
        mut shutdown: watch::Receiver<bool>,
    ) {
        let counters = &self.handle.metrics.broker;
        tracing::info!(formation = %self.formation, connect = ?self.connect, "broker: joining the router");
        // Until the router is first reached, publications are dropped and counted.
        let open = std::future::IntoFuture::into_future(zenoh::open(zcfg));
        tokio::pin!(open);
        let session = loop {
            tokio::select! {
                s = &mut open => break s,
                Some(_) = rx.recv() => {
                    counters.dropped_unconnected.fetch_add(1, Ordering::Relaxed);
                }
                _ = shutdown.changed() => return,
            }
        };
        let session = match session {
            Ok(s) => s,
            Err(e) => {
                tracing::error!(error = %e, "broker: cannot open the session; no broker");
                return;
            }
        };
        counters.connected.store(true, Ordering::Relaxed);
        tracing::info!(formation = %self.formation, "broker: on the router");
        if let Err(e) = self.serve(&session, &mut rx, verifier, &mut shutdown).await {
            tracing::error!(error = %e, "broker: stopped");
        }
        counters.connected.store(false, Ordering::Relaxed);
        if let Err(e) = session.close().await {
            tracing::debug!(error = %e, "broker: closing the session");
        }
    }

    async fn serve(
        &self,
        session: &zenoh::Session,
        rx: &mut mpsc::Receiver<publish::Outgoing>,
        mut verifier: auth::Verifier,
        shutdown: &mut watch::Receiver<bool>,
    ) -> zenoh::Result<()> {
        let f = &self.formation;
        let token = session
            .liveliness()
            .declare_token(keys::key(f, "alive"))
            .await?;
        let mut publishers = publish::Publishers::declare(session, f).await?;
        let queries = session.declare_queryable(keys::command(f, "*")).await?;
        let (qtx, mut qrx) = mpsc::channel(16);
        // Commands in a task of their own: one waiting on the mission task's verdict does not
        // hold the publications back.
        let handle = self.handle.clone();
        let commands = tokio::spawn(async move {
            while let Some(query) = qrx.recv().await {
                commands::serve(&handle, &mut verifier, query).await;
            }
        });
        let counters = &self.handle.metrics.broker;
        loop {
            tokio::select! {
                _ = shutdown.changed() => break,
                o = rx.recv() => match o {
                    Some(o) => {
                        if let Err(e) = publishers.put(session, o).await {
                            tracing::debug!(error = %e, "broker: put failed");
                        } else {
                            counters.published.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    None => break,
                },
                q = queries.recv_async() => match q {
                    Ok(q) => {
                        if qtx.try_send(q).is_err() {
                            counters.refuse(auth::Refusal::Busy.index());
                        }
                    }
                    Err(_) => break,
                },
            }
        }
        drop(qtx);
        commands.abort();
        token.undeclare().await?;
        Ok(())
    }
}
