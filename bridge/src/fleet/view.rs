//! The fleet as the router shows it, sans-IO: each formation's liveliness, its latest status,
//! fault report and alarms, and its worst formation error from its telemetry
//! ([`Fleet`]); what the dashboard lists ([`FormationSummary`]).
//!
//! A formation appears with its first publication or its liveliness token and is never
//! forgotten: gone (its token withdrawn: the bridge stopped, was killed or lost the router) is
//! shown as gone, with its last known state. When this server's own router is unreachable
//! every token is withdrawn at once: the list says the router is down, so a formation shown
//! gone then is unknown, not known dead.

use std::collections::BTreeMap;
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use tokio::time::Instant;

use crate::model::{AlarmChange, AlarmEvent, FaultReport, MissionState, Status, Telemetry};

/// One formation in the list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FormationSummary {
    pub name: String,
    /// Its liveliness token is on the router.
    pub alive: bool,
    /// The mission's state in its latest status (none before the first).
    pub state: Option<MissionState>,
    pub reason: Option<String>,
    pub vehicles: usize,
    pub armed: usize,
    /// Vehicles the bridge counts lost.
    pub lost: usize,
    /// The largest formation error in its latest telemetry: a boat's to its slot, or the
    /// UAV's |e| (m).
    pub worst_error_m: Option<f64>,
    /// The alarms raised now (ids).
    pub alarms: Vec<String>,
    /// Seconds since its latest status came.
    pub status_age_s: Option<f64>,
    /// Seconds since its latest telemetry came.
    pub telemetry_age_s: Option<f64>,
}

/// One formation's detail: its summary, its latest status and fault report as published.
#[derive(Debug, Clone, Serialize)]
pub struct FormationDetail {
    pub summary: FormationSummary,
    pub status: Option<Status>,
    pub faults: Option<FaultReport>,
}

/// What the fleet server knows of the router and the formations.
#[derive(Debug, Clone, Serialize)]
pub struct FleetSnapshot {
    /// This server's session has a router.
    pub router_connected: bool,
    pub formations: Vec<FormationSummary>,
    /// Publications this server dropped because it fell behind.
    pub dropped: u64,
}

#[derive(Debug, Default)]
struct Formation {
    alive: bool,
    status: Option<(Instant, Arc<Status>)>,
    faults: Option<Arc<FaultReport>>,
    /// Alarms as the events and the fault reports tell them (id, message).
    alarms: BTreeMap<String, String>,
    telemetry: Option<(Instant, f64)>,
}

/// The fleet.
#[derive(Debug, Default)]
pub struct Fleet {
    formations: BTreeMap<String, Formation>,
    pub router_connected: bool,
}

/// The largest formation error in `t` (m).
pub fn worst_error(t: &Telemetry) -> Option<f64> {
    let boats = t.usvs.iter().map(|u| u.error_m);
    let uav = t
        .uav
        .iter()
        .map(|u| u.error.iter().map(|x| x * x).sum::<f64>().sqrt());
    boats.chain(uav).filter(|e| e.is_finite()).reduce(f64::max)
}

impl Fleet {
    fn at(&mut self, name: &str) -> &mut Formation {
        self.formations.entry(name.to_string()).or_default()
    }

    /// Its token came (`true`) or went.
    pub fn liveliness(&mut self, name: &str, alive: bool) {
        self.at(name).alive = alive;
    }

    pub fn status(&mut self, name: &str, status: Status, now: Instant) {
        self.at(name).status = Some((now, Arc::new(status)));
    }

    pub fn faults(&mut self, name: &str, faults: FaultReport) {
        let f = self.at(name);
        f.alarms = faults
            .alarms
            .iter()
            .map(|a| (a.id.clone(), a.message.clone()))
            .collect();
        f.faults = Some(Arc::new(faults));
    }

    pub fn alarm(&mut self, name: &str, e: &AlarmEvent) {
        let f = self.at(name);
        match e.event {
            AlarmChange::Raised => {
                f.alarms.insert(e.alarm.id.clone(), e.alarm.message.clone());
            }
            AlarmChange::Cleared => {
                f.alarms.remove(&e.alarm.id);
            }
        }
    }

    pub fn telemetry(&mut self, name: &str, t: &Telemetry, now: Instant) {
        let worst = worst_error(t);
        let f = self.at(name);
        f.telemetry = worst.map(|w| (now, w));
    }

    /// Whether `name` is known.
    pub fn knows(&self, name: &str) -> bool {
        self.formations.contains_key(name)
    }

    fn summary(name: &str, f: &Formation, now: Instant) -> FormationSummary {
        let s = f.status.as_ref().map(|(_, s)| s);
        let age = |t: Instant| now.saturating_duration_since(t).as_secs_f64();
        let count = |p: fn(&crate::model::VehicleStatus) -> bool| {
            s.map_or(0, |s| s.vehicles.iter().filter(|v| p(v)).count())
        };
        FormationSummary {
            name: name.to_string(),
            alive: f.alive,
            state: s.map(|s| s.state),
            reason: s.and_then(|s| s.reason.clone()),
            vehicles: count(|_| true),
            armed: count(|v| v.armed),
            lost: count(|v| v.link.lost),
            worst_error_m: f.telemetry.map(|(_, e)| e),
            alarms: f.alarms.keys().cloned().collect(),
            status_age_s: f.status.as_ref().map(|(t, _)| age(*t)),
            telemetry_age_s: f.telemetry.map(|(t, _)| age(t)),
        }
    }

    /// The list, by name.
    pub fn snapshot(&self, now: Instant) -> FleetSnapshot {
        FleetSnapshot {
            router_connected: self.router_connected,
            formations: self
                .formations
                .iter()
                .map(|(n, f)| Self::summary(n, f, now))
                .collect(),
            dropped: 0,
        }
    }

    /// One formation's detail.
    pub fn detail(&self, name: &str, now: Instant) -> Option<FormationDetail> {
        let f = self.formations.get(name)?;
        Some(FormationDetail {
            summary: Self::summary(name, f, now),
            status: f.status.as_ref().map(|(_, s)| Status::clone(s)),
            faults: f.faults.as_deref().cloned(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Alarm, UsvCommandTelemetry, UsvTelemetry};

    fn status(state: MissionState) -> Status {
        Status {
            state,
            t_s: 1.0,
            ..Status::idle(true)
        }
    }

    fn boat(sysid: u8, error_m: f64) -> UsvTelemetry {
        UsvTelemetry {
            sysid,
            position_ned: [0.0; 2],
            yaw: 0.0,
            desired_ned: [0.0; 2],
            error_m,
            command: UsvCommandTelemetry::None,
        }
    }

    #[test]
    fn formations_come_go_and_keep_their_last_state() {
        let now = Instant::now();
        let mut f = Fleet::default();
        f.liveliness("beta", true);
        f.status("alpha", status(MissionState::Running), now);
        f.liveliness("alpha", true);
        let t = Telemetry {
            t_s: 1.0,
            state: MissionState::Running,
            usvs: vec![boat(1, 0.02), boat(2, 0.07)],
            uav: None,
        };
        f.telemetry("alpha", &t, now);
        let s = f.snapshot(now);
        let names: Vec<&str> = s.formations.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(names, ["alpha", "beta"]);
        let a = &s.formations[0];
        assert!(a.alive);
        assert_eq!(a.state, Some(MissionState::Running));
        assert_eq!(a.worst_error_m, Some(0.07));
        f.liveliness("alpha", false);
        let a = &f.snapshot(now).formations[0];
        assert!(!a.alive);
        assert_eq!(
            a.state,
            Some(MissionState::Running),
            "the last state is kept"
        );
    }

    #[test]
    fn alarms_follow_events_and_reports() {
        let now = Instant::now();
        let mut f = Fleet::default();
        let alarm = Alarm {
            id: "uav.efficiency.z".into(),
            message: "low".into(),
            since_s: 1.0,
        };
        f.alarm(
            "a",
            &AlarmEvent {
                event: AlarmChange::Raised,
                alarm: alarm.clone(),
                t_s: 1.0,
            },
        );
        assert_eq!(f.snapshot(now).formations[0].alarms, ["uav.efficiency.z"]);
        f.alarm(
            "a",
            &AlarmEvent {
                event: AlarmChange::Cleared,
                alarm,
                t_s: 2.0,
            },
        );
        assert!(f.snapshot(now).formations[0].alarms.is_empty());
        assert!(f.detail("a", now).is_some() && f.detail("b", now).is_none());
    }
}
