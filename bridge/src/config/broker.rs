//! The broker's section of the configuration (`[broker]`): which router the bridge joins as a
//! client, the formation's name under which it publishes and answers commands, and the key
//! commands are signed with. Data only: `crate::broker` (feature `broker`) runs it,
//! `crate::validate` checks it. Off unless `kind` is set.

use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// The kinds of broker the bridge speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BrokerKind {
    /// Zenoh, as a client of a router (`zenohd`, `bridge router`), multicast scouting off.
    Zenoh,
}

/// `[broker]`: every field has a default; the broker is off unless `kind` is set.
#[derive(Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BrokerConfig {
    /// `"zenoh"` to join a router; none (the default): no broker.
    pub kind: Option<BrokerKind>,
    /// The router's endpoints, e.g. `["tcp/127.0.0.1:7447"]`.
    pub connect: Vec<String>,
    /// The formation's name: publications and commands are under `uavusv/<formation>/`.
    /// Letters, digits, `-`, `_` and `.` only. None: the host's name (made to fit).
    pub formation: Option<String>,
    /// The key commands must be signed with (HMAC-SHA256); none: the API token. Never
    /// printed, logged or recorded.
    #[serde(skip_serializing)]
    pub key: Option<String>,
    /// A file holding the key (its first line), instead of `key`.
    pub key_file: Option<PathBuf>,
    /// A command whose timestamp is further than this from our clock is refused (s); a
    /// nonce is remembered this long.
    pub replay_window_s: f64,
    /// How long the router waits for us before it counts us gone when we go silent (s;
    /// Zenoh's `transport/link/tx/lease`). A killed process is seen gone at once whatever
    /// this is (its socket closes); this bounds a frozen one or a lost network.
    pub lease_s: f64,
    /// Publications waiting for the router at most; one more is dropped and counted.
    pub queue: usize,
}

impl Default for BrokerConfig {
    fn default() -> Self {
        Self {
            kind: None,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            formation: None,
            key: None,
            key_file: None,
            replay_window_s: 30.0,
            lease_s: 2.0,
            queue: 256,
        }
    }
}

impl BrokerConfig {
    /// Whether the broker is on.
    pub fn enabled(&self) -> bool {
        self.kind.is_some()
    }
}

impl fmt::Debug for BrokerConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BrokerConfig")
            .field("kind", &self.kind)
            .field("connect", &self.connect)
            .field("formation", &self.formation)
            .field("key", &self.key.as_ref().map(|_| "<redacted>"))
            .field("key_file", &self.key_file)
            .field("replay_window_s", &self.replay_window_s)
            .field("lease_s", &self.lease_s)
            .field("queue", &self.queue)
            .finish()
    }
}
