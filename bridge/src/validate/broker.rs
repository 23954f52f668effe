//! The checks of `[broker]`: a name that is one chunk of a Zenoh key (so that
//! `uavusv/<formation>/...` names exactly one formation and no wildcard), TCP endpoints, a
//! positive replay window and lease, a key given once. Without the `broker` feature a
//! configuration that turns the broker on cannot run.

use crate::config::{BrokerConfig, ConfigError};

/// The longest formation name.
pub const MAX_FORMATION_NAME: usize = 64;

/// Whether `name` can be a formation's name: 1 to [`MAX_FORMATION_NAME`] ASCII letters,
/// digits, `-`, `_` or `.` (no `/`, `*`, `$`, `?`, `#`, which Zenoh keys reserve).
pub fn formation_name_ok(name: &str) -> bool {
    (1..=MAX_FORMATION_NAME).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
}

/// Why `name` cannot be a formation's name, for a message.
pub const FORMATION_NAME_RULE: &str =
    "1 to 64 ASCII letters, digits, '-', '_' or '.' (one chunk of a Zenoh key)";

/// The checks of `b` (`[broker]`).
pub(super) fn check(b: &BrokerConfig) -> Result<(), ConfigError> {
    if !b.enabled() {
        return Ok(());
    }
    if !cfg!(feature = "broker") {
        return Err(ConfigError::invalid(
            "broker.kind",
            "this bridge is built without the broker (cargo feature `broker`)",
        ));
    }
    if b.connect.is_empty() {
        return Err(ConfigError::invalid(
            "broker.connect",
            "at least one router endpoint, e.g. \"tcp/127.0.0.1:7447\"",
        ));
    }
    for (i, e) in b.connect.iter().enumerate() {
        let ok = e
            .strip_prefix("tcp/")
            .and_then(|a| a.rsplit_once(':'))
            .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
        if !ok {
            return Err(ConfigError::invalid(
                &format!("broker.connect[{i}]"),
                format!("{e:?} is not tcp/HOST:PORT (the bridge speaks TCP to the router only)"),
            ));
        }
    }
    if let Some(name) = &b.formation {
        if !formation_name_ok(name) {
            return Err(ConfigError::invalid(
                "broker.formation",
                format!("{name:?}: {FORMATION_NAME_RULE}"),
            ));
        }
    }
    if b.key.is_some() && b.key_file.is_some() {
        return Err(ConfigError::invalid(
            "broker.key",
            "give key or key_file, not both",
        ));
    }
    if b.key.as_deref().is_some_and(|k| k.trim().len() < 16) {
        return Err(ConfigError::invalid("broker.key", "at least 16 characters"));
    }
    let window = b.replay_window_s;
    if !(window.is_finite() && (1.0..=3600.0).contains(&window)) {
        return Err(ConfigError::invalid(
            "broker.replay_window_s",
            "must be 1..=3600 (s)",
        ));
    }
    if !(b.lease_s.is_finite() && (0.5..=60.0).contains(&b.lease_s)) {
        return Err(ConfigError::invalid(
            "broker.lease_s",
            "must be 0.5..=60 (s)",
        ));
    }
    if !(1..=65_536).contains(&b.queue) {
        return Err(ConfigError::invalid("broker.queue", "must be 1..=65536"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::BrokerKind;

    fn on() -> BrokerConfig {
        BrokerConfig {
            kind: Some(BrokerKind::Zenoh),
            formation: Some("alpha-1".into()),
            ..BrokerConfig::default()
        }
    }

    #[test]
    fn names_are_one_key_chunk() {
        for ok in ["alpha", "a", "boat_2.lake-3", &"x".repeat(64)] {
            assert!(formation_name_ok(ok), "{ok}");
        }
        for bad in [
            "",
            "a/b",
            "*",
            "a*",
            "$x",
            "a?b",
            "a#",
            "é",
            " a",
            &"x".repeat(65),
        ] {
            assert!(!formation_name_ok(bad), "{bad}");
        }
    }

    #[test]
    fn off_needs_nothing_and_on_is_checked() {
        check(&BrokerConfig::default()).unwrap();
        let field = |b: BrokerConfig| match check(&b) {
            Err(ConfigError::Invalid { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        if !cfg!(feature = "broker") {
            assert_eq!(field(on()), "broker.kind");
            return;
        }
        check(&on()).unwrap();
        let mut b = on();
        b.connect = vec!["udp/127.0.0.1:7447".into()];
        assert_eq!(field(b), "broker.connect[0]");
        let mut b = on();
        b.formation = Some("a/b".into());
        assert_eq!(field(b), "broker.formation");
        let mut b = on();
        b.key = Some("short".into());
        assert_eq!(field(b), "broker.key");
        let mut b = on();
        b.replay_window_s = 0.0;
        assert_eq!(field(b), "broker.replay_window_s");
        let mut b = on();
        b.queue = 0;
        assert_eq!(field(b), "broker.queue");
    }
}
