//! # The geofence, as ArduPilot's `AC_Fence` keeps it
//!
//! Both vehicles share the library (`libraries/AC_Fence/AC_Fence.cpp`); what each vehicle
//! does about a breach lives in `vehicle::fence`. This module is the library's state and its
//! checks, pure and driven by the caller's clock:
//!
//! * [`FenceParams`]: FENCE_ENABLE, FENCE_TYPE (bits [`ALT_MAX`] 1, [`CIRCLE`] 2,
//!   [`POLYGON`] 4, [`ALT_MIN`] 8), FENCE_RADIUS, FENCE_MARGIN, FENCE_ALT_MAX, FENCE_ALT_MIN,
//!   FENCE_ACTION, read from the parameter table.
//! * [`Fence::update`] (10 Hz, `AC_Fence::update`): a change of FENCE_ENABLE enables every
//!   configured fence but the floor (or none); a disable through the parameter keeps the
//!   breaches it had, as the firmware does.
//! * [`Fence::check`] (`AC_Fence::check`): the circle about home and the altitude limits
//!   relative to home. A breach is new once: it is reported again only 20 m further out
//!   (the backup fence, `AC_FENCE_*_BACKUP_DISTANCE`) or after coming back inside. For 10 s
//!   after [`Fence::manual_recovery_start`] (every mode change while breached) no breach is
//!   new. The floor enables itself once above FENCE_ALT_MIN + FENCE_MARGIN.
//! * [`Fence::pre_arm_failure`] (`AC_Fence::pre_arm_check`): the reason arming is refused.
//! * [`Fence::destination_allowed`] (`check_destination_within_fence`): whether a guided
//!   destination lies inside.
//!
//! No polygon can be uploaded to the plant (it has no mission protocol), so the polygon
//! fence is never present, as on a firmware without stored polygon points.

/// FENCE_TYPE bit: maximum altitude above home.
pub const ALT_MAX: u8 = 1;
/// FENCE_TYPE bit: the circle of FENCE_RADIUS about home.
pub const CIRCLE: u8 = 2;
/// FENCE_TYPE bit: inclusion and exclusion polygons and circles.
pub const POLYGON: u8 = 4;
/// FENCE_TYPE bit: minimum altitude above home (the floor).
pub const ALT_MIN: u8 = 8;

/// Beyond this distance outside a fence the firmware gives up returning (Copter lands,
/// Rover holds): `AC_FENCE_GIVE_UP_DISTANCE`, m.
pub const GIVE_UP_DISTANCE_M: f64 = 100.0;
/// After a breach, the fence is re-created this much further out (m).
const BACKUP_DISTANCE_M: f64 = 20.0;
/// How long after a mode change during a breach new breaches are ignored (s).
const MANUAL_RECOVERY_S: f64 = 10.0;

/// The fence parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FenceParams {
    pub enable: bool,
    /// FENCE_TYPE, as the vehicle reads it.
    pub types: u8,
    pub radius_m: f64,
    pub margin_m: f64,
    pub alt_max_m: f64,
    pub alt_min_m: f64,
    pub action: u8,
}

/// What the fence reports in FENCE_STATUS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FenceReport {
    /// Fences breached now (FENCE_TYPE bits).
    pub breached: u8,
    pub breach_count: u16,
    /// When the last breach began (ms since boot).
    pub breach_time_ms: u32,
}

/// One vehicle's fence state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Fence {
    /// FENCE_ENABLE as last applied by [`Fence::update`].
    last_enable: bool,
    /// Enabled fences (bits).
    enabled: u8,
    /// Breached fences (bits).
    breached: u8,
    circle_backup_m: f64,
    alt_max_backup_m: f64,
    alt_min_backup_m: f64,
    circle_breach_m: f64,
    alt_max_breach_m: f64,
    alt_min_breach_m: f64,
    recovery_since: Option<f64>,
    breach_count: u16,
    breach_time_s: f64,
}

/// The fences that can be present: configured ones, the polygon never (none uploaded).
fn present(p: &FenceParams) -> u8 {
    p.types & (CIRCLE | ALT_MIN | ALT_MAX)
}

/// "Circle fence", "Max Alt and Circle fences", ... as `AC_Fence::get_fence_names` words it.
pub fn names(fences: u8) -> String {
    const NAMES: [&str; 4] = ["Max Alt", "Circle", "Polygon", "Min Alt"];
    let picked: Vec<&str> = (0..4)
        .filter(|i| fences & (1 << i) != 0)
        .map(|i| NAMES[i])
        .collect();
    let mut s = String::new();
    for (k, name) in picked.iter().enumerate() {
        if k > 0 {
            s.push_str(if k + 1 == picked.len() { " and " } else { ", " });
        }
        s.push_str(name);
    }
    s.push_str(if picked.len() > 1 {
        " fences"
    } else {
        " fence"
    });
    s
}

impl Fence {
    /// Applies a change of FENCE_ENABLE (the firmware's 10 Hz `update`).
    pub fn update(&mut self, p: &FenceParams) {
        if p.enable != self.last_enable {
            self.last_enable = p.enable;
            self.enabled = if p.enable { p.types & !ALT_MIN } else { 0 };
        }
    }

    /// The enabled fences that are present.
    pub fn enabled_fences(&self, p: &FenceParams) -> u8 {
        self.enabled & present(p)
    }

    /// Fences breached now.
    pub fn breaches(&self) -> u8 {
        self.breached
    }

    /// Whether any fence is enabled (FENCE_STATUS is sent only then).
    pub fn active(&self, p: &FenceParams) -> bool {
        self.enabled != 0 && present(p) != 0
    }

    /// FENCE_STATUS's content.
    pub fn report(&self) -> FenceReport {
        FenceReport {
            breached: self.breached,
            breach_count: self.breach_count,
            breach_time_ms: (self.breach_time_s.max(0.0) * 1000.0) as u32,
        }
    }

    /// Checks the fences at `t` for a vehicle `rel` from home (north, east, up; `None`
    /// without a home); `floor_off` disables the floor (a copter landing, landed or
    /// disarmed). Returns the new breaches and whether a breach was recorded from none
    /// (FENCE_STATUS is sent then).
    pub fn check(
        &mut self,
        t: f64,
        p: &FenceParams,
        rel: Option<nalgebra::Vector3<f64>>,
        floor_off: bool,
    ) -> (u8, bool) {
        self.breached &= p.types;
        if floor_off {
            self.breached &= !ALT_MIN;
            self.enabled &= !ALT_MIN;
        }
        if (self.enabled == 0 && p.types & ALT_MIN == 0) || p.types == 0 {
            return (0, false);
        }
        let Some(rel) = rel else { return (0, false) };
        let before = self.breached;
        let enabled = self.enabled_fences(p);
        let mut new = 0;
        let up = rel.z;
        if enabled & ALT_MAX != 0 {
            self.alt_max_breach_m = up - p.alt_max_m;
            if up >= p.alt_max_m {
                if self.breached & ALT_MAX == 0
                    || (self.alt_max_backup_m != 0.0 && up >= self.alt_max_backup_m)
                {
                    self.record(t, ALT_MAX);
                    self.alt_max_backup_m = up + BACKUP_DISTANCE_M;
                    new |= ALT_MAX;
                }
            } else if self.breached & ALT_MAX != 0 {
                self.breached &= !ALT_MAX;
                self.alt_max_backup_m = 0.0;
            }
        }
        if enabled & ALT_MIN != 0 {
            self.alt_min_breach_m = p.alt_min_m - up;
            if up <= p.alt_min_m {
                if self.breached & ALT_MIN == 0
                    || (self.alt_min_backup_m != 0.0 && up <= self.alt_min_backup_m)
                {
                    self.record(t, ALT_MIN);
                    self.alt_min_backup_m = up - BACKUP_DISTANCE_M;
                    new |= ALT_MIN;
                }
            } else if self.breached & ALT_MIN != 0 {
                self.breached &= !ALT_MIN;
                self.alt_min_backup_m = 0.0;
            }
        }
        // The floor enables itself once the vehicle is above it by the margin.
        if !floor_off
            && p.types & ALT_MIN != 0
            && self.enabled & ALT_MIN == 0
            && p.enable
            && up >= p.alt_min_m + p.margin_m
        {
            self.enabled |= ALT_MIN;
        }
        if enabled & CIRCLE != 0 {
            let d = rel.xy().norm();
            self.circle_breach_m = d - p.radius_m;
            if d >= p.radius_m {
                if self.breached & CIRCLE == 0
                    || (self.circle_backup_m != 0.0 && d >= self.circle_backup_m)
                {
                    self.record(t, CIRCLE);
                    self.circle_backup_m = d + BACKUP_DISTANCE_M;
                    new |= CIRCLE;
                }
            } else if self.breached & CIRCLE != 0 {
                self.breached &= !CIRCLE;
                self.circle_backup_m = 0.0;
            }
        }
        let fresh = before == 0 && self.breached != 0;
        if let Some(since) = self.recovery_since {
            if t - since < MANUAL_RECOVERY_S {
                return (0, fresh);
            }
            self.recovery_since = None;
        }
        (new, fresh)
    }

    fn record(&mut self, t: f64, fence: u8) {
        if self.breached == 0 {
            self.breach_time_s = t;
        }
        self.breach_count = self.breach_count.saturating_add(1).min(65500);
        self.breached |= fence;
    }

    /// How far outside `fences` the vehicle was at the last check (m; negative inside).
    pub fn breach_distance(&self, p: &FenceParams, fences: u8) -> f64 {
        let fences = fences & present(p);
        let mut d = f64::MIN;
        if fences & ALT_MAX != 0 {
            d = d.max(self.alt_max_breach_m);
        }
        if fences & ALT_MIN != 0 {
            d = d.max(self.alt_min_breach_m);
        }
        if fences & CIRCLE != 0 {
            d = d.max(self.circle_breach_m);
        }
        d
    }

    /// A mode change: while breached, new breaches are ignored for 10 s. Returns whether
    /// that started ("Manual recovery started").
    pub fn manual_recovery_start(&mut self, t: f64) -> bool {
        if self.breached == 0 {
            return false;
        }
        self.recovery_since = Some(t);
        true
    }

    /// Why arming is refused, `None` if the fence allows it; `home` tells whether the vehicle
    /// has a position relative to home.
    pub fn pre_arm_failure(&self, p: &FenceParams, home: bool) -> Option<String> {
        if p.enable && present(p) == 0 {
            return Some("Fences enabled, but none selected".into());
        }
        if !p.enable || p.types == 0 {
            return None;
        }
        if p.types & (CIRCLE | POLYGON) != 0 && !home {
            return Some("Fence requires position".into());
        }
        let reason = if p.radius_m < 0.0 {
            "Invalid Circle FENCE_RADIUS value".to_owned()
        } else if p.radius_m < p.margin_m {
            "Circle FENCE_MARGIN is greater than FENCE_RADIUS".to_owned()
        } else if p.alt_max_m < 0.0 {
            "Invalid FENCE_ALT_MAX value".to_owned()
        } else if p.alt_min_m < -100.0 {
            "Invalid FENCE_ALT_MIN value".to_owned()
        } else if self.breached != 0 {
            format!("Vehicle breaching {}", names(self.breached))
        } else if p.margin_m < 0.0 {
            "Invalid FENCE_MARGIN value".to_owned()
        } else if p.alt_max_m < p.alt_min_m {
            "FENCE_ALT_MAX < FENCE_ALT_MIN".to_owned()
        } else if p.alt_max_m - p.alt_min_m <= 2.0 * p.margin_m {
            "FENCE_MARGIN too big".to_owned()
        } else {
            return None;
        };
        Some(reason)
    }

    /// Whether a destination `rel` from home (north, east, up) is inside the enabled fences.
    pub fn destination_allowed(&self, p: &FenceParams, rel: nalgebra::Vector3<f64>) -> bool {
        let enabled = self.enabled_fences(p);
        !((enabled & ALT_MAX != 0 && rel.z > p.alt_max_m)
            || (enabled & ALT_MIN != 0 && rel.z < p.alt_min_m)
            || (enabled & CIRCLE != 0 && rel.xy().norm() > p.radius_m))
    }

    /// The highest altitude RTL may climb to (m above home): FENCE_ALT_MAX less the margin
    /// when the altitude fence is enabled.
    pub fn safe_alt_max(&self, p: &FenceParams) -> Option<f64> {
        (self.enabled_fences(p) & ALT_MAX != 0).then_some(p.alt_max_m - p.margin_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn params() -> FenceParams {
        FenceParams {
            enable: true,
            types: ALT_MAX | CIRCLE | POLYGON,
            radius_m: 50.0,
            margin_m: 2.0,
            alt_max_m: 100.0,
            alt_min_m: -10.0,
            action: 1,
        }
    }

    #[test]
    fn names_like_the_firmware() {
        assert_eq!(names(CIRCLE), "Circle fence");
        assert_eq!(names(ALT_MAX | CIRCLE), "Max Alt and Circle fences");
        assert_eq!(
            names(ALT_MAX | CIRCLE | ALT_MIN),
            "Max Alt, Circle and Min Alt fences"
        );
    }

    #[test]
    fn a_breach_is_new_once_then_20_m_further_or_after_coming_back() {
        let p = params();
        let mut f = Fence::default();
        f.update(&p);
        let at = |n: f64| Some(Vector3::new(n, 0.0, 10.0));
        assert_eq!(f.check(0.0, &p, at(49.0), false).0, 0);
        assert_eq!(f.check(0.1, &p, at(51.0), false), (CIRCLE, true));
        assert_eq!(f.check(0.2, &p, at(60.0), false).0, 0);
        assert_eq!(f.check(0.3, &p, at(71.5), false).0, CIRCLE, "backup fence");
        assert_eq!(f.check(0.4, &p, at(40.0), false).0, 0);
        assert_eq!(f.breaches(), 0);
        assert_eq!(f.check(0.5, &p, at(55.0), false).0, CIRCLE);
        // A mode change while breached: 10 s without new breaches.
        assert!(f.manual_recovery_start(1.0));
        assert_eq!(f.check(1.1, &p, at(40.0), false).0, 0);
        assert_eq!(f.check(1.2, &p, at(55.0), false).0, 0);
        assert_eq!(
            f.check(11.5, &p, at(56.0), false).0,
            0,
            "still the old breach"
        );
        assert!((f.breach_distance(&p, CIRCLE) - 6.0).abs() < 1e-9);
    }

    #[test]
    fn disabling_through_the_parameter_keeps_the_breach() {
        let mut p = params();
        let mut f = Fence::default();
        f.update(&p);
        let out = Some(Vector3::new(60.0, 0.0, 5.0));
        assert_eq!(f.check(0.0, &p, out, false).0, CIRCLE);
        p.enable = false;
        f.update(&p);
        assert_eq!(f.check(0.1, &p, out, false).0, 0);
        p.enable = true;
        f.update(&p);
        assert_eq!(f.check(0.2, &p, out, false).0, 0, "not new again");
        assert_eq!(
            f.pre_arm_failure(&p, true).as_deref(),
            Some("Vehicle breaching Circle fence")
        );
        assert_eq!(
            Fence::default().pre_arm_failure(&p, false).as_deref(),
            Some("Fence requires position")
        );
    }

    #[test]
    fn the_ceiling_and_the_floor() {
        let mut p = params();
        p.types = ALT_MAX | CIRCLE | ALT_MIN;
        p.alt_min_m = 5.0;
        let mut f = Fence::default();
        f.update(&p);
        let up = |z: f64| Some(Vector3::new(0.0, 0.0, z));
        assert_eq!(f.enabled_fences(&p), ALT_MAX | CIRCLE, "the floor waits");
        assert_eq!(f.check(0.0, &p, up(4.0), false).0, 0);
        assert_eq!(f.check(0.1, &p, up(8.0), false).0, 0);
        assert_eq!(f.enabled_fences(&p) & ALT_MIN, ALT_MIN, "above 5 + 2 m: on");
        assert_eq!(f.check(0.2, &p, up(4.5), false).0, ALT_MIN);
        assert_eq!(f.check(0.3, &p, up(101.0), false).0, ALT_MAX);
        assert!((f.breach_distance(&p, ALT_MAX) - 1.0).abs() < 1e-9);
        assert_eq!(names(f.breaches()), "Max Alt fence");
        assert_eq!(f.check(0.35, &p, up(4.0), false).0, ALT_MIN);
        // Landed (or landing, or disarmed) the floor is off and its breach forgotten.
        f.check(0.4, &p, up(4.0), true);
        assert_eq!(f.breaches(), 0);
        assert_eq!(f.enabled_fences(&p) & ALT_MIN, 0);
    }

    #[test]
    fn destinations_outside_are_refused() {
        let p = params();
        let mut f = Fence::default();
        assert!(
            f.destination_allowed(&p, Vector3::new(80.0, 0.0, 5.0)),
            "not enabled"
        );
        f.update(&p);
        assert!(!f.destination_allowed(&p, Vector3::new(80.0, 0.0, 5.0)));
        assert!(!f.destination_allowed(&p, Vector3::new(0.0, 0.0, 120.0)));
        assert!(f.destination_allowed(&p, Vector3::new(30.0, 30.0, 50.0)));
        assert_eq!(f.safe_alt_max(&p), Some(98.0));
    }
}
