//! An agent as its own process: receives its configuration and, every tick, its own sensing
//! over iceoryx2; answers each sensing with one command.
//!
//! The agent opens only its own services (`services::sense`, `config`, `command` for its id,
//! plus the shared `command_ready` event), so it cannot see any other robot's data.

use crate::Agent;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use shared_types::services::{self, HELLO_TICK, RunId, STOP_TICK};
use shared_types::{AgentConfig, Command, Sensing};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a waiting agent checks that its server still lives.
const LIVENESS_POLL: Duration = Duration::from_millis(100);

/// How an agent's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentExit {
    /// The server said stop.
    Stopped,
    /// The server's process is gone.
    ServerGone,
    /// SIGINT or SIGTERM.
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

fn failed<E: std::fmt::Debug>(what: &'static str) -> impl Fn(E) -> AgentError {
    move |e| AgentError::Failed(format!("{what}: {e:?}"))
}

fn no_robot<E: std::fmt::Debug>(run: &RunId, id: u32) -> impl Fn(E) -> AgentError {
    let run = run.clone();
    move |e| AgentError::NoSuchRun(format!("run {run} has no robot {id} ({e:?})"))
}

/// What an agent process computes per sensing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Brain {
    /// The configured controller.
    Controller,
    /// Answer at once with a zero command: the transport floor for benchmarks.
    Echo,
}

/// Runs robot `id` of run `run` until the server stops it, goes away, or `stop` is set.
pub fn run_agent(
    run: &RunId,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    brain: Brain,
) -> Result<AgentExit, AgentError> {
    if services::live_server_pid(run).is_none() {
        return Err(AgentError::NoSuchRun(format!(
            "no world server is running run {run} (no live server in {})",
            services::run_dir(run).display()
        )));
    }
    let cfg = services::iox_config(run, 0).map_err(AgentError::Failed)?;
    let node = NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(failed("cannot create the iceoryx2 node"))?;

    let sense = node
        .service_builder(&services::sense(run, id))
        .publish_subscribe::<Sensing>()
        .open()
        .map_err(no_robot(run, id))?;
    let sense_sub = sense
        .subscriber_builder()
        .create()
        .map_err(failed("sense subscriber"))?;
    let wake = node
        .service_builder(&services::sense(run, id))
        .event()
        .open()
        .map_err(no_robot(run, id))?;
    let listener = wake
        .listener_builder()
        .create()
        .map_err(failed("wake-up listener"))?;
    let config = node
        .service_builder(&services::config(run, id))
        .publish_subscribe::<AgentConfig>()
        .open()
        .map_err(no_robot(run, id))?;
    let config_sub = config
        .subscriber_builder()
        .create()
        .map_err(failed("config subscriber"))?;
    let cmd = node
        .service_builder(&services::command(run, id))
        .publish_subscribe::<Command>()
        .open()
        .map_err(no_robot(run, id))?;
    let cmd_pub = cmd
        .publisher_builder()
        .create()
        .map_err(failed("command publisher"))?;
    let ready = node
        .service_builder(&services::command_ready(run))
        .event()
        .open()
        .map_err(no_robot(run, id))?;
    let notifier = ready
        .notifier_builder()
        .default_event_id(EventId::new(id as usize))
        .create()
        .map_err(failed("ready notifier"))?;

    let alive = || services::live_server_pid(run).is_some();
    // Whether anything woke us before the timeout. A signal (SIGSTOP/SIGCONT, a debugger)
    // interrupting the wait is no error: it counts as a timeout.
    let wait = |d: Duration| match listener.timed_wait(|_| {}, d) {
        Ok(n) => Ok(n > 0),
        Err(ListenerWaitError::InterruptSignal) => Ok(false),
        Err(e) => Err(AgentError::Failed(format!("wait: {e:?}"))),
    };

    // Join: the server sends the configuration (and a wake-up) until we say hello.
    let deadline = Instant::now() + join_timeout;
    let config = loop {
        if let Some(s) = config_sub.receive().map_err(failed("receive config"))? {
            break *s;
        }
        if stop.load(Ordering::Relaxed) {
            return Ok(AgentExit::Interrupted);
        }
        if !alive() {
            return Ok(AgentExit::ServerGone);
        }
        if Instant::now() > deadline {
            return Err(AgentError::Failed(format!(
                "no configuration from the server within {join_timeout:?}"
            )));
        }
        wait(LIVENESS_POLL)?;
    };
    if config.robot_id != id {
        return Err(AgentError::Failed(format!(
            "configuration for robot {} sent to robot {id}",
            config.robot_id
        )));
    }
    let mut agent = Agent::new(config);
    let send = |c: Command| -> Result<(), AgentError> {
        cmd_pub.send_copy(c).map_err(failed("send command"))?;
        notifier.notify().map_err(failed("notify"))?;
        Ok(())
    };
    send(Command {
        robot_id: id,
        tick: HELLO_TICK,
        ..Command::default()
    })?;

    // Per tick: one wake-up, one sensing, one command, one notification. The server's
    // liveness (a file read) and the stop flag are checked only when a wait times out.
    loop {
        let mut latest: Option<Sensing> = None;
        while let Some(s) = sense_sub.receive().map_err(failed("receive sensing"))? {
            latest = Some(*s);
        }
        match latest {
            Some(s) if s.tick == STOP_TICK => return Ok(AgentExit::Stopped),
            Some(s) if brain == Brain::Echo => send(Command {
                robot_id: id,
                tick: s.tick,
                ..Command::default()
            })?,
            Some(s) => send(agent.step(&s))?,
            None => {
                // Configuration re-sends that raced with the hello.
                while config_sub
                    .receive()
                    .map_err(failed("receive config"))?
                    .is_some()
                {}
                if !wait(LIVENESS_POLL)? {
                    if stop.load(Ordering::Relaxed) {
                        return Ok(AgentExit::Interrupted);
                    }
                    if !alive() {
                        return Ok(AgentExit::ServerGone);
                    }
                }
            }
        }
    }
}
