//! The plant of the scaling runs, off the bridge's core: the `sitl-plant` binary as a
//! process of its own (restricted to the other CPUs before it starts) when it is found, else
//! the plant in this process on a runtime whose threads are restricted likewise.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use sitl_plant::autopilot::{spawn_plant, PlantConfig, PlantHandle};

use super::process::pin_current_thread;

/// How long the plant may take to listen.
const READY_WAIT: Duration = Duration::from_secs(30);

/// A running plant of boats.
pub enum BoatPlant {
    Process {
        child: Child,
        ports: Vec<u16>,
    },
    InProcess {
        runtime: tokio::runtime::Runtime,
        handle: PlantHandle,
    },
}

/// Why the plant did not start.
#[derive(Debug, thiserror::Error)]
pub enum PlantStartError {
    #[error("sitl-plant process: {0}")]
    Io(#[from] std::io::Error),
    #[error("sitl-plant did not print its ports within {0:?}")]
    NoPorts(Duration),
    #[error("built-in plant: {0}")]
    Plant(#[from] sitl_plant::autopilot::PlantError),
}

/// The configuration of `boats` boats (no copter), ready quickly, on ephemeral ports.
pub fn config(boats: usize) -> PlantConfig {
    PlantConfig {
        usvs: boats,
        uav: false,
        base_port: 0,
        ready_after_s: 0.3,
        gps_fix_after_s: 0.1,
        startup_mode_after_s: 0.1,
        ..Default::default()
    }
}

/// The `sitl-plant` binary beside this executable (target/<profile>/), or in its parent
/// (a test's target/<profile>/deps/).
pub fn find_exe() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [dir.to_path_buf(), dir.parent()?.to_path_buf()]
        .into_iter()
        .map(|d| d.join("sitl-plant"))
        .find(|p| p.is_file())
}

impl BoatPlant {
    /// Starts `boats` boats on `cpus`: the process `exe` when given, else in-process.
    pub fn start(
        boats: usize,
        cpus: &[usize],
        exe: Option<&Path>,
    ) -> Result<Self, PlantStartError> {
        let cfg = config(boats);
        match exe {
            Some(exe) => Self::process(exe, &cfg, cpus),
            None => Self::in_process(cfg, cpus),
        }
    }

    fn process(exe: &Path, cfg: &PlantConfig, cpus: &[usize]) -> Result<Self, PlantStartError> {
        let mut cmd = Command::new(exe);
        cmd.args([
            "--usvs",
            &cfg.usvs.to_string(),
            "--no-uav",
            "--base-port",
            "0",
        ])
        .args(["--ready-after", &cfg.ready_after_s.to_string()])
        .args(["--gps-fix-after", &cfg.gps_fix_after_s.to_string()])
        .args([
            "--startup-mode-after",
            &cfg.startup_mode_after_s.to_string(),
        ])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
        // Restricted to `cpus` before it starts (Linux: CPU affinity; elsewhere it runs
        // unpinned, `process.rs`).
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::process::CommandExt;
            let cpus = cpus.to_vec();
            // SAFETY: between fork and exec only sched_setaffinity runs (async-signal-safe, no
            // allocation: the set is built on the stack from the vector captured before).
            unsafe {
                cmd.pre_exec(move || pin_current_thread(&cpus));
            }
        }
        #[cfg(not(target_os = "linux"))]
        let _ = cpus;
        let mut child = cmd.spawn()?;
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            return Err(PlantStartError::NoPorts(READY_WAIT));
        };
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if let Some(rest) = line.strip_prefix("sitl-plant ready: ports ") {
                    let ports: Vec<u16> = rest
                        .split_whitespace()
                        .next()
                        .unwrap_or_default()
                        .split(',')
                        .filter_map(|p| p.parse().ok())
                        .collect();
                    let _ = tx.send(ports);
                }
            }
        });
        match rx.recv_timeout(READY_WAIT) {
            Ok(ports) => Ok(Self::Process { child, ports }),
            Err(_) => {
                let _ = child.kill();
                let _ = child.wait();
                Err(PlantStartError::NoPorts(READY_WAIT))
            }
        }
    }

    fn in_process(cfg: PlantConfig, cpus: &[usize]) -> Result<Self, PlantStartError> {
        let pin = cpus.to_vec();
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(pin.len().max(1))
            .enable_all()
            .on_thread_start(move || {
                // Best effort: unpinned, the plant only shares the bridge's core.
                let _ = pin_current_thread(&pin);
            })
            .build()?;
        let handle = runtime.block_on(spawn_plant(cfg))?;
        Ok(Self::InProcess { runtime, handle })
    }

    pub fn ports(&self) -> Vec<u16> {
        match self {
            Self::Process { ports, .. } => ports.clone(),
            Self::InProcess { handle, .. } => handle.tcp_ports().to_vec(),
        }
    }

    /// Whether the plant runs in this process (its memory then in this process's RSS).
    pub fn in_this_process(&self) -> bool {
        matches!(self, Self::InProcess { .. })
    }

    /// Stops the plant (the child we started, by its handle).
    pub fn stop(self) {
        match self {
            Self::Process { mut child, .. } => {
                let _ = child.kill();
                let _ = child.wait();
            }
            Self::InProcess { runtime, handle } => {
                runtime.block_on(handle.shutdown());
            }
        }
    }
}
