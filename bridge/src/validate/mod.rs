//! Validation of what clients send and what a configuration file defines: one set of rules
//! and bounds ([`Limits`], `[api.limits]`) for the mission task's commands
//! (`service::cmd`), the built-in plant's requests (`crate::sim`) and the configuration. Each
//! request is checked once, where it is applied; the API's routes only parse.
//!
//! Every check names the offending field as a path into the request (`usv_offsets[2]`,
//! `reference.radius`, `uav_efficiency[2]`), the way `api::json` names type errors. A
//! configuration's mission and formation are checked by the same rules. JSON cannot carry NaN
//! or infinity, but a config file or a Rust caller can: every number is checked to be finite.
//!
//! * `config.rs`: the configuration's own checks, and its loading (parsed, then checked).
//! * `broker.rs`: `[broker]`'s checks and the rule of a formation's name.

pub mod broker;
mod config;

use thiserror::Error;

pub use crate::config::Limits;
use crate::model::{
    FormationDef, LinkVehicle, MissionDef, ReferenceDef, RequestError, SimDisturbances, SimFaults,
    SimLink,
};

/// A value that fails validation: which field and why.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("{field}: {message}")]
pub struct Invalid {
    pub field: String,
    pub message: String,
}

impl Invalid {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<Invalid> for RequestError {
    fn from(e: Invalid) -> Self {
        RequestError::Invalid {
            field: e.field,
            message: e.message,
        }
    }
}

/// A bound the checks below put on one field of a request, for the OpenAPI document
/// (`api::openapi`, [`Limits::bounds`]). `path` is the schema's name, then the way to the
/// value: a property's name, `[]` for the items of an array, `@kind` for the variant of a
/// tagged enum whose `kind` it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    pub path: &'static [&'static str],
    pub minimum: Option<f64>,
    /// The minimum itself is excluded.
    pub exclusive_minimum: bool,
    pub maximum: Option<f64>,
    /// The fewest and most items of an array.
    pub items: Option<[usize; 2]>,
}

impl Bound {
    fn range(path: &'static [&'static str], lo: f64, hi: f64) -> Self {
        Self {
            path,
            minimum: Some(lo),
            exclusive_minimum: false,
            maximum: Some(hi),
            items: None,
        }
    }

    /// |v| <= max (for a point, each component; the checks bound its norm too).
    fn abs(path: &'static [&'static str], max: f64) -> Self {
        Self::range(path, -max, max)
    }

    /// lo < v <= hi.
    fn above(path: &'static [&'static str], lo: f64, hi: f64) -> Self {
        Self {
            exclusive_minimum: true,
            ..Self::range(path, lo, hi)
        }
    }

    fn items(path: &'static [&'static str], fewest: usize, most: usize) -> Self {
        Self {
            path,
            minimum: None,
            exclusive_minimum: false,
            maximum: None,
            items: Some([fewest, most]),
        }
    }
}

impl Limits {
    /// The bounds of [`formation`], [`mission`], [`sim_faults`] and [`sim_disturbances`] on
    /// each field, for a fleet of `usv_count` boats (the lengths of the fixed-size arrays
    /// included). Each is a necessary condition; a few checks span fields (no two offsets
    /// closer than `min_separation_m`, a point's norm, omega * radius).
    pub fn bounds(&self, usv_count: usize) -> Vec<Bound> {
        let [c_lo, c_hi] = self.control_rate_hz;
        let [t_lo, t_hi] = self.telemetry_rate_hz;
        let (off, ext) = (self.max_offset_m, self.max_extent_m);
        vec![
            Bound::items(&["FormationDef", "usv_offsets"], usv_count, usv_count),
            Bound::items(&["FormationDef", "usv_offsets", "[]"], 2, 2),
            Bound::abs(&["FormationDef", "usv_offsets", "[]", "[]"], off),
            Bound::items(&["FormationDef", "uav_offset"], 2, 2),
            Bound::abs(&["FormationDef", "uav_offset", "[]"], off),
            Bound::above(&["FormationDef", "altitude"], 0.0, self.max_altitude_m),
            Bound::range(
                &["FormationDef", "min_separation_m"],
                self.min_separation_m,
                self.max_offset_m,
            ),
            Bound::range(&["MissionDef", "control_rate_hz"], c_lo, c_hi),
            Bound::range(&["MissionDef", "telemetry_rate_hz"], t_lo, t_hi),
            Bound::items(&["ReferenceDef", "@circle", "centre"], 2, 2),
            Bound::abs(&["ReferenceDef", "@circle", "centre", "[]"], ext),
            Bound::range(
                &["ReferenceDef", "@circle", "radius"],
                0.0,
                self.max_radius_m,
            ),
            Bound::abs(&["ReferenceDef", "@circle", "omega"], self.max_omega_rad_s),
            Bound::abs(&["ReferenceDef", "@circle", "phase"], self.max_angle_rad),
            Bound::items(&["ReferenceDef", "@line", "start"], 2, 2),
            Bound::abs(&["ReferenceDef", "@line", "start", "[]"], ext),
            Bound::abs(&["ReferenceDef", "@line", "heading"], self.max_angle_rad),
            Bound::range(&["ReferenceDef", "@line", "speed"], 0.0, self.max_speed_mps),
            Bound::items(
                &["ReferenceDef", "@waypoints", "points"],
                1,
                self.max_waypoints,
            ),
            Bound::items(&["ReferenceDef", "@waypoints", "points", "[]"], 2, 2),
            Bound::abs(&["ReferenceDef", "@waypoints", "points", "[]", "[]"], ext),
            Bound::above(
                &["ReferenceDef", "@waypoints", "speed"],
                0.0,
                self.max_speed_mps,
            ),
            Bound::items(&["SimFaults", "uav_efficiency"], 3, 3),
            Bound::above(&["SimFaults", "uav_efficiency", "[]"], 0.0, 1.0),
            Bound::items(&["SimFaults", "uav_bias"], 3, 3),
            Bound::abs(&["SimFaults", "uav_bias", "[]"], self.max_uav_bias_n),
            Bound::range(&["SimFaults", "onset_s"], 0.0, f64::MAX),
            Bound::range(
                &["UsvEfficiency", "index"],
                0.0,
                usv_count.saturating_sub(1) as f64,
            ),
            Bound::items(&["UsvEfficiency", "efficiency"], 3, 3),
            Bound::above(&["UsvEfficiency", "efficiency", "[]"], 0.0, 1.0),
            Bound::items(&["SimDisturbances", "current"], 2, 2),
            Bound::abs(&["SimDisturbances", "current", "[]"], self.max_current_mps),
            Bound::items(&["SimDisturbances", "wind"], 3, 3),
            Bound::abs(&["SimDisturbances", "wind", "[]"], self.max_wind_n),
            Bound::range(
                &["SimDisturbances", "wind", "[2]"],
                -self.max_wind_n,
                self.max_updraft_n.min(self.max_wind_n),
            ),
            Bound::items(&["SimDisturbances", "usv_force"], 3, 3),
            Bound::abs(&["SimDisturbances", "usv_force", "[]"], self.max_usv_force),
        ]
    }
}

fn finite(field: &str, v: f64) -> Result<f64, Invalid> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Invalid::new(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

fn at_most(field: &str, v: f64, max: f64, unit: &str) -> Result<(), Invalid> {
    if finite(field, v)?.abs() <= max {
        Ok(())
    } else {
        Err(Invalid::new(field, format!("|{v}| exceeds {max} {unit}")))
    }
}

fn in_range(field: &str, v: f64, [lo, hi]: [f64; 2], unit: &str) -> Result<(), Invalid> {
    if (lo..=hi).contains(&finite(field, v)?) {
        Ok(())
    } else {
        Err(Invalid::new(
            field,
            format!("{v} is outside [{lo}, {hi}] {unit}"),
        ))
    }
}

fn point_within(field: &str, p: [f64; 2], max: f64, what: &str) -> Result<(), Invalid> {
    for (k, v) in p.iter().enumerate() {
        finite(&format!("{field}[{k}]"), *v)?;
    }
    let r = p[0].hypot(p[1]);
    if r <= max {
        Ok(())
    } else {
        Err(Invalid::new(
            field,
            format!("{what} is {r:.1} m away, more than the allowed {max} m"),
        ))
    }
}

fn efficiency(field: &str, v: f64) -> Result<(), Invalid> {
    if finite(field, v)? > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(Invalid::new(
            field,
            format!("efficiency {v} is not in (0, 1]"),
        ))
    }
}

/// A formation for a fleet of `usv_count` boats: one offset per USV, each finite and within
/// `max_offset_m`, no two closer than `min_separation_m`; the UAV offset likewise bounded; the
/// altitude in (0, `max_altitude_m`].
pub fn formation(f: &FormationDef, usv_count: usize, limits: &Limits) -> Result<(), Invalid> {
    if f.usv_offsets.len() != usv_count {
        return Err(Invalid::new(
            "usv_offsets",
            format!(
                "expected one offset per USV ({usv_count}), got {}",
                f.usv_offsets.len()
            ),
        ));
    }
    for (i, o) in f.usv_offsets.iter().enumerate() {
        point_within(
            &format!("usv_offsets[{i}]"),
            *o,
            limits.max_offset_m,
            "the offset",
        )?;
    }
    let sep = finite("min_separation_m", f.min_separation_m)?;
    if sep < limits.min_separation_m || sep > limits.max_offset_m {
        return Err(Invalid::new(
            "min_separation_m",
            format!(
                "must be in [{}, {}] m",
                limits.min_separation_m, limits.max_offset_m
            ),
        ));
    }
    for (i, a) in f.usv_offsets.iter().enumerate() {
        for (j, b) in f.usv_offsets.iter().enumerate().skip(i + 1) {
            let d = (a[0] - b[0]).hypot(a[1] - b[1]);
            if d < sep {
                return Err(Invalid::new(
                    format!("usv_offsets[{j}]"),
                    format!(
                        "{d:.2} m from usv_offsets[{i}], closer than min_separation_m ({sep} m)"
                    ),
                ));
            }
        }
    }
    point_within(
        "uav_offset",
        f.uav_offset,
        limits.max_offset_m,
        "the offset",
    )?;
    let alt = finite("altitude", f.altitude)?;
    if alt <= 0.0 || alt > limits.max_altitude_m {
        return Err(Invalid::new(
            "altitude",
            format!("{alt} m is not in (0, {}] m", limits.max_altitude_m),
        ));
    }
    Ok(())
}

/// A leader reference: every number finite, points within `max_extent_m`, speeds within
/// `max_speed_mps`, angles (phase, heading) within `max_angle_rad`.
pub fn reference(r: &ReferenceDef, limits: &Limits) -> Result<(), Invalid> {
    match r {
        ReferenceDef::Circle {
            centre,
            radius,
            omega,
            phase,
        } => {
            point_within(
                "reference.centre",
                *centre,
                limits.max_extent_m,
                "the centre",
            )?;
            let radius = finite("reference.radius", *radius)?;
            if !(0.0..=limits.max_radius_m).contains(&radius) {
                return Err(Invalid::new(
                    "reference.radius",
                    format!("{radius} m is not in [0, {}] m", limits.max_radius_m),
                ));
            }
            at_most("reference.omega", *omega, limits.max_omega_rad_s, "rad/s")?;
            at_most("reference.phase", *phase, limits.max_angle_rad, "rad")?;
            let speed = omega.abs() * radius;
            if speed > limits.max_speed_mps {
                return Err(Invalid::new(
                    "reference.omega",
                    format!(
                        "omega * radius = {speed:.2} m/s exceeds {} m/s",
                        limits.max_speed_mps
                    ),
                ));
            }
        }
        ReferenceDef::Line {
            start,
            heading,
            speed,
        } => {
            point_within("reference.start", *start, limits.max_extent_m, "the start")?;
            at_most("reference.heading", *heading, limits.max_angle_rad, "rad")?;
            in_range(
                "reference.speed",
                *speed,
                [0.0, limits.max_speed_mps],
                "m/s",
            )?;
        }
        ReferenceDef::Waypoints { points, speed } => {
            if points.is_empty() || points.len() > limits.max_waypoints {
                return Err(Invalid::new(
                    "reference.points",
                    format!(
                        "expected 1 to {} points, got {}",
                        limits.max_waypoints,
                        points.len()
                    ),
                ));
            }
            for (i, p) in points.iter().enumerate() {
                point_within(
                    &format!("reference.points[{i}]"),
                    *p,
                    limits.max_extent_m,
                    "the waypoint",
                )?;
            }
            let speed = finite("reference.speed", *speed)?;
            if speed <= 0.0 || speed > limits.max_speed_mps {
                return Err(Invalid::new(
                    "reference.speed",
                    format!("{speed} m/s is not in (0, {}] m/s", limits.max_speed_mps),
                ));
            }
        }
        ReferenceDef::External {} => {}
    }
    Ok(())
}

/// A mission definition: its reference (see [`reference`]) and its rates.
pub fn mission(m: &MissionDef, limits: &Limits) -> Result<(), Invalid> {
    reference(&m.reference, limits)?;
    in_range(
        "control_rate_hz",
        m.control_rate_hz,
        limits.control_rate_hz,
        "Hz",
    )?;
    in_range(
        "telemetry_rate_hz",
        m.telemetry_rate_hz,
        limits.telemetry_rate_hz,
        "Hz",
    )?;
    Ok(())
}

/// Faults for the built-in plant with `usv_count` boats and a copter if `uav`: efficiencies
/// in (0, 1], biases finite and bounded, the boat index in range, the onset finite and not
/// negative; a UAV fault only with a copter.
pub fn sim_faults(
    f: &SimFaults,
    usv_count: usize,
    uav: bool,
    limits: &Limits,
) -> Result<(), Invalid> {
    if let Some(rho) = f.uav_efficiency {
        for (k, v) in rho.iter().enumerate() {
            efficiency(&format!("uav_efficiency[{k}]"), *v)?;
        }
    }
    if let Some(c) = f.uav_bias {
        for (k, v) in c.iter().enumerate() {
            at_most(&format!("uav_bias[{k}]"), *v, limits.max_uav_bias_n, "N")?;
        }
    }
    if let Some(u) = &f.usv_efficiency {
        if u.index >= usv_count {
            return Err(Invalid::new(
                "usv_efficiency.index",
                format!("no USV {} (the fleet has {usv_count})", u.index),
            ));
        }
        for (k, v) in u.efficiency.iter().enumerate() {
            efficiency(&format!("usv_efficiency.efficiency[{k}]"), *v)?;
        }
    }
    if let Some(t) = f.onset_s {
        if finite("onset_s", t)? < 0.0 {
            return Err(Invalid::new("onset_s", format!("{t} s is negative")));
        }
    }
    if !uav {
        if f.uav_efficiency.is_some() {
            return Err(Invalid::new("uav_efficiency", "the plant has no UAV"));
        }
        if f.uav_bias.is_some() {
            return Err(Invalid::new("uav_bias", "the plant has no UAV"));
        }
    }
    Ok(())
}

/// Disturbances for the built-in plant: finite and bounded.
pub fn sim_disturbances(d: &SimDisturbances, limits: &Limits) -> Result<(), Invalid> {
    if let Some(c) = d.current {
        point_within("current", c, limits.max_current_mps, "the current")?;
    }
    if let Some(w) = d.wind {
        for (k, v) in w.iter().enumerate() {
            at_most(&format!("wind[{k}]"), *v, limits.max_wind_n, "N")?;
        }
        if w[2] > limits.max_updraft_n {
            return Err(Invalid::new(
                "wind[2]",
                format!(
                    "{} N up is beyond {} N: an updraft at or beyond the copter's weight lifts it with its motors stopped",
                    w[2], limits.max_updraft_n
                ),
            ));
        }
    }
    if let Some(f) = d.usv_force {
        for (k, v) in f.iter().enumerate() {
            at_most(&format!("usv_force[{k}]"), *v, limits.max_usv_force, "N")?;
        }
    }
    Ok(())
}

/// A link change for the built-in plant whose vehicles have `sysids`: the vehicle one of
/// them (or all), probabilities in [0, 1], delay, jitter and cut finite, not negative and
/// bounded.
pub fn sim_link(l: &SimLink, sysids: &[u8], limits: &Limits) -> Result<(), Invalid> {
    if let LinkVehicle::Sysid(id) = l.vehicle {
        if !sysids.contains(&id) {
            return Err(Invalid::new(
                "vehicle",
                format!("no vehicle with system id {id} (the fleet has {sysids:?})"),
            ));
        }
    }
    for (field, v) in [
        ("loss", l.loss),
        ("duplicate", l.duplicate),
        ("reorder", l.reorder),
        ("corrupt", l.corrupt),
    ] {
        if let Some(p) = v {
            in_range(field, p, [0.0, 1.0], "(a probability)")?;
        }
    }
    for (field, v, max, unit) in [
        ("delay_ms", l.delay_ms, limits.max_link_delay_ms, "ms"),
        ("jitter_ms", l.jitter_ms, limits.max_link_delay_ms, "ms"),
        ("cut_s", l.cut_s, limits.max_link_cut_s, "s"),
    ] {
        if let Some(x) = v {
            in_range(field, x, [0.0, max], unit)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> FormationDef {
        FormationDef {
            usv_offsets: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
            uav_offset: [0.0, 0.0],
            altitude: 10.0,
            axes: Default::default(),
            min_separation_m: 2.0,
        }
    }

    #[test]
    fn formation_rules() {
        let l = Limits::default();
        assert_eq!(formation(&square(), 4, &l), Ok(()));
        assert_eq!(
            formation(&square(), 3, &l).map_err(|e| e.field),
            Err("usv_offsets".into())
        );
        let mut f = square();
        f.usv_offsets[2] = [f64::NAN, 0.0];
        assert_eq!(
            formation(&f, 4, &l).map_err(|e| e.field),
            Err("usv_offsets[2][0]".into())
        );
        let mut f = square();
        f.usv_offsets[3] = [600.0, 0.0];
        assert_eq!(
            formation(&f, 4, &l).map_err(|e| e.field),
            Err("usv_offsets[3]".into())
        );
        let mut f = square();
        f.usv_offsets[3] = [10.0, 10.2];
        assert_eq!(
            formation(&f, 4, &l).map_err(|e| e.field),
            Err("usv_offsets[3]".into())
        );
        for alt in [0.0, -1.0, 121.0, f64::INFINITY] {
            let mut f = square();
            f.altitude = alt;
            assert_eq!(
                formation(&f, 4, &l).map_err(|e| e.field),
                Err("altitude".into())
            );
        }
    }

    #[test]
    fn angles_are_bounded() {
        let l = Limits::default();
        let circle = |phase| ReferenceDef::Circle {
            centre: [0.0, 0.0],
            radius: 10.0,
            omega: 0.1,
            phase,
        };
        let line = |heading| ReferenceDef::Line {
            start: [0.0, 0.0],
            heading,
            speed: 1.0,
        };
        for (a, ok) in [
            (0.0, true),
            (-3.0, true),
            (6283.0, true),
            (-6283.0, true),
            (6284.0, false),
            (1e308, false),
            (-1e308, false),
            (f64::NAN, false),
            (f64::INFINITY, false),
        ] {
            assert_eq!(reference(&circle(a), &l).is_ok(), ok, "phase {a}");
            assert_eq!(reference(&line(a), &l).is_ok(), ok, "heading {a}");
        }
        assert_eq!(
            reference(&circle(1e308), &l).map_err(|e| e.field),
            Err("reference.phase".into())
        );
        assert_eq!(
            reference(&line(1e308), &l).map_err(|e| e.field),
            Err("reference.heading".into())
        );
    }

    #[test]
    fn efficiency_bounds() {
        let l = Limits::default();
        for (rho, ok) in [
            (1.0, true),
            (0.5, true),
            (0.0, false),
            (1.01, false),
            (f64::NAN, false),
        ] {
            let f = SimFaults {
                uav_efficiency: Some([1.0, 1.0, rho]),
                ..SimFaults::default()
            };
            assert_eq!(sim_faults(&f, 4, true, &l).is_ok(), ok, "{rho}");
        }
    }

    #[test]
    fn uav_faults_need_a_uav() {
        let l = Limits::default();
        let f = SimFaults {
            uav_bias: Some([0.0, 0.0, 1.0]),
            ..SimFaults::default()
        };
        assert_eq!(sim_faults(&f, 4, true, &l), Ok(()));
        assert_eq!(
            sim_faults(&f, 4, false, &l).map_err(|e| e.field),
            Err("uav_bias".into())
        );
        assert_eq!(sim_faults(&SimFaults::default(), 4, false, &l), Ok(()));
    }

    #[test]
    fn the_updraft_stays_below_the_weight() {
        let l = Limits::default();
        for (wind, ok) in [
            ([20.0, 20.0, -20.0], true),
            ([20.0, 20.0, 4.9], true),
            ([0.0, 0.0, 5.0], false),
            ([0.0, 0.0, 20.0], false),
            ([0.0, 0.0, -50.0], true),
        ] {
            let d = SimDisturbances {
                wind: Some(wind),
                ..SimDisturbances::default()
            };
            let got = sim_disturbances(&d, &l).map_err(|e| e.field);
            assert_eq!(got.is_ok(), ok, "{wind:?}");
            if !ok {
                assert_eq!(got, Err("wind[2]".into()));
            }
        }
    }

    #[test]
    fn link_bounds() {
        let l = Limits::default();
        let ids = [1, 2, 3, 4, 5];
        let parse = |s: &str| serde_json::from_str::<SimLink>(s);
        let ok = parse(r#"{"vehicle":"all","loss":0.2,"delay_ms":50,"jitter_ms":30}"#).unwrap();
        assert_eq!(sim_link(&ok, &ids, &l), Ok(()));
        let cut = parse(r#"{"vehicle":2,"direction":"downlink","cut_s":5}"#).unwrap();
        assert_eq!(sim_link(&cut, &ids, &l), Ok(()));
        for (body, field) in [
            (r#"{"vehicle":9}"#, "vehicle"),
            (r#"{"vehicle":1,"loss":1.5}"#, "loss"),
            (r#"{"vehicle":1,"corrupt":-0.1}"#, "corrupt"),
            (r#"{"vehicle":1,"delay_ms":-1}"#, "delay_ms"),
            (r#"{"vehicle":1,"jitter_ms":20000}"#, "jitter_ms"),
            (r#"{"vehicle":1,"cut_s":1e9}"#, "cut_s"),
        ] {
            let req = parse(body).unwrap();
            assert_eq!(
                sim_link(&req, &ids, &l).map_err(|e| e.field),
                Err(field.into()),
                "{body}"
            );
        }
        let nan = SimLink {
            delay_ms: Some(f64::NAN),
            ..ok.clone()
        };
        assert_eq!(
            sim_link(&nan, &ids, &l).map_err(|e| e.field),
            Err("delay_ms".into())
        );
        // Unknown fields, unknown words and a missing vehicle are refused by the parser.
        for body in [
            r#"{"vehicle":1,"los":0.1}"#,
            r#"{"vehicle":"every"}"#,
            r#"{"vehicle":1,"direction":"sideways"}"#,
            r#"{"loss":0.1}"#,
        ] {
            assert!(parse(body).is_err(), "{body}");
        }
    }
}
