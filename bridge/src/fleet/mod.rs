//! `bridge fleet` (feature `broker`): one view of every formation on a Zenoh router, served
//! as a dashboard and a small JSON API to the browser, which talks to this server only.
//!
//! It follows each formation's publications and liveliness token (`follow.rs`, a client
//! session of its own) into a sans-IO view ([`view`]); a formation is listed with its state,
//! vehicles, worst formation error and alarms, alive or gone; its own page shows its live
//! telemetry. Start, Stop (and Hold, Resume, a formation change) go to the formation's
//! bridge as broker commands signed with the key this server holds for it (`--key
//! NAME=KEY`, `--keys FILE`; `*` for any other formation), answered with the bridge's own
//! status and JSON (`server.rs`).
//!
//! * [`view`]: the fleet's state, sans-IO.
//! * `follow.rs`: the Zenoh side: subscriptions, liveliness, the signed commands.
//! * `server.rs`: the HTTP side: routes, the bearer token, the dashboard's files.

mod follow;
mod server;
pub mod view;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::task::JoinHandle;

pub use server::Keys;

/// The environment variable of the fleet server's own bearer token.
pub const TOKEN_ENV: &str = "FLEET_API_TOKEN";

/// `bridge fleet`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct FleetArgs {
    /// The router's endpoint (repeatable).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub broker: Vec<String>,
    /// The dashboard's address (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:8090")]
    pub bind: SocketAddr,
    /// This server's bearer token (else FLEET_API_TOKEN, else generated and printed).
    #[arg(long)]
    pub token: Option<String>,
    /// A formation's command key, NAME=KEY (its `[broker] key`, or its bridge's API token);
    /// `*=KEY` for every formation without its own (repeatable).
    #[arg(long = "key", value_name = "NAME=KEY")]
    pub keys: Vec<String>,
    /// A TOML file of keys: `NAME = "KEY"` lines (`"*" = "KEY"` for any other).
    #[arg(long = "keys", value_name = "FILE")]
    pub keys_file: Option<PathBuf>,
    /// How soon the router counts this server gone when it goes silent (s).
    #[arg(long, default_value_t = 2.0)]
    pub lease_s: f64,
}

/// Why the fleet server could not start.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    #[error("--key {0:?}: give NAME=KEY")]
    Key(String),
    #[error("--keys {path}: {message}")]
    KeysFile { path: String, message: String },
    #[error("{0}")]
    Session(#[from] crate::broker::SessionConfigError),
    #[error("cannot serve on {addr}: {message}")]
    Bind { addr: SocketAddr, message: String },
}

/// The keys of `args`: the file's, then each `--key`.
pub fn keys(args: &FleetArgs) -> Result<Keys, FleetError> {
    let mut pairs: Vec<(String, String)> = Vec::new();
    if let Some(path) = &args.keys_file {
        let err = |message: String| FleetError::KeysFile {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let table: HashMap<String, String> =
            toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        pairs.extend(table);
    }
    for k in &args.keys {
        let (name, key) = k
            .split_once('=')
            .ok_or_else(|| FleetError::Key(k.clone()))?;
        pairs.push((name.trim().to_string(), key.trim().to_string()));
    }
    let mut keys = Keys::default();
    for (name, key) in pairs {
        if key.is_empty() {
            return Err(FleetError::Key(name));
        }
        if name == "*" {
            keys.default = Some(key);
        } else if crate::validate::broker::formation_name_ok(&name) {
            keys.by_formation.insert(name, key);
        } else {
            return Err(FleetError::Key(name));
        }
    }
    Ok(keys)
}

/// A running fleet server.
pub struct Fleet {
    pub addr: SocketAddr,
    /// The dashboard's URL, with the token.
    pub url: String,
    pub task: JoinHandle<std::io::Result<()>>,
}

/// Starts following the router and serving; returns once the server listens.
pub async fn start(args: &FleetArgs) -> Result<Fleet, FleetError> {
    let keys = keys(args)?;
    let token = args
        .token
        .clone()
        .or_else(|| std::env::var(TOKEN_ENV).ok())
        .map(|t| t.trim().to_string())
        .filter(|t| !t.is_empty())
        .unwrap_or_else(crate::api::auth::generate_token);
    let lease = Duration::try_from_secs_f64(args.lease_s).unwrap_or(Duration::from_secs(2));
    let follower = Arc::new(follow::Follower::start(&args.broker, lease)?);
    let listener = TcpListener::bind(args.bind)
        .await
        .map_err(|e| FleetError::Bind {
            addr: args.bind,
            message: e.to_string(),
        })?;
    let addr = listener.local_addr().map_err(|e| FleetError::Bind {
        addr: args.bind,
        message: e.to_string(),
    })?;
    let app = server::router(follower, keys, token.clone(), addr);
    let task = tokio::spawn(async move { axum::serve(listener, app).await });
    Ok(Fleet {
        addr,
        url: format!("http://{addr}/?token={token}"),
        task,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(keys: &[&str]) -> FleetArgs {
        FleetArgs {
            broker: vec![],
            bind: "127.0.0.1:0".parse().unwrap(),
            token: None,
            keys: keys.iter().map(|s| s.to_string()).collect(),
            keys_file: None,
            lease_s: 2.0,
        }
    }

    #[test]
    fn keys_per_formation_and_a_default() {
        let k = keys(&args(&["alpha=aaaa", "*=zzzz"])).unwrap();
        assert_eq!(
            k.by_formation.get("alpha").map(String::as_str),
            Some("aaaa")
        );
        assert_eq!(k.default.as_deref(), Some("zzzz"));
        assert!(keys(&args(&["alpha"])).is_err());
        assert!(keys(&args(&["a/b=x"])).is_err());
        assert!(!format!("{k:?}").contains("aaaa"), "keys are never printed");
    }
}
