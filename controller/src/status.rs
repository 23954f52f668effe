//! The controllers' internal signals of one step, for logging, metrics, the dashboard and replay.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// One USV's loop signals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvStatus {
    /// Desired point p_di (m).
    pub p_d: Vector2<f64>,
    /// Position error e_p = p_i - p_di (eq 19) (m).
    pub e_p: Vector2<f64>,
    /// Velocity error e_v = [u, v] - v_d (eq 24) (m/s).
    pub e_v: Vector2<f64>,
    /// Heading error wrap(psi - psi_d) (rad).
    pub e_psi: f64,
    /// Position-loop disturbance estimate dhat_p (m/s).
    pub d_hat_p: Vector2<f64>,
    /// Velocity/yaw-loop disturbance estimate dhat_v = [u, v, r] (an acceleration, M^-1 delta).
    pub d_hat_v: Vector3<f64>,
    /// Force before the limits (N, N, N m).
    pub tau_unsat: Vector3<f64>,
    /// True when any limit clipped this step's command.
    pub saturated: bool,
}

/// The UAV's prescribed-performance signals (Case 3 fills the same fields against the same
/// funnel, which it does not use).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavStatus {
    /// Time since the funnel (re)started (s).
    pub t_funnel: f64,
    /// Target point [p_c + Delta_xy; H_d] (m).
    pub target: Vector3<f64>,
    /// Tracking error e (eq 30) (m).
    pub e: Vector3<f64>,
    /// Evolution path Y (eq 34) (m).
    pub path: Vector3<f64>,
    /// eps = e - Y (eq 35) (m).
    pub eps: Vector3<f64>,
    /// Funnel p(t) (eq 32) (m).
    pub funnel: Vector3<f64>,
    /// Transformed error z (eq 36).
    pub z: Vector3<f64>,
    /// Velocity error s = v - alpha_f (eq 44), or the sliding variable of Case 3 (m/s).
    pub s: Vector3<f64>,
    pub rho_hat: Vector3<f64>,
    pub c_hat: Vector3<f64>,
    pub d_hat: Vector3<f64>,
    /// Force before the limits (N).
    pub force_unsat: Vector3<f64>,
    pub saturated: bool,
    /// Guard clips of |xi| below delta since the start: each one is a funnel violation.
    pub clips: u64,
    /// Improved profile: times the funnel and path were re-anchored at the current error
    /// because |eps_k| / p_k reached the re-anchoring bound (see `UavController`).
    #[serde(default)]
    pub reanchors: u64,
}

/// Everything the formation controller reports of one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct FormationStatus {
    pub usvs: Vec<UsvStatus>,
    pub uav: UavStatus,
}
