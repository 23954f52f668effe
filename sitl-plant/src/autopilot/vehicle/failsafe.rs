//! The GCS failsafe, as each firmware runs it.
//!
//! Both: only a HEARTBEAT, an RC_CHANNELS_OVERRIDE or a MANUAL_CONTROL (for this vehicle)
//! from system MAV_GCS_SYSID (255) counts as the ground station being there
//! (`GCS_MAVLINK::handle_heartbeat`, `sysid_mygcs_seen`); nothing is checked until the first
//! one, nor with FS_GCS_ENABLE 0 (the default). The mode is not restored when the ground
//! station comes back.
//!
//! * Copter (`Copter::failsafe_gcs_check`, 3 Hz; `failsafe_gcs_on_event`): longer than
//!   FS_GCS_TIMEOUT without the ground station sets the failsafe, armed or not, and
//!   HEARTBEAT reports MAV_STATE_CRITICAL while it is set; arming is refused with "Arm: GCS
//!   failsafe on". Disarmed, nothing else ("GCS Failsafe"). Armed: landed (or STABILIZE with
//!   the throttle at zero) disarms ("GCS Failsafe - Disarming"); landing with FS_OPTIONS
//!   bit 3 lands ("- Continuing Landing"); with bit 4 (the default 16) a mode the pilot flies
//!   (STABILIZE, ALT_HOLD, LOITER, BRAKE) carries on ("- Continuing Pilot Control"); else
//!   FS_GCS_ENABLE's action: 1 and 2 RTL (else LAND), 3 SmartRTL else RTL, 4 SmartRTL else
//!   LAND, 5 LAND, 6 AUTO_RTL else RTL, 7 BRAKE else LAND (any other value RTL), each LAND a
//!   land with a 4 s pause. The plant has no SmartRTL and no mission, so 3, 4 and 6 take
//!   their fallback with the firmware's words ("SmartRTL Unavailable, Trying RTL Mode",
//!   "SmartRTL Unavailable, Using Land Mode", "Trying RTL Mode"). Back within the time-out:
//!   "GCS Failsafe Cleared".
//! * Rover (`Rover::gcs_failsafe_check`, 10 Hz; `failsafe_trigger`): FS_GCS_TIMEOUT without
//!   the ground station raises the failsafe; FS_TIMEOUT (1.5 s) later, unless in RTL, or in
//!   HOLD without FS_OPTIONS bit 0, it triggers once, armed or not: FS_ACTION 0 nothing,
//!   1 RTL (else HOLD), 2 HOLD (the default), 3 SmartRTL else RTL else HOLD, 4 SmartRTL else
//!   HOLD, 5 disarm, 6 LOITER (else HOLD). The firmware's radio check runs the same trigger
//!   at the loop rate and gets there first, so with FS_THR_ENABLE on (the default) the text
//!   reads "Radio Failsafe" (as measured) and the action comes FS_TIMEOUT after the GCS
//!   check found the ground station gone, to the loop; else "GCS Failsafe", at a GCS check. While triggered HEARTBEAT
//!   reports MAV_STATE_CRITICAL; when the ground station is back, "GCS Failsafe Cleared".

use ardupilot::VehicleKind;
use mavlink::dialects::ardupilotmega::MavSeverity;

use super::{
    Autopilot, COPTER_BRAKE, COPTER_LAND, COPTER_RTL, COPTER_STABILIZE, ROVER_HOLD, ROVER_LOITER,
    ROVER_RTL,
};
use crate::autopilot::config::ThrottleStick;
use crate::autopilot::kinematics::Kinematics;
use crate::autopilot::outbox::{say, Action};

/// One vehicle's GCS failsafe state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GcsFailsafe {
    /// When the ground station was last seen (simulated s); `None`: never.
    last_seen: Option<f64>,
    /// Copter: the failsafe is set. Rover: the failsafe condition holds.
    on: bool,
    /// Rover: when the condition began (FS_TIMEOUT counts from it).
    since: f64,
    /// Rover: the action has run for this event.
    triggered: bool,
}

impl GcsFailsafe {
    /// Whether HEARTBEAT reports MAV_STATE_CRITICAL.
    pub fn critical(&self, kind: VehicleKind) -> bool {
        match kind {
            VehicleKind::Copter => self.on,
            VehicleKind::Rover => self.triggered,
        }
    }
}

impl Autopilot {
    /// The ground station (system MAV_GCS_SYSID) was heard from at `t`.
    pub(super) fn gcs_seen(&mut self, t: f64) {
        self.gcs.last_seen = Some(t);
    }

    /// Copter: the failsafe is set (arming is refused).
    pub(super) fn gcs_failsafe_on(&self) -> bool {
        self.kind == VehicleKind::Copter && self.gcs.on
    }

    /// The scheduled GCS failsafe check.
    pub(super) fn gcs_failsafe_check(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        if self.params.get("FS_GCS_ENABLE", 0.0) as i32 == 0 {
            return;
        }
        let Some(seen) = self.gcs.last_seen else {
            return;
        };
        let timeout = self.params.get("FS_GCS_TIMEOUT", 5.0).max(0.0);
        let age = t - seen;
        match self.kind {
            VehicleKind::Copter => {
                if age < timeout && self.gcs.on {
                    self.gcs.on = false;
                    say(
                        out,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "GCS Failsafe Cleared",
                    );
                } else if age > timeout && !self.gcs.on {
                    self.gcs.on = true;
                    self.copter_gcs_failsafe(kin, out);
                }
            }
            VehicleKind::Rover => self.rover_failsafe_trigger(t, Some(age >= timeout), kin, out),
        }
    }

    /// Rover's radio check, every loop while FS_THR_ENABLE is on: no RC loss in the plant,
    /// but it runs the same trigger, so it is the first to act once FS_TIMEOUT is up.
    pub(super) fn rover_radio_check(&mut self, t: f64, kin: &Kinematics, out: &mut Vec<Action>) {
        if self.kind == VehicleKind::Rover && self.params.get("FS_THR_ENABLE", 1.0) as i32 != 0 {
            self.rover_failsafe_trigger(t, None, kin, out);
        }
    }

    fn announce(out: &mut Vec<Action>, action: Option<&str>) {
        let text = match action {
            Some(a) => format!("GCS Failsafe - {a}"),
            None => "GCS Failsafe".to_owned(),
        };
        say(out, MavSeverity::MAV_SEVERITY_WARNING, &text);
    }

    /// `Copter::failsafe_gcs_on_event`.
    fn copter_gcs_failsafe(&mut self, kin: &Kinematics, out: &mut Vec<Action>) {
        let options = self.params.get("FS_OPTIONS", 16.0) as u32;
        let throttle_zero = self.throttle_stick == ThrottleStick::Low;
        let should_disarm = match self.mode {
            COPTER_STABILIZE => throttle_zero || self.landed(),
            _ => self.landed(),
        };
        // The modes a pilot flies (`!is_autopilot()`): the plant's STABILIZE, ALT_HOLD,
        // LOITER and BRAKE.
        let pilot_mode = !matches!(self.mode, super::COPTER_GUIDED | COPTER_RTL | COPTER_LAND);
        if !self.armed {
            Self::announce(out, None);
        } else if should_disarm {
            self.disarm();
            say(out, MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
            Self::announce(out, Some("Disarming"));
        } else if self.landing() && options & 8 != 0 {
            Self::announce(out, Some("Continuing Landing"));
            self.land_with_pause(kin, out);
        } else if options & 16 != 0 && pilot_mode {
            Self::announce(out, Some("Continuing Pilot Control"));
        } else {
            Self::announce(out, None);
            match self.params.get("FS_GCS_ENABLE", 0.0) as i32 {
                3 => {
                    self.warn(out, "SmartRTL Unavailable, Trying RTL Mode");
                    self.rtl_or_land(kin, out);
                }
                4 => {
                    self.warn(out, "SmartRTL Unavailable, Using Land Mode");
                    self.land_with_pause(kin, out);
                }
                5 => self.land_with_pause(kin, out),
                6 => {
                    self.warn(out, "Trying RTL Mode");
                    self.rtl_or_land(kin, out);
                }
                7 => {
                    if !self.set_mode_internal(COPTER_BRAKE, kin, out) {
                        self.warn(out, "Trying Land Mode");
                        self.land_with_pause(kin, out);
                    }
                }
                _ => self.rtl_or_land(kin, out),
            }
        }
    }

    fn warn(&self, out: &mut Vec<Action>, text: &str) {
        say(out, MavSeverity::MAV_SEVERITY_WARNING, text);
    }

    /// `set_mode_RTL_or_land_with_pause`.
    pub(super) fn rtl_or_land(&mut self, kin: &Kinematics, out: &mut Vec<Action>) {
        if !self.set_mode_internal(COPTER_RTL, kin, out) {
            self.land_with_pause(kin, out);
        }
    }

    /// `set_mode_land_with_pause`: LAND, holding the altitude for 4 s from entering LAND.
    pub(super) fn land_with_pause(&mut self, kin: &Kinematics, out: &mut Vec<Action>) {
        if self.set_mode_internal(COPTER_LAND, kin, out) {
            self.land_pause_until = Some(self.land_started + super::copter::LAND_PAUSE_S);
        }
    }

    /// `Rover::failsafe_trigger`: from the GCS check with its condition (`Some`), from the
    /// radio check without a change (`None`, the text then reads "Radio").
    fn rover_failsafe_trigger(
        &mut self,
        t: f64,
        gcs: Option<bool>,
        kin: &Kinematics,
        out: &mut Vec<Action>,
    ) {
        let on = gcs.unwrap_or(self.gcs.on);
        if on && !self.gcs.on {
            self.gcs.since = t;
        }
        if !on && self.gcs.on && self.gcs.triggered {
            say(out, MavSeverity::MAV_SEVERITY_INFO, "GCS Failsafe Cleared");
        }
        self.gcs.on = on;
        self.gcs.triggered &= on;
        let in_hold_ok = self.params.get("FS_OPTIONS", 0.0) as u32 & 1 != 0;
        let fs_timeout = self.params.get("FS_TIMEOUT", 1.5);
        if self.gcs.triggered
            || !self.gcs.on
            || t - self.gcs.since <= fs_timeout
            || self.mode == ROVER_RTL
            || (self.mode == ROVER_HOLD && !in_hold_ok)
        {
            return;
        }
        self.gcs.triggered = true;
        let source = if gcs.is_some() { "GCS" } else { "Radio" };
        self.warn(out, &format!("{source} Failsafe"));
        let hold = |ap: &mut Self, out: &mut Vec<Action>| {
            ap.set_mode_internal(ROVER_HOLD, kin, out);
        };
        match self.params.get("FS_ACTION", 2.0) as i32 {
            0 => {}
            // The plant has no SmartRTL: 3 falls through to RTL, 4 to HOLD.
            1 | 3 => {
                if !self.set_mode_internal(ROVER_RTL, kin, out) {
                    hold(self, out);
                }
            }
            5 => {
                if self.armed {
                    say(out, MavSeverity::MAV_SEVERITY_INFO, "Throttle disarmed");
                }
                self.disarm();
            }
            6 => {
                if !self.set_mode_internal(ROVER_LOITER, kin, out) {
                    hold(self, out);
                }
            }
            _ => hold(self, out),
        }
    }
}
