//! The plant's clock: real time scaled by `--speedup`, or lock-step (advances only when told).
//!
//! Simulated time is always a whole number of physics steps. In real time the simulation loop
//! asks [`Clock::steps_due`] on every wake-up how many steps bring simulated time up to
//! `speedup x` elapsed wall time; it never runs more than [`MAX_CATCH_UP_S`] of simulated
//! time behind (after a stall it drops the backlog instead of racing). In lock-step the
//! clock owes no steps; [`crate::autopilot::PlantHandle::advance`] runs them explicitly.

use std::time::{Duration, Instant};

/// The largest backlog (simulated seconds) the real-time clock catches up on.
pub const MAX_CATCH_UP_S: f64 = 0.25;

/// How the simulation advances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockMode {
    /// Simulated time follows wall time times `speedup` (> 0).
    RealTime { speedup: f64 },
    /// Simulated time advances only through explicit `advance` calls.
    Lockstep,
}

/// Converts wall time into physics steps owed.
#[derive(Debug, Clone)]
pub struct Clock {
    mode: ClockMode,
    dt: f64,
    start: Instant,
    /// Steps taken so far by the real-time clock (after any dropped backlog).
    steps_done: u64,
    /// Steps dropped after stalls.
    steps_dropped: u64,
}

impl Clock {
    /// A clock for physics step `dt` (s), starting now.
    pub fn new(mode: ClockMode, dt: f64) -> Self {
        Self {
            mode,
            dt,
            start: Instant::now(),
            steps_done: 0,
            steps_dropped: 0,
        }
    }

    /// The clock's mode.
    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// Physics steps owed at wall time `now` (0 in lock-step). Counts them as done.
    pub fn steps_due(&mut self, now: Instant) -> u64 {
        let ClockMode::RealTime { speedup } = self.mode else {
            return 0;
        };
        let sim_target = now.duration_since(self.start).as_secs_f64() * speedup;
        let target_steps = (sim_target / self.dt).floor() as u64;
        let owed = target_steps.saturating_sub(self.steps_done + self.steps_dropped);
        let max_owed = ((MAX_CATCH_UP_S / self.dt).ceil() as u64).max(1);
        let run = owed.min(max_owed);
        self.steps_dropped += owed - run;
        self.steps_done += run;
        run
    }

    /// Wall time between wake-ups of the real-time loop: one physics step of simulated time,
    /// but at least 1 ms and at most 5 ms of wall time (several steps per wake-up at high
    /// speed-up, one per wake-up at 200 Hz and speed-up 1).
    pub fn wake_period(&self) -> Duration {
        match self.mode {
            ClockMode::RealTime { speedup } => {
                let wall = self.dt / speedup.max(1e-9);
                Duration::from_secs_f64(wall.clamp(0.001, 0.005))
            }
            ClockMode::Lockstep => Duration::from_millis(5),
        }
    }

    /// Steps dropped after stalls so far.
    pub fn steps_dropped(&self) -> u64 {
        self.steps_dropped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_time_owes_steps_in_proportion_to_wall_time() {
        let mut c = Clock::new(ClockMode::RealTime { speedup: 2.0 }, 0.005);
        let t0 = c.start;
        assert_eq!(c.steps_due(t0), 0);
        assert_eq!(c.steps_due(t0 + Duration::from_millis(50)), 20);
        assert_eq!(c.steps_due(t0 + Duration::from_millis(100)), 20);
        // A 10 s stall: catches up at most 0.25 s, drops the rest.
        let n = c.steps_due(t0 + Duration::from_millis(10_100));
        assert_eq!(n, 50);
        assert!(c.steps_dropped() > 3000);
        let n = c.steps_due(t0 + Duration::from_millis(10_110));
        assert!((3..=5).contains(&n), "{n}");
    }

    #[test]
    fn lockstep_owes_nothing() {
        let mut c = Clock::new(ClockMode::Lockstep, 0.005);
        assert_eq!(c.steps_due(Instant::now() + Duration::from_secs(5)), 0);
    }
}
