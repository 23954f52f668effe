//! The control tick: the control loop's step on one consistent snapshot of the registry,
//! each command sent as soon as it is made, then recorded; after the tick's yield, the
//! control log's row and the telemetry update (`MissionTask::after_tick`). Outside Running a
//! tick only publishes the positions.

use tokio::time::Instant;

use crate::control::Tick;
use crate::failsafe;
use crate::link::codec;
use crate::model::MissionState;
use crate::recorder::ControlEvent;

use super::hooks::Sent;
use super::publish;
use super::state::MissionTask;

/// A CSV line of the paper's formation is about 2.5 KiB.
const CSV_LINE_BYTES: usize = 4096;

impl MissionTask {
    /// The control tick the ticker scheduled at `scheduled`: computes and sends the
    /// commands; what [`Self::after_tick`] records and publishes, when it stepped or paused.
    pub(super) fn on_tick(&mut self, scheduled: Instant) -> Option<(Tick, Instant)> {
        let now = self.clock.now();
        let t_s = self.clock.t_s(now);
        let state = self.run.state();
        if state != MissionState::Running {
            if self
                .publisher
                .telemetry_due(now, self.flight.mission().telemetry_rate_hz)
            {
                let roles = &self.flight.plan().roles;
                let frame = publish::idle_telemetry(&self.registry, roles, state, t_s);
                self.publisher.send_telemetry(frame);
            }
            return None;
        }
        let roles = &self.flight.plan().roles;
        // The boats out of the formation (lost) pause nobody.
        let run = &self.run;
        self.in_formation.clear();
        self.in_formation
            .extend(roles.usvs.iter().copied().filter(|id| !run.is_out(*id)));
        let fresh = failsafe::freshness(
            &self.registry,
            &self.in_formation,
            roles.uav.filter(|id| !run.is_out(*id)),
            &self.streams,
            &self.cfg.failsafe,
            now,
        );
        let mut out = std::mem::take(&mut self.commands);
        let tick = self.flight.control_mut().tick(
            now,
            self.clock.boot_ms(now),
            &self.registry,
            &fresh,
            &mut out,
        );
        let event = ControlEvent::tick(fresh);
        // Every command on its way before any is recorded: a record can wake the recorder
        // task on another thread, which the commands need not wait for.
        let mut sent = std::mem::take(&mut self.sent);
        for (id, msg) in out.drain(..) {
            let Some(v) = self.registry.get(id) else {
                continue;
            };
            let (link, sample_at) = (v.link, v.local.map(|l| l.at));
            let Some(raw) = self.links.send(link, &msg) else {
                continue;
            };
            if self.hooks.is_some() {
                self.probed.push(Sent {
                    link,
                    seq: codec::raw_sequence(&raw).unwrap_or_default(),
                    sample_us: sample_at.map(|at| self.clock.us(at)),
                });
            }
            sent.push(raw);
        }
        self.commands = out;
        // The metrics: atomics only, no lock, nothing allocated.
        self.metrics
            .tick_lateness
            .observe(now.saturating_duration_since(scheduled).as_micros() as u64);
        if !sent.is_empty() {
            let done = self.clock.now();
            self.metrics
                .tick_to_send
                .observe(done.saturating_duration_since(now).as_micros() as u64);
        }
        self.record_event(now, event);
        for raw in sent.drain(..) {
            self.record_sent(now, raw);
        }
        self.sent = sent;
        if let Some(p) = &self.hooks {
            let (scheduled_us, start_us) = (self.clock.us(scheduled), self.clock.us(now));
            p.tick(scheduled_us, start_us, std::mem::take(&mut self.probed));
        }
        match tick {
            Tick::Skipped(why) => {
                tracing::debug!(%why, "tick skipped");
                None
            }
            Tick::Stepped | Tick::Paused => Some((tick, now)),
        }
    }

    /// The bookkeeping of a tick that stepped or paused at `now`: the control log's row and
    /// the telemetry.
    pub(super) fn after_tick(&mut self, (tick, now): (Tick, Instant)) {
        if tick == Tick::Stepped {
            if let Some(r) = self.recorder.as_mut() {
                self.row.fill_from_sample(&self.flight.control().sample());
                let mut line = Vec::with_capacity(CSV_LINE_BYTES);
                if self.row.write_csv(&mut line).is_ok() {
                    r.row(line);
                }
            }
        }
        if self
            .publisher
            .telemetry_due(now, self.flight.mission().telemetry_rate_hz)
        {
            let t_s = self.clock.t_s(now);
            let update = self.flight.control().telemetry(t_s);
            self.publisher.send_telemetry(update);
        }
    }
}
