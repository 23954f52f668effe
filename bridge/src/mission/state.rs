//! The mission state machine's transitions, pure: idle -> preparing -> running ->
//! holding / stopped. The service applies them, logs each one (tracing) and shows
//! the state and its reason in Status.
//!
//! ```text
//! Idle, Stopped --Start--> Preparing --Prepared--> Running --Hold/Failsafe--> Holding
//! Holding --Resume--> Preparing (re-entry: modes, arming checked again) --Prepared--> Running
//! Preparing --PrepFailed--> Stopped;   Preparing --Failsafe--> Holding
//! every state --Stop--> Stopped (always accepted: it puts every vehicle in its safe state,
//!                                 e.g. a copter still flying after an earlier stop)
//! ```

use crate::model::MissionState;

/// What happens to the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The operator starts the mission.
    Start,
    /// Every vehicle is prepared.
    Prepared,
    /// A preparation step failed.
    PrepFailed,
    /// The operator holds.
    Hold,
    /// A vehicle was lost.
    Failsafe,
    /// The operator resumes after a hold.
    Resume,
    /// The operator stops.
    Stop,
}

/// The state after `event` in `state`, or why the event is not allowed there.
pub fn next(state: MissionState, event: Event) -> Result<MissionState, &'static str> {
    use Event as E;
    use MissionState as S;
    match (state, event) {
        (S::Idle | S::Stopped, E::Start) => Ok(S::Preparing),
        (S::Preparing | S::Running | S::Holding, E::Start) => {
            Err("a mission is already active; stop it first")
        }
        (S::Preparing, E::Prepared) => Ok(S::Running),
        (S::Preparing, E::PrepFailed) => Ok(S::Stopped),
        (S::Running | S::Preparing, E::Failsafe) => Ok(S::Holding),
        (S::Running, E::Hold) => Ok(S::Holding),
        (S::Holding, E::Hold) => Ok(S::Holding),
        (S::Holding, E::Resume) => Ok(S::Preparing),
        (_, E::Stop) => Ok(S::Stopped),
        (_, E::Hold) => Err("only a running mission can be held"),
        (_, E::Resume) => Err("only a held mission can be resumed"),
        (_, E::Prepared | E::PrepFailed) => Err("not preparing"),
        (_, E::Failsafe) => Err("no active mission"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Event as E;
    use MissionState as S;

    #[test]
    fn the_normal_path() {
        let mut s = S::Idle;
        for (e, want) in [
            (E::Start, S::Preparing),
            (E::Prepared, S::Running),
            (E::Failsafe, S::Holding),
            (E::Resume, S::Preparing),
            (E::Prepared, S::Running),
            (E::Hold, S::Holding),
            (E::Stop, S::Stopped),
            (E::Start, S::Preparing),
            (E::PrepFailed, S::Stopped),
        ] {
            s = next(s, e).unwrap();
            assert_eq!(s, want, "after {e:?}");
        }
    }

    #[test]
    fn every_pair_is_decided() {
        let states = [S::Idle, S::Preparing, S::Running, S::Holding, S::Stopped];
        let events = [
            E::Start,
            E::Prepared,
            E::PrepFailed,
            E::Hold,
            E::Failsafe,
            E::Resume,
            E::Stop,
        ];
        let mut allowed = 0;
        for s in states {
            for e in events {
                if next(s, e).is_ok() {
                    allowed += 1;
                }
            }
        }
        assert_eq!(allowed, 14);
        // Refusals the API maps to 409.
        assert!(next(S::Idle, E::Resume).is_err());
        assert!(next(S::Running, E::Start).is_err());
        assert!(next(S::Idle, E::Hold).is_err());
        assert_eq!(next(S::Stopped, E::Stop), Ok(S::Stopped));
        assert_eq!(next(S::Idle, E::Stop), Ok(S::Stopped));
        assert!(next(S::Idle, E::Failsafe).is_err());
        assert_eq!(next(S::Preparing, E::Failsafe), Ok(S::Holding));
    }
}
