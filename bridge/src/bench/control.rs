//! The control path of the paper's fleet: the default configuration with the built-in
//! plant (4 boats + the copter, in-process, MAVLink over TCP on 127.0.0.1), the full law,
//! at a given control rate with the position streams at the same rate; tick to send, sample
//! age and tick jitter from the probe.

use std::path::Path;
use std::time::Duration;

use serde::Serialize;

use super::observe::{self, TickSeries};
use super::session::{Session, SessionError};
use super::stats::{spread, Spread};
use crate::config::Config;

/// The figures at one control rate.
#[derive(Debug, Clone, Serialize)]
pub struct RateFigures {
    pub rate_hz: f64,
    pub ticks: u64,
    pub misses: u64,
    pub unmatched: u64,
    pub tick_to_send_us: Spread,
    pub sample_age_ms: Spread,
    pub tick_jitter_us: Spread,
}

/// Why a rate has no figures.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    #[error("{0}")]
    Session(#[from] SessionError),
    #[error("the mission stopped running during the measurement")]
    Stopped,
    #[error("no tick observed at {0} Hz")]
    NoTicks(f64),
    #[error("broker: {0}")]
    Broker(String),
}

/// The embedded default at `rate_hz`, recording into `recording` (as the default does).
fn config(rate_hz: f64, recording: &Path) -> Config {
    let mut cfg = Config::embedded();
    cfg.serve_api = false;
    cfg.recording.dir = Some(recording.to_path_buf());
    cfg.mission.control_rate_hz = rate_hz;
    cfg.streams.position_hz = rate_hz;
    if let Some(p) = cfg.plant.as_mut() {
        p.ready_after_s = 0.5;
        // A boat grants streams up to 0.8 x SCHED_LOOP_RATE: 250 Hz for the 200 Hz runs.
        p.rover_sched_loop_rate = p.rover_sched_loop_rate.max((rate_hz * 1.25).ceil() as u16);
    }
    cfg
}

/// The broker of a measured service, publishing as formation `bench` on `endpoint`.
#[cfg(feature = "broker")]
fn broker(session: &Session, endpoint: &str) -> Result<crate::broker::Broker, ControlError> {
    let cfg = crate::config::BrokerConfig {
        kind: Some(crate::config::BrokerKind::Zenoh),
        connect: vec![endpoint.to_string()],
        formation: Some("bench".into()),
        ..Default::default()
    };
    let key = crate::api::auth::generate_token();
    crate::broker::start(session.running.handle.clone(), &cfg, &key)
        .map_err(|e| ControlError::Broker(e.to_string()))
}

/// Runs the fleet at `rate_hz` and measures `span` of running; with `broker`, the service
/// publishes on the Zenoh router there all the while (feature `broker`).
pub async fn measure(
    rate_hz: f64,
    span: Duration,
    recording: &Path,
    broker: Option<&str>,
) -> Result<RateFigures, ControlError> {
    let mut session = Session::start(config(rate_hz, recording), None).await?;
    #[cfg(feature = "broker")]
    let broker = match broker {
        Some(e) => Some(self::broker(&session, e)?),
        None => None,
    };
    #[cfg(not(feature = "broker"))]
    if broker.is_some() {
        return Err(ControlError::Broker("built without the broker".into()));
    }
    let observations = session.observe(span).await;
    let still_running = session.is_running();
    #[cfg(feature = "broker")]
    if let Some(b) = broker {
        let published = session
            .running
            .handle
            .metrics
            .broker
            .published
            .load(std::sync::atomic::Ordering::Relaxed);
        eprintln!("bench: {published} publications on the broker");
        b.shutdown().await;
    }
    session.running.shutdown().await;
    if !still_running {
        return Err(ControlError::Stopped);
    }
    let period_us = (1e6 / rate_hz).round() as u64;
    figures(rate_hz, observe::ticks(&observations, period_us))
}

fn figures(rate_hz: f64, s: TickSeries) -> Result<RateFigures, ControlError> {
    let none = || ControlError::NoTicks(rate_hz);
    Ok(RateFigures {
        rate_hz,
        ticks: s.ticks,
        misses: s.misses,
        unmatched: s.unmatched,
        tick_to_send_us: spread(s.tick_to_send_us).ok_or_else(none)?,
        sample_age_ms: spread(s.sample_age_ms).ok_or_else(none)?,
        tick_jitter_us: spread(s.jitter_us).ok_or_else(none)?,
    })
}
