//! The vehicles and the bridge's own MAVLink identity (`[[vehicles]]`, `[gcs]`), and the
//! telemetry streams asked of each vehicle (`[streams]`).

use std::path::PathBuf;

use ardupilot::signing::SigningKey;
use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::link::Endpoint;
use crate::model::VehicleKind;

/// One vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// MAVLink system id of the vehicle.
    pub sysid: u8,
    pub kind: VehicleKind,
    /// Endpoint URL (`tcpout://127.0.0.1:5760`, `udpin://127.0.0.1:14550`, ...). Vehicles may
    /// share one endpoint (frames are routed by system id); a frame counts only for the
    /// vehicles of the endpoint it came on.
    pub endpoint: Endpoint,
    /// MAVLink 2 signing key of this vehicle's link, 64 hex digits: what we send is signed
    /// and only frames signed with it are taken. Never printed, logged, recorded or served.
    #[serde(default, skip_serializing)]
    pub signing_key: Option<SigningKey>,
    /// Or a file holding the key's 64 hex digits (not recorded either).
    #[serde(default, skip_serializing)]
    pub signing_key_file: Option<PathBuf>,
    /// The link id of our signatures on this link (0..=255).
    #[serde(default)]
    pub signing_link_id: u8,
}

impl VehicleConfig {
    /// A vehicle on `endpoint` whose link does not sign.
    pub fn new(sysid: u8, kind: VehicleKind, endpoint: Endpoint) -> Self {
        Self {
            sysid,
            kind,
            endpoint,
            signing_key: None,
            signing_key_file: None,
            signing_link_id: 0,
        }
    }

    /// The signing key of this vehicle's link, if it signs (read from `signing_key_file`
    /// when that is given); the error names the field.
    pub fn signing(&self, i: usize) -> Result<Option<SigningKey>, ConfigError> {
        match (&self.signing_key, &self.signing_key_file) {
            (Some(_), Some(_)) => Err(ConfigError::invalid(
                &format!("vehicles[{i}].signing_key"),
                "give signing_key or signing_key_file, not both",
            )),
            (Some(k), None) => Ok(Some(k.clone())),
            (None, Some(path)) => SigningKey::from_file(path).map(Some).map_err(|e| {
                ConfigError::invalid(&format!("vehicles[{i}].signing_key_file"), e.to_string())
            }),
            (None, None) => Ok(None),
        }
    }
}

/// The bridge's own MAVLink identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GcsConfig {
    /// System id (ArduPilot's GCS failsafe counts heartbeats from SYSID_MYGCS, 255).
    pub sysid: u8,
    /// Component id (MAV_COMP_ID_MISSIONPLANNER = 190).
    pub component: u8,
    /// Optional GCS endpoints (QGroundControl, MAVProxy) that get every vehicle frame and
    /// whose frames are routed to the vehicle they target.
    pub passthrough: Vec<Endpoint>,
    /// The GCS system ids whose pass-through frames may change a vehicle (commands, modes,
    /// setpoints, RC, parameter and mission writes: `mavmsg::gcs_access`); every other GCS
    /// is read-only (telemetry, parameter and mission downloads). Empty: all read-only.
    pub command_sysids: Vec<u8>,
}

impl Default for GcsConfig {
    fn default() -> Self {
        Self {
            sysid: 255,
            component: 190,
            passthrough: Vec::new(),
            command_sysids: Vec::new(),
        }
    }
}

/// Telemetry the bridge asks each vehicle for (MAV_CMD_SET_MESSAGE_INTERVAL).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StreamConfig {
    /// LOCAL_POSITION_NED and ATTITUDE (Hz).
    pub position_hz: f64,
    /// GLOBAL_POSITION_INT (Hz).
    pub global_hz: f64,
    /// SYS_STATUS (Hz).
    pub status_hz: f64,
}

impl Default for StreamConfig {
    fn default() -> Self {
        Self {
            position_hz: 50.0,
            global_hz: 5.0,
            status_hz: 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn one_boat(signing: &str) -> String {
        format!(
            "[[vehicles]]\nsysid = 1\nkind = \"usv\"\nendpoint = \"tcpout://127.0.0.1:5760\"\n{signing}\n[formation]\nusv_offsets = [[0.0, 0.0]]\nuav_offset = [0.0, 0.0]\naltitude = 5.0\n"
        )
    }

    #[test]
    fn signing_keys_are_checked_and_never_serialized() {
        let hex = "a1".repeat(32);
        let c = Config::from_toml(
            &one_boat(&format!("signing_key = \"{hex}\"\nsigning_link_id = 7")),
            "t",
        )
        .unwrap();
        assert!(c.vehicles[0].signing(0).unwrap().is_some());
        assert_eq!(c.vehicles[0].signing_link_id, 7);
        let json = serde_json::to_string(&c).unwrap();
        assert!(
            !json.contains(&hex) && !json.contains("signing_key"),
            "{json}"
        );
        assert!(!format!("{c:?}").contains(&hex));
        for (bad, field) in [
            ("signing_key = \"abcd\"", "signing_key"),
            (
                &*format!("signing_key = \"{}zz\"", "0".repeat(62)),
                "signing_key",
            ),
            (
                "signing_key_file = \"/nonexistent/key\"",
                "vehicles[0].signing_key_file",
            ),
            (
                &*format!("signing_key = \"{hex}\"\nsigning_key_file = \"k\""),
                "vehicles[0].signing_key",
            ),
        ] {
            let e = Config::from_toml(&one_boat(bad), "t")
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{bad}: {e}");
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("key");
        std::fs::write(&path, format!("{hex}\n")).unwrap();
        let c = Config::from_toml(
            &one_boat(&format!(
                "signing_key_file = {:?}",
                path.display().to_string()
            )),
            "t",
        )
        .unwrap();
        assert_eq!(
            c.vehicles[0].signing(0).unwrap(),
            Some(SigningKey::from_hex(&hex).unwrap())
        );
    }
}
