//! Agents run inside the world server, one after another, each given only its own sensing.

use super::{AgentLink, LinkError};
use robot_agent::Agent;
use shared_types::{AgentConfig, Command, Sensing};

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
