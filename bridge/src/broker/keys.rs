//! The key layout on the router, one formation under `uavusv/<formation>/`:
//!
//! | key | what | encoding |
//! |---|---|---|
//! | `status` | `GET /status`'s JSON, at 1 Hz and on every change of state | `application/json;schema=Status` |
//! | `telemetry` | each telemetry update, at the mission's `telemetry_rate_hz`; attachment `seq=<n>;t_us=<Unix us of its control tick>` | `application/json;schema=Telemetry` |
//! | `faults` | `GET /faults`'s JSON, at 1 Hz | `application/json;schema=FaultReport` |
//! | `alarms` | each alarm raised or cleared, as it happens | `application/json;schema=AlarmEvent` |
//! | `vehicle/<sysid>` | one vehicle: position, velocity, mode, armed, link health (up to 10 Hz) | `application/json;schema=VehicleStatus` |
//! | `alive` | a liveliness token while the bridge runs | |
//! | `cmd/{start,hold,resume,stop,formation}` | queryables: signed commands (`auth.rs`) | reply `application/json;schema=Accepted`, or an error `application/json;schema=ErrorBody;status=<HTTP status>` |
//!
//! The schemas are the API's (`/api/v1/openapi.json`). A formation's name is one key chunk
//! (`crate::validate::broker`).

use crate::validate::broker::{formation_name_ok, MAX_FORMATION_NAME};

/// The first chunk of every key.
pub const ROOT: &str = "uavusv";

/// The commands a bridge answers, by their key's last chunk.
pub const COMMANDS: [&str; 5] = ["start", "hold", "resume", "stop", "formation"];

/// `uavusv/<formation>/<what>`.
pub fn key(formation: &str, what: &str) -> String {
    format!("{ROOT}/{formation}/{what}")
}

/// `uavusv/<formation>/vehicle/<sysid>`.
pub fn vehicle(formation: &str, sysid: u8) -> String {
    format!("{ROOT}/{formation}/vehicle/{sysid}")
}

/// `uavusv/<formation>/cmd/<command>`.
pub fn command(formation: &str, command: &str) -> String {
    format!("{ROOT}/{formation}/cmd/{command}")
}

/// The formation and the rest of a key under [`ROOT`]: `uavusv/alpha/vehicle/3` is
/// `("alpha", "vehicle/3")`.
pub fn split(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let (formation, what) = rest.split_once('/')?;
    formation_name_ok(formation).then_some((formation, what))
}

/// The encoding of a publication or a reply of OpenAPI schema `schema`:
/// `application/json;schema=<schema>`.
pub fn json_schema(schema: &str) -> String {
    format!("application/json;schema={schema}")
}

/// The encoding of an error reply: `application/json;schema=ErrorBody;status=<status>`.
pub fn error_encoding(status: u16) -> String {
    format!("application/json;schema=ErrorBody;status={status}")
}

/// The HTTP status an encoding carries (`;status=NNN`), if any.
pub fn status_of(encoding: &str) -> Option<u16> {
    encoding
        .split(';')
        .find_map(|p| p.trim().strip_prefix("status="))
        .and_then(|s| s.parse().ok())
}

/// A formation's name made from the host's: letters, digits, `-`, `_`, `.` kept, anything
/// else `-`, at most 64 characters; `bridge` if nothing is left.
pub fn name_from_host(host: &str) -> String {
    let name: String = host
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '-'
            }
        })
        .take(MAX_FORMATION_NAME)
        .collect();
    let name = name.trim_matches('-').to_string();
    if formation_name_ok(&name) {
        name
    } else {
        "bridge".to_string()
    }
}

/// This host's name (`gethostname`), if it has one.
pub fn host_name() -> Option<String> {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return None;
    }
    let end = buf.iter().position(|b| *b == 0).unwrap_or(buf.len());
    let s = String::from_utf8_lossy(&buf[..end]).trim().to_string();
    (!s.is_empty()).then_some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_their_parts() {
        assert_eq!(key("alpha", "status"), "uavusv/alpha/status");
        assert_eq!(vehicle("alpha", 3), "uavusv/alpha/vehicle/3");
        assert_eq!(command("alpha", "stop"), "uavusv/alpha/cmd/stop");
        assert_eq!(
            split("uavusv/alpha/vehicle/3"),
            Some(("alpha", "vehicle/3"))
        );
        assert_eq!(split("uavusv/alpha/alive"), Some(("alpha", "alive")));
        assert_eq!(split("other/alpha/alive"), None);
        assert_eq!(split("uavusv/alpha"), None);
    }

    #[test]
    fn encodings_name_the_schema_and_the_status() {
        assert_eq!(json_schema("Status"), "application/json;schema=Status");
        assert_eq!(status_of(&error_encoding(409)), Some(409));
        assert_eq!(status_of(&json_schema("Accepted")), None);
    }

    #[test]
    fn host_names_become_formation_names() {
        assert_eq!(name_from_host("gcs-1.lake.example"), "gcs-1.lake.example");
        assert_eq!(name_from_host("my host/2"), "my-host-2");
        assert_eq!(name_from_host("ééé"), "bridge");
        assert_eq!(name_from_host(&"h".repeat(100)).len(), 64);
    }
}
