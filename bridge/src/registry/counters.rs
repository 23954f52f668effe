//! A link's health as its frames show it: frames lost from gaps in the sequence numbers,
//! and the message rate.

use std::collections::HashMap;

use tokio::time::Instant;

/// Counts frames lost from gaps in the 8-bit sequence numbers of each (system, component).
#[derive(Debug, Default, Clone)]
pub struct SequenceTracker {
    last: HashMap<(u32, u8), u8>,
    pub dropped: u64,
    pub received: u64,
}

impl SequenceTracker {
    /// Records a frame's sequence number; returns the frames lost before it.
    pub fn observe(&mut self, system: u32, component: u8, seq: u8) -> u64 {
        self.received += 1;
        let lost = match self.last.insert((system, component), seq) {
            // A repeat (seq == last) counts as a restart of the sender, not a loss.
            Some(last) => u64::from(seq.wrapping_sub(last).wrapping_sub(1)) % 256,
            None => 0,
        };
        // A wrap-back of more than half the space is a sender restart or reordering.
        let lost = if lost >= 128 { 0 } else { lost };
        self.dropped += lost;
        lost
    }
}

/// Messages per second, over windows of about a second.
#[derive(Debug, Clone)]
pub struct RateMeter {
    window_start: Option<Instant>,
    count: u64,
    pub rate_hz: f64,
}

impl Default for RateMeter {
    fn default() -> Self {
        Self {
            window_start: None,
            count: 0,
            rate_hz: 0.0,
        }
    }
}

impl RateMeter {
    pub fn tick(&mut self, now: Instant) {
        let start = *self.window_start.get_or_insert(now);
        self.count += 1;
        let dt = now.duration_since(start).as_secs_f64();
        if dt >= 1.0 {
            self.rate_hz = self.count as f64 / dt;
            self.count = 0;
            self.window_start = Some(now);
        }
    }

    /// The rate, decayed to zero when nothing arrived for a while.
    pub fn rate(&self, now: Instant) -> f64 {
        match self.window_start {
            Some(s) if now.duration_since(s).as_secs_f64() > 2.0 => 0.0,
            _ => self.rate_hz,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::time::Duration;

    #[test]
    fn sequence_gaps_count_drops() {
        let mut s = SequenceTracker::default();
        assert_eq!(s.observe(1, 1, 10), 0);
        assert_eq!(s.observe(1, 1, 11), 0);
        assert_eq!(s.observe(1, 1, 14), 2);
        // Wrap-around: 254, 255, 0, 1 is no loss; 254 -> 2 loses 3.
        s.observe(1, 1, 254);
        assert_eq!(s.observe(1, 1, 255), 0);
        assert_eq!(s.observe(1, 1, 0), 0);
        assert_eq!(s.observe(1, 1, 1), 0);
        s.observe(1, 1, 254);
        assert_eq!(s.observe(1, 1, 2), 3);
        // Components are counted separately.
        assert_eq!(s.observe(1, 2, 100), 0);
        assert_eq!(s.observe(1, 2, 101), 0);
        // A restart (big jump backwards) is not a loss.
        assert_eq!(s.observe(1, 2, 5), 0);
        assert_eq!(s.dropped, 5);
    }

    #[test]
    fn rate_meter_measures_and_decays() {
        let t0 = Instant::now();
        let mut r = RateMeter::default();
        for k in 0..=50 {
            r.tick(t0 + Duration::from_millis(20 * k));
        }
        assert!(
            (r.rate(t0 + Duration::from_secs(1)) - 51.0).abs() < 1.5,
            "{}",
            r.rate_hz
        );
        assert_eq!(r.rate(t0 + Duration::from_secs(10)), 0.0);
    }
}
