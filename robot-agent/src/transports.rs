//! The agent's table of transports, keyed on the [`TransportId`]s the world server's table
//! (`rendezvous_engine::transport::table`) uses: the `robot-agent` binary picks its row here
//! (`--transport`, or by `--connect`) and nothing else names a transport. A row is a module
//! implementing [`AgentSide`] (in `link.rs`, beside the loop) over [`crate::link::AgentTransport`] (iceoryx2 in
//! `runtime.rs`, Zenoh in `zenoh_link.rs`).

use crate::link::AgentError;
pub use crate::link::{AgentSide, Joining};

/// Every transport this agent build can join over.
pub static AGENT_TRANSPORTS: &[&dyn AgentSide] = &[
    &crate::runtime::Iceoryx2,
    #[cfg(feature = "zenoh")]
    &crate::zenoh_link::Zenoh,
];

/// `robot-agent --transport`'s value parser: the table's names.
pub fn value_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(AGENT_TRANSPORTS.iter().map(|t| t.id().name()))
}

/// The row named `name`.
pub fn find(name: &str) -> Option<&'static dyn AgentSide> {
    AGENT_TRANSPORTS
        .iter()
        .copied()
        .find(|t| t.id().name() == name)
}

/// The row an agent joins over: `--transport NAME`, else the first that connects when
/// `--connect` is given, else the first that does not.
pub fn pick(name: Option<&str>, connect: bool) -> Result<&'static dyn AgentSide, AgentError> {
    let names = || {
        let all: Vec<&str> = AGENT_TRANSPORTS.iter().map(|t| t.id().name()).collect();
        all.join(", ")
    };
    let row = match name {
        Some(n) => find(n).ok_or_else(|| {
            AgentError::NoSuchRun(format!(
                "--transport {n}: this build joins over {} only",
                names()
            ))
        })?,
        None => AGENT_TRANSPORTS
            .iter()
            .copied()
            .find(|t| t.connects() == connect)
            .ok_or_else(|| {
                AgentError::NoSuchRun(format!(
                    "--connect: this build has no Zenoh; rebuild with --features zenoh \
                     (cargo build --release --features robot-agent/zenoh); it joins over {} only",
                    names()
                ))
            })?,
    };
    match (row.connects(), connect) {
        (true, false) => Err(AgentError::NoSuchRun(format!(
            "--transport {} needs --connect tcp/HOST:PORT",
            row.id()
        ))),
        (false, true) => Err(AgentError::NoSuchRun(format!(
            "--connect goes with a transport that connects; --transport {} does not",
            row.id()
        ))),
        _ => Ok(row),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::transport::ICEORYX2;

    #[test]
    fn an_agent_without_connect_joins_over_iceoryx2() {
        assert_eq!(pick(None, false).unwrap().id(), ICEORYX2);
        assert_eq!(pick(Some("iceoryx2"), false).unwrap().id(), ICEORYX2);
        assert!(pick(Some("iceoryx2"), true).is_err());
        let e = pick(Some("pigeon"), false).err().unwrap().to_string();
        assert!(e.contains("iceoryx2"), "{e}");
    }

    #[cfg(feature = "zenoh")]
    #[test]
    fn connect_picks_zenoh() {
        use shared_types::transport::ZENOH;
        assert_eq!(pick(None, true).unwrap().id(), ZENOH);
        assert!(pick(Some("zenoh"), false).is_err());
    }

    #[cfg(not(feature = "zenoh"))]
    #[test]
    fn connect_without_zenoh_says_how_to_build_it() {
        let e = pick(None, true).err().unwrap().to_string();
        assert!(e.contains("--features zenoh"), "{e}");
    }
}
