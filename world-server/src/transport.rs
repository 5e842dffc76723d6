//! The one seam between the world and the agents.
//!
//! Each tick the world hands every robot its own [`Sensing`] and collects one [`Command`]
//! per robot. An in-process implementation runs the agents' library directly; the iceoryx2
//! implementation (runtime issue) carries the same messages between processes. Lockstep runs
//! must give the same trajectories through both.

use robot_agent::Agent;
use shared_types::{AgentConfig, Command, Sensing};

/// The transport could not carry out a tick.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct LinkError(pub String);

pub trait AgentLink {
    /// Delivers `sensing[i]` to robot `i`'s agent only, and fills `commands[i]` with its
    /// answer, or `None` when none arrived in time.
    fn exchange(
        &mut self,
        sensing: &[Sensing],
        commands: &mut [Option<Command>],
    ) -> Result<(), LinkError>;
}

/// Agents run inside the world server, one after another, each given only its own sensing.
pub struct InProcess {
    agents: Vec<Agent>,
}

impl InProcess {
    pub fn new(configs: &[AgentConfig]) -> Self {
        Self {
            agents: configs.iter().copied().map(Agent::new).collect(),
        }
    }
}

impl AgentLink for InProcess {
    fn exchange(
        &mut self,
        sensing: &[Sensing],
        commands: &mut [Option<Command>],
    ) -> Result<(), LinkError> {
        for ((agent, s), c) in self.agents.iter_mut().zip(sensing).zip(commands.iter_mut()) {
            *c = Some(agent.step(s));
        }
        Ok(())
    }
}
