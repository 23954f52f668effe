//! A synchronous plant driven like a ground station would (no sockets): commands, targets
//! and parameters go straight to [`Plant::handle`], simulated time advances step by step,
//! and the ground station's HEARTBEAT (system 255) goes to every vehicle once a second
//! unless switched off. Every STATUSTEXT and HEARTBEAT is kept with its time, so a test can
//! look back at what happened when.

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavParamType, MavResult, MavState,
    MavType, PositionTargetTypemask, COMMAND_LONG_DATA, HEARTBEAT_DATA, PARAM_SET_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::MavHeader;
use sitl_plant::autopilot::plant::Outgoing;
use sitl_plant::autopilot::{Plant, PlantConfig, VehicleStatus};

/// A vehicle's message and when it came (simulated s).
#[derive(Debug, Clone)]
pub struct Seen {
    pub t: f64,
    pub vehicle: usize,
    pub msg: MavMessage,
}

pub struct Sim {
    pub plant: Plant,
    /// STATUSTEXTs and HEARTBEATs, in order.
    pub seen: Vec<Seen>,
    out: Vec<Outgoing>,
    /// Send the ground station's HEARTBEAT (system 255) once a second.
    pub heartbeats: bool,
    next_heartbeat: f64,
    /// When the last of those heartbeats went.
    pub last_heartbeat_at: f64,
    pub gcs: MavHeader,
}

/// A plant of `usvs` boats and the copter (if `uav`), ready at 0.5 s, booted at once.
pub fn config(usvs: usize, uav: bool) -> PlantConfig {
    PlantConfig {
        usvs,
        uav,
        base_port: 0,
        lockstep: true,
        ready_after_s: 0.5,
        gps_fix_after_s: 0.2,
        startup_mode_after_s: 0.0,
        ..PlantConfig::default()
    }
}

pub const ARM: [f32; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

impl Sim {
    pub fn new(cfg: PlantConfig) -> Sim {
        Sim {
            plant: Plant::new(&cfg).expect("plant"),
            seen: Vec::new(),
            out: Vec::new(),
            heartbeats: true,
            next_heartbeat: 0.0,
            last_heartbeat_at: 0.0,
            gcs: MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: 0,
            },
        }
    }

    pub fn t(&self) -> f64 {
        self.plant.time()
    }

    fn keep(&mut self) {
        let t = self.plant.time();
        for o in self.out.drain(..) {
            if matches!(o.msg, MavMessage::STATUSTEXT(_) | MavMessage::HEARTBEAT(_)) {
                self.seen.push(Seen {
                    t,
                    vehicle: o.vehicle,
                    msg: o.msg,
                });
            }
        }
    }

    /// `msg` to vehicle `v` from the ground station's header.
    pub fn send(&mut self, v: usize, msg: &MavMessage) {
        let header = self.gcs;
        self.send_as(v, &header, msg);
    }

    /// `msg` to vehicle `v` from `header`.
    pub fn send_as(&mut self, v: usize, header: &MavHeader, msg: &MavMessage) {
        self.plant.handle(v, 1, header, msg, &mut self.out);
        self.keep();
    }

    /// A GCS HEARTBEAT from `sysid` to vehicle `v`.
    pub fn heartbeat_from(&mut self, v: usize, sysid: u32) {
        let header = MavHeader {
            system_id: sysid,
            ..self.gcs
        };
        self.send_as(v, &header, &gcs_heartbeat());
    }

    /// COMMAND_LONG `cmd` to vehicle `v`: its result and the texts that came with it.
    pub fn command(&mut self, v: usize, cmd: MavCmd, p: [f32; 7]) -> (MavResult, Vec<String>) {
        let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: cmd,
            target_system: self.sysid(v),
            target_component: 1,
            confirmation: 0,
        });
        let from = self.seen.len();
        self.plant
            .handle(v, 1, &self.gcs.clone(), &msg, &mut self.out);
        let result = self
            .out
            .iter()
            .find_map(|o| match &o.msg {
                MavMessage::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
                _ => None,
            })
            .expect("COMMAND_ACK");
        self.keep();
        (result, self.texts_since(from, v))
    }

    /// A command that must be accepted.
    pub fn ok(&mut self, v: usize, cmd: MavCmd, p: [f32; 7]) {
        let (r, texts) = self.command(v, cmd, p);
        assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED, "{cmd:?}: {texts:?}");
    }

    pub fn set_mode(&mut self, v: usize, mode: u32) {
        self.ok(
            v,
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    pub fn arm(&mut self, v: usize) {
        self.ok(v, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
    }

    /// PARAM_SET `name` = `value` on vehicle `v`.
    pub fn param(&mut self, v: usize, name: &str, value: f32) {
        let msg = MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: self.sysid(v),
            target_component: 1,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        self.send(v, &msg);
    }

    pub fn sysid(&self, v: usize) -> u8 {
        self.plant.autopilot(v).expect("vehicle").sysid
    }

    /// A copter (vehicle `v`) armed in GUIDED and taken off to `alt` m, hovering.
    pub fn airborne(&mut self, v: usize, alt: f32) {
        self.run(1.0);
        self.set_mode(v, 4);
        self.arm(v);
        self.ok(
            v,
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, alt],
        );
        self.run(f64::from(alt) / 2.0 + 5.0);
        let s = self.status(v);
        assert!(
            (s.position.z - f64::from(alt)).abs() < 0.3 && s.velocity.norm() < 0.3,
            "hovering after takeoff: {:?}",
            s.position
        );
    }

    /// Advances `seconds` of simulated time.
    pub fn run(&mut self, seconds: f64) {
        let steps = (seconds / self.plant.dt()).round() as u64;
        for _ in 0..steps {
            self.step();
        }
    }

    /// Advances until `f` holds (true) or `max_s` passed (false).
    pub fn run_until(&mut self, max_s: f64, mut f: impl FnMut(&Sim) -> bool) -> bool {
        let end = self.t() + max_s;
        while self.t() < end {
            if f(self) {
                return true;
            }
            self.step();
        }
        f(self)
    }

    fn step(&mut self) {
        let t = self.plant.time();
        if self.heartbeats && t + 1e-9 >= self.next_heartbeat {
            self.next_heartbeat = t + 1.0;
            self.last_heartbeat_at = t;
            for v in 0..self.plant.vehicle_count() {
                self.heartbeat_from(v, 255);
            }
        }
        self.plant.step(&mut self.out, &|_| true);
        self.keep();
    }

    pub fn status(&self, v: usize) -> VehicleStatus {
        self.plant.status(v).expect("status")
    }

    /// The texts of vehicle `v` since entry `from` of [`Sim::seen`].
    pub fn texts_since(&self, from: usize, v: usize) -> Vec<String> {
        self.seen[from..]
            .iter()
            .filter(|s| s.vehicle == v)
            .filter_map(|s| match &s.msg {
                MavMessage::STATUSTEXT(x) => Some(x.text.to_str().unwrap_or("").to_owned()),
                _ => None,
            })
            .collect()
    }

    /// When vehicle `v` first said `text` (at or after time `after`).
    pub fn said(&self, v: usize, text: &str, after: f64) -> Option<f64> {
        self.seen.iter().find_map(|s| match &s.msg {
            MavMessage::STATUSTEXT(x)
                if s.vehicle == v && s.t >= after && x.text.to_str().unwrap_or("") == text =>
            {
                Some(s.t)
            }
            _ => None,
        })
    }

    /// How often vehicle `v` said `text`.
    pub fn count(&self, v: usize, text: &str) -> usize {
        self.seen
            .iter()
            .filter(|s| {
                s.vehicle == v
                    && matches!(&s.msg, MavMessage::STATUSTEXT(x)
                        if x.text.to_str().unwrap_or("") == text)
            })
            .count()
    }

    /// The latest HEARTBEAT of vehicle `v`.
    pub fn last_heartbeat(&self, v: usize) -> HEARTBEAT_DATA {
        self.seen
            .iter()
            .rev()
            .find_map(|s| match &s.msg {
                MavMessage::HEARTBEAT(h) if s.vehicle == v => Some(h.clone()),
                _ => None,
            })
            .expect("a heartbeat")
    }

    /// Whether vehicle `v` reported MAV_STATE_CRITICAL between `from` and `to`.
    pub fn critical_between(&self, v: usize, from: f64, to: f64) -> bool {
        self.seen.iter().any(|s| {
            s.vehicle == v
                && s.t >= from
                && s.t <= to
                && matches!(&s.msg, MavMessage::HEARTBEAT(h)
                    if h.system_status == MavState::MAV_STATE_CRITICAL)
        })
    }
}

/// A ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED) to `target` with type mask `mask`.
pub fn local_ned(target: u8, mask: u16, pos: [f32; 3], vel: [f32; 3]) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        x: pos[0],
        y: pos[1],
        z: pos[2],
        vx: vel[0],
        vy: vel[1],
        vz: vel[2],
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: target,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// Position only (velocity, acceleration, yaw and yaw rate ignored).
pub const POSITION: u16 = 0x0DF8;
/// Velocity only.
pub const VELOCITY: u16 = 0x0DC7;
