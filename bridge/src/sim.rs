//! The built-in plant behind the service (the embedded default): fault and disturbance
//! requests (`/sim/...`), their values checked by `crate::validate`, applied inside the
//! plant's simulation task through [`PlantHandle::with_plant`].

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

/// Checks that a fault request (its values already checked by `crate::validate`) targets
/// vehicles the plant has.
pub fn check_targets(f: &SimFaults, uav: bool) -> Result<(), RequestError> {
    if !uav {
        if f.uav_efficiency.is_some() {
            return Err(invalid("uav_efficiency", "the plant has no UAV"));
        }
        if f.uav_bias.is_some() {
            return Err(invalid("uav_bias", "the plant has no UAV"));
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

    #[test]
    fn uav_faults_need_a_uav() {
        let f = SimFaults {
            uav_bias: Some([0.0, 0.0, 1.0]),
            ..Default::default()
        };
        check_targets(&f, true).unwrap();
        assert!(
            matches!(check_targets(&f, false), Err(RequestError::Invalid { field, .. }) if field == "uav_bias")
        );
        check_targets(&SimFaults::default(), false).unwrap();
    }
}
