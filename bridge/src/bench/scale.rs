//! Boats at 50 Hz with the bridge on one core: for growing fleets, the plant off the core
//! ([`super::plant`]) and the whole service (links, mission task) on a current-thread
//! runtime whose one thread is restricted to one CPU; per fleet the tick misses, tick to
//! send, and this process's resident memory while it runs.

use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;

use super::observe;
use super::plant::{self, BoatPlant};
use super::process::{allowed_cpus, pin_current_thread, rss_mb};
use super::session::Session;
use super::stats::{slope, spread, Spread};
use crate::config::{Config, VehicleConfig};
use crate::geo::Geo;

/// The control rate of the scaling runs (Hz).
pub const RATE_HZ: f64 = 50.0;
/// A fleet holds when fewer ticks than this miss ...
pub const MISS_LIMIT: f64 = 0.01;
/// ... and tick to send p99 stays under one period.
const PERIOD_US: u64 = (1e6 / RATE_HZ) as u64;
/// Boats of a formation row (offsets 3 m apart).
const ROW: usize = 20;
const SPACING_M: f64 = 3.0;

/// One fleet.
#[derive(Debug, Clone, Serialize)]
pub struct Fleet {
    pub vehicles: usize,
    pub ticks: u64,
    pub misses: u64,
    pub miss_fraction: f64,
    pub tick_to_send_us: Option<Spread>,
    /// This process's VmRSS while the fleet runs (MB).
    pub rss_mb: Option<f64>,
    pub holds: bool,
    /// Why the fleet was not measured, if it was not.
    pub error: Option<String>,
}

/// The scaling figures.
#[derive(Debug, Clone, Serialize)]
pub struct Scale {
    pub fleets: Vec<Fleet>,
    /// The largest fleet that held (0: none).
    pub vehicles_at_50hz_on_one_core: usize,
    /// The slope of VmRSS over the fleet size (MB per vehicle).
    pub rss_mb_per_vehicle: Option<f64>,
    pub bridge_cpu: Option<usize>,
    pub plant_cpus: Vec<usize>,
    /// `process <path>` or `in-process` (then its memory is in the RSS).
    pub plant: String,
}

/// The formation of `boats`: rows of [`ROW`] behind the leader.
fn offsets(boats: usize) -> Vec<[f64; 2]> {
    (0..boats)
        .map(|i| {
            let (row, col) = ((i / ROW) as f64, (i % ROW) as f64);
            let centre = (ROW.min(boats) as f64 - 1.0) / 2.0;
            [-SPACING_M * row, SPACING_M * (col - centre)]
        })
        .collect()
}

fn bridge_config(ports: &[u16]) -> Config {
    let pc = plant::config(ports.len());
    let home = pc.home;
    let mut cfg = Config {
        serve_api: false,
        origin: Some(Geo {
            lat_deg: home.lat_deg,
            lon_deg: home.lon_deg,
            alt_m: home.alt_m,
        }),
        ..Config::default()
    };
    cfg.vehicles = crate::service::plant_vehicles(&pc, ports);
    cfg.vehicles
        .retain(|v: &VehicleConfig| v.kind == crate::model::VehicleKind::Usv);
    cfg.formation.usv_offsets = offsets(cfg.vehicles.len());
    cfg.mission.control_rate_hz = RATE_HZ;
    cfg
}

/// Runs one fleet on `ports` with the service on `cpu` for `span`.
fn run_fleet(ports: Vec<u16>, cpu: Option<usize>, span: Duration) -> Result<Fleet, String> {
    let vehicles = ports.len();
    let worker = std::thread::spawn(move || -> Result<Fleet, String> {
        if let Some(c) = cpu {
            pin_current_thread(&[c]).map_err(|e| format!("affinity: {e}"))?;
        }
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| e.to_string())?;
        rt.block_on(async move {
            let mut session = Session::start(bridge_config(&ports), None)
                .await
                .map_err(|e| e.to_string())?;
            let obs = session.observe(span).await;
            let rss = rss_mb();
            session.running.shutdown().await;
            let s = observe::ticks(&obs, PERIOD_US);
            let miss_fraction = s.miss_fraction();
            let tts = spread(s.tick_to_send_us.clone());
            let holds = s.ticks > 0
                && miss_fraction < MISS_LIMIT
                && tts.is_some_and(|t| t.p99 < PERIOD_US as f64);
            Ok(Fleet {
                vehicles,
                ticks: s.ticks,
                misses: s.misses,
                miss_fraction,
                tick_to_send_us: tts,
                rss_mb: rss,
                holds,
                error: None,
            })
        })
    });
    worker
        .join()
        .map_err(|_| "the service thread panicked".to_string())?
}

/// Fleets of `counts` boats in turn, until one does not hold (two at least).
pub fn measure(counts: &[usize], span: Duration, exe: Option<PathBuf>) -> Scale {
    let cpus = allowed_cpus();
    // The bridge on the last CPU, the plant on the others (all of them on a single CPU).
    let bridge_cpu = cpus.last().copied();
    let mut plant_cpus: Vec<usize> = cpus
        .iter()
        .copied()
        .filter(|c| Some(*c) != bridge_cpu)
        .collect();
    if plant_cpus.is_empty() {
        plant_cpus = cpus.clone();
    }
    let mut scale = Scale {
        fleets: Vec::new(),
        vehicles_at_50hz_on_one_core: 0,
        rss_mb_per_vehicle: None,
        bridge_cpu,
        plant_cpus: plant_cpus.clone(),
        plant: exe
            .as_ref()
            .map_or("in-process".into(), |e| format!("process {}", e.display())),
    };
    let failed = |vehicles: usize, error: String| Fleet {
        vehicles,
        ticks: 0,
        misses: 0,
        miss_fraction: 1.0,
        tick_to_send_us: None,
        rss_mb: None,
        holds: false,
        error: Some(error),
    };
    for &n in counts {
        let fleet = match BoatPlant::start(n, &plant_cpus, exe.as_deref()) {
            Ok(p) => {
                if p.in_this_process() {
                    scale.plant = "in-process".into();
                }
                let f = run_fleet(p.ports(), bridge_cpu, span).unwrap_or_else(|e| failed(n, e));
                p.stop();
                f
            }
            Err(e) => failed(n, e.to_string()),
        };
        let holds = fleet.holds;
        if holds {
            scale.vehicles_at_50hz_on_one_core = n;
        }
        scale.fleets.push(fleet);
        // Two fleets at least, for the memory slope.
        if !holds && scale.fleets.len() >= 2 {
            break;
        }
    }
    let points: Vec<(f64, f64)> = scale
        .fleets
        .iter()
        .filter_map(|f| Some((f.vehicles as f64, f.rss_mb?)))
        .collect();
    scale.rss_mb_per_vehicle = slope(&points);
    scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formation_rows_keep_their_spacing() {
        let o = offsets(45);
        assert_eq!(o.len(), 45);
        assert_eq!(o[0], [0.0, -28.5]);
        assert_eq!(o[20], [-3.0, -28.5]);
        let two = offsets(2);
        assert_eq!(two, vec![[0.0, -1.5], [0.0, 1.5]]);
    }
}
