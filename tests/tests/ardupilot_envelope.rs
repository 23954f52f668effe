//! The field envelope on real ArduPilot SITL: four Rover motorboats and one Copter quad,
//! each SITL instance at its own home (a line 4 m apart; SITL otherwise puts every vehicle on
//! one spot), flown by the bridge with `config/ardupilot-envelope.toml` (a 30 m square route
//! with 90-degree corners at 0.7 m/s, a V behind the leader, the copter at 12 m, the
//! vehicles' own GCS failsafes and fence armed by the preparation). Ignored by default (it
//! needs the binaries and takes about eight minutes); `scripts/test.sh` runs it with
//! `--ignored` whenever the SITL directory exists (`ARDUPILOT_SITL_DIR`).
//!
//! Two rigs, one per test, which may run at once and beside `ardupilot_sitl.rs` (instances
//! 10-19, TCP 15760+): instances 50-54 on TCP 16760 + 10 i (the earth's axes, the bridge in
//! this process) and 55-59 on TCP 16860 + 10 i (the leader's axes, the `bridge` binary as a
//! child process, since the test must SIGKILL it). Every fixed port is below Linux's
//! ephemeral range (32768-60999), where any outgoing connection may hold it as its own. A referee reads each vehicle's own
//! GLOBAL_POSITION_INT and HEARTBEAT on its second port (`tests::referee`; its heartbeat is
//! ground station 254's, so it never feeds the vehicles' GCS failsafe).
//!
//! Checked while flying, each with a bounded wait, and every figure printed:
//!
//! 1. the route in both offset axes: over the 120 s from the confirmed hold after the forming
//!    up (docs/results.md, "How the windows are measured"; formed = no transition under way,
//!    every follower within 1 m of its slot and the copter within 1 m horizontally and 0.5 m
//!    in altitude for 10 s), followers' RMS <= 0.3 m and max <= 0.6 m, the copter's
//!    horizontal RMS <= 0.1 m, the mission running throughout (0 holds); as the bridge sees
//!    it and as the referee does (a follower's own position against the leader's own
//!    position plus the offset as the bridge turned it: `p_d - p_leader` of the telemetry;
//!    the copter's own position against the boats' own centroid plus its offset);
//! 2. (earth's axes) a formation change that moves two slots by 10.4 m during the route:
//!    every boat within 1 m of its new slot for 10 s from at most 40 s after the request,
//!    as both see it (the referee: the leader's own position plus the new offset), the
//!    boats never closer than `min_separation_m` (the referee's positions), 0 holds;
//! 3. (earth's axes) the holds the rig can make, 60 s each, the copter's height (referee)
//!    within 0.5 m of where it was when the hold began: a boat lost with `on_lost = "hold"`
//!    (its link silenced by a proxy), the operator's hold;
//! 4. (leader's axes) the bridge SIGKILLed while running: each vehicle's own failsafe (the
//!    referee's view of its mode): the copter in RTL within FS_GCS_TIMEOUT + 2 s of the
//!    kill, each boat in HOLD within FS_GCS_TIMEOUT + FS_TIMEOUT (Rover's 1.5 s) + 2 s; then
//!    a boat pushed beyond its own fence by a second ground station (system id 250: GUIDED,
//!    position targets 40 m past FENCE_RADIUS) is stopped by its own fence with the bridge
//!    gone (at the fence, by Rover's avoidance, or in HOLD, FENCE_ACTION 2, once breached);
//! 5. (leader's axes, `on_lost = "continue"`) a follower's link silenced for 20 s: the rest
//!    within the bounds of 1 and the copter within 1 m of their centroid from 10 s after the
//!    silence on, no hold; the leader's link silenced: a successor leads within 10 s
//!    (`status.formation.leader`); each boat back within 1 m of its slot (for 10 s) within
//!    60 s of its link's return.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use ardupilot::GeoPlane;
use bridge::config::{Config, OnLost};
use bridge::link::Endpoint;
use bridge::model::{FormationAxes, MissionState, Request, Status, Telemetry, VehicleKind};
use bridge::service;
use nalgebra::Vector2;
use tests::referee::Referee;
use tests::remote::{BridgeProcess, Driver, View};
use tests::sitl::{home_at, rms_max, Ports, Rig};
use tests::Proxy;
use tokio::time::Instant;

/// The earth's-axes rig (the bridge in this process) and the leader's-axes rig (the binary).
const EARTH: Ports = Ports {
    base_port: 16760,
    first_instance: 50,
};
const LEADER: Ports = Ports {
    base_port: 16860,
    first_instance: 55,
};

/// The homes, north and east of the configuration's origin (m): a line south from the
/// square's south-west corner, 4 m apart; the copter last.
const HOMES_NE: [[f64; 2]; 5] = [
    [-15.0, -15.0],
    [-19.0, -15.0],
    [-23.0, -15.0],
    [-27.0, -15.0],
    [-31.0, -15.0],
];

/// How old a referee fix may be (s).
const FRESH: Duration = Duration::from_millis(500);
/// The window of check 1 (s).
const WINDOW_S: f64 = 120.0;
/// How long a link is silenced in check 5 (s), and how long each hold of check 3 lasts.
const SILENCE_S: f64 = 20.0;
const HOLD_S: f64 = 60.0;
/// Rover HOLD, Copter RTL and GUIDED (custom_mode).
const ROVER_HOLD: u32 = ardupilot::mode::ROVER_HOLD.number;
const ROVER_GUIDED: u32 = ardupilot::mode::ROVER_GUIDED.number;
const COPTER_RTL: u32 = ardupilot::mode::COPTER_RTL.number;

fn config(ports: Ports) -> Config {
    tests::sitl::repo_config("ardupilot-envelope.toml", ports)
}

fn homes(cfg: &Config) -> Vec<bridge::geo::Geo> {
    let origin = cfg.origin.expect("the configuration's origin");
    HOMES_NE.iter().map(|ne| home_at(origin, *ne)).collect()
}

/// One telemetry frame as the bridge and the referee see it.
struct Look {
    frame: Arc<Telemetry>,
    status: Arc<Status>,
    /// The boats in the formation (indices, formation order) and the one that leads.
    members: Vec<usize>,
    leader: Option<usize>,
    /// Each follower in the formation: (index, bridge's error, referee's error).
    followers: Vec<(usize, f64, Option<f64>)>,
    /// The leader's error from its slot on the route: (bridge, referee).
    lead: Option<(f64, Option<f64>)>,
    uav_h: Option<f64>,
    uav_alt_err: Option<f64>,
    ref_uav_h: Option<f64>,
    /// The copter's height above its home (referee).
    ref_uav_height: Option<f64>,
    /// Every boat's own position (referee).
    ref_boats: Option<Vec<[f64; 2]>>,
    /// The smallest distance between two boats of the formation (referee).
    ref_sep: Option<f64>,
}

fn sub(a: [f64; 2], b: [f64; 2]) -> Vector2<f64> {
    Vector2::new(a[0] - b[0], a[1] - b[1])
}

/// The smallest distance between two of `at`.
fn min_distance(at: &[[f64; 2]]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (i, a) in at.iter().enumerate() {
        for b in &at[i + 1..] {
            let d = sub(*a, *b).norm();
            best = Some(best.map_or(d, |x| x.min(d)));
        }
    }
    best
}

/// The referee with the mission plane.
struct Eye {
    referee: Referee,
    plane: GeoPlane,
    sysids: Vec<u8>,
    name: &'static str,
}

impl Eye {
    fn new(name: &'static str, rig: &Rig, cfg: &Config) -> Self {
        let sysids: Vec<u8> = cfg.vehicles.iter().map(|v| v.sysid).collect();
        let referee = Referee::start(&rig.referee_ports(), &sysids, Duration::from_secs(60));
        Self {
            referee,
            plane: GeoPlane::new(cfg.origin.expect("origin")),
            sysids,
            name,
        }
    }

    fn boats(&self) -> usize {
        self.sysids.len() - 1
    }

    fn index(&self, sysid: u8) -> usize {
        self.sysids.iter().position(|s| *s == sysid).expect("sysid")
    }

    /// Each vehicle's position (referee).
    fn places(&self) -> Option<Vec<tests::referee::Place>> {
        self.referee.positions(&self.plane, FRESH)
    }

    fn look(&self, frame: Arc<Telemetry>, status: Arc<Status>) -> Look {
        let n = self.boats();
        let places = self.places();
        let ref_boats: Option<Vec<[f64; 2]>> = places
            .as_ref()
            .map(|p| p[..n].iter().map(|q| q.ne).collect());
        let members: Vec<usize> = (0..n)
            .filter(|i| !status.formation.out.contains(&self.sysids[*i]))
            .collect();
        let leader = status.formation.leader.map(|s| self.index(s));
        let running = frame.state == MissionState::Running && frame.usvs.len() == n;
        let mut followers = Vec::new();
        let mut lead = None;
        if let (true, Some(l)) = (running, leader) {
            let bl = frame.usvs[l].position_ned;
            for &k in members.iter().filter(|k| **k != l) {
                let u = &frame.usvs[k];
                let want = sub(u.desired_ned, bl);
                let referee = ref_boats.as_ref().map(|p| (sub(p[k], p[l]) - want).norm());
                followers.push((k, u.error_m, referee));
            }
            let referee = ref_boats
                .as_ref()
                .map(|p| sub(p[l], frame.usvs[l].desired_ned).norm());
            lead = Some((frame.usvs[l].error_m, referee));
        }
        let (mut uav_h, mut uav_alt_err, mut ref_uav_h) = (None, None, None);
        if let (true, Some(u)) = (running, frame.uav.as_ref()) {
            uav_h = Some(u.error[0].hypot(u.error[1]));
            uav_alt_err = Some(u.error[2]);
            if let (Some(p), false) = (&places, members.is_empty()) {
                let k = members.len() as f64;
                let mean = |f: &dyn Fn(usize) -> [f64; 2]| {
                    let s = members
                        .iter()
                        .fold(Vector2::zeros(), |a, i| a + Vector2::from(f(*i)));
                    s / k
                };
                let cr = mean(&|i| p[i].ne);
                let cb = mean(&|i| frame.usvs[i].position_ned);
                let c = Vector2::from(p[n].ne);
                let t = Vector2::new(u.target[0], u.target[1]);
                ref_uav_h = Some(((c - cr) - (t - cb)).norm());
            }
        }
        let ref_sep = ref_boats.as_ref().and_then(|p| {
            let at: Vec<[f64; 2]> = members.iter().map(|i| p[*i]).collect();
            min_distance(&at)
        });
        Look {
            frame,
            status,
            members,
            leader,
            followers,
            lead,
            uav_h,
            uav_alt_err,
            ref_uav_h,
            ref_uav_height: places.as_ref().map(|p| p[n].height_m),
            ref_boats,
            ref_sep,
        }
    }
}

/// Follows a bridge: its telemetry frames with the status of the moment.
struct Follow {
    view: View,
    rx: tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
}

impl Follow {
    fn new(view: View) -> Self {
        let rx = view.telemetry.subscribe();
        Self { view, rx }
    }

    /// The next frame and the status (at most 3 s away).
    async fn next(&mut self) -> (Arc<Telemetry>, Arc<Status>) {
        let f = tests::sitl::next_frame(&mut self.rx).await;
        (f, self.view.now())
    }
}

/// The mission must be running, every vehicle in the formation armed in GUIDED (a boat out
/// of it is not the formation's).
fn assert_flying(name: &str, what: &str, st: &Status) {
    assert_eq!(
        st.state,
        MissionState::Running,
        "{name}: {what}: the mission left running (a hold): {:?}",
        st.reason
    );
    for v in &st.vehicles {
        if st.formation.out.contains(&v.sysid) {
            continue;
        }
        assert!(
            v.armed && v.mode == "GUIDED",
            "{name}: {what}: vehicle {} {} armed={}",
            v.sysid,
            v.mode,
            v.armed
        );
    }
}

/// Figures over a span of frames.
#[derive(Default)]
struct Series {
    bridge: BTreeMap<u8, Vec<f64>>,
    referee: BTreeMap<u8, Vec<f64>>,
    uav_h: Vec<f64>,
    ref_uav_h: Vec<f64>,
    uav_alt: Vec<f64>,
    ref_uav_height: Vec<f64>,
    min_sep: Option<f64>,
    span: Option<(f64, f64)>,
}

impl Series {
    fn add(&mut self, eye: &Eye, l: &Look, since: f64) {
        self.span = Some((self.span.map_or(since, |s| s.0), since));
        for (k, b, r) in &l.followers {
            let id = eye.sysids[*k];
            self.bridge.entry(id).or_default().push(*b);
            if let Some(r) = r {
                self.referee.entry(id).or_default().push(*r);
            }
        }
        if let Some(h) = l.uav_h {
            self.uav_h.push(h);
        }
        if let Some(h) = l.ref_uav_h {
            self.ref_uav_h.push(h);
        }
        if let Some(z) = l.uav_alt_err {
            self.uav_alt.push(z);
        }
        if let Some(z) = l.ref_uav_height {
            self.ref_uav_height.push(z);
        }
        if let Some(s) = l.ref_sep {
            self.min_sep = Some(self.min_sep.map_or(s, |m| m.min(s)));
        }
    }

    fn figures(m: &BTreeMap<u8, Vec<f64>>) -> Vec<(u8, f64, f64, usize)> {
        m.iter()
            .map(|(id, xs)| {
                let (r, x) = rms_max(xs);
                (*id, r, x, xs.len())
            })
            .collect()
    }

    /// Prints the figures; asserts the followers' RMS and max and (`c_rms` given) the
    /// copter's horizontal RMS in both views, with enough samples.
    fn report_and_check(&self, name: &str, what: &str, f_rms: f64, f_max: f64, c_rms: Option<f64>) {
        let (from, to) = self.span.unwrap_or_default();
        println!("{name}: {what}: samples from {from:.1} s to {to:.1} s");
        for (view, m) in [("bridge", &self.bridge), ("referee", &self.referee)] {
            for (id, rms, max, n) in Self::figures(m) {
                println!(
                    "{name}: {what}: {view}: follower {id} RMS {rms:.3} m, max {max:.3} m ({n} samples)"
                );
                assert!(n > 50, "{name}: {what}: {view}: follower {id}: {n} samples");
                assert!(
                    rms <= f_rms && max <= f_max,
                    "{name}: {what}: {view}: follower {id} RMS {rms:.3} m (bound {f_rms}), max {max:.3} m (bound {f_max})"
                );
            }
        }
        for (view, xs) in [("bridge", &self.uav_h), ("referee", &self.ref_uav_h)] {
            let (rms, max) = rms_max(xs);
            println!(
                "{name}: {what}: {view}: copter horizontal RMS {rms:.3} m, max {max:.3} m ({} samples)",
                xs.len()
            );
            assert!(xs.len() > 50, "{name}: {what}: {view}: copter samples");
            if let Some(c_rms) = c_rms {
                assert!(
                    rms <= c_rms,
                    "{name}: {what}: {view}: copter horizontal RMS {rms:.3} m (bound {c_rms})"
                );
            }
        }
        let (z_rms, z_max) = rms_max(&self.uav_alt);
        let alt = self.ref_uav_height.clone();
        let (lo, hi) = (
            alt.iter().copied().fold(f64::INFINITY, f64::min),
            alt.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        println!(
            "{name}: {what}: copter altitude error RMS {z_rms:.3} m, max {z_max:.3} m (bridge); height {lo:.2}-{hi:.2} m (referee); boats at least {:.2} m apart (referee)",
            self.min_sep.unwrap_or(f64::NAN)
        );
    }
}

/// Follows the forming up after Start until the formation is formed and the hold confirmed
/// (no transition, every follower within 1 m, the copter within 1 m and 0.5 m, for 10 s),
/// at most `bound` after `t_run`; returns the confirmed hold and the smallest separation
/// seen (referee).
async fn form_up(eye: &Eye, fo: &mut Follow, t_run: Instant, bound: f64) -> (Instant, f64) {
    let name = eye.name;
    let mut since: Option<Instant> = None;
    let mut min_sep = f64::INFINITY;
    loop {
        let (f, st) = fo.next().await;
        assert_flying(name, "forming up", &st);
        let l = eye.look(f, st);
        if let Some(s) = l.ref_sep {
            min_sep = min_sep.min(s);
        }
        let now = Instant::now();
        let inside = !l.status.formation.transition
            && !l.followers.is_empty()
            && l.followers.iter().all(|(_, b, _)| *b < 1.0)
            && l.uav_h.is_some_and(|h| h < 1.0)
            && l.uav_alt_err.is_some_and(|z| z.abs() < 0.5);
        since = if inside { since.or(Some(now)) } else { None };
        if let Some(t) = since {
            if now.duration_since(t) >= Duration::from_secs(10) {
                println!(
                    "{name}: formed {:.1} s after running (confirmed {:.1} s); boats at least {min_sep:.2} m apart while forming up (referee)",
                    t.duration_since(t_run).as_secs_f64(),
                    now.duration_since(t_run).as_secs_f64()
                );
                return (now, min_sep);
            }
        }
        assert!(
            now.duration_since(t_run).as_secs_f64() < bound,
            "{name}: not formed within {bound} s of running: transition {}, followers {:?}, copter {:?} / {:?}",
            l.status.formation.transition,
            l.followers,
            l.uav_h,
            l.uav_alt_err
        );
    }
}

/// Check 1: the boats form up from `t_run` (bound 150 s), then the route's window from the
/// confirmed hold.
async fn form_up_and_fly_the_route(eye: &Eye, fo: &mut Follow, t_run: Instant) {
    let (formed, _) = form_up(eye, fo, t_run, 150.0).await;
    route_window(eye, fo, formed, "the route, 120 s from the confirmed hold").await;
}

/// The route over `WINDOW_S` from `from` (the confirmed hold).
async fn route_window(eye: &Eye, fo: &mut Follow, from: Instant, what: &str) {
    let mut s = Series::default();
    loop {
        let (f, st) = fo.next().await;
        assert_flying(eye.name, what, &st);
        let since = from.elapsed().as_secs_f64();
        if since >= WINDOW_S {
            break;
        }
        let l = eye.look(f, st);
        s.add(eye, &l, since);
    }
    s.report_and_check(eye.name, what, 0.3, 0.6, Some(0.1));
}

/// Each boat's error from its slot given as offsets `slots` in the earth's axes (from the
/// leader, index 0): (bridge, referee) per boat, the leader's from its slot on the route.
fn slot_errors(l: &Look, slots: &[[f64; 2]]) -> Vec<(f64, Option<f64>)> {
    let f = &l.frame;
    let b0 = f.usvs[0].position_ned;
    (0..slots.len())
        .map(|k| {
            if k == 0 {
                return l.lead.unwrap_or((f64::INFINITY, None));
            }
            let want = sub(slots[k], slots[0]);
            let bridge = (sub(f.usvs[k].position_ned, b0) - want).norm();
            let referee = l
                .ref_boats
                .as_ref()
                .map(|p| (sub(p[k], p[0]) - want).norm());
            (bridge, referee)
        })
        .collect()
}

/// Check 2: the formation changes to `slots` (earth's axes) during the route.
async fn formation_change(
    eye: &Eye,
    fo: &mut Follow,
    driver: &Driver<'_>,
    base: &bridge::model::FormationDef,
    slots: Vec<[f64; 2]>,
) {
    let name = eye.name;
    let moved = base
        .usv_offsets
        .iter()
        .zip(&slots)
        .map(|(a, b)| sub(*a, *b).norm())
        .fold(0.0, f64::max);
    let def = bridge::model::FormationDef {
        usv_offsets: slots.clone(),
        ..base.clone()
    };
    let t_req = Instant::now();
    driver
        .request(Request::SetFormation(def.clone()))
        .await
        .expect("formation change");
    println!("{name}: formation change to {slots:?} requested (the longest move {moved:.1} m)");
    let n = slots.len();
    let mut since: Option<Instant> = None;
    let mut arrived: Vec<Option<f64>> = vec![None; n];
    let mut transition_end = None;
    let mut min_sep = f64::INFINITY;
    let mut worst = vec![(0.0f64, 0.0f64); n];
    loop {
        let (f, st) = fo.next().await;
        assert_flying(name, "formation change", &st);
        let l = eye.look(f, st);
        let now = Instant::now();
        let after = now.duration_since(t_req).as_secs_f64();
        if let Some(s) = l.ref_sep {
            min_sep = min_sep.min(s);
        }
        if transition_end.is_none() && after > 1.0 && !l.status.formation.transition {
            transition_end = Some(after);
        }
        let errs = slot_errors(&l, &slots);
        let mut all = true;
        for (k, (b, r)) in errs.iter().enumerate() {
            let inside = *b < 1.0 && r.is_some_and(|r| r < 1.0);
            all &= inside;
            if !inside {
                arrived[k] = None;
            } else if arrived[k].is_none() {
                arrived[k] = Some(after);
            }
            if since.is_some() {
                worst[k] = (worst[k].0.max(*b), worst[k].1.max(r.unwrap_or(0.0)));
            }
        }
        if !all {
            since = None;
            worst = vec![(0.0, 0.0); n];
        } else if since.is_none() {
            since = Some(now);
        }
        if let Some(t) = since {
            if now.duration_since(t) >= Duration::from_secs(10) {
                let at = t.duration_since(t_req).as_secs_f64();
                println!(
                    "{name}: formation change: every boat within 1 m of its new slot from {at:.1} s after the request (for 10 s; confirmed {after:.1} s); per boat from {:?} s; the transition ended {:?} s after the request",
                    arrived
                        .iter()
                        .map(|a| a.map(|x| (x * 10.0).round() / 10.0))
                        .collect::<Vec<_>>(),
                    transition_end.map(|x| (x * 10.0).round() / 10.0)
                );
                println!(
                    "{name}: formation change: largest error over those 10 s (bridge, referee) {:?} m; boats at least {min_sep:.2} m apart (referee) from the request on, status {:?} m",
                    worst
                        .iter()
                        .map(|(a, b)| ((a * 1000.0).round() / 1000.0, (b * 1000.0).round() / 1000.0))
                        .collect::<Vec<_>>(),
                    l.status.formation.min_separation_m
                );
                assert!(
                    at <= 40.0,
                    "{name}: formation change: in the new slots {at:.1} s after the request (bound 40 s)"
                );
                assert!(
                    min_sep >= def.min_separation_m,
                    "{name}: formation change: boats {min_sep:.2} m apart (bound {} m)",
                    def.min_separation_m
                );
                return;
            }
        }
        assert!(
            after < 60.0,
            "{name}: formation change: not in the new slots 50 s after the request: {errs:?}"
        );
    }
}

/// Check 3: the mission holds (already asked for, or about to be); follows the copter's
/// height (referee) for `HOLD_S` from the moment the status says holding, against the height
/// then. Returns the largest departure (m).
async fn hold_check(eye: &Eye, view: &View, what: &str, asked: Instant) -> f64 {
    let name = eye.name;
    let st = view
        .wait(Duration::from_secs(15), |s| {
            s.state == MissionState::Holding
        })
        .await
        .unwrap_or_else(|s| panic!("{name}: {what}: not holding: {:?} {:?}", s.state, s.reason));
    let t_hold = Instant::now();
    println!(
        "{name}: {what}: holding {:.2} s after it was asked for: {:?}",
        t_hold.duration_since(asked).as_secs_f64(),
        st.reason
    );
    let n = eye.boats();
    let start = eye.places().expect("the referee's positions at the hold")[n];
    let mut worst: f64 = 0.0;
    let mut drift: f64 = 0.0;
    let mut samples = 0;
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    while t_hold.elapsed().as_secs_f64() < HOLD_S {
        tick.tick().await;
        let s = view.now();
        assert_eq!(
            s.state,
            MissionState::Holding,
            "{name}: {what}: left the hold: {:?}",
            s.reason
        );
        if let Some(p) = eye.places() {
            let c = p[n];
            worst = worst.max((c.height_m - start.height_m).abs());
            drift = drift.max(sub(c.ne, start.ne).norm());
            samples += 1;
        }
    }
    let modes: Vec<String> = view
        .now()
        .vehicles
        .iter()
        .map(|v| format!("{} {}", v.sysid, v.mode))
        .collect();
    println!(
        "{name}: {what}: over {HOLD_S:.0} s the copter's height (referee) within {worst:.3} m of its {:.2} m at the hold, horizontally within {drift:.2} m ({samples} samples); modes {modes:?}",
        start.height_m
    );
    assert!(samples > 300, "{name}: {what}: {samples} referee samples");
    assert!(
        worst <= 0.5,
        "{name}: {what}: the copter's height moved {worst:.3} m in the hold (bound 0.5 m)"
    );
    worst
}

/// Follows frames until boat `k` is in its slot (no transition under way, the bridge's and
/// the referee's error below 1 m) for 10 s; returns when that began, in s after `from`.
async fn back_in_slot(eye: &Eye, fo: &mut Follow, k: usize, from: Instant, bound: f64) -> f64 {
    let name = eye.name;
    let id = eye.sysids[k];
    let mut since: Option<Instant> = None;
    let mut rejoined = None;
    loop {
        let (f, st) = fo.next().await;
        assert_eq!(
            st.state,
            MissionState::Running,
            "{name}: boat {id} back: a hold: {:?}",
            st.reason
        );
        let l = eye.look(f, st);
        let now = Instant::now();
        let after = now.duration_since(from).as_secs_f64();
        if rejoined.is_none() && l.members.contains(&k) {
            rejoined = Some(after);
            println!("{name}: boat {id} back in the formation {after:.1} s after its link returned (status)");
        }
        let err = if l.leader == Some(k) {
            l.lead
        } else {
            l.followers
                .iter()
                .find(|(i, _, _)| *i == k)
                .map(|(_, b, r)| (*b, *r))
        };
        let inside = !l.status.formation.transition
            && err.is_some_and(|(b, r)| b < 1.0 && r.is_some_and(|r| r < 1.0));
        since = if inside { since.or(Some(now)) } else { None };
        if let Some(t) = since {
            if now.duration_since(t) >= Duration::from_secs(10) {
                let at = t.duration_since(from).as_secs_f64();
                println!(
                    "{name}: boat {id} in its slot (1 m, 10 s) from {at:.1} s after its link returned (confirmed {after:.1} s)"
                );
                return at;
            }
        }
        assert!(
            after < bound + 10.0,
            "{name}: boat {id} not in its slot {bound:.0} s after its link returned: error {err:?}, members {:?}, transition {}",
            l.members,
            l.status.formation.transition
        );
    }
}

/// Check 5, one boat: its link silenced for `SILENCE_S`: the rest within check 1's bounds,
/// the copter within 1 m of their centroid from 10 s after the silence; `successor`: the
/// boat that must lead within 10 s (the leader lost). Then its link back: in its slot
/// within 60 s.
async fn lost_and_back(
    eye: &Eye,
    fo: &mut Follow,
    proxy: &Proxy,
    k: usize,
    successor: Option<u8>,
) -> (Series, Option<f64>, f64, f64) {
    let name = eye.name;
    let id = eye.sysids[k];
    let what = format!("boat {id} lost");
    let t_cut = Instant::now();
    proxy.silence(true);
    println!("{name}: boat {id}'s link silenced");
    let mut s = Series::default();
    // The rest from 10 s after the silence: the copter has re-centred on them by then.
    let mut settled = Series::default();
    let mut out_at = None;
    let mut led_at = None;
    let mut uav_worst: f64 = 0.0;
    let mut near: f64 = f64::INFINITY;
    loop {
        let (f, st) = fo.next().await;
        assert_flying(name, &what, &st);
        let after = t_cut.elapsed().as_secs_f64();
        if after >= SILENCE_S {
            break;
        }
        if out_at.is_none() && st.formation.out.contains(&id) {
            out_at = Some(after);
        }
        if let Some(want) = successor {
            if led_at.is_none() && st.formation.leader == Some(want) {
                led_at = Some(after);
            }
        }
        let l = eye.look(f, st);
        if let Some(p) = &l.ref_boats {
            for (j, q) in p.iter().enumerate() {
                if j != k {
                    near = near.min(sub(*q, p[k]).norm());
                }
            }
        }
        if !l.members.contains(&k) {
            // The rest, from the moment the boat is out of the formation.
            s.add(eye, &l, after);
            if after >= 10.0 {
                settled.add(eye, &l, after);
                let h = l
                    .ref_uav_h
                    .unwrap_or(f64::INFINITY)
                    .max(l.uav_h.unwrap_or(0.0));
                uav_worst = uav_worst.max(h);
            }
        }
    }
    println!(
        "{name}: {what}: out of the formation {:?} s after the silence (status); the copter within {uav_worst:.3} m of the others' centroid from 10 s on (the larger of both views); the others came within {near:.2} m of it (referee)",
        out_at
    );
    if let Some(want) = successor {
        println!("{name}: {what}: boat {want} leads {led_at:?} s after the silence");
        let t = led_at.unwrap_or_else(|| panic!("{name}: {what}: boat {want} never led"));
        assert!(
            t <= 10.0,
            "{name}: {what}: boat {want} led {t:.1} s after the silence (bound 10 s)"
        );
    }
    assert!(
        out_at.is_some(),
        "{name}: {what}: never out of the formation"
    );
    // From the moment the boat is out: the followers' RMS within the route's bound, their
    // largest error within the formed-up tolerance (1 m). Every boat stood still for the
    // pause before the loss (a stale sample: neutral commands) and starts again after it;
    // that stop and start is the transient (0.37-0.69 m, docs/results.md). From 10 s on the
    // route's bounds again; the copter glides to the new centroid meanwhile, so its RMS is
    // judged from 10 s on.
    s.report_and_check(name, &format!("{what}, the rest"), 0.3, 1.0, None);
    settled.report_and_check(
        name,
        &format!("{what}, the rest from 10 s after the silence"),
        0.3,
        0.6,
        Some(0.1),
    );
    assert!(
        uav_worst <= 1.0,
        "{name}: {what}: the copter {uav_worst:.3} m from the others' centroid 10 s after the silence (bound 1 m)"
    );
    proxy.silence(false);
    let t_back = Instant::now();
    println!("{name}: boat {id}'s link back");
    let at = back_in_slot(eye, fo, k, t_back, 60.0).await;
    assert!(
        at <= 60.0,
        "{name}: boat {id} in its slot {at:.1} s after its link returned (bound 60 s)"
    );
    (s, led_at, at, near)
}

/// Check 4: the bridge SIGKILLed; each vehicle's own failsafe; then a boat pushed past its
/// fence by a second ground station.
async fn killed(eye: &Eye, rig: &Rig, bridge: &mut BridgeProcess, cfg: &Config) {
    let name = eye.name;
    let n = eye.boats();
    let gcs = cfg.failsafe.on_ground_station_loss.timeout_s;
    let before: Vec<_> = (0..=n).map(|i| eye.referee.beat(i)).collect();
    println!("{name}: modes before the kill (referee): {before:?}");
    bridge.kill();
    let t_kill = std::time::Instant::now();
    println!("{name}: the bridge SIGKILLed");
    // Rover acts FS_TIMEOUT (1.5 s) after its GCS failsafe begins; Copter at once.
    let bound = |i: usize| if i < n { gcs + 1.5 + 2.0 } else { gcs + 2.0 };
    let want = |i: usize| if i < n { ROVER_HOLD } else { COPTER_RTL };
    let mut at: Vec<Option<f64>> = vec![None; n + 1];
    while t_kill.elapsed().as_secs_f64() < gcs + 1.5 + 5.0 && at.iter().any(|a| a.is_none()) {
        for (i, a) in at.iter_mut().enumerate() {
            if a.is_none() {
                if let Some(b) = eye
                    .referee
                    .beats_since(i, t_kill)
                    .iter()
                    .find(|b| b.custom_mode == want(i) && b.since >= t_kill)
                {
                    *a = Some(b.since.duration_since(t_kill).as_secs_f64());
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    for (i, a) in at.iter().enumerate() {
        let mode = if i < n { "HOLD" } else { "RTL" };
        println!(
            "{name}: after the kill: vehicle {} in {mode} {:?} s after it (bound {:.1} s); modes seen {:?}",
            eye.sysids[i],
            a.map(|x| (x * 100.0).round() / 100.0),
            bound(i),
            eye.referee
                .beats_since(i, t_kill)
                .iter()
                .map(|b| (b.custom_mode, b.armed, (b.since.saturating_duration_since(t_kill).as_secs_f64() * 100.0).round() / 100.0))
                .collect::<Vec<_>>()
        );
        for (t, text) in eye.referee.texts_since(i, t_kill) {
            println!(
                "{name}:   vehicle {} {:.2} s: {text}",
                eye.sysids[i],
                t.duration_since(t_kill).as_secs_f64()
            );
        }
    }
    for (i, a) in at.iter().enumerate() {
        let t = a.unwrap_or_else(|| {
            panic!(
                "{name}: vehicle {} never took its failsafe action after the kill",
                eye.sysids[i]
            )
        });
        assert!(
            t <= bound(i),
            "{name}: vehicle {} took its failsafe action {t:.2} s after the kill (bound {:.1} s)",
            eye.sysids[i],
            bound(i)
        );
    }
    push_past_the_fence(eye, rig, cfg, n - 1).await;
}

/// A second ground station (system id 250, on the boat's third port) puts boat `k` in
/// GUIDED and sends it position targets beyond its own fence (FENCE_RADIUS about its
/// home); the boat's own fence must stop it with the bridge gone: Rover in GUIDED stops at
/// the fence (its avoidance, AVOID_ENABLE's default, treats the fence as a wall: measured,
/// no breach and no mode change) or, breached, takes FENCE_ACTION (HOLD).
async fn push_past_the_fence(eye: &Eye, rig: &Rig, cfg: &Config, k: usize) {
    use mavlink::dialects::ardupilotmega::{
        MavCmd, MavFrame, MavMessage, PositionTargetTypemask, COMMAND_LONG_DATA,
        SET_POSITION_TARGET_GLOBAL_INT_DATA,
    };
    use mavlink::{MavConnection, MavHeader};
    let name = eye.name;
    let id = eye.sysids[k];
    let radius = 2.0 * cfg.geofence.radius_m;
    let home = eye.plane.to_ned(&rig.homes[k]);
    let home = [home.x, home.y];
    // Outward, from the origin through the boat's home, 40 m beyond the fence.
    let dir = Vector2::from(home).normalize();
    let target = Vector2::from(home) + dir * (radius + 40.0);
    let geo = eye
        .plane
        .to_global_int(&nalgebra::Vector3::new(target.x, target.y, 0.0));
    let port = rig.ports.third(k);
    let conn = Arc::new(
        mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}")).expect("a hand"),
    );
    let header = MavHeader {
        system_id: 250,
        component_id: 190,
        sequence: 0,
    };
    let guided = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        param2: ROVER_GUIDED as f32,
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        target_system: id,
        target_component: 1,
        ..Default::default()
    });
    let goto = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        lat_int: geo.lat,
        lon_int: geo.lon,
        alt: 0.0,
        type_mask: PositionTargetTypemask::from_bits_truncate(0x0DF8),
        target_system: id,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ..Default::default()
    });
    // The connection's reads keep the socket drained; the replies do not matter.
    let reader = conn.clone();
    std::thread::spawn(move || while reader.recv().is_ok() {});
    let t0 = std::time::Instant::now();
    let dist = |eye: &Eye| {
        eye.referee
            .positions(&eye.plane, Duration::from_secs(2))
            .map(|p| sub(p[k].ne, home).norm())
    };
    println!(
        "{name}: ground station 250 pushes boat {id} from {:.1} m from its home toward {:.0} m (its fence: {radius:.0} m)",
        dist(eye).unwrap_or(f64::NAN),
        radius + 40.0 + Vector2::from(home).norm() - Vector2::from(home).norm()
    );
    let mut guided_at = None;
    let mut crossed_at = None;
    let mut held_at = None;
    let mut farthest: f64 = 0.0;
    // Rover's avoidance (AVOID_ENABLE's default includes the fence) treats the fence as a
    // wall in GUIDED: the boat stops at it without a breach, and so without FENCE_ACTION.
    // Stopped: within 1 m over the last 15 s, near or past the fence.
    let mut track: std::collections::VecDeque<(f64, f64)> = Default::default();
    let mut stopped_at = None;
    let mut last_send = None::<std::time::Instant>;
    while t0.elapsed() < Duration::from_secs(90) {
        let beat = eye.referee.beat(k);
        let mode = beat.map(|b| b.custom_mode);
        if guided_at.is_none() && mode == Some(ROVER_GUIDED) {
            guided_at = Some(t0.elapsed().as_secs_f64());
        }
        if last_send.is_none_or(|t| t.elapsed() >= Duration::from_millis(500)) && held_at.is_none()
        {
            if guided_at.is_none() {
                let _ = conn.send(&header, &guided);
            }
            let _ = conn.send(&header, &goto);
            last_send = Some(std::time::Instant::now());
        }
        if let Some(d) = dist(eye) {
            let now = t0.elapsed().as_secs_f64();
            farthest = farthest.max(d);
            if crossed_at.is_none() && d > radius {
                crossed_at = Some(now);
            }
            track.push_back((now, d));
            while track.front().is_some_and(|(t, _)| now - t > 15.0) {
                track.pop_front();
            }
            let (lo, hi) = track
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, d)| {
                    (lo.min(*d), hi.max(*d))
                });
            let spanned = track.front().is_some_and(|(t, _)| now - t >= 14.5);
            if stopped_at.is_none() && spanned && hi - lo < 1.0 && d > radius - 15.0 {
                stopped_at = Some(now);
                break;
            }
        }
        if held_at.is_none() && guided_at.is_some() && mode == Some(ROVER_HOLD) {
            held_at = Some(t0.elapsed().as_secs_f64());
        }
        if let Some(h) = held_at {
            if t0.elapsed().as_secs_f64() > h + 5.0 {
                break;
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let texts: Vec<String> = eye
        .referee
        .texts_since(k, t0)
        .into_iter()
        .map(|(t, s)| format!("{:.1} s {s}", t.duration_since(t0).as_secs_f64()))
        .collect();
    println!(
        "{name}: the push: GUIDED {guided_at:?} s, beyond {radius:.0} m {crossed_at:?} s, HOLD {held_at:?} s, stopped (within 1 m for 15 s) {stopped_at:?} s after it began; farthest {farthest:.1} m from home; now {:.1} m; boat {id}'s messages {texts:?}",
        dist(eye).unwrap_or(f64::NAN)
    );
    let guided = guided_at.unwrap_or_else(|| panic!("{name}: boat {id} never took GUIDED"));
    assert!(
        farthest < radius + 10.0,
        "{name}: boat {id} went {farthest:.1} m from home, toward its target {:.0} m beyond the fence",
        40.0
    );
    let Some(held) = held_at else {
        // Stopped at the fence by the firmware (the home it measures from is where the boat
        // armed, a few metres from the configured one: hence the 10 m).
        assert!(
            stopped_at.is_some(),
            "{name}: boat {id} neither in HOLD nor stopped at its fence (farthest {farthest:.1} m from home)"
        );
        return;
    };
    let crossed = crossed_at.unwrap_or_else(|| {
        panic!("{name}: boat {id} in HOLD {held:.1} s after the push began, never beyond {radius:.0} m ({farthest:.1} m)")
    });
    assert!(
        guided < held && crossed <= held + 0.5,
        "{name}: HOLD before the fence"
    );
    assert!(
        held - crossed <= 5.0,
        "{name}: boat {id} in HOLD {:.1} s after it crossed its fence",
        held - crossed
    );
}

/// The earth's axes, the bridge in this process, `on_lost = "hold"`: checks 1, 2 and 3.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs ArduPilot SITL; scripts/test.sh runs it when the SITL directory exists"]
async fn envelope_in_the_earths_axes() {
    let name = "earth";
    let mut cfg = config(EARTH);
    cfg.formation.axes = FormationAxes::Earth;
    cfg.failsafe.on_lost = OnLost::Hold;
    let rig = Rig::start(EARTH, &homes(&cfg));
    // Boat 3's link through a proxy that can go quiet.
    let lost = 2;
    let proxy = Proxy::start(EARTH.bridge(lost)).await.expect("proxy");
    cfg.vehicles[lost].endpoint = Endpoint::TcpOut {
        host: "127.0.0.1".into(),
        port: proxy.port,
    };
    let base = cfg.formation.clone();
    let uav_id = cfg
        .vehicles
        .iter()
        .find(|v| v.kind == VehicleKind::Uav)
        .map(|v| v.sysid);
    tests::capture_logs();
    let running = service::start(cfg.clone(), None).await.expect("service");
    let h = running.handle.clone();
    let eye = Eye::new(name, &rig, &cfg);
    let view = View::of(&h);
    let driver = Driver::InProcess(&h);
    let mut fo = Follow::new(view.clone());
    tests::sitl::start_when_positioned(&h).await;
    let t_run = Instant::now();
    // 1. The route.
    form_up_and_fly_the_route(&eye, &mut fo, t_run).await;

    // 2. A formation change during the route: the V's wings out to 14 m (10.4 m each).
    let slots = vec![[0.0, 0.0], [-2.0, -14.0], [-2.0, 14.0], [-10.0, 0.0]];
    formation_change(&eye, &mut fo, &driver, &base, slots).await;

    // 3a. A boat lost, on_lost = "hold".
    let asked = Instant::now();
    proxy.silence(true);
    println!("{name}: boat {}'s link silenced", eye.sysids[lost]);
    hold_check(&eye, &view, "a boat lost (on_lost = hold)", asked).await;
    proxy.silence(false);
    let back = view
        .wait(Duration::from_secs(20), |s| {
            s.vehicles.iter().all(|v| !v.link.lost)
        })
        .await;
    assert!(back.is_ok(), "{name}: boat {} not back", eye.sysids[lost]);
    let t_resume = Instant::now();
    driver.request(Request::Resume).await.expect("resume");
    view.wait(Duration::from_secs(60), |s| {
        s.state == MissionState::Running
    })
    .await
    .unwrap_or_else(|s| panic!("{name}: not running after the resume: {:?}", s.reason));
    println!(
        "{name}: running again {:.1} s after the resume",
        t_resume.elapsed().as_secs_f64()
    );
    let (formed, _) = form_up(&eye, &mut fo, Instant::now(), 120.0).await;
    println!(
        "{name}: formed again {:.1} s after the resume",
        formed.duration_since(t_resume).as_secs_f64()
    );

    // 3b. The operator's hold.
    let asked = Instant::now();
    driver.request(Request::Hold).await.expect("hold");
    hold_check(&eye, &view, "the operator's hold", asked).await;

    tests::sitl::stop_and_check(&h, uav_id).await;
    running.shutdown().await;
    drop(rig);
}

/// The leader's axes, the `bridge` binary, `on_lost = "continue"`: checks 1, 5 and 4.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs ArduPilot SITL; scripts/test.sh runs it when the SITL directory exists"]
async fn envelope_in_the_leaders_axes_and_without_the_bridge() {
    let name = "leader";
    let mut cfg = config(LEADER);
    cfg.formation.axes = FormationAxes::Leader;
    cfg.failsafe.on_lost = OnLost::Continue;
    let rig = Rig::start(LEADER, &homes(&cfg));
    // The leader's link and boat 3's through proxies that can go quiet.
    let leader_proxy = Proxy::start(LEADER.bridge(0)).await.expect("proxy");
    let follower_proxy = Proxy::start(LEADER.bridge(2)).await.expect("proxy");
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ardupilot-envelope.toml"),
    )
    .expect("config");
    let mut text = text;
    for (i, port) in [
        leader_proxy.port,
        LEADER.bridge(1),
        follower_proxy.port,
        LEADER.bridge(3),
        LEADER.bridge(4),
    ]
    .iter()
    .enumerate()
    {
        let from = format!("endpoint = \"tcpout://127.0.0.1:{}\"", 5760 + 10 * i);
        assert!(text.contains(&from), "{from}");
        text = text.replace(&from, &format!("endpoint = \"tcpout://127.0.0.1:{port}\""));
    }
    for (from, to) in [
        ("axes = \"earth\"", "axes = \"leader\""),
        ("dir = \"logs\"", ""),
    ] {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    let file = dir.path().join("envelope-leader.toml");
    std::fs::write(&file, &text).expect("config file");
    let mut bridge = BridgeProcess::spawn(&file, dir.path());
    println!(
        "{name}: the bridge binary, pid {}, API {}",
        bridge.pid(),
        bridge.addr
    );
    let eye = Eye::new(name, &rig, &cfg);
    let view = bridge.view().await;
    let mut fo = Follow::new(view.clone());
    let t0 = Instant::now();
    view.wait(Duration::from_secs(150), |s| {
        s.vehicles.len() == 5
            && s.vehicles
                .iter()
                .all(|v| v.position_ned.is_some() && v.yaw.is_some())
    })
    .await
    .unwrap_or_else(|s| {
        panic!(
            "{name}: no position from every SITL instance: {:#?}",
            s.vehicles
        )
    });
    println!(
        "{name}: positions after {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let t_start = Instant::now();
    bridge.request(&Request::Start).await.expect("start");
    view.wait(Duration::from_secs(150), |s| {
        s.state == MissionState::Running
    })
    .await
    .unwrap_or_else(|s| {
        panic!(
            "{name}: not running: {:?} {:?} {:?}",
            s.state, s.reason, s.pending
        )
    });
    println!(
        "{name}: running {:.1} s after start",
        t_start.elapsed().as_secs_f64()
    );
    let t_run = Instant::now();
    // 1. The route in the leader's axes.
    form_up_and_fly_the_route(&eye, &mut fo, t_run).await;
    // The status's smallest separation since the start after each part, to tell which part
    // set it (printed, not judged: a boat whose link went quiet counts at its last position
    // until it is out of the formation, 3 s later).
    let closest = |after: &str| {
        println!(
            "{name}: boats at least {:?} m apart since the start, after {after} (status)",
            view.now().formation.min_separation_m
        )
    };
    closest("the route");

    // 5. A follower lost (on_lost = continue), then the leader.
    lost_and_back(&eye, &mut fo, &follower_proxy, 2, None).await;
    closest("the follower's loss and return");
    lost_and_back(&eye, &mut fo, &leader_proxy, 0, Some(eye.sysids[1])).await;
    closest("the leader's loss and return");

    // 4. The bridge SIGKILLed.
    killed(&eye, &rig, &mut bridge, &cfg).await;
    drop(rig);
}
