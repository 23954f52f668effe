//! What keeps the vehicles safe: the preparation's time-outs (`[timeouts]`), the failsafe
//! and divergence guard (`[failsafe]`), the geofence (`[geofence]`) and what a stop leaves
//! each vehicle as (`[stop]`).

use serde::{Deserialize, Serialize};

/// Time-outs and retries of the preparation and of commands (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeoutConfig {
    /// A command without COMMAND_ACK within this time is sent again.
    pub ack_s: f64,
    /// ... at most this many times, then reported. 10 by default: on a radio losing 20 % of
    /// the frames each way an attempt goes unanswered 36 % of the time, five in a row 0.6 %
    /// (five vehicles' arming alone then fails about 3 % of the preparations), ten 0.004 %.
    pub command_attempts: u32,
    /// Waiting for a vehicle's heartbeat and position before preparing it.
    pub telemetry_s: f64,
    /// Mode change confirmed by HEARTBEAT.custom_mode.
    pub mode_s: f64,
    /// Arming (refusals retried with back-off; ArduPilot refuses for tens of seconds after
    /// boot while its EKF waits for GPS).
    pub arm_s: f64,
    /// Parameter set confirmed by PARAM_VALUE.
    pub param_s: f64,
    /// Copter takeoff confirmed from altitude.
    pub takeoff_s: f64,
    /// Copter landing (LAND, when stopping) confirmed by its disarming itself.
    pub land_s: f64,
}

impl Default for TimeoutConfig {
    fn default() -> Self {
        Self {
            ack_s: 1.0,
            command_attempts: 10,
            telemetry_s: 30.0,
            mode_s: 10.0,
            arm_s: 90.0,
            param_s: 10.0,
            takeoff_s: 40.0,
            land_s: 60.0,
        }
    }
}

/// Failsafe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FailsafeConfig {
    /// A vehicle whose heartbeat or position is older than this is lost (s).
    pub stale_s: f64,
    /// A control tick whose position or attitude of any controlled vehicle is older than
    /// this (s) does not run the controller: every vehicle gets its neutral command (boats
    /// stop, the copter hovers) until the samples are fresh again or the stale time marks
    /// the vehicle lost. 0.5 s: 25 ticks at 50 Hz, far above the stream's jitter, and a
    /// boat at 1 m/s has covered 0.5 m on the old command.
    pub fresh_s: f64,
    /// Divergence guard: a boat's formation error (m) beyond which the mission holds, once
    /// the boat has been within it since the run began (a boat still converging from far
    /// away is not a divergence).
    pub usv_max_error_m: f64,
    /// The same for the copter's tracking error |e| (m).
    pub uav_max_error_m: f64,
    /// Divergence guard: more funnel re-anchors than this within `reanchor_window_s` hold
    /// the mission. The improved profile re-anchors in nominal flight too (more than 5 in
    /// 10 s with the `velocity` profiles), so the default only catches a funnel re-anchoring
    /// at every few ticks; a funnel re-anchored wide is caught by `uav_max_error_m`.
    pub max_reanchors: u64,
    pub reanchor_window_s: f64,
    /// Ground speed (m/s) beyond which a boat holds the mission.
    pub usv_max_speed_m_s: f64,
    /// Speed |v| (m/s, climb included) beyond which the copter holds the mission.
    pub uav_max_speed_m_s: f64,
    /// What the copter does on a geofence or divergence breach (the boats HOLD).
    pub uav_breach: UavBreach,
    /// A pilot with an RC transmitter stands by the copter: its holds may be LOITER (whose
    /// climb rate is the pilot's throttle stick). Without one (the default) LOITER would
    /// take the stick at its bottom and descend until the copter lands and disarms itself,
    /// so a hold keeps the copter in GUIDED on a position target.
    pub rc_pilot: bool,
    /// The divergence guard judges a vehicle once its tracking error has been within this
    /// (m) in the run: before that it is still forming up, not diverging.
    pub formed_m: f64,
    /// A boat lost while the mission runs: hold the mission (every vehicle to its hold), or
    /// continue with the boats left (the next boat in formation order leads if the leader
    /// is lost, the copter centres on those left; the lost boat rejoins its slot when it is
    /// back). A lost copter always holds.
    pub on_lost: OnLost,
    /// What each vehicle's own autopilot does if it hears no ground station (the bridge
    /// gone): set on the vehicles when the mission is prepared, given back when it stops.
    pub on_ground_station_loss: GroundStationLoss,
}

/// What the mission does when a boat is lost while it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OnLost {
    /// Every vehicle to its hold; the operator resumes once the boat is back.
    #[default]
    Hold,
    /// The others go on; the boat rejoins when it is back.
    Continue,
}

/// The vehicles' own GCS failsafe (`[failsafe] on_ground_station_loss`): what each does
/// when it hears no heartbeat of the bridge for `timeout_s` (ArduPilot's FS_GCS_ENABLE,
/// FS_GCS_TIMEOUT; Rover's FS_ACTION).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundStationLoss {
    pub usv: UsvGcsLoss,
    pub uav: UavGcsLoss,
    /// FS_GCS_TIMEOUT (s, 2..=120).
    pub timeout_s: f64,
}

impl Default for GroundStationLoss {
    fn default() -> Self {
        Self {
            usv: UsvGcsLoss::Hold,
            uav: UavGcsLoss::Rtl,
            timeout_s: 5.0,
        }
    }
}

/// A boat's own action on losing the ground station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UsvGcsLoss {
    /// HOLD: the motors stop where the boat is (FS_ACTION 2). It drifts, but a boat whose
    /// ground station is gone does not drive into its neighbours or the shore on a course
    /// nobody watches.
    #[default]
    Hold,
    /// LOITER: it keeps station on its own (FS_ACTION 6).
    Loiter,
    /// RTL: back to where it was armed (FS_ACTION 1).
    Rtl,
    /// Leave the vehicle's own setting as it is.
    None,
}

/// The copter's own action on losing the ground station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavGcsLoss {
    /// RTL: climb to RTL_ALT, fly to where it took off and land (FS_GCS_ENABLE 1). A copter
    /// cannot hover until someone comes back (its battery), and over water the launch point
    /// is the one place known to be safe to land.
    #[default]
    Rtl,
    /// LAND where it is (FS_GCS_ENABLE 5).
    Land,
    /// BRAKE, holding position until commanded (FS_GCS_ENABLE 7, "Brake or Land").
    Brake,
    /// Leave the vehicle's own setting as it is.
    None,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            stale_s: 3.0,
            fresh_s: 0.5,
            usv_max_error_m: 15.0,
            uav_max_error_m: 5.0,
            max_reanchors: 50,
            reanchor_window_s: 10.0,
            usv_max_speed_m_s: 5.0,
            uav_max_speed_m_s: 12.0,
            uav_breach: UavBreach::default(),
            rc_pilot: false,
            formed_m: 1.0,
            on_lost: OnLost::default(),
            on_ground_station_loss: GroundStationLoss::default(),
        }
    }
}

/// What the copter does on a breach of the flight envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavBreach {
    /// GUIDED on a position target where it is: the autopilot holds position and altitude
    /// with nobody at the sticks.
    #[default]
    Hold,
    /// BRAKE: stop and hold position and altitude (no pilot input either).
    Brake,
    /// LOITER: only with `rc_pilot` (its climb rate is the pilot's throttle stick).
    Loiter,
    /// RTL: back to its launch point, and land there.
    Rtl,
    /// LAND where it is.
    Land,
}

/// The geofence every vehicle must stay in while the mission runs, and what the copter does
/// when it is beyond it while the mission holds (`mission::fence`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeofenceConfig {
    pub enabled: bool,
    /// Horizontal distance (m) from the mission plane's origin.
    pub radius_m: f64,
    /// Height (m) above the vehicle's own origin (the copter's take-off point).
    pub ceiling_m: f64,
    /// The copter beyond the fence while the mission holds: RTL or LAND (ArduPilot's
    /// FENCE_ACTION 1 "RTL or Land", its default, and 2 "Always Land").
    pub action: FenceAction,
    /// Beyond the fence by more than this (m), the copter lands whatever `action` says
    /// (ArduCopter's AC_FENCE_GIVE_UP_DISTANCE, 100 m).
    pub give_up_m: f64,
    /// Beyond the fence by more than this (m), the last resort: flight termination
    /// (MAV_CMD_DO_FLIGHTTERMINATION; ArduCopter disarms, the motors stop and the copter
    /// falls), as ArduPilot's advanced failsafe does on a fence breach (AFS_GEOFENCE). Absent
    /// (the default): never; it drops the vehicle, so only whoever owns the airspace below
    /// should turn it on. 0 terminates at the fence.
    pub terminate_beyond_m: Option<f64>,
    /// Give the fence to the vehicles too (FENCE_* parameters, set when the mission is
    /// prepared, given back when it stops), so that their autopilots keep it with the
    /// bridge gone: a circle of twice `radius_m` about each vehicle's home (which contains
    /// the bridge's circle for any vehicle armed inside it) and, on the copter, `ceiling_m`
    /// plus FENCE_MARGIN. The bridge's own fence is met first.
    pub firmware: bool,
}

impl Default for GeofenceConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            radius_m: 500.0,
            ceiling_m: 30.0,
            action: FenceAction::default(),
            give_up_m: 100.0,
            terminate_beyond_m: None,
            firmware: true,
        }
    }
}

/// What the copter does beyond the geofence while the mission holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FenceAction {
    /// RTL: back to its launch point at its altitude, and land there.
    #[default]
    Rtl,
    /// LAND where it is.
    Land,
}

/// What a stopped boat is left as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UsvStop {
    /// HOLD, armed (it drifts with waves and current).
    Hold,
    /// HOLD, then disarmed once slower than `slow_m_s`.
    #[default]
    Disarm,
    /// RTL: back to its launch point.
    Rtl,
}

/// What a stopped copter does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavStop {
    /// LAND where it is (ArduCopter disarms itself on the ground).
    #[default]
    Land,
    /// RTL: back to its launch point, and land there.
    Rtl,
}

/// Stop and shutdown: what each vehicle is left as, and how long a shutdown waits for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopConfig {
    pub usv: UsvStop,
    pub uav: UavStop,
    /// A boat in HOLD is disarmed once slower than this (m/s), or after `timeouts.mode_s`.
    pub slow_m_s: f64,
    /// Ctrl-C or SIGTERM stop the mission and wait this long (s) for the vehicles before the
    /// service exits (a second Ctrl-C exits at once).
    pub shutdown_wait_s: f64,
}

impl Default for StopConfig {
    fn default() -> Self {
        Self {
            usv: UsvStop::default(),
            uav: UavStop::default(),
            slow_m_s: 0.3,
            shutdown_wait_s: 60.0,
        }
    }
}
