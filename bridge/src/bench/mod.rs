//! `bridge bench --out DIR`: the bridge's control path measured end to end against the
//! plant on 127.0.0.1, written to `DIR/bench.json` (feature `plant`).
//!
//! * [`control`]: the paper's fleet (the default configuration, built-in plant) at 50, 100
//!   and 200 Hz: tick to send, sample age, tick jitter.
//! * [`ingest`]: the highest lossless rate of valid frames on one link.
//! * [`scale`]: boats at 50 Hz with the service on one core, and memory per vehicle; the
//!   plant off that core ([`plant`]).
//! * [`broker`]: with `--broker ENDPOINT`, the control path with the broker off and on,
//!   side by side, alternated over `--broker-rounds` rounds.
//! * [`rtt`]: a UDP ping-pong on 127.0.0.1, the floor.
//! * [`probe`]: the service's measurement hooks (`crate::service::hooks`, the links'
//!   `crate::link::WriteHook`) as observations; [`session`]: one probed mission (start, run,
//!   observe); [`observe`]: the probe's observations to figures; [`stats`]: percentiles and
//!   slopes; [`process`]: CPU affinity and resident memory.
//!
//! The service is measured through its production path, the probe only told what happened,
//! on the service's one clock. No production module imports this one.

pub mod broker;
pub mod control;
pub mod ingest;
pub mod observe;
pub mod plant;
pub mod probe;
pub mod process;
pub mod rtt;
pub mod scale;
pub mod session;
pub mod stats;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;

use stats::Spread;

/// `bridge bench` options.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Where bench.json (and the recordings of the control runs) go.
    #[arg(long)]
    pub out: PathBuf,
    /// A short run (a few seconds per part, small fleets): checks that it works, the
    /// figures are rough.
    #[arg(long)]
    pub quick: bool,
    /// Seconds measured per control rate (default 15; quick 1.5).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// The fleets of the one-core scaling, comma-separated (default
    /// 25,50,100,200,300,400; quick 2,4).
    #[arg(long, value_delimiter = ',')]
    pub fleets: Option<Vec<usize>>,
    /// The `sitl-plant` binary for the scaling runs (default: beside this executable; if
    /// none, the plant runs in this process, off the bridge's core).
    #[arg(long)]
    pub plant_exe: Option<PathBuf>,
    /// While the control path is measured, the service publishes on the Zenoh router at
    /// this endpoint (as formation `bench`), to compare with and without.
    #[arg(long, value_name = "ENDPOINT")]
    pub broker: Option<String>,
    /// With `--broker`: the rounds of one run off and one on at each control rate.
    #[arg(long, default_value_t = 3)]
    pub broker_rounds: usize,
    /// With `--broker`: only the control path off and on (no ingest, no scaling), written
    /// to DIR/bench-broker.json.
    #[arg(long)]
    pub broker_only: bool,
}

/// The control rates of the paper's fleet (Hz).
pub const RATES_HZ: [f64; 3] = [50.0, 100.0, 200.0];

/// p50 and p99.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct P50P99 {
    pub p50: f64,
    pub p99: f64,
}

impl From<Spread> for P50P99 {
    fn from(s: Spread) -> Self {
        Self {
            p50: s.p50,
            p99: s.p99,
        }
    }
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct P99 {
    pub p99: f64,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct P50 {
    pub p50: f64,
}

/// bench.json.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// By control rate (Hz): tick start to the last command's write returned (us).
    pub tick_to_send_us: BTreeMap<String, Spread>,
    /// At 200 Hz: at each command's write, the age of the sample the tick used (ms, from its
    /// arrival in the registry, the service's clock).
    pub sample_age_ms: P50P99,
    /// At 200 Hz: tick start minus its schedule (us).
    pub tick_jitter_us: P99,
    pub ingest_lossless_fps: f64,
    pub vehicles_at_50hz_on_one_core: usize,
    pub rss_mb_per_vehicle: f64,
    pub loopback_rtt_us: P50,
    /// Every rate's figures in full.
    pub control: Vec<control::RateFigures>,
    pub ingest_steps: Vec<ingest::Step>,
    pub scale: scale::Scale,
    pub loopback_rtt: Spread,
    /// With `--broker`: the control path with the broker off and on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub broker: Option<broker::Comparison>,
    /// /proc/loadavg at the start and at the end.
    pub load: [String; 2],
    pub quick: bool,
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// The plan of a run.
struct Plan {
    span: Duration,
    ingest_rates: Vec<f64>,
    ingest_step: Duration,
    fleets: Vec<usize>,
    fleet_span: Duration,
    pings: usize,
}

impl Plan {
    fn of(a: &BenchArgs) -> Self {
        let (span, ingest_rates, ingest_step, fleets, fleet_span, pings) = if a.quick {
            (1.5, vec![1_000.0, 10_000.0], 0.3, vec![2, 4], 1.5, 200)
        } else {
            (
                15.0,
                vec![
                    10_000.0, 25_000.0, 50_000.0, 100_000.0, 150_000.0, 200_000.0, 300_000.0,
                ],
                1.0,
                vec![25, 50, 100, 200, 300, 400],
                6.0,
                5_000,
            )
        };
        Self {
            span: Duration::from_secs_f64(a.seconds.unwrap_or(span).clamp(0.2, 600.0)),
            ingest_rates,
            ingest_step: Duration::from_secs_f64(ingest_step),
            fleets: a.fleets.clone().unwrap_or(fleets),
            fleet_span: Duration::from_secs_f64(fleet_span),
            pings,
        }
    }
}

/// Runs the bench and writes `args.out/bench.json`.
pub fn main(args: &BenchArgs) -> anyhow::Result<Report> {
    use anyhow::Context;
    let plan = Plan::of(args);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let load_start = loadavg();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    let recording = args.out.join("recording");
    let comparison = match &args.broker {
        Some(endpoint) => Some(
            rt.block_on(broker::compare(
                &RATES_HZ,
                args.broker_rounds,
                plan.span,
                &recording,
                endpoint,
            ))
            .context("control path with the broker off and on")?,
        ),
        None => None,
    };
    let mut rates = Vec::new();
    for hz in RATES_HZ {
        eprintln!("bench: the paper's fleet at {hz} Hz");
        let f = rt
            .block_on(control::measure(hz, plan.span, &recording, None))
            .with_context(|| format!("control path at {hz} Hz"))?;
        rates.push(f);
    }
    eprintln!("bench: ingest on one link");
    let steps = rt
        .block_on(ingest::measure(&plan.ingest_rates, plan.ingest_step))
        .context("ingest")?;
    drop(rt);
    eprintln!("bench: boats at 50 Hz on one core");
    let exe = args.plant_exe.clone().or_else(plant::find_exe);
    let scale = scale::measure(&plan.fleets, plan.fleet_span, exe);
    let rtt = rtt::loopback_rtt(plan.pings).context("loopback ping-pong")?;
    let top = rates.last().context("no control rate measured")?;
    let report = Report {
        tick_to_send_us: rates
            .iter()
            .map(|r| (format!("{}", r.rate_hz as u32), r.tick_to_send_us))
            .collect(),
        sample_age_ms: top.sample_age_ms.into(),
        tick_jitter_us: P99 {
            p99: top.tick_jitter_us.p99,
        },
        ingest_lossless_fps: ingest::lossless_fps(&steps),
        vehicles_at_50hz_on_one_core: scale.vehicles_at_50hz_on_one_core,
        rss_mb_per_vehicle: scale.rss_mb_per_vehicle.unwrap_or(f64::NAN),
        loopback_rtt_us: P50 { p50: rtt.p50 },
        control: rates,
        ingest_steps: steps,
        scale,
        loopback_rtt: rtt,
        broker: comparison,
        load: [load_start, loadavg()],
        quick: args.quick,
    };
    let path = args.out.join("bench.json");
    let text = serde_json::to_string_pretty(&report)?;
    std::fs::write(&path, text + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(report)
}

/// `bridge bench --broker ENDPOINT --broker-only`: the control path with the broker off and
/// on, nothing else; writes `args.out/bench-broker.json`.
pub fn broker_only(args: &BenchArgs) -> anyhow::Result<broker::Comparison> {
    use anyhow::Context;
    let endpoint = args
        .broker
        .as_deref()
        .context("--broker-only needs --broker ENDPOINT")?;
    let plan = Plan::of(args);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the runtime")?;
    let c = rt
        .block_on(broker::compare(
            &RATES_HZ,
            args.broker_rounds,
            plan.span,
            &args.out.join("recording"),
            endpoint,
        ))
        .context("control path with the broker off and on")?;
    let path = args.out.join("bench-broker.json");
    std::fs::write(&path, serde_json::to_string_pretty(&c)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(c)
}
