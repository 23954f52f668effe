//! The flight envelope every vehicle must stay in while the mission runs, checked from the
//! bridge (the control law is not changed, it is guarded):
//!
//! * geofence (`[geofence]`): horizontal distance from the mission plane's origin within
//!   `radius_m`, height above the vehicle's own origin below `ceiling_m`;
//! * divergence guard (`[failsafe]`): the controller's tracking error (a boat's formation
//!   error |e_p|, the copter's |e|) within its bound once the vehicle has formed up (its
//!   error within `formed_m`) in the run (a boat's error is from its slot as it moves, along
//!   a formation change too: the guard judges the transition, not the final slot); a boat
//!   out of the formation (lost, rejoining) is not judged; the copter, whose target is the
//!   boats' centre, is judged once every judged boat has formed up and then it has; the
//!   copter's funnel width within the same bound once it has been (re-anchored
//!   around a growing error, the funnel would keep any error "inside"); no more than
//!   `max_reanchors` funnel re-anchors within `reanchor_window_s`; the speed within the
//!   vehicle's bound.
//!
//! A breach is a [`Violation`] naming the vehicle and the bound; the run holds on it (boats
//! HOLD, the copter `uav_breach`). The guard restarts with every entry into running.

use std::collections::VecDeque;

use controller::status::FormationStatus;
use tokio::time::{Duration, Instant};

use crate::config::{FailsafeConfig, GeofenceConfig};
use crate::mission::plan::Roles;
use crate::mission::watch::Violation;
use crate::registry::Registry;

/// The guard of one run (from one entry into running to the next).
#[derive(Debug, Clone)]
pub struct Guard {
    /// The control steps taken when the run began: the controller's status counts only
    /// after a step of this run.
    ticks_at_entry: u64,
    /// The boats in formation order, with whether each has formed up in this run.
    usvs: Vec<u8>,
    usv_inside: Vec<bool>,
    uav_inside: bool,
    /// The copter's funnel has been within its error bound in this run.
    funnel_inside: bool,
    /// (when, re-anchors so far) over the last window.
    reanchors: VecDeque<(Instant, u64)>,
}

fn violation(sysid: u8, what: &str, message: String) -> Violation {
    Violation {
        sysid,
        id: format!("vehicle.{sysid}.{what}"),
        message: format!("vehicle {sysid}: {message}"),
    }
}

impl Guard {
    /// A guard for a run of the boats `usvs` (formation order) starting after `ticks` control
    /// steps.
    pub fn new(usvs: &[u8], ticks: u64) -> Self {
        Self {
            ticks_at_entry: ticks,
            usvs: usvs.to_vec(),
            usv_inside: vec![false; usvs.len()],
            uav_inside: false,
            funnel_inside: false,
            reanchors: VecDeque::new(),
        }
    }

    /// Boat `sysid` rejoined the formation: judged again once it has formed up.
    pub fn rejoined(&mut self, sysid: u8) {
        if let Some(i) = self.usvs.iter().position(|s| *s == sysid) {
            self.usv_inside[i] = false;
        }
    }

    /// The first breach of the envelope, if any: the registry's latest positions and
    /// velocities, and the controller's `status` after `ticks` steps; the boats `out` of the
    /// formation are not judged on their error.
    #[allow(clippy::too_many_arguments)] // one call per housekeeping tick; a struct would only rename them
    pub fn check(
        &mut self,
        roles: &Roles,
        out: &[u8],
        reg: &Registry,
        status: &FormationStatus,
        ticks: u64,
        fence: &GeofenceConfig,
        fs: &FailsafeConfig,
        now: Instant,
    ) -> Option<Violation> {
        if fence.enabled {
            if let Some(v) = geofence(roles, reg, fence) {
                return Some(v);
            }
        }
        if let Some(v) = speed(roles, reg, fs) {
            return Some(v);
        }
        if ticks <= self.ticks_at_entry {
            return None;
        }
        let mut boats_formed = true;
        for (i, &sysid) in roles.usvs.iter().enumerate() {
            if !roles.commands(sysid) || out.contains(&sysid) {
                continue;
            }
            let (Some(s), Some(inside)) = (status.usvs.get(i), self.usv_inside.get_mut(i)) else {
                continue;
            };
            let bounds = (fs.formed_m, fs.usv_max_error_m);
            if let Some(v) = error(sysid, s.e_p.norm(), bounds, inside) {
                return Some(v);
            }
            boats_formed &= *inside;
        }
        let sysid = roles.uav?;
        let u = &status.uav;
        // The copter's target is the boats' centre: while a boat forms up (at the start, after
        // a resume, on a rejoin) that centre moves as fast as the boat, and the copter's error
        // says nothing of the law yet. It is judged (only its error's finiteness before) from
        // the step every judged boat has formed up on.
        let bounds = if boats_formed {
            (fs.formed_m, fs.uav_max_error_m)
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        if let Some(v) = error(sysid, u.e.norm(), bounds, &mut self.uav_inside) {
            return Some(v);
        }
        // A funnel re-anchored wider and wider keeps any error "inside": its width is held
        // to the same bound as the error.
        let width = u.funnel.amax();
        if width > fs.uav_max_error_m && self.funnel_inside && boats_formed {
            return Some(violation(
                sysid,
                "funnel",
                format!(
                    "funnel {width:.1} m wide, beyond the bound {:.1} m (re-anchored around a growing error)",
                    fs.uav_max_error_m
                ),
            ));
        }
        self.funnel_inside |= boats_formed && width.is_finite() && width <= fs.uav_max_error_m;
        let window = Duration::from_secs_f64(fs.reanchor_window_s);
        self.reanchors.push_back((now, u.reanchors));
        while self
            .reanchors
            .front()
            .is_some_and(|(at, _)| now.duration_since(*at) > window)
        {
            self.reanchors.pop_front();
        }
        let first = self.reanchors.front().map_or(u.reanchors, |(_, n)| *n);
        let recent = u.reanchors.saturating_sub(first);
        if recent > fs.max_reanchors {
            return Some(violation(
                sysid,
                "reanchors",
                format!(
                    "{recent} funnel re-anchors within {:.0} s, beyond {} (the law no longer holds it)",
                    fs.reanchor_window_s, fs.max_reanchors
                ),
            ));
        }
        None
    }
}

/// A tracking error beyond `bound` once the vehicle has formed up (`inside`: its error has
/// been within `formed`). `bounds` = (formed, bound).
fn error(sysid: u8, e: f64, bounds: (f64, f64), inside: &mut bool) -> Option<Violation> {
    let (formed, bound) = bounds;
    if !e.is_finite() {
        return Some(violation(
            sysid,
            "error",
            "tracking error not finite".into(),
        ));
    }
    *inside |= e <= formed;
    if e <= bound {
        return None;
    }
    (*inside).then(|| {
        violation(
            sysid,
            "error",
            format!("tracking error {e:.1} m, beyond the bound {bound:.1} m"),
        )
    })
}

/// The vehicles of `roles` (boats, then the copter) in `reg`, not lost.
fn members<'a>(
    roles: &'a Roles,
    reg: &'a Registry,
) -> impl Iterator<Item = &'a crate::registry::Vehicle> + 'a {
    roles
        .usvs
        .iter()
        .chain(roles.uav.iter())
        .filter_map(|id| reg.get(*id))
        .filter(|v| !v.lost)
}

fn geofence(roles: &Roles, reg: &Registry, fence: &GeofenceConfig) -> Option<Violation> {
    for v in members(roles, reg) {
        let (r, h) = crate::mission::fence::position(v, reg.plane.as_ref());
        if let Some(r) = r {
            if r > fence.radius_m {
                return Some(violation(
                    v.sysid,
                    "geofence",
                    format!(
                        "{r:.0} m from the origin, beyond the geofence radius {:.0} m",
                        fence.radius_m
                    ),
                ));
            }
        }
        if let Some(h) = h.filter(|h| *h > fence.ceiling_m) {
            return Some(violation(
                v.sysid,
                "ceiling",
                format!(
                    "at {h:.1} m, above the geofence ceiling {:.1} m",
                    fence.ceiling_m
                ),
            ));
        }
    }
    None
}

fn speed(roles: &Roles, reg: &Registry, fs: &FailsafeConfig) -> Option<Violation> {
    for v in members(roles, reg) {
        let Some(l) = v.local else { continue };
        let uav = roles.is_uav(v.sysid);
        let (s, bound) = if uav {
            (l.v.norm(), fs.uav_max_speed_m_s)
        } else {
            (l.v.xy().norm(), fs.usv_max_speed_m_s)
        };
        if s > bound {
            return Some(violation(
                v.sysid,
                "speed",
                format!("speed {s:.1} m/s, beyond the bound {bound:.1} m/s"),
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::VehicleKind;
    use crate::registry::{LocalSample, Vehicle};
    use nalgebra::Vector3;

    fn roles() -> Roles {
        Roles {
            usvs: vec![1],
            uav: Some(5),
            external_leader: false,
        }
    }

    fn registry() -> Registry {
        let mut reg = Registry::new(None);
        reg.add(Vehicle::new(1, VehicleKind::Usv, Some(0), 0, "a".into()));
        reg.add(Vehicle::new(5, VehicleKind::Uav, None, 0, "a".into()));
        reg
    }

    fn status(usv_e: f64, uav_e: f64, reanchors: u64) -> FormationStatus {
        let mut s = FormationStatus {
            usvs: vec![Default::default()],
            uav: Default::default(),
        };
        s.usvs[0].e_p.x = usv_e;
        s.uav.e.z = uav_e;
        s.uav.reanchors = reanchors;
        s
    }

    #[tokio::test(start_paused = true)]
    async fn an_error_counts_once_inside_and_reanchors_by_their_rate() {
        let fs = FailsafeConfig {
            max_reanchors: 5,
            ..FailsafeConfig::default()
        };
        let fence = GeofenceConfig::default();
        let reg = registry();
        let mut g = Guard::new(&[1], 10);
        let now = Instant::now();
        // The status before a step of this run is not looked at.
        let far = status(100.0, 0.0, 0);
        assert_eq!(
            g.check(&roles(), &[], &reg, &far, 10, &fence, &fs, now),
            None
        );
        // Converging from far: not a divergence.
        assert_eq!(
            g.check(&roles(), &[], &reg, &far, 11, &fence, &fs, now),
            None
        );
        // The copter far from a centre that moves while the boat forms up: not judged yet.
        let forming = status(fs.formed_m + 0.5, fs.uav_max_error_m + 1.0, 0);
        assert_eq!(
            g.check(&roles(), &[], &reg, &forming, 12, &fence, &fs, now),
            None
        );
        let ok = status(1.0, 0.5, 0);
        assert_eq!(
            g.check(&roles(), &[], &reg, &ok, 12, &fence, &fs, now),
            None
        );
        let away = status(1.0, fs.uav_max_error_m + 1.0, 0);
        let v = g
            .check(&roles(), &[], &reg, &away, 13, &fence, &fs, now)
            .unwrap();
        assert_eq!(v.id, "vehicle.5.error");
        let bound = format!("beyond the bound {:.1} m", fs.uav_max_error_m);
        assert!(v.message.contains(&bound), "{}", v.message);
        let mut g = Guard::new(&[1], 0);
        let mut t = now;
        // Re-anchors at 1 Hz: within the window's count, then beyond it.
        let mut got = None;
        for k in 0..20u64 {
            t += Duration::from_millis(500);
            got = g.check(
                &roles(),
                &[],
                &reg,
                &status(1.0, 0.5, k / 2),
                1 + k,
                &fence,
                &fs,
                t,
            );
            if got.is_some() {
                break;
            }
        }
        let v = got.expect("a re-anchor every second breaches 5 per 10 s");
        assert_eq!(v.id, "vehicle.5.reanchors");
    }

    #[tokio::test(start_paused = true)]
    async fn the_geofence_ceiling_and_speed_name_the_vehicle_and_the_bound() {
        let fs = FailsafeConfig::default();
        let fence = GeofenceConfig::default();
        let mut reg = registry();
        let now = Instant::now();
        let c = reg.get_mut(5).unwrap();
        c.local = Some(LocalSample {
            at: now,
            p: Vector3::new(0.0, 0.0, -(fence.ceiling_m + 5.0)),
            v: Vector3::zeros(),
        });
        let mut g = Guard::new(&[1], 0);
        let ok = status(0.0, 0.0, 0);
        let v = g
            .check(&roles(), &[], &reg, &ok, 0, &fence, &fs, now)
            .unwrap();
        assert_eq!(v.id, "vehicle.5.ceiling");
        assert!(v.message.contains("ceiling 30.0 m"), "{}", v.message);
        let c = reg.get_mut(5).unwrap();
        c.local = Some(LocalSample {
            at: now,
            p: Vector3::zeros(),
            v: Vector3::new(0.0, 0.0, 80.0),
        });
        let v = g
            .check(&roles(), &[], &reg, &ok, 0, &fence, &fs, now)
            .unwrap();
        assert_eq!(v.id, "vehicle.5.speed");
        assert!(v.message.contains("80.0 m/s"), "{}", v.message);
    }
}
