//! # A vehicle's own clock on the service's clock, and samples predicted to the tick's time
//!
//! Layout: [`BootClock`] (where a vehicle's boot time, `time_boot_ms`, falls on the service's
//! clock), [`SampleTime`] (when a sample was taken, judged from its own stamp, and whether a
//! new one is newer) and [`predict_usv`] / [`predict_uav`], a measurement carried forward
//! over its age with its own velocity and turn rate. Sans-IO: every time is passed in.
//!
//! The offset between the two clocks is the smallest `arrival - time_boot_ms` seen over the
//! last [`CLOCK_WINDOW`]: every delay (transport, queueing, a radio's jitter) only adds to
//! it, so the least delayed sample bounds it best, and jitter cannot bias it the way a mean
//! would. What stays is the least delay itself, which no one-way measurement sees: a sample
//! is dated that much too late. The minimum is over a window, not over all time, because a
//! vehicle's clock need not keep pace with ours: a crystal drifts by tens of ppm, and a
//! simulator that falls behind under load (ArduPilot SITL, the plant) loses time for good.
//! An all-time minimum would date every later sample too old by all the time lost so far,
//! and the prediction would carry it that much too far. A vehicle whose clock jumps back by
//! more than [`REBOOT_BACKSTEP_MS`] has restarted: the estimate starts again.
//!
//! Times are `tokio::time::Instant`s and only their differences are used, so a replay
//! (`crate::replay`), which rebuilds the arrival times from the tlog's stamps on a clock of
//! its own, dates every sample the same as the live service did.

use controller::types::{UavMeasurement, UsvMeasurement};
use tokio::time::{Duration, Instant};

/// A vehicle clock going back by more than this (ms) is a restart, not a late frame.
pub const REBOOT_BACKSTEP_MS: u32 = 10_000;
/// The longest a sample is carried forward (s): past it, the freshness failsafe pauses the
/// control anyway.
pub const MAX_PREDICTION_S: f64 = 0.5;

/// How far back the least delayed sample is looked for: samples older than this (at most
/// twice this) no longer place the vehicle's clock. Long enough to hold, at the 5-50 Hz of a
/// position stream, tens of samples of which one came through with the least delay; short
/// enough that a vehicle clock which lost time is followed within seconds.
pub const CLOCK_WINDOW: Duration = Duration::from_secs(2);

/// Where a vehicle's `time_boot_ms` = 0 falls on the service's clock.
///
/// A minimum over a sliding window kept in two halves: the earliest boot instant implied
/// (arrival - time_boot_ms) in the current half, which began at `since`, and in the one
/// before. Their minimum spans between one and two windows, in constant memory.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BootClock {
    current: Option<(Instant, Instant)>,
    previous: Option<Instant>,
    /// The vehicle time of the newest sample seen.
    newest_ms: u32,
}

impl BootClock {
    /// A sample stamped `boot_ms` that arrived at `arrival`.
    pub fn observe(&mut self, arrival: Instant, boot_ms: u32) {
        if self.current.is_some() && boot_ms.saturating_add(REBOOT_BACKSTEP_MS) < self.newest_ms {
            *self = Self::default();
        }
        self.newest_ms = self.newest_ms.max(boot_ms);
        // An arrival earlier than the vehicle's own time since boot (a service started
        // long after the vehicle, on a young clock) cannot be placed.
        let Some(b) = arrival.checked_sub(Duration::from_millis(u64::from(boot_ms))) else {
            return;
        };
        self.current = Some(match self.current {
            None => (arrival, b),
            Some((since, _)) if arrival.saturating_duration_since(since) >= CLOCK_WINDOW => {
                self.previous = self.current.map(|(_, m)| m);
                (arrival, b)
            }
            Some((since, m)) => (since, m.min(b)),
        });
    }

    /// The service-clock instant of vehicle time `boot_ms`, once the clock is known.
    pub fn instant(&self, boot_ms: u32) -> Option<Instant> {
        let boot = match (self.current, self.previous) {
            (Some((_, c)), Some(p)) => c.min(p),
            (Some((_, c)), None) => c,
            (None, _) => return None,
        };
        Some(boot + Duration::from_millis(u64::from(boot_ms)))
    }
}

/// When a sample was taken: its vehicle time and its arrival.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleTime {
    pub boot_ms: u32,
    pub arrival: Instant,
}

impl SampleTime {
    /// Whether a sample stamped `boot_ms` replaces this one: it is newer on the vehicle's
    /// clock (a duplicate or a frame overtaken on the way is older or the same), or the
    /// vehicle has restarted. A vehicle that stamps nothing (0) is taken as it comes.
    pub fn superseded_by(&self, boot_ms: u32) -> bool {
        boot_ms > self.boot_ms
            || boot_ms.saturating_add(REBOOT_BACKSTEP_MS) < self.boot_ms
            || (boot_ms == 0 && self.boot_ms == 0)
    }

    /// The sample's age at `now` (s, service clock), from its own stamp when the vehicle's
    /// clock is known, else from its arrival; never negative, at most [`MAX_PREDICTION_S`].
    pub fn age_s(&self, clock: &BootClock, now: Instant) -> f64 {
        let taken = match clock.instant(self.boot_ms) {
            Some(t) if self.boot_ms > 0 => t.min(self.arrival),
            _ => self.arrival,
        };
        now.saturating_duration_since(taken)
            .as_secs_f64()
            .min(MAX_PREDICTION_S)
    }
}

/// A boat's measurement carried forward: the position `dt_p` seconds (simulated) with its
/// ground velocity, the heading `dt_yaw` seconds with its turn rate. Body velocity and
/// acceleration are kept.
pub fn predict_usv(m: &UsvMeasurement, dt_p: f64, dt_yaw: f64) -> UsvMeasurement {
    let mut out = *m;
    out.eta.x += m.vel_ne.x * dt_p;
    out.eta.y += m.vel_ne.y * dt_p;
    out.eta.z += m.nu.z * dt_yaw;
    out
}

/// The copter's measurement carried forward: the position `dt_p` seconds with its velocity,
/// the yaw `dt_yaw` seconds with `yaw_rate`.
pub fn predict_uav(m: &UavMeasurement, dt_p: f64, yaw_rate: f64, dt_yaw: f64) -> UavMeasurement {
    UavMeasurement {
        p: m.p + m.v * dt_p,
        v: m.v,
        yaw: m.yaw + yaw_rate * dt_yaw,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector2, Vector3};

    #[test]
    fn the_offset_is_the_least_delayed_sample() {
        let t0 = Instant::now() + Duration::from_secs(100);
        let mut c = BootClock::default();
        // The vehicle booted 60 s before t0; samples every 10 ms, delayed 20..80 ms.
        let delays = [50, 80, 20, 35, 71, 22, 64, 48];
        for (k, d) in delays.iter().enumerate() {
            let boot_ms = 60_000 + 10 * k as u32;
            let arrival = t0 + Duration::from_millis(10 * k as u64 + d);
            c.observe(arrival, boot_ms);
        }
        // Boot instant = t0 - 60 s + the least delay (20 ms), not the mean (49 ms).
        let boot = c.instant(0).unwrap();
        assert_eq!(
            boot,
            t0 - Duration::from_secs(60) + Duration::from_millis(20)
        );
        // The sample taken at t0 + 70 ms, arrived 48 ms later: at t0 + 130 ms it is 40 ms
        // old (its true age 60 ms less the 20 ms no one-way clock sees).
        let s = SampleTime {
            boot_ms: 60_070,
            arrival: t0 + Duration::from_millis(118),
        };
        let age = s.age_s(&c, t0 + Duration::from_millis(130));
        assert!((age - 0.040).abs() < 1e-9, "{age}");
        // Without a clock: its arrival.
        let age = s.age_s(&BootClock::default(), t0 + Duration::from_millis(130));
        assert!((age - 0.012).abs() < 1e-9, "{age}");
        // Bounded.
        assert_eq!(s.age_s(&c, t0 + Duration::from_secs(10)), MAX_PREDICTION_S);
    }

    #[test]
    fn a_vehicle_clock_that_loses_time_is_followed_within_two_windows() {
        let t0 = Instant::now() + Duration::from_secs(100);
        let mut c = BootClock::default();
        // 20 Hz samples, delayed 10 ms; at 10 s the vehicle loses 0.6 s (a simulator that
        // stalled and dropped the backlog), and its clock runs 1 % slow throughout.
        let mut age_at = Vec::new();
        for k in 0..400u64 {
            let wall_ms = 50 * k;
            let lost = if wall_ms >= 10_000 { 600 } else { 0 };
            let boot_ms = (60_000 + wall_ms - wall_ms / 100 - lost) as u32;
            let arrival = t0 + Duration::from_millis(wall_ms + 10);
            c.observe(arrival, boot_ms);
            let s = SampleTime { boot_ms, arrival };
            age_at.push((wall_ms, s.age_s(&c, arrival)));
        }
        // Right after the loss the sample looks old; two windows later it is dated again
        // within the 1 %-per-window drift, and the drift never accumulates.
        let worst_after = |from: u64| {
            age_at
                .iter()
                .filter(|(w, _)| *w >= from)
                .map(|(_, a)| *a)
                .fold(0.0f64, f64::max)
        };
        assert!(worst_after(10_000) > 0.4, "{}", worst_after(10_000));
        let settled = 10_000 + 2 * CLOCK_WINDOW.as_millis() as u64;
        assert!(worst_after(settled) < 0.05, "{}", worst_after(settled));
    }

    #[test]
    fn a_restart_starts_the_clock_again() {
        let t0 = Instant::now() + Duration::from_secs(100);
        let mut c = BootClock::default();
        c.observe(t0, 50_000);
        assert_eq!(c.instant(0), Some(t0 - Duration::from_secs(50)));
        // Back to 1 s: the vehicle restarted 1 s before t0 + 5 s.
        c.observe(t0 + Duration::from_secs(5), 1_000);
        assert_eq!(c.instant(0), Some(t0 + Duration::from_secs(4)));
    }

    #[test]
    fn older_and_duplicate_samples_do_not_replace_the_kept_one() {
        let s = SampleTime {
            boot_ms: 50_000,
            arrival: Instant::now(),
        };
        assert!(s.superseded_by(50_010));
        assert!(!s.superseded_by(50_000), "a duplicate");
        assert!(!s.superseded_by(49_990), "overtaken on the way");
        assert!(!s.superseded_by(45_000), "late, not a restart");
        assert!(s.superseded_by(10), "a restart");
        let unstamped = SampleTime {
            boot_ms: 0,
            arrival: Instant::now(),
        };
        assert!(unstamped.superseded_by(0));
    }

    #[test]
    fn prediction_moves_with_the_velocity_and_turn_rate() {
        let m = UsvMeasurement {
            eta: Vector3::new(1.0, 2.0, 0.5),
            nu: Vector3::new(1.0, 0.0, 0.2),
            vel_ne: Vector2::new(0.5, -1.0),
            acc_ne: Vector2::zeros(),
        };
        let p = predict_usv(&m, 0.1, 0.05);
        assert!((p.eta - Vector3::new(1.05, 1.9, 0.51)).norm() < 1e-12);
        assert_eq!((p.nu, p.vel_ne), (m.nu, m.vel_ne));
        assert_eq!(predict_usv(&m, 0.0, 0.0), m);
        let u = UavMeasurement {
            p: Vector3::new(0.0, 0.0, 10.0),
            v: Vector3::new(1.0, 0.0, -0.5),
            yaw: 0.0,
        };
        let q = predict_uav(&u, 0.2, 0.1, 0.1);
        assert!((q.p - Vector3::new(0.2, 0.0, 9.9)).norm() < 1e-12);
        assert!((q.yaw - 0.01).abs() < 1e-12);
    }
}
