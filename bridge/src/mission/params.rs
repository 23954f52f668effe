//! The vehicles' parameters the bridge changed (their own failsafes, the fence) and the
//! values they had before: given back when the mission stops, so a vehicle leaves the
//! bridge configured as it came. Only a value found different is kept, the first time it
//! is found (a resume finds the bridge's own values set and keeps the first originals).
//!
//! A bridge that dies mid-mission gives nothing back: the vehicles keep their failsafes
//! armed (ArduPilot saves a parameter set to its storage), the safe side.

use crate::mission::prepare::Step;

/// The values found before the bridge set them, per vehicle, in the order they were set.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Originals {
    found: Vec<(u8, &'static str, f32)>,
}

impl Originals {
    /// Values vehicle `sysid` had (name, value) before they were set.
    pub fn note(&mut self, sysid: u8, found: Vec<(&'static str, f32)>) {
        for (name, value) in found {
            if !self.found.iter().any(|(s, n, _)| *s == sysid && *n == name) {
                self.found.push((sysid, name, value));
            }
        }
    }

    /// The steps that give vehicle `sysid` its values back, the last set first (the fence's
    /// FENCE_ENABLE before its bounds, the GCS failsafe's enable before its action); they
    /// are then forgotten.
    pub fn restore_steps(&mut self, sysid: u8) -> Vec<Step> {
        let mut steps: Vec<Step> = self
            .found
            .iter()
            .filter(|(s, _, _)| *s == sysid)
            .map(|(_, name, value)| Step::SetParam {
                name,
                value: *value,
            })
            .collect();
        steps.reverse();
        self.found.retain(|(s, _, _)| *s != sysid);
        steps
    }

    /// Whether anything of vehicle `sysid`'s is to be given back.
    pub fn has(&self, sysid: u8) -> bool {
        self.found.iter().any(|(s, _, _)| *s == sysid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_values_found_are_given_back_last_set_first_once() {
        let mut o = Originals::default();
        o.note(2, vec![("FS_GCS_ENABLE", 0.0), ("FENCE_ENABLE", 0.0)]);
        // A resume finds the bridge's values: the first originals stay.
        o.note(2, vec![("FS_GCS_ENABLE", 1.0)]);
        o.note(5, vec![("FENCE_RADIUS", 300.0)]);
        assert!(o.has(2) && o.has(5) && !o.has(3));
        let steps = o.restore_steps(2);
        assert_eq!(
            steps,
            vec![
                Step::SetParam {
                    name: "FENCE_ENABLE",
                    value: 0.0
                },
                Step::SetParam {
                    name: "FS_GCS_ENABLE",
                    value: 0.0
                },
            ]
        );
        assert!(o.restore_steps(2).is_empty(), "given back once");
        assert!(o.has(5));
    }
}
