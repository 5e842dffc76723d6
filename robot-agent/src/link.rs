//! The agent's side of the transport, behind one small interface: get the configuration,
//! say it joined, wait for the next sensing, send a command, ask whether the server lives.
//! [`drive`] runs an agent over any of them: iceoryx2 on this host
//! ([`crate::runtime::run_agent`]) or Zenoh from any host (`zenoh_link`, cargo feature
//! `zenoh`).

use crate::Agent;
use crate::runtime::{AgentError, AgentExit, Brain};
use shared_types::{AgentConfig, Command, Sensing};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long one wait for sensing lasts before the agent checks its stop flag and its server.
pub const LIVENESS_POLL: Duration = Duration::from_millis(100);

/// What a wait for sensing brought. Returned by value once per tick and never stored, so the
/// large variant is no cost worth a heap allocation per tick.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// The newest sensing waiting (older ones are skipped).
    Sensing(Sensing),
    /// Nothing within the timeout.
    Quiet,
    /// The run ended for this agent.
    Exit(AgentExit),
}

/// One agent's connection to its server. An implementation reaches only its own robot's
/// data: it is handed the robot id once and never subscribes to another robot's sensing.
pub trait AgentTransport {
    /// Waits up to `timeout` for this robot's configuration; `Ok(Err(exit))` when the run
    /// ended first.
    fn configuration(
        &mut self,
        timeout: Duration,
    ) -> Result<Result<AgentConfig, AgentExit>, AgentError>;
    /// Tells the server this agent is configured and listens for sensing.
    fn joined(&mut self) -> Result<(), AgentError>;
    /// Waits up to `timeout` for sensing.
    fn next_sensing(&mut self, timeout: Duration) -> Result<Next, AgentError>;
    fn send_command(&mut self, c: Command) -> Result<(), AgentError>;
    /// Whether the server still lives (asked only after a quiet wait).
    fn server_alive(&mut self) -> bool;
}

/// Joins as robot `id`, then answers every sensing with one command until the server stops
/// the agent, goes away, or `stop` is set.
pub fn drive(
    link: &mut dyn AgentTransport,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    brain: Brain,
) -> Result<AgentExit, AgentError> {
    let config = match link.configuration(join_timeout)? {
        Ok(c) => c,
        Err(exit) => return Ok(exit),
    };
    if config.robot_id != id {
        return Err(AgentError::Failed(format!(
            "configuration for robot {} sent to robot {id}",
            config.robot_id
        )));
    }
    link.joined()?;
    serve(link, Agent::new(config), id, stop, brain)
}

/// Per sensing one command; the stop flag and the server's liveness are checked only when
/// a wait was quiet.
fn serve(
    link: &mut dyn AgentTransport,
    mut agent: Agent,
    id: u32,
    stop: &AtomicBool,
    brain: Brain,
) -> Result<AgentExit, AgentError> {
    loop {
        match link.next_sensing(LIVENESS_POLL)? {
            Next::Sensing(s) => {
                let c = match brain {
                    Brain::Echo => Command {
                        robot_id: id,
                        tick: s.tick,
                        ..Command::default()
                    },
                    Brain::Controller => agent.step(&s),
                };
                link.send_command(c)?;
            }
            Next::Exit(exit) => return Ok(exit),
            Next::Quiet => {
                if stop.load(Ordering::Relaxed) {
                    return Ok(AgentExit::Interrupted);
                }
                if !link.server_alive() {
                    return Ok(AgentExit::ServerGone);
                }
            }
        }
    }
}
