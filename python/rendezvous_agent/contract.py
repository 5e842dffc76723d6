"""The agent side of the world server's iceoryx2 contract, restated for Python.

Every detail that must agree with the Rust side lives in this one module, so that a change of
the contract is a change here and nowhere else in the package:

- the message layouts (``shared-types/src/{point,sensing,command,config}.rs``) as ctypes
  structures with the same iceoryx2 type names, sizes, alignments and field offsets
  (``tests/tests/python_agents.rs`` compares them with ``std::mem::offset_of!``);
- the wire values of ``Mode``, ``ControllerKind`` and ``Circulation``;
- the typed control of ``shared-types/src/contract.rs``: the ``Control`` message (configure,
  stop), the wake-up event ids (sensing, control) and the agent event ids (attached,
  joined, command ready) on the shared ``command_ready`` event;
- the service names of one robot and the run's iceoryx2 configuration (prefix and root
  path from the run id), as in ``shared-types/src/{contract,services}.rs``;
- which services an agent opens with which types, and the protocol on them
  (:class:`AgentPorts`: attached, configuration, joined, sensing, command, stop), as in
  ``robot-agent/src/runtime.rs``;
- where a run keeps its directory and how an agent knows that its server still lives;
- how the world server tells a spawned agent its run and robot (arguments and environment).

Importing this module needs only the standard library; :func:`iox_config` and
:class:`AgentPorts` import ``iceoryx2`` when they are used.
"""

from __future__ import annotations

import ctypes
import enum
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

# --- How a spawned agent learns who it is -------------------------------------------------

#: ``world-server run`` appends ``--run ID --id N`` to the agent command and also sets these.
RUN_ID_ENV = "RENDEZVOUS_RUN_ID"
ROBOT_ID_ENV = "RENDEZVOUS_ROBOT_ID"
#: Moves every run's directory (default: ``<temp dir>/rendezvous-runs``).
RUNS_DIR_ENV = "RENDEZVOUS_RUNS_DIR"

# --- Control semantics ---------------------------------------------------------------------

#: How many neighbours one sensing message carries at most (nearest first).
MAX_NEIGHBOURS = 8


class ControlKind(enum.IntEnum):
    """``Control.kind``: what the server tells an agent besides the tick's sensing."""

    #: Here is who you are (``Control.config``); answer with ``AgentEvent.JOINED``.
    CONFIGURE = 1
    #: The run is over: exit now.
    STOP = 2


class Wake(enum.IntEnum):
    """Event ids on a robot's wake-up event: which of its services has news."""

    SENSING = 0
    CONTROL = 1


class AgentEvent(enum.IntEnum):
    """What an agent tells the server on the shared ``command_ready`` event; the event id is
    ``robot * AGENT_EVENT_KINDS + kind``."""

    #: The agent's ports are open: send it its configuration.
    ATTACHED = 0
    #: The agent has its configuration and waits for sensing.
    JOINED = 1
    #: A command is waiting on the agent's command service.
    COMMAND_READY = 2


AGENT_EVENT_KINDS = 3


def agent_event_id(robot: int, kind: AgentEvent) -> int:
    return robot * AGENT_EVENT_KINDS + int(kind)


class Mode(enum.IntEnum):
    """The behaviour a controller used for one tick (``Command.mode``)."""

    GO_TO_GOAL = 0
    AVOID_OBSTACLE = 1
    AVOID_ROBOT = 2
    AVOID_OBSTACLE_ROBOT = 3
    FOLLOW_WALL = 4
    FOLLOW_WALL_AVOID_ROBOT = 5
    #: Set by the world for a tick without a valid command; an agent never sends it.
    MISSED = 6
    #: The barrier certificate's QP had no solution: the agent commanded zero velocity.
    BARRIER_STOP = 7


class ControllerKind(enum.IntEnum):
    """``ControllerParams.kind``: the control law the scenario asks for."""

    GO_TO_GOAL = 0
    NSB = 1
    MODIFIED_NSB = 2
    ROBUST_NSB = 3
    ORCA = 4
    CBF = 5


class Circulation(enum.IntEnum):
    """``ControllerParams.circulation``: the follow-wall direction rule."""

    PAPER = 0
    CLOCKWISE = 1
    COUNTER_CLOCKWISE = 2


# --- Message layouts -----------------------------------------------------------------------


class _Message(ctypes.Structure):
    """A ``#[repr(C)]`` message; ``type_name()`` is what iceoryx2 matches services by."""

    _iox_type_name = ""

    @classmethod
    def type_name(cls) -> str:
        return cls._iox_type_name


class Point2(_Message):
    _iox_type_name = "rendezvous::Point2"
    _fields_ = [("x", ctypes.c_double), ("y", ctypes.c_double)]


class SensedObstacle(_Message):
    _iox_type_name = "rendezvous::SensedObstacle"
    _fields_ = [
        ("point", Point2),
        # Unit outward normal at `point`, from the obstacle towards free space.
        ("normal", Point2),
        # Signed distance from the robot centre to `point`: negative inside.
        ("distance", ctypes.c_double),
    ]


class Sensing(_Message):
    """One robot's sensing for one tick: own position, nearest obstacle, nearby robots."""

    _iox_type_name = "rendezvous::Sensing"
    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("sim_time", ctypes.c_double),
        ("robot_id", ctypes.c_uint32),
        ("has_obstacle", ctypes.c_uint32),
        ("position", Point2),
        ("obstacle", SensedObstacle),
        ("neighbour_count", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("neighbours", Point2 * MAX_NEIGHBOURS),
        # Each sensed robot's velocity over the last step, in the order of ``neighbours``.
        ("neighbour_velocities", Point2 * MAX_NEIGHBOURS),
    ]

    def obstacle_or_none(self) -> Optional[SensedObstacle]:
        """The nearest obstacle in range, or ``None``: a :class:`SensedObstacle` whose
        ``point`` and ``normal`` are :class:`Point2` (``.x``, ``.y``) and ``distance`` a float."""
        return self.obstacle if self.has_obstacle != 0 else None

    def neighbour_list(self) -> List[Tuple[float, float]]:
        """The valid neighbour positions, nearest first, as plain ``(x, y)`` tuples of
        floats (not :class:`Point2`: unpack them, ``for (x, y) in s.neighbour_list()``)."""
        n = min(self.neighbour_count, MAX_NEIGHBOURS)
        return [(p.x, p.y) for p in self.neighbours[:n]]


class Command(_Message):
    _iox_type_name = "rendezvous::Command"
    _fields_ = [
        ("robot_id", ctypes.c_uint32),
        # `Mode` as u32; an unknown value makes the command invalid.
        ("mode", ctypes.c_uint32),
        # The tick of the sensing this command answers.
        ("tick", ctypes.c_uint64),
        ("velocity", Point2),
    ]


class ControllerParams(_Message):
    _iox_type_name = "rendezvous::ControllerParams"
    _fields_ = [
        # `#[repr(C)]` enums are C ints on the Rust side.
        ("kind", ctypes.c_uint32),
        ("circulation", ctypes.c_uint32),
        ("k_gtg", ctypes.c_double),
        ("lambda_ob", ctypes.c_double),
        ("k_fw", ctypes.c_double),
        ("safe_distance", ctypes.c_double),
        ("max_speed", ctypes.c_double),
        # Barrier certificate gain and distance (`cbf`, the filter of `robust-nsb`).
        ("gamma", ctypes.c_double),
        ("barrier_distance", ctypes.c_double),
    ]


class AgentConfig(_Message):
    """What an agent is told once, at start: who it is, where to go and how to steer."""

    _iox_type_name = "rendezvous::AgentConfig"
    _fields_ = [
        ("robot_id", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
        ("goal", Point2),
        ("params", ControllerParams),
    ]


class Control(_Message):
    """Server -> agent on the robot's control service: configure (with ``config``) or stop."""

    _iox_type_name = "rendezvous::Control"
    _fields_ = [
        # `ControlKind`, a `#[repr(C)]` enum.
        ("kind", ctypes.c_uint32),
        ("config", AgentConfig),
    ]


#: Every message type, for the layout check.
MESSAGES = (Point2, SensedObstacle, Sensing, Command, ControllerParams, AgentConfig, Control)


def layout() -> Dict[str, Dict[str, Any]]:
    """``{type_name: {size, align, fields: {name: offset}}}`` of every message type."""
    return {
        t.type_name(): {
            "size": ctypes.sizeof(t),
            "align": ctypes.alignment(t),
            "fields": {name: getattr(t, name).offset for name, _ in t._fields_},
        }
        for t in MESSAGES
    }


def copy_of(message_type: type, address: int) -> Any:
    """A private copy of the message at ``address`` (shared memory a sample owns)."""
    out = message_type()
    ctypes.memmove(ctypes.addressof(out), address, ctypes.sizeof(message_type))
    return out


# --- Run ids, services and the run's iceoryx2 configuration --------------------------------

_RUN_ID = re.compile(r"^[a-z0-9-]{1,24}$")


def parse_run_id(s: str) -> str:
    """A run id is 1 to 24 characters of ``[a-z0-9-]``; ``ValueError`` otherwise."""
    if not _RUN_ID.match(s):
        raise ValueError(f"run id {s!r} must be 1 to 24 characters of a-z, 0-9 and '-'")
    return s


def prefix(run: str) -> str:
    """The iceoryx2 prefix of the run's shared-memory objects (``/dev/shm/rdv_<id>_*``)."""
    return "rdv_" + run.replace("-", "_") + "_"


def root_on_memory() -> bool:
    """Whether ``/dev/shm`` is a memory file system (tmpfs or ramfs), as the server asks."""
    try:
        mounts = Path("/proc/mounts").read_text().splitlines()
    except OSError:
        return False
    types = [m.split()[2] for m in mounts if len(m.split()) > 2 and m.split()[1] == "/dev/shm"]
    return bool(types) and types[-1] in ("tmpfs", "ramfs")


def iox_root(run: str) -> str:
    """The iceoryx2 root path of the run (nodes, static service configs, event sockets):
    ``/dev/shm/rdv-<id>/`` on a memory file system, else ``/tmp/rdv/<id>/``."""
    return f"/dev/shm/rdv-{run}/" if root_on_memory() else f"/tmp/rdv/{run}/"


def sense_service(run: str, robot: int) -> str:
    """Server -> agent: sensing every tick (publish-subscribe) and the wake-up (event)."""
    return f"rdv/{run}/agent/{robot}/sense"


def command_service(run: str, robot: int) -> str:
    """Agent -> server (and recorder): the command every tick."""
    return f"rdv/{run}/agent/{robot}/cmd"


def config_service(run: str, robot: int) -> str:
    """Server -> agent: its control messages (configure, stop)."""
    return f"rdv/{run}/agent/{robot}/config"


def command_ready_service(run: str) -> str:
    """Agents -> server: attached, joined, command ready (see :func:`agent_event_id`)."""
    return f"rdv/{run}/cmd_ready"


def iox_config(run: str) -> Any:
    """The run's iceoryx2 configuration, as ``services::iox_config(run, 0)`` builds it.

    Dead-node cleanup is left to the server (a node scan per agent start and exit, or per
    service open, would be O(N^2) over a run).
    """
    import iceoryx2 as iox

    cfg = iox.config.default()
    cfg.global_cfg.prefix = iox.FileName.new(prefix(run))
    cfg.global_cfg.root_path = iox.Path.new(iox_root(run))
    cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
    cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    cfg.global_cfg.service.cleanup_dead_nodes_on_open = False
    cfg.defaults.publish_subscribe.subscriber_expired_connection_buffer = 8  # EXPIRED_CONNECTIONS
    return cfg


# --- One agent's ports and the protocol on them ------------------------------------------


class NoSuchRobot(LookupError):
    """The run or the robot does not exist (or no longer does)."""


#: What :meth:`AgentPorts.poll` and :meth:`AgentPorts.configuration` return when the
#: server says the run is over.
STOP = object()


class AgentPorts:
    """The services one agent may open (only its own, plus the shared ``command_ready``) and
    the protocol on them: say attached (again after every quiet wait) until the
    configuration comes, say joined, answer
    each sensing with one command and a command-ready event, stop on the stop message."""

    def __init__(self, run: str, robot: int):
        import iceoryx2 as iox

        self._iox = iox
        self.robot = robot
        self.node = (
            iox.NodeBuilder.new()
            .config(iox_config(run))
            .signal_handling_mode(iox.SignalHandlingMode.Disabled)
            .create(iox.ServiceType.Ipc)
        )

        def opened(name: str, pattern):
            try:
                return pattern(self.node.service_builder(iox.ServiceName.new(name))).open()
            except Exception as e:  # the binding raises one exception type per open error
                raise NoSuchRobot(f"run {run} has no robot {robot} ({name}: {e!r})") from e

        def pubsub(t):
            return lambda b: b.publish_subscribe(t)

        def event(b):
            return b.event()

        sense = opened(sense_service(run, robot), pubsub(Sensing))
        self._sense = sense.subscriber_builder().create()
        wake = opened(sense_service(run, robot), event)
        self._wake = wake.listener_builder().create()
        control = opened(config_service(run, robot), pubsub(Control))
        self._control = control.subscriber_builder().create()
        cmd = opened(command_service(run, robot), pubsub(Command))
        self._cmd = cmd.publisher_builder().create()
        self._ready = opened(command_ready_service(run), event).notifier_builder().create()
        self._events = {k: iox.EventId.new(agent_event_id(robot, k)) for k in AgentEvent}
        # Which services have news (both at the start, and after a quiet wait: a lost
        # wake-up costs a look, never a tick).
        self._news_sensing = self._news_control = True

    def _tell(self, kind: AgentEvent) -> None:
        self._ready.notify_with_custom_event_id(self._events[kind])

    def _control_news(self):
        """Drains the control service: :data:`STOP`, the newest configuration, or ``None``."""
        config = None
        while True:
            sample = self._control.receive()
            if sample is None:
                return config
            message = copy_of(Control, sample.payload_ptr)
            sample.delete()
            if message.kind == ControlKind.STOP:
                return STOP
            if message.kind == ControlKind.CONFIGURE:
                config = message.config

    def say_attached(self) -> None:
        """Asks for the configuration. A failed notification (a full socket while the server
        is busy starting other agents) is no error: the agent says it again."""
        try:
            self._tell(AgentEvent.ATTACHED)
        except Exception:  # the binding's NotifierNotifyError
            pass

    def configuration(self):
        """The configuration, :data:`STOP`, or ``None`` while none has come."""
        return self._control_news()

    def say_joined(self) -> None:
        """Tells the server that this agent has its configuration and waits for sensing."""
        self._tell(AgentEvent.JOINED)

    def poll(self):
        """The newest sensing, :data:`STOP`, or ``None`` when nothing new arrived."""
        if self._news_control:
            self._news_control = False
            if self._control_news() is STOP:
                return STOP
        if not self._news_sensing:
            return None
        self._news_sensing = False
        newest = None
        while True:
            sample = self._sense.receive()
            if sample is None:
                return newest
            newest = copy_of(Sensing, sample.payload_ptr)
            sample.delete()

    def send(self, command: Command) -> None:
        self._cmd.send_copy(command)
        self._tell(AgentEvent.COMMAND_READY)

    def wait(self, seconds: float) -> bool:
        """Whether anything woke us before the timeout. A signal interrupting the wait is
        no error: it counts as a timeout."""
        try:
            woken = self._wake.timed_wait(self._iox.Duration.from_secs_f64(seconds))
        except self._iox.ListenerWaitError:
            woken = []
        ids = {a.id.as_value for a in woken}
        if not woken:
            self._news_sensing = self._news_control = True
        self._news_sensing |= Wake.SENSING in ids
        self._news_control |= Wake.CONTROL in ids
        return bool(woken)


# --- Hello: what this agent runs (shared-types/src/hello.rs, wire.rs) -----------------------

#: This package's version, reported in every hello (pyproject.toml's).
PACKAGE_VERSION = "0.1.0"
#: Byte 0 and byte 1 of a hello: the wire codec's version and its ``Hello`` kind.
WIRE_VERSION = 1
WIRE_KIND_HELLO = 5
#: UTF-8 bytes of the controller name, then of the version, each padded with NULs.
HELLO_NAME_LEN = 64
HELLO_VERSION_LEN = 32


def _cut(text: str, limit: int) -> bytes:
    """``text`` as UTF-8, cut to ``limit`` bytes at a character boundary."""
    raw = text.encode("utf-8")[:limit]
    return raw.decode("utf-8", errors="ignore").encode("utf-8")


def encode_hello(controller: str, version: str) -> bytes:
    """``[1, 5, name (64 bytes), version (32 bytes)]``, as Rust's ``wire::encode_hello``."""
    name, ver = _cut(controller, HELLO_NAME_LEN), _cut(version, HELLO_VERSION_LEN)
    return (
        bytes([WIRE_VERSION, WIRE_KIND_HELLO])
        + name.ljust(HELLO_NAME_LEN, b"\0")
        + ver.ljust(HELLO_VERSION_LEN, b"\0")
    )


def hello_file(run: str, robot: int) -> Path:
    """``<run dir>/agents/<robot>.hello``, which the server and the recorder read."""
    return runs_dir() / run / "agents" / f"{robot}.hello"


def write_hello(run: str, robot: int, controller: str, version: str) -> None:
    """Says what this agent runs: its hello file, written whole (temporary file, rename)."""
    f = hello_file(run, robot)
    f.parent.mkdir(parents=True, exist_ok=True)
    tmp = f.with_name(f"{robot}.hello.{os.getpid()}")
    tmp.write_bytes(encode_hello(controller, version))
    os.replace(tmp, f)


# --- Server liveness -----------------------------------------------------------------------


def runs_dir() -> Path:
    """Where all runs keep their directories (Rust's ``std::env::temp_dir()`` rule)."""
    moved = os.environ.get(RUNS_DIR_ENV)
    if moved:
        return Path(moved)
    return Path(os.environ.get("TMPDIR") or "/tmp") / "rendezvous-runs"


def server_pid_file(run: str) -> Path:
    return runs_dir() / run / "server.pid"


def live_server_pid(run: str) -> Optional[int]:
    """The pid in the run's ``server.pid`` if that process still exists."""
    try:
        pid = int(server_pid_file(run).read_text().strip())
    except (OSError, ValueError):
        return None
    if pid <= 0:
        return None
    try:
        os.kill(pid, 0)
    except OSError:
        return None
    return pid


def describe() -> Dict[str, Any]:
    """Layouts, enum wire values (by their stable names) and event ids, for the tests."""
    enums = {
        e.__name__: {m.name.lower().replace("_", "-"): int(m) for m in e}
        for e in (Mode, ControllerKind, Circulation, ControlKind)
    }
    robots = (0, 1, 7, 1023)
    return {
        "types": layout(),
        "enums": enums,
        "wake_ids": {w.name.lower(): int(w) for w in Wake},
        "agent_event_ids": {
            f"{r}/{k.name.lower().replace('_', '-')}": agent_event_id(r, k)
            for r in robots
            for k in AgentEvent
        },
    }


def describe_services(run: str, robot: int) -> Dict[str, str]:
    """The names robot ``robot`` of run ``run`` opens, and the run's iceoryx2 prefix and root."""
    return {
        "sense": sense_service(run, robot),
        "command": command_service(run, robot),
        "config": config_service(run, robot),
        "command_ready": command_ready_service(run),
        "prefix": prefix(run),
        "root": iox_root(run),
    }


if __name__ == "__main__":
    # `python -m rendezvous_agent.contract --layout | --services RUN ROBOT`: what the
    # contract tests compare with the Rust side, as JSON.
    argv = sys.argv[1:]
    if argv == ["--layout"]:
        print(json.dumps(describe(), indent=1, sort_keys=True))
    elif len(argv) == 3 and argv[0] == "--services" and argv[2].isdigit():
        print(json.dumps(describe_services(parse_run_id(argv[1]), int(argv[2])), indent=1))
    else:
        sys.exit("usage: python -m rendezvous_agent.contract --layout | --services RUN ROBOT")
