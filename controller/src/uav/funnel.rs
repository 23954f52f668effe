//! The performance function ("funnel") of eqs 32-33 and the evolution path of eq 34.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::FunnelParams;

/// Eqs 32-33: p_k(t) = (p0_k - pinf_k) ((T_f - t)/T_f)^2 + pinf_k for t <= T_f, pinf_k after.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Funnel {
    pub p0: Vector3<f64>,
    pub p_inf: Vector3<f64>,
    pub t_f: f64,
}

impl Funnel {
    /// p0_k = max(p0_scale |e_k(0)|, p0_min) (**R**, docs/control.md: the floor keeps p0_z > 0 when
    /// e_z(0) = 0), and never below pinf_k so that p stays non-increasing.
    pub fn new(e0: &Vector3<f64>, params: &FunnelParams) -> Self {
        let p0 = e0.zip_map(&params.p_inf, |e, pinf| {
            (params.p0_scale * e.abs()).max(params.p0_min).max(pinf)
        });
        Self {
            p0,
            p_inf: params.p_inf,
            t_f: params.t_f,
        }
    }

    /// Eq 32: p(t) and dp/dt at time `t` since the funnel started.
    pub fn eval(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        if t >= self.t_f {
            return (self.p_inf, Vector3::zeros());
        }
        let t = t.max(0.0);
        let rem = (self.t_f - t) / self.t_f;
        let span = self.p0 - self.p_inf;
        (
            span * (rem * rem) + self.p_inf,
            span * (-2.0 * rem / self.t_f),
        )
    }
}

/// Eq 34: Y_k(t) = e_k(0) (1 - t/T_c)^n for t <= T_c, 0 after.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvolutionPath {
    pub e0: Vector3<f64>,
    pub t_c: f64,
    pub n: i32,
}

impl EvolutionPath {
    pub fn new(e0: &Vector3<f64>, params: &FunnelParams) -> Self {
        Self {
            e0: *e0,
            t_c: params.t_c,
            n: params.n,
        }
    }

    /// Y, dY/dt and d^2Y/dt^2 at time `t` since the path started. With n = 2 the path is C1,
    /// not C2, at T_c (a known defect of the paper, see docs/control.md).
    pub fn eval(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        if t >= self.t_c {
            return (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        }
        let t = t.max(0.0);
        let n = f64::from(self.n);
        let q = 1.0 - t / self.t_c;
        (
            self.e0 * q.powi(self.n),
            self.e0 * (-n / self.t_c * q.powi(self.n - 1)),
            self.e0 * (n * (n - 1.0) / (self.t_c * self.t_c) * q.powi(self.n - 2)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> FunnelParams {
        FunnelParams::default()
    }

    #[test]
    fn funnel_hand_values() {
        let f = Funnel::new(&Vector3::new(2.0, -1.0, 0.0), &params());
        // p0 = [3, 1.5, 0.5 (floor)], pinf = [0.05, 0.05, 0.1], T_f = 3.
        assert_eq!(f.p0, Vector3::new(3.0, 1.5, 0.5));
        let (p, dp) = f.eval(0.0);
        assert!((p - f.p0).norm() < 1e-12);
        assert!((dp.x - (-2.0 * 2.95 / 3.0)).abs() < 1e-12);
        // t = 1.5: rem = 0.5, p = 2.95 * 0.25 + 0.05.
        let (p, dp) = f.eval(1.5);
        assert!((p.x - (2.95 * 0.25 + 0.05)).abs() < 1e-12);
        assert!((dp.x - (-2.0 * 2.95 * 0.5 / 3.0)).abs() < 1e-12);
        let (p, dp) = f.eval(3.0);
        assert_eq!(p, f.p_inf);
        assert_eq!(dp, Vector3::zeros());
        let (p, _) = f.eval(100.0);
        assert_eq!(p, f.p_inf);
    }

    #[test]
    fn path_hand_values_and_derivatives() {
        let y = EvolutionPath::new(&Vector3::new(3.0, 0.0, -1.0), &params());
        let (v, d, dd) = y.eval(0.0);
        assert_eq!(v, Vector3::new(3.0, 0.0, -1.0));
        // dY(0) = -n e0 / T_c = -2 e0 / 3; d2Y = n (n-1) e0 / T_c^2 = 2 e0 / 9.
        assert!((d - Vector3::new(-2.0, 0.0, 2.0 / 3.0)).norm() < 1e-12);
        assert!((dd - Vector3::new(2.0 / 3.0, 0.0, -2.0 / 9.0)).norm() < 1e-12);
        let (v, _, _) = y.eval(1.5);
        assert!((v.x - 0.75).abs() < 1e-12);
        let h = 1e-6;
        let fd = (y.eval(1.0 + h).0 - y.eval(1.0 - h).0) / (2.0 * h);
        assert!((fd - y.eval(1.0).1).norm() < 1e-8);
        // C1 at T_c (value and slope zero), the second derivative jumps (n = 2).
        let (v, d, dd) = y.eval(3.0 - 1e-9);
        assert!(v.norm() < 1e-12 && d.norm() < 1e-8);
        assert!((dd.x - 2.0 / 3.0).abs() < 1e-9);
        assert_eq!(y.eval(3.0).2, Vector3::zeros());
    }
}
