//! What every process transport keeps per robot about its agent, and what they share to
//! start, track and stop agents: the agent's state and restarts ([`AgentSlot`]), the
//! command line a spawned agent gets ([`agent_command`]), its stderr, the join checks, who
//! has not joined, the reaping, and the tick and join wait over a transport's own ports
//! ([`exchange`], [`Ports`]). iceoryx2 (`process.rs`) and Zenoh (`zenoh/link.rs`) add
//! only their own ports.

mod exchange;

pub(super) use exchange::{Ports, await_joined, exchange};

use super::{LinkError, ProcessOptions};
use shared_types::Command;
use shared_types::children::{self, Late};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// Environment variables that tell every spawned agent its run and robot (they are also
/// passed as `--run ID --id N`).
pub const AGENT_RUN_ENV: &str = "RENDEZVOUS_RUN_ID";
pub const AGENT_ID_ENV: &str = "RENDEZVOUS_ROBOT_ID";

/// Where one robot's agent stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum State {
    /// Started (or awaited), not joined yet.
    Joining,
    Live,
    Down,
}

/// One robot's agent as a transport tracks it; `link` is what the transport adds (its
/// ports, its per-tick flags).
pub(super) struct AgentSlot<T> {
    pub state: State,
    /// The agent process this server spawned for the robot (none for agents started
    /// elsewhere).
    pub child: Option<Child>,
    /// Realtime: the newest command its agent sent.
    pub latest: Option<Command>,
    /// Agents started for this robot so far (a restart makes it 2 or more).
    pub starts: u32,
    /// Times an agent joined for this robot (a second join is the robot coming back up).
    pub joins: u32,
    pub link: T,
}

impl<T> AgentSlot<T> {
    /// A robot whose agent has not joined yet.
    pub fn new(link: T) -> Self {
        Self {
            state: State::Joining,
            child: None,
            latest: None,
            starts: 0,
            joins: 0,
            link,
        }
    }

    /// Starts robot `i`'s agent ([`spawn_agent`]): it is to join next.
    pub fn spawn(&mut self, p: &ProcessOptions, i: usize, extra: &[&str]) -> Result<(), LinkError> {
        let child = spawn_agent(p, i, extra)?;
        self.spawned(child);
        Ok(())
    }

    /// A new agent process for the robot: it is to join next.
    pub fn spawned(&mut self, child: Child) {
        self.child = Some(child);
        self.starts += 1;
        self.state = State::Joining;
        self.latest = None;
    }

    /// Its agent joined: the robot is live. `true` when an agent had joined before (a
    /// restarted one: the robot comes back up).
    pub fn joined(&mut self) -> bool {
        self.state = State::Live;
        self.latest = None;
        self.joins += 1;
        self.joins > 1
    }

    /// Its agent is gone: the robot holds still. The process, if this server spawned one
    /// and still holds it, is handed back to be reaped.
    pub fn down(&mut self) -> Option<Child> {
        self.state = State::Down;
        self.latest = None;
        self.child.take()
    }

    /// A robot whose agent joined before is joining again (a restart; Zenoh's restarted
    /// agents rejoin through the tick, iceoryx2's are awaited where they are restarted).
    #[cfg(any(test, feature = "zenoh"))]
    pub fn rejoining(&self) -> bool {
        self.state == State::Joining && self.joins > 0
    }
}

/// Realtime: each robot's newest command while its agent is live, none otherwise.
pub(super) fn latest_commands<T>(robots: &[AgentSlot<T>], commands: &mut [Option<Command>]) {
    for (r, c) in robots.iter().zip(commands.iter_mut()) {
        *c = if r.state == State::Live {
            r.latest
        } else {
            None
        };
    }
}

/// The command that starts robot `i`'s agent: the agent program and its arguments, `extra`
/// (the transport's own, e.g. `--connect`), then `--run ID --id N --join-timeout S`, with
/// the run and robot in its environment too. The join timeout is the server's own, so no
/// agent gives up before the server does.
pub(super) fn agent_command(p: &ProcessOptions, i: usize, extra: &[&str]) -> std::process::Command {
    let mut cmd = std::process::Command::new(&p.agent_bin);
    cmd.args(&p.agent_args)
        .args(extra)
        .args(["--run", p.run.as_str(), "--id", &i.to_string()])
        .arg("--join-timeout")
        .arg(p.join_timeout.as_secs_f64().to_string())
        .env(AGENT_RUN_ENV, p.run.as_str())
        .env(AGENT_ID_ENV, i.to_string())
        .stdin(Stdio::null())
        .stderr(Stdio::piped());
    cmd
}

/// Starts robot `i`'s agent ([`agent_command`]) in a process group of its own (a Ctrl-C
/// meant for the server never reaches it), its stderr forwarded line by line.
pub(super) fn spawn_agent(
    p: &ProcessOptions,
    i: usize,
    extra: &[&str],
) -> Result<Child, LinkError> {
    let mut cmd = agent_command(p, i, extra);
    let mut child = children::own_process_group(&mut cmd).spawn().map_err(|e| {
        LinkError(format!(
            "cannot start agent {i} ({}): {e}",
            p.agent_bin.display()
        ))
    })?;
    if let Some(pipe) = child.stderr.take() {
        forward_stderr(i, pipe);
    }
    Ok(child)
}

/// Stack of a thread that forwards one agent's stderr: it holds a line buffer, nothing more.
const STDERR_THREAD_STACK: usize = 64 * 1024;

/// Copies agent `robot`'s stderr to the server's, whole line by whole line, each prefixed
/// with `[robot K] `, so the lines of many agents never interleave mid-line. The thread
/// ends when the agent closes its stderr (it exits).
fn forward_stderr(robot: usize, pipe: std::process::ChildStderr) {
    let run = move || {
        use std::io::{BufRead, Write};
        let mut reader = std::io::BufReader::new(pipe);
        let mut line = Vec::new();
        loop {
            line.clear();
            match reader.read_until(b'\n', &mut line) {
                Ok(0) | Err(_) => return,
                Ok(_) => {}
            }
            let text = String::from_utf8_lossy(&line);
            let text = text.trim_end_matches(['\n', '\r']);
            // One locked write per line: other threads' lines go before or after it.
            let _ = writeln!(std::io::stderr().lock(), "[robot {robot}] {text}");
        }
    };
    let spawned = std::thread::Builder::new()
        .name(format!("agent-{robot}-stderr"))
        .stack_size(STDERR_THREAD_STACK)
        .spawn(run);
    if let Err(e) = spawned {
        eprintln!("warning: cannot forward robot {robot}'s stderr: {e}");
    }
}

/// How long stopped agents may take, all together, to exit before they are killed.
pub(super) fn stop_grace(agents: usize) -> Duration {
    Duration::from_secs(1) + Duration::from_millis(2) * agents as u32
}

/// Lockstep: hands `receive` what is left of `timeout` until `pending` commands arrived
/// (`receive` says how many each call took) or the time is up; returns how many are missing.
pub(super) fn await_commands(
    mut pending: usize,
    timeout: Duration,
    mut receive: impl FnMut(Duration) -> Result<usize, LinkError>,
) -> Result<usize, LinkError> {
    let deadline = Instant::now() + timeout;
    while pending > 0 {
        let now = Instant::now();
        if now >= deadline {
            break;
        }
        pending = pending.saturating_sub(receive(deadline - now)?);
    }
    Ok(pending)
}

/// Reaps every agent process this server spawned within one shared `grace` (SIGKILL for
/// any still running after it).
pub(super) fn reap_spawned<T>(robots: &mut [AgentSlot<T>], grace: Duration) -> children::Reaped {
    let running: Vec<Child> = robots.iter_mut().filter_map(|r| r.child.take()).collect();
    children::reap_all(running, grace, Late::Kill)
}

/// Fails with the first spawned agent that exited before it joined (it never will).
pub(super) fn exited_while_joining<T>(robots: &mut [AgentSlot<T>]) -> Result<(), LinkError> {
    for (i, r) in robots.iter_mut().enumerate() {
        if r.state != State::Joining {
            continue;
        }
        let child = &mut r.child;
        if let Some(status) = child.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
            *child = None;
            return Err(LinkError(format!(
                "agent {i} exited while joining ({status})"
            )));
        }
    }
    Ok(())
}

/// The robots whose agents have not joined, for an error: "3, 5" or "0, 1, ... 9 and 12 more".
pub(super) fn not_joined<T>(robots: &[AgentSlot<T>]) -> String {
    let missing: Vec<String> = robots
        .iter()
        .enumerate()
        .filter(|(_, r)| r.state == State::Joining)
        .map(|(i, _)| i.to_string())
        .collect();
    let shown = missing[..missing.len().min(10)].join(", ");
    match missing.len().saturating_sub(10) {
        0 => shown,
        k => format!("{shown} and {k} more"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::services::RunId;

    fn slot(state: State, child: Option<Child>) -> AgentSlot<()> {
        AgentSlot {
            state,
            child,
            ..AgentSlot::new(())
        }
    }

    #[test]
    fn names_at_most_ten_robots_that_did_not_join() {
        let robots: Vec<_> = (0..13)
            .map(|i| slot(if i == 1 { State::Live } else { State::Joining }, None))
            .collect();
        assert_eq!(
            not_joined(&robots),
            "0, 2, 3, 4, 5, 6, 7, 8, 9, 10 and 2 more"
        );
        assert_eq!(not_joined(&robots[..3]), "0, 2");
    }

    #[test]
    fn a_spawned_agent_that_exited_while_joining_is_an_error() {
        let child = std::process::Command::new("true").spawn().unwrap();
        let mut robots = vec![slot(State::Joining, Some(child))];
        std::thread::sleep(std::time::Duration::from_millis(100));
        let mut err = exited_while_joining(&mut robots);
        for _ in 0..50 {
            if err.is_err() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
            err = exited_while_joining(&mut robots);
        }
        assert!(
            err.unwrap_err()
                .0
                .starts_with("agent 0 exited while joining")
        );
        assert!(robots[0].child.is_none(), "the reaped child is let go");
    }

    /// Join, down, restart, join again: only the second join is the robot coming back up,
    /// and a robot down or joining has no latest command.
    #[test]
    fn a_restarted_agent_joins_again_as_up() {
        let mut r = slot(State::Joining, None);
        assert!(!r.joined(), "a first join is no Up");
        r.latest = Some(Command::default());
        let mut commands = [None];
        latest_commands(std::slice::from_ref(&r), &mut commands);
        assert!(commands[0].is_some(), "live: its newest command");
        r.child = Some(std::process::Command::new("true").spawn().unwrap());
        let mut gone = r.down().expect("the spawned process is handed back");
        let _ = gone.wait();
        assert_eq!((r.state, r.latest.is_none()), (State::Down, true));
        latest_commands(std::slice::from_ref(&r), &mut commands);
        assert!(commands[0].is_none(), "down: none");
        r.spawned(std::process::Command::new("true").spawn().unwrap());
        assert_eq!((r.state, r.starts), (State::Joining, 1));
        assert!(r.rejoining());
        assert!(r.joined(), "a second join is an Up");
        assert!(!r.rejoining());
        let _ = r.child.take().map(|mut c| c.wait());
    }

    fn options() -> ProcessOptions {
        let mut p = ProcessOptions::new(RunId::parse("t-1").unwrap(), "/bin/sh".into(), 4);
        p.agent_args = vec!["-c".into(), "exit 0".into()];
        p.join_timeout = Duration::from_millis(2500);
        p
    }

    #[test]
    fn an_agent_gets_its_arguments_then_the_transports_then_run_and_robot() {
        let cmd = agent_command(&options(), 3, &["--connect", "tcp/127.0.0.1:9"]);
        let args: Vec<_> = cmd.get_args().map(|a| a.to_str().unwrap()).collect();
        assert_eq!(
            args,
            [
                "-c",
                "exit 0",
                "--connect",
                "tcp/127.0.0.1:9",
                "--run",
                "t-1",
                "--id",
                "3",
                "--join-timeout",
                "2.5"
            ]
        );
        let env: Vec<_> = cmd
            .get_envs()
            .map(|(k, v)| (k.to_str().unwrap(), v.and_then(|v| v.to_str())))
            .collect();
        assert!(env.contains(&(AGENT_RUN_ENV, Some("t-1"))), "{env:?}");
        assert!(env.contains(&(AGENT_ID_ENV, Some("3"))), "{env:?}");
    }

    #[test]
    fn spawned_agents_are_reaped_and_a_missing_program_is_named() {
        let mut robots: Vec<_> = (0..2).map(|_| AgentSlot::new(())).collect();
        for (i, r) in robots.iter_mut().enumerate() {
            r.spawned(spawn_agent(&options(), i, &[]).unwrap());
        }
        let reaped = reap_spawned(&mut robots, stop_grace(2));
        assert_eq!((reaped.on_time, reaped.late), (2, 0));
        assert!(robots.iter().all(|r| r.child.is_none()));
        let mut p = options();
        p.agent_bin = "/nonexistent/robot-agent".into();
        let e = spawn_agent(&p, 7, &[]).unwrap_err().0;
        assert!(
            e.starts_with("cannot start agent 7 (/nonexistent/robot-agent)"),
            "{e}"
        );
        assert!(stop_grace(1000) > stop_grace(1));
    }
}
