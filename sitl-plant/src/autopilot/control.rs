//! The optional control socket (`--control-port`): one JSON object per line in, one JSON
//! object per line out, for scripts and tests that run the plant binary. In-process users call
//! [`super::PlantClient`] directly.
//!
//! Requests (`cmd` selects; faults and environments use the dynamics' serde forms, onsets in
//! simulated seconds):
//!
//! ```text
//! {"cmd":"status"}
//! {"cmd":"advance","steps":200}                        (lock-step only)
//! {"cmd":"set_uav_faults","faults":{"efficiency":{"value":[1,1,0.7],"onset_s":12.0},
//!                                   "bias":{"value":[0,0,0],"onset_s":0.0}}}
//! {"cmd":"set_usv_faults","index":1,"faults":{"efficiency":{"value":[0.5,1,1],"onset_s":0}}}
//! {"cmd":"set_environment","environment":{"current":{"constant":[0.1,-0.05]}}}
//! {"cmd":"set_link","vehicle":"all","change":{"loss":0.2,"delay_ms":50,"jitter_ms":30}}
//! {"cmd":"set_link","vehicle":2,"change":{"direction":"downlink","cut_s":5}}
//! ```
//!
//! `set_link` (`super::impair`): `vehicle` a system id or `"all"`; `change` absent fields
//! unchanged, `direction` `both` (default), `uplink` or `downlink`, `jitter` `uniform`
//! (default) or `normal`.
//!
//! Replies: `{"ok":true,"t":<simulated s>,"vehicles":[...]}` (status and advance),
//! `{"ok":true,"t":...}`, or `{"ok":false,"error":"..."}` for a bad line (the connection stays
//! open). Lines longer than 64 KiB close the connection.

use serde::{Deserialize, Serialize};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;

use crate::environment::EnvironmentConfig;
use crate::uav::UavFaults;
use crate::usv::UsvFaults;

use super::client::{PlantClient, PlantError};
use super::impair::{LinkChange, LinkTarget};
use super::plant::VehicleStatus;

const MAX_LINE: usize = 64 * 1024;

/// One control request.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case")]
pub enum Request {
    Status,
    Advance {
        steps: u64,
    },
    SetUavFaults {
        faults: UavFaults,
    },
    SetUsvFaults {
        index: usize,
        faults: UsvFaults,
    },
    SetEnvironment {
        environment: EnvironmentConfig,
    },
    SetLink {
        vehicle: LinkTarget,
        change: LinkChange,
    },
}

/// One control reply.
#[derive(Debug, Clone, Serialize)]
pub struct Reply {
    pub ok: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<Vec<VehicleStatus>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl Reply {
    fn error(e: impl ToString) -> Self {
        Self {
            ok: false,
            t: None,
            vehicles: None,
            error: Some(e.to_string()),
        }
    }
}

/// Executes one request line.
pub async fn execute(plant: &PlantClient, line: &str) -> Reply {
    let req: Request = match serde_json::from_str(line) {
        Ok(r) => r,
        Err(e) => return Reply::error(format!("bad request: {e}")),
    };
    let result: Result<(Option<f64>, Option<Vec<VehicleStatus>>), PlantError> = async {
        match req {
            Request::Status => Ok((Some(plant.time().await?), Some(plant.status().await?))),
            Request::Advance { steps } => {
                let t = plant.advance(steps).await?;
                Ok((Some(t), Some(plant.status().await?)))
            }
            Request::SetUavFaults { faults } => {
                plant.set_uav_faults(faults).await?;
                Ok((Some(plant.time().await?), None))
            }
            Request::SetUsvFaults { index, faults } => {
                plant.set_usv_faults(index, faults).await?;
                Ok((Some(plant.time().await?), None))
            }
            Request::SetEnvironment { environment } => {
                plant.set_environment(environment).await?;
                Ok((Some(plant.time().await?), None))
            }
            Request::SetLink { vehicle, change } => {
                plant.set_link(vehicle, &change)?;
                Ok((Some(plant.time().await?), None))
            }
        }
    }
    .await;
    match result {
        Ok((t, vehicles)) => Reply {
            ok: true,
            t,
            vehicles,
            error: None,
        },
        Err(e) => Reply::error(e),
    }
}

/// Accepts control connections until shutdown.
pub async fn serve(listener: TcpListener, plant: PlantClient, mut shutdown: watch::Receiver<bool>) {
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            accepted = listener.accept() => {
                if let Ok((stream, _)) = accepted {
                    tokio::spawn(connection(stream, plant.clone(), shutdown.clone()));
                }
            }
        }
    }
}

async fn connection(stream: TcpStream, plant: PlantClient, mut shutdown: watch::Receiver<bool>) {
    let (rd, mut wr) = stream.into_split();
    let mut rd = BufReader::new(rd);
    let mut line = String::new();
    loop {
        line.clear();
        let mut limited = (&mut rd).take(MAX_LINE as u64 + 1);
        let read = tokio::select! {
            _ = shutdown.changed() => break,
            r = limited.read_line(&mut line) => r,
        };
        match read {
            Ok(0) | Err(_) => break,
            Ok(_) if line.len() > MAX_LINE => break,
            Ok(_) => {}
        }
        if line.trim().is_empty() {
            continue;
        }
        let reply = execute(&plant, line.trim()).await;
        let mut out = serde_json::to_string(&reply)
            .unwrap_or_else(|_| r#"{"ok":false,"error":"unserialisable reply"}"#.to_owned());
        out.push('\n');
        if wr.write_all(out.as_bytes()).await.is_err() {
            break;
        }
    }
}
