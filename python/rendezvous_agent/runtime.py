"""One robot's agent process in Python: join the run, then answer every sensing with one
command, with the same join, stop and server-liveness behaviour as ``robot-agent``
(``robot-agent/src/runtime.rs``).

Per tick: one wake-up, one sensing, one call of the user's controller, one command, one
notification. The server's liveness (a file read) is checked only when a wait times out, so
a tick costs no system call beyond the transport's.
"""

from __future__ import annotations

import argparse
import enum
import math
import os
import platform
import signal
import sys
import time
from typing import Callable, List, Optional, Sequence, Tuple

from . import contract as c

#: How often a waiting agent checks that its server still lives (seconds).
LIVENESS_POLL_S = 0.1
#: How often a joining agent says attached again and checks its server (seconds). Joining
#: is event-driven (the configuration wakes the agent at once); this poll is a fallback,
#: slow because a thousand agents polling fast would starve the server starting them.
JOIN_POLL_S = 1.0

#: ``controller(sensing, config) -> (vx, vy, mode)``, called once per tick.
Controller = Callable[[c.Sensing, c.AgentConfig], Tuple[float, float, int]]


class Exit(enum.Enum):
    """How an agent's run ended."""

    STOPPED = "stopped"  # the server said stop
    SERVER_GONE = "server gone"  # the server's process is gone
    INTERRUPTED = "interrupted"  # SIGINT or SIGTERM


class AgentError(Exception):
    """A failure with the exit code it maps to (2: no such run or robot, 1: anything else)."""

    def __init__(self, message: str, exit_code: int = 1):
        super().__init__(message)
        self.exit_code = exit_code


class _Flag:
    """Set by SIGINT and SIGTERM; the agent leaves at its next wait timeout."""

    def __init__(self):
        self.set = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._raise)

    def _raise(self, _sig, _frame):
        self.set = True


def _command(robot: int, tick: int, answer) -> c.Command:
    """The user's ``(vx, vy, mode)`` as a command; a malformed answer is the user's bug."""
    try:
        vx, vy, mode = answer
        vx, vy, mode = float(vx), float(vy), int(mode)
    except (TypeError, ValueError) as e:
        raise AgentError(
            f"controller must return (vx, vy, mode), got {answer!r} at tick {tick}: {e}"
        )
    return c.Command(robot_id=robot, mode=mode, tick=tick, velocity=c.Point2(vx, vy))


def default_name(controller: Controller) -> str:
    """What an agent reports unless told: ``<script>:<function>``, e.g. ``nsb.py:controller``."""
    script = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "python"
    return f"{script}:{getattr(controller, '__name__', type(controller).__name__)}"


def default_version() -> str:
    """``rendezvous_agent 0.1.0 py3.11.2``: within the hello's 32 bytes."""
    return f"rendezvous_agent {c.PACKAGE_VERSION} py{platform.python_version()}"


def _join(
    ports: c.AgentPorts,
    run: str,
    robot: int,
    join_timeout: float,
    stop: _Flag,
    hello: Tuple[str, str],
):
    """Waits for the configuration, says what it runs (``hello``: name, version) and that it
    joined; the configuration, or how the run ended before it came."""
    deadline = time.monotonic() + join_timeout
    quiet = True
    while True:
        if quiet:
            ports.say_attached()
        config = ports.configuration()
        if config is c.STOP:
            return Exit.STOPPED
        if config is not None:
            break
        quiet = not ports.wait(JOIN_POLL_S)
        if stop.set:
            return Exit.INTERRUPTED
        if quiet and c.live_server_pid(run) is None:
            return Exit.SERVER_GONE
        if quiet and time.monotonic() > deadline:
            raise AgentError(f"no configuration from the server within {join_timeout} s")
    if config.robot_id != robot:
        raise AgentError(f"configuration for robot {config.robot_id} sent to robot {robot}")
    try:
        c.write_hello(run, robot, *hello)
    except OSError as e:
        raise AgentError(f"writing this agent's hello: {e}")
    ports.say_joined()
    return config


def run_agent(
    controller: Controller,
    run: str,
    robot: int,
    join_timeout: float = 10.0,
    name: Optional[str] = None,
    version: Optional[str] = None,
) -> Exit:
    """Runs robot ``robot`` of run ``run`` until the server stops it or goes away, or a
    signal arrives. Raises :class:`AgentError` when it cannot. When it joins it tells the
    server ``name`` and ``version`` (defaults: :func:`default_name`, :func:`default_version`),
    which the run's summary, end table and recording report."""
    if c.live_server_pid(run) is None:
        raise AgentError(
            f"no world server is running run {run} (no live server in {c.runs_dir() / run})", 2
        )
    import iceoryx2 as iox

    iox.set_log_level_from_env_or(iox.LogLevel.Error)
    stop = _Flag()
    try:
        ports = c.AgentPorts(run, robot)
    except c.NoSuchRobot as e:
        raise AgentError(str(e), 2) from None
    hello = (name or default_name(controller), version or default_version())
    config = _join(ports, run, robot, join_timeout, stop, hello)
    if isinstance(config, Exit):
        return config
    while True:
        got = ports.poll()
        if got is c.STOP:
            return Exit.STOPPED
        if got is not None:
            ports.send(_command(robot, got.tick, controller(got, config)))
            continue
        # A signal interrupts the wait, but Python runs its handler only between bytecodes,
        # possibly after the wait returned: the stop flag is read after every wait (a field
        # read), the server's liveness only when a wait timed out.
        woke = ports.wait(LIVENESS_POLL_S)
        if stop.set:
            return Exit.INTERRUPTED
        if not woke and c.live_server_pid(run) is None:
            return Exit.SERVER_GONE


def _arguments(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    """``--run ID --id N`` (appended by ``world-server run``), else the environment."""
    p = argparse.ArgumentParser(description="A rendezvous robot agent written in Python.")
    p.add_argument("--run", default=os.environ.get(c.RUN_ID_ENV), help="run id to join")
    p.add_argument("--id", type=int, default=os.environ.get(c.ROBOT_ID_ENV), help="robot id")
    p.add_argument(
        "--join-timeout", type=float, default=10.0, help="seconds to wait for the configuration"
    )
    args, _rest = p.parse_known_args(argv)
    if args.run is None or args.id is None:
        p.error(f"need --run and --id (or {c.RUN_ID_ENV} and {c.ROBOT_ID_ENV})")
    try:
        c.parse_run_id(args.run)
    except ValueError as e:
        p.error(str(e))
    if int(args.id) < 0 or not math.isfinite(args.join_timeout):
        p.error("--id must be >= 0 and --join-timeout finite")
    args.id = int(args.id)
    return args


def run(
    controller: Controller,
    argv: Optional[List[str]] = None,
    name: Optional[str] = None,
    version: Optional[str] = None,
) -> None:
    """The whole agent process: parses ``--run ID --id N`` (or the environment), runs
    ``controller`` every tick and exits as ``robot-agent`` does: 0 when stopped or
    interrupted, 1 when the server went away or something failed, 2 for no such run.
    ``name`` and ``version`` are what it reports when it joins (see :func:`run_agent`)."""
    args = _arguments(argv)
    who = f"python agent {args.id}"
    try:
        timeout = min(max(args.join_timeout, 0.0), 3600.0)
        ended = run_agent(controller, args.run, args.id, timeout, name, version)
    except AgentError as e:
        print(f"{who}: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    if ended is Exit.SERVER_GONE:
        print(f"{who}: the world server of run {args.run} is gone; exiting", file=sys.stderr)
        sys.exit(1)
    sys.exit(0)
