//! The one place that names every iceoryx2 service of a run, and the per-run iceoryx2
//! configuration every process of that run must use.
//!
//! Each run has its own id; it becomes the iceoryx2 prefix (`rdv_<id>_`, for `/dev/shm`) and
//! the root path (`/tmp/rdv/<id>/`), so two runs, or tests running in parallel, never see
//! each other. The root is short on purpose: iceoryx2 puts unix sockets there, whose paths
//! may not exceed 108 bytes. The run directory (`<runs dir>/<id>/`) holds `server.pid`, which
//! agents watch.

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, Path as IoxPath, SemanticString, ServiceName};
use std::fmt;
use std::path::PathBuf;

/// Environment variable that moves every run's directory (default: the temp dir).
pub const RUNS_DIR_ENV: &str = "RENDEZVOUS_RUNS_DIR";

/// `Sensing::tick` of the message that tells an agent to stop.
pub const STOP_TICK: u64 = u64::MAX;
/// `Command::tick` of the message an agent sends once it has its configuration.
pub const HELLO_TICK: u64 = u64::MAX - 1;

/// A run id: 1 to 24 characters of `[a-z0-9-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    pub fn parse(s: &str) -> Result<Self, String> {
        if !s.is_empty()
            && s.len() <= 24
            && s.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-')
        {
            Ok(Self(s.to_string()))
        } else {
            Err(format!(
                "run id {s:?} must be 1 to 24 characters of a-z, 0-9 and '-'"
            ))
        }
    }

    /// A fresh id from the process id and a clock reading (ids only need to be unique).
    pub fn fresh() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Self(format!(
            "{:x}-{:x}",
            std::process::id(),
            nanos & 0xff_ffff_ffff
        ))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 prefix of this run's shared-memory objects.
    pub fn prefix(&self) -> String {
        format!("rdv_{}_", self.0.replace('-', "_"))
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// Where all runs keep their directories.
pub fn runs_dir() -> PathBuf {
    std::env::var_os(RUNS_DIR_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("rendezvous-runs"))
}

pub fn run_dir(run: &RunId) -> PathBuf {
    runs_dir().join(run.as_str())
}

/// The iceoryx2 root path of a run (nodes, static service configs, event sockets).
pub fn iox_root(run: &RunId) -> PathBuf {
    PathBuf::from("/tmp/rdv").join(run.as_str())
}

pub fn server_pid_file(run: &RunId) -> PathBuf {
    run_dir(run).join("server.pid")
}

/// Whether process `pid` exists (signal 0 probes without sending anything).
pub fn process_alive(pid: u32) -> bool {
    pid != 0 && unsafe { libc::kill(pid as libc::pid_t, 0) } == 0
}

/// The pid in `server.pid` if that server is still running.
pub fn live_server_pid(run: &RunId) -> Option<u32> {
    let pid: u32 = std::fs::read_to_string(server_pid_file(run))
        .ok()?
        .trim()
        .parse()
        .ok()?;
    process_alive(pid).then_some(pid)
}

/// The iceoryx2 configuration of a run: its own prefix and root path, limits raised for
/// `max_agents` agents, and dead-node cleanup left to the server (a node scan per agent
/// start and exit is O(N^2) over a run).
pub fn iox_config(run: &RunId, max_agents: usize) -> Result<Config, String> {
    let mut cfg = Config::default();
    cfg.global.prefix =
        FileName::new(run.prefix().as_bytes()).map_err(|e| format!("iceoryx2 prefix: {e:?}"))?;
    let root = format!("{}/", iox_root(run).display());
    cfg.global.set_root_path(
        &IoxPath::new(root.as_bytes()).map_err(|e| format!("iceoryx2 root path {root}: {e:?}"))?,
    );
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.defaults
        .publish_subscribe
        .subscriber_expired_connection_buffer = max_agents.max(128) + 8;
    Ok(cfg)
}

fn name(s: String) -> ServiceName {
    ServiceName::new(&s).expect("service names are short ASCII")
}

/// Server -> agent `i`: its sensing every tick (publish-subscribe), and the wake-up (event,
/// same name).
pub fn sense(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/sense"))
}

/// Agent `i` -> server (and recorder): its command every tick.
pub fn command(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/cmd"))
}

/// Server -> agent `i`: its configuration, sent until the agent says hello.
pub fn config(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/config"))
}

/// Agents -> server: "my command is ready", with the robot id as the event id.
pub fn command_ready(run: &RunId) -> ServiceName {
    name(format!("rdv/{run}/cmd_ready"))
}

/// Server -> recorder: one [`FrameHeader`](crate::frame::FrameHeader) plus a slice of
/// [`RobotFrame`](crate::frame::RobotFrame)s per tick.
pub fn frames(run: &RunId) -> ServiceName {
    name(format!("rdv/{run}/frames"))
}

/// The run's description for the recorder (`run.json` in the run directory).
pub fn run_info_file(run: &RunId) -> PathBuf {
    run_dir(run).join("run.json")
}

/// What the recorder reports when it finishes (`recorder.json` in the run directory).
pub fn recorder_report_file(run: &RunId) -> PathBuf {
    run_dir(run).join("recorder.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids() {
        assert!(RunId::parse("abc-12").is_ok());
        assert!(RunId::parse("").is_err());
        assert!(RunId::parse("../x").is_err());
        assert!(RunId::parse("ABC").is_err());
        let a = RunId::fresh();
        assert!(RunId::parse(a.as_str()).is_ok(), "{a}");
        assert_eq!(RunId::parse("a-b").unwrap().prefix(), "rdv_a_b_");
    }

    #[test]
    fn config_isolates_the_run() {
        let run = RunId::parse("t-cfg").unwrap();
        let cfg = iox_config(&run, 300).unwrap();
        assert!(
            cfg.defaults
                .publish_subscribe
                .subscriber_expired_connection_buffer
                >= 300
        );
        assert_eq!(sense(&run, 3).as_str(), "rdv/t-cfg/agent/3/sense");
    }
}
