//! The README's tiny mission, as a new user runs it: the built binary with the example
//! configuration of the embedded default (`config/paper.toml`: the built-in plant over real
//! MAVLink on 127.0.0.1, the dashboard), the API moved to an ephemeral port; read the URL
//! and the token it prints, start the mission with curl's request, see it running with five
//! armed vehicles, stop it. Every wait is bounded; the child is killed on every path.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod common;

/// Kills the child when dropped, so a failed assertion never leaves a service running.
struct Service(Child);

impl Drop for Service {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

async fn status(addr: SocketAddr) -> serde_json::Value {
    let (code, body) = common::http_text(addr, "GET", "/api/v1/status", None, None).await;
    assert_eq!(code, 200, "GET /status: {body}");
    serde_json::from_str(&body).expect("status is JSON")
}

async fn post(addr: SocketAddr, path: &str, token: Option<&str>) -> (u16, String) {
    common::http_text(addr, "POST", path, token, None).await
}

/// The binary on `config/paper.toml` in `dir`, its stdout lines, the API address and token
/// it printed, and what it printed up to "ready".
fn start_service(
    dir: &std::path::Path,
) -> (
    Service,
    mpsc::Receiver<String>,
    SocketAddr,
    String,
    Vec<String>,
) {
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/paper.toml");
    let child = Command::new(env!("CARGO_BIN_EXE_bridge"))
        .args(["serve", "--config"])
        .arg(&config)
        .args(["--bind", "127.0.0.1:0"])
        .current_dir(dir)
        .env_remove("BRIDGE_API_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the bridge");
    let mut service = Service(child);
    let stdout = service.0.stdout.take().expect("stdout");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });

    // What the user reads on the terminal: the dashboard URL with its token, then "ready".
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut dashboard = None;
    let mut lines = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = rx
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("no \"ready\" within 60 s; printed {lines:#?}"));
        if let Some(url) = line.strip_prefix("dashboard: ") {
            dashboard = Some(url.to_string());
        }
        let ready = line.starts_with("ready");
        lines.push(line);
        if ready {
            break;
        }
    }
    let url = dashboard.unwrap_or_else(|| panic!("no dashboard URL in {lines:#?}"));
    let rest = url
        .strip_prefix("http://")
        .expect("an http URL on loopback");
    let (addr, query) = rest.split_once('/').expect("a path");
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
    let addr: SocketAddr = addr.parse().expect("host:port");
    let token = query
        .split("token=")
        .nth(1)
        .expect("the token in the dashboard URL")
        .to_string();
    (service, rx, addr, token, lines)
}

/// Waits for every vehicle's position (the plant's estimates settle after 2 s), starts the
/// mission with the token and waits until it runs; the running status.
async fn start_mission(addr: SocketAddr, token: &str) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let s = status(addr).await;
        let vehicles = s["vehicles"].as_array().cloned().unwrap_or_default();
        if vehicles.len() == 5 && vehicles.iter().all(|v| !v["position_ned"].is_null()) {
            break;
        }
        assert!(Instant::now() < deadline, "no positions within 30 s: {s}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let (code, body) = post(addr, "/api/v1/mission/start", Some(token)).await;
    assert!(code == 200 || code == 202, "start: {code} {body}");
    let deadline = Instant::now() + Duration::from_secs(40);
    loop {
        let s = status(addr).await;
        if s["state"] == "running" {
            return s;
        }
        assert!(s["state"] != "stopped", "the mission failed: {s}");
        assert!(Instant::now() < deadline, "not running within 40 s: {s}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test]
async fn the_readme_mission_starts_runs_and_stops() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_service, _rx, addr, token, lines) = start_service(dir.path());
    assert!(
        lines.iter().filter(|l| l.starts_with("vehicle ")).count() == 5,
        "five vehicles announced: {lines:#?}"
    );

    // The dashboard is served.
    let (code, page) = common::http_text(addr, "GET", "/", None, None).await;
    assert_eq!(code, 200);
    assert!(
        page.contains("<html") || page.contains("<!DOCTYPE"),
        "{page}"
    );

    // Without the token the mission does not start.
    let (code, _) = post(addr, "/api/v1/mission/start", None).await;
    assert_eq!(code, 401);
    assert_eq!(status(addr).await["state"], "idle");

    let running = start_mission(addr, &token).await;
    let vehicles = running["vehicles"].as_array().cloned().unwrap_or_default();
    assert_eq!(vehicles.len(), 5);
    assert!(
        vehicles.iter().all(|v| v["armed"] == true),
        "all armed: {running}"
    );

    let (code, body) = post(addr, "/api/v1/mission/stop", Some(&token)).await;
    assert!(code == 200 || code == 202, "stop: {code} {body}");
    let deadline = Instant::now() + Duration::from_secs(20);
    while status(addr).await["state"] != "stopped" {
        assert!(Instant::now() < deadline, "not stopped within 20 s");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// SIGTERM during a running mission: the service stops the mission first (boats HOLD and
/// disarmed, the copter lands and disarms itself), then exits 0 with its summary.
#[tokio::test]
async fn sigterm_stops_the_vehicles_then_exits_zero() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (mut service, rx, addr, token, _) = start_service(dir.path());
    start_mission(addr, &token).await;
    let pid = service.0.id().to_string();
    let killed = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill");
    assert!(killed.success());
    let t0 = Instant::now();
    let mut lines = Vec::new();
    let code = loop {
        while let Ok(l) = rx.try_recv() {
            lines.push(l);
        }
        if let Some(code) = service.0.try_wait().expect("wait") {
            break code;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "still running 90 s after SIGTERM: {lines:#?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(500)) {
        lines.push(l);
    }
    println!(
        "exited {code} {:.1} s after SIGTERM: {lines:#?}",
        t0.elapsed().as_secs_f64()
    );
    assert!(code.success(), "exit {code}: {lines:#?}");
    assert!(
        lines
            .iter()
            .any(|l| l.starts_with("SIGTERM: stopping the vehicles")),
        "{lines:#?}"
    );
    assert!(
        !lines.iter().any(|l| l.contains("did not all reach")),
        "the vehicles were not stopped: {lines:#?}"
    );
    assert!(lines.iter().any(|l| l.starts_with("tlog ")), "{lines:#?}");
}
