//! Events the service's clients are told of as they happen (the broker's `alarms`
//! publication): an alarm raised or cleared.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::Alarm;

/// Whether an alarm came or went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum AlarmChange {
    Raised,
    Cleared,
}

/// One alarm raised or cleared, at service time `t_s` (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct AlarmEvent {
    pub event: AlarmChange,
    pub alarm: Alarm,
    pub t_s: f64,
}

/// The alarms raised and cleared between two fault reports' lists, `before` and `after`,
/// seen at `t_s`: cleared ones first, each in the order of its list.
pub fn alarm_changes(before: &[Alarm], after: &[Alarm], t_s: f64) -> Vec<AlarmEvent> {
    let cleared = before
        .iter()
        .filter(|a| !after.iter().any(|b| b.id == a.id))
        .map(|a| (AlarmChange::Cleared, a));
    let raised = after
        .iter()
        .filter(|a| !before.iter().any(|b| b.id == a.id))
        .map(|a| (AlarmChange::Raised, a));
    cleared
        .chain(raised)
        .map(|(event, alarm)| AlarmEvent {
            event,
            alarm: alarm.clone(),
            t_s,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alarm(id: &str) -> Alarm {
        Alarm {
            id: id.into(),
            message: format!("{id} happened"),
            since_s: 1.0,
        }
    }

    #[test]
    fn changes_are_the_ids_that_came_and_went() {
        let before = [alarm("link.1"), alarm("uav.bias.z")];
        let after = [alarm("uav.bias.z"), alarm("uav.efficiency.z")];
        let e = alarm_changes(&before, &after, 3.0);
        let got: Vec<(AlarmChange, &str)> =
            e.iter().map(|e| (e.event, e.alarm.id.as_str())).collect();
        assert_eq!(
            got,
            [
                (AlarmChange::Cleared, "link.1"),
                (AlarmChange::Raised, "uav.efficiency.z")
            ]
        );
        assert!(alarm_changes(&after, &after, 4.0).is_empty());
    }
}
