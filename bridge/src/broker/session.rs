//! Zenoh sessions as the bridge opens them, always on TCP with multicast scouting and gossip
//! off (nothing is discovered: the router is named):
//!
//! * a client ([`client_config`]): waits for its router however long it takes
//!   (`connect/timeout_ms` -1, so the bridge starts and flies without one) and comes back
//!   after the router does (`connect/retry` from 100 ms up to 1 s); its lease tells the
//!   router how soon to count it gone when it goes silent (a killed process is seen at once,
//!   its socket closes).
//! * a router ([`router_config`], `bridge router`): listens, routes between its clients.

use std::time::Duration;

/// What a Zenoh configuration refused.
#[derive(Debug, thiserror::Error)]
#[error("zenoh configuration {key}: {message}")]
pub struct SessionConfigError {
    pub key: String,
    pub message: String,
}

fn set(c: &mut zenoh::Config, key: &str, value: &str) -> Result<(), SessionConfigError> {
    c.insert_json5(key, value).map_err(|e| SessionConfigError {
        key: key.to_string(),
        message: e.to_string(),
    })
}

fn endpoints(list: &[String]) -> String {
    serde_json::to_string(list).unwrap_or_else(|_| "[]".into())
}

fn common(c: &mut zenoh::Config, lease: Duration) -> Result<(), SessionConfigError> {
    set(c, "scouting/multicast/enabled", "false")?;
    set(c, "scouting/gossip/enabled", "false")?;
    set(c, "transport/link/tx/lease", &lease.as_millis().to_string())?;
    // Four keep-alives per lease (Zenoh's default ratio).
    set(c, "transport/link/tx/keep_alive", "4")
}

/// A client of the routers at `connect`, announcing `lease`.
pub fn client_config(
    connect: &[String],
    lease: Duration,
) -> Result<zenoh::Config, SessionConfigError> {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", r#""client""#)?;
    set(&mut c, "connect/endpoints", &endpoints(connect))?;
    set(&mut c, "connect/timeout_ms", "-1")?;
    set(&mut c, "connect/exit_on_failure", "false")?;
    // The whole object: its fields alone are unknown keys while it is unset.
    set(
        &mut c,
        "connect/retry",
        "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}",
    )?;
    set(&mut c, "listen/endpoints", "[]")?;
    common(&mut c, lease)?;
    Ok(c)
}

/// A router listening on `listen`, announcing `lease`.
pub fn router_config(
    listen: &[String],
    lease: Duration,
) -> Result<zenoh::Config, SessionConfigError> {
    let mut c = zenoh::Config::default();
    set(&mut c, "mode", r#""router""#)?;
    set(&mut c, "listen/endpoints", &endpoints(listen))?;
    set(&mut c, "connect/endpoints", "[]")?;
    // Open at once instead of after the scouting delay (~500 ms).
    set(&mut c, "scouting/delay", "0")?;
    common(&mut c, lease)?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configs_are_accepted() {
        let c = client_config(&["tcp/127.0.0.1:7447".into()], Duration::from_secs(2)).unwrap();
        let text = format!("{c}");
        assert!(text.contains("7447"), "{text}");
        router_config(&["tcp/127.0.0.1:0".into()], Duration::from_secs(2)).unwrap();
    }
}
