//! One admitted scenario flown on the rig ([`super::rig`]), as the service flies a mission:
//!
//! 1. the preparation: every vehicle's steps of the mission's plan (`Plan::prepare_steps`:
//!    its failsafe parameters, GUIDED, arming, the copter's takeoff), polled at 10 Hz as
//!    `mission::prepare::Job`s, until every one is done;
//! 2. the run: `ControlLoop::enter_running` (the boats form up from where they are), then
//!    at every control tick the step and its commands; at 10 Hz the housekeeping of
//!    `service::housekeeping` with `on_lost = continue`: a boat lost leaves the formation
//!    (`ControlLoop::leave`, `mission::members::Members::leave`), a boat back is prepared
//!    again on its own (`Members::back`, `Members::poll`) and rejoins its slot
//!    (`ControlLoop::rejoin`); the divergence guard (`mission::envelope::Guard`) judges
//!    the run, and its first breach is recorded, not acted on (the run goes on, to measure
//!    what follows);
//! 3. the scenario's events at their mission times: each formation change as `PUT
//!    /formation` makes it (`ControlLoop::set_formation`), each loss as the boat's link cut
//!    both ways for its duration.
//!
//! The plant on `--sea rig` (the default) is the rig's: `PlantConfig::with_rig_sea` (rolling and pitching boats, the
//! mean wave drift, hulls with little sideways drag and no sideways thruster), the drift
//! towards the scenario's direction, Rover's SCHED_LOOP_RATE at the firmware's 50 (streams
//! up to 40 Hz), the scenario's seed for the waves' phases. On `--sea calm` it is the
//! plant's default: no waves, no drift, hulls with the model's sway damping.

use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::PlantConfig;

use super::admit::{change_def, reason_of};
use super::generate::ScenarioDef;
use super::measure::{
    ChangeFigures, Figures, RejoinFigures, SeparationMeter, Settle, Step, SuccessionFigures,
    Tracking, HOLD_S, IN_SLOT_M,
};
use super::rig::Rig;
use super::{ScenarioError, Sea};
use crate::config::Config;
use crate::control::Tick;
use crate::failsafe::Change;
use crate::mission::envelope::Guard;
use crate::mission::members::Members;
use crate::mission::params::Originals;
use crate::mission::prepare::{Job, Poll};

/// The preparation must be done within this (s from the plant's start).
const PREPARE_LIMIT_S: f64 = 120.0;

/// The plant of scenario `s` on `sea`: the scenario's starts and seed, and on the rig's sea
/// the scenario's drift.
pub fn plant_config(s: &ScenarioDef, sea: Sea) -> PlantConfig {
    let mut pc = PlantConfig {
        base_port: 0,
        lockstep: true,
        seed: s.seed,
        ready_after_s: 1.0,
        gps_fix_after_s: 0.5,
        startup_mode_after_s: 0.5,
        rover_sched_loop_rate: 50,
        usv_starts: s
            .usv_starts
            .iter()
            .map(|p| Vector3::new(p[0], p[1], p[2]))
            .collect(),
        uav_start: Vector2::new(s.uav_start[0], s.uav_start[1]),
        ..PlantConfig::default()
    };
    if sea == Sea::Calm {
        return pc;
    }
    pc = pc.with_rig_sea();
    let force = pc.environment.wave_drift_n.norm();
    let (sin, cos) = s.wave_drift_towards_deg.to_radians().sin_cos();
    pc.environment.wave_drift_n = Vector2::new(force * cos, force * sin);
    pc
}

/// Every vehicle prepared (the service's Start), or why not.
fn prepare(rig: &mut Rig) -> Result<(), String> {
    let altitude = rig.cfg.formation.altitude;
    let mut jobs: Vec<Job> = rig
        .registry
        .vehicles
        .iter()
        .map(|v| {
            Job::new(
                v.sysid,
                rig.plan.prepare_steps(v.sysid, &rig.registry, altitude),
            )
        })
        .collect();
    let mut outs = Vec::new();
    let mut o = Vec::new();
    while rig.t_s() < PREPARE_LIMIT_S {
        if !rig.step().housekeeping {
            continue;
        }
        let _ = rig.housekeeping();
        let now = rig.now();
        let mut done = true;
        for job in &mut jobs {
            let Some(v) = rig.registry.get(job.sysid) else {
                continue;
            };
            match job.poll(v, v.height(), now, &rig.cfg.timeouts, &mut o) {
                Poll::Done => {}
                Poll::Busy => done = false,
                Poll::Failed(why) => return Err(format!("preparation: {why}")),
            }
            outs.extend(o.drain(..).map(|x| (job.sysid, x)));
        }
        for (id, x) in outs.drain(..) {
            rig.send_out(id, x);
        }
        if done {
            return Ok(());
        }
    }
    let pending: Vec<String> = jobs.iter().filter_map(Job::describe).collect();
    Err(format!(
        "preparation not done in {PREPARE_LIMIT_S} s: {}",
        pending.join(", ")
    ))
}

/// A loss under way.
struct LossState {
    sysid: u8,
    at: f64,
    until: f64,
    cut: bool,
    restored: bool,
    /// Its record in the figures' rejoins.
    record: Option<usize>,
    settle: Settle,
}

/// A change applied, measured until in its slots or the next change.
struct ChangeState {
    record: usize,
    settle: Option<Settle>,
}

/// The flight's bookkeeping beside the rig.
struct Flight<'a> {
    s: &'a ScenarioDef,
    fig: Figures,
    members: Members,
    originals: Originals,
    guard: Guard,
    formed: Settle,
    tracking: Tracking,
    separation: SeparationMeter,
    losses: Vec<LossState>,
    next_change: usize,
    change: Option<ChangeState>,
    /// Successions under way: (record, settle).
    successions: Vec<(usize, Settle)>,
    positions: Vec<[f64; 2]>,
    in_formation: Vec<bool>,
    errors: Vec<f64>,
    /// `BRIDGE_SCENARIO_TRACE` set: one line a second on stderr.
    trace: bool,
}

/// Flies scenario `s` with the configuration `cfg` (`super::admit::config_of`).
pub fn fly(
    cfg: Config,
    s: &ScenarioDef,
    sea: Sea,
) -> Result<Result<Figures, String>, ScenarioError> {
    let mut rig = Rig::new(cfg, &plant_config(s, sea))?;
    if let Err(why) = prepare(&mut rig) {
        return Ok(Err(why));
    }
    let t0 = rig.t_s();
    rig.control.enter_running(false, &rig.registry);
    let fs = &rig.cfg.failsafe;
    let mut f = Flight {
        s,
        fig: Figures::new(t0, fs.usv_max_error_m, fs.uav_max_error_m),
        members: Members::default(),
        originals: Originals::default(),
        guard: Guard::new(&rig.roles.usvs, rig.control.ticks()),
        formed: Settle::default(),
        tracking: Tracking::default(),
        separation: SeparationMeter::default(),
        losses: s
            .losses
            .iter()
            .map(|l| LossState {
                sysid: rig.roles.usvs.get(l.boat).copied().unwrap_or(0),
                at: l.at_s,
                until: l.at_s + l.for_s,
                cut: false,
                restored: false,
                record: None,
                settle: Settle::default(),
            })
            .collect(),
        next_change: 0,
        change: None,
        successions: Vec::new(),
        positions: Vec::new(),
        in_formation: Vec::new(),
        errors: Vec::new(),
        trace: std::env::var_os("BRIDGE_SCENARIO_TRACE").is_some(),
    };
    let mut t = 0.0;
    while t < s.duration_s {
        let due = rig.step();
        t = rig.t_s() - t0;
        f.links(&mut rig, t);
        rig.boat_positions(&mut f.positions);
        f.in_formation.clear();
        f.in_formation
            .extend(rig.roles.usvs.iter().map(|id| !f.members.is_out(*id)));
        f.separation.push(t, &f.positions, &f.in_formation);
        if due.housekeeping && !f.housekeeping(&mut rig, t) {
            break;
        }
        if due.tick {
            f.changes(&mut rig, t);
            match rig.tick(f.members.out()) {
                Tick::Stepped => {
                    f.fig.ticks_stepped += 1;
                    f.measure(&rig, t);
                }
                Tick::Paused => {
                    f.fig.ticks_paused += 1;
                    f.interrupted(t);
                }
                Tick::Skipped(_) => f.fig.ticks_skipped += 1,
            }
        }
    }
    let Flight {
        mut fig,
        tracking,
        separation,
        ..
    } = f;
    fig.flown_s = t;
    tracking.finish(t, &mut fig);
    fig.separation = separation.all;
    fig.separation_in_formation = separation.members;
    Ok(Ok(fig))
}

impl Flight<'_> {
    /// The losses' links cut and restored at their times.
    fn links(&mut self, rig: &mut Rig, t: f64) {
        for (k, l) in self.losses.iter_mut().enumerate() {
            if !l.cut && t >= l.at {
                l.cut = true;
                rig.set_link(l.sysid, false);
                self.tracking.event(t, "loss");
                l.record = Some(self.fig.rejoins.len());
                self.fig.rejoins.push(RejoinFigures {
                    boat: self.s.losses[k].boat,
                    cut_at_s: t,
                    lost_at_s: None,
                    back_at_s: None,
                    rejoined_at_s: None,
                    refused: None,
                    in_slot_s: None,
                });
            }
            if l.cut && !l.restored && t >= l.until {
                l.restored = true;
                rig.set_link(l.sysid, true);
            }
        }
    }

    /// The rejoin record of boat `sysid`'s latest loss.
    fn rejoin_of(&mut self, sysid: u8) -> Option<&mut RejoinFigures> {
        let k = self
            .losses
            .iter()
            .rev()
            .find(|l| l.sysid == sysid && l.cut)?
            .record?;
        self.fig.rejoins.get_mut(k)
    }

    fn index_of(rig: &Rig, sysid: u8) -> Option<usize> {
        rig.roles.usvs.iter().position(|s| *s == sysid)
    }

    fn lead(rig: &Rig) -> Option<usize> {
        rig.control.members().1.and_then(|l| Self::index_of(rig, l))
    }

    /// The 10 Hz housekeeping with `on_lost = continue`; false when the mission would hold.
    fn housekeeping(&mut self, rig: &mut Rig, t: f64) -> bool {
        for change in rig.housekeeping() {
            match change {
                Change::Lost { sysid, reason } => {
                    let out = self.members.is_out(sysid);
                    if !(out || rig.control.can_continue_without(sysid)) {
                        self.fig.held = Some(format!(
                            "vehicle {sysid} lost ({reason}) with no boat left to go on"
                        ));
                        return false;
                    }
                    if out {
                        continue;
                    }
                    let before = Self::lead(rig);
                    rig.control.leave(sysid);
                    self.members.leave(sysid);
                    if let Some(r) = self.rejoin_of(sysid) {
                        r.lost_at_s = Some(t);
                    }
                    let after = Self::lead(rig);
                    if let (Some(from), Some(to)) = (before, after) {
                        if from != to {
                            let cut = self.rejoin_of(sysid).map_or(t, |r| r.cut_at_s);
                            self.successions
                                .push((self.fig.successions.len(), Settle::default()));
                            self.fig.successions.push(SuccessionFigures {
                                from,
                                to,
                                cut_at_s: cut,
                                left_at_s: t,
                                leading_s: None,
                            });
                        }
                    }
                }
                Change::Back { sysid } => {
                    if self.members.is_out(sysid) {
                        let altitude = rig.cfg.formation.altitude;
                        let steps = rig.plan.prepare_steps(sysid, &rig.registry, altitude);
                        self.members.back(sysid, steps);
                        self.tracking.event(t, "rejoin");
                        if let Some(r) = self.rejoin_of(sysid) {
                            r.back_at_s = Some(t);
                        }
                    }
                }
            }
        }
        let now = rig.now();
        let fs = &rig.cfg.failsafe;
        let status = rig.control.status();
        let ticks = rig.control.ticks();
        let out = self.members.out();
        let breach = self.guard.check(
            &rig.roles,
            out,
            &rig.registry,
            status,
            ticks,
            &rig.cfg.geofence,
            fs,
            now,
        );
        if let (Some(v), false) = (breach, self.fig.guard.held) {
            let g = &mut self.fig.guard;
            g.held = true;
            g.first_s = Some(t);
            g.first_id = Some(v.id);
            g.first_message = Some(v.message);
        }
        let mut outs = Vec::new();
        let back = self.members.poll(
            &rig.registry,
            now,
            &rig.cfg.timeouts,
            &mut outs,
            &mut self.originals,
        );
        for id in back {
            self.guard.rejoined(id);
            match rig.control.rejoin(id, &rig.registry) {
                Ok(_) => {
                    if let Some(r) = self.rejoin_of(id) {
                        r.rejoined_at_s = Some(t);
                    }
                }
                Err(e) => {
                    self.members.leave(id);
                    if let Some(r) = self.rejoin_of(id) {
                        r.refused = Some(format!("{}: {e}", reason_of(&e)));
                    }
                }
            }
        }
        for (id, o) in outs {
            rig.send_out(id, o);
        }
        true
    }

    /// The formation changes due at `t`, as `PUT /formation` applies them.
    fn changes(&mut self, rig: &mut Rig, t: f64) {
        let Some(c) = self.s.changes.get(self.next_change) else {
            return;
        };
        if t < c.at_s {
            return;
        }
        let k = self.next_change;
        self.next_change += 1;
        let Some(def) = change_def(self.s, k) else {
            return;
        };
        let record = self.fig.changes.len();
        let applied = rig.control.set_formation(&def);
        self.fig.changes.push(ChangeFigures {
            at_s: t,
            largest_move_m: c.largest_move_m,
            refused: applied
                .as_ref()
                .err()
                .map(|e| format!("{}: {e}", reason_of(e))),
            in_slot_s: None,
        });
        self.tracking.event(t, "change");
        self.change = applied.is_ok().then(|| ChangeState {
            record,
            settle: Some(Settle::default()),
        });
    }

    /// A tick that did not step (a pause): no hold goes on through it.
    fn interrupted(&mut self, t: f64) {
        self.formed.update(t, false);
        if let Some(c) = self.change.as_mut().and_then(|c| c.settle.as_mut()) {
            c.update(t, false);
        }
        for (_, s) in &mut self.successions {
            s.update(t, false);
        }
        for l in &mut self.losses {
            l.settle.update(t, false);
        }
    }

    /// A controller step's figures at `t`.
    fn measure(&mut self, rig: &Rig, t: f64) {
        let st = rig.control.status();
        let (active, _) = rig.control.members();
        let lead = Self::lead(rig);
        self.errors.clear();
        self.errors.extend(st.usvs.iter().map(|u| u.e_p.norm()));
        let e = st.uav.e;
        let step = Step {
            t,
            errors: &self.errors,
            active,
            lead,
            copter_xy_m: e.x.hypot(e.y),
        };
        let settled = !rig.control.in_transition() && step.followers_in_slot();
        if self.trace && ((t * 50.0).round() as i64) % 50 == 0 {
            trace(rig, t, &self.errors, lead);
        }
        if self.fig.formed_s.is_none() {
            if let Some(at) = self.formed.update(t, settled) {
                self.fig.formed_s = Some(at);
                self.tracking.confirm(at + HOLD_S);
            }
        }
        self.tracking.push(&step);
        if self.fig.formed_s.is_some_and(|f| t >= f + HOLD_S) {
            let g = &mut self.fig.guard;
            for (i, e) in self.errors.iter().enumerate() {
                if active.get(i) == Some(&true) {
                    g.usv_error_max_m = g.usv_error_max_m.max(*e);
                }
            }
            g.uav_error_max_m = g.uav_error_max_m.max(st.uav.e.norm());
        }
        if let Some(c) = self.change.as_mut() {
            if let Some(at) = c.settle.as_mut().and_then(|s| s.update(t, settled)) {
                if let Some(r) = self.fig.changes.get_mut(c.record) {
                    r.in_slot_s = Some(at - r.at_s);
                }
                c.settle = None;
            }
        }
        for (k, s) in &mut self.successions {
            let Some(r) = self.fig.successions.get_mut(*k) else {
                continue;
            };
            if r.leading_s.is_some() || lead != Some(r.to) {
                continue;
            }
            let ok = self.errors.get(r.to).is_some_and(|e| *e < IN_SLOT_M);
            if let Some(at) = s.update(t, ok) {
                r.leading_s = Some(at - r.left_at_s);
            }
        }
        let transition = rig.control.in_transition();
        for l in &mut self.losses {
            let Some(r) = l.record.and_then(|k| self.fig.rejoins.get_mut(k)) else {
                continue;
            };
            let (Some(back), Some(_), None) = (r.back_at_s, r.rejoined_at_s, r.in_slot_s) else {
                continue;
            };
            let ok = !transition
                && active.get(r.boat) == Some(&true)
                && self.errors.get(r.boat).is_some_and(|e| *e < IN_SLOT_M);
            if let Some(at) = l.settle.update(t, ok) {
                r.in_slot_s = Some(at - back);
            }
        }
    }
}

/// One line of the trace at `t`: each boat's error from its slot, the boat that leads, the
/// transition, each boat's position, speed and mode, the copter's position and error.
fn trace(rig: &Rig, t: f64, errors: &[f64], lead: Option<usize>) {
    let boats: Vec<String> = rig
        .roles
        .usvs
        .iter()
        .filter_map(|id| rig.plant.status(usize::from(id.saturating_sub(1))))
        .map(|s| {
            format!(
                "[{:.1},{:.1} v{:.2} m{}]",
                s.position.x,
                s.position.y,
                s.velocity.norm(),
                s.mode
            )
        })
        .collect();
    let e: Vec<f64> = errors.iter().map(|e| (e * 100.0).round() / 100.0).collect();
    let targets: Vec<String> = rig
        .control
        .status()
        .usvs
        .iter()
        .map(|s| format!("[{:.1},{:.1}]", s.p_d.x, s.p_d.y))
        .collect();
    let uav = rig.control.status().uav.e;
    let copter = rig
        .plant
        .status(rig.roles.usvs.len())
        .map(|u| {
            format!(
                "[{:.1},{:.1},{:.1}]",
                u.position.x, u.position.y, u.position.z
            )
        })
        .unwrap_or_default();
    eprintln!(
        "t {t:6.1} e {e:?} lead {lead:?} pace {:.2} transition {} boats {} targets {} copter {copter} e [{:.2},{:.2},{:.2}]",
        rig.control.pace(),
        rig.control.in_transition(),
        boats.join(" "),
        targets.join(" "),
        uav.x,
        uav.y,
        uav.z
    );
}
