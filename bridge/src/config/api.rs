//! The API's section of the configuration (`[api]`, `[api.limits]`): where it listens, its
//! token, its resource bounds and the bounds of what clients may set. Data only: the API
//! (`crate::api`) serves with it, `crate::validate` checks requests against [`Limits`].

use std::fmt;
use std::net::{Ipv4Addr, SocketAddr};

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// The API's configuration (config section `[api]`; every field has a default).
#[derive(Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ApiConfig {
    /// Address to listen on: 127.0.0.1:8080 unless configured otherwise (port 0: any free).
    pub bind: SocketAddr,
    /// The bearer token of mutating calls; when unset, `BRIDGE_API_TOKEN`, else generated
    /// (see [`ApiConfig::resolve_token`]).
    pub token: Option<String>,
    /// Default frame rate of the telemetry WebSocket (Hz).
    pub telemetry_rate_hz: f64,
    /// A WebSocket client that does not take a frame within this time is dropped (s).
    pub ws_send_timeout_s: f64,
    /// Largest request body (bytes); larger ones are a JSON 413. The largest legitimate body,
    /// a mission of `limits.max_waypoints` waypoints, is about 40 KiB.
    pub max_body_bytes: usize,
    /// Largest message (and frame) a telemetry WebSocket client may send (bytes); a larger
    /// one closes that socket. Clients only ever send pings and close frames.
    pub ws_max_message_bytes: usize,
    /// Most telemetry WebSocket clients at once; one more is a JSON 503.
    pub max_ws_clients: usize,
    /// Most open HTTP connections (WebSockets are counted by `max_ws_clients`); one more
    /// closes the oldest that has not sent a request, so idle clients can neither exhaust the
    /// file descriptors nor lock real clients out (`accept.rs`).
    pub max_connections: usize,
    /// A connection must send a request's complete header within this time of opening or of
    /// its previous response, else it is closed (s): this is also the keep-alive idle time.
    pub header_timeout_s: f64,
    /// `Host` values accepted besides the bind address, 127.0.0.1, localhost and `[::1]` (with
    /// the bound port): names or `name:port`, e.g. `gcs.local` when serving a LAN. Any other
    /// `Host` is a 421, so a page from another site that rebinds its DNS name to this address
    /// cannot read the API.
    pub allowed_hosts: Vec<String>,
    /// Bounds of what clients may set.
    pub limits: Limits,
}

impl Default for ApiConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 8080)),
            token: None,
            telemetry_rate_hz: 20.0,
            ws_send_timeout_s: 2.0,
            max_body_bytes: 256 * 1024,
            ws_max_message_bytes: 64 * 1024,
            max_ws_clients: 32,
            max_connections: 256,
            header_timeout_s: 10.0,
            allowed_hosts: Vec::new(),
            limits: Limits::default(),
        }
    }
}

impl fmt::Debug for ApiConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ApiConfig")
            .field("bind", &self.bind)
            .field("token", &self.token.as_ref().map(|_| "<redacted>"))
            .field("telemetry_rate_hz", &self.telemetry_rate_hz)
            .field("ws_send_timeout_s", &self.ws_send_timeout_s)
            .field("max_body_bytes", &self.max_body_bytes)
            .field("ws_max_message_bytes", &self.ws_max_message_bytes)
            .field("max_ws_clients", &self.max_ws_clients)
            .field("max_connections", &self.max_connections)
            .field("header_timeout_s", &self.header_timeout_s)
            .field("allowed_hosts", &self.allowed_hosts)
            .field("limits", &self.limits)
            .finish()
    }
}

/// The configured bounds (config section `[api.limits]`; every field has a default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Largest |offset| of a USV or of the UAV from the formation centre (m).
    pub max_offset_m: f64,
    /// The least minimum separation a formation may ask for (m): below it two boats are
    /// the same point.
    pub min_separation_m: f64,
    /// Highest UAV altitude above the mission origin (m); the lowest is > 0.
    pub max_altitude_m: f64,
    /// Largest distance of a reference point (centre, start, waypoint) from the origin (m).
    pub max_extent_m: f64,
    /// Fastest leader reference speed (m/s), including omega * radius of a circle.
    pub max_speed_mps: f64,
    /// Largest |omega| of a circle (rad/s).
    pub max_omega_rad_s: f64,
    /// Largest circle radius (m).
    pub max_radius_m: f64,
    /// Most waypoints in a reference.
    pub max_waypoints: usize,
    /// Control loop rate range (Hz).
    pub control_rate_hz: [f64; 2],
    /// Telemetry rate range (Hz).
    pub telemetry_rate_hz: [f64; 2],
    /// Largest |bias| per axis injected into the simulated UAV (N).
    pub max_uav_bias_n: f64,
    /// Largest simulated ocean current (m/s).
    pub max_current_mps: f64,
    /// Largest simulated wind force on the UAV per axis (N).
    pub max_wind_n: f64,
    /// Largest upward simulated wind force on the UAV (N; `wind[2]`, up): default 4.9, half
    /// the built-in copter's weight (1 kg, 9.8 m/s^2). The plant's wind is a force whatever
    /// the copter's speed; one at or beyond the weight would lift a copter with its motors
    /// stopped without end, faster and faster, where a real updraft only carries it at the
    /// air's own speed. Below the weight, a copter whose motors stop comes down (at 0.5 g at
    /// least with the default). Downward the ground ends any push, so `max_wind_n` bounds it.
    pub max_updraft_n: f64,
    /// Largest simulated USV body force disturbance per axis (N, N m).
    pub max_usv_force: f64,
    /// Largest |angle| of a reference (a circle's `phase`, a line's `heading`, rad); default
    /// 2 pi * 1000. Angles are not normalised (the value sent is the value shown back); the
    /// bound only refuses nonsense such as 1e308, whose sine and cosine carry no information
    /// (the spacing of `f64`s there exceeds 2 pi).
    pub max_angle_rad: f64,
    /// Longest simulated link delay and jitter (ms).
    pub max_link_delay_ms: f64,
    /// Longest simulated link cut (s).
    pub max_link_cut_s: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_offset_m: 500.0,
            min_separation_m: 0.5,
            max_altitude_m: 120.0,
            max_extent_m: 10_000.0,
            max_speed_mps: 10.0,
            max_omega_rad_s: 1.0,
            max_radius_m: 5_000.0,
            max_waypoints: 1_000,
            control_rate_hz: [1.0, 200.0],
            telemetry_rate_hz: [0.1, 100.0],
            max_uav_bias_n: 50.0,
            max_current_mps: 3.0,
            max_wind_n: 50.0,
            max_updraft_n: 4.9,
            max_usv_force: 500.0,
            max_angle_rad: 2.0 * std::f64::consts::PI * 1000.0,
            max_link_delay_ms: 10_000.0,
            max_link_cut_s: 3_600.0,
        }
    }
}
