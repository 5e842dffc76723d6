//! What every process transport keeps per robot about its agent, and the join checks they
//! share: the agent's state, the process this server spawned for it, who has not joined.

use super::LinkError;
use shared_types::Command;
use shared_types::children::{self, Late};
use std::process::Child;
use std::time::{Duration, Instant};

/// Where one robot's agent stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum State {
    /// Started (or awaited), not joined yet.
    Joining,
    Live,
    Down,
}

/// One robot's agent as a transport tracks it.
pub(super) trait Slot {
    fn state(&self) -> State;
    /// The agent process this server spawned for the robot (none for agents started elsewhere).
    fn child(&mut self) -> &mut Option<Child>;
    /// Realtime: the newest command its agent sent.
    fn latest(&self) -> Option<Command>;
}

/// Realtime: each robot's newest command while its agent is live, none otherwise.
pub(super) fn latest_commands<S: Slot>(robots: &[S], commands: &mut [Option<Command>]) {
    for (r, c) in robots.iter().zip(commands.iter_mut()) {
        *c = if r.state() == State::Live {
            r.latest()
        } else {
            None
        };
    }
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
pub(super) fn reap_spawned<S: Slot>(robots: &mut [S], grace: Duration) -> children::Reaped {
    let running: Vec<Child> = robots.iter_mut().filter_map(|r| r.child().take()).collect();
    children::reap_all(running, grace, Late::Kill)
}

/// Fails with the first spawned agent that exited before it joined (it never will).
pub(super) fn exited_while_joining<S: Slot>(robots: &mut [S]) -> Result<(), LinkError> {
    for (i, r) in robots.iter_mut().enumerate() {
        if r.state() != State::Joining {
            continue;
        }
        let child = r.child();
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
pub(super) fn not_joined<S: Slot>(robots: &[S]) -> String {
    let missing: Vec<String> = robots
        .iter()
        .enumerate()
        .filter(|(_, r)| r.state() == State::Joining)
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

    struct S(State, Option<Child>);
    impl Slot for S {
        fn state(&self) -> State {
            self.0
        }
        fn child(&mut self) -> &mut Option<Child> {
            &mut self.1
        }
        fn latest(&self) -> Option<Command> {
            None
        }
    }

    #[test]
    fn names_at_most_ten_robots_that_did_not_join() {
        let robots: Vec<S> = (0..13)
            .map(|i| S(if i == 1 { State::Live } else { State::Joining }, None))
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
        let mut robots = vec![S(State::Joining, Some(child))];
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
        assert!(robots[0].1.is_none(), "the reaped child is let go");
    }
}
