//! A slot's motion: its offset from the reference in the formation's axes, turned by the
//! reference's heading in the leader's axes, with the rotation's terms in its derivatives.

use nalgebra::{Matrix2, Vector2};

use crate::config::OffsetAxes;
use crate::reference::HeadingSample;
use crate::transition::OffsetSample;

/// A slot's displacement w = A(psi) O from the reference and its first three derivatives.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SlotMotion {
    pub w: Vector2<f64>,
    pub dw: Vector2<f64>,
    pub ddw: Vector2<f64>,
    pub dddw: Vector2<f64>,
}

/// J X: X turned by +90 degrees in the (x, y) plane.
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// R(psi): the leader's axes (ahead, right) to north and east.
pub(super) fn rot(psi: f64) -> Matrix2<f64> {
    let (s, c) = psi.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// The displacement of an offset `o` (with its rate and acceleration) in `axes`, turned by
/// the heading `h`. With R' = psi' R J: w' = R X1, X1 = psi' J O + dO/dt; w'' = R X2,
/// X2 = psi' J X1 + dX1/dt; w''' = R X3 likewise (the heading's third derivative and the
/// offset's third are taken as zero).
pub(super) fn slot_motion(axes: OffsetAxes, o: &OffsetSample, h: &HeadingSample) -> SlotMotion {
    match axes {
        OffsetAxes::Earth => SlotMotion {
            w: o.o,
            dw: o.rate,
            ddw: o.acc,
            dddw: Vector2::zeros(),
        },
        OffsetAxes::Leader => {
            let (w1, w2) = (h.dpsi, h.ddpsi);
            let x1 = perp(o.o) * w1 + o.rate;
            let dx1 = perp(o.o) * w2 + perp(o.rate) * w1 + o.acc;
            let x2 = perp(x1) * w1 + dx1;
            let ddx1 = perp(o.rate) * (2.0 * w2) + perp(o.acc) * w1;
            let dx2 = perp(x1) * w2 + perp(dx1) * w1 + ddx1;
            let x3 = perp(x2) * w1 + dx2;
            let r = rot(h.psi);
            SlotMotion {
                w: r * o.o,
                dw: r * x1,
                ddw: r * x2,
                dddw: r * x3,
            }
        }
    }
}
