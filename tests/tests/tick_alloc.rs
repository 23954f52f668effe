//! The bridge's control tick allocates nothing once running: `ControlLoop::tick` (the
//! registry's samples carried forward to the tick, the formation step, the commands) for
//! the built-in plant's four boats and copter flying the full law (boats `force`, copter
//! `attitude`, so the forces in flight and the model's miss are in the prediction), the
//! samples fed through the registry as the links feed it, 100 Hz. The allocations made on this thread are counted
//! by `allocation_counter` (this test binary's global allocator) per tick, and per round of
//! ingested frames, after a warm-up in which the histories of the forces sent fill up.

use bridge::config::Config;
use bridge::control::{ControlLoop, Freshness, Tick};
use bridge::link::codec::Frame;
use bridge::mission::plan::fleet;
use bridge::model::VehicleKind;
use bridge::registry::Registry;
use bridge::service::plant_vehicles;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, ATTITUDE_DATA,
    GPS_GLOBAL_ORIGIN_DATA, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message};
use tokio::time::{Duration, Instant};

const PERIOD: Duration = Duration::from_millis(10);
/// Ticks before counting: the forces sent over the longest prediction (0.5 s) fill their
/// histories, which then keep their size.
const WARM_UP: u32 = 200;
const COUNTED: u32 = 1000;

fn frame(sysid: u8, seq: u8, msg: MavMessage) -> Frame {
    Frame {
        raw: Vec::new(),
        version: MavlinkVersion::V2,
        header: MavHeader {
            system_id: sysid.into(),
            component_id: 1,
            sequence: seq,
        },
        message_id: msg.message_id(),
        message: Some(msg),
    }
}

/// One round of what the vehicles stream: position and attitude, stamped `boot_ms`, each
/// vehicle a little off its start (so the laws have errors to act on).
fn samples(cfg: &Config, boot_ms: u32, seq: u8) -> Vec<Frame> {
    let mut out = Vec::new();
    for (i, v) in cfg.vehicles.iter().enumerate() {
        let k = i as f32;
        let z = match v.kind {
            VehicleKind::Usv => 0.0,
            VehicleKind::Uav => -5.0,
        };
        out.push(frame(
            v.sysid,
            seq,
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: boot_ms,
                x: 3.0 * k + 0.3,
                y: -2.0 * k - 0.2,
                z,
                vx: 0.1,
                vy: -0.05,
                vz: 0.0,
            }),
        ));
        out.push(frame(
            v.sysid,
            seq,
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: boot_ms,
                yaw: 0.1 * k,
                yawspeed: 0.01,
                ..Default::default()
            }),
        ));
    }
    out
}

/// Allocations on this thread while `f` runs.
fn allocations(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

#[test]
fn a_running_control_tick_allocates_nothing() {
    // The counter counts here (one allocation, one vector).
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 16]))), 1);
    let plant = tests::plant_config();
    let mut cfg = tests::bridge_config(&plant, None);
    // Endpoints only: nothing connects to them here.
    cfg.vehicles = plant_vehicles(&plant, &[5760, 5770, 5780, 5790, 5800]);
    cfg.fly_full_law();
    let (mut reg, roles): (Registry, _) = fleet(&cfg, &cfg.mission, &[]);
    let t0 = Instant::now();
    // Each vehicle's heartbeat (armed, in its guided mode) and EKF origin, as at the start.
    let home = plant.home;
    for v in &cfg.vehicles {
        let mavtype = match v.kind {
            VehicleKind::Usv => MavType::MAV_TYPE_SURFACE_BOAT,
            VehicleKind::Uav => MavType::MAV_TYPE_QUADROTOR,
        };
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 15,
            mavtype,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        let o = MavMessage::GPS_GLOBAL_ORIGIN(GPS_GLOBAL_ORIGIN_DATA {
            latitude: (home.lat_deg * 1e7).round() as i32,
            longitude: (home.lon_deg * 1e7).round() as i32,
            altitude: (home.alt_m * 1e3).round() as i32,
            ..Default::default()
        });
        reg.ingest(&frame(v.sysid, 0, hb), t0);
        reg.ingest(&frame(v.sysid, 1, o), t0);
    }
    for f in samples(&cfg, 0, 2) {
        reg.ingest(&f, t0);
    }
    let mut control = ControlLoop::new(&cfg, &cfg.mission, &cfg.formation, roles)
        .expect("the built-in mission's controller");
    control.enter_running(false, &reg);
    let mut out = Vec::with_capacity(cfg.vehicles.len());
    let fresh = Freshness::fresh();
    let (mut in_ticks, mut in_ingest, mut stepped) = (0u64, 0u64, 0u32);
    for k in 1..=WARM_UP + COUNTED {
        let now = t0 + PERIOD * k;
        let boot_ms = k * 10;
        let frames = samples(&cfg, boot_ms, (k % 256) as u8);
        let ingested = allocations(|| {
            for f in &frames {
                reg.ingest(f, now);
            }
        });
        out.clear();
        let mut tick = None;
        let ticked = allocations(|| {
            tick = Some(control.tick(now, boot_ms, &reg, &fresh, &mut out));
        });
        if k > WARM_UP {
            in_ticks += ticked;
            in_ingest += ingested;
            if matches!(tick, Some(Tick::Stepped)) && out.len() == cfg.vehicles.len() {
                stepped += 1;
            }
        }
    }
    println!(
        "{COUNTED} ticks of {} vehicles: {in_ticks} allocations in the ticks, {in_ingest} in \
         ingesting their {} frames",
        cfg.vehicles.len(),
        COUNTED as usize * 2 * cfg.vehicles.len()
    );
    // Every counted tick was a controller step that commanded all five vehicles.
    assert_eq!(cfg.vehicles.len(), 5);
    assert_eq!(
        stepped, COUNTED,
        "ticks that stepped and sent every command"
    );
    assert_eq!(in_ticks, 0, "allocations in {COUNTED} control ticks");
    assert_eq!(in_ingest, 0, "allocations in ingesting the samples");
}
