//! A corner's turn: its curvature rises from zero to 1 / R and back,
//! kappa(s) = sin^2(pi s / L) / R over its length L = 2 theta R for a turn of theta; its
//! heading is the curvature integrated (closed form), its position the heading integrated
//! (a table, Gauss-Legendre within each step, cubic Hermite between).

use nalgebra::Vector2;

use super::dir_of;

/// The longest step of a turn's position table (m).
const TABLE_STEP_M: f64 = 0.25;

/// The heading change of a turn of `radius` and `length` (turn sign +1) at `s` from its
/// start: the integral of sin^2(pi s / L) / R.
pub(super) fn turn_heading(s: f64, length: f64, radius: f64) -> f64 {
    (s / 2.0
        - length / (4.0 * std::f64::consts::PI) * (2.0 * std::f64::consts::PI * s / length).sin())
        / radius
}

/// The positions of a turn of `radius`, `length`, sign `turn`, in its own axes, every
/// length / steps: its tangent integrated by 5-point Gauss-Legendre within each step.
pub(super) fn turn_table(radius: f64, length: f64, turn: f64) -> Vec<Vector2<f64>> {
    const X: [f64; 5] = [
        -0.906_179_845_938_664,
        -0.538_469_310_105_683,
        0.0,
        0.538_469_310_105_683,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.236_926_885_056_189,
        0.478_628_670_499_366,
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
    ];
    let steps = ((length / TABLE_STEP_M).ceil() as usize).max(16);
    let h = length / steps as f64;
    let mut table = Vec::with_capacity(steps + 1);
    let mut p = Vector2::zeros();
    table.push(p);
    for k in 0..steps {
        let mid = (k as f64 + 0.5) * h;
        for (x, w) in X.iter().zip(W) {
            let s = mid + x * h / 2.0;
            p += dir_of(turn * turn_heading(s, length, radius)) * (w * h / 2.0);
        }
        table.push(p);
    }
    table
}

/// How far before the corner a turn of `theta` (rad, > 0) and radius 1 starts (and after
/// it ends): the symmetric turn's end E in its own axes lies on the outgoing leg, so the
/// corner is at (t, 0) with E = (t, 0) + t (cos theta, sin theta).
pub(super) fn unit_tangent_length(theta: f64) -> f64 {
    let length = 2.0 * theta;
    let table = turn_table(1.0, length, 1.0);
    let end = table[table.len() - 1];
    end.x / (1.0 + theta.cos())
}

/// A turn's point at `local` m from its start (its `table`, `length`, `radius`, sign
/// `turn`): its position in the turn's own axes, its heading from the start, its curvature
/// and the curvature's rate.
pub(super) fn turn_point(
    local: f64,
    length: f64,
    radius: f64,
    turn: f64,
    table: &[Vector2<f64>],
) -> (Vector2<f64>, f64, f64, f64) {
    let pi = std::f64::consts::PI;
    let l = length;
    let rel = turn * turn_heading(local, l, radius);
    let (sn, cs) = (pi * local / l).sin_cos();
    let kappa = turn * sn * sn / radius;
    let dkappa = turn * 2.0 * sn * cs * pi / (l * radius);
    // Cubic Hermite between the table's points, with the exact tangents.
    let steps = table.len() - 1;
    let h = l / steps as f64;
    let j = ((local / h) as usize).min(steps - 1);
    let u = (local - j as f64 * h) / h;
    let t0 = dir_of(turn * turn_heading(j as f64 * h, l, radius));
    let t1 = dir_of(turn * turn_heading((j + 1) as f64 * h, l, radius));
    let (u2, u3) = (u * u, u * u * u);
    let q = table[j] * (2.0 * u3 - 3.0 * u2 + 1.0)
        + t0 * (h * (u3 - 2.0 * u2 + u))
        + table[j + 1] * (-2.0 * u3 + 3.0 * u2)
        + t1 * (h * (u3 - u2));
    (q, rel, kappa, dkappa)
}
