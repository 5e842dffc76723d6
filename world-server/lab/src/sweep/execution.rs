//! How a sweep's runs are made: lockstep or paced by the wall clock, with the agents inside
//! the server or as one process per robot. The default is the deterministic one every
//! sweep ran before, through the benchmarks' own in-process runner.

use crate::benchmark::run_in_process;
use rendezvous_engine::run::summary::RunSummary;
use rendezvous_engine::run::{Agents, RunPlan, Silent, Timing, run};
use rendezvous_engine::scenario::Scenario;
use rendezvous_engine::transport::ProcessOptions;
use shared_types::services::RunId;
use std::path::PathBuf;

/// How a sweep's runs are made. The default, lockstep with the agents inside the server, is
/// deterministic; `realtime` paces ticks by the wall clock (what `--extra-delay-ms` needs),
/// and `agent_bin` starts one agent process per robot over iceoryx2, as `run --agents
/// process` does.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Execution {
    pub realtime: bool,
    /// The agent program of process agents; `None`: agents inside the server.
    pub agent_bin: Option<PathBuf>,
}

impl Execution {
    /// What the shard definition records of it (empty for the default, so that the hash of
    /// a lockstep in-process sweep stays what it was).
    pub fn fixed(&self) -> String {
        match (self.realtime, &self.agent_bin) {
            (false, None) => String::new(),
            (rt, bin) => format!(
                "; mode {}, agents {}",
                if rt { "realtime" } else { "lockstep" },
                if bin.is_some() {
                    "process"
                } else {
                    "in-process"
                }
            ),
        }
    }

    /// Runs point `k`'s scenario.
    pub(crate) fn run(&self, sc: &Scenario, k: usize) -> Result<RunSummary, String> {
        if *self == Execution::default() {
            return Ok(run_in_process(sc));
        }
        let mut plan = RunPlan::in_process(sc.clone());
        plan.timing = if self.realtime {
            Timing::Realtime
        } else {
            Timing::Lockstep
        };
        if let Some(bin) = &self.agent_bin {
            // Unique among live processes: this server's pid and the point.
            let id = RunId::parse(&format!("sw-{:x}-{k:x}", std::process::id()))?;
            plan.agents = Agents::process(ProcessOptions::new(id, bin.clone(), sc.robot_count()));
        }
        run(&plan, &mut Silent).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default adds nothing to a shard's definition (its hash stays what it was); any
    /// other mode is recorded, so a realtime shard never merges with a lockstep one.
    #[test]
    fn only_a_mode_other_than_the_default_is_recorded() {
        assert_eq!(Execution::default().fixed(), "");
        let rt = Execution {
            realtime: true,
            agent_bin: Some("robot-agent".into()),
        };
        assert_eq!(rt.fixed(), "; mode realtime, agents process");
        let lockstep_process = Execution {
            realtime: false,
            ..rt
        };
        assert_eq!(lockstep_process.fixed(), "; mode lockstep, agents process");
    }
}
