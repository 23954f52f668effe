//! The error transformation of eqs 35-40: eps = e - Y, xi = eps / p,
//! z = 0.5 ln((delta + xi)/(delta - xi)), r = delta / (p (delta^2 - xi^2)).

use nalgebra::Vector3;

/// The guard of docs/control.md (**R**): |xi| is clipped below delta (1 - XI_GUARD).
pub const XI_GUARD: f64 = 1e-6;

/// Eq 36: logarithmic error transform, z = 0.5 ln((delta + xi)/(delta - xi)) = atanh(xi/delta).
#[inline]
pub fn log_transform(xi: f64, delta: f64) -> f64 {
    0.5 * ((delta + xi) / (delta - xi)).ln()
}

/// Inverse of eq 36: xi = delta tanh(z).
#[inline]
pub fn inverse_log_transform(z: f64, delta: f64) -> f64 {
    delta * z.tanh()
}

/// Eq 38: r = dz/d(xi) / p = delta / (p (delta^2 - xi^2)).
#[inline]
pub fn jacobian(xi: f64, p: f64, delta: f64) -> f64 {
    delta / (p * (delta * delta - xi * xi))
}

/// The transformed error of one step, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Transformed {
    /// eps = e - Y (eq 35).
    pub eps: Vector3<f64>,
    /// xi = eps / p, after the guard.
    pub xi: Vector3<f64>,
    /// z (eq 36).
    pub z: Vector3<f64>,
    /// The diagonal of Psi (eqs 38, 40).
    pub r: Vector3<f64>,
    /// Pi = eps (dp/dt) / p (eq 40).
    pub pi: Vector3<f64>,
    /// Number of axes whose |xi| the guard clipped this step.
    pub clipped: u32,
}

/// Eqs 35-40 with the guard: clips |xi| below delta (1 - 1e-6) and counts the clips.
pub fn transform(
    e: &Vector3<f64>,
    path: &Vector3<f64>,
    p: &Vector3<f64>,
    dp: &Vector3<f64>,
    delta: f64,
) -> Transformed {
    let eps = e - path;
    let lim = delta * (1.0 - XI_GUARD);
    let mut out = Transformed {
        eps,
        ..Default::default()
    };
    for k in 0..3 {
        let raw = eps[k] / p[k];
        let xi = if raw.is_nan() {
            0.0
        } else {
            raw.clamp(-lim, lim)
        };
        if raw.is_nan() || raw.abs() > lim {
            out.clipped += 1;
        }
        out.xi[k] = xi;
        out.z[k] = log_transform(xi, delta);
        out.r[k] = jacobian(xi, p[k], delta);
        out.pi[k] = eps[k] * dp[k] / p[k];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_hand_values() {
        // xi = 0.5, delta = 1: z = 0.5 ln 3.
        assert!((log_transform(0.5, 1.0) - 0.5 * 3f64.ln()).abs() < 1e-15);
        assert_eq!(log_transform(0.0, 1.0), 0.0);
        assert!((log_transform(-0.5, 1.0) + 0.5 * 3f64.ln()).abs() < 1e-15);
        // r = 1 / (p (1 - 0.25)) with p = 2: 2/3.
        assert!((jacobian(0.5, 2.0, 1.0) - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn inverse_undoes_the_transform() {
        for &delta in &[0.5, 1.0] {
            for &xi in &[-0.99, -0.3, 0.0, 0.2, 0.7] {
                let xi = xi * delta;
                let back = inverse_log_transform(log_transform(xi, delta), delta);
                assert!((back - xi).abs() < 1e-12, "delta={delta} xi={xi}");
            }
        }
    }

    #[test]
    fn jacobian_is_the_derivative_over_p() {
        let (p, delta, xi) = (0.8, 1.0, 0.4);
        let h = 1e-7;
        let fd = (log_transform(xi + h, delta) - log_transform(xi - h, delta)) / (2.0 * h);
        assert!((fd / p - jacobian(xi, p, delta)).abs() < 1e-6);
    }

    #[test]
    fn guard_clips_and_counts() {
        let t = transform(
            &Vector3::new(2.0, 0.1, -5.0),
            &Vector3::zeros(),
            &Vector3::new(1.0, 1.0, 1.0),
            &Vector3::zeros(),
            1.0,
        );
        assert_eq!(t.clipped, 2);
        assert!(t.z.iter().all(|z| z.is_finite()));
        assert!((t.xi.x - (1.0 - XI_GUARD)).abs() < 1e-15);
        assert!(t.z.x > 7.0 && t.z.z < -7.0);
    }

    #[test]
    fn pi_hand_value() {
        let t = transform(
            &Vector3::new(0.4, 0.0, 0.0),
            &Vector3::new(0.1, 0.0, 0.0),
            &Vector3::new(1.5, 1.0, 1.0),
            &Vector3::new(-0.6, 0.0, 0.0),
            1.0,
        );
        assert!((t.pi.x - 0.3 * -0.6 / 1.5).abs() < 1e-15);
        assert!((t.eps.x - 0.3).abs() < 1e-15);
    }
}
