//! Publishing: what the clients see. The status, the fault report (estimates and alarms,
//! each alarm with the time it was first raised), copies of the mission and formation
//! definitions in force (their owner is the mission task's `Flight`), and the telemetry
//! updates at the mission's telemetry rate (positions only outside Running). Watch channels
//! hold the latest of each; telemetry is a broadcast.

use std::collections::HashMap;
use std::sync::Arc;

use tokio::sync::{broadcast, watch};
use tokio::time::{Duration, Instant};

use crate::mission::plan::Roles;
use crate::model::{
    Alarm, FaultReport, FormationDef, FormationStatus, MissionDef, MissionState, Status, Telemetry,
    UavFaults, UavTelemetry, UsvCommandTelemetry, UsvFaults, UsvTelemetry, VehicleStatus,
};
use crate::registry::Registry;

use super::links::Links;
use crate::control::ControlLoop;

/// Efficiency estimate below which an axis raises an alarm.
pub const RHO_THRESHOLD: f64 = 0.95;
/// |c + d| estimate (N) beyond which an axis raises an alarm.
pub const BIAS_THRESHOLD: f64 = 0.5;

/// The service's outputs to its clients.
pub struct Publisher {
    pub status: watch::Sender<Arc<Status>>,
    /// The clients' copy of the mission definition in force.
    mission: watch::Sender<Arc<MissionDef>>,
    /// The clients' copy of the formation in force.
    formation: watch::Sender<Arc<FormationDef>>,
    pub faults: watch::Sender<Arc<FaultReport>>,
    pub telemetry: broadcast::Sender<Arc<Telemetry>>,
    /// When each alarm now raised was first raised (service time, s).
    alarm_since: HashMap<String, f64>,
    /// Control ticks counted over the last second: (window start, ticks then), the rate.
    rate_window: (Instant, u64),
    control_rate: f64,
    next_telemetry: Instant,
    /// The smallest separation of the boats since the mission last started (m), and the
    /// state it was seen in (a start begins it again).
    min_separation: (Option<f64>, MissionState),
}

/// What the status and fault report are made of, at one instant.
pub struct View<'a> {
    pub now: Instant,
    pub t_s: f64,
    pub state: MissionState,
    pub reason: Option<&'a str>,
    pub since_s: f64,
    pub registry: &'a Registry,
    pub links: &'a Links,
    pub control: &'a ControlLoop,
    pub roles: &'a Roles,
    pub pending: Vec<String>,
    pub vehicle_alarms: &'a [Alarm],
    pub simulated: bool,
    pub stale_s: f64,
    pub gcs_refused: u64,
    /// The boats out of the formation.
    pub out: &'a [u8],
}

impl Publisher {
    pub fn new(
        mission: MissionDef,
        formation: FormationDef,
        telemetry: broadcast::Sender<Arc<Telemetry>>,
        simulated: bool,
        now: Instant,
    ) -> Self {
        let status = Arc::new(Status::idle(simulated));
        Self {
            status: watch::channel(status).0,
            mission: watch::channel(Arc::new(mission)).0,
            formation: watch::channel(Arc::new(formation)).0,
            faults: watch::channel(Arc::new(FaultReport::default())).0,
            telemetry,
            alarm_since: HashMap::new(),
            rate_window: (now, 0),
            control_rate: 0.0,
            next_telemetry: now,
            min_separation: (None, MissionState::Idle),
        }
    }

    /// The formation as flown: the control loop's members, the boats' separation from
    /// their positions in the registry (those in the formation, while the mission is
    /// active), its smallest since the start.
    fn formation_status(&mut self, v: &View<'_>) -> FormationStatus {
        let (active, leader) = v.control.members();
        let out: Vec<u8> = v.out.to_vec();
        let plane = v.registry.plane.as_ref();
        let at: Vec<nalgebra::Vector3<f64>> = v
            .roles
            .usvs
            .iter()
            .enumerate()
            .filter(|(i, id)| active.get(*i) != Some(&false) && !out.contains(id))
            .filter_map(|(_, id)| v.registry.get(*id)?.position_ned(plane).map(|(p, _)| p))
            .collect();
        let mut sep: Option<f64> = None;
        for (i, a) in at.iter().enumerate() {
            for b in &at[i + 1..] {
                let d = (a.xy() - b.xy()).norm();
                sep = Some(sep.map_or(d, |s| s.min(d)));
            }
        }
        let (mut min, last) = self.min_separation;
        let active_state = matches!(v.state, MissionState::Running | MissionState::Holding);
        if matches!(v.state, MissionState::Preparing)
            && matches!(last, MissionState::Idle | MissionState::Stopped)
        {
            min = None;
        }
        if active_state {
            if let Some(d) = sep {
                min = Some(min.map_or(d, |m: f64| m.min(d)));
            }
        }
        self.min_separation = (min, v.state);
        FormationStatus {
            leader,
            out,
            // The control loop judges who is heard only while it runs.
            unheard: match v.state {
                MissionState::Running => v.control.unheard().collect(),
                _ => Vec::new(),
            },
            transition: v.control.in_transition(),
            pace: matches!(v.state, MissionState::Running).then(|| v.control.pace()),
            separation_m: sep,
            min_separation_m: min,
        }
    }

    /// Whether a telemetry update is due at `now` (at `rate_hz`); if so, the next one is
    /// scheduled.
    pub fn telemetry_due(&mut self, now: Instant, rate_hz: f64) -> bool {
        if now < self.next_telemetry {
            return false;
        }
        self.next_telemetry = next_telemetry_after(
            self.next_telemetry,
            now,
            Duration::from_secs_f64(1.0 / rate_hz),
        );
        true
    }

    pub fn subscribe_mission(&self) -> watch::Receiver<Arc<MissionDef>> {
        self.mission.subscribe()
    }

    pub fn subscribe_formation(&self) -> watch::Receiver<Arc<FormationDef>> {
        self.formation.subscribe()
    }

    /// The mission definition now in force, to the clients.
    pub fn publish_mission(&self, mission: &MissionDef) {
        self.mission.send_replace(Arc::new(mission.clone()));
    }

    /// The formation now in force, to the clients.
    pub fn publish_formation(&self, formation: &FormationDef) {
        self.formation.send_replace(Arc::new(formation.clone()));
    }

    pub fn send_telemetry(&self, frame: Telemetry) {
        let _ = self.telemetry.send(Arc::new(frame));
    }

    /// Publishes the status and the fault report (faults first: a client woken by the new
    /// state finds its alarm already there).
    pub fn publish(&mut self, v: &View<'_>) {
        let (w0, n0) = self.rate_window;
        let dt = v.now.duration_since(w0).as_secs_f64();
        let ticks = v.control.ticks();
        if dt >= 1.0 {
            self.control_rate = ticks.saturating_sub(n0) as f64 / dt;
            self.rate_window = (v.now, ticks);
        }
        let running = v.state == MissionState::Running;
        let status = Status {
            state: v.state,
            reason: v.reason.map(str::to_string),
            since_s: v.since_s,
            t_s: v.t_s,
            vehicles: vehicle_status(v),
            control_rate_hz: if running { self.control_rate } else { 0.0 },
            paused: v
                .control
                .paused()
                .filter(|_| running)
                .map(|(_, why)| why.clone()),
            simulated: v.simulated,
            pending: v.pending.clone(),
            gcs_refused: v.gcs_refused,
            formation: self.formation_status(v),
        };
        let report = self.fault_report(v);
        self.faults.send_replace(Arc::new(report));
        self.status.send_replace(Arc::new(status));
    }

    fn fault_report(&mut self, v: &View<'_>) -> FaultReport {
        let st = v.control.status();
        let u = &st.uav;
        let v3 = |x: nalgebra::Vector3<f64>| [x.x, x.y, x.z];
        let uav = UavFaults {
            rho_hat: v3(u.rho_hat),
            c_hat: v3(u.c_hat),
            d_hat: v3(u.d_hat),
            c_plus_d_hat: v3(u.c_hat + u.d_hat),
            rho_threshold: RHO_THRESHOLD,
            bias_threshold: BIAS_THRESHOLD,
            identifiable: v.control.uav_profile().faults_identifiable(),
        };
        let usvs = st
            .usvs
            .iter()
            .zip(&v.roles.usvs)
            .enumerate()
            .map(|(i, (s, &sysid))| UsvFaults {
                sysid,
                index: i,
                d_hat_p: [s.d_hat_p.x, s.d_hat_p.y],
                d_hat_v: v3(s.d_hat_v),
            })
            .collect();
        let mut alarms = Vec::new();
        let running = v.state == MissionState::Running;
        if running && v.roles.uav.is_some() && uav.identifiable {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                if uav.rho_hat[k] < uav.rho_threshold && uav.rho_hat[k] > 0.0 {
                    alarms.push(Alarm {
                        id: format!("uav.efficiency.{axis}"),
                        message: format!(
                            "efficiency estimate {:.3} below {:.2} on {axis}",
                            uav.rho_hat[k], uav.rho_threshold
                        ),
                        since_s: v.t_s,
                    });
                }
                if uav.c_plus_d_hat[k].abs() > uav.bias_threshold {
                    alarms.push(Alarm {
                        id: format!("uav.bias.{axis}"),
                        message: format!(
                            "bias estimate {:.3} N beyond {:.2} N on {axis}",
                            uav.c_plus_d_hat[k], uav.bias_threshold
                        ),
                        since_s: v.t_s,
                    });
                }
            }
        }
        if let (Some((_, why)), true) = (v.control.paused(), running) {
            alarms.push(Alarm {
                id: "control.paused".into(),
                message: format!("control paused, neutral commands: {why}"),
                since_s: v.t_s,
            });
        }
        let stale = Duration::from_secs_f64(v.stale_s);
        for veh in v.registry.vehicles.iter().filter(|x| x.lost) {
            alarms.push(Alarm {
                id: format!("link.{}", veh.sysid),
                message: format!(
                    "vehicle {} lost: {}",
                    veh.sysid,
                    veh.staleness(v.now, stale).unwrap_or_default()
                ),
                since_s: v.t_s,
            });
        }
        alarms.extend(v.vehicle_alarms.iter().cloned());
        // Each alarm's start is when it was first raised, not this report's time.
        let since = &mut self.alarm_since;
        since.retain(|id, _| alarms.iter().any(|a| &a.id == id));
        for a in &mut alarms {
            a.since_s = *since.entry(a.id.clone()).or_insert(a.since_s);
        }
        FaultReport { uav, usvs, alarms }
    }
}

fn vehicle_status(v: &View<'_>) -> Vec<VehicleStatus> {
    v.registry
        .vehicles
        .iter()
        .map(|veh| {
            let mode = veh
                .custom_mode
                .map(|m| crate::firmware::mode_name(veh.kind, m))
                .unwrap_or_else(|| "UNKNOWN".into());
            let pos = veh.position_ned(v.registry.plane.as_ref());
            VehicleStatus {
                sysid: veh.sysid,
                kind: veh.kind,
                index: veh.index,
                mode,
                custom_mode: veh.custom_mode.unwrap_or(0),
                armed: veh.armed,
                link: crate::model::LinkHealth {
                    refused: v.links.refusals(veh.link),
                    ..veh.link_health(v.now, v.links.is_connected(veh.link))
                },
                position_ned: pos.map(|(p, _)| [p.x, p.y, p.z]),
                yaw: veh.yaw(),
                velocity_ned: veh
                    .local
                    .map(|l| l.v)
                    .or(veh.global.map(|g| g.v))
                    .map(|v| [v.x, v.y, v.z]),
            }
        })
        .collect()
}

/// Telemetry outside Running: positions only (desired = actual, no command).
pub fn idle_telemetry(reg: &Registry, roles: &Roles, state: MissionState, t_s: f64) -> Telemetry {
    let frame_ref = reg.plane;
    let usvs = roles
        .usvs
        .iter()
        .filter_map(|&sysid| {
            let v = reg.get(sysid)?;
            let (p, _) = v.position_ned(frame_ref.as_ref())?;
            Some(UsvTelemetry {
                sysid,
                position_ned: [p.x, p.y],
                yaw: v.yaw().unwrap_or(0.0),
                desired_ned: [p.x, p.y],
                error_m: 0.0,
                command: UsvCommandTelemetry::None,
            })
        })
        .collect();
    let uav = roles.uav.and_then(|sysid| {
        let v = reg.get(sysid)?;
        let (p, _) = v.position_ned(frame_ref.as_ref())?;
        let p = [p.x, p.y, -p.z];
        Some(UavTelemetry {
            sysid,
            position: p,
            target: p,
            error: [0.0; 3],
            eps: [0.0; 3],
            path: [0.0; 3],
            funnel: [0.0; 3],
            rho_hat: [1.0; 3],
            c_plus_d_hat: [0.0; 3],
            force: [0.0; 3],
            clips: 0,
            reanchors: 0,
        })
    });
    Telemetry {
        t_s,
        state,
        usvs,
        uav,
    }
}

/// The telemetry instant after `due`, found due at `now`: on the rate's own grid, so a frame
/// sent one control tick late does not push every later one back (counted from `now`, the
/// rate falls by up to a control tick per period: 9.5 frames/s for 10 Hz at 100 Hz); a loop
/// that fell a whole period behind starts the grid afresh instead of sending a burst.
fn next_telemetry_after(due: Instant, now: Instant, period: Duration) -> Instant {
    let next = due + period;
    if next <= now {
        now + period
    } else {
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames scheduled from control ticks `tick` apart over `span`, at `rate_hz`.
    fn frames(tick: Duration, span: Duration, rate_hz: f64) -> usize {
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        let t0 = Instant::now();
        let (mut due, mut now, mut n) = (t0, t0, 0);
        while now < t0 + span {
            if now >= due {
                due = next_telemetry_after(due, now, period);
                n += 1;
            }
            now += tick;
        }
        n
    }

    #[test]
    fn telemetry_keeps_its_rate_when_the_ticks_do_not_divide_the_period() {
        // 7 ms ticks: a schedule counted from the late tick would send every 105 ms (95).
        let n = frames(Duration::from_millis(7), Duration::from_secs(10), 10.0);
        assert!((99..=101).contains(&n), "{n} frames in 10 s at 10 Hz");
        let n = frames(Duration::from_millis(10), Duration::from_secs(10), 20.0);
        assert!((199..=201).contains(&n), "{n} frames in 10 s at 20 Hz");
    }

    #[test]
    fn a_stalled_loop_does_not_burst_telemetry() {
        let period = Duration::from_millis(100);
        let t0 = Instant::now();
        let late = t0 + Duration::from_secs(2);
        let next = next_telemetry_after(t0, late, period);
        assert_eq!(next, late + period);
    }
}
