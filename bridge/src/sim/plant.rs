//! The built-in plant (the embedded default) as the [`Simulator`] of `/sim` requests, checked
//! already by the [`SimFront`](super::SimFront): faults and disturbances applied inside the
//! plant's simulation task through [`PlantHandle::with_plant`], a link change to the plant's
//! link impairment ([`PlantHandle::set_link`]).

use nalgebra::{Vector2, Vector3};
use sitl_plant::autopilot::impair::{self, LinkChange, LinkTarget};
use sitl_plant::autopilot::PlantHandle;
use sitl_plant::environment::{Fault, Signal};

use super::{Applied, Simulator};
use crate::model::{
    LinkDirection, LinkJitter, LinkVehicle, RequestError, SimDisturbances, SimFaults, SimLink,
    SimRequest,
};

impl Simulator for PlantHandle {
    fn apply(&self, request: SimRequest) -> Applied<'_> {
        Box::pin(async move {
            match request {
                SimRequest::Faults(f) => apply_faults(self, f).await,
                SimRequest::Disturbances(d) => apply_disturbances(self, d).await,
                SimRequest::Link(l) => apply_link(self, &l),
            }
        })
    }
}

fn invalid(field: &str, message: &str) -> RequestError {
    RequestError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// Applies checked faults.
async fn apply_faults(plant: &PlantHandle, f: SimFaults) -> Result<(), RequestError> {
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
async fn apply_disturbances(plant: &PlantHandle, d: SimDisturbances) -> Result<(), RequestError> {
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
fn apply_link(plant: &PlantHandle, l: &SimLink) -> Result<(), RequestError> {
    let (target, change) = link_change(l);
    plant.set_link(target, &change).map_err(|e| match e {
        sitl_plant::autopilot::PlantError::Link(b) => invalid(b.field, &b.message),
        _ => RequestError::Unavailable,
    })
}
