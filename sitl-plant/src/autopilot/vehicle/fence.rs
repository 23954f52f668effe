//! The fence on each vehicle: the checks (`autopilot::fence`, the library) on the firmware's
//! schedule, and what each vehicle does about a new breach while armed.
//!
//! * Copter (`Copter::fence_checks_async` 25 Hz, `Copter::fence_check`): the checks run
//!   armed or not (the floor is off while landing, landed or disarmed), so a breach found
//!   disarmed refuses arming. A new breach, armed: "<fences> breached" (NOTICE, not when
//!   landed); unless FENCE_ACTION is 0 (report only): landed, or STABILIZE with the throttle
//!   at zero (not for the altitude ceiling), disarms; more than 100 m outside, LAND;
//!   otherwise 1 RTL (else LAND), 2 LAND, 3 SmartRTL else RTL else LAND, 4 BRAKE else LAND,
//!   5 SmartRTL else LAND (the plant has no SmartRTL). Back inside, in the air: "Fence breach
//!   cleared".
//! * Rover (`Rover::fence_checks_async` 10 Hz, `Rover::fence_check`): no text; a new breach,
//!   armed, unless FENCE_ACTION is 0: within 100 m 1 RTL (else HOLD), 2 HOLD, 3 SmartRTL
//!   else RTL else HOLD, 4 SmartRTL else HOLD, 5 disarm, 6 LOITER else HOLD; further out,
//!   HOLD. Rover FENCE_TYPE knows the circle and polygons only.
//! * Both send FENCE_STATUS when a breach begins, and stream it (EXTENDED_STATUS) while a
//!   fence is enabled.
//!
//! Home is the circle's centre: the copter's is set when it arms, the boat's follows it
//! while disarmed.

use ardupilot::VehicleKind;
use mavlink::dialects::ardupilotmega::{MavSeverity, FENCE_STATUS_DATA};
use mavlink::MessageData;

use super::{
    Autopilot, COPTER_BRAKE, COPTER_LAND, COPTER_RTL, COPTER_STABILIZE, ROVER_HOLD, ROVER_LOITER,
    ROVER_RTL,
};
use crate::autopilot::config::ThrottleStick;
use crate::autopilot::fence::{self, FenceParams, FenceReport, GIVE_UP_DISTANCE_M};
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::outbox::{say, Action, Dest};

impl Autopilot {
    /// The fence parameters as this vehicle reads them.
    pub(super) fn fence_params(&self) -> FenceParams {
        let types = self.params.get("FENCE_TYPE", 0.0) as u8;
        FenceParams {
            enable: self.params.get("FENCE_ENABLE", 0.0) as i32 != 0,
            types: match self.kind {
                VehicleKind::Rover => types & (fence::CIRCLE | fence::POLYGON),
                VehicleKind::Copter => types,
            },
            radius_m: self.params.get("FENCE_RADIUS", 300.0),
            margin_m: self.params.get("FENCE_MARGIN", 2.0),
            alt_max_m: self.params.get("FENCE_ALT_MAX", 100.0),
            alt_min_m: self.params.get("FENCE_ALT_MIN", -10.0),
            action: self.params.get("FENCE_ACTION", 1.0) as u8,
        }
    }

    /// FENCE_STATUS's content, while a fence is enabled.
    pub fn fence_report(&self) -> Option<FenceReport> {
        self.fence
            .active(&self.fence_params())
            .then(|| self.fence.report())
    }

    /// Why the fence refuses arming.
    pub(super) fn fence_pre_arm_failure(&self) -> Option<String> {
        self.fence
            .pre_arm_failure(&self.fence_params(), self.home.is_some() && self.ready)
    }

    /// Whether a guided destination `p` (world axes) is inside the enabled fences.
    pub(super) fn fence_allows(&self, p: &nalgebra::Vector3<f64>) -> bool {
        match self.home {
            Some(home) => self
                .fence
                .destination_allowed(&self.fence_params(), p - home),
            None => true,
        }
    }

    /// The scheduled fence check and the response to a new breach.
    pub(super) fn fence_tick(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        let p = self.fence_params();
        let rel = self.home.filter(|_| self.ready).map(|h| kin.p - h);
        let copter = self.kind == VehicleKind::Copter;
        let floor_off = copter && (self.landing() || self.landed() || !self.armed);
        let before = self.fence.breaches();
        let (new, fresh) = self.fence.check(t, &p, rel, floor_off);
        if fresh {
            out.push(Action::Telemetry {
                dest: Dest::All,
                id: FENCE_STATUS_DATA::ID,
            });
        }
        if copter && new == 0 && before != 0 && self.fence.breaches() == 0 && !self.landed() {
            say(
                out,
                MavSeverity::MAV_SEVERITY_NOTICE,
                "Fence breach cleared",
            );
        }
        if !self.armed || new == 0 {
            return;
        }
        match self.kind {
            VehicleKind::Copter => self.copter_breach(&p, new, kin, out),
            VehicleKind::Rover => self.rover_breach(&p, new, kin, out),
        }
    }

    /// `Copter::fence_check` for new breaches `new`.
    fn copter_breach(&mut self, p: &FenceParams, new: u8, kin: &Kinematics, out: &mut Vec<Action>) {
        let landed = self.landed();
        if !landed {
            let text = format!("{} breached", fence::names(new));
            say(out, MavSeverity::MAV_SEVERITY_NOTICE, &text);
        }
        if p.action == 0 {
            return;
        }
        let throttle_zero = self.throttle_stick == ThrottleStick::Low;
        let ceiling = self.fence.breaches() & fence::ALT_MAX != 0;
        if landed || (self.mode == COPTER_STABILIZE && throttle_zero && !ceiling) {
            self.disarm();
            say(out, MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
            return;
        }
        if self.fence.breach_distance(p, new) > GIVE_UP_DISTANCE_M {
            self.set_mode_internal(COPTER_LAND, kin, out);
            return;
        }
        let first = match p.action {
            2 => COPTER_LAND,
            4 => COPTER_BRAKE,
            5 => COPTER_LAND,
            // 1 and anything else, and 3 (SmartRTL, which the plant has not): RTL.
            _ => COPTER_RTL,
        };
        if !self.set_mode_internal(first, kin, out) {
            self.set_mode_internal(COPTER_LAND, kin, out);
        }
    }

    /// `Rover::fence_check` for new breaches `new`.
    fn rover_breach(&mut self, p: &FenceParams, new: u8, kin: &Kinematics, out: &mut Vec<Action>) {
        if p.action == 0 {
            return;
        }
        if self.fence.breach_distance(p, new) > GIVE_UP_DISTANCE_M {
            self.set_mode_internal(ROVER_HOLD, kin, out);
            return;
        }
        let first = match p.action {
            // 1 and 3 (SmartRTL, which the plant has not): RTL.
            1 | 3 => Some(ROVER_RTL),
            6 => Some(ROVER_LOITER),
            5 => {
                say(out, MavSeverity::MAV_SEVERITY_INFO, "Throttle disarmed");
                self.disarm();
                return;
            }
            _ => None,
        };
        if !first.is_some_and(|m| self.set_mode_internal(m, kin, out)) {
            self.set_mode_internal(ROVER_HOLD, kin, out);
        }
    }
}
