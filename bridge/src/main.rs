//! # bridge: the MAVLink ground-station bridge of the UAV-USV formation
//!
//! ```text
//! bridge                         # the embedded default: built-in plant (4 boats + copter,
//!                                # real MAVLink over TCP on 127.0.0.1), the paper's formation,
//!                                # the dashboard on http://127.0.0.1:8080
//! bridge serve --config FILE     # the service with a TOML configuration (config/*.toml)
//! bridge simulate [...]          # the offline experiment (see `bridge simulate --help`;
//!                                # the `experiment` crate, with the `plant` feature)
//! bridge replay FILE.tlog --out DIR [--profile P]
//!                                # a recorded mission through the control loop again
//! bridge bench --out DIR [--quick] [--broker ENDPOINT [--broker-only]]
//!                                # the control path measured end to end: DIR/bench.json
//! bridge scenarios --count N --seed S --out DIR [--jobs J] [--sea rig|calm] [--duration S]
//!                                # the formation's field envelope as distributions:
//!                                # DIR/scenarios.json, DIR/summary.json (--only K: one)
//! bridge --broker tcp/127.0.0.1:7447 --formation alpha
//!                                # the embedded default on a Zenoh router (feature broker)
//! bridge fleet --broker ENDPOINT [--bind ADDR] --key NAME=KEY ...
//!                                # every formation on the router: dashboard, Start / Stop
//! bridge router [--listen tcp/127.0.0.1:7447]
//!                                # a Zenoh router in this process (multicast scouting off)
//! ```
//!
//! Logs go to stderr through `tracing`; set `RUST_LOG` (e.g. `RUST_LOG=bridge=debug`) to
//! filter, `--log-format json` for one JSON object per line. The service runs until Ctrl-C or SIGTERM, which stop the mission first (every
//! armed vehicle to its safe state: `[stop]` in the configuration), wait for the vehicles
//! (at most `stop.shutdown_wait_s`), then exit 0 with the summary; a second Ctrl-C exits at
//! once (130).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use bridge::config::Config;
use bridge::service;

#[derive(Debug, Parser)]
#[command(
    name = "bridge",
    version,
    about = "MAVLink ground-station bridge of the UAV-USV formation",
    after_help = "Without a command: the embedded default, the built-in plant (the paper's 4 \
                  boats and the copter, simulated in-process, reached over MAVLink on \
                  127.0.0.1) with the dashboard on http://127.0.0.1:8080 (or --bind)."
)]
struct Cli {
    /// Without a subcommand the service runs with the built-in plant (the paper's 4 boats and
    /// the copter, simulated in-process) and serves the dashboard: the embedded default.
    #[command(subcommand)]
    command: Option<Command>,
    /// The API and dashboard address of the embedded default (default 127.0.0.1:8080).
    #[arg(long)]
    bind: Option<std::net::SocketAddr>,
    #[command(flatten)]
    broker: BrokerArgs,
    /// The logs' format on stderr: `text` (default) or `json` (one object per line).
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
}

/// The logs' format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

/// The broker of the embedded default or of `serve` (`[broker]` in a configuration).
#[derive(Debug, Clone, clap::Args)]
struct BrokerArgs {
    /// Join the Zenoh router at this endpoint (e.g. tcp/127.0.0.1:7447): `[broker] kind =
    /// "zenoh"`, `connect = [ENDPOINT]`.
    #[arg(long, value_name = "ENDPOINT")]
    broker: Option<String>,
    /// The formation's name on the router (`[broker] formation`; default: the host's name).
    #[arg(long, value_name = "NAME")]
    formation: Option<String>,
}

impl BrokerArgs {
    fn apply(&self, config: &mut Config) {
        if let Some(e) = &self.broker {
            config.broker.kind = Some(bridge::config::BrokerKind::Zenoh);
            config.broker.connect = vec![e.clone()];
        }
        if let Some(f) = &self.formation {
            config.broker.formation = Some(f.clone());
        }
    }
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the service with a TOML configuration.
    Serve(ServeArgs),
    /// Run the offline experiment: the formation controller against the simulated plant.
    #[cfg(feature = "plant")]
    Simulate(experiment::SimulateArgs),
    /// Replay a recorded mission (its .tlog and .control.jsonl) through the control loop:
    /// the recorded commands again, or with --profile what the other law would have sent.
    #[cfg(feature = "plant")]
    Replay(bridge::replay::ReplayArgs),
    /// Measure the bridge's control path against the plant on 127.0.0.1 (tick to send,
    /// sample age, jitter, ingest, boats on one core, memory): writes DIR/bench.json.
    #[cfg(feature = "plant")]
    Bench(bridge::bench::BenchArgs),
    /// Fly generated missions (references, formations, changes, losses) with the bridge's
    /// control loop against the plant, lock-step: DIR/scenarios.json and DIR/summary.json.
    #[cfg(feature = "plant")]
    Scenarios(bridge::scenario::ScenarioArgs),
    /// Serve one view of every formation on a Zenoh router: the dashboard, each formation's
    /// telemetry, Start / Stop signed with each formation's key.
    #[cfg(feature = "broker")]
    Fleet(bridge::fleet::FleetArgs),
    /// Run a Zenoh router in this process (TCP, multicast scouting off) for the bridges and
    /// `bridge fleet` (zenohd does the same in production).
    #[cfg(feature = "broker")]
    Router(bridge::broker::router::RouterArgs),
}

#[derive(Debug, clap::Args)]
struct ServeArgs {
    /// The configuration file (see config/paper.toml, config/ardupilot-sitl.toml).
    #[arg(long)]
    config: PathBuf,
    /// Override the API bind address (e.g. 127.0.0.1:0).
    #[arg(long)]
    bind: Option<std::net::SocketAddr>,
    /// Do not serve the HTTP API.
    #[arg(long)]
    no_api: bool,
    #[command(flatten)]
    broker: BrokerArgs,
}

/// Logs to stderr at `level` unless `RUST_LOG` says otherwise, as text or JSON lines.
fn init_logs_at(format: LogFormat, level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let logs = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = match format {
        LogFormat::Text => logs.try_init(),
        LogFormat::Json => logs.json().flatten_event(true).try_init(),
    };
}

fn init_logs(format: LogFormat) {
    init_logs_at(format, "info");
}

/// The bench's logs: warnings only unless `RUST_LOG` says otherwise (the service's info
/// lines would be written from the measured tasks).
#[cfg(feature = "plant")]
fn init_bench_logs(format: LogFormat) {
    init_logs_at(format, "warn");
}

/// The scenarios' logs: errors only unless `RUST_LOG` says otherwise (every scenario's
/// control pauses and losses would be warned of).
#[cfg(feature = "plant")]
fn init_scenario_logs(format: LogFormat) {
    init_logs_at(format, "error");
}

/// A configuration that cannot run exits 2, whether the file or the service found it out;
/// anything else that stops the service exits 1.
const EXIT_CONFIG: u8 = 2;

async fn serve(config: Config) -> Result<(), (u8, String)> {
    let serve_api = config.serve_api;
    let mut api_cfg = config.api.clone();
    let token_source = api_cfg.resolve_token();
    let broker_cfg = config.broker.clone();
    let broker_key = broker_key(&broker_cfg, api_cfg.token.as_deref())?;
    let simulated = config.has_plant();
    let stop_wait_s = config.stop.shutdown_wait_s;
    let passthrough = config.gcs.passthrough.clone();
    if serve_api {
        // Before anything starts (the plant, the recording): a taken address is the usual
        // mistake of a second instance.
        std::net::TcpListener::bind(api_cfg.bind).map_err(|e| (1, bind_error(api_cfg.bind, &e)))?;
    }
    let running = service::start(config, None).await.map_err(|e| match e {
        service::StartError::Config(_) => (EXIT_CONFIG, e.to_string()),
        _ => (1, e.to_string()),
    })?;
    for v in &running.vehicles {
        println!("vehicle {} ({:?}) at {}", v.sysid, v.kind, v.endpoint);
    }
    for e in &passthrough {
        println!("GCS pass-through at {e} (every vehicle's frames out, a GCS's frames in)");
    }
    if let Some(t) = &running.tlog {
        println!("recording to {}", t.display());
    }
    if let Some(c) = &running.csv {
        println!("controller CSV: {}", c.display());
    }
    let broker = start_broker(&running, &broker_cfg, broker_key.as_deref())?;
    let api = if serve_api {
        tracing::info!(source = ?token_source, "API token");
        let bind = api_cfg.bind;
        let (addr, url, task) = serve_dashboard(running.handle.clone(), api_cfg)
            .await
            .map_err(|e| (1, bind_error(bind, &e)))?;
        println!("API on http://{addr}/api/v1");
        println!("dashboard: {url}");
        Some((addr, url, task))
    } else {
        None
    };
    if let Some((addr, url, _)) = &api {
        let token = url.split("token=").nth(1).unwrap_or("TOKEN");
        if simulated {
            println!("built-in plant running; start a mission from the dashboard or with");
        } else {
            println!("start a mission from the dashboard or with");
        }
        println!(
            "  curl -X POST -H 'Authorization: Bearer {token}' http://{addr}/api/v1/mission/start"
        );
    }
    println!("ready (Ctrl-C to stop)");
    let mut terminate = Termination::new();
    let why = terminate.next().await;
    println!("{why}: stopping the vehicles (again to exit at once)");
    tokio::select! {
        stopped = running.stop_vehicles(std::time::Duration::from_secs_f64(stop_wait_s)) => {
            if !stopped {
                println!("the vehicles did not all reach their stop state in {stop_wait_s:.0} s");
            }
        }
        why = terminate.next() => {
            eprintln!("{why} again: exiting without waiting for the vehicles");
            std::process::exit(130);
        }
    }
    stop_broker(broker).await;
    let summary = running.shutdown().await;
    if let Some(t) = summary.tlog {
        println!(
            "tlog {}: {} frames in, {} out",
            t.display(),
            summary.recorded.frames_in,
            summary.recorded.frames_out
        );
    }
    Ok(())
}

/// The broker's command key (`[broker] key`, its file, else the API token), when the
/// broker is on; checked before anything starts.
#[cfg(feature = "broker")]
fn broker_key(
    cfg: &bridge::config::BrokerConfig,
    api_token: Option<&str>,
) -> Result<Option<String>, (u8, String)> {
    if !cfg.enabled() {
        return Ok(None);
    }
    bridge::broker::command_key(cfg, api_token)
        .map(Some)
        .map_err(|e| (EXIT_CONFIG, e.to_string()))
}

/// Without the broker built in, a configuration that asks for it was refused already.
#[cfg(not(feature = "broker"))]
fn broker_key(
    _: &bridge::config::BrokerConfig,
    _: Option<&str>,
) -> Result<Option<String>, (u8, String)> {
    Ok(None)
}

#[cfg(feature = "broker")]
type Broker = Option<bridge::broker::Broker>;
/// Without the broker built in there is never one.
#[cfg(not(feature = "broker"))]
type Broker = Option<std::convert::Infallible>;

/// Starts the broker of `running` when configured (`key` from [`broker_key`]).
#[cfg(feature = "broker")]
fn start_broker(
    running: &service::Running,
    cfg: &bridge::config::BrokerConfig,
    key: Option<&str>,
) -> Result<Broker, (u8, String)> {
    let Some(key) = key else { return Ok(None) };
    let b = bridge::broker::start(running.handle.clone(), cfg, key)
        .map_err(|e| (EXIT_CONFIG, e.to_string()))?;
    println!(
        "broker: formation {} on {} (commands signed with {})",
        b.formation,
        cfg.connect.join(", "),
        if cfg.key.is_some() || cfg.key_file.is_some() {
            "[broker] key"
        } else {
            "the API token"
        }
    );
    Ok(Some(b))
}

#[cfg(not(feature = "broker"))]
fn start_broker(
    _: &service::Running,
    _: &bridge::config::BrokerConfig,
    _: Option<&str>,
) -> Result<Broker, (u8, String)> {
    Ok(None)
}

/// Withdraws the liveliness token and closes the broker's session.
#[cfg(feature = "broker")]
async fn stop_broker(broker: Broker) {
    if let Some(b) = broker {
        b.shutdown().await;
    }
}

#[cfg(not(feature = "broker"))]
async fn stop_broker(_: Broker) {}

/// Serves the HTTP API and the dashboard for `handle` (its token resolved); returns the
/// bound address, the dashboard URL (with the token) and the server's task.
async fn serve_dashboard(
    handle: service::BridgeHandle,
    api: bridge::api::ApiConfig,
) -> std::io::Result<(
    std::net::SocketAddr,
    String,
    tokio::task::JoinHandle<std::io::Result<()>>,
)> {
    let (addr, task) = bridge::api::serve(handle, api.clone()).await?;
    Ok((addr, api.dashboard_url(addr), task))
}

fn bind_error(addr: std::net::SocketAddr, e: &std::io::Error) -> String {
    format!(
        "cannot serve the API on {addr}: {e} (another bridge running? choose another address \
         with --bind, e.g. --bind 127.0.0.1:0 for any free port)"
    )
}

/// Ctrl-C and, on Unix, SIGTERM.
struct Termination {
    #[cfg(unix)]
    term: Option<tokio::signal::unix::Signal>,
}

impl Termination {
    fn new() -> Self {
        Self {
            #[cfg(unix)]
            term: tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok(),
        }
    }

    /// Waits for the next Ctrl-C or SIGTERM; says which.
    async fn next(&mut self) -> &'static str {
        #[cfg(unix)]
        if let Some(term) = self.term.as_mut() {
            return tokio::select! {
                _ = tokio::signal::ctrl_c() => "Ctrl-C",
                _ = term.recv() => "SIGTERM",
            };
        }
        let _ = tokio::signal::ctrl_c().await;
        "Ctrl-C"
    }
}

/// Runs `work` on a multi-thread runtime (Zenoh needs one); its error exits with its code.
fn run_async(work: impl std::future::Future<Output = Result<(), (u8, String)>>) -> ExitCode {
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(work) {
        Ok(()) => ExitCode::SUCCESS,
        Err((code, e)) => {
            eprintln!("error: {e}");
            ExitCode::from(code)
        }
    }
}

fn run_service(config: Config, format: LogFormat) -> ExitCode {
    init_logs(format);
    run_async(serve(config))
}

/// `bridge router`: until Ctrl-C or SIGTERM.
#[cfg(feature = "broker")]
async fn router(args: bridge::broker::router::RouterArgs) -> Result<(), (u8, String)> {
    let session = bridge::broker::router::open(&args)
        .await
        .map_err(|e| (1, e))?;
    println!("router listening on {}", args.listen.join(", "));
    println!("ready (Ctrl-C to stop)");
    let why = Termination::new().next().await;
    println!("{why}: closing the router");
    let _ = session.close().await;
    Ok(())
}

/// `bridge fleet`: until Ctrl-C or SIGTERM.
#[cfg(feature = "broker")]
async fn fleet(args: bridge::fleet::FleetArgs) -> Result<(), (u8, String)> {
    let f = bridge::fleet::start(&args)
        .await
        .map_err(|e| (EXIT_CONFIG, e.to_string()))?;
    println!("fleet of the router at {}", args.broker.join(", "));
    println!("API on http://{}/api/v1", f.addr);
    println!("dashboard: {}", f.url);
    println!("ready (Ctrl-C to stop)");
    tokio::select! {
        why = async { Termination::new().next().await } => println!("{why}: stopping"),
        r = f.task => if let Ok(Err(e)) = r { return Err((1, e.to_string())) },
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let format = cli.log_format;
    match cli.command {
        #[cfg(feature = "broker")]
        Some(Command::Router(args)) => {
            init_logs(format);
            run_async(router(args))
        }
        #[cfg(feature = "broker")]
        Some(Command::Fleet(args)) => {
            init_logs(format);
            run_async(fleet(args))
        }
        #[cfg(feature = "plant")]
        Some(Command::Simulate(args)) => match experiment::simulate(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        #[cfg(feature = "plant")]
        Some(Command::Replay(args)) => match bridge::replay::main(&args) {
            Ok(r) => {
                println!(
                    "{} ticks ({} steps, {} paused): {} of {} commands identical to the recording -> {}",
                    r.ticks,
                    r.steps,
                    r.paused,
                    r.commands_identical,
                    r.commands_compared,
                    args.out.display()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
        #[cfg(feature = "plant")]
        Some(Command::Bench(args)) if args.broker_only => {
            init_bench_logs(format);
            match bridge::bench::broker_only(&args) {
                Ok(c) => {
                    for r in &c.rates {
                        println!(
                            "{:.0} Hz, {} rounds, medians off / on (ratio): tick jitter p99 \
                             {:.0} / {:.0} us ({:.2}), tick to send p50 {:.0} / {:.0} us ({:.2})",
                            r.rate_hz,
                            r.rounds,
                            r.tick_jitter_p99_us.off,
                            r.tick_jitter_p99_us.on,
                            r.tick_jitter_p99_us.ratio,
                            r.tick_to_send_p50_us.off,
                            r.tick_to_send_p50_us.on,
                            r.tick_to_send_p50_us.ratio,
                        );
                    }
                    println!("-> {}", args.out.join("bench-broker.json").display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        #[cfg(feature = "plant")]
        Some(Command::Bench(args)) => {
            init_bench_logs(format);
            match bridge::bench::main(&args) {
                Ok(r) => {
                    println!(
                        "tick to send p99 {:.0} / {:.0} / {:.0} us at 50 / 100 / 200 Hz; ingest \
                         {:.0} frames/s lossless; {} boats at 50 Hz on one core; {:.3} MB per \
                         vehicle -> {}",
                        r.control
                            .first()
                            .map_or(f64::NAN, |c| c.tick_to_send_us.p99),
                        r.control.get(1).map_or(f64::NAN, |c| c.tick_to_send_us.p99),
                        r.control.get(2).map_or(f64::NAN, |c| c.tick_to_send_us.p99),
                        r.ingest_lossless_fps,
                        r.vehicles_at_50hz_on_one_core,
                        r.rss_mb_per_vehicle,
                        args.out.join("bench.json").display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        #[cfg(feature = "plant")]
        Some(Command::Scenarios(args)) => {
            init_scenario_logs(format);
            let start = std::time::Instant::now();
            match bridge::scenario::main(&args) {
                Ok(s) => {
                    // The files are written: a summary piped into `head` that closes its
                    // end early is no failure (println! would panic on the broken pipe).
                    use std::io::Write;
                    let mut out = std::io::stdout().lock();
                    let mut written = writeln!(
                        out,
                        "{} scenarios: {} flown, {} refused, {} failed in {:.1} s -> {}",
                        s.scenarios,
                        s.flown,
                        s.refused,
                        s.failed,
                        start.elapsed().as_secs_f64(),
                        args.out.display()
                    );
                    for t in &s.targets {
                        written = written
                            .and_then(|()| writeln!(out, "  {}/{} {}", t.met, t.of, t.target));
                    }
                    match written {
                        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                            eprintln!("error: the summary: {e}");
                            ExitCode::FAILURE
                        }
                        _ => ExitCode::SUCCESS,
                    }
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
        Some(Command::Serve(args)) => {
            let mut config = match Config::from_file(&args.config) {
                Ok(c) => c,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(EXIT_CONFIG);
                }
            };
            if let Some(b) = args.bind {
                config.api.bind = b;
            }
            if args.no_api {
                config.serve_api = false;
            }
            args.broker.apply(&mut config);
            if let Err(e) = config.validate() {
                eprintln!("error: {e}");
                return ExitCode::from(EXIT_CONFIG);
            }
            run_service(config, format)
        }
        #[cfg(feature = "plant")]
        None => {
            let mut config = Config::embedded();
            if let Some(b) = cli.bind {
                config.api.bind = b;
            }
            cli.broker.apply(&mut config);
            run_service(config, format)
        }
        #[cfg(not(feature = "plant"))]
        None => {
            eprintln!(
                "error: built without the built-in plant (feature `plant`): \
                 run `bridge serve --config FILE` with your vehicles"
            );
            ExitCode::from(2)
        }
    }
}
