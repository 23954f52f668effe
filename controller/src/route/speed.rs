//! The route's speed profile: trapezoidal over the path's length, from rest at the first
//! waypoint to rest at the last, each segment at most its cap, the speed changing at a
//! bounded acceleration.

use serde::{Deserialize, Serialize};

use super::Segment;

/// A piece of the speed profile: constant acceleration from `t0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(super) struct Piece {
    pub t0: f64,
    pub s0: f64,
    pub v0: f64,
    pub a: f64,
}

/// The trapezoidal speed profile over `segments` at acceleration `accel`, from rest to rest:
/// the pieces of constant acceleration in time order, and a last entry at the end (its t0
/// the route's duration).
pub(super) fn speed_profile(segments: &[Segment], accel: f64) -> Vec<Piece> {
    let n = segments.len();
    // Speeds at the segments' boundaries: 0 at both ends, at most the lower cap of the two
    // segments that meet; then what the acceleration allows forwards and backwards.
    let mut b = vec![0.0; n + 1];
    for i in 1..n {
        b[i] = segments[i - 1].speed_cap.min(segments[i].speed_cap);
    }
    for i in 1..=n {
        let reach = (b[i - 1] * b[i - 1] + 2.0 * accel * segments[i - 1].length).sqrt();
        b[i] = b[i].min(reach);
    }
    for i in (0..n).rev() {
        let reach = (b[i + 1] * b[i + 1] + 2.0 * accel * segments[i].length).sqrt();
        b[i] = b[i].min(reach);
    }
    let mut pieces = Vec::with_capacity(3 * n + 1);
    let (mut t, mut s) = (0.0, 0.0);
    let mut push = |pieces: &mut Vec<Piece>, v0: f64, v1: f64, d: f64| {
        if d <= 0.0 {
            return;
        }
        let a = (v1 * v1 - v0 * v0) / (2.0 * d);
        let dur = if a.abs() > 1e-12 {
            (v1 - v0) / a
        } else if v0 > 0.0 {
            d / v0
        } else {
            return;
        };
        pieces.push(Piece {
            t0: t,
            s0: s,
            v0,
            a,
        });
        t += dur;
        s += d;
    };
    for (i, g) in segments.iter().enumerate() {
        let (v0, v1, cap, len) = (b[i], b[i + 1], g.speed_cap, g.length);
        let peak = cap.min(((2.0 * accel * len + v0 * v0 + v1 * v1) / 2.0).sqrt());
        let up = ((peak * peak - v0 * v0) / (2.0 * accel)).max(0.0);
        let down = ((peak * peak - v1 * v1) / (2.0 * accel)).max(0.0);
        let cruise = (len - up - down).max(0.0);
        push(&mut pieces, v0, peak, up);
        push(&mut pieces, peak, peak, cruise);
        push(&mut pieces, peak, v1, down);
    }
    pieces.push(Piece {
        t0: t,
        s0: s,
        v0: 0.0,
        a: 0.0,
    });
    pieces
}
