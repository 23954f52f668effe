//! The broker's figures (docs/fleet.md): telemetry latency through a Zenoh router, from the
//! control tick that made an update to a subscriber in another process, and how many
//! formations one router and one machine carry at 10 Hz with no update lost.
//!
//! ```text
//! broker_load sub --router tcp/127.0.0.1:7447 --seconds 20 [--skip 3]
//!     subscribes uavusv/*/telemetry; per update its latency (now - its t_us) and per
//!     formation the gaps in its seq; prints p50, p99, max, updates, lost, as JSON
//! broker_load pub --router tcp/127.0.0.1:7447 --formations 30 --hz 10 --seconds 25
//!     synthetic formations: N client sessions, each publishing the paper's fleet's telemetry
//!     (4 boats and the copter, the bridge's own JSON) at --hz on uavusv/load-<i>/telemetry
//!     with the bridge's attachment (seq, t_us), its status at 1 Hz and its liveliness token
//! ```
//!
//! Real bridges publish the same attachment, so `sub` measures them as they are.

use std::collections::HashMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bridge::model::{MissionState, Telemetry, UavTelemetry, UsvCommandTelemetry, UsvTelemetry};

fn unix_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A telemetry update of the paper's fleet, as a running bridge makes it.
fn telemetry(t_s: f64) -> Telemetry {
    let usvs = (0..4)
        .map(|i| UsvTelemetry {
            sysid: i + 1,
            position_ned: [
                5.0 * (0.1 * t_s).cos() + f64::from(i),
                5.0 * (0.1 * t_s).sin(),
            ],
            yaw: 0.1 * t_s + std::f64::consts::FRAC_PI_2,
            desired_ned: [
                5.0 * (0.1 * t_s).cos() + f64::from(i),
                5.0 * (0.1 * t_s).sin(),
            ],
            error_m: 0.003 + 0.001 * f64::from(i),
            command: UsvCommandTelemetry::Force {
                tau_u: 12.345678,
                tau_v: -0.123456,
                tau_r: 0.987654,
            },
        })
        .collect();
    let v = [0.0123456, -0.0234567, 0.0034567];
    Telemetry {
        t_s,
        state: MissionState::Running,
        usvs,
        uav: Some(UavTelemetry {
            sysid: 5,
            position: [4.99, 0.51, 5.002],
            target: [5.0, 0.5, 5.0],
            error: v,
            eps: v,
            path: v,
            funnel: [0.2, 0.2, 0.2],
            rho_hat: [1.0, 0.999, 0.998],
            c_plus_d_hat: v,
            force: [0.1, -0.2, 9.81],
            clips: 0,
            reanchors: 0,
        }),
    }
}

fn session_config(router: &str) -> zenoh::Config {
    bridge::broker::client_config(&[router.to_string()], Duration::from_secs(2))
        .expect("a client configuration")
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

async fn sub(args: &[String]) {
    let router: String = arg(args, "--router", "tcp/127.0.0.1:7447".to_string());
    let seconds: f64 = arg(args, "--seconds", 20.0);
    let skip: f64 = arg(args, "--skip", 3.0);
    let session = zenoh::open(session_config(&router)).await.expect("session");
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let _sub = session
        .declare_subscriber("uavusv/*/telemetry")
        .callback(move |s| {
            let now = unix_us();
            let att = s
                .attachment()
                .map(|a| String::from_utf8_lossy(&a.to_bytes()).into_owned())
                .unwrap_or_default();
            let _ = tx.send((now, s.key_expr().as_str().to_string(), att));
        })
        .await
        .expect("subscriber");
    let t0 = Instant::now();
    let start = t0 + Duration::from_secs_f64(skip);
    let end = t0 + Duration::from_secs_f64(skip + seconds);
    let mut lat_ms = Vec::new();
    let mut last: HashMap<String, u64> = HashMap::new();
    let mut lost = 0u64;
    let mut updates = 0u64;
    while let Ok(Some((now, key, att))) = tokio::time::timeout_at(end.into(), rx.recv()).await {
        let field = |name: &str| {
            att.split(';')
                .find_map(|p| p.strip_prefix(name))
                .and_then(|v| v.parse::<u64>().ok())
        };
        let (Some(seq), Some(t_us)) = (field("seq="), field("t_us=")) else {
            continue;
        };
        let measured = Instant::now() >= start;
        if let Some(prev) = last.insert(key, seq) {
            if measured && seq > prev + 1 {
                lost += seq - prev - 1;
            }
        }
        if measured {
            updates += 1;
            lat_ms.push(now.saturating_sub(t_us) as f64 / 1000.0);
        }
    }
    lat_ms.sort_by(|a, b| a.total_cmp(b));
    let out = serde_json::json!({
        "formations": last.len(),
        "updates": updates,
        "lost": lost,
        "seconds": seconds,
        "latency_ms": {
            "p50": percentile(&lat_ms, 0.5),
            "p99": percentile(&lat_ms, 0.99),
            "max": lat_ms.last().copied().unwrap_or(f64::NAN),
        },
        "load": std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim(),
    });
    println!("{out}");
    let _ = session.close().await;
}

async fn publish(args: &[String]) {
    let router: String = arg(args, "--router", "tcp/127.0.0.1:7447".to_string());
    let n: usize = arg(args, "--formations", 30);
    let hz: f64 = arg(args, "--hz", 10.0);
    let seconds: f64 = arg(args, "--seconds", 25.0);
    let mut tasks = Vec::new();
    for i in 0..n {
        let cfg = session_config(&router);
        tasks.push(tokio::spawn(async move {
            let session = zenoh::open(cfg).await.expect("session");
            let name = format!("load-{i}");
            let _token = session
                .liveliness()
                .declare_token(format!("uavusv/{name}/alive"))
                .await
                .expect("token");
            let enc =
                |s: &str| zenoh::bytes::Encoding::from(format!("application/json;schema={s}"));
            let tele = session
                .declare_publisher(format!("uavusv/{name}/telemetry"))
                .encoding(enc("Telemetry"))
                .await
                .expect("publisher");
            let status = session
                .declare_publisher(format!("uavusv/{name}/status"))
                .encoding(enc("Status"))
                .await
                .expect("publisher");
            // The formations' ticks spread over the period, as independent bridges' are.
            let period = Duration::from_secs_f64(1.0 / hz);
            tokio::time::sleep(period.mul_f64(i as f64 / n as f64)).await;
            let mut tick = tokio::time::interval(period);
            let t0 = Instant::now();
            let mut seq = 0u64;
            while t0.elapsed().as_secs_f64() < seconds {
                tick.tick().await;
                let t_us = unix_us();
                let t = telemetry(t0.elapsed().as_secs_f64());
                let body = serde_json::to_vec(&t).unwrap_or_default();
                let _ = tele
                    .put(body)
                    .attachment(format!("seq={seq};t_us={t_us}"))
                    .await;
                if seq.is_multiple_of((hz.round() as u64).max(1)) {
                    let _ = status.put(br#"{"state":"running"}"#.to_vec()).await;
                }
                seq += 1;
            }
            let _ = session.close().await;
        }));
    }
    for t in tasks {
        let _ = t.await;
    }
    eprintln!("published {n} formations at {hz} Hz for {seconds} s");
}

#[tokio::main]
async fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("sub") => sub(&args).await,
        Some("pub") => publish(&args).await,
        _ => eprintln!("usage: broker_load sub|pub --router ENDPOINT ... (see its doc)"),
    }
}
