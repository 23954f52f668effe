//! The bridge against real ArduPilot SITL: four Rover motorboats and one Copter quad, the
//! firmware's default parameters, flown with `config/ardupilot-sitl.toml` as shipped (only
//! the ports differ). Ignored by default (it needs the binaries and takes about four
//! minutes); `scripts/test.sh` runs it with `--ignored` whenever the SITL directory exists
//! (`ARDUPILOT_SITL_DIR`, which must hold `ardurover`, `arducopter`, `motorboat.parm` and
//! `copter.parm`).
//!
//! Instances 10-14 on TCP 15760 + 10 i (the attitude test: 15-19 on 15860 + 10 i): SITL's
//! other UDP ports follow the instance number, so none clashes with a rig on the default
//! instances 0-4 (TCP 5760-5800) or with the other test. Each
//! instance runs in its own temporary directory and is killed when the test ends.
//!
//! Checked while it flies, not only at the end:
//! * every vehicle prepared (GUIDED, armed, the copter at its altitude) and the mission
//!   running, then every vehicle armed in GUIDED and no alarm at every status;
//! * held (every follower within 1 m of its slot, the copter within 1 m of the centroid and
//!   0.5 m of its altitude, for 10 s) within 90 s of Start, as the bridge sees it;
//! * over the steady-state window A (`ARDUPILOT_SITL_WINDOW_S`, default 60 s): followers'
//!   RMS <= 0.3 m and max <= 0.6 m, the copter's horizontal RMS <= 0.05 m and altitude RMS
//!   <= 0.1 m, both as the bridge sees it and as a referee sees it from each vehicle's
//!   own GLOBAL_POSITION_INT on its second port;
//! * the stop leaves every vehicle as `[stop]` says: boats in HOLD and disarmed, the copter
//!   landed and disarmed.
//!
//! `ARDUPILOT_SITL_LATE_S` (default 0: none) adds a window B of the same length that starts
//! that many seconds after A ends (docs/results.md: 180 s, as the heading-course gap of the
//! boats grows).
//!
//! The windows are those of docs/results.md, "How the windows are measured", the same as
//! `scripts/follow_baseline.py`'s: A is the W s from the moment the hold is confirmed (the
//! end of its 10 s), B the W s from W + L after that moment.

use std::time::Duration;

use bridge::model::VehicleKind;
use bridge::service;
use tests::referee::Referee;
use tests::sitl::{
    env_secs, next_running_frame, rms_max, set_param, shipped_config, start_when_positioned,
    stop_and_check, Ports, Rig,
};

/// The formation test's rig, and the attitude test's beside it (the two may run at once).
const FORMATION: Ports = Ports {
    base_port: 15760,
    first_instance: 10,
};
const ATTITUDE: Ports = Ports {
    base_port: 15860,
    first_instance: 15,
};

/// One steady-state window's samples, from the bridge and from the referee.
#[derive(Default)]
struct Window {
    followers: Vec<Vec<f64>>,
    uav_h: Vec<f64>,
    uav_z: Vec<f64>,
    ref_followers: Vec<Vec<f64>>,
    ref_uav_h: Vec<f64>,
    ref_uav_z: Vec<f64>,
    /// Seconds after the confirmed hold of the window's first and last bridge sample.
    span: Option<(f64, f64)>,
}

impl Window {
    fn report_and_check(&self, name: &str) {
        let show = |who: &str, f: &[Vec<f64>], h: &[f64], z: &[f64]| {
            let fs: Vec<(f64, f64)> = f.iter().map(|e| rms_max(e)).collect();
            let (h_rms, h_max) = rms_max(h);
            let (z_rms, z_max) = rms_max(z);
            println!(
                "{name} ({who}, {} samples): followers RMS/max {:.3?} m; copter horizontal RMS {h_rms:.3} (max {h_max:.3}) m, altitude RMS {z_rms:.3} (max {z_max:.3}) m",
                h.len(),
                fs
            );
            for (k, (rms, max)) in fs.iter().enumerate() {
                assert!(
                    *rms <= 0.3 && *max <= 0.6,
                    "{name} ({who}): follower {} RMS {rms:.3} m, max {max:.3} m",
                    k + 2
                );
            }
            assert!(
                h_rms <= 0.05,
                "{name} ({who}): copter horizontal RMS {h_rms:.3} m"
            );
            assert!(
                z_rms <= 0.1,
                "{name} ({who}): copter altitude RMS {z_rms:.3} m"
            );
        };
        let (from, to) = self.span.unwrap_or_default();
        println!("{name}: samples from {from:.1} s to {to:.1} s after the confirmed hold");
        assert!(self.uav_h.len() > 100, "{name}: too few bridge samples");
        assert!(
            self.ref_uav_h.len() > 100,
            "{name}: too few referee samples"
        );
        show("bridge", &self.followers, &self.uav_h, &self.uav_z);
        show(
            "referee",
            &self.ref_followers,
            &self.ref_uav_h,
            &self.ref_uav_z,
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs ArduPilot SITL; scripts/test.sh runs it when the SITL directory exists"]
async fn ardupilot_sitl_flies_and_holds_the_formation() {
    let rig = Rig::start_at_one_home(FORMATION);
    let cfg = shipped_config(FORMATION);
    let offsets = cfg.formation.usv_offsets.clone();
    let (uav_offset, altitude) = (cfg.formation.uav_offset, cfg.formation.altitude);
    let sysids: Vec<u8> = cfg.vehicles.iter().map(|v| v.sysid).collect();
    let uav_id = cfg
        .vehicles
        .iter()
        .find(|v| v.kind == VehicleKind::Uav)
        .map(|v| v.sysid);
    let referee_ports = rig.referee_ports();

    tests::capture_logs();
    let running = service::start(cfg, None).await.expect("service");
    let h = running.handle.clone();
    let referee = Referee::start(&referee_ports, &sysids, Duration::from_secs(30));
    let t_start = start_when_positioned(&h).await;

    let window_s = env_secs("ARDUPILOT_SITL_WINDOW_S", 60.0);
    let late_s = env_secs("ARDUPILOT_SITL_LATE_S", 0.0);
    let mut rx = h.telemetry.subscribe();
    let mut held_since: Option<tokio::time::Instant> = None;
    let mut held_at: Option<tokio::time::Instant> = None;
    let mut windows = vec![Window::default()];
    if late_s > 0.0 {
        windows.push(Window::default());
    }
    let fresh = Duration::from_millis(500);
    loop {
        let (f, st) = next_running_frame(&h.status, &mut rx).await;
        // Watched at every frame: running, every vehicle armed in GUIDED, no alarm.
        for v in &st.vehicles {
            assert!(
                v.armed && v.mode == "GUIDED",
                "vehicle {} {} armed={}",
                v.sysid,
                v.mode,
                v.armed
            );
        }
        let alarms = h.faults.borrow().alarms.clone();
        assert!(alarms.is_empty(), "alarms without a fault: {alarms:?}");
        let Some(u) = &f.uav else {
            panic!("no UAV frame")
        };
        let followers: Vec<f64> = f.usvs.iter().skip(1).map(|u| u.error_m).collect();
        let uav_h = u.error[0].hypot(u.error[1]);
        let uav_z = u.error[2];
        let now = tokio::time::Instant::now();
        let Some(at) = held_at else {
            let inside = followers.iter().all(|e| *e < 1.0) && uav_h < 1.0 && uav_z.abs() < 0.5;
            held_since = if inside {
                held_since.or(Some(now))
            } else {
                None
            };
            if let Some(t) = held_since {
                if now.duration_since(t) >= Duration::from_secs(10) {
                    // The hold is confirmed now: the windows are counted from here
                    // (docs/results.md, "How the windows are measured").
                    held_at = Some(now);
                    println!(
                        "held from {:.1} s after start (confirmed {:.1} s after start)",
                        t.duration_since(t_start).as_secs_f64(),
                        now.duration_since(t_start).as_secs_f64()
                    );
                }
            }
            assert!(
                now.duration_since(t_start) < Duration::from_secs(90 + 10),
                "not held within 90 s of Start: followers {followers:.2?} m, copter {uav_h:.2} m / {uav_z:.2} m"
            );
            continue;
        };
        // Seconds since the hold was confirmed: A is [0, W), B is [W + L, 2 W + L).
        let since = now.duration_since(at).as_secs_f64();
        let k = if since < window_s {
            0
        } else if late_s > 0.0 && since >= window_s + late_s && since < 2.0 * window_s + late_s {
            1
        } else if since < window_s + late_s {
            continue;
        } else {
            break;
        };
        let w = &mut windows[k];
        w.span = Some((w.span.map_or(since, |s| s.0), since));
        w.followers.resize(followers.len(), Vec::new());
        for (s, e) in w.followers.iter_mut().zip(&followers) {
            s.push(*e);
        }
        w.uav_h.push(uav_h);
        w.uav_z.push(uav_z);
        if let Some(r) = referee.errors(&offsets, uav_offset, altitude, fresh) {
            w.ref_followers.resize(r.followers.len(), Vec::new());
            for (s, e) in w.ref_followers.iter_mut().zip(&r.followers) {
                s.push(*e);
            }
            w.ref_uav_h.push(r.uav_horizontal);
            w.ref_uav_z.push(r.uav_altitude);
        }
    }
    let st = h.status.borrow().clone();
    println!(
        "control rate {:.1} Hz, streams: {:?}",
        st.control_rate_hz,
        st.vehicles
            .iter()
            .map(|v| (v.sysid, v.link.message_rate_hz.round()))
            .collect::<Vec<_>>()
    );
    windows[0].report_and_check(&format!(
        "window A, {window_s:.0} s from the confirmed hold"
    ));
    if late_s > 0.0 {
        windows[1].report_and_check(&format!(
            "window B, {window_s:.0} s from {late_s:.0} s after A"
        ));
    }

    // The stop: boats HOLD and disarmed once slow, the copter lands and disarms itself.
    stop_and_check(&h, uav_id).await;
    running.shutdown().await;
    drop(rig);
}

/// The paper's UAV law on the real copter: the `attitude` profile (PPC with adaptive
/// compensation; SET_ATTITUDE_TARGET with GUID_OPTIONS bit 3, thrust as thrust), then one
/// motor at `ARDUPILOT_SITL_MOTOR_MUL` (default 0.7) of its thrust (SITL's SIM_ENGINE_FAIL /
/// SIM_ENGINE_MUL). Reports and asserts, in each phase, that the funnel holds (|e| inside
/// it, 0 clips, 0 re-anchors) and the estimates before and after the fault (rhohat_z about
/// 1 before, below 0.95 and 0.1 lower after; for the default 70 %, 0.75-0.9), that the
/// mission keeps running, that no alarm is raised before the fault, that the efficiency
/// alarm on z comes within 5 s of it and that no lateral efficiency alarm comes after it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "needs ArduPilot SITL; run by hand (docs/results.md), about 4 minutes"]
async fn ardupilot_sitl_attitude_profile_with_a_motor_fault() {
    let rig = Rig::start_at_one_home(ATTITUDE);
    let mut cfg = shipped_config(ATTITUDE);
    cfg.mission.uav_actuation = bridge::model::UavActuation::Attitude;
    cfg.scaling.uav_thrust_max_n =
        env_secs("ARDUPILOT_SITL_THRUST_MAX_N", cfg.scaling.uav_thrust_max_n);
    let mul = env_secs("ARDUPILOT_SITL_MOTOR_MUL", 0.7) as f32;
    let phase_s = env_secs("ARDUPILOT_SITL_PHASE_S", 45.0);
    let uav_port = ATTITUDE.third(4);
    tests::capture_logs();
    let running = service::start(cfg, None).await.expect("service");
    let h = running.handle.clone();
    let t_start = start_when_positioned(&h).await;
    let mut rx = h.telemetry.subscribe();
    let mut fault_at: Option<tokio::time::Instant> = None;
    let mut alarm_after: Option<f64> = None;
    let mut before = std::collections::BTreeSet::new();
    let mut next_print = Duration::ZERO;
    // (phase, rho_hat, |e| / funnel max, clips, re-anchors) per frame.
    let mut rows: Vec<(usize, [f64; 3], f64, u64, u64)> = Vec::new();
    let mut after = std::collections::BTreeSet::new();
    let t_run = tokio::time::Instant::now();
    while t_run.elapsed() < Duration::from_secs_f64(2.0 * phase_s) {
        let (f, _) = next_running_frame(&h.status, &mut rx).await;
        let u = f.uav.as_ref().expect("UAV frame");
        let alarms = tests::alarm_ids(&h);
        let phase = usize::from(fault_at.is_some());
        if phase == 0 {
            before.extend(alarms.iter().cloned());
        } else {
            after.extend(alarms.iter().cloned());
            if alarm_after.is_none() && alarms.iter().any(|a| a == "uav.efficiency.z") {
                alarm_after = fault_at.map(|t| t.elapsed().as_secs_f64());
            }
        }
        if t_run.elapsed() >= next_print {
            next_print += Duration::from_secs(5);
            println!(
                "{:5.1} s: rho_hat {:.3?} c+d {:.3?} e {:.3?} funnel {:.3?} clips {} re-anchors {} alarms {alarms:?}",
                t_run.elapsed().as_secs_f64(),
                u.rho_hat,
                u.c_plus_d_hat,
                u.error,
                u.funnel,
                u.clips,
                u.reanchors
            );
        }
        let ratio = (0..3)
            .map(|k| u.error[k].abs() / u.funnel[k].max(1e-9))
            .fold(0.0, f64::max);
        rows.push((phase, u.rho_hat, ratio, u.clips, u.reanchors));
        if fault_at.is_none() && t_run.elapsed() >= Duration::from_secs_f64(phase_s) {
            let fail =
                tokio::task::spawn_blocking(move || set_param(uav_port, 5, "SIM_ENGINE_FAIL", 1.0));
            let engine = fail.await.ok().flatten();
            let set =
                tokio::task::spawn_blocking(move || set_param(uav_port, 5, "SIM_ENGINE_MUL", mul));
            let m = set.await.ok().flatten();
            println!("motor fault set: SIM_ENGINE_FAIL = {engine:?}, SIM_ENGINE_MUL = {m:?}");
            assert!(
                engine.is_some() && m.is_some(),
                "SITL did not take the fault"
            );
            fault_at = Some(tokio::time::Instant::now());
        }
    }
    // Per phase: rho_hat_z over the second half (mean, min, max), the worst |e| / funnel,
    // clips and re-anchors, and the range of the lateral estimates over the whole phase.
    let mut rho_z_mean = [0.0; 2];
    for (phase, rho_z) in rho_z_mean.iter_mut().enumerate() {
        let r: Vec<_> = rows.iter().filter(|r| r.0 == phase).collect();
        assert!(r.len() > 100, "phase {phase}: only {} frames", r.len());
        let tail = &r[r.len() / 2..];
        let rho: Vec<f64> = tail.iter().map(|r| r.1[2]).collect();
        let mean = rho.iter().sum::<f64>() / rho.len() as f64;
        let (lo, hi) = (
            rho.iter().copied().fold(f64::INFINITY, f64::min),
            rho.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let lateral = |k: usize| {
            r.iter()
                .map(|r| r.1[k])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(x), b.max(x))
                })
        };
        let (x, y) = (lateral(0), lateral(1));
        let worst = r.iter().map(|r| r.2).fold(0.0, f64::max);
        let clips = r[r.len() - 1].3 - r[0].3;
        let reanchors = r[r.len() - 1].4 - r[0].4;
        let name = if phase == 0 {
            "before the fault"
        } else {
            "after the fault"
        };
        println!(
            "{name}: rho_hat_z over the second half {mean:.3} (min {lo:.3}, max {hi:.3}); rho_hat_x {:.3}-{:.3}, rho_hat_y {:.3}-{:.3}; worst |e|/funnel {worst:.2}; clips {clips}, re-anchors {reanchors}",
            x.0, x.1, y.0, y.1
        );
        // The funnel holds: the error stays inside it, the guard never clips and the
        // improved law never re-anchors (docs/results.md, "The paper's UAV law on the real
        // copter": 0 clips, 0 re-anchors, worst |e| / p 0.71-0.89 in every run recorded).
        assert!(
            worst < 1.0,
            "{name}: |e| reached the funnel ({worst:.2} of it)"
        );
        assert_eq!(clips, 0, "{name}: the funnel clipped");
        assert_eq!(reanchors, 0, "{name}: the funnel re-anchored");
        *rho_z = mean;
    }
    println!(
        "running {:.1} s after start; alarms before the fault: {before:?}; after it: {after:?}; efficiency alarm on z {:?} s after the fault",
        t_start.elapsed().as_secs_f64(),
        alarm_after
    );
    // No alarm at all before the fault (with the feedforward regressor and the excitation
    // threshold the lateral estimates stay near 1: docs/results.md). The thrust axis is the
    // one the motors answer directly: its estimate falls with the fault and its alarm comes
    // within seconds (0.59-1.59 s recorded); x and y go through ArduCopter's attitude loop
    // and raise no efficiency alarm after it either.
    assert!(before.is_empty(), "alarms without a fault: {before:?}");
    let lateral: Vec<_> = after
        .iter()
        .filter(|a| *a == "uav.efficiency.x" || *a == "uav.efficiency.y")
        .collect();
    assert!(
        lateral.is_empty(),
        "lateral efficiency alarms after the motor fault: {lateral:?}"
    );
    let alarm_s = alarm_after.expect("no efficiency alarm on z after the motor fault");
    assert!(
        alarm_s <= 5.0,
        "the efficiency alarm on z came {alarm_s:.2} s after the fault"
    );
    // Without the fault rhohat_z is about 1 (the thrust scale of config/ardupilot-sitl.toml);
    // with one motor at 70 % it settles near 0.83 (the mixer also takes thrust from the weak
    // motor's partner). Bounds with room for run-to-run spread, for the default fault.
    assert!(
        (0.95..=1.1).contains(&rho_z_mean[0]),
        "rho_hat_z {:.3} without a fault",
        rho_z_mean[0]
    );
    assert!(
        rho_z_mean[1] < 0.95 && rho_z_mean[1] < rho_z_mean[0] - 0.1,
        "rho_hat_z {:.3} after the fault ({:.3} before)",
        rho_z_mean[1],
        rho_z_mean[0]
    );
    if (mul - 0.7).abs() < 1e-6 {
        assert!(
            (0.75..=0.9).contains(&rho_z_mean[1]),
            "rho_hat_z {:.3} after one motor at 70 %",
            rho_z_mean[1]
        );
    }
    stop_and_check(&h, Some(5)).await;
    running.shutdown().await;
    drop(rig);
}
