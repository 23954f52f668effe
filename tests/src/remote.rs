//! The `bridge` binary as a child process, seen and driven through its HTTP API and its
//! telemetry WebSocket, for the tests that must kill it (SIGKILL: no stop, no goodbye) and
//! watch what the vehicles' own autopilots do without it.
//!
//! The binary is `BRIDGE_BIN` if set, else `bridge` in the target directory's profile
//! directory of the running test (`cargo build -p bridge` puts it there; `scripts/test.sh`
//! builds every binary before it runs the tests). Its logs (stderr) and what it prints
//! (stdout) are shown in the test's output, each line prefixed `bridge| `.
//!
//! [`View`] is what a test watches, the same for the binary and for an in-process service
//! ([`View::of`]): the status (polled at 10 Hz from the binary) and the telemetry frames.
//! [`Driver`] sends the mission requests to either.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bridge::model::{Request, Status, Telemetry};
use bridge::service::BridgeHandle;
use futures_util::StreamExt;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::{broadcast, watch};

/// The token the tests give the binary (`BRIDGE_API_TOKEN`).
const TOKEN: &str = "envelope-test-token";

/// Where the `bridge` binary is: `BRIDGE_BIN`, else beside the test's profile directory
/// (`target/<profile>/deps/TEST` -> `target/<profile>/bridge`).
pub fn bridge_bin() -> PathBuf {
    if let Some(p) = std::env::var_os("BRIDGE_BIN").filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("the test's path");
    let bin = exe
        .ancestors()
        .nth(2)
        .map(|d| d.join("bridge"))
        .expect("a target directory");
    assert!(
        bin.exists(),
        "no bridge binary at {} (build it: cargo build -p bridge; or set BRIDGE_BIN)",
        bin.display()
    );
    bin
}

/// What a test watches of a bridge: its status and its telemetry.
#[derive(Clone)]
pub struct View {
    pub status: watch::Receiver<Arc<Status>>,
    pub telemetry: broadcast::Sender<Arc<Telemetry>>,
}

impl View {
    /// An in-process service's.
    pub fn of(h: &BridgeHandle) -> Self {
        Self {
            status: h.status.clone(),
            telemetry: h.telemetry.clone(),
        }
    }

    /// The status now.
    pub fn now(&self) -> Arc<Status> {
        self.status.borrow().clone()
    }

    /// Waits until `pred` holds for the status, at most `timeout`; the last status either
    /// way.
    pub async fn wait(
        &self,
        timeout: Duration,
        pred: impl Fn(&Status) -> bool,
    ) -> Result<Arc<Status>, Arc<Status>> {
        crate::wait_watched(self.status.clone(), timeout, pred).await
    }
}

/// Who takes the mission requests: an in-process service or the binary's API.
pub enum Driver<'a> {
    InProcess(&'a BridgeHandle),
    Process(&'a BridgeProcess),
}

impl Driver<'_> {
    /// Sends `r`; the refusal in words.
    pub async fn request(&self, r: Request) -> Result<(), String> {
        match self {
            Driver::InProcess(h) => h.request(r).await.map_err(|e| e.to_string()),
            Driver::Process(p) => p.request(&r).await,
        }
    }
}

/// The `bridge` binary, killed when dropped.
pub struct BridgeProcess {
    child: Child,
    pub addr: SocketAddr,
    pub token: String,
}

/// Prints every line of `r` prefixed, and hands stdout's to `tx`.
fn relay(r: impl std::io::Read + Send + 'static, tx: Option<std::sync::mpsc::Sender<String>>) {
    std::thread::spawn(move || {
        for line in BufReader::new(r).lines().map_while(Result::ok) {
            println!("bridge| {line}");
            if let Some(tx) = &tx {
                let _ = tx.send(line);
            }
        }
    });
}

impl BridgeProcess {
    /// `bridge serve --config CONFIG --bind 127.0.0.1:0` in `dir`; returns once it printed
    /// "ready" (at most 60 s), with the API's address from its dashboard URL.
    pub fn spawn(config: &Path, dir: &Path) -> Self {
        let mut child = Command::new(bridge_bin())
            .args(["serve", "--config"])
            .arg(config)
            .args(["--bind", "127.0.0.1:0"])
            .current_dir(dir)
            .env("BRIDGE_API_TOKEN", TOKEN)
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "info".into()),
            )
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start the bridge binary");
        let (tx, rx) = std::sync::mpsc::channel();
        relay(child.stdout.take().expect("stdout"), Some(tx));
        relay(child.stderr.take().expect("stderr"), None);
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut addr = None;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = match rx.recv_timeout(left) {
                Ok(l) => l,
                Err(_) => {
                    let _ = child.kill();
                    panic!("the bridge printed no \"ready\" within 60 s");
                }
            };
            if let Some(url) = line.strip_prefix("dashboard: http://") {
                addr = url.split('/').next().and_then(|a| a.parse().ok());
            }
            if line.starts_with("ready") {
                break;
            }
        }
        let addr = addr.expect("the dashboard's address");
        Self {
            child,
            addr,
            token: TOKEN.into(),
        }
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL: the process ends at once, nothing of it runs after (no stop, no parameter
    /// given back, no last heartbeat). Returns when it is reaped.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// One HTTP/1.1 request to the API (`Connection: close`): the status code and the body
    /// (code 0 when there was no answer within 10 s).
    pub async fn http(&self, method: &str, path: &str, body: Option<&str>) -> (u16, String) {
        http_on(self.addr, &self.token, method, path, body).await
    }

    /// The mission request `r` through the API; the refusal (code and body) in words.
    pub async fn request(&self, r: &Request) -> Result<(), String> {
        let (method, path, body) = match r {
            Request::Start => ("POST", "/api/v1/mission/start", None),
            Request::Hold => ("POST", "/api/v1/mission/hold", None),
            Request::Resume => ("POST", "/api/v1/mission/resume", None),
            Request::Stop => ("POST", "/api/v1/mission/stop", None),
            Request::SetFormation(f) => (
                "PUT",
                "/api/v1/formation",
                Some(serde_json::to_string(f).expect("formation JSON")),
            ),
            Request::SetMission(m) => (
                "PUT",
                "/api/v1/mission",
                Some(serde_json::to_string(m).expect("mission JSON")),
            ),
        };
        let (code, text) = self.http(method, path, body.as_deref()).await;
        if (200..300).contains(&code) {
            Ok(())
        } else {
            Err(format!("{method} {path}: {code} {text}"))
        }
    }

    /// The status (GET /status at 10 Hz) and the telemetry (the WebSocket) as a [`View`];
    /// both keep their last value once the process is gone.
    pub async fn view(&self) -> View {
        let first = loop {
            let (code, body) = self.http("GET", "/api/v1/status", None).await;
            if code == 200 {
                if let Ok(s) = serde_json::from_str::<Status>(&body) {
                    break s;
                }
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        };
        let (status_tx, status) = watch::channel(Arc::new(first));
        let (addr, token) = (self.addr, self.token.clone());
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_millis(100));
            loop {
                tick.tick().await;
                let (code, body) = http_on(addr, &token, "GET", "/api/v1/status", None).await;
                if code == 200 {
                    if let Ok(s) = serde_json::from_str::<Status>(&body) {
                        if status_tx.send(Arc::new(s)).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        let (telemetry, _) = broadcast::channel(256);
        let tx = telemetry.clone();
        let url = format!("ws://{}/api/v1/telemetry?token={}", self.addr, self.token);
        let (mut ws, _) = tokio_tungstenite::connect_async(url)
            .await
            .expect("the telemetry WebSocket");
        tokio::spawn(async move {
            while let Some(Ok(m)) = ws.next().await {
                if let tokio_tungstenite::tungstenite::Message::Text(t) = m {
                    if let Ok(f) = serde_json::from_str::<Telemetry>(t.as_str()) {
                        let _ = tx.send(Arc::new(f));
                    }
                }
            }
        });
        View { status, telemetry }
    }
}

/// One HTTP/1.1 request to the API at `addr` with `token`.
async fn http_on(
    addr: SocketAddr,
    token: &str,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> (u16, String) {
    let exchange = async {
        let mut s = tokio::net::TcpStream::connect(addr).await?;
        let body = body.unwrap_or("");
        let req = format!(
            "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer {token}\r\n\
             Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        );
        s.write_all(req.as_bytes()).await?;
        let mut out = Vec::new();
        s.read_to_end(&mut out).await?;
        Ok::<_, std::io::Error>(String::from_utf8_lossy(&out).to_string())
    };
    let text = match tokio::time::timeout(Duration::from_secs(10), exchange).await {
        Ok(Ok(t)) => t,
        Ok(Err(e)) => return (0, e.to_string()),
        Err(_) => return (0, "timed out".into()),
    };
    let code = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (code, body)
}

impl Drop for BridgeProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
