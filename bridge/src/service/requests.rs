//! Client requests: each one checked (bad values -> `Invalid` naming the field, nothing
//! changes; wrong state -> `Conflict`; `/sim` without the built-in plant -> `NotSimulated`),
//! then applied by the mission task.

use std::sync::Arc;

use crate::handle::{MissionState, Request, RequestError};
use crate::mission::state::{self, Event};
use crate::{sim, validate};

use super::control::build_formation;
use super::core::Core;

fn conflict(state: MissionState, message: impl Into<String>) -> RequestError {
    RequestError::Conflict {
        state,
        message: message.into(),
    }
}

fn invalid((field, message): validate::Invalid) -> RequestError {
    RequestError::Invalid { field, message }
}

impl Core {
    fn allowed(&self, event: Event) -> Result<(), RequestError> {
        state::next(self.state, event)
            .map(|_| ())
            .map_err(|why| conflict(self.state, why))
    }

    pub async fn on_request(&mut self, req: Request) -> Result<(), RequestError> {
        tracing::info!(request = ?req, state = ?self.state, "request");
        match req {
            Request::Start => {
                self.allowed(Event::Start)?;
                let f = build_formation(&self.cfg, &self.mission, &self.formation_def).map_err(
                    |m| RequestError::Invalid {
                        field: "mission".into(),
                        message: m,
                    },
                )?;
                self.formation = f;
                self.mission_t = 0.0;
                self.waypoint = None;
                self.transition(Event::Start, Some("operator start".into()));
                self.start_prepare_jobs(false);
                Ok(())
            }
            Request::Hold => {
                self.allowed(Event::Hold)?;
                if self.state != MissionState::Holding {
                    self.transition(Event::Hold, Some("operator hold".into()));
                }
                Ok(())
            }
            Request::Resume => {
                self.allowed(Event::Resume)?;
                if let Some(v) = self.registry.vehicles.iter().find(|v| v.lost) {
                    return Err(conflict(
                        self.state,
                        format!("vehicle {} is still lost", v.sysid),
                    ));
                }
                self.transition(Event::Resume, Some("operator resume".into()));
                self.start_prepare_jobs(true);
                Ok(())
            }
            Request::Stop => {
                self.allowed(Event::Stop)?;
                self.transition(Event::Stop, Some("operator stop".into()));
                Ok(())
            }
            Request::SetMission(def) => {
                validate::mission(&def).map_err(invalid)?;
                if !matches!(self.state, MissionState::Idle | MissionState::Stopped) {
                    return Err(conflict(
                        self.state,
                        "the mission can only be changed when idle or stopped",
                    ));
                }
                let f = build_formation(&self.cfg, &def, &self.formation_def).map_err(|m| {
                    RequestError::Invalid {
                        field: "mission".into(),
                        message: m,
                    }
                })?;
                self.formation = f;
                self.mission = def.clone();
                self.mission_tx.send_replace(Arc::new(def));
                Ok(())
            }
            Request::SetFormation(def) => {
                validate::formation(&def, Some(self.usv_ids.len())).map_err(invalid)?;
                // Live: the controller keeps its states; the UAV's funnel restarts from the
                // new error (Formation::set_formation); the mission time and the reference
                // continue.
                self.formation
                    .set_formation(
                        def.usv_offsets
                            .iter()
                            .map(|o| nalgebra::Vector2::from(*o))
                            .collect(),
                        nalgebra::Vector2::from(def.uav_offset),
                        def.altitude,
                    )
                    .map_err(|e| RequestError::Invalid {
                        field: "formation".into(),
                        message: e.to_string(),
                    })?;
                self.formation_def = def.clone();
                self.formation_tx.send_replace(Arc::new(def));
                Ok(())
            }
            Request::SimFaults(f) => {
                let plant = self.plant.clone().ok_or(RequestError::NotSimulated)?;
                let uav = self.uav_id.is_some();
                sim::check_faults(&f, self.usv_ids.len(), uav)?;
                sim::apply_faults(&plant, f).await
            }
            Request::SimDisturbances(d) => {
                let plant = self.plant.clone().ok_or(RequestError::NotSimulated)?;
                sim::check_disturbances(&d)?;
                sim::apply_disturbances(&plant, d).await
            }
        }
    }
}
