//! The built-in plant behind the service (feature `plant`): its type. Its `/sim` requests
//! reach it through `crate::sim`, not through the service.

/// The built-in plant, when the bridge is built with it (feature `plant`).
#[cfg(feature = "plant")]
pub type Plant = std::sync::Arc<sitl_plant::autopilot::PlantHandle>;
/// Without the feature there is no plant: `Option<Plant>` is always `None`.
#[cfg(not(feature = "plant"))]
pub type Plant = std::convert::Infallible;
