//! The mission task's timers besides the control tick: at 10 Hz the stream negotiation, the
//! link-loss failsafe, the watch on the running vehicles and the guard of their flight
//! envelope, the preparation, hold and stop steps, and the status; at 5 Hz our heartbeat
//! ([`mavmsg::GCS_HEARTBEAT_PERIOD`]); at 1 Hz a TIMESYNC request to every vehicle.

use tokio::time::Duration;

use crate::config::OnLost;
use crate::failsafe::{self, Change};
use crate::mavmsg;
use crate::mission::run::Outcome;
use crate::mission::state::Event;
use crate::model::MissionState;
use crate::recorder::ControlEvent;

use super::state::MissionTask;

impl MissionTask {
    /// Our heartbeat on every vehicle link.
    pub(super) fn send_heartbeat(&mut self) {
        let now = self.clock.now();
        let hb = mavmsg::gcs_heartbeat();
        for link in self.links.vehicle_links() {
            self.send_on(link, &hb, now);
        }
    }

    /// A TIMESYNC request to every vehicle (its answer is the link's round trip,
    /// `crate::timesync`).
    pub(super) fn send_timesync(&mut self) {
        let now = self.clock.now();
        let epoch = self.clock.at_us(0);
        let ids: Vec<u8> = self.registry.vehicles.iter().map(|v| v.sysid).collect();
        for sysid in ids {
            self.send_to(sysid, &crate::timesync::request(sysid, epoch, now), now);
        }
    }

    pub(super) fn housekeeping(&mut self) {
        let now = self.clock.now();
        for ask in self.streams.poll(&self.registry, now) {
            let (sysid, msg) = ask.message();
            self.send_to(sysid, &msg, now);
        }
        let stale = Duration::from_secs_f64(self.cfg.failsafe.stale_s);
        for change in failsafe::check(&mut self.registry, now, stale) {
            match change {
                Change::Lost { sysid, reason } => {
                    tracing::warn!(sysid, %reason, "vehicle lost");
                    self.run.on_lost(sysid);
                    let running = self.run.state() == MissionState::Running;
                    let go_on = running
                        && self.cfg.failsafe.on_lost == OnLost::Continue
                        && (self.run.is_out(sysid)
                            || self.flight.control().can_continue_without(sysid));
                    if go_on {
                        if !self.run.is_out(sysid) {
                            tracing::warn!(sysid, "the formation goes on without it");
                            self.flight.control_mut().leave(sysid);
                            self.run.leave(sysid);
                            self.record_event(now, ControlEvent::Left { sysid });
                        }
                    } else if matches!(
                        self.run.state(),
                        MissionState::Running | MissionState::Preparing
                    ) {
                        let why = format!("failsafe: vehicle {sysid} lost ({reason})");
                        self.transition(Event::Failsafe, Some(why), now);
                    }
                }
                Change::Back { sysid } => {
                    if self.run.state() == MissionState::Running && self.run.is_out(sysid) {
                        tracing::info!(sysid, "boat back: preparing it to rejoin");
                        let altitude = self.flight.takeoff_altitude();
                        self.run
                            .rejoin(sysid, self.flight.plan(), &self.registry, altitude);
                    } else {
                        tracing::info!(sysid, "vehicle back; resume to continue");
                        self.run.on_back(sysid, self.flight.plan());
                    }
                }
            }
        }
        if let Some(why) = self.run.watch(&self.registry, self.clock.t_s(now)) {
            self.transition(Event::Failsafe, Some(why), now);
        }
        let limits = (&self.cfg.geofence, &self.cfg.failsafe);
        let t_s = self.clock.t_s(now);
        if self.run.guard(
            &self.registry,
            self.flight.control().status(),
            self.flight.control().ticks(),
            limits,
            self.flight.plan(),
            now,
            t_s,
        ) {
            self.publish(now);
        }
        let mut outs = Vec::new();
        let outcome = self.run.poll_jobs(
            &self.registry,
            now,
            &self.cfg.timeouts,
            self.flight.plan(),
            &mut outs,
        );
        let back = self
            .run
            .poll_rejoins(&self.registry, now, &self.cfg.timeouts, &mut outs);
        for sysid in back {
            match self.flight.control_mut().rejoin(sysid, &self.registry) {
                Ok(at) => {
                    let c = self.flight.control();
                    tracing::info!(
                        sysid,
                        from = ?at,
                        transition_s = c.transition_s(),
                        planned_separation_m = c.transition_separation_m(),
                        "boat rejoins its slot"
                    );
                    self.record_event(now, ControlEvent::Rejoined { sysid, at });
                }
                Err(e) => {
                    tracing::warn!(sysid, error = %e, "boat cannot rejoin: it stays out");
                    self.run.leave(sysid);
                }
            }
        }
        for (sysid, o) in outs {
            let msg = o.message(sysid, self.clock.boot_ms(now));
            self.send_to(sysid, &msg, now);
        }
        if let Outcome::Prepared { resume } = outcome {
            self.enter_running(resume, now);
        }
        self.publish(now);
    }
}
