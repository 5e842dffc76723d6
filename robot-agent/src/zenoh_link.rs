//! The agent's side over Zenoh (`robot-agent --connect tcp/HOST:PORT`): a client session to
//! the server's endpoint, nothing discovered, nothing shared but TCP.
//!
//! The agent subscribes to its own robot's sensing and control keys only
//! ([`shared_types::wire::keys`]), fetches its configuration from the server's queryable,
//! and then declares its liveliness token: the server counts it joined. It publishes its
//! commands express. The server's own token, or the loss of the connection, tells it the
//! server is gone.

use crate::link::{self, AgentTransport, Next};
use crate::link::{AgentError, AgentExit};
use crate::zenoh_config::{self, ClientSecurity, Entry, json_string, scouting_off};
use shared_types::services::RunId;
use shared_types::wire::{self, keys};
use shared_types::{AgentConfig, Command};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};

/// How often an agent asks again for its configuration while the server does not answer.
const CONFIG_RETRY: Duration = Duration::from_millis(50);

/// What the session's callbacks hand the agent's loop.
enum Incoming {
    Sensing(Vec<u8>),
    Control(Vec<u8>),
}

struct ZenohLink {
    run: String,
    id: u32,
    connect: String,
    rx: Receiver<Incoming>,
    /// Cleared when the server's liveliness token goes.
    server_alive: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    commands: Publisher<'static>,
    buf: Vec<u8>,
    token: Option<LivelinessToken>,
    _subscribers: Vec<Subscriber<()>>,
    // Last: everything above is undeclared before the session closes.
    session: zenoh::Session,
}

fn zerr(what: impl std::fmt::Display) -> impl FnOnce(zenoh::Error) -> AgentError {
    let what = what.to_string();
    move |e| AgentError::Failed(format!("{what}: {e}"))
}

/// A client of `connect` only: no scouting, no gossip; it gives up on the server after
/// `timeout` instead of retrying for ever. TLS and credentials from `security`, over its
/// `--zenoh-config` file if any.
fn config(
    connect: &str,
    timeout: Duration,
    security: &ClientSecurity,
) -> Result<zenoh::Config, AgentError> {
    const WHY: &str = "an agent is a client of its server's one endpoint";
    let mut ours = vec![
        Entry::new("mode", "\"client\"", WHY),
        Entry::new(
            "connect/endpoints",
            format!("[{}]", json_string(connect)),
            "--connect",
        ),
        Entry::new(
            "connect/timeout_ms",
            timeout.as_millis().to_string(),
            "--join-timeout",
        ),
        Entry::new("connect/exit_on_failure", "true", WHY),
        Entry::new("listen/endpoints", "[]", WHY),
    ];
    ours.extend(scouting_off());
    ours.extend(security.entries());
    zenoh_config::merged(security.config.as_deref(), &ours).map_err(AgentError::NoSuchRun)
}

/// Zenoh says only "Timeout!" when a server refused the TLS handshake or the credentials:
/// what to check, for a link that has them.
fn refusal_hint(connect: &str, security: &ClientSecurity) -> &'static str {
    match (zenoh_config::is_tls(connect), security.user.is_some()) {
        (true, _) => {
            " (a server that is up refuses the TLS handshake when --tls-ca is not the CA of its \
             certificate or the certificate does not name the HOST of --connect, and, with \
             mutual TLS, when this agent has no --tls-cert of the server's client CA; with \
             --zenoh-users, a wrong user or password)"
        }
        (false, true) => " (a server that is up refuses a wrong --zenoh-user or password)",
        (false, false) => "",
    }
}

fn forward(
    session: &zenoh::Session,
    key: String,
    tx: Sender<Incoming>,
    wrap: fn(Vec<u8>) -> Incoming,
) -> Result<Subscriber<()>, AgentError> {
    session
        .declare_subscriber(key.clone())
        .callback(move |s: Sample| {
            let _ = tx.send(wrap(s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(zerr(format!("subscriber {key}")))
}

impl ZenohLink {
    fn open(
        connect: &str,
        run: &RunId,
        id: u32,
        timeout: Duration,
        stop: Arc<AtomicBool>,
        security: &ClientSecurity,
    ) -> Result<Self, AgentError> {
        let run = run.as_str().to_string();
        let session = zenoh::open(config(connect, timeout, security)?)
            .wait()
            .map_err(|e| {
                AgentError::NoSuchRun(format!(
                    "cannot reach a server at {connect}: {e}{}",
                    refusal_hint(connect, security)
                ))
            })?;
        let (tx, rx) = channel();
        let sensing = forward(
            &session,
            keys::sensing(&run, id),
            tx.clone(),
            Incoming::Sensing,
        )?;
        let control = forward(&session, keys::control(&run, id), tx, Incoming::Control)?;
        let server_alive = Arc::new(AtomicBool::new(true));
        let flag = Arc::clone(&server_alive);
        let server = session
            .liveliness()
            .declare_subscriber(keys::server_alive(&run))
            .history(true)
            .callback(move |s: Sample| {
                flag.store(s.kind() == SampleKind::Put, Ordering::Relaxed);
            })
            .wait()
            .map_err(zerr("server liveliness subscriber"))?;
        let commands = session
            .declare_publisher(keys::command(&run, id))
            .express(true)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr("command publisher"))?;
        Ok(Self {
            run,
            id,
            connect: connect.to_string(),
            rx,
            server_alive,
            stop,
            commands,
            buf: Vec::with_capacity(64),
            token: None,
            _subscribers: vec![sensing, control, server],
            session,
        })
    }

    /// One query for the configuration: `None` when no server answered (yet).
    fn ask_config(&self, timeout: Duration) -> Result<Option<AgentConfig>, AgentError> {
        let replies = self
            .session
            .get(keys::config(&self.run, self.id))
            .timeout(timeout)
            .wait()
            .map_err(zerr("configuration query"))?;
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                let c = wire::decode_config(&sample.payload().to_bytes()).map_err(|e| {
                    AgentError::Failed(format!("configuration from the server: {e}"))
                })?;
                return Ok(Some(c));
            }
        }
        Ok(None)
    }

    /// The newest of the sensing messages waiting after `first`; a Stop among them wins.
    fn newest(&mut self, first: Incoming) -> Result<Next, AgentError> {
        let mut latest = None;
        let mut next = Some(first);
        while let Some(m) = next.take().or_else(|| self.rx.try_recv().ok()) {
            match m {
                Incoming::Sensing(b) => latest = Some(b),
                Incoming::Control(b) => {
                    wire::decode_stop(&b)
                        .map_err(|e| AgentError::Failed(format!("control from the server: {e}")))?;
                    return Ok(Next::Exit(AgentExit::Stopped));
                }
            }
        }
        let Some(b) = latest else {
            return Ok(Next::Quiet);
        };
        let s = wire::decode_sensing(&b)
            .map_err(|e| AgentError::Failed(format!("sensing from the server: {e}")))?;
        Ok(Next::Sensing(s))
    }
}

impl AgentTransport for ZenohLink {
    fn configuration(
        &mut self,
        timeout: Duration,
    ) -> Result<Result<AgentConfig, AgentExit>, AgentError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(c) = self.ask_config(Duration::from_secs(1))? {
                return Ok(Ok(c));
            }
            if self.stop.load(Ordering::Relaxed) {
                return Ok(Err(AgentExit::Interrupted));
            }
            if Instant::now() > deadline {
                return Err(AgentError::NoSuchRun(format!(
                    "no server at {} answered for run {} robot {} within {timeout:?}",
                    self.connect, self.run, self.id
                )));
            }
            std::thread::sleep(CONFIG_RETRY);
        }
    }

    fn hello(&mut self, hello: &wire::AgentHello) -> Result<(), AgentError> {
        self.session
            .put(keys::hello(&self.run, self.id), wire::encode_hello(hello))
            .wait()
            .map_err(zerr("saying hello"))
    }

    fn joined(&mut self) -> Result<(), AgentError> {
        let token = self
            .session
            .liveliness()
            .declare_token(keys::agent_alive(&self.run, self.id))
            .wait()
            .map_err(zerr("agent liveliness token"))?;
        self.token = Some(token);
        Ok(())
    }

    fn next_sensing(&mut self, timeout: Duration) -> Result<Next, AgentError> {
        match self.rx.recv_timeout(timeout) {
            Ok(m) => self.newest(m),
            Err(RecvTimeoutError::Timeout) => Ok(Next::Quiet),
            Err(RecvTimeoutError::Disconnected) => Ok(Next::Exit(AgentExit::ServerGone)),
        }
    }

    fn send_command(&mut self, c: Command) -> Result<(), AgentError> {
        wire::encode_command(&c, &mut self.buf);
        self.commands
            .put(self.buf.as_slice())
            .wait()
            .map_err(zerr("sending the command"))
    }

    /// The server's token is there and the connection to it is up.
    fn server_alive(&mut self) -> bool {
        self.server_alive.load(Ordering::Relaxed)
            && self.session.info().routers_zid().wait().next().is_some()
    }
}

/// The agent table's row for Zenoh (`crate::transports`): `--connect tcp/HOST:PORT`.
pub struct Zenoh;

impl link::AgentSide for Zenoh {
    fn id(&self) -> shared_types::transport::TransportId {
        shared_types::transport::ZENOH
    }
    fn connects(&self) -> bool {
        true
    }
    fn join(&self, how: &link::Joining<'_>) -> Result<AgentExit, AgentError> {
        run_agent_zenoh(how)
    }
}

/// Runs robot `how.id` of run `how.run` against the server at `how.connect`
/// (`tcp/HOST:PORT` or `tls/HOST:PORT`) until it stops the agent, goes away, or `how.stop`
/// is set.
pub fn run_agent_zenoh(how: &link::Joining<'_>) -> Result<AgentExit, AgentError> {
    let connect = how.connect.unwrap_or_default();
    let (id, stop) = (how.id, Arc::clone(&how.stop));
    let mut link = ZenohLink::open(
        connect,
        how.run,
        id,
        how.join_timeout,
        Arc::clone(&stop),
        how.zenoh,
    )?;
    let exit = link::drive(&mut link, id, how.join_timeout, &stop, how.brain);
    // Undeclare the token first: the server sees this agent leave at once.
    link.token.take();
    let _ = link.session.close().wait();
    exit
}
