//! Every parameter of the laws, with the paper's values as defaults (docs/control.md, the paper\'s
//! experiment). Values the paper does not give are marked so next to the field.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::reference::Reference;

/// Which reading of the laws runs (docs/control.md: `paper` = as written plus the repairs **R**;
/// `improved` = plus the additions **I**).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    Paper,
    #[default]
    Improved,
}

/// The UAV law of the paper's comparison (section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UavCase {
    /// Case 1: PPC with evolution path, command filter and adaptive fault compensation.
    #[default]
    Case1,
    /// Case 2: Case 1 with rhohat = 1, chat = dhat = 0 held fixed (ablation).
    Case2,
    /// Case 3: fixed-time sliding mode without PPC (our design, see `uav::smc`).
    Case3,
}

/// Where a follower's desired point comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FollowerTarget {
    /// Eq 17 literally: the measured leader plus the offset.
    #[default]
    Measured,
    /// The leader's reference plus the offset (eta_r + Delta_i).
    Virtual,
}

/// The axes the formation's offsets are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OffsetAxes {
    /// North and east: the formation keeps its orientation as the leader turns (the
    /// paper's).
    #[default]
    Earth,
    /// Ahead and to the right of the leader's reference heading: the formation turns with
    /// the leader (a V stays behind it through a corner).
    Leader,
}

/// Which USV positions make the UAV's target p_c (eq 30).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CentreOf {
    #[default]
    All,
    Followers,
}

/// USV model used by the laws: M = diag(m11, m22, m33), D = diag(d11, d22, d33).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvModel {
    pub mass: Vector3<f64>,
    pub damping: Vector3<f64>,
}

impl Default for UsvModel {
    /// Paper, section 5.1.1.
    fn default() -> Self {
        Self {
            mass: Vector3::new(20.0, 15.0, 5.0),
            damping: Vector3::new(2.0, 1.5, 0.8),
        }
    }
}

/// USV gains (eqs 23, 26, 27, 28; the yaw loop reuses them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvGains {
    pub k_p1: f64,
    pub k_p2: f64,
    pub k_v1: f64,
    pub k_v2: f64,
    pub g_p1: f64,
    /// Not given by the paper: g_p2 = g_p1.
    pub g_p2: f64,
    pub g_v1: f64,
    /// Not given by the paper: g_v2 = g_v1.
    pub g_v2: f64,
    /// mu of eq 16: alpha = 1 +- mu, beta = 1 +- mu/2.
    pub mu: f64,
    /// Regulariser of d/dt sig^a for a < 1 (**R**, docs/control.md).
    pub sig_eps: f64,
}

impl Default for UsvGains {
    fn default() -> Self {
        Self {
            k_p1: 2.0,
            k_p2: 1.5,
            k_v1: 3.0,
            k_v2: 2.0,
            g_p1: 1.0,
            g_p2: 1.0,
            g_v1: 1.5,
            g_v2: 1.5,
            mu: 0.5,
            sig_eps: 1e-3,
        }
    }
}

/// Gains of the improved profile's model-prediction fixed-time disturbance observer
/// (**I**, docs/control.md). Ours: chosen so that the linearised error dynamics
/// s^2 + l1 s + l3 have a double pole at about 5 rad/s (settling in about 1 s), well below
/// the 200 Hz sampling of the paper's run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PredictionObserverGains {
    pub l1: f64,
    pub l2: f64,
    pub l3: f64,
    pub l4: f64,
}

impl Default for PredictionObserverGains {
    fn default() -> Self {
        Self {
            l1: 10.0,
            l2: 2.0,
            l3: 25.0,
            l4: 2.0,
        }
    }
}

/// Per-vehicle USV actuator and speed limits (**I**, docs/control.md). `None` = unlimited.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvLimits {
    /// |tau_u|, |tau_v| (N) and |tau_r| (N m). Ours: a 20 kg hull with a small thruster pair.
    pub tau_max: Option<Vector3<f64>>,
    /// Norm of the commanded body velocity (m/s). Ours.
    pub speed_max: Option<f64>,
    /// Commanded yaw rate (rad/s). Ours.
    pub yaw_rate_max: Option<f64>,
}

impl UsvLimits {
    pub const NONE: Self = Self {
        tau_max: None,
        speed_max: None,
        yaw_rate_max: None,
    };
}

impl Default for UsvLimits {
    fn default() -> Self {
        Self {
            tau_max: Some(Vector3::new(100.0, 80.0, 30.0)),
            speed_max: Some(3.0),
            yaw_rate_max: Some(1.0),
        }
    }
}

/// What the USV law commands (docs/design.md, "Actuation profiles").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum UsvOutput {
    /// The full law: the force tau (and eq 21's desired velocity beside it).
    #[default]
    Force,
    /// A forward speed and a turn rate, for an autopilot that holds both itself (ArduPilot
    /// Rover GUIDED): eqs 19-21 on a look-ahead point ([`crate::usv::lookahead`]).
    SpeedTurnRate,
}

/// The look-ahead position loop of [`UsvOutput::SpeedTurnRate`]. Not in the paper (its boat
/// is fully actuated); every value is ours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LookaheadParams {
    /// Distance L of the controlled point ahead of the boat (m). 1 m: the heading settles
    /// with the time constant L / U (2 s at the paper's 0.5 m/s), and a heading error delta
    /// moves the boat's own point by about L delta while it lasts. 0.3 m already saturates
    /// the turn rate and does not settle (measured through the plant).
    pub distance: f64,
    /// Time constant of the crab-angle filter (s): its lag while the crab changes costs
    /// about L tau dbeta/dt; GPS velocity noise passes it scaled by sqrt(dt / 2 tau).
    pub crab_filter_s: f64,
    /// Largest crab angle allowed for (rad).
    pub crab_max: f64,
    /// Below this measured |surge| (m/s) the crab angle is held, not measured.
    pub crab_min_speed: f64,
    /// The position law's gains on the look-ahead point [k_1, k_2] (of sig^(1 + mu) and
    /// sig^(1 - mu)), or none for the profile's k_p1, k_p2. Why other gains: the speed and
    /// turn rate go through the autopilot's own loops, which answer with a lag tau (ArduPilot
    /// Rover on the water: about 0.9 s, measured), and a delayed integrator only tolerates a
    /// loop gain below about pi / (2 tau) = 1.7 1/s. The sig^(1 - mu) term's gain grows
    /// without bound as the error shrinks, so it limit-cycles where its describing-function
    /// gain 1.1 k_2 / sqrt(A) reaches that value: at A = 0.9 m with the paper's k_2 = 1.5,
    /// at 2.5 cm with k_2 = 0.25 (docs/results.md, "The boats' reverse limit cycle").
    pub gains: Option<[f64; 2]>,
    /// Whether the law may command a negative speed (reverse). A motorboat reverses through
    /// zero throttle, slowly; forward-only keeps a boat that is ahead of its point slowing
    /// down instead.
    pub reverse: bool,
}

impl Default for LookaheadParams {
    fn default() -> Self {
        Self {
            distance: 1.0,
            crab_filter_s: 0.5,
            crab_max: 0.5,
            crab_min_speed: 0.1,
            gains: None,
            reverse: true,
        }
    }
}

/// UAV model used by the laws (the laws know only the mass and g; n and d_w are disturbances).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavModel {
    pub mass: f64,
    pub g: f64,
}

impl Default for UavModel {
    fn default() -> Self {
        Self { mass: 1.0, g: 9.8 }
    }
}

/// Funnel (eqs 32-33) and evolution path (eq 34) parameters, per axis where vectors; in a
/// configuration, missing fields keep the defaults and an unknown one is an error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FunnelParams {
    pub p_inf: Vector3<f64>,
    /// p0_k = max(p0_scale |e_k(0)|, p0_min) (paper: 1.5; floor not given, **R**, docs/control.md: 0.5 m).
    pub p0_scale: f64,
    pub p0_min: f64,
    /// T_f (s), not given by the paper: 3 s.
    pub t_f: f64,
    /// T_c (s), not given by the paper: 3 s.
    pub t_c: f64,
    /// Smoothness exponent n of the path.
    pub n: i32,
    /// delta_k of eq 36 (paper: 1).
    pub delta: f64,
}

impl Default for FunnelParams {
    fn default() -> Self {
        Self {
            p_inf: Vector3::new(0.05, 0.05, 0.1),
            p0_scale: 1.5,
            p0_min: 0.5,
            t_f: 3.0,
            t_c: 3.0,
            n: 2,
            delta: 1.0,
        }
    }
}

/// UAV gains (eqs 41, 42, 45, 48-50); in a configuration, missing fields keep the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct UavGains {
    pub k1: Vector3<f64>,
    pub k2: Vector3<f64>,
    pub tau_f: f64,
    /// Adaptation gains, not given by the paper.
    pub g_rho: f64,
    pub g_c: f64,
    pub g_d: f64,
    pub s_rho: f64,
    pub s_c: f64,
    pub s_d: f64,
    /// Projection interval of rhohat (**R**, docs/control.md).
    pub rho_min: f64,
    pub rho_max: f64,
}

impl Default for UavGains {
    fn default() -> Self {
        Self {
            k1: Vector3::new(4.0, 4.0, 2.5),
            k2: Vector3::new(8.0, 8.0, 4.0),
            tau_f: 0.1,
            g_rho: 0.05,
            g_c: 0.5,
            g_d: 1.0,
            s_rho: 0.001,
            s_c: 0.01,
            s_d: 0.01,
            rho_min: 0.2,
            rho_max: 2.0,
        }
    }
}

/// Gains of Case 3, the fixed-time sliding-mode comparison (ours; the paper gives none).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SmcGains {
    /// sigma = de/dt + l1 sig^1.5(e) + l2 phi(e).
    pub l1: Vector3<f64>,
    pub l2: Vector3<f64>,
    /// Half-width of the C1 patch of sig^0.5 in phi (m).
    pub phi_eps: f64,
    /// Reaching law: -k1 sig^1.5(sigma) - k2 sig^0.5(sigma) - k3 sgn(sigma).
    pub k1: Vector3<f64>,
    pub k2: Vector3<f64>,
    pub k3: Vector3<f64>,
}

impl Default for SmcGains {
    fn default() -> Self {
        Self {
            l1: Vector3::new(1.0, 1.0, 1.0),
            l2: Vector3::new(1.5, 1.5, 1.5),
            phi_eps: 0.01,
            k1: Vector3::new(2.0, 2.0, 2.0),
            k2: Vector3::new(2.0, 2.0, 2.0),
            k3: Vector3::new(0.3, 0.3, 0.3),
        }
    }
}

/// UAV force and tilt limits (**I**, docs/control.md). `None` = unlimited.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavLimits {
    /// Largest total thrust |F| (N). Ours: twice the hover thrust of the 1 kg airframe.
    pub force_max: Option<f64>,
    /// Largest tilt of F from the vertical (rad). Ours: 35 degrees.
    pub tilt_max: Option<f64>,
}

impl UavLimits {
    pub const NONE: Self = Self {
        force_max: None,
        tilt_max: None,
    };
}

impl Default for UavLimits {
    fn default() -> Self {
        Self {
            force_max: Some(19.6),
            tilt_max: Some(35f64.to_radians()),
        }
    }
}

/// The whole formation controller's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationConfig {
    pub profile: Profile,
    pub case: UavCase,
    pub reference: Reference,
    /// Delta_i per USV; index 0 is the leader (its offset is normally zero). Every offset
    /// is from the reference, the leader's too: a follower's desired point is the acting
    /// leader's position plus the difference of their offsets (eq 17 with the leader's own
    /// offset taken out; the same as eq 17 when the leader's offset is zero).
    pub offsets: Vec<Vector2<f64>>,
    /// The axes the offsets (the UAV's too) are in.
    #[serde(default)]
    pub axes: OffsetAxes,
    /// No two boats closer than this during a formation change (m); 0: not checked (the
    /// paper's runs).
    #[serde(default)]
    pub min_separation: f64,
    /// Slots coming up to a boat out of the formation go round it
    /// ([`crate::formation`]'s detour); off: they run on over where it stands.
    #[serde(default)]
    pub detour: bool,
    pub follower_target: FollowerTarget,
    pub usv_model: UsvModel,
    pub usv_gains: UsvGains,
    pub observer_gains: PredictionObserverGains,
    /// Applied when `saturation` is on.
    pub usv_limits: UsvLimits,
    /// What the USV law commands.
    #[serde(default)]
    pub usv_output: UsvOutput,
    /// The look-ahead loop of [`UsvOutput::SpeedTurnRate`].
    #[serde(default)]
    pub lookahead: LookaheadParams,
    pub uav_model: UavModel,
    pub uav_gains: UavGains,
    pub smc_gains: SmcGains,
    pub funnel: FunnelParams,
    /// Applied when `saturation` is on.
    pub uav_limits: UavLimits,
    /// UAV horizontal offset from p_c (m).
    pub uav_offset: Vector2<f64>,
    /// Desired altitude H_d (m).
    pub altitude: f64,
    pub centre_of: CentreOf,
    /// Whether the actuator/speed limits apply.
    pub saturation: bool,
    /// How fast a new formation is approached during a mission.
    #[serde(default)]
    pub slew: FormationSlew,
    /// What s multiplies in eq 48 (Cases 1 and 2; Case 3 keeps the force).
    #[serde(default)]
    pub rho_regressor: RhoRegressor,
    /// The least |regressor| (N) for which eq 48 adapts an axis (Cases 1 and 2); 0, the
    /// paper's: always. See [`RhoRegressor`] for why an unexcited axis drifts.
    #[serde(default)]
    pub rho_excitation_n: f64,
}

/// The regressor of eq 48, d(rhohat)/dt = G_rho s ⊙ (regressor) - S_rho (rhohat - rho_0).
///
/// Eq 45's force answers s itself (its -k2 m s / rhohat term), so wherever s is noisy
/// (measured velocity, a delayed sample carried forward) s ⊙ F has a mean of about
/// -G_rho k2 m Var(s) / rhohat per axis with no fault at all: on an axis with little other
/// force (the lateral axes of a hover) rhohat falls until the leak holds it.
/// `Feedforward` takes that term out. Lyapunov's derivative of eq 45's analysis then keeps
/// rhotilde s (F - regressor) = -k2 m s^2 rhotilde / rhohat, which with the law's own
/// -k2 m s^2 is -k2 m (rho / rhohat) s^2 <= 0 (rhohat stays in [rho_min, rho_max] > 0):
/// the same bound with the gain k2 scaled by rho / rhohat.
///
/// What `Feedforward` keeps still answers the errors: eq 45's -r z / rhohat and the filtered
/// reference's m dalpha_f/dt / rhohat (eq 41's -K1 Psi^-1 z inside). Where that is all an
/// axis commands (the lateral axes of a hover), the regressor is feedback of the same noise
/// as s and their product still has a negative mean, which drives rhohat down slowly and
/// faster as it falls (a smaller rhohat, a stiffer loop). With
/// [`FormationConfig::rho_excitation_n`] an axis whose |regressor| is below that force is
/// not adapted (the leak still acts): its efficiency is not identifiable from noise.
/// Lyapunov's derivative then keeps s rhotilde (regressor) on such an axis, at most
/// |s| |rhotilde| rho_excitation_n with rhotilde bounded by the projection: s is
/// ultimately bounded, as with a dead zone, instead of converging.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RhoRegressor {
    /// The applied force F, as the paper writes eq 48.
    #[default]
    Force,
    /// F + k2 m s / rhohat: the applied force less its feedback on s.
    Feedforward,
}

/// Rate limits of a formation change (m/s): offsets (each Delta_i along its planned way,
/// `crate::transition`, and the UAV's horizontal offset, as vectors) and the UAV's altitude
/// move toward their new values at most this fast, and their rate is fed forward to the
/// laws, so that a change is a ramp the vehicles follow, not a step that saturates them.
/// The boats' rate is twice the UAV's by default: the reference slows for the boats'
/// transitions (`crate::formation`'s pace), and nothing slows for the copter's glide, which
/// its horizontal loop lags by about its speed over K1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FormationSlew {
    /// The boats' offsets, each along its planned way (m/s).
    pub offset_m_s: f64,
    /// The UAV's horizontal offset, and its glide from one centre of the boats to the next
    /// when a boat leaves or rejoins (m/s).
    pub uav_m_s: f64,
    pub altitude_m_s: f64,
    /// How fast the formation's fastest slot changes speed when the reference slows for a
    /// transition and speeds up after it (m/s^2; `crate::formation`'s pace).
    pub pace_m_s2: f64,
}

impl Default for FormationSlew {
    fn default() -> Self {
        Self {
            offset_m_s: 1.0,
            uav_m_s: 0.5,
            altitude_m_s: 0.5,
            pace_m_s2: 0.2,
        }
    }
}

impl FormationConfig {
    /// The paper's experiment (section 5) in the given profile and case, limits off.
    pub fn paper(profile: Profile, case: UavCase) -> Self {
        Self {
            profile,
            case,
            reference: Reference::paper(),
            offsets: vec![
                Vector2::new(0.0, 0.0),
                Vector2::new(1.5, 0.0),
                Vector2::new(-1.5, 0.0),
                Vector2::new(0.0, 1.0),
            ],
            axes: OffsetAxes::Earth,
            min_separation: 0.0,
            detour: false,
            follower_target: FollowerTarget::Measured,
            usv_model: UsvModel::default(),
            usv_gains: UsvGains::default(),
            observer_gains: PredictionObserverGains::default(),
            usv_limits: UsvLimits::default(),
            usv_output: UsvOutput::Force,
            lookahead: LookaheadParams::default(),
            uav_model: UavModel::default(),
            uav_gains: UavGains::default(),
            smc_gains: SmcGains::default(),
            funnel: FunnelParams::default(),
            uav_limits: UavLimits::default(),
            uav_offset: Vector2::zeros(),
            altitude: 5.0,
            centre_of: CentreOf::All,
            saturation: false,
            slew: FormationSlew::default(),
            rho_regressor: RhoRegressor::Force,
            rho_excitation_n: 0.0,
        }
    }
}
