//! Requests to the built-in plant: faults, disturbances, link impairment.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Fault injection into the built-in plant (POST /sim/faults). Absent fields are unchanged;
/// unknown fields are refused (a misspelt field would otherwise change nothing, silently).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimFaults {
    /// UAV efficiency rho per axis, in (0, 1].
    pub uav_efficiency: Option<[f64; 3]>,
    /// UAV bias c per axis (N).
    pub uav_bias: Option<[f64; 3]>,
    /// USV thruster efficiency per axis, in (0, 1], for one boat.
    pub usv_efficiency: Option<UsvEfficiency>,
    /// Plant time of onset (s); now when absent.
    pub onset_s: Option<f64>,
}

/// One boat's thruster efficiency in [`SimFaults`]. Unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UsvEfficiency {
    pub index: usize,
    pub efficiency: [f64; 3],
}

/// Disturbances of the built-in plant (POST /sim/disturbances). Absent fields are unchanged;
/// unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimDisturbances {
    /// Ocean current (north, east, m/s).
    pub current: Option<[f64; 2]>,
    /// Constant wind force on the UAV (north, east, up, N; up at most
    /// `[api.limits] max_updraft_n`, below the copter's weight).
    pub wind: Option<[f64; 3]>,
    /// Constant USV body force disturbance (surge N, sway N, yaw N m).
    pub usv_force: Option<[f64; 3]>,
}

/// Which vehicles a link change applies to: a MAVLink system id, or `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(untagged)]
pub enum LinkVehicle {
    Sysid(u8),
    All(AllVehicles),
}

/// The word `all`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum AllVehicles {
    All,
}

/// The direction(s) of a link change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema, Default)]
#[serde(rename_all = "lowercase")]
pub enum LinkDirection {
    /// Both ways (the default).
    #[default]
    Both,
    /// Ground station -> vehicle (commands).
    Uplink,
    /// Vehicle -> ground station (telemetry).
    Downlink,
}

/// How the delay jitter is distributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum LinkJitter {
    /// Uniform in delay +- jitter.
    Uniform,
    /// Normal, standard deviation jitter.
    Normal,
}

/// Impairment of the built-in plant's links (POST /sim/link), per frame: lost, corrupted
/// (a bit flipped), delayed by `delay_ms` + jitter, duplicated, held back behind the next
/// frame; `cut_s` cuts the link from now for that long. Absent fields are unchanged; unknown
/// fields are refused. Bounds: probabilities in [0, 1], delays and the cut in [0, the
/// `[api.limits]` maxima].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SimLink {
    /// A vehicle's system id, or `"all"`.
    pub vehicle: LinkVehicle,
    #[serde(default)]
    pub direction: LinkDirection,
    /// Probability that a frame is lost, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub loss: Option<f64>,
    /// Mean delay (ms), [0, max_link_delay_ms].
    #[schema(minimum = 0.0, maximum = 10000.0)]
    pub delay_ms: Option<f64>,
    /// Jitter (ms): half-width (uniform) or standard deviation (normal), [0,
    /// max_link_delay_ms].
    #[schema(minimum = 0.0, maximum = 10000.0)]
    pub jitter_ms: Option<f64>,
    /// The jitter's distribution (uniform unless set).
    pub jitter: Option<LinkJitter>,
    /// Probability that a frame arrives twice, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub duplicate: Option<f64>,
    /// Probability that a frame is overtaken by the next, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub reorder: Option<f64>,
    /// Probability that a frame has a bit flipped, [0, 1].
    #[schema(minimum = 0.0, maximum = 1.0)]
    pub corrupt: Option<f64>,
    /// Cut the link from now for this long (s), [0, max_link_cut_s].
    #[schema(minimum = 0.0, maximum = 3600.0)]
    pub cut_s: Option<f64>,
}
