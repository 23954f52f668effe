//! A [`World`] owned by one offline closed loop ([`LoopWorld`]): what a step ends on is kept
//! for the next measurement and the next step's first RK4 stage.
//!
//! Every step ends at the time and state where the next measurement is taken and where the
//! next step's first RK4 stage evaluates the dynamics: the environment at the new time and
//! each boat's sin_cos of its new heading. The plain [`World`] evaluates those twice (once
//! in `measure`, once in `step`); this wrapper evaluates them once, at the end of the step,
//! and hands the same values to both, so a run flies bit for bit as on the plain world.
//!
//! Rationale for a wrapper rather than a cache inside [`World`]: the world's environment and
//! states are public fields that the service changes at run time, and a cache there could go
//! stale. Here the world is private: only [`LoopWorld`]'s own step changes it, right where
//! the kept values are renewed.

use controller::experiment::{FormationPlant, PlantTruth};
use controller::types::{FormationCommand, FormationMeasurement};

use crate::environment::EnvSample;
use crate::world::World;

/// A world flown by one closed loop, with the environment sample and the boats' headings'
/// sin_cos at its current time carried from the step that reached it.
#[derive(Debug, Clone)]
pub struct LoopWorld {
    world: World,
    /// `world.env.sample(world.t)`.
    now: EnvSample,
    /// (sin psi, cos psi) of each USV's current heading, in USV order.
    sin_cos: Vec<(f64, f64)>,
}

impl LoopWorld {
    /// Takes `world` over (its current time and states are where the loop starts).
    pub fn new(world: World) -> Self {
        let now = world.env.sample(world.t);
        let sin_cos = world.usvs.iter().map(|u| u.state.eta.z.sin_cos()).collect();
        Self {
            world,
            now,
            sin_cos,
        }
    }

    /// The world as it is now.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Gives the world back.
    pub fn into_inner(self) -> World {
        self.world
    }
}

impl FormationPlant for LoopWorld {
    fn usv_count(&self) -> usize {
        self.world.usvs.len()
    }

    /// The values of [`World`]'s `measure`, from the carried environment and rotations.
    fn measure(&self, out: &mut FormationMeasurement) {
        let sin_cos = &self.sin_cos;
        self.world.measure_from(&self.now, |i, _| sin_cos[i], out);
    }

    /// The values of [`World`]'s `step`; then the environment and the rotations at the new
    /// time are computed once, for the next measurement and the next step.
    fn step(&mut self, dt: f64, cmd: &FormationCommand) {
        self.world.hold(cmd);
        let sin_cos = &self.sin_cos;
        self.now = self.world.step_from(dt, self.now, |i, _| sin_cos[i]);
        for (sc, usv) in self.sin_cos.iter_mut().zip(&self.world.usvs) {
            *sc = usv.state.eta.z.sin_cos();
        }
    }

    fn truth(&self) -> PlantTruth {
        self.world.uav_truth()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::PaperScenario;
    use controller::types::{FormationCommand, UavCommand, UsvCommand};
    use nalgebra::Vector3;

    fn bits(m: &FormationMeasurement) -> Vec<u64> {
        let mut v = vec![m.t.to_bits()];
        for u in &m.usvs {
            v.extend(
                u.eta
                    .iter()
                    .chain(u.nu.iter())
                    .chain(u.vel_ne.iter())
                    .chain(u.acc_ne.iter())
                    .map(|x| x.to_bits()),
            );
        }
        v.extend(m.uav.p.iter().chain(m.uav.v.iter()).map(|x| x.to_bits()));
        v
    }

    /// The paper scenario with time-varying commands (the boats turn, so every heading's
    /// sin_cos changes each step) flies the same on both, bit for bit, for 2000 steps.
    #[test]
    fn flies_bit_for_bit_as_the_plain_world() {
        let world = PaperScenario::paper(7).build();
        let n = world.usvs.len();
        let mut plain = world.clone();
        let mut carried = LoopWorld::new(world);
        let dt = 0.005;
        let (mut m_plain, mut m_carried) = (
            FormationMeasurement::default(),
            FormationMeasurement::default(),
        );
        for k in 0..2000 {
            let s = f64::from(k) * dt;
            let cmd = FormationCommand {
                usvs: (0..n)
                    .map(|i| UsvCommand {
                        tau: Vector3::new(3.0 + (s + i as f64).sin(), 0.5, 0.4 * (0.7 * s).cos()),
                        ..Default::default()
                    })
                    .collect(),
                uav: UavCommand {
                    force: Vector3::new(0.3 * s.sin(), -0.2, 14.0),
                    ..Default::default()
                },
            };
            plain.measure(&mut m_plain);
            carried.measure(&mut m_carried);
            assert_eq!(bits(&m_plain), bits(&m_carried), "step {k}");
            assert!(m_plain.usvs.len() == n);
            FormationPlant::step(&mut plain, dt, &cmd);
            FormationPlant::step(&mut carried, dt, &cmd);
        }
        assert_eq!(&plain, carried.world());
        assert_ne!(plain.usvs[0].state.eta.z, 0.0, "the boats turned");
    }
}
