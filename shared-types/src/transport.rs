//! The names transports go by: the one key the world server's table of transports
//! (`rendezvous_engine::transport::table`) and the agent's (`robot_agent::transports`) share,
//! so that `--transport NAME` on the server and the agent that joins it mean the same link.

/// A transport's name: what `--transport` takes, what a recording's `transport` setting says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TransportId(&'static str);

impl TransportId {
    /// A transport named `name` (lower case, kebab-case: it is typed on command lines).
    pub const fn new(name: &'static str) -> Self {
        Self(name)
    }

    pub const fn name(self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for TransportId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

/// No messages at all: the agents' library called inside the server.
pub const IN_PROCESS: TransportId = TransportId::new("in-process");
/// iceoryx2 shared memory between processes on one host.
pub const ICEORYX2: TransportId = TransportId::new("iceoryx2");
/// Zenoh over TCP: agent processes on this or other hosts.
pub const ZENOH: TransportId = TransportId::new("zenoh");
