//! The tick and the join wait both process transports run, over what each does its own way
//! ([`Ports`]): iceoryx2 (`process.rs`) reads events from one listener and its ports, Zenoh
//! (`zenoh/link.rs`) a channel its callbacks fill. Which robots get sensing, how long a
//! lockstep tick waits, what realtime takes and when a joining run gives up are decided
//! here once.

use super::{AgentSlot, State, await_commands, exited_while_joining, latest_commands};
use crate::transport::{LinkError, ProcessOptions};
use shared_types::{Command, Sensing};
use std::time::{Duration, Instant};

/// How often a joining run looks for spawned agents that exited before joining.
pub(in crate::transport) const JOIN_POLL: Duration = Duration::from_millis(50);

/// A process transport's own part of [`exchange`] and [`await_joined`].
pub(in crate::transport) trait Ports {
    /// What the transport keeps per robot besides the shared slot.
    type Link;
    fn slots(&mut self) -> &mut [AgentSlot<Self::Link>];
    fn options(&self) -> &ProcessOptions;
    /// Before the sensing goes out: take what arrived between ticks (joins, leaves).
    fn before_send(&mut self, _tick: u64) {}
    /// Sends robot `robot`'s sensing to its live agent.
    fn send(&mut self, robot: usize, sensing: &Sensing) -> Result<(), LinkError>;
    /// Waits up to `timeout` (zero: only what is there) for what the agents sent and handles
    /// it; returns how many commands for `tick` filled their slot in `commands`.
    fn collect(
        &mut self,
        timeout: Duration,
        tick: u64,
        commands: &mut [Option<Command>],
    ) -> Result<usize, LinkError>;
    /// Lockstep, after the wait: `missing` live agents sent no command in time (dead agents
    /// are found and restarted here, as the transport can).
    fn after_lockstep(&mut self, missing: usize) -> Result<(), LinkError>;
    /// Realtime, after the newest commands were taken.
    fn after_realtime(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
    /// The error of a join that timed out, naming the robots still missing.
    fn not_joined(&self) -> LinkError;
    /// Until every robot's agent has joined ([`await_joined`]).
    fn wait_joined(&mut self, deadline: Instant) -> Result<(), LinkError>
    where
        Self: Sized,
    {
        await_joined(self, deadline, 0)
    }
}

/// One tick: every live agent gets its own sensing, then lockstep waits (at most the tick
/// timeout) for each one's command for this tick, and realtime takes each live agent's
/// newest command without waiting.
pub(in crate::transport) fn exchange<P: Ports>(
    p: &mut P,
    sensing: &[Sensing],
    commands: &mut [Option<Command>],
) -> Result<(), LinkError> {
    let tick = sensing.first().map_or(0, |s| s.tick);
    p.before_send(tick);
    let mut pending = 0usize;
    for (i, s) in sensing.iter().enumerate() {
        if p.slots().get(i).is_some_and(|r| r.state == State::Live) {
            p.send(i, s)?;
            pending += 1;
        }
    }
    if p.options().lockstep {
        let timeout = p.options().tick_timeout;
        let missing = await_commands(pending, timeout, |left| p.collect(left, tick, commands))?;
        p.after_lockstep(missing)
    } else {
        p.collect(Duration::ZERO, tick, &mut [])?;
        latest_commands(p.slots(), commands);
        p.after_realtime()
    }
}

/// Handles what the agents send until at most `most` robots are still joining (with
/// `most > 0`, only agents this server started count: hand-started ones may come later), or
/// fails at `deadline` naming the missing robots; a spawned agent that exits while joining
/// fails it at once.
pub(in crate::transport) fn await_joined<P: Ports>(
    p: &mut P,
    deadline: Instant,
    most: usize,
) -> Result<(), LinkError> {
    let mut next_poll = Instant::now() + JOIN_POLL;
    loop {
        let joining = p
            .slots()
            .iter()
            .filter(|r| r.state == State::Joining && (most == 0 || r.child.is_some()))
            .count();
        if joining <= most {
            return Ok(());
        }
        let now = Instant::now();
        if now >= next_poll {
            next_poll = now + JOIN_POLL;
            exited_while_joining(p.slots())?;
        }
        if now >= deadline {
            return Err(p.not_joined());
        }
        let wait = (deadline - now).min(next_poll.saturating_duration_since(now));
        p.collect(wait, u64::MAX, &mut [])?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::services::RunId;

    /// A transport whose agents answer from a script: `inbox` is what arrives at the next
    /// `collect`, `join_next` the robots whose agents join then.
    struct Scripted {
        slots: Vec<AgentSlot<()>>,
        opts: ProcessOptions,
        inbox: Vec<Command>,
        join_next: Vec<usize>,
        sent: Vec<usize>,
        missing: Option<usize>,
        collects: usize,
    }

    impl Scripted {
        fn new(states: &[State], lockstep: bool) -> Self {
            let mut opts = ProcessOptions::new(RunId::parse("t-x").unwrap(), "true".into(), 1);
            opts.lockstep = lockstep;
            opts.tick_timeout = Duration::from_millis(30);
            let slots = states
                .iter()
                .map(|&state| AgentSlot {
                    state,
                    ..AgentSlot::new(())
                })
                .collect();
            Self {
                slots,
                opts,
                inbox: Vec::new(),
                join_next: Vec::new(),
                sent: Vec::new(),
                missing: None,
                collects: 0,
            }
        }
    }

    fn command(robot: u32, tick: u64) -> Command {
        Command {
            robot_id: robot,
            tick,
            ..Command::default()
        }
    }

    fn sensing(robots: usize, tick: u64) -> Vec<Sensing> {
        (0..robots)
            .map(|i| Sensing {
                robot_id: i as u32,
                tick,
                ..Sensing::default()
            })
            .collect()
    }

    impl Ports for Scripted {
        type Link = ();
        fn slots(&mut self) -> &mut [AgentSlot<()>] {
            &mut self.slots
        }
        fn options(&self) -> &ProcessOptions {
            &self.opts
        }
        fn send(&mut self, robot: usize, _: &Sensing) -> Result<(), LinkError> {
            self.sent.push(robot);
            Ok(())
        }
        fn collect(
            &mut self,
            timeout: Duration,
            tick: u64,
            commands: &mut [Option<Command>],
        ) -> Result<usize, LinkError> {
            self.collects += 1;
            for i in std::mem::take(&mut self.join_next) {
                self.slots[i].joined();
            }
            if self.inbox.is_empty() {
                std::thread::sleep(timeout);
            }
            let mut filled = 0;
            for c in std::mem::take(&mut self.inbox) {
                let id = c.robot_id as usize;
                self.slots[id].latest = Some(c);
                if c.tick == tick && commands[id].is_none() {
                    commands[id] = Some(c);
                    filled += 1;
                }
            }
            Ok(filled)
        }
        fn after_lockstep(&mut self, missing: usize) -> Result<(), LinkError> {
            self.missing = Some(missing);
            Ok(())
        }
        fn not_joined(&self) -> LinkError {
            LinkError("not joined".into())
        }
    }

    /// Lockstep: only live agents get sensing; a command for another tick fills nothing;
    /// the tick waits its timeout for the silent agent and says one is missing.
    #[test]
    fn lockstep_sends_to_live_agents_and_counts_the_missing_command() {
        let mut p = Scripted::new(
            &[State::Live, State::Down, State::Live, State::Joining],
            true,
        );
        p.inbox = vec![command(0, 7), command(2, 6)];
        let mut commands = [None; 4];
        let started = Instant::now();
        exchange(&mut p, &sensing(4, 7), &mut commands).unwrap();
        assert_eq!(p.sent, [0, 2]);
        assert_eq!(commands[0].map(|c| c.tick), Some(7));
        assert!(commands[1..].iter().all(Option::is_none), "{commands:?}");
        assert_eq!(p.missing, Some(1));
        assert!(started.elapsed() >= p.opts.tick_timeout, "it waited");
    }

    /// Lockstep with every command in: no more waiting than it took, nothing missing.
    #[test]
    fn lockstep_stops_waiting_once_every_command_is_in() {
        let mut p = Scripted::new(&[State::Live, State::Live], true);
        p.opts.tick_timeout = Duration::from_secs(30);
        p.inbox = vec![command(1, 3), command(0, 3)];
        let mut commands = [None; 2];
        let started = Instant::now();
        exchange(&mut p, &sensing(2, 3), &mut commands).unwrap();
        assert!(started.elapsed() < Duration::from_secs(5));
        assert_eq!((p.missing, p.collects), (Some(0), 1));
        assert!(commands.iter().all(Option::is_some));
    }

    /// Realtime: one look at what is there, then each live agent's newest command,
    /// whatever its tick; a down robot gets none.
    #[test]
    fn realtime_takes_the_newest_command_of_live_agents_without_waiting() {
        let mut p = Scripted::new(&[State::Live, State::Live, State::Down], false);
        p.opts.tick_timeout = Duration::from_secs(30);
        p.slots[2].latest = Some(command(2, 1));
        p.inbox = vec![command(0, 4), command(0, 5)];
        let mut commands = [None; 3];
        exchange(&mut p, &sensing(3, 9), &mut commands).unwrap();
        assert_eq!(p.collects, 1);
        assert_eq!(commands[0].map(|c| c.tick), Some(5));
        assert_eq!((commands[1], commands[2]), (None, None));
        assert_eq!(p.missing, None, "no lockstep wait");
    }

    /// The join wait ends when the agents joined; with `most > 0`, robots without a spawned
    /// process (started by hand) do not hold it; past the deadline it names who is missing.
    #[test]
    fn the_join_wait_ends_on_joins_and_fails_at_its_deadline() {
        let mut p = Scripted::new(&[State::Joining, State::Joining], true);
        p.join_next = vec![0, 1];
        await_joined(&mut p, Instant::now() + Duration::from_secs(30), 0).unwrap();
        assert!(p.slots.iter().all(|r| r.state == State::Live));

        let mut p = Scripted::new(&[State::Joining], true);
        await_joined(&mut p, Instant::now() + Duration::from_secs(30), 1).unwrap();
        let e = await_joined(&mut p, Instant::now() + Duration::from_millis(80), 0);
        assert_eq!(e.unwrap_err().0, "not joined");
    }
}
