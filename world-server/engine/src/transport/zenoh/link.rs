//! [`ZenohAgents`]: the [`AgentLink`] over Zenoh, for spawned and for external agents.

use super::ZenohOptions;
use super::session::{Declared, Incoming};
use crate::transport::ProcessOptions;
use crate::transport::roster::{self, AgentSlot, Ports, State};
use crate::transport::{AgentLink, LinkError, LinkEvent, LinkEventKind, Teardown};
use shared_types::wire;
use shared_types::{AgentConfig, Command, Sensing};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// What Zenoh keeps per robot besides its [`AgentSlot`].
pub(in crate::transport) struct Pending {
    /// Lockstep: sent this tick's sensing, its command not in yet.
    pending: bool,
}

type Robot = AgentSlot<Pending>;

/// The run's agents over Zenoh; dropping it stops them (and reaps those it spawned).
pub struct ZenohAgents {
    opts: ZenohOptions,
    robots: Vec<Robot>,
    rx: Receiver<Incoming>,
    events: Vec<LinkEvent>,
    /// Warnings already printed (an unreadable message is named once, not every tick).
    warned: std::collections::BTreeSet<String>,
    buf: Vec<u8>,
    joined_after: Duration,
    /// The agents were stopped (`shut_down`): the drop only closes the session.
    shut: bool,
    // Last: publishers and subscribers go before the session.
    declared: Declared,
}

impl ZenohAgents {
    /// Listens, spawns the agents (unless external) and waits, up to the join timeout, until
    /// every robot's agent has joined; the error names the robots still missing.
    pub fn start(configs: &[AgentConfig], opts: ZenohOptions) -> Result<Self, LinkError> {
        let started = Instant::now();
        let (tx, rx) = channel();
        let run = opts.process.run.as_str().to_string();
        let shared = Arc::new(configs.to_vec());
        let declared = Declared::open(&run, &opts.listen, &opts.security, shared, tx)?;
        let robots = configs
            .iter()
            .map(|_| Robot::new(Pending { pending: false }))
            .collect();
        let mut me = Self {
            opts,
            robots,
            rx,
            events: Vec::new(),
            warned: Default::default(),
            buf: Vec::with_capacity(512),
            joined_after: Duration::ZERO,
            shut: false,
            declared,
        };
        if !me.opts.external {
            for i in 0..me.robots.len() {
                if !me.opts.process.spawn_skip.contains(&(i as u32)) {
                    me.spawn(i)?;
                }
            }
        }
        me.wait_joined(started + me.opts.process.join_timeout)?;
        me.joined_after = started.elapsed();
        Ok(me)
    }

    /// How long the start took, until every agent had joined.
    pub fn joined_after(&self) -> Duration {
        self.joined_after
    }

    /// Starts robot `i`'s agent here, connecting to this server's endpoint.
    fn spawn(&mut self, i: usize) -> Result<(), LinkError> {
        let connect = ["--connect", self.opts.connect.as_str()];
        self.robots[i].spawn(&self.opts.process, i, &connect)
    }

    /// Handles one message; returns 1 when it settles a robot still pending for `tick`
    /// (its command arrived, or it went down).
    fn handle(&mut self, m: Incoming, tick: u64, commands: &mut [Option<Command>]) -> usize {
        match m {
            Incoming::Command(c) => {
                let Some(r) = self.robots.get_mut(c.robot_id as usize) else {
                    return 0;
                };
                if r.state != State::Live {
                    return 0;
                }
                r.latest = Some(c);
                match commands.get_mut(c.robot_id as usize) {
                    Some(slot @ None) if c.tick == tick && r.link.pending => {
                        *slot = Some(c);
                        r.link.pending = false;
                        1
                    }
                    _ => 0,
                }
            }
            Incoming::Alive(k) => {
                self.up(k);
                0
            }
            Incoming::Gone(k) => self.down(k),
            Incoming::Unreadable(what) => {
                if self.warned.insert(what.clone()) {
                    eprintln!("warning: ignored an unreadable zenoh message: {what}");
                }
                0
            }
        }
    }

    fn up(&mut self, k: u32) {
        let Some(r) = self.robots.get_mut(k as usize) else {
            return;
        };
        if r.state == State::Live {
            return;
        }
        if r.joined() {
            self.events.push(LinkEvent {
                robot: k,
                kind: LinkEventKind::Up,
            });
        }
    }

    /// Robot `k`'s agent left: the robot holds still; with `restart`, a spawned agent is
    /// started again (it joins while the run goes on). Returns 1 if this tick still waited
    /// for its command.
    fn down(&mut self, k: u32) -> usize {
        let restart = self.opts.process.restart && !self.opts.external;
        let Some(r) = self.robots.get_mut(k as usize) else {
            return 0;
        };
        if r.state != State::Live {
            return 0;
        }
        let was_pending = std::mem::take(&mut r.link.pending);
        if let Some(mut c) = r.down() {
            let _ = c.kill();
            let _ = c.wait();
        }
        self.events.push(LinkEvent {
            robot: k,
            kind: LinkEventKind::Down,
        });
        if restart && let Err(e) = self.spawn(k as usize) {
            eprintln!("warning: {e}");
        }
        usize::from(was_pending)
    }
}

impl Ports for ZenohAgents {
    type Link = Pending;
    fn slots(&mut self) -> &mut [Robot] {
        &mut self.robots
    }
    fn options(&self) -> &ProcessOptions {
        &self.opts.process
    }
    /// Joins and leaves that arrived between ticks, before choosing whom to send to; no
    /// robot waits for a command yet.
    fn before_send(&mut self, tick: u64) {
        while let Ok(m) = self.rx.try_recv() {
            self.handle(m, tick, &mut []);
        }
        for r in &mut self.robots {
            r.link.pending = false;
        }
    }
    fn send(&mut self, robot: usize, sensing: &Sensing) -> Result<(), LinkError> {
        wire::encode_sensing(sensing, &mut self.buf);
        self.declared.sensing[robot]
            .put(self.buf.as_slice())
            .wait()
            .map_err(|e| LinkError(format!("sending robot {robot}'s sensing: {e}")))?;
        self.robots[robot].link.pending = self.opts.process.lockstep;
        Ok(())
    }
    /// Waits up to `timeout` for one message, then takes every other one waiting. Returns
    /// how many commands for `tick` filled their slot, and how many pending robots left.
    fn collect(
        &mut self,
        timeout: Duration,
        tick: u64,
        commands: &mut [Option<Command>],
    ) -> Result<usize, LinkError> {
        let first = match self.rx.recv_timeout(timeout) {
            Ok(m) => m,
            Err(RecvTimeoutError::Timeout) => return Ok(0),
            Err(RecvTimeoutError::Disconnected) => {
                return Err(LinkError("the zenoh session closed".into()));
            }
        };
        let mut done = self.handle(first, tick, commands);
        while let Ok(m) = self.rx.try_recv() {
            done += self.handle(m, tick, commands);
        }
        Ok(done)
    }
    /// Restarted agents rejoin before the next tick.
    fn after_lockstep(&mut self, _missing: usize) -> Result<(), LinkError> {
        if self.robots.iter().any(AgentSlot::rejoining) {
            self.wait_joined(Instant::now() + self.opts.process.join_timeout)?;
        }
        Ok(())
    }
    fn not_joined(&self) -> LinkError {
        let shown = roster::not_joined(&self.robots);
        let how = if self.opts.external {
            format!(
                " (an agent joins with: robot-agent --connect {} --run {} --id K{}, its host \
                 being this server's address as the agent reaches it)",
                self.opts.listen,
                self.opts.process.run,
                agent_security_flags(&self.opts)
            )
        } else {
            String::new()
        };
        LinkError(format!(
            "robots {shown} had no agent join over zenoh within {:?}{how}",
            self.opts.process.join_timeout
        ))
    }
}

/// The flags an external agent needs besides `--connect` for this server's TLS and
/// credentials, for the hint of a join that timed out.
fn agent_security_flags(opts: &ZenohOptions) -> String {
    let sec = &opts.security;
    let mut flags = String::new();
    if robot_agent::zenoh_config::is_tls(&opts.listen) {
        flags.push_str(" --tls-ca CA.pem");
    }
    if sec.tls_client_ca.is_some() {
        flags.push_str(" --tls-cert AGENT.pem --tls-key AGENT.key");
    }
    if sec.users.is_some() {
        flags.push_str(" --zenoh-user USER --zenoh-password-file FILE");
    }
    flags
}

impl AgentLink for ZenohAgents {
    fn exchange(
        &mut self,
        sensing: &[Sensing],
        commands: &mut [Option<Command>],
    ) -> Result<(), LinkError> {
        roster::exchange(self, sensing, commands)
    }

    fn take_events(&mut self, out: &mut Vec<LinkEvent>) {
        out.append(&mut self.events);
    }

    /// Tells every agent to stop, then waits (one shared grace period) until the spawned
    /// agents are reaped and every agent's token is gone, so external agents get the stop
    /// before the session closes.
    fn shut_down(&mut self) -> Option<Teardown> {
        if std::mem::replace(&mut self.shut, true) {
            return None;
        }
        let start = Instant::now();
        let stop = wire::encode_stop();
        for p in &self.declared.control {
            let _ = p.put(stop.as_slice()).wait();
        }
        let grace = roster::stop_grace(self.robots.len());
        let deadline = start + grace;
        let reaped = roster::reap_spawned(&mut self.robots, grace);
        self.await_tokens_gone(deadline);
        Some(Teardown::since(start, 0, reaped))
    }
}

impl ZenohAgents {
    /// Until `deadline`, marks down every agent whose liveliness token goes.
    fn await_tokens_gone(&mut self, deadline: Instant) {
        while self.robots.iter().any(|r| r.state == State::Live) {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            match self.rx.recv_timeout(deadline - now) {
                Ok(Incoming::Gone(k)) => {
                    if let Some(r) = self.robots.get_mut(k as usize) {
                        r.state = State::Down;
                    }
                }
                Ok(_) => {}
                Err(_) => break,
            }
        }
    }
}

impl Drop for ZenohAgents {
    fn drop(&mut self) {
        self.shut_down();
        let _ = self.declared.session.close().wait();
    }
}
