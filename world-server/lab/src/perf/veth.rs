//! `world-server bench`: lockstep tick time over Zenoh with the server and its agents in two
//! network namespaces joined by a veth pair ([`NetnsPair`]), so every message crosses a real
//! TCP/IP stack instead of shared memory or loopback.
//!
//! A process cannot move its Zenoh runtime into another namespace, so the server is this
//! executable started as `ip netns exec <server ns> world-server run <swarm> --transport
//! zenoh --listen tcp/10.77.0.1:PORT`, and it starts its agents through `--agent-cmd "ip
//! netns exec <agents ns> robot-agent"`. The latency is the run summary's own
//! `tick_latency_us`, the same figure the loopback and iceoryx2 rows report.

use super::zenoh::Measured;
use super::{BenchSpec, swarm_toml};
use crate::netns::{NetnsPair, SERVER_IP};
use rendezvous_engine::run::summary::Latency;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The port the server listens on inside its namespace (nothing else lives there).
const PORT: u16 = 7447;

/// A scratch folder for the scenario and summary files, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    /// A new folder in `parent` (the bench's temp folder), never one that already exists
    /// (`create_dir`, a name with the pid and the clock's nanoseconds).
    fn new(parent: &Path, n: usize) -> Result<Self, String> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let name = format!("rdv-bench-veth-{}-{n}-{nanos:x}", std::process::id());
        let dir = parent.join(name);
        std::fs::create_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(Self(dir))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The tick latency and digest of a lockstep run of `n` agents over Zenoh across `pair`.
pub fn measure(
    spec: &BenchSpec,
    pair: &NetnsPair,
    n: usize,
    seconds: f64,
) -> Result<Measured, String> {
    let dir = Scratch::new(&spec.recorder_dir, n)?;
    let scenario = dir.0.join("swarm.toml");
    std::fs::write(&scenario, swarm_toml(n, seconds, 1))
        .map_err(|e| format!("{}: {e}", scenario.display()))?;
    let summary = dir.0.join("summary.json");
    let o = server_command(spec, pair, n, &scenario, &summary)?
        .output()
        .map_err(|e| format!("ip netns exec ... world-server run: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "the run across the veth pair failed ({}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    measured(&summary)
}

/// `ip netns exec <server> world-server run ... --agent-cmd "ip netns exec <agents> robot-agent"`.
fn server_command(
    spec: &BenchSpec,
    pair: &NetnsPair,
    n: usize,
    scenario: &Path,
    summary: &Path,
) -> Result<Command, String> {
    let agent = spec.agent_bin.display().to_string();
    if agent.contains(char::is_whitespace) {
        return Err(format!(
            "the agent's path {agent:?} has white space, which --agent-cmd cannot carry"
        ));
    }
    let agent_cmd = format!("{} {agent}", NetnsPair::exec(&pair.agents).join(" "));
    let join_timeout_s = 30.0 + 0.1 * n as f64;
    let [ip, netns, exec, ns] = NetnsPair::exec(&pair.server);
    let mut cmd = Command::new(ip);
    cmd.args([netns, exec, ns])
        .arg(&spec.floor_bin)
        .arg("run")
        .arg(scenario)
        .args(["--transport", "zenoh", "--agents", "process"])
        .args(["--listen", &format!("tcp/{SERVER_IP}:{PORT}")])
        // The pair's own private link: nothing else reaches it.
        .arg("--insecure")
        .args(["--agent-cmd", &agent_cmd])
        .args(["--tick-timeout-ms", "5000"])
        .args(["--join-timeout-s", &join_timeout_s.to_string()])
        .args(["--no-record", "--quiet", "--summary"])
        .arg(summary)
        .stdin(std::process::Stdio::null());
    Ok(cmd)
}

/// What the bench reads of the run's summary (`run-contract.md`): a field missing or of
/// another type is an error naming the file, never a default.
#[derive(Deserialize)]
struct SummaryPart {
    missed_commands: u64,
    trajectory_digest: String,
    tick_latency_us: LatencyPart,
}

#[derive(Deserialize)]
struct LatencyPart {
    p50: f64,
    p99: f64,
    max: f64,
}

/// The summary's tick latency and digest, refused when commands were missed (the latency
/// of a run that lost messages would flatter the transport).
fn measured(summary: &Path) -> Result<Measured, String> {
    let text =
        std::fs::read_to_string(summary).map_err(|e| format!("{}: {e}", summary.display()))?;
    let s: SummaryPart =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", summary.display()))?;
    if s.missed_commands > 0 {
        return Err(format!(
            "bench across the veth pair: {} missed commands",
            s.missed_commands
        ));
    }
    let LatencyPart { p50, p99, max } = s.tick_latency_us;
    Ok(Measured {
        tick_us: Latency { p50, p99, max },
        digest: s.trajectory_digest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(json: &str) -> Result<Measured, String> {
        let dir = Scratch::new(&std::env::temp_dir(), 0).unwrap();
        let p = dir.0.join("summary.json");
        std::fs::write(&p, json).unwrap();
        measured(&p)
    }

    #[test]
    fn the_summary_is_read_strictly() {
        let ok = r#"{"missed_commands": 0, "trajectory_digest": "fnv1a64:ab",
            "tick_latency_us": {"p50": 1.5, "p99": 2.5, "max": 3.5}, "other": 1}"#;
        let m = read(ok).unwrap();
        assert_eq!((m.tick_us.p50, m.digest.as_str()), (1.5, "fnv1a64:ab"));
        let e =
            read(r#"{"missed_commands": 0, "tick_latency_us": {"p50": 1, "p99": 2, "max": 3}}"#)
                .err()
                .unwrap();
        assert!(
            e.contains("trajectory_digest") && e.contains("summary.json"),
            "{e}"
        );
        let missed = ok.replace("\"missed_commands\": 0", "\"missed_commands\": 4");
        assert!(read(&missed).err().unwrap().contains("4 missed commands"));
    }

    #[test]
    fn scratch_folders_are_new_and_removed() {
        let a = Scratch::new(&std::env::temp_dir(), 7).unwrap();
        let b = Scratch::new(&std::env::temp_dir(), 7).unwrap();
        assert_ne!(a.0, b.0);
        let path = a.0.clone();
        drop(a);
        assert!(!path.exists());
    }
}
