//! sig^a(x) = |x|^a sgn(x) (notation of eq 15) and its time derivative; the laws'
//! finiteness check ([`all_finite`]).

use nalgebra::SVector;

/// b^a for b >= 0. The exponents of mu = 0.5 (the paper's, and every exponent derived from
/// them here: 1 +- mu, 1 +- mu/2, 2 beta - 1, (a - 1)/2, (a - 3)/2) are multiples of 1/4,
/// computed with square roots: `powf` costs about 20 ns and was the cost of a formation step
/// (docs/performance.md). Any other exponent falls back to `powf`.
#[inline]
pub fn pow_abs(b: f64, a: f64) -> f64 {
    let q = |b: f64| b.sqrt().sqrt();
    match a {
        1.0 => b,
        0.5 => b.sqrt(),
        1.5 => b * b.sqrt(),
        0.25 => q(b),
        0.75 => b.sqrt() * q(b),
        1.25 => b * q(b),
        -0.25 => 1.0 / q(b),
        -0.5 => 1.0 / b.sqrt(),
        -1.25 => 1.0 / (b * q(b)),
        2.0 => b * b,
        _ => b.powf(a),
    }
}

/// Eq 15 notation: sig^a(x) = |x|^a sgn(x); sig^a(0) = 0.
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        pow_abs(x.abs(), a).copysign(x)
    }
}

/// Whether every value is finite, with one branch: x * 0 is a zero for a finite x and NaN
/// for an infinite or NaN one, so the sum is zero exactly when all are finite.
#[inline]
pub fn all_finite(xs: &[f64]) -> bool {
    xs.iter().fold(0.0, |acc, x| acc + x * 0.0) == 0.0
}

/// sgn(x) with sgn(0) = 0.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// d/dt sig^a(x) for a signal x with derivative `dx`.
///
/// For a >= 1 it is a |x|^(a-1) dx, continuous. For a < 1 it is singular at x = 0; docs/control.md
/// (**R**, "its derivative is needed by eq 25 and never defined") regularises it to
/// a (x^2 + eps^2)^((a-1)/2) dx.
#[inline]
pub fn sig_dot(x: f64, dx: f64, a: f64, eps: f64) -> f64 {
    if a >= 1.0 {
        a * pow_abs(x.abs(), a - 1.0) * dx
    } else {
        a * pow_abs(x * x + eps * eps, 0.5 * (a - 1.0)) * dx
    }
}

/// A smooth sig^a for a < 1 (improved profile): x (x^2 + eps^2)^((a-1)/2).
///
/// Rationale: sig^a with a < 1 has an infinite slope at 0, so sampled at dt it settles into a
/// limit cycle of amplitude about (k dt / 2)^(1/(1-a)) (docs/results.md, claim 1, gives the
/// figures at the paper's gains). Inside |x| < eps this form is linear with the finite slope eps^(a-1); outside
/// it equals sig^a to within a relative (eps/x)^2. For a >= 1 it is [`sig`].
#[inline]
pub fn sig_smooth(x: f64, a: f64, eps: f64) -> f64 {
    if a >= 1.0 {
        sig(x, a)
    } else {
        x * pow_abs(x * x + eps * eps, 0.5 * (a - 1.0))
    }
}

/// The exact time derivative of [`sig_smooth`]:
/// (x^2 + eps^2)^((a-3)/2) (a x^2 + eps^2) dx.
#[inline]
pub fn sig_smooth_dot(x: f64, dx: f64, a: f64, eps: f64) -> f64 {
    if a >= 1.0 {
        sig_dot(x, dx, a, eps)
    } else {
        let q = x * x + eps * eps;
        pow_abs(q, 0.5 * (a - 3.0)) * (a * x * x + eps * eps) * dx
    }
}

/// Element-wise [`sig`].
#[inline]
pub fn sig_v<const N: usize>(x: &SVector<f64, N>, a: f64) -> SVector<f64, N> {
    x.map(|xi| sig(xi, a))
}

/// Element-wise [`sig_dot`].
#[inline]
pub fn sig_dot_v<const N: usize>(
    x: &SVector<f64, N>,
    dx: &SVector<f64, N>,
    a: f64,
    eps: f64,
) -> SVector<f64, N> {
    x.zip_map(dx, |xi, dxi| sig_dot(xi, dxi, a, eps))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn fast_powers_match_powf() {
        for &a in &[
            1.0, 0.5, 1.5, 0.25, 0.75, 1.25, -0.25, -0.5, -1.25, 2.0, 0.3,
        ] {
            for &b in &[1e-12, 1e-3, 0.2, 1.0, 7.5, 1e6] {
                let (f, p) = (pow_abs(b, a), b.powf(a));
                assert!(
                    (f - p).abs() <= 4.0 * f64::EPSILON * p.abs(),
                    "b={b} a={a}: {f} vs {p}"
                );
            }
        }
        assert_eq!(pow_abs(0.0, 1.5), 0.0);
    }

    #[test]
    fn all_finite_is_every_is_finite() {
        assert!(all_finite(&[]));
        assert!(all_finite(&[
            0.0,
            -0.0,
            1e308,
            -1e308,
            1e308,
            f64::MIN_POSITIVE
        ]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!all_finite(&[1.0, bad, 2.0]));
            assert!(!all_finite(&[bad]));
        }
        assert!(!all_finite(&[f64::INFINITY, f64::NEG_INFINITY]));
    }

    #[test]
    fn sig_hand_values() {
        assert_eq!(sig(4.0, 0.5), 2.0);
        assert_eq!(sig(-4.0, 0.5), -2.0);
        assert_eq!(sig(4.0, 1.5), 8.0);
        assert_eq!(sig(-0.25, 1.5), -0.125);
        assert_eq!(sig(0.0, 0.5), 0.0);
        assert_eq!(sig(0.0, 1.5), 0.0);
        assert_eq!(sig(-3.0, 1.0), -3.0);
        assert_eq!(sgn(-0.0), 0.0);
    }

    #[test]
    fn sig_dot_hand_values() {
        // a = 1.5: 1.5 |4|^0.5 * 2 = 6.
        assert_eq!(sig_dot(4.0, 2.0, 1.5, 1e-3), 6.0);
        assert_eq!(sig_dot(-4.0, 2.0, 1.5, 1e-3), 6.0);
        // a = 0.5 at x = 0: 0.5 (eps^2)^(-1/4) dx = 0.5 / sqrt(eps) dx.
        let eps: f64 = 1e-3;
        assert!((sig_dot(0.0, 1.0, 0.5, eps) - 0.5 / eps.sqrt()).abs() < 1e-9);
        // a = 0.5 away from zero: close to the exact 0.5 |x|^-0.5 dx.
        let exact = 0.5 / 4f64.sqrt() * 3.0;
        assert!((sig_dot(4.0, 3.0, 0.5, eps) - exact).abs() < 1e-6);
    }

    #[test]
    fn sig_dot_matches_finite_difference_of_sig() {
        let h = 1e-6;
        for &a in &[0.5, 0.75, 1.25, 1.5] {
            for &x in &[-2.0, -0.3, 0.4, 3.0] {
                let fd = (sig(x + h, a) - sig(x - h, a)) / (2.0 * h);
                let an = sig_dot(x, 1.0, a, 1e-9);
                assert!((fd - an).abs() < 1e-5, "a={a} x={x} fd={fd} an={an}");
            }
        }
    }

    #[test]
    fn smooth_sig_hand_values_and_derivative() {
        let eps = 1e-3;
        // At x = 0 the slope is eps^(a-1): 1e-3^-0.5 = 31.62...
        assert!((sig_smooth_dot(0.0, 1.0, 0.5, eps) - 1e-3f64.powf(-0.5)).abs() < 1e-9);
        // Far from zero it is sig^a.
        assert!((sig_smooth(4.0, 0.5, eps) - 2.0).abs() < 1e-6);
        assert!((sig_smooth(-4.0, 0.5, eps) + 2.0).abs() < 1e-6);
        assert_eq!(sig_smooth(3.0, 1.5, eps), sig(3.0, 1.5));
        let h = 1e-9;
        for &x in &[-0.01, -1e-4, 0.0, 2e-4, 0.3] {
            let fd = (sig_smooth(x + h, 0.5, eps) - sig_smooth(x - h, 0.5, eps)) / (2.0 * h);
            let an = sig_smooth_dot(x, 1.0, 0.5, eps);
            assert!(
                (fd - an).abs() < 1e-4 * an.abs().max(1.0),
                "x={x} fd={fd} an={an}"
            );
        }
    }

    #[test]
    fn vector_forms_are_element_wise() {
        let x = Vector2::new(4.0, -9.0);
        assert_eq!(sig_v(&x, 0.5), Vector2::new(2.0, -3.0));
        let d = sig_dot_v(&x, &Vector2::new(1.0, 1.0), 1.5, 1e-3);
        assert_eq!(d, Vector2::new(3.0, 4.5));
    }
}
