"""What every node shares: parameters as a nested dict, clean start-up and shutdown."""

from __future__ import annotations

import contextlib
import gc
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Header

from buildmpc_ros.bags import topics
from buildmpc_ros.nodes.clock import SharedClock, Tick, read_tick

#: Data topics: reliable, so that lock-step simulation loses nothing. The depth lets a
#: subscriber in another process fall behind for a while (a recorder writing a chunk: a year
#: through the graph lost ~140 of 525,600 raw steps in the bag at depth 50) and catch up.
RELIABLE_QOS = QoSProfile(
    depth=1000,
    history=QoSHistoryPolicy.KEEP_LAST,
    reliability=QoSReliabilityPolicy.RELIABLE,
    durability=QoSDurabilityPolicy.VOLATILE,
)


#: Executors by name: rclpy's EventsExecutor (the default: about three times fewer wall
#: seconds per callback in this graph) or its classic single-threaded one.
EXECUTORS: dict[str, Callable[..., Executor]] = {
    "events": EventsExecutor,
    "single": SingleThreadedExecutor,
}

#: Longest single wait of an executor, s. rclpy 9.1.2's EventsExecutor dispatches nothing
#: while it waits without a timeout (``spin()``, ``spin_once()``,
#: ``spin_until_future_complete(future)``), so every wait of ours has this bound.
WAIT_SLICE_S = 0.1


def make_executor(name: str = "events", context: Context | None = None) -> Executor:
    """The executor called ``name`` (see :data:`EXECUTORS`) for ``context``."""
    if name not in EXECUTORS:
        raise ValueError(f"executor must be one of {sorted(EXECUTORS)}, got {name!r}")
    # EventsExecutor enables faulthandler on sys.stderr, which needs a real file descriptor:
    # under a captured stderr (pytest, a GUI) it raises; the process's own stderr always works.
    real_stderr = sys.__stderr__ if sys.__stderr__ is not None else sys.stderr
    with contextlib.redirect_stderr(real_stderr):
        return EXECUTORS[name](context=context)


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Leave what exists now (modules, weather tables, the nodes) out of Python's cyclic
    garbage collection while the block runs.

    A lock-step loop allocates and frees several message objects per callback, which sets off
    a collection every few hundred steps, and each full one walks the whole heap of the
    imported libraries again; frozen, it walks only what the loop itself made.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


#: Parameters every rclpy node has; they are not part of a node's own configuration.
_RCLPY_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


class ConfigError(ValueError):
    """A parameter or configuration file is invalid; the message names the parameter."""


class BuildmpcNode(Node):
    """A node whose parameters all come from overrides or a params file.

    Parameters are declared automatically from the overrides so that a building description of
    any number of rooms can be given in one ROS 2 parameter YAML file; :meth:`parameters_dict`
    returns them as a nested dict for the typed configs of the core.

    Sim time (``use_sim_time`` true at start-up): the node follows ``/clock`` with one
    subscription of its own, :meth:`on_clock`, which sets the node clock and then calls
    :meth:`on_tick`, instead of rclpy's time source beside a subscription of the node's;
    :meth:`share_clock` moves it onto the one subscription of an in-process graph.

    Changes while running (``ros2 param set``, the ``set_parameters`` service): a name the node
    does not have is refused, and so is a value of another type (rclpy checks the declared
    type). Names in :attr:`LIVE_PARAMETERS` are checked by :meth:`live_update` against the
    node's typed configuration and take effect from the next control step; every other
    parameter is read once at start-up, and a change is refused with that reason.
    """

    #: Parameters an operator may change while the node runs: exact names, or prefixes ending
    #: in "." for a whole section. A node that lists any overrides :meth:`live_update`.
    LIVE_PARAMETERS: tuple[str, ...] = ()

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        kwargs.setdefault("automatically_declare_parameters_from_overrides", True)
        # Overrides of any name must be accepted at start-up (rooms are named by the file);
        # names that were not there at start-up are refused later by the callback below.
        kwargs.setdefault("allow_undeclared_parameters", True)
        super().__init__(node_name, **kwargs)
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, RELIABLE_QOS)
        self._declaring = False
        self._pending_update: Callable[[], None] | None = None
        self.add_on_set_parameters_callback(self._check_parameter_change)
        self.add_post_set_parameters_callback(self._apply_parameter_change)
        self._clock_subscription = None
        self._tick_ns: int | None = None  # the last tick this node set its clock to
        if self.get_parameter("use_sim_time").value:
            self._follow_clock()

    def _follow_clock(self) -> None:
        # rclpy's time source would subscribe /clock a second time; its clock stays attached
        # to it (so a later use_sim_time false still switches the clock back to wall time)
        # while this node sets it. Started on wall time, rclpy's time source is left alone.
        time_source = getattr(self, "_time_source", None)
        if time_source is not None:  # (another rclpy: both set the clock, at one more callback)
            time_source.detach_node()
        self._clock_subscription = self.create_subscription(
            ClockMsg, topics.CLOCK, self.on_clock, RELIABLE_QOS
        )

    def on_clock(self, message: ClockMsg) -> None:
        """A ``/clock`` tick: the node clock goes to it, then :meth:`on_tick`."""
        self.apply_tick(read_tick(message.clock))

    def apply_tick(self, tick: Tick) -> None:
        """Set the node clock to ``tick`` (unless it cannot hold it), then :meth:`on_tick`."""
        if tick.time is not None:
            self.get_clock().set_ros_time_override(tick.time)
            self._tick_ns = tick.time.nanoseconds
        self.on_tick(tick.time_s)

    def on_tick(self, time_s: float) -> None:
        """Called with every ``/clock`` tick, s, after the node clock was set to it (a tick
        before 1970 leaves the clock as it was). Nodes that act on ticks override this."""

    def clock_now_ns(self) -> int:
        """The node clock, ns: the last tick while it runs on sim time (what ``now()`` would
        return, without building a Time), else ``now()``."""
        clock = self.get_clock()
        if self._tick_ns is not None and clock.ros_time_is_active:
            return self._tick_ns
        return clock.now().nanoseconds

    def share_clock(self, shared: SharedClock) -> bool:
        """Take the ticks from ``shared`` instead of a subscription of this node's own;
        False (and nothing changes) if the node does not follow ``/clock`` itself."""
        if self._clock_subscription is None:
            return False
        self.destroy_subscription(self._clock_subscription)
        self._clock_subscription = None
        shared.add(self.apply_tick)
        return True

    def declare_live_defaults(self, values: dict[str, Any]) -> None:
        """Declare the live parameters the params file left out (dotted name → effective
        value), so that ``ros2 param get/set`` find them."""
        self._declaring = True
        try:
            for name, value in values.items():
                if not self.has_parameter(name):
                    self.declare_parameter(name, value)
        finally:
            self._declaring = False

    def is_live(self, name: str) -> bool:
        """Whether parameter ``name`` may change while the node runs."""
        return any(
            name == live or (live.endswith(".") and name.startswith(live))
            for live in self.LIVE_PARAMETERS
        )

    def live_update(self, params: dict[str, Any]) -> Callable[[], None]:
        """Check ``params`` (every parameter, with the requested changes, nested as in
        :meth:`parameters_dict`); return what applies them. Raises ValueError with the reason
        when they are invalid. Nodes with live parameters override this."""
        raise ValueError("this node has no parameters that can change while it runs")

    def _check_parameter_change(self, parameters: list[Parameter]) -> SetParametersResult:
        if self._declaring:
            return SetParametersResult(successful=True)
        parameters = [p for p in parameters if p.name not in _RCLPY_PARAMETERS]
        if not parameters:  # use_sim_time and the like: rclpy's own, handled by rclpy
            return SetParametersResult(successful=True)
        for parameter in parameters:
            name = parameter.name
            if not self.has_parameter(name):
                return _refused(f"{self.get_name()} has no parameter {name!r}")
            if parameter.type_ == Parameter.Type.NOT_SET:
                return _refused(f"parameter {name!r} cannot be deleted")
            if not self.is_live(name):
                return _refused(
                    f"{name} is read at start-up only; restart {self.get_name()} to change it"
                    + (
                        f" (it can change while running: {', '.join(self.LIVE_PARAMETERS)})"
                        if self.LIVE_PARAMETERS
                        else ""
                    )
                )
        values = {name: p.value for name, p in self._parameters.items()}
        values.update({p.name: p.value for p in parameters})
        try:
            self._pending_update = self.live_update(_nested(values))
        except ValueError as error:
            return _refused(f"{', '.join(p.name for p in parameters)}: {error}")
        return SetParametersResult(successful=True)

    def _apply_parameter_change(self, parameters: list[Parameter]) -> None:
        if self._pending_update is None:
            return
        update, self._pending_update = self._pending_update, None
        update()
        changed = ", ".join(f"{p.name} = {p.value}" for p in parameters)
        self.get_logger().info(f"{changed}: in effect from the next control step")

    def parameters_dict(self, prefix: str = "") -> dict[str, Any]:
        """All parameters (below ``prefix``) as a nested dict, dotted names split into levels."""
        values = {name: parameter.value for name, parameter in self._parameters.items()}
        if prefix:
            values = {
                name[len(prefix) + 1 :]: value
                for name, value in values.items()
                if name.startswith(prefix + ".")
            }
        return _nested(values)

    def param(self, name: str, default: Any) -> Any:
        """The value of parameter ``name``, or ``default`` if it was not given."""
        if self.has_parameter(name):
            value = self.get_parameter(name).value
            if value is not None:
                return list(value) if isinstance(value, (list, tuple)) else value
        return default

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def off_clock(
        self, what: str, stamp_s: float, ahead_s: float, behind_s: float = math.inf
    ) -> bool:
        """Whether ``stamp_s`` lies more than ``ahead_s`` ahead of the node clock or more than
        ``behind_s`` behind it; logs the drop. Unchecked until the clock runs (sim time before
        the first /clock): without a clock there is nothing to judge a stamp by."""
        now_ns = self.clock_now_ns()
        if now_ns == 0:
            return False
        now_s = now_ns * 1e-9
        if now_s - behind_s <= stamp_s <= now_s + ahead_s:
            return False
        self.get_logger().warning(
            f"dropped: {what} stamped {stamp_s:.0f} s, the clock is at {now_s:.0f} s",
            throttle_duration_sec=60.0,
        )
        return True

    def episode(self, key: str, active: bool, onset: str, recovery: str) -> None:
        """Log ``onset`` (warning) when condition ``key`` starts and ``recovery`` (info) when it
        ends, each once, and publish both on ``/diagnostics`` (status ``<node>: <key>``, WARN
        then OK)."""
        episodes = self.__dict__.setdefault("_episodes", {})
        was_active = episodes.get(key, False)
        episodes[key] = active
        if active == was_active:
            return
        if active:
            self.get_logger().warning(onset)
        else:
            self.get_logger().info(recovery)
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if active else DiagnosticStatus.OK,
            name=f"{self.get_name()}: {key}",
            message=onset if active else recovery,
            hardware_id=self.get_name(),
            values=[KeyValue(key="time_s", value=f"{self.now_s():.3f}")],
        )
        self._diagnostics.publish(
            DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[status])
        )


def _nested(values: dict[str, Any]) -> dict[str, Any]:
    """Dotted parameter names → nested dict (rclpy's own parameters left out)."""
    nested: dict[str, Any] = {}
    for key, value in values.items():
        if key in _RCLPY_PARAMETERS or key.startswith("qos_overrides."):
            continue
        level = nested
        *parents, leaf = key.split(".")
        for part in parents:
            level = level.setdefault(part, {})
        level[leaf] = list(value) if isinstance(value, (list, tuple)) else value
    return nested


def _refused(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def fault_schedule(
    node: BuildmpcNode, params: dict[str, Any], room_names: list[str], run_start: str = ""
) -> Any:
    """The fault scenario this node plays (``faults.scenario_file``), or None.

    ``faults.run_start`` (ISO 8601) is the origin of starts given in hours (default
    ``run_start``, the plant's own start time). Raises :class:`ConfigError` for an invalid
    scenario.
    """
    from buildmpc_ros.core.config import parse_time
    from buildmpc_ros.core.faults import FaultScenario, FaultSchedule

    faults = params.get("faults", {})
    path = faults.get("scenario_file", "")
    if not path:
        return None
    name = node.get_name()
    try:
        scenario = FaultScenario.from_yaml(Path(path))
        start = faults.get("run_start", "") or run_start
        if not start and any(not isinstance(f.start, str) for f in scenario.faults):
            raise ValueError("faults.run_start is needed for fault starts given in hours")
        schedule = FaultSchedule(scenario, room_names, parse_time(start) if start else 0.0)
    except ValueError as error:
        raise ConfigError(f"{name}: faults.scenario_file {path}: {error}") from None
    mine = FaultSchedule.NODE_KINDS.get(name, ())
    played = [f.label for f in scenario.faults if f.kind in mine]
    node.get_logger().info(
        f"fault scenario {path}: playing {', '.join(played) if played else 'none of its faults'}"
    )
    return schedule


def stamp_to_s(stamp: Any) -> float:
    """``builtin_interfaces/Time`` → seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def s_to_stamp(time_s: float) -> Any:
    """Seconds → ``builtin_interfaces/Time`` (rounded to the nanosecond).

    Raises ValueError for a time before 1970, as ``rclpy.time.Time`` does."""
    nanoseconds = int(round(time_s * 1e9))
    if nanoseconds < 0:
        raise ValueError("Nanoseconds value must not be negative")
    sec, nanosec = divmod(nanoseconds, 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


def run_node(
    factory: Callable[[], Node],
    args: Sequence[str] | None = None,
    done: Callable[[Any], bool] | None = None,
) -> int:
    """Init rclpy, build the node, spin until SIGINT/SIGTERM (or ``done(node)``), shut down.

    Returns the exit code. A configuration error is reported in one line on stderr with exit
    code 2, no traceback.
    """
    try:
        rclpy.init(args=args)
    except Exception as error:  # invalid --ros-args: rcl says why
        print(f"error: {error}", file=sys.stderr)
        return 2
    node = None
    executor = None
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        with frozen_heap():
            while rclpy.ok() and not (done is not None and done(node)):
                executor.spin_once(timeout_sec=WAIT_SLICE_S)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # SIGINT/SIGTERM shut the context down while the executor was building its wait set:
        # rcl reports an invalid context instead of raising ExternalShutdownException.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
