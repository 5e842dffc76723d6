//! `world-server bench`: lockstep tick time over Zenoh with the server and its agents in two
//! network namespaces joined by a veth pair ([`NetnsPair`]), so every message crosses a real
//! TCP/IP stack instead of shared memory or loopback.
//!
//! A process cannot move its Zenoh runtime into another namespace, so the server is this
//! executable started as `ip netns exec <server ns> world-server run <swarm> --transport
//! zenoh --listen tcp/10.77.0.1:PORT`, and it starts its agents through `--agent-cmd "ip
//! netns exec <agents ns> robot-agent"`. The latency is the run summary's own
//! `tick_latency_us`, the same figure the loopback and iceoryx2 rows report.

use super::netns::{NetnsPair, SERVER_IP};
use super::perf::{BenchSpec, swarm_toml};
use super::perf_zenoh::Measured;
use crate::run::summary::Latency;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The port the server listens on inside its namespace (nothing else lives there).
const PORT: u16 = 7447;

/// A scratch folder for the scenario and summary files, removed on drop.
struct Scratch(PathBuf);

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
    let dir =
        Scratch(std::env::temp_dir().join(format!("rdv-bench-veth-{}-{n}", std::process::id())));
    std::fs::create_dir_all(&dir.0).map_err(|e| format!("{}: {e}", dir.0.display()))?;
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
        .args(["--agent-cmd", &agent_cmd])
        .args(["--tick-timeout-ms", "5000"])
        .args(["--join-timeout-s", &join_timeout_s.to_string()])
        .args(["--no-record", "--quiet", "--summary"])
        .arg(summary)
        .stdin(std::process::Stdio::null());
    Ok(cmd)
}

/// The summary's `tick_latency_us` and `trajectory_digest`, refused when commands were missed (a latency of a run
/// that lost messages would flatter the transport).
fn measured(summary: &Path) -> Result<Measured, String> {
    let text =
        std::fs::read_to_string(summary).map_err(|e| format!("{}: {e}", summary.display()))?;
    let s: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", summary.display()))?;
    let missed = s["missed_commands"].as_u64().unwrap_or(u64::MAX);
    if missed > 0 {
        return Err(format!(
            "bench across the veth pair: {missed} missed commands"
        ));
    }
    let field = |k: &str| {
        s["tick_latency_us"][k]
            .as_f64()
            .ok_or_else(|| format!("{}: no tick_latency_us.{k}", summary.display()))
    };
    Ok(Measured {
        tick_us: Latency {
            p50: field("p50")?,
            p99: field("p99")?,
            max: field("max")?,
        },
        digest: s["trajectory_digest"].as_str().unwrap_or("").to_string(),
    })
}
