//! An agent as its own process: receives its configuration and, every tick, its own sensing
//! over iceoryx2; answers each sensing with one command (the loop is [`link::drive`], shared
//! with the Zenoh transport).
//!
//! The agent opens only its own robot's services ([`AgentPorts`], declared with the server's
//! side in [`shared_types::contract`]), so it cannot see any other robot's data. Joining is
//! event-driven: the agent says [`Attached`](AgentEventKind::Attached) once its ports are
//! open, the server answers with a [`Control::configure`], the agent says
//! [`Joined`](AgentEventKind::Joined). It ends on [`ControlKind::Stop`], when its server's
//! process is gone, or on a signal sent to it alone (the server starts it in a process group
//! of its own, so a terminal's Ctrl-C reaches only the server).

use crate::link::{self, AgentTransport, Next};
pub use crate::link::{AgentError, AgentExit, Brain};
use iceoryx2::port::listener::ListenerWaitError;
use shared_types::contract::{self, AgentEventKind, AgentPorts, ContractError, ControlKind, Wake};
use shared_types::services::{self, RunId};
use shared_types::wire::AgentHello;
use shared_types::{AgentConfig, Command, Sensing};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often a joining agent says `Attached` again and checks its server. Joining is
/// event-driven (the configuration wakes the agent at once); this poll is only a fallback,
/// and is slow because a thousand agents polling fast would starve the server that is
/// starting them.
const JOIN_POLL: Duration = Duration::from_millis(1000);
/// How often an agent started before its robot's services exist looks again.
const OPEN_RETRY: Duration = Duration::from_millis(20);

fn failed(e: String) -> AgentError {
    AgentError::Failed(e)
}

/// What woke the agent (several at once when notifications coalesced).
#[derive(Debug, Clone, Copy, Default)]
struct Woken {
    sensing: bool,
    control: bool,
}

impl Woken {
    /// Look at everything (at the start, and after a quiet wait: covers a lost wake-up).
    const ALL: Woken = Woken {
        sensing: true,
        control: true,
    };
}

/// One agent process's iceoryx2 ports and the checks it needs while waiting.
struct Link<'a> {
    ports: AgentPorts,
    run: &'a RunId,
    stop: &'a AtomicBool,
    /// What the last wait announced and is not handled yet.
    woken: Woken,
}

impl Link<'_> {
    /// Waits up to `d` for a wake-up. A signal interrupting the wait (SIGSTOP/SIGCONT, a
    /// debugger) is no error: it counts as a timeout.
    fn wait(&self, d: Duration) -> Result<Option<Woken>, AgentError> {
        let mut w = Woken::default();
        let mut any = false;
        let record = |a: iceoryx2::prelude::EventActivation| {
            any = true;
            match Wake::from_event(a.id) {
                Some(Wake::Sensing) => w.sensing = true,
                Some(Wake::Control) => w.control = true,
                None => {}
            }
        };
        match self.ports.wake.timed_wait(record, d) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(failed(format!("wait: {e:?}"))),
        }
        Ok(any.then_some(w))
    }

    /// After a quiet wait: the reason to end, if any.
    fn quiet_exit(&self) -> Option<AgentExit> {
        if self.stop.load(Ordering::Relaxed) {
            Some(AgentExit::Interrupted)
        } else if services::live_server_pid(self.run).is_none() {
            Some(AgentExit::ServerGone)
        } else {
            None
        }
    }

    /// Drains the control service: `Err(Stopped)` on a stop, else the newest configuration.
    fn control(&self) -> Result<Result<Option<AgentConfig>, AgentExit>, AgentError> {
        let mut config = None;
        while let Some(c) = self
            .ports
            .control
            .receive()
            .map_err(|e| failed(format!("receive control: {e:?}")))?
        {
            match c.kind {
                ControlKind::Stop => return Ok(Err(AgentExit::Stopped)),
                ControlKind::Configure => config = Some(c.config),
            }
        }
        Ok(Ok(config))
    }

    /// The newest sensing waiting, if any.
    fn latest_sensing(&self) -> Result<Option<Sensing>, AgentError> {
        let mut latest = None;
        while let Some(s) = self
            .ports
            .sense
            .receive()
            .map_err(|e| failed(format!("receive sensing: {e:?}")))?
        {
            latest = Some(*s);
        }
        Ok(latest)
    }
}

impl AgentTransport for Link<'_> {
    /// Says `Attached` and waits for the configuration, saying it again on every quiet poll
    /// in case the event was lost (a full socket while the server was busy starting other
    /// agents; such a failed notification is not an error here).
    fn configuration(
        &mut self,
        timeout: Duration,
    ) -> Result<Result<AgentConfig, AgentExit>, AgentError> {
        let deadline = Instant::now() + timeout;
        let mut quiet = true;
        loop {
            if quiet {
                let _ = self.ports.tell(AgentEventKind::Attached);
            }
            match self.control()? {
                Ok(Some(c)) => return Ok(Ok(c)),
                Ok(None) => {}
                Err(exit) => return Ok(Err(exit)),
            }
            quiet = self.wait(JOIN_POLL)?.is_none();
            if quiet {
                if let Some(exit) = self.quiet_exit() {
                    return Ok(Err(exit));
                }
                if Instant::now() > deadline {
                    return Err(failed(format!(
                        "no configuration from the server within {timeout:?}"
                    )));
                }
            }
        }
    }

    /// A file in the run's directory (`shared_types::hello`), which is on this host.
    fn hello(&mut self, hello: &AgentHello) -> Result<(), AgentError> {
        shared_types::hello::write(self.run, self.ports.robot, hello)
            .map_err(|e| failed(format!("writing this agent's hello: {e}")))
    }

    fn joined(&mut self) -> Result<(), AgentError> {
        self.ports.tell(AgentEventKind::Joined).map_err(failed)
    }

    /// Per tick one wake-up, one sensing; the control service is read only when announced.
    fn next_sensing(&mut self, timeout: Duration) -> Result<Next, AgentError> {
        loop {
            let w = std::mem::take(&mut self.woken);
            if w.control
                && let Err(exit) = self.control()?
            {
                return Ok(Next::Exit(exit));
            }
            if w.sensing
                && let Some(s) = self.latest_sensing()?
            {
                return Ok(Next::Sensing(s));
            }
            match self.wait(timeout)? {
                Some(w) => self.woken = w,
                None => {
                    self.woken = Woken::ALL;
                    return Ok(Next::Quiet);
                }
            }
        }
    }

    fn send_command(&mut self, c: Command) -> Result<(), AgentError> {
        self.ports.send_command(c).map_err(failed)
    }

    /// A file read: only after a quiet wait.
    fn server_alive(&mut self) -> bool {
        services::live_server_pid(self.run).is_some()
    }
}

/// The agent table's row for iceoryx2 (`crate::transports`).
pub struct Iceoryx2;

impl link::AgentSide for Iceoryx2 {
    fn id(&self) -> shared_types::transport::TransportId {
        shared_types::transport::ICEORYX2
    }
    fn join(&self, how: &link::Joining<'_>) -> Result<AgentExit, AgentError> {
        run_agent(how.run, how.id, how.join_timeout, &how.stop, how.brain)
    }
}

/// Runs robot `id` of run `run` until the server stops it, goes away, or `stop` is set.
/// `join_timeout` bounds the wait for the configuration (the server passes its own, which
/// grows with the number of agents).
pub fn run_agent(
    run: &RunId,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    brain: Brain,
) -> Result<AgentExit, AgentError> {
    with_link(run, id, join_timeout, stop, |link| {
        link::drive(link, id, join_timeout, stop, brain)
    })
}

/// [`run_agent`] with a controller of the caller's own (see [`link::Policy`]): `make` builds
/// it from the robot's configuration. This is how a controller written outside this crate
/// runs as a process agent (`examples/custom-controller`).
pub fn run_agent_with<P: link::Policy>(
    run: &RunId,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    make: impl FnOnce(AgentConfig) -> P,
) -> Result<AgentExit, AgentError> {
    with_link(run, id, join_timeout, stop, |link| {
        link::drive_with(link, id, join_timeout, stop, make)
    })
}

/// Opens robot `id`'s ports in `run` (waiting for them while the server lives) and hands the
/// link to `f`.
fn with_link<T>(
    run: &RunId,
    id: u32,
    join_timeout: Duration,
    stop: &AtomicBool,
    f: impl FnOnce(&mut Link<'_>) -> Result<T, AgentError>,
) -> Result<T, AgentError> {
    if services::live_server_pid(run).is_none() {
        return Err(AgentError::NoSuchRun(format!(
            "no world server is running run {run} (no live server in {})",
            services::run_dir(run).display()
        )));
    }
    let node = contract::node(run, 0, None).map_err(|e| failed(e.to_string()))?;
    let deadline = Instant::now() + join_timeout;
    let ports = loop {
        match AgentPorts::open(&node, run, id) {
            Ok(ports) => break ports,
            // The server creates robot by robot while it starts agents: an agent started by
            // hand may be early. It waits while the server lives, up to the join timeout.
            Err(e @ ContractError::Open { .. }) => {
                let gone = services::live_server_pid(run).is_none();
                if gone || stop.load(Ordering::Relaxed) || Instant::now() > deadline {
                    return Err(AgentError::NoSuchRun(format!(
                        "run {run} has no robot {id} ({e})"
                    )));
                }
                std::thread::sleep(OPEN_RETRY);
            }
            Err(e @ ContractError::Create { .. }) => return Err(failed(e.to_string())),
        }
    };
    let mut link = Link {
        ports,
        run,
        stop,
        woken: Woken::ALL,
    };
    f(&mut link)
    // The ports, then the node, are dropped here: the agent's iceoryx2 files go with them.
}
