//! The resolved run plan: every value a run needs, decided once from the command line and
//! the scenario (see `cli::plan` for the resolution), then read by every consumer: the run
//! loop, the transport's options, the recording's settings and the summary.

use crate::run::summary::RunController;
use crate::scenario::Scenario;
use crate::sim::settling::StopWhen;
pub use crate::transport::{Agents, AgentsMode};
use crate::workers::Workers;
use recorder::RecordOptions;
use serde::Serialize;
use shared_types::services::RunId;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// How ticks are paced (the summary's `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Timing {
    /// Every tick waits for every agent's command: deterministic.
    Lockstep,
    /// Ticks follow the wall clock at `1 / dt`.
    Realtime,
}

crate::run::summary::named_enum!(Timing {
    Lockstep => "lockstep",
    Realtime => "realtime",
});

/// Where and how to record.
#[derive(Debug, Clone)]
pub struct RecordRequest {
    pub path: PathBuf,
    /// The `recorder` executable (process runs).
    pub recorder_bin: PathBuf,
    pub options: RecordOptions,
}

/// Serving the run live over the Foxglove WebSocket protocol (`--live`).
#[derive(Debug, Clone)]
pub struct LiveRequest {
    /// Where to listen; port 0 takes a free port (the summary's `live.addr` says which).
    pub addr: SocketAddr,
    /// The topics' rates, as the recording's.
    pub options: RecordOptions,
    /// Keep serving the final state after the run (`--live-hold`).
    pub hold: Option<LiveHold>,
}

/// How long the live view serves a finished run's final state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LiveHold {
    /// Until SIGINT or SIGTERM (the plan's stop flag).
    UntilStopped,
    /// Until stopped, or this long at most.
    AtMost(Duration),
}

/// Everything a run needs, resolved.
#[derive(Debug, Clone)]
pub struct RunPlan {
    /// The validated scenario, command-line overrides applied.
    pub scenario: Scenario,
    pub agents: Agents,
    pub timing: Timing,
    pub record: Option<RecordRequest>,
    pub live: Option<LiveRequest>,
    /// Write the summary JSON here.
    pub summary: Option<PathBuf>,
    /// No progress bar, no table, no notes.
    pub quiet: bool,
    /// Set from a signal handler: the run stops after the current tick and is summarised.
    pub stop: Option<Arc<AtomicBool>>,
    /// End early once the swarm reached consensus or settled (deterministic).
    pub stop_when: StopWhen,
    /// The threads sensing, the in-process agents and integration are spread over
    /// (`--threads`; the trajectory does not depend on it).
    pub workers: Workers,
    /// Measure each stage of every tick (the summary's `stage_us`); on by default, off only
    /// for the bench's measurement of what the timings cost.
    pub stage_timings: bool,
}

impl RunPlan {
    /// A lockstep in-process run without recording (benchmarks, sweeps, tests).
    pub fn in_process(scenario: Scenario) -> Self {
        Self {
            scenario,
            agents: Agents::in_process(),
            timing: Timing::Lockstep,
            record: None,
            live: None,
            summary: None,
            quiet: true,
            stop: None,
            stop_when: StopWhen::Never,
            workers: Workers::serial(),
            stage_timings: true,
        }
    }

    /// Whether every tick waits for every agent: decided here only.
    pub fn lockstep(&self) -> bool {
        self.timing == Timing::Lockstep
    }

    pub fn agents_mode(&self) -> AgentsMode {
        self.agents.mode
    }

    /// `--agent-cmd` verbatim, when it started the agents.
    pub fn agent_cmd(&self) -> Option<&str> {
        self.agents.agent_cmd()
    }

    /// What moved the robots: the scenario's controller, or `custom` under `--agent-cmd`.
    pub fn controller(&self) -> RunController {
        RunController::new(self.scenario.controller.kind, self.agent_cmd())
    }

    /// The run id of agent processes (process runs).
    pub fn run_id(&self) -> Option<&RunId> {
        self.agents.run_id()
    }
}
