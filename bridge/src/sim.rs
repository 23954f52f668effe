//! The built-in plant behind the service (the embedded default): fault, disturbance and link
//! requests (`/sim/...`), their values checked by `crate::validate`, applied inside the
//! plant's simulation task through [`PlantHandle::with_plant`] (faults, disturbances) or to
//! the plant's link impairment ([`PlantHandle::set_link`]).

use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::impair::{self, LinkChange, LinkTarget};
use sitl_plant::autopilot::PlantHandle;
use sitl_plant::environment::{Fault, Signal};

use crate::model::{
    LinkDirection, LinkJitter, LinkVehicle, RequestError, SimDisturbances, SimFaults, SimLink,
};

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

/// The plant's form of a link request.
fn link_change(l: &SimLink) -> (LinkTarget, LinkChange) {
    let target = match l.vehicle {
        LinkVehicle::Sysid(id) => LinkTarget::Sysid(id),
        LinkVehicle::All(_) => LinkTarget::All(impair::AllVehicles::All),
    };
    let change = LinkChange {
        direction: match l.direction {
            LinkDirection::Both => impair::Direction::Both,
            LinkDirection::Uplink => impair::Direction::Uplink,
            LinkDirection::Downlink => impair::Direction::Downlink,
        },
        loss: l.loss,
        delay_ms: l.delay_ms,
        jitter_ms: l.jitter_ms,
        jitter: l.jitter.map(|j| match j {
            LinkJitter::Uniform => impair::Jitter::Uniform,
            LinkJitter::Normal => impair::Jitter::Normal,
        }),
        duplicate: l.duplicate,
        reorder: l.reorder,
        corrupt: l.corrupt,
        cut_s: l.cut_s,
    };
    (target, change)
}

/// Applies a checked link change from now on.
pub fn apply_link(plant: &PlantHandle, l: &SimLink) -> Result<(), RequestError> {
    let (target, change) = link_change(l);
    plant.set_link(target, &change).map_err(|e| match e {
        sitl_plant::autopilot::PlantError::Link(b) => invalid(b.field, &b.message),
        _ => RequestError::Unavailable,
    })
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
