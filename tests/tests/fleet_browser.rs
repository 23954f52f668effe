//! The fleet dashboard (`bridge fleet`) in a real browser, as `browser.rs` tests the bridge's:
//! headless Chromium over WebDriver (Debian's `chromium` and `chromium-driver`).
//!
//! A router and two bridges (formations `alpha` and `beta`, each with its own built-in plant),
//! each a process of its own (this test binary run again: `tests::procs`), and the fleet
//! server in this process with each formation's key. The page lists both, alive and idle;
//! Start on alpha's row flies it; alpha's own page, a click away, shows its live telemetry
//! over the broker (frames counted, the top view drawn); its Stop stops it; beta SIGKILLed is
//! shown gone on the list within 2 s while alpha stays alive. Screenshots as `browser.rs`
//! takes them (`tests::chromium`): 05-fleet.png,
//! 06-fleet-formation.png, 07-fleet-gone.png.
//!
//! It fails, saying why, when chromium or chromedriver is not installed. Every wait is
//! bounded; the whole test at 170 s.

use std::net::{Ipv4Addr, SocketAddr};
use std::time::Duration;

use fantoccini::Client;
use serde_json::json;

use tests::chromium::{click, screenshot, wait_for, Browser};
use tests::procs::{bridge_process, free_port, router_process, Guard};

const WAIT: Duration = Duration::from_secs(40);
const WHOLE: Duration = Duration::from_secs(170);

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

fn state_is(name: &str, states: &[&str]) -> String {
    let list = serde_json::to_string(states).unwrap_or_default();
    format!(
        "const e = document.getElementById('state-{name}'); \
         return e && {list}.includes(e.textContent) ? e.textContent : null;"
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fleet_dashboard_in_headless_chromium() {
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
    let b = Browser::start("fleet-browser", WAIT).await;
    let url = fleet.url.clone();
    let outcome = tokio::time::timeout(
        WHOLE,
        tokio::spawn({
            let c = b.client.clone();
            async move { steps(&c, &url, beta).await }
        }),
    )
    .await;
    b.close((!matches!(outcome, Ok(Ok(())))).then_some("fleet-failure.png"))
        .await;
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
