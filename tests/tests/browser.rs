//! The dashboard in a real browser: headless Chromium driven over WebDriver (Debian's
//! `chromium` and `chromium-driver`) against the bridge with the built-in plant, in-process.
//!
//! It loads the dashboard with the token in the URL, presses Start and sees the plots and the
//! top view update, changes an offset in the editor and sees the formation follow, injects a
//! UAV efficiency fault and sees the alarm, saving a screenshot at each step (where they go:
//! `tests::chromium`).
//!
//! It fails, saying why, when chromium or chromedriver is not installed (scripts/setup.sh
//! installs both). Every wait is bounded (at most 30 s) and the whole test is bounded at 170 s.

use std::net::{Ipv4Addr, SocketAddr};
use std::time::Duration;

use bridge::api::{self, ApiConfig};
use fantoccini::Client;
use serde_json::json;
use tests::chromium::{click, js, screenshot, type_into, Browser};

const WAIT: Duration = Duration::from_secs(30);
const WHOLE: Duration = Duration::from_secs(170);

/// Waits (at most [`WAIT`], every 200 ms) for `js` to return something truthy: its value.
async fn wait_for(c: &Client, what: &str, js: &str) -> serde_json::Value {
    tests::chromium::wait_for(c, what, js, WAIT, Duration::from_millis(200))
        .await
        .0
}

/// A canvas's pixels as a data URL, to see it change.
async fn canvas(c: &Client, id: &str) -> String {
    js(
        c,
        &format!("return document.getElementById('{id}').toDataURL();"),
    )
    .await
    .as_str()
    .unwrap_or_default()
    .to_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_in_headless_chromium() {
    tokio::time::timeout(WHOLE, run())
        .await
        .expect("the browser test finishes within 170 s");
}

async fn run() {
    // The service with the built-in plant, in-process; the API on an ephemeral loopback port.
    // The suites' plant (tests crate); the embedded default flies the full-law profiles (USV
    // force, UAV attitude; Config::fly_full_law): the UAV efficiency fault acts on the ground
    // law's thrust, so the estimator sees it.
    let mut cfg = bridge::config::Config::embedded();
    cfg.plant = Some(tests::plant_config());
    cfg.recording.dir = None;
    cfg.serve_api = false;
    tests::capture_logs();
    let service = bridge::service::start(cfg, None)
        .await
        .expect("the service starts with the built-in plant");
    let token = bridge::api::auth::generate_token();
    let api_cfg = ApiConfig {
        bind: SocketAddr::from((Ipv4Addr::LOCALHOST, 0)),
        token: Some(token.clone()),
        ..ApiConfig::default()
    };
    let (addr, _server) = api::serve(service.handle.clone(), api_cfg)
        .await
        .expect("the API binds");

    let b = Browser::start("bridge-browser", WAIT).await;
    // The steps on their own task, so that the browser is closed even when one fails.
    let outcome = tokio::spawn({
        let c = b.client.clone();
        async move { steps(&c, addr, &token).await }
    })
    .await;
    b.close(outcome.is_err().then_some("failure.png")).await;
    service.shutdown().await;
    if let Err(e) = outcome {
        std::panic::resume_unwind(e.into_panic());
    }
}

async fn steps(c: &Client, addr: SocketAddr, token: &str) {
    c.goto(&format!("http://{addr}/?token={token}"))
        .await
        .expect("the dashboard loads");
    // Make the viewport (not the window) 1280 x 800.
    let chrome = js(
        c,
        "return [window.outerWidth - window.innerWidth, window.outerHeight - window.innerHeight];",
    )
    .await;
    let extra = |k: usize| chrome[k].as_u64().unwrap_or(0) as u32;
    c.set_window_size(1280 + extra(0), 800 + extra(1))
        .await
        .expect("window resized");
    let size = js(c, "return [window.innerWidth, window.innerHeight];").await;
    assert_eq!(size, json!([1280, 800]), "viewport");
    // The token went from the URL into the field (and out of the address bar).
    assert_eq!(
        js(c, "return document.getElementById('token').value;").await,
        json!(token)
    );
    wait_for(
        c,
        "the vehicles in the link table",
        "return document.querySelectorAll('#links tbody tr[title]').length >= 5;",
    )
    .await;
    wait_for(
        c,
        "the idle state and an enabled Start button",
        "return document.getElementById('state').dataset.state === 'idle' \
         && !document.getElementById('btn-start').disabled;",
    )
    .await;
    wait_for(
        c,
        "the formation editor",
        "return document.getElementById('off-1-n') !== null;",
    )
    .await;
    // The favicon is inline (no request for /favicon.ico).
    assert_eq!(
        js(
            c,
            "const l = document.querySelector('link[rel=icon]'); \
             return !!l && l.href.startsWith('data:image/svg+xml');"
        )
        .await,
        json!(true),
        "an inline favicon"
    );
    // Boats are named from 1, the leader first, in the link table and the editor.
    let names = js(
        c,
        "return [...document.querySelectorAll('#links tbody tr[title] td:first-child')] \
           .map(td => td.textContent);",
    )
    .await;
    assert!(
        names.as_array().is_some_and(|n| {
            n.iter()
                .any(|t| t.as_str().is_some_and(|t| t.starts_with("USV 1 (leader)")))
                && n.iter()
                    .any(|t| t.as_str().is_some_and(|t| t.starts_with("USV 4 ")))
                && !n
                    .iter()
                    .any(|t| t.as_str().is_some_and(|t| t.starts_with("USV 0")))
        }),
        "link table names: {names}"
    );
    screenshot(c, "01-idle.png").await;

    // Start: the state machine runs, frames arrive, the plots and the top view move.
    click(c, "btn-start").await;
    wait_for(
        c,
        "the mission to run",
        "return document.getElementById('state').dataset.state === 'running';",
    )
    .await;
    wait_for(c, "telemetry updates", "return window.dashboard.frames > 40 && window.dashboard.last && window.dashboard.last.uav;").await;
    let (p0, t0) = (canvas(c, "plot-ez").await, canvas(c, "topview").await);
    let u0 = canvas(c, "plot-usv").await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_ne!(canvas(c, "plot-ez").await, p0, "the UAV error plot updates");
    assert_ne!(
        canvas(c, "plot-usv").await,
        u0,
        "the USV error plot updates"
    );
    assert_ne!(canvas(c, "topview").await, t0, "the top view updates");
    // The labels in the top view (the boats named from 1, then the UAV) do not overlap.
    let labels = js(
        c,
        "const l = window.dashboard.top.labels || []; \
         const o = (a, b) => a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h; \
         const clash = l.some((a, i) => l.some((b, j) => i < j && o(a, b))); \
         return { texts: l.map(a => a.text.startsWith('UAV') ? 'UAV' : a.text), clash };",
    )
    .await;
    assert_eq!(
        labels["texts"],
        json!(["USV 1 (leader)", "USV 2", "USV 3", "USV 4", "UAV"]),
        "{labels}"
    );
    assert_eq!(
        labels["clash"],
        json!(false),
        "overlapping labels: {labels}"
    );
    // Some flight for the picture.
    tokio::time::sleep(Duration::from_secs(8)).await;
    screenshot(c, "02-running.png").await;

    // A bad value is refused with the field named and marked; nothing changes.
    type_into(c, "altitude", "-5").await;
    click(c, "formation-apply").await;
    let msg = wait_for(
        c,
        "the refusal naming the altitude",
        "const m = document.getElementById('formation-msg'); \
         return m.classList.contains('error') \
           && document.getElementById('altitude').classList.contains('invalid') ? m.textContent : null;",
    )
    .await;
    assert!(
        msg.as_str()
            .is_some_and(|m| m.contains("422") && m.contains("altitude")),
        "{msg}"
    );
    let altitude = js(c, "return window.dashboard.formation.altitude;").await;
    type_into(c, "altitude", &altitude.to_string()).await;

    // Change USV 2's offset (index 1) in the editor: the formation follows.
    let before = js(c, "return window.dashboard.formation.usv_offsets;").await;
    let north = before[1][0].as_f64().expect("an offset") + 3.0;
    type_into(c, "off-1-n", &format!("{north}")).await;
    click(c, "formation-apply").await;
    wait_for(
        c,
        "the formation accepted",
        "return document.getElementById('formation-msg').classList.contains('ok');",
    )
    .await;
    let check = format!(
        "const f = window.dashboard.last; const d = window.dashboard.formation.usv_offsets; \
         const dn = (f.usvs[1].desired_ned[0] - f.usvs[0].desired_ned[0]) - (d[1][0] - d[0][0]); \
         return Math.abs(dn) < 0.05 && Math.abs({north} - d[1][0]) < 1e-9;"
    );
    wait_for(
        c,
        "the desired point of USV 2 moved by the new offset",
        &check,
    )
    .await;
    // USV 2 heads for its new place: its distance to it shrinks to half, or below 0.5 m.
    let jump = js(c, "return window.dashboard.last.usvs[1].error_m;").await;
    let jump = jump.as_f64().expect("an error norm");
    wait_for(
        c,
        "USV 2 closing on its new place",
        &format!("return window.dashboard.last.usvs[1].error_m < Math.max(0.5, {jump} / 2);"),
    )
    .await;
    tokio::time::sleep(Duration::from_secs(3)).await;
    screenshot(c, "03-formation-changed.png").await;

    // Inject a UAV efficiency fault on z: the alarm shows in plain words.
    type_into(c, "eff-z", "0.6").await;
    click(c, "sim-inject").await;
    wait_for(
        c,
        "the injection accepted",
        "return document.getElementById('sim-msg').classList.contains('ok');",
    )
    .await;
    let alarm = wait_for(
        c,
        "the efficiency alarm on z",
        "const li = [...document.querySelectorAll('#alarms li:not(.ok)')]; \
         const a = li.find(l => /efficiency/i.test(l.textContent) && /\\bz\\b/.test(l.textContent)); \
         return a ? a.textContent : null;",
    )
    .await;
    eprintln!("alarm shown: {alarm}");
    tokio::time::sleep(Duration::from_secs(2)).await;
    screenshot(c, "04-fault-alarm.png").await;
}
