//! The agent's side of the transport, behind one small interface: get the configuration,
//! say it joined, wait for the next sensing, send a command, ask whether the server lives.
//! [`drive`] runs an agent over any of them: iceoryx2 on this host
//! ([`crate::runtime::run_agent`]) or Zenoh from any host (`zenoh_link`, cargo feature
//! `zenoh`).

use crate::Agent;
use shared_types::services::RunId;
use shared_types::transport::TransportId;
use shared_types::wire::AgentHello;
use shared_types::{AgentConfig, Command, Sensing};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long one wait for sensing lasts before the agent checks its stop flag and its server.
pub const LIVENESS_POLL: Duration = Duration::from_millis(100);

/// How an agent's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentExit {
    /// The server said stop.
    Stopped,
    /// The server's process is gone.
    ServerGone,
    /// SIGINT or SIGTERM sent to this agent.
    Interrupted,
}

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// No such run or robot: exit code 2.
    #[error("{0}")]
    NoSuchRun(String),
    /// Anything else: exit code 1.
    #[error("{0}")]
    Failed(String),
}

impl AgentError {
    pub fn exit_code(&self) -> i32 {
        match self {
            AgentError::NoSuchRun(_) => 2,
            AgentError::Failed(_) => 1,
        }
    }
}

/// What an agent process computes per sensing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Brain {
    /// The configured controller.
    Controller,
    /// Answer at once with a zero command: the transport floor for benchmarks.
    Echo,
}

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
    /// Tells the server what this agent runs (before [`joined`](Self::joined)), so the run
    /// names what moved its robot. A transport that cannot carry it says nothing.
    fn hello(&mut self, _hello: &AgentHello) -> Result<(), AgentError> {
        Ok(())
    }
    /// Tells the server this agent is configured and listens for sensing.
    fn joined(&mut self) -> Result<(), AgentError>;
    /// Waits up to `timeout` for sensing.
    fn next_sensing(&mut self, timeout: Duration) -> Result<Next, AgentError>;
    fn send_command(&mut self, c: Command) -> Result<(), AgentError>;
    /// Whether the server still lives (asked only after a quiet wait).
    fn server_alive(&mut self) -> bool;
}

/// What an agent computes from each sensing: one robot's controller. The configured
/// controllers and the echo floor are policies ([`Brain`]); a controller of one's own is any
/// `FnMut(&Sensing) -> Command`, run with [`drive_with`] (or `runtime::run_agent_with`). It
/// sees this robot's sensing only, never the map or another robot's state.
pub trait Policy {
    fn command(&mut self, sensing: &Sensing) -> Command;
}

impl<F: FnMut(&Sensing) -> Command> Policy for F {
    fn command(&mut self, sensing: &Sensing) -> Command {
        self(sensing)
    }
}

/// Runs one agent over `link`: waits for its configuration, joins, then answers every
/// sensing with the configured controller (or the echo floor) until told to stop.
pub fn drive(
    link: &mut dyn AgentTransport,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    brain: Brain,
) -> Result<AgentExit, AgentError> {
    let join = Join {
        id,
        timeout: join_timeout,
        stop,
    };
    match brain {
        Brain::Controller => drive_named(
            link,
            join,
            |c| AgentHello::new(c.params.kind.name(), VERSION),
            |config| {
                let mut agent = Agent::new(config);
                move |s: &Sensing| agent.step(s)
            },
        ),
        Brain::Echo => drive_named(
            link,
            join,
            |_| AgentHello::new("echo", VERSION),
            |_| {
                move |s: &Sensing| Command {
                    robot_id: id,
                    tick: s.tick,
                    ..Command::default()
                }
            },
        ),
    }
}

/// The version an agent of this crate reports: `robot-agent 0.1.0`.
pub const VERSION: &str = concat!("robot-agent ", env!("CARGO_PKG_VERSION"));

/// Who joins, within what time, stopped by what.
#[derive(Clone, Copy)]
pub struct Join<'a> {
    pub id: u32,
    pub timeout: Duration,
    pub stop: &'a AtomicBool,
}

/// What a controller of one's own reports unless it names itself ([`drive_named`]): this
/// program's file name, and this crate's version with `(own policy)`.
pub fn own_policy_hello() -> AgentHello {
    let program = std::env::args_os()
        .next()
        .map(std::path::PathBuf::from)
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "custom".into());
    AgentHello::new(&program, &format!("{VERSION} (own policy)"))
}

/// [`drive`] with a policy of the caller's own: `make` builds it from the robot's
/// configuration (goal, gains, `robot_id`) once the server has sent it.
pub fn drive_with<P: Policy>(
    link: &mut dyn AgentTransport,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    make: impl FnOnce(AgentConfig) -> P,
) -> Result<AgentExit, AgentError> {
    let join = Join {
        id,
        timeout: join_timeout,
        stop,
    };
    drive_named(link, join, |_| own_policy_hello(), make)
}

/// [`drive_with`] that says what it runs: `hello` names the controller from the robot's
/// configuration, and the agent tells the server before it joins.
pub fn drive_named<P: Policy>(
    link: &mut dyn AgentTransport,
    join: Join<'_>,
    hello: impl FnOnce(&AgentConfig) -> AgentHello,
    make: impl FnOnce(AgentConfig) -> P,
) -> Result<AgentExit, AgentError> {
    let Join {
        id,
        timeout: join_timeout,
        stop,
    } = join;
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
    link.hello(&hello(&config))?;
    link.joined()?;
    serve(link, make(config), stop)
}

fn serve<P: Policy>(
    link: &mut dyn AgentTransport,
    mut policy: P,
    stop: &AtomicBool,
) -> Result<AgentExit, AgentError> {
    loop {
        match link.next_sensing(LIVENESS_POLL)? {
            Next::Sensing(s) => link.send_command(policy.command(&s))?,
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

/// What an agent is told on its command line to join its run.
pub struct Joining<'a> {
    pub run: &'a RunId,
    pub id: u32,
    /// `--connect`: the server's endpoint, for a transport that connects.
    pub connect: Option<&'a str>,
    pub join_timeout: Duration,
    /// Set by SIGINT or SIGTERM sent to the agent.
    pub stop: Arc<AtomicBool>,
    pub brain: Brain,
    /// Zenoh: TLS, credentials and `--zenoh-config` (empty for iceoryx2).
    pub zenoh: &'a crate::zenoh_config::ClientSecurity,
}

/// One transport as an agent process joins over it.
pub trait AgentSide: Sync {
    fn id(&self) -> TransportId;
    /// Whether it reaches its server at an endpoint (`--connect`).
    fn connects(&self) -> bool {
        false
    }
    /// Joins the run and drives the agent (`link::drive`) until it ends.
    fn join(&self, how: &Joining<'_>) -> Result<AgentExit, AgentError>;
}
