//! Processes of the broker's suites, each a process of its own so that it can be killed: the
//! suite's test binary run again as a Zenoh router or as a bridge, on free ports of
//! 127.0.0.1. A suite declares the entry point as an ignored test that calls
//! [`router_main`] or [`bridge_main`] (which return at once without their variable), and
//! starts it with [`router_process`] or [`bridge_process`].

use std::io::{BufRead, BufReader};
use std::net::{Ipv4Addr, SocketAddr, TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The variable of the router's port.
pub const ROUTER_ENV: &str = "BRIDGE_TEST_ROUTER_PORT";
/// The variable of a bridge's router port, formation and API token: `PORT NAME TOKEN`.
pub const BRIDGE_ENV: &str = "BRIDGE_TEST_BRIDGE";

/// A free TCP port of 127.0.0.1.
pub fn free_port() -> u16 {
    TcpListener::bind((Ipv4Addr::LOCALHOST, 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// The router process's body: a router on `$BRIDGE_TEST_ROUTER_PORT` until killed.
pub fn router_main() {
    let Some(port) = std::env::var(ROUTER_ENV).ok() else {
        return;
    };
    runtime().block_on(async {
        let args = bridge::broker::router::RouterArgs {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            lease_s: 2.0,
        };
        let _router = bridge::broker::router::open(&args).await.expect("router");
        println!("READY");
        loop {
            tokio::time::sleep(Duration::from_secs(3600)).await;
        }
    });
}

fn spawn_self(entry: &str, env: (&str, String)) -> Child {
    let exe = std::env::current_exe().expect("the test binary");
    Command::new(exe)
        .args([
            "--exact",
            entry,
            "--ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(env.0, env.1)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("a process of the suite")
}

/// A router on `port` (entry point `entry`, calling [`router_main`]), listening when this
/// returns.
pub fn router_process(entry: &str, port: u16) -> Child {
    let mut child = spawn_self(entry, (ROUTER_ENV, port.to_string()));
    let t0 = Instant::now();
    while TcpStream::connect((Ipv4Addr::LOCALHOST, port)).is_err() {
        if t0.elapsed() > Duration::from_secs(20) {
            kill(&mut child);
            panic!("router not listening on {port}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child
}

/// The bridge process's body: the built-in plant (two boats and the copter, the stock GUIDED
/// profiles at 50 Hz), the service, its API on a free port and its broker as formation
/// NAME on the router, as `bridge serve` runs them; prints `API ADDR` and runs until killed.
pub fn bridge_main() {
    let Some(spec) = std::env::var(BRIDGE_ENV).ok() else {
        return;
    };
    let mut words = spec.split_whitespace();
    let (Some(port), Some(name), Some(token)) = (words.next(), words.next(), words.next()) else {
        panic!("{BRIDGE_ENV}: PORT NAME TOKEN");
    };
    runtime().block_on(async move {
        let mut pc = crate::plant_config();
        pc.usvs = 2;
        let mut cfg = crate::bridge_config(&pc, None);
        cfg.plant = Some(pc);
        cfg.formation.usv_offsets = vec![[0.0, 0.0], [3.0, 0.0]];
        cfg.formation.altitude = 3.0;
        cfg.mission.control_rate_hz = 50.0;
        cfg.streams.position_hz = 50.0;
        cfg.broker = bridge::config::BrokerConfig {
            kind: Some(bridge::config::BrokerKind::Zenoh),
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            formation: Some(name.to_string()),
            ..Default::default()
        };
        let running = bridge::service::start(cfg.clone(), None)
            .await
            .expect("service");
        let api = bridge::api::ApiConfig {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
            token: Some(token.to_string()),
            ..Default::default()
        };
        let (addr, _server) = bridge::api::serve(running.handle.clone(), api)
            .await
            .expect("API");
        let _broker =
            bridge::broker::start(running.handle.clone(), &cfg.broker, token).expect("broker");
        println!("API {addr}");
        loop {
            tokio::time::sleep(Duration::from_secs(3600)).await;
        }
    });
}

/// A bridge of formation `name` on the router at `port` (entry point `entry`, calling
/// [`bridge_main`]) with API token `token`: the process and its API's address.
pub fn bridge_process(entry: &str, port: u16, name: &str, token: &str) -> (Child, SocketAddr) {
    let mut child = spawn_self(entry, (BRIDGE_ENV, format!("{port} {name} {token}")));
    let out = child.stdout.take().expect("stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            // After the test harness's own "test NAME ... " on the same line.
            if let Some((_, a)) = line.split_once("API ") {
                let _ = tx.send(a.trim().to_string());
            }
        }
    });
    let Ok(addr) = rx.recv_timeout(Duration::from_secs(60)) else {
        // Not left behind by the failed test.
        kill(&mut child);
        panic!("bridge {name} did not start within 60 s");
    };
    (child, addr.parse().expect("an address"))
}

/// SIGKILL, and reaped.
pub fn kill(child: &mut Child) {
    let _ = child.kill();
    let _ = child.wait();
}

/// A child process killed when dropped (a failed test leaves none behind).
pub struct Guard(pub Child);

impl Guard {
    /// SIGKILL now.
    pub fn kill(&mut self) {
        kill(&mut self.0);
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        kill(&mut self.0);
    }
}
