//! Opt-in: the bridge against real ArduPilot SITL, four Rover (motorboat) instances and one
//! Copter (quad), flying the formation with the `velocity` profiles (stock firmware in
//! GUIDED). Ignored by default; `scripts/test.sh` runs it (`--ignored`) when
//! `ARDUPILOT_SITL_DIR` names a directory with the `ardurover` and `arducopter` binaries and their default parameter
//! files (`motorboat.parm` or `rover.parm`, and `copter.parm` or `quad.parm`; or set
//! `ARDUPILOT_ROVER_DEFAULTS` / `ARDUPILOT_COPTER_DEFAULTS` to the files).
//!
//! Instance i listens on TCP 5760 + 10 i and waits for its first client before it simulates;
//! instance i gets SYSID_THISMAV = i + 1 (`--sysid`). ArduPilot refuses to arm until its
//! EKF uses GPS (about 45 s at speed-up 1), so this test takes a few minutes; it is bounded
//! by the time-outs below and kills every SITL process when it ends (kill_on_drop).
//!
//! ```text
//! ARDUPILOT_SITL_DIR=$HOME/ardupilot/build/sitl/bin cargo test -p tests --test ardupilot_sitl -- --ignored --nocapture
//! ```

use std::path::{Path, PathBuf};
use std::time::Duration;

use bridge::config::{Config, VehicleConfig};
use bridge::handle::{MissionState, Request, UavActuation, UsvActuation, VehicleKind};
use bridge::link::Endpoint;
use bridge::service;
use tests::{wait_state, wait_status};

const HOME: &str = "-35.363261,149.165230,584,0";

fn defaults(dir: &Path, env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(env) {
        return Some(PathBuf::from(p));
    }
    names.iter().map(|n| dir.join(n)).find(|p| p.exists())
}

fn spawn_sitl(
    bin: &Path,
    model: &str,
    instance: u16,
    sysid: u8,
    parm: &Path,
    cwd: &Path,
) -> std::io::Result<tokio::process::Child> {
    std::fs::create_dir_all(cwd)?;
    tokio::process::Command::new(bin)
        .arg("-S")
        .args(["--model", model])
        .args(["--speedup", "1"])
        .args(["--instance", &instance.to_string()])
        .args(["--sysid", &sysid.to_string()])
        .args(["--home", HOME])
        .arg("--defaults")
        .arg(parm)
        .current_dir(cwd)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "opt-in: needs ArduPilot SITL; scripts/test.sh runs it when ARDUPILOT_SITL_DIR is set"]
async fn ardupilot_sitl_flies_the_formation_with_velocity_profiles() {
    let dir = std::env::var_os("ARDUPILOT_SITL_DIR")
        .map(PathBuf::from)
        .expect("set ARDUPILOT_SITL_DIR to a directory with ardurover and arducopter");
    let rover = dir.join("ardurover");
    let copter = dir.join("arducopter");
    assert!(
        rover.exists() && copter.exists(),
        "no ardurover/arducopter in {}",
        dir.display()
    );
    let rover_parm = defaults(
        &dir,
        "ARDUPILOT_ROVER_DEFAULTS",
        &["motorboat.parm", "rover.parm"],
    )
    .expect("rover defaults (motorboat.parm / rover.parm or ARDUPILOT_ROVER_DEFAULTS)");
    let copter_parm = defaults(
        &dir,
        "ARDUPILOT_COPTER_DEFAULTS",
        &["copter.parm", "quad.parm"],
    )
    .expect("copter defaults (copter.parm / quad.parm or ARDUPILOT_COPTER_DEFAULTS)");
    let work = tempfile::tempdir().expect("tempdir");
    let mut children = Vec::new();
    let mut vehicles = Vec::new();
    for i in 0..5u16 {
        let (bin, model, parm, kind) = if i < 4 {
            (&rover, "motorboat", &rover_parm, VehicleKind::Usv)
        } else {
            (&copter, "quad", &copter_parm, VehicleKind::Uav)
        };
        let sysid = (i + 1) as u8;
        let cwd = work.path().join(format!("instance{i}"));
        children.push(spawn_sitl(bin, model, i, sysid, parm, &cwd).expect("spawn SITL"));
        vehicles.push(VehicleConfig {
            sysid,
            kind,
            endpoint: Endpoint::TcpOut {
                host: "127.0.0.1".into(),
                port: 5760 + 10 * i,
            },
        });
    }
    let mut cfg = Config {
        vehicles,
        serve_api: false,
        ..Config::default()
    };
    // Spread for real hulls, slow reference, generous funnel; the EKF needs its time.
    cfg.formation.usv_offsets = vec![[0.0, 0.0], [3.0, 0.0], [-3.0, 0.0], [0.0, 3.0]];
    cfg.formation.altitude = 10.0;
    cfg.mission.reference = bridge::handle::ReferenceDef::Circle {
        centre: [0.0, 0.0],
        radius: 10.0,
        omega: 0.05,
        phase: 0.0,
    };
    cfg.mission.usv_actuation = UsvActuation::Velocity;
    cfg.mission.uav_actuation = UavActuation::Velocity;
    cfg.controller.usv_limits = Some(controller::config::UsvLimits {
        speed_max: Some(1.5),
        ..Default::default()
    });
    cfg.controller.funnel = Some(controller::config::FunnelParams {
        p_inf: nalgebra::Vector3::repeat(0.5),
        p0_min: 1.0,
        t_f: 10.0,
        t_c: 10.0,
        ..Default::default()
    });
    cfg.timeouts.telemetry_s = 120.0;
    cfg.timeouts.arm_s = 150.0;
    cfg.timeouts.takeoff_s = 60.0;
    let running = service::start(cfg, None).await.expect("service");
    let h = running.handle.clone();
    wait_status(&h, Duration::from_secs(120), |s| {
        s.vehicles
            .iter()
            .all(|v| v.position_ned.is_some() && v.yaw.is_some())
    })
    .await
    .unwrap_or_else(|s| panic!("no telemetry from every SITL instance: {:#?}", s.vehicles));
    h.request(Request::Start).await.expect("start");
    let s = wait_state(&h, MissionState::Running, Duration::from_secs(240))
        .await
        .unwrap_or_else(|s| panic!("not running: {:?} {:?}", s.state, s.reason));
    println!(
        "running: {:?}",
        s.vehicles
            .iter()
            .map(|v| (v.sysid, &v.mode, v.armed))
            .collect::<Vec<_>>()
    );
    // Fly for a minute: the mission must stay running and the errors stay bounded.
    let mut rx = h.telemetry.subscribe();
    let t0 = tokio::time::Instant::now();
    let mut last = None;
    while t0.elapsed() < Duration::from_secs(60) {
        match tokio::time::timeout(Duration::from_secs(3), rx.recv()).await {
            Ok(Ok(f)) => {
                assert_eq!(
                    f.state,
                    MissionState::Running,
                    "left running: {:?}",
                    h.status.borrow().reason
                );
                last = Some(f);
            }
            Ok(Err(_)) => continue,
            Err(_) => panic!("no telemetry for 3 s"),
        }
    }
    running.shutdown().await;
    drop(children);
    let f = last.expect("telemetry");
    let errs: Vec<f64> = f.usvs.iter().map(|u| u.error_m).collect();
    println!(
        "after 60 s: USV errors {errs:.2?} m, UAV {:?}",
        f.uav.as_ref().map(|u| u.error)
    );
    assert!(errs.iter().all(|e| *e < 5.0), "USV errors {errs:?}");
    if let Some(u) = &f.uav {
        assert!(u.error[2].abs() < 2.0, "UAV altitude error {}", u.error[2]);
    }
}
