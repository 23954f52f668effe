//! The built-in plant behind the service (the embedded default): fault and disturbance
//! requests (`/sim/...`) checked, then applied inside the plant's simulation task through
//! [`PlantHandle::with_plant`].

use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::PlantHandle;
use sitl_plant::environment::{Fault, Signal};

use crate::handle::{RequestError, SimDisturbances, SimFaults};

fn invalid(field: &str, message: &str) -> RequestError {
    RequestError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

fn efficiency_ok(e: &[f64; 3]) -> bool {
    e.iter().all(|x| x.is_finite() && *x > 0.0 && *x <= 1.0)
}

/// Checks a fault request against a plant of `usvs` boats.
pub fn check_faults(f: &SimFaults, usvs: usize, uav: bool) -> Result<(), RequestError> {
    if let Some(e) = &f.uav_efficiency {
        if !uav {
            return Err(invalid("uav_efficiency", "the plant has no UAV"));
        }
        if !efficiency_ok(e) {
            return Err(invalid("uav_efficiency", "each value must be in (0, 1]"));
        }
    }
    if let Some(b) = &f.uav_bias {
        if !uav {
            return Err(invalid("uav_bias", "the plant has no UAV"));
        }
        if !b.iter().all(|x| x.is_finite() && x.abs() <= 20.0) {
            return Err(invalid(
                "uav_bias",
                "each value must be finite, |c| <= 20 N",
            ));
        }
    }
    if let Some(u) = &f.usv_efficiency {
        if u.index >= usvs {
            return Err(invalid("usv_efficiency.index", "no such USV"));
        }
        if !efficiency_ok(&u.efficiency) {
            return Err(invalid(
                "usv_efficiency.efficiency",
                "each value must be in (0, 1]",
            ));
        }
    }
    if let Some(t) = f.onset_s {
        if !(t.is_finite() && t >= 0.0) {
            return Err(invalid("onset_s", "must be finite and >= 0"));
        }
    }
    Ok(())
}

/// Checks a disturbance request.
pub fn check_disturbances(d: &SimDisturbances) -> Result<(), RequestError> {
    if let Some(c) = &d.current {
        if !c.iter().all(|x| x.is_finite() && x.abs() <= 5.0) {
            return Err(invalid(
                "current",
                "each value must be finite, |v| <= 5 m/s",
            ));
        }
    }
    if let Some(w) = &d.wind {
        if !w.iter().all(|x| x.is_finite() && x.abs() <= 20.0) {
            return Err(invalid("wind", "each value must be finite, |F| <= 20 N"));
        }
    }
    if let Some(f) = &d.usv_force {
        if !f.iter().all(|x| x.is_finite() && x.abs() <= 200.0) {
            return Err(invalid(
                "usv_force",
                "each value must be finite, |F| <= 200",
            ));
        }
    }
    Ok(())
}

/// Applies checked faults.
pub async fn apply_faults(plant: &PlantHandle, f: SimFaults) -> Result<(), RequestError> {
    plant
        .with_plant(move |p| {
            let onset = f.onset_s.unwrap_or(p.time());
            if let Some(uav) = p.world.uav.as_mut() {
                if let Some(e) = f.uav_efficiency {
                    uav.faults.efficiency = Fault::new(Vector3::from(e), onset);
                }
                if let Some(b) = f.uav_bias {
                    uav.faults.bias = Fault::new(Vector3::from(b), onset);
                }
            }
            if let Some(u) = f.usv_efficiency {
                if let Some(usv) = p.world.usvs.get_mut(u.index) {
                    usv.faults.efficiency = Fault::new(Vector3::from(u.efficiency), onset);
                }
            }
        })
        .await
        .map_err(|_| RequestError::Unavailable)
}

/// Applies checked disturbances (constants replacing the configured signals).
pub async fn apply_disturbances(
    plant: &PlantHandle,
    d: SimDisturbances,
) -> Result<(), RequestError> {
    plant
        .with_plant(move |p| {
            if let Some(c) = d.current {
                p.world.env.current = Signal::constant(Vector2::from(c));
            }
            if let Some(w) = d.wind {
                p.world.env.wind = Signal::constant(Vector3::from(w));
            }
            if let Some(f) = d.usv_force {
                p.world.env.usv_disturbance = Signal::constant(Vector3::from(f));
            }
        })
        .await
        .map_err(|_| RequestError::Unavailable)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::handle::UsvEfficiency;

    #[test]
    fn fault_checks_name_the_field() {
        let ok = SimFaults {
            uav_efficiency: Some([1.0, 1.0, 0.8]),
            ..Default::default()
        };
        check_faults(&ok, 4, true).unwrap();
        let bad = SimFaults {
            uav_efficiency: Some([1.0, 1.0, 0.0]),
            ..Default::default()
        };
        assert!(
            matches!(check_faults(&bad, 4, true), Err(RequestError::Invalid { field, .. }) if field == "uav_efficiency")
        );
        let bad = SimFaults {
            usv_efficiency: Some(UsvEfficiency {
                index: 4,
                efficiency: [1.0; 3],
            }),
            ..Default::default()
        };
        assert!(
            matches!(check_faults(&bad, 4, true), Err(RequestError::Invalid { field, .. }) if field == "usv_efficiency.index")
        );
        let bad = SimDisturbances {
            current: Some([f64::NAN, 0.0]),
            ..Default::default()
        };
        assert!(
            matches!(check_disturbances(&bad), Err(RequestError::Invalid { field, .. }) if field == "current")
        );
    }
}
