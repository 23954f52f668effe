//! Real ArduPilot SITL for the tests against the firmware (`tests/tests/ardupilot_sitl.rs`,
//! `tests/tests/ardupilot_envelope.rs`): a rig of Rover motorboats and one Copter quad, each
//! instance a child process in its own temporary directory (killed when the rig is dropped),
//! the bridge's configuration pointed at it, and what both tests do with it (start once every
//! vehicle has a position, follow the running telemetry, stop and check, set a parameter on
//! a vehicle's own port, RMS and max).
//!
//! The binaries come from `ARDUPILOT_SITL_DIR` and from nowhere else (`ardurover`,
//! `arducopter`, `motorboat.parm`, `copter.parm`; README, "Real ArduPilot").
//!
//! Ports: instance `i` of a rig serves MAVLink on TCP `base_port + 10 i` (the bridge's),
//! `+ 2` (the referee's) and `+ 3` (a third client: a parameter, a hand on the vehicle);
//! SITL's UDP ports follow the instance number `first_instance + i`, so rigs side by side
//! need distinct instance numbers as well as distinct ports.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use bridge::config::Config;
use bridge::geo::Geo;
use bridge::link::Endpoint;
use bridge::model::{MissionState, Request, Status, Telemetry};
use bridge::service::BridgeHandle;

use crate::{wait_state, wait_status};

/// Where a rig listens: TCP `base_port + 10 i`, SITL instances `first_instance + i`.
#[derive(Debug, Clone, Copy)]
pub struct Ports {
    pub base_port: u16,
    pub first_instance: u16,
}

impl Ports {
    /// The first TCP port of vehicle `i` (the bridge's; SITL waits for it before it runs).
    pub fn bridge(&self, i: usize) -> u16 {
        self.base_port + 10 * i as u16
    }

    /// The second (the referee's).
    pub fn referee(&self, i: usize) -> u16 {
        self.bridge(i) + 2
    }

    /// The third (a parameter set, a second ground station's hand on the vehicle).
    pub fn third(&self, i: usize) -> u16 {
        self.bridge(i) + 3
    }
}

/// ArduPilot SITL's default home (CMAC, Canberra), where `ardupilot_sitl.rs` puts every
/// vehicle.
pub fn default_home() -> Geo {
    Geo::default()
}

/// The home `ne` metres (north, east) from `origin`, on ArduPilot's flat earth.
pub fn home_at(origin: Geo, ne: [f64; 2]) -> Geo {
    ardupilot::geo::GeoPlane::new(origin).to_geo(&nalgebra::Vector3::new(ne[0], ne[1], 0.0))
}

/// SITL's `--home` argument: lat,lon,alt,heading (degrees, metres, degrees).
pub fn home_arg(home: &Geo, heading_deg: f64) -> String {
    format!(
        "{:.9},{:.9},{:.1},{heading_deg:.0}",
        home.lat_deg, home.lon_deg, home.alt_m
    )
}

/// `ARDUPILOT_SITL_DIR`, or a panic that says what to set.
pub fn sitl_dir() -> PathBuf {
    std::env::var_os("ARDUPILOT_SITL_DIR")
        .map(PathBuf::from)
        .expect("set ARDUPILOT_SITL_DIR to the directory of ardurover and arducopter")
}

fn spawn_sitl(
    dir: &Path,
    ports: Ports,
    i: usize,
    copter: bool,
    home: &str,
    work: &Path,
) -> std::io::Result<tokio::process::Child> {
    let (bin, model, parm) = if copter {
        ("arducopter", "quad", "copter.parm")
    } else {
        ("ardurover", "motorboat", "motorboat.parm")
    };
    let cwd = work.join(format!("instance{i}"));
    std::fs::create_dir_all(&cwd)?;
    tokio::process::Command::new(dir.join(bin))
        .args(["--model", model, "--speedup", "1"])
        .args(["--base-port", &ports.bridge(i).to_string()])
        .args(["--instance", &(ports.first_instance + i as u16).to_string()])
        .args(["--sysid", &(i + 1).to_string()])
        .args(["--home", home])
        .arg("--defaults")
        .arg(dir.join(parm))
        .current_dir(&cwd)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .kill_on_drop(true)
        .spawn()
}

/// Boats (system ids 1..) and a copter (the last), each SITL in its own directory, killed
/// when dropped.
pub struct Rig {
    pub ports: Ports,
    /// Each vehicle's home, boats first.
    pub homes: Vec<Geo>,
    _children: Vec<tokio::process::Child>,
    _work: tempfile::TempDir,
}

impl Rig {
    /// The boats and the copter at `homes` (boats first, the copter last; heading north).
    pub fn start(ports: Ports, homes: &[Geo]) -> Self {
        let dir = sitl_dir();
        let work = tempfile::tempdir().expect("tempdir");
        let n = homes.len();
        let _children = homes
            .iter()
            .enumerate()
            .map(|(i, h)| {
                spawn_sitl(&dir, ports, i, i + 1 == n, &home_arg(h, 0.0), work.path())
                    .expect("spawn SITL")
            })
            .collect();
        Self {
            ports,
            homes: homes.to_vec(),
            _children,
            _work: work,
        }
    }

    /// Four boats and a copter all at SITL's default home (ArduPilot's one spot).
    pub fn start_at_one_home(ports: Ports) -> Self {
        Self::start(ports, &[default_home(); 5])
    }

    /// The referee's ports, vehicle by vehicle.
    pub fn referee_ports(&self) -> Vec<u16> {
        (0..self.homes.len())
            .map(|i| self.ports.referee(i))
            .collect()
    }
}

/// A configuration file of the repository (`config/NAME`) on the rig's ports, no API, no
/// recording.
pub fn repo_config(name: &str, ports: Ports) -> Config {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut cfg = Config::from_file(&repo.join("config").join(name)).expect("config");
    for (i, v) in cfg.vehicles.iter_mut().enumerate() {
        v.endpoint = Endpoint::TcpOut {
            host: "127.0.0.1".into(),
            port: ports.bridge(i),
        };
    }
    cfg.serve_api = false;
    cfg.recording.dir = None;
    cfg
}

/// `config/ardupilot-sitl.toml` as shipped, on the rig's ports, no API, no recording.
pub fn shipped_config(ports: Ports) -> Config {
    repo_config("ardupilot-sitl.toml", ports)
}

/// Starts the mission once every vehicle has a position; returns when it runs.
pub async fn start_when_positioned(h: &BridgeHandle) -> tokio::time::Instant {
    let t_boot = tokio::time::Instant::now();
    wait_status(h, Duration::from_secs(150), |s| {
        s.vehicles.len() == 5
            && s.vehicles
                .iter()
                .all(|v| v.position_ned.is_some() && v.yaw.is_some())
    })
    .await
    .unwrap_or_else(|s| panic!("no position from every SITL instance: {:#?}", s.vehicles));
    println!("positions after {:.1} s", t_boot.elapsed().as_secs_f64());
    h.request(Request::Start).await.expect("start");
    let t_start = tokio::time::Instant::now();
    let s = wait_state(h, MissionState::Running, Duration::from_secs(150))
        .await
        .unwrap_or_else(|s| panic!("not running: {:?} {:?} {:?}", s.state, s.reason, s.pending));
    println!(
        "running {:.1} s after start: {:?}",
        t_start.elapsed().as_secs_f64(),
        s.vehicles
            .iter()
            .map(|v| (v.sysid, &v.mode, v.armed))
            .collect::<Vec<_>>()
    );
    t_start
}

/// The next telemetry update (at most 3 s away), panicking when there is none.
pub async fn next_frame(
    rx: &mut tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
) -> Arc<Telemetry> {
    loop {
        match tokio::time::timeout(Duration::from_secs(3), rx.recv()).await {
            Ok(Ok(f)) => return f,
            Ok(Err(tokio::sync::broadcast::error::RecvError::Lagged(_))) => continue,
            Ok(Err(e)) => panic!("telemetry: {e}"),
            Err(_) => panic!("no telemetry for 3 s"),
        }
    }
}

/// The next telemetry update (at most 3 s away) and the status with it; the mission must
/// still be running.
pub async fn next_running_frame(
    status: &tokio::sync::watch::Receiver<Arc<Status>>,
    rx: &mut tokio::sync::broadcast::Receiver<Arc<Telemetry>>,
) -> (Arc<Telemetry>, Arc<Status>) {
    let f = next_frame(rx).await;
    let st = status.borrow().clone();
    assert_eq!(
        st.state,
        MissionState::Running,
        "left running: {:?}",
        st.reason
    );
    (f, st)
}

/// Stops the mission; checks that every vehicle ends disarmed, boats in HOLD, the copter
/// in LAND.
pub async fn stop_and_check(h: &BridgeHandle, uav_id: Option<u8>) {
    let s = crate::stop_until_disarmed(h, Duration::from_secs(90)).await;
    for v in &s.vehicles {
        let want = if Some(v.sysid) == uav_id {
            "LAND"
        } else {
            "HOLD"
        };
        assert_eq!(v.mode, want, "vehicle {} after the stop", v.sysid);
        assert!(!v.armed, "vehicle {} still armed", v.sysid);
    }
    println!("stopped: every vehicle disarmed (boats HOLD, copter LAND)");
}

/// Sets parameter `name` of vehicle `sysid` on its own connection (`port`, the third port
/// of the SITL instance) as ground station 253, confirmed by PARAM_VALUE; returns the value
/// read back.
pub fn set_param(port: u16, sysid: u8, name: &str, value: f32) -> Option<f32> {
    use mavlink::dialects::ardupilotmega::{MavMessage, MavParamType, PARAM_SET_DATA};
    use mavlink::{MavConnection, MavHeader};
    let conn = mavlink::connect::<MavMessage>(&format!("tcpout:127.0.0.1:{port}")).ok()?;
    let header = MavHeader {
        system_id: 253,
        component_id: 190,
        sequence: 0,
    };
    let msg = MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system: sysid,
        target_component: 1,
        param_id: name.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    });
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while std::time::Instant::now() < deadline {
        conn.send(&header, &msg).ok()?;
        let until = std::time::Instant::now() + Duration::from_secs(1);
        while std::time::Instant::now() < until {
            if let Ok((_, MavMessage::PARAM_VALUE(p))) = conn.recv() {
                if p.param_id.to_str().ok()?.trim_end_matches('\0') == name {
                    return Some(p.param_value);
                }
            }
        }
    }
    None
}

/// A number from the environment, else `default`.
pub fn env_secs(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// RMS and max of a series.
pub fn rms_max(xs: &[f64]) -> (f64, f64) {
    let n = xs.len().max(1) as f64;
    let rms = (xs.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (rms, xs.iter().copied().fold(0.0, f64::max))
}
