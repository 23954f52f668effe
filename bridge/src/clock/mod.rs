//! The service's one clock.
//!
//! Every time the service uses comes from [`Clock::now`]: tokio's clock (so tests pause and
//! advance it), counted in whole microseconds from the service's start. The tlog's wall-clock
//! stamps are that count plus the Unix time read once at start, so a recorded mission
//! carries the exact times the service saw, and a replay that rebuilds them
//! ([`Clock::replaying`], [`Clock::at_us`]) computes the same control steps bit for bit.

use tokio::time::{Duration, Instant};

pub mod ticker;

use ticker::TickSource;

/// Microseconds from the service's start.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    start: Instant,
    unix_start_us: u64,
    ticks: TickSource,
}

impl Clock {
    /// The live clock: starts now; the control tick from the wall clock.
    pub fn start() -> Self {
        let unix_start_us = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as u64);
        Self {
            start: Instant::now(),
            unix_start_us,
            ticks: TickSource::Wall,
        }
    }

    /// A replay's clock: the recording's Unix start, any local start instant.
    pub fn replaying(unix_start_us: u64) -> Self {
        Self {
            start: Instant::now(),
            unix_start_us,
            ticks: TickSource::Tokio,
        }
    }

    /// The same clock with its control ticks from `source` (tokio's timer for a service
    /// under paused time).
    pub fn with_ticks(self, source: TickSource) -> Self {
        Self {
            ticks: source,
            ..self
        }
    }

    /// Where the control ticks come from.
    pub fn ticks(&self) -> TickSource {
        self.ticks
    }

    /// Now, in whole microseconds from the start.
    pub fn now(&self) -> Instant {
        self.at_us(self.us(Instant::now()))
    }

    /// The instant `us` microseconds after the start.
    pub fn at_us(&self, us: u64) -> Instant {
        self.start + Duration::from_micros(us)
    }

    /// Microseconds from the start to `at` (0 before it).
    pub fn us(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.start).as_micros() as u64
    }

    /// Seconds from the start to `at`.
    pub fn t_s(&self, at: Instant) -> f64 {
        at.saturating_duration_since(self.start).as_secs_f64()
    }

    /// The time_boot_ms field of our setpoints at `at`.
    pub fn boot_ms(&self, at: Instant) -> u32 {
        ((self.us(at) / 1000) & 0xFFFF_FFFF) as u32
    }

    /// The Unix time (us) of `at`, the tlog's stamp.
    pub fn unix_us(&self, at: Instant) -> u64 {
        self.unix_start_us + self.us(at)
    }

    /// The Unix time (us) of the start.
    pub fn unix_start_us(&self) -> u64 {
        self.unix_start_us
    }

    /// The instant of Unix time `unix_us` (a tlog stamp), or none before the start.
    pub fn from_unix_us(&self, unix_us: u64) -> Option<Instant> {
        unix_us
            .checked_sub(self.unix_start_us)
            .map(|us| self.at_us(us))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(start_paused = true)]
    async fn whole_microseconds_and_unix_stamps_round_trip() {
        let c = Clock::start();
        tokio::time::advance(Duration::from_nanos(1_234_567_891)).await;
        let now = c.now();
        assert_eq!(c.us(now), 1_234_567);
        assert_eq!(c.boot_ms(now), 1_234);
        let stamp = c.unix_us(now);
        let replay = Clock::replaying(c.unix_start_us());
        let again = replay.from_unix_us(stamp).expect("after the start");
        assert_eq!(replay.us(again), c.us(now));
        assert_eq!(replay.t_s(again).to_bits(), c.t_s(now).to_bits());
        assert_eq!(replay.from_unix_us(c.unix_start_us() - 1), None);
    }
}
