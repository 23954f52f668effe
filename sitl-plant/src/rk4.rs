//! Classical fourth-order Runge-Kutta over a fixed-size state vector.
//!
//! The plant integrates every vehicle with this scheme (spec, "The paper's experiment": "plant
//! integrated by RK4"). Inputs are held over the step by the caller (zero-order hold); the
//! right-hand side receives the stage time so that time-varying disturbances are evaluated at
//! t, t + dt/2 and t + dt. Nothing is allocated: the state is a stack `SVector`.

use nalgebra::SVector;

/// One classical RK4 step of dx/dt = f(t, x) from (t, x) over dt.
///
/// x(t + dt) = x + dt/6 (k1 + 2 k2 + 2 k3 + k4), with k1 = f(t, x),
/// k2 = f(t + dt/2, x + dt/2 k1), k3 = f(t + dt/2, x + dt/2 k2), k4 = f(t + dt, x + dt k3).
pub fn rk4_step<const N: usize, F>(
    t: f64,
    x: &SVector<f64, N>,
    dt: f64,
    mut f: F,
) -> SVector<f64, N>
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    rk4_stages(t, x, dt, |_, ts, xs| f(ts, xs))
}

/// [`rk4_step`] whose right-hand side also receives the index of its stage time among the
/// three distinct ones (0: t, 1: t + dt/2, 2: t + dt), so that time-varying inputs sampled
/// once per stage time can be looked up instead of evaluated again.
pub fn rk4_stages<const N: usize, F>(
    t: f64,
    x: &SVector<f64, N>,
    dt: f64,
    mut f: F,
) -> SVector<f64, N>
where
    F: FnMut(usize, f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    let h2 = 0.5 * dt;
    let k1 = f(0, t, x);
    let k2 = f(1, t + h2, &(x + k1 * h2));
    let k3 = f(1, t + h2, &(x + k2 * h2));
    let k4 = f(2, t + dt, &(x + k3 * dt));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SVector, Vector1, Vector2};

    #[test]
    fn exponential_decay_matches_exp_to_1e_10() {
        let dt = 0.01;
        let mut x = Vector1::new(1.0);
        let mut t = 0.0;
        for _ in 0..100 {
            x = rk4_step(t, &x, dt, |_, x| -x);
            t += dt;
            let err = (x[0] - (-t).exp()).abs();
            assert!(err < 1e-10, "t = {t}, err = {err}");
        }
    }

    #[test]
    fn stage_times_are_passed() {
        // dx/dt = t^3 has the solution t^4 / 4; RK4 on f(t) is Simpson, exact for cubics.
        let mut x = SVector::<f64, 1>::zeros();
        let dt = 0.1;
        let mut t = 0.0;
        for _ in 0..10 {
            x = rk4_step(t, &x, dt, |t, _| SVector::<f64, 1>::new(t * t * t));
            t += dt;
        }
        assert!((x[0] - t.powi(4) / 4.0).abs() < 1e-12);
    }

    #[test]
    fn harmonic_oscillator_conserves_energy_closely() {
        let mut x = Vector2::new(1.0, 0.0);
        for i in 0..1000 {
            x = rk4_step(i as f64 * 0.01, &x, 0.01, |_, x| Vector2::new(x[1], -x[0]));
        }
        assert!((x.norm_squared() - 1.0).abs() < 1e-9);
    }
}
