//! `sitl-plant`: simulated boats and a copter that look like ArduPilot SITL instances on the
//! wire (instance i: system id i + 1, TCP 5760 + 10 i; boats first, the copter last).
//!
//! ```text
//! cargo run --release -p sitl-plant -- [--config FILE] [--usvs N] [--uav|--no-uav]
//!     [--speedup X] [--seed S] [--base-port P] [--bind ADDR] [--udp-out HOST:PORT]
//!     [--ready-after S] [--physics-hz HZ] [--local-origin ekf|world]
//!     [--lockstep] [--control-port P] [--wait-for-client] [--gps-fix-after S]
//!     [--startup-mode-after S] [--rover-sched-loop-rate HZ] [--copter-disarm-delay S]
//!     [--copter-throttle-stick low|mid] [--environment calm|rig]
//!     [--signing-key-file INSTANCE=FILE]...
//! ```
//!
//! Command-line options override the configuration file. Prints one line
//! `sitl-plant ready: ports P0,P1,... [control PC]` when listening; runs until Ctrl-C /
//! SIGTERM. `--lockstep` makes simulated time advance only through the control socket.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use ardupilot::signing::SigningKey;
use clap::Parser;
use sitl_plant::autopilot::{
    spawn_plant, InstanceSigning, LocalOrigin, PlantConfig, ThrottleStick,
};

#[derive(Debug, Parser)]
#[command(name = "sitl-plant", version, about)]
struct Args {
    /// TOML configuration file (every field optional; see `PlantConfig`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Number of boats (default 4, the paper's initial poses).
    #[arg(long)]
    usvs: Option<usize>,
    /// Simulate the copter (default).
    #[arg(long, overrides_with = "no_uav")]
    uav: bool,
    /// No copter.
    #[arg(long)]
    no_uav: bool,
    /// Real-time factor (default 1).
    #[arg(long)]
    speedup: Option<f64>,
    /// Seed of everything random.
    #[arg(long)]
    seed: Option<u64>,
    /// TCP port of instance 0; instance i listens on BASE + 10 i (0: ephemeral ports).
    #[arg(long)]
    base_port: Option<u16>,
    /// Address to bind the TCP servers (default 127.0.0.1).
    #[arg(long)]
    bind: Option<IpAddr>,
    /// UDP output: instance i sends to HOST:PORT + 10 i.
    #[arg(long)]
    udp_out: Option<SocketAddr>,
    /// Simulated seconds before the position estimate is ready (arming refused until then).
    #[arg(long)]
    ready_after: Option<f64>,
    /// Lock-step: simulated time advances only on `{"cmd":"advance","steps":N}` at the
    /// control socket (use with --control-port).
    #[arg(long)]
    lockstep: bool,
    /// JSON-lines control socket port on the bind address (status, advance, faults,
    /// disturbances at run time; 0 = ephemeral, printed at start).
    #[arg(long)]
    control_port: Option<u16>,
    /// Like ArduPilot SITL: simulated time stands still until the first client connects.
    #[arg(long)]
    wait_for_client: bool,
    /// Physics rate (Hz, default 200).
    #[arg(long)]
    physics_hz: Option<f64>,
    /// Origin of LOCAL_POSITION_NED: `ekf` (each vehicle's position when ready, like
    /// ArduPilot) or `world` (the shared home point).
    #[arg(long, value_parser = parse_origin)]
    local_origin: Option<LocalOrigin>,
    /// Simulated seconds before the first GPS fix (positions are zeros until then).
    #[arg(long)]
    gps_fix_after: Option<f64>,
    /// Simulated seconds before the start-up mode is applied (undoing earlier mode changes).
    #[arg(long)]
    startup_mode_after: Option<f64>,
    /// The boats' SCHED_LOOP_RATE (Hz; the firmware's is 50, the default here 200).
    #[arg(long)]
    rover_sched_loop_rate: Option<u16>,
    /// The copter's DISARM_DELAY (s; 0 never).
    #[arg(long)]
    copter_disarm_delay: Option<f64>,
    /// The copter's RC throttle stick: `low` (no transmitter, like SITL: LOITER and ALT_HOLD
    /// descend) or `mid` (a pilot holding mid-stick: they hold their altitude).
    #[arg(long, value_parser = parse_stick)]
    copter_throttle_stick: Option<ThrottleStick>,
    /// The sea: `calm` (the configured environment) or `rig` (waves that roll and pitch the
    /// boats, wave drift, hulls with little sideways drag, like a real ArduPilot SITL rig).
    #[arg(long, value_parser = parse_sea)]
    environment: Option<Sea>,
    /// MAVLink 2 signing of instance INSTANCE with the key in FILE (64 hex digits; a file,
    /// so that the key is not on the command line): it signs what it sends and reads only
    /// frames signed with it. Repeat for more instances.
    #[arg(long, value_parser = parse_signing)]
    signing_key_file: Vec<InstanceSigning>,
}

fn parse_signing(s: &str) -> Result<InstanceSigning, String> {
    let (instance, path) = s
        .split_once('=')
        .ok_or_else(|| format!("expected INSTANCE=FILE, got {s}"))?;
    let instance = instance
        .parse()
        .map_err(|e| format!("instance {instance}: {e}"))?;
    let key = SigningKey::from_file(std::path::Path::new(path)).map_err(|e| e.to_string())?;
    Ok(InstanceSigning { instance, key })
}

/// The `--environment` choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Sea {
    Calm,
    Rig,
}

fn parse_sea(s: &str) -> Result<Sea, String> {
    match s {
        "calm" => Ok(Sea::Calm),
        "rig" => Ok(Sea::Rig),
        other => Err(format!("expected calm or rig, got {other}")),
    }
}

fn parse_stick(s: &str) -> Result<ThrottleStick, String> {
    match s {
        "low" => Ok(ThrottleStick::Low),
        "mid" => Ok(ThrottleStick::Mid),
        other => Err(format!("expected low or mid, got {other}")),
    }
}

fn parse_origin(s: &str) -> Result<LocalOrigin, String> {
    match s {
        "ekf" => Ok(LocalOrigin::Ekf),
        "world" => Ok(LocalOrigin::World),
        other => Err(format!("expected ekf or world, got {other}")),
    }
}

fn config(args: &Args) -> Result<PlantConfig, Box<dyn std::error::Error>> {
    let mut cfg = match &args.config {
        Some(path) => PlantConfig::from_file(path)?,
        None => PlantConfig::default(),
    };
    if let Some(n) = args.usvs {
        cfg.usvs = n;
    }
    if args.no_uav {
        cfg.uav = false;
    } else if args.uav {
        cfg.uav = true;
    }
    if let Some(x) = args.speedup {
        cfg.speedup = x;
    }
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(p) = args.base_port {
        cfg.base_port = p;
    }
    if let Some(b) = args.bind {
        cfg.bind = b;
    }
    if let Some(u) = args.udp_out {
        cfg.udp_out = Some(u);
    }
    if let Some(r) = args.ready_after {
        cfg.ready_after_s = r;
    }
    if let Some(h) = args.physics_hz {
        cfg.physics_hz = h;
    }
    if args.wait_for_client {
        cfg.wait_for_client = true;
    }
    if args.lockstep {
        cfg.lockstep = true;
    }
    if let Some(p) = args.control_port {
        cfg.control_port = Some(p);
    }
    if let Some(o) = args.local_origin {
        cfg.local_origin = o;
    }
    if let Some(s) = args.gps_fix_after {
        cfg.gps_fix_after_s = s;
    }
    if let Some(s) = args.startup_mode_after {
        cfg.startup_mode_after_s = s;
    }
    if let Some(r) = args.rover_sched_loop_rate {
        cfg.rover_sched_loop_rate = r;
    }
    if let Some(d) = args.copter_disarm_delay {
        cfg.copter_disarm_delay_s = d;
    }
    if let Some(s) = args.copter_throttle_stick {
        cfg.copter_throttle_stick = s;
    }
    if args.environment == Some(Sea::Rig) {
        cfg = cfg.with_rig_sea();
    }
    for s in &args.signing_key_file {
        cfg.signing.retain(|t| t.instance != s.instance);
        cfg.signing.push(s.clone());
    }
    cfg.validate()?;
    Ok(cfg)
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .init();
    let args = Args::parse();
    let cfg = config(&args)?;
    let plant = spawn_plant(cfg.clone()).await?;
    for (i, port) in plant.tcp_ports().iter().enumerate() {
        let kind = if i < cfg.usvs { "boat" } else { "copter" };
        tracing::info!(
            instance = i,
            sysid = usize::from(cfg.sysid_base) + i,
            kind,
            "listening on tcp:{}:{port}",
            cfg.bind
        );
    }
    // One machine-readable line for scripts that start the plant.
    println!(
        "sitl-plant ready: ports {}{}",
        plant
            .tcp_ports()
            .iter()
            .map(u16::to_string)
            .collect::<Vec<_>>()
            .join(","),
        plant
            .control_addr()
            .map_or(String::new(), |a| format!(" control {}", a.port()))
    );
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term.recv() => {}
    }
    plant.shutdown().await;
    Ok(())
}
