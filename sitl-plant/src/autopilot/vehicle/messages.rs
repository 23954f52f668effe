//! Every message the vehicle reads other than commands: SET_MODE (answered with
//! COMMAND_ACK(DO_SET_MODE), like MAV_CMD_DO_SET_MODE), guided targets in GUIDED only
//! (SET_POSITION_TARGET_LOCAL_NED, SET_ATTITUDE_TARGET, decoded in `autopilot::setpoint`),
//! MANUAL_CONTROL (the `force` profile) in Rover MANUAL only, the parameter protocol
//! (PARAM_SET / PARAM_REQUEST_READ / PARAM_REQUEST_LIST, each answered by PARAM_VALUE) and
//! REQUEST_DATA_STREAM, and TIMESYNC requests (answered as ArduPilot's
//! `GCS_MAVLINK::handle_timesync` does: tc1 = the vehicle's time since boot in ns, the clock
//! of its `time_boot_ms`, taken on arrival; ts1 echoed; to the requester only, so the answer
//! goes back through the link's impairment). Messages for another system are ignored.
//!
//! A HEARTBEAT, an RC_CHANNELS_OVERRIDE or a MANUAL_CONTROL for this vehicle from system
//! MAV_GCS_SYSID tells the GCS failsafe that the ground station is there; nothing else does.
//! A Copter position target outside an enabled fence is dropped, the previous target kept
//! (`ModeGuided::set_destination` refuses it and the message handler ignores that).

// SET_MODE and REQUEST_DATA_STREAM are deprecated in MAVLink but ArduPilot and pymavlink
// still use them: the emulator must speak them.
#![allow(deprecated)]

use ardupilot::VehicleKind;
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, PARAM_VALUE_DATA, TIMESYNC_DATA,
};
use mavlink::MavHeader;

use super::{Autopilot, ROVER_MANUAL};
use crate::autopilot::command::{ack, Command};
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::modes::accepts_guided_targets;
use crate::autopilot::outbox::{say, Action, ClientId, Dest};
use crate::autopilot::setpoint::{copter, rover, Decoded, Setpoint};
use crate::autopilot::telemetry;

impl Autopilot {
    /// Handles one message from client `client` at simulated time `t`.
    pub fn handle(
        &mut self,
        t: f64,
        kin: &Kinematics,
        client: ClientId,
        header: &MavHeader,
        msg: &MavMessage,
        out: &mut Vec<Action>,
    ) {
        self.now = t;
        if let Some(target) = mavlink::Message::target_system_id(msg) {
            if target != 0 && target != self.sysid {
                return;
            }
        }
        let from_gcs = header.system_id == self.params.get("MAV_GCS_SYSID", 255.0) as u32;
        let seen = match msg {
            MavMessage::HEARTBEAT(_) | MavMessage::RC_CHANNELS_OVERRIDE(_) => from_gcs,
            MavMessage::MANUAL_CONTROL(mc) => from_gcs && mc.target == self.sysid,
            _ => false,
        };
        if seen {
            self.gcs_seen(t);
        }
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                self.command(t, kin, client, header, Command::from_long(c), out);
            }
            MavMessage::COMMAND_INT(c) => {
                self.command(t, kin, client, header, Command::from_int(c), out);
            }
            MavMessage::SET_MODE(m) => {
                let result = if m
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
                {
                    self.try_set_mode(m.custom_mode, kin, out)
                } else {
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "SET_MODE needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
                    );
                    MavResult::MAV_RESULT_FAILED
                };
                out.push(Action::Send {
                    dest: Dest::Client(client),
                    msg: ack(header, MavCmd::MAV_CMD_DO_SET_MODE, result),
                });
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)
                if accepts_guided_targets(self.kind, self.mode) =>
            {
                let Some(origin) = self.origin else { return };
                match self.kind {
                    VehicleKind::Rover => {
                        let speed_max = self.params.get("WP_SPEED", 3.0);
                        match rover::position_target(kin, &origin, sp, speed_max) {
                            Ok(Some(d)) => self.apply(t, kin, d),
                            Ok(None) => {}
                            Err(e) => say(out, MavSeverity::MAV_SEVERITY_WARNING, &e.to_string()),
                        }
                    }
                    VehicleKind::Copter => match copter::position_target(kin, &origin, sp) {
                        Some(Decoded {
                            setpoint: Setpoint::CopterPosition { p, .. },
                            ..
                        }) if !self.fence_allows(&p) => {}
                        Some(d) => self.apply(t, kin, d),
                        None => {}
                    },
                }
            }
            MavMessage::SET_ATTITUDE_TARGET(at) if accepts_guided_targets(self.kind, self.mode) => {
                let decoded = match self.kind {
                    VehicleKind::Rover => rover::attitude_target(&self.params, at),
                    VehicleKind::Copter => copter::attitude_target(&self.params, at),
                };
                if let Some(d) = decoded {
                    self.apply(t, kin, d);
                }
            }
            MavMessage::MANUAL_CONTROL(mc)
                if mc.target == self.sysid
                    && self.kind == VehicleKind::Rover
                    && self.mode == ROVER_MANUAL =>
            {
                let d = rover::manual_control(&self.tau_max, mc);
                self.apply(t, kin, d);
            }
            MavMessage::PARAM_SET(ps) => {
                let name = ps.param_id.to_str().unwrap_or("").to_owned();
                if let Some(index) = self.params.set(&name, ps.param_value) {
                    self.push_param(index, Dest::All, out);
                }
            }
            MavMessage::PARAM_REQUEST_READ(pr) => {
                let index = if pr.param_index >= 0 {
                    Some(pr.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    let name = pr.param_id.to_str().unwrap_or("");
                    self.params.find(name).map(|(i, _)| i)
                };
                if let Some(index) = index {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::PARAM_REQUEST_LIST(_) => {
                for index in 0..self.params.len() {
                    self.push_param(index, Dest::Client(client), out);
                }
            }
            MavMessage::REQUEST_DATA_STREAM(rs) => {
                let rate = f64::from(rs.req_message_rate);
                let interval = (rs.start_stop != 0 && rate > 0.0).then(|| 1.0 / rate);
                for &id in telemetry::stream_group(rs.req_stream_id as u8) {
                    self.streams.set(id, interval, t);
                }
            }
            // An answer (tc1 != 0) is for whoever asked; the autopilot asks nobody.
            MavMessage::TIMESYNC(ts) if ts.tc1 == 0 => {
                out.push(Action::Send {
                    dest: Dest::Client(client),
                    msg: MavMessage::TIMESYNC(TIMESYNC_DATA {
                        tc1: (t.max(0.0) * 1e9) as i64,
                        ts1: ts.ts1,
                        target_system: header.system_id.min(255) as u8,
                        target_component: header.component_id,
                    }),
                });
            }
            _ => {}
        }
    }

    fn push_param(&self, index: usize, dest: Dest, out: &mut Vec<Action>) {
        if let Some(p) = self.params.by_index(index) {
            out.push(Action::Send {
                dest,
                msg: MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                    param_value: p.value,
                    param_count: self.params.len() as u16,
                    param_index: index as u16,
                    param_id: p.name.into(),
                    param_type: p.kind,
                }),
            });
        }
    }
}
