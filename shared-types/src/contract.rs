//! The iceoryx2 contract of a run, declared once for every process that takes part.
//!
//! Each service is declared by one function that names it and sets its limits; the server
//! calls it with [`Side::Create`] and an agent (or the recorder) with [`Side::Open`], so both
//! sides always agree (iceoryx2 checks on open that the existing service offers at least the
//! limits asked for). The ports of one robot are bundled: [`ServerPorts`] on the server,
//! [`AgentPorts`] in the agent.
//!
//! What travels, per robot:
//!
//! | service | pattern | direction | carries |
//! |---|---|---|---|
//! | `rdv/<run>/agent/<i>/sense` | publish-subscribe | server -> agent | [`Sensing`] each tick |
//! | `rdv/<run>/agent/<i>/config` | publish-subscribe | server -> agent | [`Control`]: configure, stop |
//! | `rdv/<run>/agent/<i>/sense` | event | server -> agent | [`Wake`]: sensing or control waiting |
//! | `rdv/<run>/agent/<i>/cmd` | publish-subscribe | agent -> server | [`Command`] each tick |
//! | `rdv/<run>/cmd_ready` | event, shared | agents -> server | [`AgentEvent`]: attached, joined, command |
//! | `rdv/<run>/frames` | publish-subscribe | server -> recorder | frame header + robot frames |
//!
//! Control messages are typed ([`Control`], [`Wake`], [`AgentEvent`]) rather than
//! sentinel ticks: a tick number is only ever a tick.

use crate::frame::{FrameHeader, RobotFrame};
use crate::services::{RunId, iox_root};
use crate::{AgentConfig, Command, Sensing};
use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

/// The iceoryx2 service variant every process of a run uses (inter-process).
pub type Ipc = ipc::Service;

/// A service or port of the contract could not be created or opened.
#[derive(Debug, thiserror::Error)]
pub enum ContractError {
    /// Opening failed: the run or the robot does not exist (or no longer does).
    #[error("cannot open {what}: {detail}")]
    Open { what: String, detail: String },
    /// Anything else: creating a service or port, or the configuration.
    #[error("cannot create {what}: {detail}")]
    Create { what: String, detail: String },
}

/// Which side of the contract a process is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The server: creates the services, sized for `agents` agents.
    Create { agents: usize },
    /// An agent or the recorder: opens what the server created.
    Open,
}

impl Side {
    fn agents(self) -> usize {
        match self {
            Side::Create { agents } => agents,
            Side::Open => 0,
        }
    }
}

/// Server -> agent, on the control service: what to do besides the tick's sensing.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("rendezvous::Control")]
pub struct Control {
    pub kind: ControlKind,
    /// The agent's configuration (`kind == Configure`; unused otherwise).
    pub config: AgentConfig,
}

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("rendezvous::ControlKind")]
pub enum ControlKind {
    /// Here is who you are; answer with [`AgentEventKind::Joined`].
    Configure = 1,
    /// The run is over: exit now.
    Stop = 2,
}

impl Control {
    pub fn configure(config: AgentConfig) -> Self {
        Self {
            kind: ControlKind::Configure,
            config,
        }
    }

    pub fn stop() -> Self {
        Self {
            kind: ControlKind::Stop,
            config: AgentConfig {
                robot_id: 0,
                _reserved: 0,
                goal: crate::Point2::ZERO,
                params: crate::ControllerParams::default(),
            },
        }
    }
}

/// Server -> agent, on the robot's wake-up event: which of its services has news.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    Sensing,
    Control,
}

impl From<Wake> for EventId {
    fn from(w: Wake) -> Self {
        EventId::new(match w {
            Wake::Sensing => 0,
            Wake::Control => 1,
        })
    }
}

impl Wake {
    pub fn from_event(id: EventId) -> Option<Self> {
        match id.as_value() {
            0 => Some(Wake::Sensing),
            1 => Some(Wake::Control),
            _ => None,
        }
    }
}

/// Agent -> server, on the shared `command_ready` event: who, and what happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AgentEvent {
    pub robot: u32,
    pub kind: AgentEventKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentEventKind {
    /// The agent's ports are open: send it its configuration.
    Attached,
    /// The agent has its configuration and waits for sensing.
    Joined,
    /// A command is waiting on the agent's command service.
    CommandReady,
}

/// Event ids per robot on `command_ready`.
const AGENT_EVENT_KINDS: usize = 3;

impl From<AgentEvent> for EventId {
    fn from(e: AgentEvent) -> Self {
        let kind = match e.kind {
            AgentEventKind::Attached => 0,
            AgentEventKind::Joined => 1,
            AgentEventKind::CommandReady => 2,
        };
        EventId::new(e.robot as usize * AGENT_EVENT_KINDS + kind)
    }
}

impl AgentEvent {
    pub fn from_event(id: EventId) -> Self {
        let v = id.as_value();
        let kind = match v % AGENT_EVENT_KINDS {
            0 => AgentEventKind::Attached,
            1 => AgentEventKind::Joined,
            _ => AgentEventKind::CommandReady,
        };
        Self {
            robot: (v / AGENT_EVENT_KINDS) as u32,
            kind,
        }
    }
}

/// Connections to publishers that went away which a subscriber keeps readable. No
/// subscriber of the contract has more than three publishers (a command service with a
/// restarted agent; the control publisher the server lets go and takes again); iceoryx2
/// allocates this many connection slots in every subscriber, so a value sized for the run
/// (as it once was) cost the server O(N) memory per robot and O(N^2) page faults per start.
pub const EXPIRED_CONNECTIONS: usize = 8;

/// The iceoryx2 configuration of a run: its own prefix and root path, and dead-node cleanup
/// left to the server: a node scan per agent start and exit, or per service open (which
/// reads and parses the details file of every node attached to the service, N of them for
/// the shared `cmd_ready` event), is O(N^2) over a run. No limit in it depends on the run's
/// size (`_max_agents` is kept for the callers; the services carry their own limits).
pub fn iox_config(run: &RunId, _max_agents: usize) -> Result<Config, String> {
    let mut cfg = Config::default();
    cfg.global.prefix =
        FileName::new(run.prefix().as_bytes()).map_err(|e| format!("iceoryx2 prefix: {e:?}"))?;
    let root = format!("{}/", iox_root(run).display());
    cfg.global.set_root_path(
        &Path::new(root.as_bytes()).map_err(|e| format!("iceoryx2 root path {root}: {e:?}"))?,
    );
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    cfg.global.node.cleanup_dead_nodes_on_destruction = false;
    cfg.global.service.cleanup_dead_nodes_on_open = false;
    cfg.defaults
        .publish_subscribe
        .subscriber_expired_connection_buffer = EXPIRED_CONNECTIONS;
    Ok(cfg)
}

/// A node of the run's configuration, without iceoryx2's own signal handling (every
/// process here handles its signals itself).
pub fn node(
    run: &RunId,
    max_agents: usize,
    name: Option<&str>,
) -> Result<Node<Ipc>, ContractError> {
    let create = |detail: String| ContractError::Create {
        what: "the iceoryx2 node".into(),
        detail,
    };
    let cfg = iox_config(run, max_agents).map_err(create)?;
    let mut b = NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(n) = name {
        b = b.name(&NodeName::new(n).map_err(|e| create(format!("{e:?}")))?);
    }
    b.create::<Ipc>().map_err(|e| create(format!("{e:?}")))
}

fn name(s: String) -> ServiceName {
    ServiceName::new(&s).expect("service names are short ASCII")
}

/// Name of robot `robot`'s sensing service (and of its wake-up event).
pub fn sense(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/sense"))
}

/// Name of robot `robot`'s command service.
pub fn command(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/cmd"))
}

/// Name of robot `robot`'s control service ([`Control`] messages).
pub fn config(run: &RunId, robot: u32) -> ServiceName {
    name(format!("rdv/{run}/agent/{robot}/config"))
}

/// Name of the shared agents -> server event ([`AgentEvent`]s).
pub fn command_ready(run: &RunId) -> ServiceName {
    name(format!("rdv/{run}/cmd_ready"))
}

/// Name of the server -> recorder frame service.
pub fn frames(run: &RunId) -> ServiceName {
    name(format!("rdv/{run}/frames"))
}

/// Finishes a publish-subscribe or event builder on `side`, naming `what` in the error.
macro_rules! finish {
    ($builder:expr, $side:expr, $what:expr) => {
        match $side {
            Side::Create { .. } => $builder.create().map_err(|e| ContractError::Create {
                what: $what,
                detail: format!("{e:?}"),
            }),
            Side::Open => $builder.open().map_err(|e| ContractError::Open {
                what: $what,
                detail: format!("{e:?}"),
            }),
        }
    };
}

/// Ports per robot service: the server, the agent, a spare for a restarted agent whose
/// predecessor's node is not yet cleaned up, and one observer.
const ROBOT_NODES: usize = 6;

pub type SenseService = publish_subscribe::PortFactory<Ipc, Sensing, ()>;
pub type ControlService = publish_subscribe::PortFactory<Ipc, Control, ()>;
pub type CommandService = publish_subscribe::PortFactory<Ipc, Command, ()>;
pub type EventService = event::PortFactory<Ipc>;
pub type FrameService = publish_subscribe::PortFactory<Ipc, [RobotFrame], FrameHeader>;

pub fn sense_service(
    node: &Node<Ipc>,
    run: &RunId,
    robot: u32,
    side: Side,
) -> Result<SenseService, ContractError> {
    let b = node
        .service_builder(&sense(run, robot))
        .publish_subscribe::<Sensing>()
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(ROBOT_NODES)
        .subscriber_max_buffer_size(2);
    finish!(b, side, format!("the sense service of robot {robot}"))
}

pub fn wake_service(
    node: &Node<Ipc>,
    run: &RunId,
    robot: u32,
    side: Side,
) -> Result<EventService, ContractError> {
    let b = node
        .service_builder(&sense(run, robot))
        .event()
        .max_notifiers(2)
        .max_listeners(4)
        .max_nodes(ROBOT_NODES)
        .event_id_max_value(1);
    finish!(b, side, format!("the wake-up event of robot {robot}"))
}

pub fn control_service(
    node: &Node<Ipc>,
    run: &RunId,
    robot: u32,
    side: Side,
) -> Result<ControlService, ContractError> {
    let b = node
        .service_builder(&config(run, robot))
        .publish_subscribe::<Control>()
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(ROBOT_NODES)
        .subscriber_max_buffer_size(4);
    finish!(b, side, format!("the control service of robot {robot}"))
}

pub fn command_service(
    node: &Node<Ipc>,
    run: &RunId,
    robot: u32,
    side: Side,
) -> Result<CommandService, ContractError> {
    let b = node
        .service_builder(&command(run, robot))
        .publish_subscribe::<Command>()
        .max_publishers(3)
        .max_subscribers(4)
        .max_nodes(ROBOT_NODES)
        .subscriber_max_buffer_size(4);
    finish!(b, side, format!("the command service of robot {robot}"))
}

/// The shared agents -> server event, with room for every agent of the run (and restarts).
pub fn ready_service(
    node: &Node<Ipc>,
    run: &RunId,
    side: Side,
) -> Result<EventService, ContractError> {
    let n = side.agents();
    let b = node
        .service_builder(&command_ready(run))
        .event()
        .max_notifiers(n + 8)
        .max_listeners(2)
        .max_nodes(n + 8)
        .event_id_max_value((n.max(1) * AGENT_EVENT_KINDS).max(AGENT_EVENT_KINDS));
    finish!(b, side, "the command_ready event".to_string())
}

/// The frame service for `robots` robots; `buffer` frames are kept for a slow subscriber.
pub fn frame_service(
    node: &Node<Ipc>,
    run: &RunId,
    buffer: usize,
    side: Side,
) -> Result<FrameService, ContractError> {
    let b = node
        .service_builder(&frames(run))
        .publish_subscribe::<[RobotFrame]>()
        .user_header::<FrameHeader>();
    let b = match side {
        Side::Create { .. } => b
            .max_publishers(1)
            .max_subscribers(2)
            .max_nodes(4)
            .subscriber_max_buffer_size(buffer),
        Side::Open => b,
    };
    finish!(b, side, "the frame service".to_string())
}

fn port<T, E: std::fmt::Debug>(what: &str, r: Result<T, E>) -> Result<T, ContractError> {
    r.map_err(|e| ContractError::Create {
        what: what.to_string(),
        detail: format!("{e:?}"),
    })
}

/// The server's ports for one robot.
///
/// The control publisher is held only while the agent may need a control message: from its
/// start until it has joined, and again at the stop. Releasing it in between frees five of
/// the server's open files per robot (the service's static config and dynamic segment, the
/// port tag, the publisher's data segment and its connection), which is what lets 1,024
/// agents fit under an open-file limit of 20,000. The service itself lives on while the
/// agent holds it.
pub struct ServerPorts {
    pub robot: u32,
    pub sense: Publisher<Ipc, Sensing, ()>,
    pub wake: Notifier<Ipc>,
    pub commands: Subscriber<Ipc, Command, ()>,
    control: Option<Publisher<Ipc, Control, ()>>,
    agents: usize,
}

impl ServerPorts {
    /// Creates robot `robot`'s services and the server's ports on them.
    pub fn create(
        node: &Node<Ipc>,
        run: &RunId,
        robot: u32,
        agents: usize,
    ) -> Result<Self, ContractError> {
        let side = Side::Create { agents };
        let sense = sense_service(node, run, robot, side)?;
        let wake = wake_service(node, run, robot, side)?;
        let control = control_service(node, run, robot, side)?;
        let cmd = command_service(node, run, robot, side)?;
        Ok(Self {
            robot,
            sense: port("sense publisher", sense.publisher_builder().create())?,
            control: Some(port(
                "control publisher",
                control.publisher_builder().create(),
            )?),
            wake: port("wake-up notifier", wake.notifier_builder().create())?,
            commands: port(
                "command subscriber",
                cmd.subscriber_builder().buffer_size(4).create(),
            )?,
            agents,
        })
    }

    /// Lets go of the control publisher (the agent has read its configuration).
    pub fn release_control(&mut self) {
        self.control = None;
    }

    /// Whether the control publisher is held now.
    pub fn holds_control(&self) -> bool {
        self.control.is_some()
    }

    /// The control publisher, taken again if it was released: the service is opened while
    /// the agent holds it, created anew if it is gone (its agent died and was cleaned up).
    pub fn acquire_control(
        &mut self,
        node: &Node<Ipc>,
        run: &RunId,
    ) -> Result<&Publisher<Ipc, Control, ()>, ContractError> {
        if self.control.is_none() {
            let service = match control_service(node, run, self.robot, Side::Open) {
                Ok(s) => s,
                Err(_) => control_service(
                    node,
                    run,
                    self.robot,
                    Side::Create {
                        agents: self.agents,
                    },
                )?,
            };
            self.control = Some(port(
                "control publisher",
                service.publisher_builder().create(),
            )?);
        }
        Ok(self.control.as_ref().expect("acquired above"))
    }

    /// Sends a control message and rings the agent, taking the control publisher again if
    /// it was released (it is then held until [`Self::release_control`]).
    pub fn send_control(
        &mut self,
        node: &Node<Ipc>,
        run: &RunId,
        c: Control,
    ) -> Result<(), String> {
        self.acquire_control(node, run)
            .map_err(|e| e.to_string())?
            .send_copy(c)
            .map_err(|e| format!("control: {e:?}"))?;
        self.wake
            .notify_with_custom_event_id(Wake::Control.into())
            .map_err(|e| format!("wake-up: {e:?}"))?;
        Ok(())
    }

    /// Sends the tick's sensing and rings the agent.
    pub fn send_sensing(&self, s: Sensing) -> Result<(), String> {
        self.sense
            .send_copy(s)
            .map_err(|e| format!("sensing: {e:?}"))?;
        self.wake
            .notify_with_custom_event_id(Wake::Sensing.into())
            .map_err(|e| format!("wake-up: {e:?}"))?;
        Ok(())
    }
}

/// An agent's ports: it opens only its own robot's services and the shared event, so it
/// can see nothing of any other robot.
pub struct AgentPorts {
    pub robot: u32,
    pub sense: Subscriber<Ipc, Sensing, ()>,
    pub control: Subscriber<Ipc, Control, ()>,
    pub wake: Listener<Ipc>,
    pub commands: Publisher<Ipc, Command, ()>,
    pub ready: Notifier<Ipc>,
}

impl AgentPorts {
    /// Opens robot `robot`'s services. An [`ContractError::Open`] means no such run or robot.
    pub fn open(node: &Node<Ipc>, run: &RunId, robot: u32) -> Result<Self, ContractError> {
        let sense = sense_service(node, run, robot, Side::Open)?;
        let wake = wake_service(node, run, robot, Side::Open)?;
        let control = control_service(node, run, robot, Side::Open)?;
        let cmd = command_service(node, run, robot, Side::Open)?;
        let ready = ready_service(node, run, Side::Open)?;
        Ok(Self {
            robot,
            sense: port("sense subscriber", sense.subscriber_builder().create())?,
            control: port("control subscriber", control.subscriber_builder().create())?,
            wake: port("wake-up listener", wake.listener_builder().create())?,
            commands: port("command publisher", cmd.publisher_builder().create())?,
            ready: port("ready notifier", ready.notifier_builder().create())?,
        })
    }

    /// Tells the server something about this agent.
    pub fn tell(&self, kind: AgentEventKind) -> Result<(), String> {
        let e = AgentEvent {
            robot: self.robot,
            kind,
        };
        self.ready
            .notify_with_custom_event_id(e.into())
            .map(|_| ())
            .map_err(|e| format!("notify: {e:?}"))
    }

    /// Sends a command and says so.
    pub fn send_command(&self, c: Command) -> Result<(), String> {
        self.commands
            .send_copy(c)
            .map_err(|e| format!("send command: {e:?}"))?;
        self.tell(AgentEventKind::CommandReady)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_ids_round_trip() {
        for robot in [0, 1, 1023] {
            for kind in [
                AgentEventKind::Attached,
                AgentEventKind::Joined,
                AgentEventKind::CommandReady,
            ] {
                let e = AgentEvent { robot, kind };
                assert_eq!(AgentEvent::from_event(e.into()), e);
            }
        }
        for w in [Wake::Sensing, Wake::Control] {
            assert_eq!(Wake::from_event(w.into()), Some(w));
        }
        assert_eq!(Wake::from_event(EventId::new(7)), None);
    }

    #[test]
    fn config_isolates_the_run() {
        let run = RunId::parse("t-cfg").unwrap();
        let cfg = iox_config(&run, 1024).unwrap();
        // Small whatever the run's size: every subscriber allocates this many slots.
        assert_eq!(
            cfg.defaults
                .publish_subscribe
                .subscriber_expired_connection_buffer,
            EXPIRED_CONNECTIONS
        );
        assert!(!cfg.global.service.cleanup_dead_nodes_on_open);
        assert_eq!(sense(&run, 3).as_str(), "rdv/t-cfg/agent/3/sense");
    }
}
