//! The service's own checks of what clients (and the config) ask for: a bad value is refused
//! with the field it is in, and nothing changes. (The API checks its own bounds first; these
//! are the ones the mission task relies on.)

use crate::handle::{FormationDef, MissionDef, ReferenceDef};

/// (field, message).
pub type Invalid = (String, String);

fn bad(field: &str, message: &str) -> Invalid {
    (field.to_string(), message.to_string())
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Checks a mission definition.
pub fn mission(m: &MissionDef) -> Result<(), Invalid> {
    if !(m.control_rate_hz.is_finite() && (1.0..=200.0).contains(&m.control_rate_hz)) {
        return Err(bad("control_rate_hz", "must be within 1..=200 Hz"));
    }
    if !(m.telemetry_rate_hz.is_finite()
        && m.telemetry_rate_hz > 0.0
        && m.telemetry_rate_hz <= 100.0)
    {
        return Err(bad("telemetry_rate_hz", "must be within (0, 100] Hz"));
    }
    match &m.reference {
        ReferenceDef::Circle {
            centre,
            radius,
            omega,
            phase,
        } => {
            if !finite(centre) {
                return Err(bad("reference.centre", "must be finite"));
            }
            if !(radius.is_finite() && *radius > 0.0) {
                return Err(bad("reference.radius", "must be > 0"));
            }
            if !omega.is_finite() || omega.abs() > 2.0 {
                return Err(bad("reference.omega", "must be finite, |omega| <= 2 rad/s"));
            }
            if !phase.is_finite() {
                return Err(bad("reference.phase", "must be finite"));
            }
        }
        ReferenceDef::Line {
            start,
            heading,
            speed,
        } => {
            if !finite(start) {
                return Err(bad("reference.start", "must be finite"));
            }
            if !heading.is_finite() {
                return Err(bad("reference.heading", "must be finite"));
            }
            if !(speed.is_finite() && *speed >= 0.0 && *speed <= 10.0) {
                return Err(bad("reference.speed", "must be within 0..=10 m/s"));
            }
        }
        ReferenceDef::Waypoints { points, speed } => {
            if points.is_empty() || points.len() > 1000 {
                return Err(bad("reference.points", "1..=1000 points are needed"));
            }
            if let Some(i) = points.iter().position(|p| !finite(p)) {
                return Err((format!("reference.points[{i}]"), "must be finite".into()));
            }
            if !(speed.is_finite() && *speed > 0.0 && *speed <= 10.0) {
                return Err(bad("reference.speed", "must be within (0, 10] m/s"));
            }
        }
        ReferenceDef::External => {}
    }
    Ok(())
}

/// Checks a formation; `usvs` is the number of USVs when known.
pub fn formation(f: &FormationDef, usvs: Option<usize>) -> Result<(), Invalid> {
    if f.usv_offsets.is_empty() {
        return Err(bad("usv_offsets", "at least the leader's offset is needed"));
    }
    if let Some(n) = usvs {
        if f.usv_offsets.len() != n {
            return Err((
                "usv_offsets".into(),
                format!(
                    "{} offsets given, the formation has {n} USVs",
                    f.usv_offsets.len()
                ),
            ));
        }
    }
    for (i, o) in f.usv_offsets.iter().enumerate() {
        if !finite(o) || o.iter().any(|x| x.abs() > 1000.0) {
            return Err((
                format!("usv_offsets[{i}]"),
                "must be finite and within 1000 m".into(),
            ));
        }
    }
    if !finite(&f.uav_offset) || f.uav_offset.iter().any(|x| x.abs() > 1000.0) {
        return Err(bad("uav_offset", "must be finite and within 1000 m"));
    }
    if !(f.altitude.is_finite() && f.altitude > 0.5 && f.altitude <= 120.0) {
        return Err(bad("altitude", "must be within (0.5, 120] m"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{default_formation, default_mission};

    #[test]
    fn defaults_pass_and_bad_values_name_the_field() {
        mission(&default_mission()).unwrap();
        formation(&default_formation(), Some(4)).unwrap();
        let mut m = default_mission();
        m.control_rate_hz = 500.0;
        assert_eq!(mission(&m).unwrap_err().0, "control_rate_hz");
        let mut m = default_mission();
        m.reference = ReferenceDef::Circle {
            centre: [0.0, f64::NAN],
            radius: 5.0,
            omega: 0.1,
            phase: 0.0,
        };
        assert_eq!(mission(&m).unwrap_err().0, "reference.centre");
        let mut f = default_formation();
        f.altitude = -1.0;
        assert_eq!(formation(&f, Some(4)).unwrap_err().0, "altitude");
        let f = default_formation();
        assert_eq!(formation(&f, Some(3)).unwrap_err().0, "usv_offsets");
        let mut f = default_formation();
        f.usv_offsets[2][1] = f64::INFINITY;
        assert_eq!(formation(&f, Some(4)).unwrap_err().0, "usv_offsets[2]");
    }
}
