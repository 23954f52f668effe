//! The mission in force, with one owner: its definition and its formation, and what is
//! derived from them, the plan (roles, profiles, the steps that prepare, hold and stop each
//! vehicle) and the control loop that flies them. The copter's takeoff altitude is read from
//! the formation when a preparation begins, so a formation changed in flight is the one a
//! later resume climbs to.
//!
//! Every change goes through here and is all or nothing: a mission the controller cannot be
//! built for, or a formation it refuses, leaves everything as it was. The recording and the
//! clients' copies (the publisher's `watch` channels) are made from what this holds, after
//! the change.

use controller::formation::ConfigError;

use crate::config::Config;
use crate::control::ControlLoop;
use crate::mission::plan::{roles_of, Plan, Roles};
use crate::model::{FormationDef, MissionDef};

/// The mission being flown.
pub struct Flight {
    mission: MissionDef,
    formation: FormationDef,
    plan: Plan,
    control: ControlLoop,
}

impl Flight {
    /// The configured mission and formation, for the vehicles of `roles`.
    pub fn new(cfg: &Config, roles: Roles) -> Result<Self, ConfigError> {
        let (mission, formation) = (cfg.mission.clone(), cfg.formation.clone());
        Ok(Self {
            control: ControlLoop::new(cfg, &mission, &formation, roles.clone())?,
            plan: Plan::of(cfg, &mission, roles),
            mission,
            formation,
        })
    }

    pub fn mission(&self) -> &MissionDef {
        &self.mission
    }

    pub fn formation(&self) -> &FormationDef {
        &self.formation
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The copter's takeoff altitude (m): the formation's.
    pub fn takeoff_altitude(&self) -> f64 {
        self.formation.altitude
    }

    pub fn control(&self) -> &ControlLoop {
        &self.control
    }

    /// The control loop, to tick it and to start its runs; what it flies changes only here.
    pub fn control_mut(&mut self) -> &mut ControlLoop {
        &mut self.control
    }

    /// A start: a control loop afresh for the mission in force.
    pub fn restart(&mut self, cfg: &Config) -> Result<(), ConfigError> {
        let roles = roles_of(cfg, &self.mission);
        self.control = ControlLoop::new(cfg, &self.mission, &self.formation, roles)?;
        Ok(())
    }

    /// A new mission (while idle or stopped): its control loop and plan.
    pub fn set_mission(&mut self, cfg: &Config, def: MissionDef) -> Result<(), ConfigError> {
        let roles = roles_of(cfg, &def);
        self.control = ControlLoop::new(cfg, &def, &self.formation, roles.clone())?;
        self.plan = Plan::of(cfg, &def, roles);
        self.mission = def;
        Ok(())
    }

    /// A new formation, live: the control loop keeps its states and slews to it.
    pub fn set_formation(&mut self, def: FormationDef) -> Result<(), ConfigError> {
        self.control.set_formation(&def)?;
        self.formation = def;
        Ok(())
    }
}
