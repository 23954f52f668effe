//! From the probe's observations to the control path's figures: each tick's commands
//! matched to their socket writes by (link, sequence number): the first write of that
//! frame at or after the tick's start. Links write in the order the service queued, so a
//! sequence number comes round again only after 256 more frames on the link.

use std::collections::HashMap;

use super::probe::Observation;

/// A write later than this after its tick is not taken as the tick's (us).
const MATCH_WINDOW_US: u64 = 1_000_000;

/// The raw series of one run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TickSeries {
    /// Tick start to the last command's write returned (us), per tick.
    pub tick_to_send_us: Vec<f64>,
    /// At each command's write, the age of the vehicle's sample the tick used (ms).
    pub sample_age_ms: Vec<f64>,
    /// Tick start minus its schedule (us), per tick.
    pub jitter_us: Vec<f64>,
    /// Ticks observed.
    pub ticks: u64,
    /// Scheduled ticks that did not run (the interval skipped them) plus ticks begun more
    /// than a period late.
    pub misses: u64,
    /// Ticks with a command whose write was never seen.
    pub unmatched: u64,
}

impl TickSeries {
    /// Misses over the scheduled ticks.
    pub fn miss_fraction(&self) -> f64 {
        let skipped_or_late = self.misses as f64;
        let slots = self.ticks as f64 + skipped_or_late;
        if slots > 0.0 {
            skipped_or_late / slots
        } else {
            0.0
        }
    }
}

/// The figures of `observations` for a control period of `period_us`.
pub fn ticks(observations: &[Observation], period_us: u64) -> TickSeries {
    let mut writes: HashMap<(usize, u8), Vec<u64>> = HashMap::new();
    for o in observations {
        if let Observation::Written { link, seq, at_us } = o {
            writes.entry((*link, *seq)).or_default().push(*at_us);
        }
    }
    for w in writes.values_mut() {
        w.sort_unstable();
    }
    let mut s = TickSeries::default();
    let mut last_scheduled: Option<u64> = None;
    for o in observations {
        let Observation::Tick {
            scheduled_us,
            start_us,
            sent,
        } = o
        else {
            continue;
        };
        s.ticks += 1;
        let jitter = start_us.saturating_sub(*scheduled_us);
        s.jitter_us.push(jitter as f64);
        if jitter > period_us {
            s.misses += 1;
        }
        if let (Some(prev), true) = (last_scheduled, period_us > 0) {
            let gap = scheduled_us.saturating_sub(prev);
            let slots = (gap + period_us / 2) / period_us;
            s.misses += slots.saturating_sub(1);
        }
        last_scheduled = Some(*scheduled_us);
        let mut last_write = None;
        let mut ages = Vec::with_capacity(sent.len());
        let mut complete = !sent.is_empty();
        for c in sent {
            let at = writes.get(&(c.link, c.seq)).and_then(|w| {
                let i = w.partition_point(|&t| t < *start_us);
                w.get(i)
                    .copied()
                    .filter(|&t| t - start_us <= MATCH_WINDOW_US)
            });
            let Some(at) = at else {
                complete = false;
                break;
            };
            last_write = last_write.max(Some(at));
            if let Some(sample) = c.sample_us {
                ages.push(at.saturating_sub(sample) as f64 / 1000.0);
            }
        }
        match (complete, last_write) {
            (true, Some(at)) => {
                s.tick_to_send_us.push((at - start_us) as f64);
                s.sample_age_ms.extend(ages);
            }
            _ => s.unmatched += 1,
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::hooks::Sent;

    fn tick(scheduled_us: u64, start_us: u64, sent: &[(usize, u8)]) -> Observation {
        Observation::Tick {
            scheduled_us,
            start_us,
            sent: sent
                .iter()
                .map(|&(link, seq)| Sent {
                    link,
                    seq,
                    sample_us: Some(start_us.saturating_sub(3000)),
                })
                .collect(),
        }
    }

    fn written(link: usize, seq: u8, at_us: u64) -> Observation {
        Observation::Written { link, seq, at_us }
    }

    #[test]
    fn last_write_of_each_tick_and_skipped_slots() {
        let obs = vec![
            // An older frame with the same sequence number, before the tick: not the tick's.
            written(0, 1, 9_000),
            tick(10_000, 10_050, &[(0, 1), (1, 1)]),
            written(1, 1, 10_080),
            written(0, 1, 10_150),
            // 20_000 skipped; 30_000 begins 30 us late.
            tick(30_000, 30_030, &[(0, 2)]),
            written(0, 2, 30_040),
            // Never written.
            tick(40_000, 40_010, &[(0, 3)]),
        ];
        let s = ticks(&obs, 10_000);
        assert_eq!(s.tick_to_send_us, vec![100.0, 10.0]);
        assert_eq!(s.jitter_us, vec![50.0, 30.0, 10.0]);
        assert_eq!((s.ticks, s.misses, s.unmatched), (3, 1, 1));
        let want = [3.1, 3.03, 3.01];
        assert_eq!(s.sample_age_ms.len(), want.len());
        for (a, b) in s.sample_age_ms.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        assert!((s.miss_fraction() - 0.25).abs() < 1e-12);
    }
}
