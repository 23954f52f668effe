//! The configuration's checks: what the service needs before it starts ([`Config::validate`]),
//! and the loading of a configuration, which parses it and then checks it
//! ([`Config::from_toml`], [`Config::from_file`]). The mission and formation of a file are
//! checked by the same rules as a client's ([`super::mission`], [`super::formation`]); every
//! error names its field as a path into the file (`vehicles[1].sysid`, `mission.reference.radius`).
//!
//! The configuration's types are data (`crate::config`); what makes one that can run is here.

use crate::config::{Config, ConfigError};
use crate::model::VehicleKind;

impl Config {
    /// Parses TOML text (`path` names it in errors).
    pub fn from_toml(text: &str, path: &str) -> Result<Self, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Checks what the service needs before it starts.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.vehicles.is_empty() && !self.has_plant() {
            return Err(ConfigError::invalid(
                "vehicles",
                "no vehicles and no built-in plant",
            ));
        }
        let mut ids = std::collections::HashSet::new();
        for (i, v) in self.vehicles.iter().enumerate() {
            if v.sysid == 0 || v.sysid == self.gcs.sysid {
                return Err(ConfigError::invalid(
                    &format!("vehicles[{i}].sysid"),
                    "must be 1..=254 and differ from gcs.sysid",
                ));
            }
            if !ids.insert(v.sysid) {
                return Err(ConfigError::invalid(
                    &format!("vehicles[{i}].sysid"),
                    "duplicate system id",
                ));
            }
            // Vehicles on one endpoint share its link, so its signing.
            let signing = (v.signing(i)?, v.signing_link_id);
            for (j, w) in self.vehicles[..i].iter().enumerate() {
                if w.endpoint == v.endpoint && (w.signing(j)?, w.signing_link_id) != signing {
                    return Err(ConfigError::invalid(
                        &format!("vehicles[{i}].signing_key"),
                        format!("vehicle {} is on the same endpoint with other signing (key or link id)", w.sysid),
                    ));
                }
            }
        }
        let usvs = self
            .vehicles
            .iter()
            .filter(|v| v.kind == VehicleKind::Usv)
            .count();
        let uavs = self
            .vehicles
            .iter()
            .filter(|v| v.kind == VehicleKind::Uav)
            .count();
        if !self.vehicles.is_empty() {
            if usvs == 0 {
                return Err(ConfigError::invalid(
                    "vehicles",
                    "at least one USV (the leader) is needed",
                ));
            }
            if uavs > 1 {
                return Err(ConfigError::invalid("vehicles", "at most one UAV"));
            }
            if self.formation.usv_offsets.len() != usvs {
                return Err(ConfigError::invalid(
                    "formation.usv_offsets",
                    format!(
                        "{} offsets for {usvs} USVs",
                        self.formation.usv_offsets.len()
                    ),
                ));
            }
        }
        let limits = &self.api.limits;
        super::mission(&self.mission, limits)
            .map_err(|e| ConfigError::invalid(&format!("mission.{}", e.field), e.message))?;
        // The offsets' count against the vehicles is checked above.
        let usvs = self.formation.usv_offsets.len();
        super::formation(&self.formation, usvs, limits)
            .map_err(|e| ConfigError::invalid(&format!("formation.{}", e.field), e.message))?;
        let pos = |x: f64| x.is_finite() && x > 0.0;
        if !pos(self.failsafe.stale_s) {
            return Err(ConfigError::invalid("failsafe.stale_s", "must be > 0"));
        }
        if !(pos(self.failsafe.fresh_s) && self.failsafe.fresh_s < self.failsafe.stale_s) {
            return Err(ConfigError::invalid(
                "failsafe.fresh_s",
                "must be > 0 and below failsafe.stale_s",
            ));
        }
        if !pos(self.time_scale) {
            return Err(ConfigError::invalid("time_scale", "must be > 0"));
        }
        let f = &self.failsafe;
        for (name, v) in [
            ("failsafe.usv_max_error_m", f.usv_max_error_m),
            ("failsafe.uav_max_error_m", f.uav_max_error_m),
            ("failsafe.reanchor_window_s", f.reanchor_window_s),
            ("failsafe.usv_max_speed_m_s", f.usv_max_speed_m_s),
            ("failsafe.uav_max_speed_m_s", f.uav_max_speed_m_s),
            ("geofence.radius_m", self.geofence.radius_m),
            ("geofence.ceiling_m", self.geofence.ceiling_m),
        ] {
            if !pos(v) {
                return Err(ConfigError::invalid(name, "must be > 0"));
            }
        }
        if !pos(f.formed_m) || f.formed_m > f.usv_max_error_m.min(f.uav_max_error_m) {
            return Err(ConfigError::invalid(
                "failsafe.formed_m",
                "must be > 0 and at most the error bounds",
            ));
        }
        if f.uav_breach == crate::config::UavBreach::Loiter && !f.rc_pilot {
            return Err(ConfigError::invalid(
                "failsafe.uav_breach",
                "loiter takes its climb rate from an RC pilot's throttle stick: with no pilot \
                 (failsafe.rc_pilot = false) the copter descends and lands; use hold or brake",
            ));
        }
        let gcs = &f.on_ground_station_loss;
        if !(gcs.timeout_s.is_finite() && (2.0..=120.0).contains(&gcs.timeout_s)) {
            return Err(ConfigError::invalid(
                "failsafe.on_ground_station_loss.timeout_s",
                "must be 2..=120 s (FS_GCS_TIMEOUT's range)",
            ));
        }
        if !pos(self.geofence.give_up_m) {
            return Err(ConfigError::invalid("geofence.give_up_m", "must be > 0"));
        }
        if let Some(t) = self.geofence.terminate_beyond_m {
            if !(t.is_finite() && t >= 0.0) {
                return Err(ConfigError::invalid(
                    "geofence.terminate_beyond_m",
                    "must be finite and >= 0",
                ));
            }
        }
        if self.geofence.enabled && self.formation.altitude >= self.geofence.ceiling_m {
            return Err(ConfigError::invalid(
                "geofence.ceiling_m",
                "must be above formation.altitude",
            ));
        }
        for (name, hz) in [
            ("streams.position_hz", self.streams.position_hz),
            ("streams.global_hz", self.streams.global_hz),
            ("streams.status_hz", self.streams.status_hz),
        ] {
            if !pos(hz) {
                return Err(ConfigError::invalid(name, "must be > 0 (Hz)"));
            }
        }
        for (name, v) in [
            ("recording.max_file_mb", self.recording.max_file_mb),
            ("recording.rotate_s", self.recording.rotate_s),
            ("recording.max_total_mb", self.recording.max_total_mb),
        ] {
            if v.is_some_and(|v| !pos(v)) {
                return Err(ConfigError::invalid(name, "must be > 0"));
            }
        }
        if !pos(self.stop.slow_m_s) {
            return Err(ConfigError::invalid("stop.slow_m_s", "must be > 0 (m/s)"));
        }
        if !(self.stop.shutdown_wait_s.is_finite() && self.stop.shutdown_wait_s >= 0.0) {
            return Err(ConfigError::invalid(
                "stop.shutdown_wait_s",
                "must be >= 0 (s)",
            ));
        }
        if self
            .controller
            .rho_excitation_n
            .is_some_and(|f| !(f.is_finite() && (0.0..=1000.0).contains(&f)))
        {
            return Err(ConfigError::invalid(
                "controller.rho_excitation_n",
                "must be 0..=1000 (N)",
            ));
        }
        if let Some(sl) = self.controller.slew {
            if ![sl.offset_m_s, sl.uav_m_s, sl.altitude_m_s, sl.pace_m_s2]
                .iter()
                .all(|x| pos(*x))
            {
                return Err(ConfigError::invalid(
                    "controller.slew",
                    "rates must be > 0 (m/s, pace_m_s2 m/s^2)",
                ));
            }
        }
        if !self.scaling.usv_tau_max.iter().all(|x| pos(*x)) || !pos(self.scaling.uav_thrust_max_n)
        {
            return Err(ConfigError::invalid("scaling", "every scale must be > 0"));
        }
        let t = &self.timeouts;
        for (name, v) in [
            ("ack_s", t.ack_s),
            ("telemetry_s", t.telemetry_s),
            ("mode_s", t.mode_s),
            ("arm_s", t.arm_s),
            ("param_s", t.param_s),
            ("takeoff_s", t.takeoff_s),
            ("land_s", t.land_s),
        ] {
            if !pos(v) {
                return Err(ConfigError::invalid(
                    &format!("timeouts.{name}"),
                    "must be > 0",
                ));
            }
        }
        if t.command_attempts == 0 {
            return Err(ConfigError::invalid(
                "timeouts.command_attempts",
                "must be >= 1",
            ));
        }
        super::broker::check(&self.broker)
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;

    #[cfg(feature = "plant")]
    #[test]
    fn embedded_default_validates() {
        Config::embedded().validate().unwrap();
    }

    #[test]
    fn bad_configs_name_the_field() {
        let text = r#"
            [[vehicles]]
            sysid = 1
            kind = "usv"
            endpoint = "tcpout://127.0.0.1:5760"
            [[vehicles]]
            sysid = 1
            kind = "usv"
            endpoint = "tcpout://127.0.0.1:5770"
        "#;
        let e = Config::from_toml(text, "t").unwrap_err().to_string();
        assert!(e.contains("vehicles[1].sysid"), "{e}");
        let e = Config::from_toml(
            "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"ftp://x:1\"\n",
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown scheme"), "{e}");
    }

    #[test]
    fn fresh_time_must_be_below_the_stale_time() {
        let e = Config::from_toml("[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[failsafe]\nstale_s = 1.0\nfresh_s = 1.0\n", "t")
            .unwrap_err()
            .to_string();
        assert!(e.contains("failsafe.fresh_s"), "{e}");
        let c =
            Config::from_toml("[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"udpin://127.0.0.1:14550\"\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n[failsafe]\nstale_s = 1.0\nfresh_s = 0.2\n", "t").unwrap();
        assert_eq!(c.failsafe.fresh_s, 0.2);
    }
}
