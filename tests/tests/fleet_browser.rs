//! The fleet dashboard (`bridge fleet`) in a real browser, as `browser.rs` tests the bridge's:
//! headless Chromium over WebDriver (Debian's `chromium` and `chromium-driver`).
//!
//! A router and two bridges (formations `alpha` and `beta`, each with its own built-in plant),
//! each a process of its own (this test binary run again: `tests::procs`), and the fleet
//! server in this process with each formation's key. The page lists both, alive and idle;
//! Start on alpha's row flies it; alpha's own page, a click away, shows its live telemetry
//! over the broker (frames counted, the top view drawn); its Stop stops it; beta SIGKILLed is
//! shown gone on the list within 2 s while alpha stays alive. Screenshots as `browser.rs`
//! takes them (`target/screenshots/`, or `SCREENSHOTS_DIR`): 05-fleet.png,
//! 06-fleet-formation.png, 07-fleet-gone.png.
//!
//! It fails, saying why, when chromium or chromedriver is not installed. Every wait is
//! bounded; the whole test at 170 s.

use std::net::{Ipv4Addr, SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{json, Value};
use tokio::process::{Child, Command};

use tests::procs::{bridge_process, free_port, router_process, Guard};

const WAIT: Duration = Duration::from_secs(40);
const WHOLE: Duration = Duration::from_secs(170);

const CHROMIUM_FLAGS: &[&str] = &[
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

/// Not a test: the router process.
#[test]
#[ignore = "the router process of the browser test"]
fn router_process_main() {
    tests::procs::router_main();
}

/// Not a test: a bridge process.
#[test]
#[ignore = "a bridge process of the browser test"]
fn bridge_process_main() {
    tests::procs::bridge_main();
}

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

fn screenshots_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SCREENSHOTS_DIR").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.ancestors().nth(3).map(Path::to_path_buf))
        .unwrap_or_else(std::env::temp_dir)
        .join("screenshots")
}

async fn start_chromedriver(driver: &Path) -> (Child, String) {
    let port = TcpListener::bind((Ipv4Addr::LOCALHOST, 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a port");
    let child = Command::new(driver)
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
        assert!(t0.elapsed() < WAIT, "chromedriver not listening");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    (child, format!("http://127.0.0.1:{port}"))
}

async fn browser(driver_url: &str, chromium: &Path, profile: &Path) -> Client {
    let mut args: Vec<String> = CHROMIUM_FLAGS.iter().map(|s| s.to_string()).collect();
    args.push(format!("--user-data-dir={}", profile.display()));
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({ "binary": chromium.display().to_string(), "args": args }),
    );
    let mut builder = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new());
    builder.capabilities(caps);
    tokio::time::timeout(WAIT, builder.connect(driver_url))
        .await
        .expect("chromium starts")
        .expect("a WebDriver session")
}

fn truthy(v: &Value) -> bool {
    match v {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Number(n) => n.as_f64().is_some_and(|x| x != 0.0),
        Value::String(s) => !s.is_empty(),
        _ => true,
    }
}

/// Evaluates `js` every `step` until truthy, at most `wait`; the value and when it came.
async fn wait_for(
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

async fn screenshot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("a screenshot");
    let dir = screenshots_dir();
    std::fs::create_dir_all(&dir).expect("the screenshots directory");
    std::fs::write(dir.join(name), &png).expect("screenshot written");
}

async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .expect(id)
        .click()
        .await
        .expect("click");
}

fn state_is(name: &str, states: &[&str]) -> String {
    let list = serde_json::to_string(states).unwrap_or_default();
    format!(
        "const e = document.getElementById('state-{name}'); \
         return e && {list}.includes(e.textContent) ? e.textContent : null;"
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fleet_dashboard_in_headless_chromium() {
    let (Some(chromium), Some(driver)) = (
        tool("CHROMIUM", &["chromium", "chromium-browser"]),
        tool("CHROMEDRIVER", &["chromedriver"]),
    ) else {
        panic!(
            "chromium and/or chromedriver not installed: run scripts/setup.sh \
             (apt-get install -y chromium chromium-driver)"
        );
    };
    tests::capture_logs();
    let port = free_port();
    let router = Guard(router_process("router_process_main", port));
    let tokens = ["alpha-token-0123456789", "beta-token-0123456789"];
    let alpha = Guard(bridge_process("bridge_process_main", port, "alpha", tokens[0]).0);
    let beta = Guard(bridge_process("bridge_process_main", port, "beta", tokens[1]).0);
    let token = bridge::api::auth::generate_token();
    let args = bridge::fleet::FleetArgs {
        broker: vec![format!("tcp/127.0.0.1:{port}")],
        bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
        token: Some(token.clone()),
        keys: vec![
            format!("alpha={}", tokens[0]),
            format!("beta={}", tokens[1]),
        ],
        keys_file: None,
        lease_s: 2.0,
    };
    let fleet = bridge::fleet::start(&args).await.expect("fleet server");
    let (mut chromedriver, driver_url) = start_chromedriver(&driver).await;
    let profile = std::env::temp_dir().join(format!("fleet-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&profile);
    let c = browser(&driver_url, &chromium, &profile).await;
    let url = fleet.url.clone();
    let outcome = tokio::time::timeout(
        WHOLE,
        tokio::spawn({
            let c = c.clone();
            async move { steps(&c, &url, beta).await }
        }),
    )
    .await;
    if !matches!(outcome, Ok(Ok(()))) {
        if let Ok(png) = c.screenshot().await {
            let dir = screenshots_dir();
            let _ = std::fs::create_dir_all(&dir);
            let _ = std::fs::write(dir.join("fleet-failure.png"), png);
        }
    }
    let _ = c.close().await;
    let _ = chromedriver.kill().await;
    let _ = std::fs::remove_dir_all(&profile);
    drop(alpha);
    drop(router);
    fleet.task.abort();
    match outcome {
        Ok(Ok(())) => {}
        Ok(Err(e)) => std::panic::resume_unwind(e.into_panic()),
        Err(_) => panic!("the fleet browser test did not finish within {WHOLE:?}"),
    }
}

async fn steps(c: &Client, url: &str, mut beta: Guard) {
    c.goto(url).await.expect("the fleet page loads");
    for name in ["alpha", "beta"] {
        wait_for(
            c,
            &format!("{name} listed idle"),
            &state_is(name, &["idle"]),
            WAIT,
            Duration::from_millis(200),
        )
        .await;
    }
    screenshot(c, "05-fleet.png").await;

    click(c, "start-alpha").await;
    wait_for(
        c,
        "alpha running",
        &state_is("alpha", &["running"]),
        WAIT,
        Duration::from_millis(200),
    )
    .await;
    let beta_state = c
        .execute(
            "return document.getElementById('state-beta').textContent;",
            vec![],
        )
        .await
        .expect("js");
    assert_eq!(beta_state, json!("idle"), "beta untouched by alpha's start");

    click(c, "link-alpha").await;
    wait_for(
        c,
        "alpha's live telemetry on its page",
        "return window.formation && window.formation.frames > 20 && window.formation.state === 'running' \
         ? window.formation.frames : null;",
        WAIT,
        Duration::from_millis(200),
    )
    .await;
    screenshot(c, "06-fleet-formation.png").await;
    click(c, "btn-stop").await;
    wait_for(
        c,
        "alpha stopped",
        "return window.formation && window.formation.state === 'stopped';",
        WAIT,
        Duration::from_millis(200),
    )
    .await;

    click(c, "back").await;
    wait_for(
        c,
        "alpha listed stopped",
        &state_is("alpha", &["stopped"]),
        WAIT,
        Duration::from_millis(200),
    )
    .await;
    beta.kill();
    let (_, gone_after) = wait_for(
        c,
        "beta shown gone",
        &state_is("beta", &["gone"]),
        Duration::from_secs(2),
        Duration::from_millis(25),
    )
    .await;
    println!("beta SIGKILLed: shown gone on the fleet page after {gone_after:?}");
    let alpha = c
        .execute(
            "return document.querySelector('tr[data-formation=\"alpha\"]').dataset.alive;",
            vec![],
        )
        .await
        .expect("js");
    assert_eq!(alpha, json!("true"), "alpha still alive");
    screenshot(c, "07-fleet-gone.png").await;
}
