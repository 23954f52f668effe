//! Headless Chromium over WebDriver for the browser tests (`tests/browser.rs`,
//! `tests/fleet_browser.rs`): Debian's `chromium` and `chromium-driver`, on loopback only.
//!
//! [`Browser`] owns the three things a test must end: the chromedriver process, the WebDriver
//! session and Chromium's profile directory; [`Browser::close`] ends them, after a screenshot
//! of what the page showed when the test failed. The helpers below drive a page by element
//! id and wait, bounded, on a script's value.
//!
//! The screenshots go to `target/screenshots/` (beside the test binaries: nothing tracked is
//! written), or to `SCREENSHOTS_DIR` when it is set (`scripts/screenshots.sh` sets it to
//! `docs/screenshots/` to refresh the pictures the README shows).

use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};
use tokio::process::{Child, Command};

/// The flags CI's Chromium runs with: headless, no sandbox (root in a container), nothing
/// that reaches the network, one window size so that the screenshots compare.
const FLAGS: &[&str] = &[
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--window-size=1280,800",
    "--hide-scrollbars",
    "--force-device-scale-factor=1",
];

/// A program: the path in `env` if set, else the first of `names` in /usr/bin or on PATH.
fn tool(env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(env) {
        return Some(PathBuf::from(p)).filter(|p| p.is_file());
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    names.iter().find_map(|name| {
        std::iter::once(PathBuf::from("/usr/bin"))
            .chain(std::env::split_paths(&path))
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    })
}

/// Where the screenshots go: `SCREENSHOTS_DIR` if set, else `screenshots/` in the target
/// directory (the one holding the test's binary, so `CARGO_TARGET_DIR` is honoured).
pub fn screenshots_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SCREENSHOTS_DIR").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    // target/<profile>/deps/<test>-<hash>: three levels up is the target directory.
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().nth(3).map(Path::to_path_buf))
        .unwrap_or_else(std::env::temp_dir)
        .join("screenshots")
}

/// A Chromium session and what it runs on.
pub struct Browser {
    pub client: Client,
    driver: Child,
    profile: PathBuf,
}

impl Browser {
    /// Starts chromedriver on a free loopback port and a Chromium session with a new profile
    /// (`name` and the process id), each within `wait`. Panics, saying why, when chromium or
    /// chromedriver is not installed: no silent pass (scripts/setup.sh installs both).
    pub async fn start(name: &str, wait: Duration) -> Browser {
        let (Some(chromium), Some(driver)) = (
            tool("CHROMIUM", &["chromium", "chromium-browser"]),
            tool("CHROMEDRIVER", &["chromedriver"]),
        ) else {
            panic!(
                "chromium and/or chromedriver not installed: run scripts/setup.sh \
                 (apt-get install -y chromium chromium-driver)"
            );
        };
        let port = crate::procs::free_port();
        let mut child = Command::new(&driver)
            .arg(format!("--port={port}"))
            .arg("--allowed-ips=127.0.0.1")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .kill_on_drop(true)
            .spawn()
            .expect("chromedriver starts");
        let t0 = Instant::now();
        while tokio::net::TcpStream::connect((Ipv4Addr::LOCALHOST, port))
            .await
            .is_err()
        {
            if t0.elapsed() > wait {
                let _ = child.kill().await;
                panic!("chromedriver did not listen on {port} within {wait:?}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        let profile = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&profile);
        let mut args: Vec<String> = FLAGS.iter().map(|s| s.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        let mut caps = serde_json::Map::new();
        caps.insert(
            "goog:chromeOptions".into(),
            json!({ "binary": chromium.display().to_string(), "args": args }),
        );
        let mut builder =
            ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new());
        builder.capabilities(caps);
        let client =
            tokio::time::timeout(wait, builder.connect(&format!("http://127.0.0.1:{port}")))
                .await
                .unwrap_or_else(|_| panic!("chromium did not start within {wait:?}"))
                .expect("a WebDriver session");
        Browser {
            client,
            driver: child,
            profile,
        }
    }

    /// Ends the session, chromedriver and the profile; with `failure`, first a screenshot
    /// of the page by that name (for the CI artefacts).
    pub async fn close(mut self, failure: Option<&str>) {
        if let Some(name) = failure {
            if let Ok(png) = self.client.screenshot().await {
                let dir = screenshots_dir();
                let _ = std::fs::create_dir_all(&dir);
                let _ = std::fs::write(dir.join(name), png);
            }
        }
        let _ = self.client.close().await;
        let _ = self.driver.kill().await;
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

/// A script's value as JavaScript's truthiness reads it.
pub fn truthy(v: &Value) -> bool {
    match v {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Number(n) => n.as_f64().is_some_and(|x| x != 0.0),
        Value::String(s) => !s.is_empty(),
        _ => true,
    }
}

/// Evaluates `js` (a function body that returns a value) every `step` until it returns
/// something truthy: the value and when it came. Panics with `what` and the last value
/// after `wait`.
pub async fn wait_for(
    c: &Client,
    what: &str,
    js: &str,
    wait: Duration,
    step: Duration,
) -> (Value, Duration) {
    let t0 = Instant::now();
    let mut last = Value::Null;
    while t0.elapsed() < wait {
        match c.execute(js, vec![]).await {
            Ok(v) if truthy(&v) => return (v, t0.elapsed()),
            Ok(v) => last = v,
            Err(e) => last = Value::String(e.to_string()),
        }
        tokio::time::sleep(step).await;
    }
    panic!("waited {wait:?} for {what}; last: {last}");
}

/// Runs `body` (a function body) once: its value.
pub async fn js(c: &Client, body: &str) -> Value {
    c.execute(body, vec![]).await.expect("script runs")
}

/// A screenshot of the page, saved as `name` in [`screenshots_dir`].
pub async fn screenshot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("a screenshot");
    let dir = screenshots_dir();
    std::fs::create_dir_all(&dir).expect("the screenshots directory");
    std::fs::write(dir.join(name), &png).expect("screenshot written");
}

/// Clicks the element with id `id`.
pub async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .expect(id)
        .click()
        .await
        .expect("click");
}

/// Replaces the text of the input with id `id`.
pub async fn type_into(c: &Client, id: &str, text: &str) {
    let e = c.find(Locator::Id(id)).await.expect(id);
    e.clear().await.expect("clear");
    e.send_keys(text).await.expect("type");
}
