//! The built-in plant behind the service (feature `plant`): its type, and how a `/sim`
//! request reaches it without the mission task waiting for it.

/// The built-in plant, when the bridge is built with it (feature `plant`).
#[cfg(feature = "plant")]
pub type Plant = std::sync::Arc<sitl_plant::autopilot::PlantHandle>;
/// Without the feature there is no plant: `Option<Plant>` is always `None`.
#[cfg(not(feature = "plant"))]
pub type Plant = std::convert::Infallible;

/// A request to the plant: checked by `f` here, applied in a task of its own (the mission
/// task never waits for the plant), answered on `reply`.
#[cfg(feature = "plant")]
pub fn sim_request<F, Fut>(
    plant: Option<&Plant>,
    reply: tokio::sync::oneshot::Sender<Result<(), crate::model::RequestError>>,
    f: F,
) where
    F: FnOnce(Plant) -> Result<Fut, crate::model::RequestError>,
    Fut: std::future::Future<Output = Result<(), crate::model::RequestError>> + Send + 'static,
{
    use crate::model::RequestError;
    let Some(plant) = plant.cloned() else {
        let _ = reply.send(Err(RequestError::NotSimulated));
        return;
    };
    match f(plant) {
        Err(e) => {
            let _ = reply.send(Err(e));
        }
        Ok(fut) => {
            tokio::spawn(async move {
                let _ = reply.send(fut.await);
            });
        }
    }
}
