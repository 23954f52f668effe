//! sig^a(x) = |x|^a sgn(x) (notation of eq 15) and its time derivative.

use nalgebra::SVector;

/// Eq 15 notation: sig^a(x) = |x|^a sgn(x); sig^a(0) = 0.
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        x.abs().powf(a).copysign(x)
    }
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
/// For a >= 1 it is a |x|^(a-1) dx, continuous. For a < 1 it is singular at x = 0; the spec
/// (**R**, "its derivative is needed by eq 25 and never defined") regularises it to
/// a (x^2 + eps^2)^((a-1)/2) dx.
#[inline]
pub fn sig_dot(x: f64, dx: f64, a: f64, eps: f64) -> f64 {
    if a >= 1.0 {
        a * x.abs().powf(a - 1.0) * dx
    } else {
        a * (x * x + eps * eps).powf(0.5 * (a - 1.0)) * dx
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
    fn vector_forms_are_element_wise() {
        let x = Vector2::new(4.0, -9.0);
        assert_eq!(sig_v(&x, 0.5), Vector2::new(2.0, -3.0));
        let d = sig_dot_v(&x, &Vector2::new(1.0, 1.0), 1.5, 1e-3);
        assert_eq!(d, Vector2::new(3.0, 4.5));
    }
}
