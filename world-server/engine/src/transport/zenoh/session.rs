//! The server's Zenoh session and everything it declares for one run.

use super::super::LinkError;
use super::ServerSecurity;
use shared_types::services::RunId;
use shared_types::wire::{self, keys};
use shared_types::{AgentConfig, Command};
use std::sync::Arc;
use std::sync::mpsc::Sender;
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::sample::{Sample, SampleKind};

/// What the session's callbacks hand the tick loop (one channel for all of it, so a wait
/// for commands also sees an agent leave).
#[derive(Debug)]
pub(super) enum Incoming {
    Command(Command),
    /// Robot `k`'s liveliness token appeared.
    Alive(u32),
    /// Robot `k`'s liveliness token is gone.
    Gone(u32),
    /// A message this build could not read (reported once per kind of trouble).
    Unreadable(String),
}

/// The server's side of one run: one sensing and one control publisher per robot, the
/// command subscriber, the agents' liveliness subscriber, the configuration queryable and
/// the server's own token. Dropping it undeclares them all; the session closes last.
pub(super) struct Declared {
    pub sensing: Vec<Publisher<'static>>,
    pub control: Vec<Publisher<'static>>,
    _commands: Subscriber<()>,
    _alive: Subscriber<()>,
    _hellos: Subscriber<()>,
    _config: Queryable<()>,
    _token: LivelinessToken,
    pub session: zenoh::Session,
}

fn zerr(what: impl std::fmt::Display) -> impl FnOnce(zenoh::Error) -> LinkError {
    let what = what.to_string();
    move |e| LinkError(format!("{what}: {e}"))
}

/// The router's configuration: [`ServerSecurity::router_entries`] over its
/// `--zenoh-config` file, if any (checked once already when the run was planned).
fn config(listen: &str, security: &ServerSecurity) -> Result<zenoh::Config, LinkError> {
    let ours = security.router_entries(listen);
    robot_agent::zenoh_config::merged(security.config.as_deref(), &ours).map_err(LinkError)
}

impl Declared {
    pub fn open(
        run: &str,
        listen: &str,
        security: &ServerSecurity,
        configs: Arc<Vec<AgentConfig>>,
        tx: Sender<Incoming>,
    ) -> Result<Self, LinkError> {
        let session = zenoh::open(config(listen, security)?)
            .wait()
            .map_err(zerr(format!("cannot listen on {listen}")))?;
        let mut sensing = Vec::with_capacity(configs.len());
        let mut control = Vec::with_capacity(configs.len());
        for c in configs.iter() {
            sensing.push(publisher(&session, keys::sensing(run, c.robot_id))?);
            control.push(publisher(&session, keys::control(run, c.robot_id))?);
        }
        let commands = subscribe_every_robot(&session, run, "command", on_command(tx.clone()))?;
        let alive = alive(&session, run, tx.clone())?;
        let run_id = RunId::parse(run).map_err(LinkError)?;
        let hellos = subscribe_every_robot(&session, run, "hello", keep_hello(run_id, tx))?;
        let config = queryable(&session, run, configs)?;
        let token = session
            .liveliness()
            .declare_token(keys::server_alive(run))
            .wait()
            .map_err(zerr("server liveliness token"))?;
        Ok(Self {
            sensing,
            control,
            _commands: commands,
            _alive: alive,
            _hellos: hellos,
            _config: config,
            _token: token,
            session,
        })
    }
}

/// Express (unbatched) and blocking when congested: lockstep must never lose a message.
fn publisher(session: &zenoh::Session, key: String) -> Result<Publisher<'static>, LinkError> {
    session
        .declare_publisher(key.clone())
        .express(true)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(zerr(format!("publisher {key}")))
}

/// Subscribes `on` to what every robot of `run` puts under `what` (`rdv/<run>/robot/*/<what>`).
fn subscribe_every_robot(
    session: &zenoh::Session,
    run: &str,
    what: &str,
    on: impl Fn(Sample) + Send + Sync + 'static,
) -> Result<Subscriber<()>, LinkError> {
    let key = keys::every_robot(run, what);
    session
        .declare_subscriber(key.clone())
        .callback(on)
        .wait()
        .map_err(zerr(format!("subscriber {key}")))
}

/// Hands on every robot's commands, each from its own robot's key (one on another's is
/// unreadable).
fn on_command(tx: Sender<Incoming>) -> impl Fn(Sample) + Send + Sync + 'static {
    move |s: Sample| {
        let bytes = s.payload().to_bytes();
        let msg = match wire::decode_command(&bytes) {
            Ok(c) if keys::robot_of(s.key_expr().as_str()) == Some(c.robot_id) => {
                Incoming::Command(c)
            }
            Ok(c) => Incoming::Unreadable(format!(
                "command of robot {} on {}",
                c.robot_id,
                s.key_expr()
            )),
            Err(e) => Incoming::Unreadable(format!("{}: {e}", s.key_expr())),
        };
        let _ = tx.send(msg);
    }
}

fn alive(
    session: &zenoh::Session,
    run: &str,
    tx: Sender<Incoming>,
) -> Result<Subscriber<()>, LinkError> {
    let key = keys::every_robot(run, "alive");
    session
        .liveliness()
        .declare_subscriber(key.clone())
        .history(true)
        .callback(move |s: Sample| {
            if let Some(k) = keys::robot_of(s.key_expr().as_str()) {
                let _ = tx.send(match s.kind() {
                    SampleKind::Put => Incoming::Alive(k),
                    SampleKind::Delete => Incoming::Gone(k),
                });
            }
        })
        .wait()
        .map_err(zerr(format!("liveliness subscriber {key}")))
}

/// Keeps every agent's hello as its file in the run's directory (`shared_types::hello`),
/// where the summary and the recorder read it as they do for iceoryx2 agents.
fn keep_hello(run_id: RunId, tx: Sender<Incoming>) -> impl Fn(Sample) + Send + Sync + 'static {
    move |s: Sample| {
        let robot = keys::robot_of(s.key_expr().as_str());
        let kept = match (robot, wire::decode_hello(&s.payload().to_bytes())) {
            (Some(k), Ok(h)) => shared_types::hello::write(&run_id, k, &h)
                .map_err(|e| format!("keeping the hello of robot {k}: {e}")),
            (_, Err(e)) => Err(format!("{}: {e}", s.key_expr())),
            (None, Ok(_)) => Err(format!("a hello on {}", s.key_expr())),
        };
        if let Err(e) = kept {
            let _ = tx.send(Incoming::Unreadable(e));
        }
    }
}

/// Answers `rdv/<run>/robot/<k>/config` with robot `k`'s configuration.
fn queryable(
    session: &zenoh::Session,
    run: &str,
    configs: Arc<Vec<AgentConfig>>,
) -> Result<Queryable<()>, LinkError> {
    let key = keys::every_robot(run, "config");
    session
        .declare_queryable(key.clone())
        .callback(move |q| {
            let robot = keys::robot_of(q.key_expr().as_str());
            if let Some(c) = robot.and_then(|k| configs.get(k as usize)) {
                let mut buf = Vec::new();
                wire::encode_config(c, &mut buf);
                let _ = q.reply(q.key_expr().clone(), buf).wait();
            }
        })
        .wait()
        .map_err(zerr(format!("queryable {key}")))
}
