"""The closed loop as real nodes in one process: plant, sensors, forecast, estimator,
controller, valve driver and recorder, talking over real topics in lock step on sim time."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.task import Future

from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.nodes.bag_recorder import BagRecorderNode
from buildmpc_ros.nodes.base import frozen_heap
from buildmpc_ros.nodes.energy_estimator import EnergyEstimatorNode
from buildmpc_ros.nodes.forecast_node import ForecastNode
from buildmpc_ros.nodes.graph import InProcessGraph, spin_until_done, spin_until_future
from buildmpc_ros.nodes.hysteresis_controller import HysteresisControllerNode
from buildmpc_ros.nodes.plant_simulator import PlantSimulatorNode
from buildmpc_ros.nodes.sensor_node import SensorNode
from buildmpc_ros.nodes.valve_driver import ValveDriverNode
from buildmpc_ros.tools.weather_option import WeatherChoice, read_weather

CONTROLLERS = ("hysteresis", "hysteresis_schedule", "mpc")
SEASONS = ("auto", "heating", "cooling")


def default_config_file() -> Path:
    """The packaged default building (``share/buildmpc_ros/config/apartment.yaml``)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    installed = Path(sys.prefix) / "share" / "buildmpc_ros" / "config" / "apartment.yaml"
    if installed.is_file():
        return installed
    try:
        return Path(get_package_share_directory("buildmpc_ros")) / "config" / "apartment.yaml"
    except (PackageNotFoundError, OSError, ValueError, KeyError):
        return Path(__file__).resolve().parents[2] / "config" / "apartment.yaml"


@dataclass
class LoopOptions:
    """What to run: the options of ``buildmpc run``.

    Attributes
    ----------
    start : str
        ISO date or date-time (UTC) the run starts at.
    days : float
        Sim-time duration, days.
    season : {"auto", "heating", "cooling"}
        Overrides the building's seasonal mode switch.
    controller : {"hysteresis", "hysteresis_schedule", "mpc"}
    config : path
        ROS 2 params file describing the building (``/**`` section) and the nodes.
    output : path or None
        Bag folder to record to; None records nothing.
    seed : int
    model : path or None
        Model file for the MPC.
    faults : path or None
        Fault scenario (YAML, see :mod:`buildmpc_ros.core.faults`) the nodes play; starts in
        hours count from ``start``. ``controller_restart`` is not played by the nodes.
    extra : dict
        More parameter overrides for every node (nested dict).
    executor : {"events", "single"}
        rclpy executor of the graph (:data:`buildmpc_ros.nodes.base.EXECUTORS`).
    weather : path or None
        Weather file (EPW, TMY3, PVGIS) every node reads instead of the building's; the
        building's site is taken from it (:mod:`buildmpc_ros.tools.weather_option`).
    """

    start: str = "2025-01-10"
    days: float = 14.0
    season: str = "auto"
    controller: str = "hysteresis"
    config: Path = field(default_factory=default_config_file)
    output: Path | None = None
    seed: int = 0
    model: Path | None = None
    faults: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    executor: str = "events"
    weather: Path | None = None
    weather_choice: WeatherChoice | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.season not in SEASONS:
            raise ValueError(f"season must be one of {SEASONS}, got {self.season!r}")
        if not self.days > 0:
            raise ValueError(f"days must be > 0, got {self.days}")
        if not Path(self.config).is_file():
            raise ValueError(f"config file not found: {self.config}")
        if self.controller == "mpc" and self.model is None:
            raise ValueError("the mpc controller needs a model file (--model)")
        parse_time(self.start)
        if self.weather is not None:
            self.weather_choice = read_weather(self.weather)
        if self.faults is not None:
            from buildmpc_ros.core.faults import FaultScenario

            scenario = FaultScenario.from_yaml(Path(self.faults))
            restart = [f.label for f in scenario.faults if f.kind == "controller_restart"]
            if restart:
                raise ValueError(
                    f"{self.faults}: controller_restart is not played by the nodes; restart "
                    "the mpc_node process instead, or run it in buildmpc faults"
                )


@dataclass
class LoopResult:
    """A finished run: sim and wall seconds, of which ``startup_s`` passed before the plant
    started the clock (it waits for subscribers of every topic it publishes, up to
    ``plant.startup_wait_s``), lost valve commands and the bag."""

    sim_s: float
    wall_s: float
    lost_commands: int
    bag: Path | None
    startup_s: float = 0.0

    @property
    def speedup(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def read_loop_config(options: LoopOptions) -> LoopConfig:
    """The LoopConfig the nodes of this run will see (file + overrides)."""
    import yaml

    document = yaml.safe_load(Path(options.config).read_text()) or {}
    shared = (document.get("/**") or {}).get("ros__parameters", {})
    return LoopConfig.from_dict(_merge(shared, _shared_overrides(options)))


def _shared_overrides(options: LoopOptions) -> dict[str, Any]:
    shared: dict[str, Any] = {}
    building: dict[str, Any] = {}
    if options.season != "auto":
        building["mode_policy"] = options.season
    if options.weather_choice is not None:
        building |= options.weather_choice.building_overrides()
    if building:
        shared["building"] = building
    if options.faults is not None:
        shared["faults"] = {
            "scenario_file": str(Path(options.faults).resolve()),
            "run_start": options.start,
        }
    return _merge(shared, options.extra)


def _drain(graph: InProcessGraph, recorder: BagRecorderNode, quiet_s: float = 0.3) -> None:
    """Spin until the recorder has had nothing new for ``quiet_s``: the last answers of the
    loop are still in flight when the plant stops."""
    deadline = time.monotonic() + 10.0
    count, since = recorder.writer.message_count, time.monotonic()
    while time.monotonic() - since < quiet_s and time.monotonic() < deadline:
        graph.spin_once(0.02)
        if recorder.writer.message_count != count:
            count, since = recorder.writer.message_count, time.monotonic()


def run_loop(options: LoopOptions, progress: Any = None) -> LoopResult:
    """Run the closed loop until the plant's duration has passed.

    Parameters
    ----------
    options : LoopOptions
    progress : callable(sim_done_s, sim_total_s), optional
        Called as the run advances.
    """
    shared = _shared_overrides(options)
    plant_params = _merge(
        shared,
        {
            "plant": {
                "start_time": options.start,
                "duration_days": float(options.days),
                "seed": int(options.seed),
                "time_mode": "sim",
            }
        },
    )
    controller_params = dict(shared)
    if options.controller == "hysteresis_schedule":
        controller_params = _merge(shared, {"hysteresis": {"setpoint_source": "schedule"}})
    wall_start = time.monotonic()
    with InProcessGraph(executor=options.executor, share_clock=True) as graph:
        plant = graph.add_node(
            PlantSimulatorNode,
            params_file=options.config,
            parameters=plant_params,
            use_sim_time=False,
        )
        for node_class in (SensorNode, ForecastNode, EnergyEstimatorNode, ValveDriverNode):
            graph.add_node(node_class, params_file=options.config, parameters=shared)
        if options.controller == "mpc":
            from buildmpc_ros.nodes.mpc_node import MpcNode

            graph.add_node(
                MpcNode,
                params_file=options.config,
                parameters=_merge(shared, {"mpc": {"model_file": str(options.model)}}),
            )
        else:
            graph.add_node(
                HysteresisControllerNode, params_file=options.config, parameters=controller_params
            )
        recorder = None
        if options.output is not None:
            recorder = graph.add_node(
                BagRecorderNode,
                params_file=options.config,
                parameters=_merge(shared, {"recorder": {"output": str(options.output)}}),
            )
        start_s = plant.time_s
        total_s = plant.end_s - start_s
        finished = Future()

        def check() -> None:  # on a wall-time timer, so the executor spins without returning
            if progress is not None:
                progress(plant.time_s - start_s, total_s)
            if plant.finished:
                finished.set_result(True)

        timer = plant.create_timer(0.2, check, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        with frozen_heap():
            spin_until_done(graph.executor, lambda: plant.steps > 0 or finished.done())
            clock_started_s = time.monotonic()
            spin_until_future(graph.executor, finished)
        plant.destroy_timer(timer)
        if progress is not None:
            progress(total_s, total_s)
        if recorder is not None:
            _drain(graph, recorder)
        lost = plant.lost_commands
    return LoopResult(
        sim_s=total_s,
        wall_s=time.monotonic() - wall_start,
        startup_s=clock_started_s - wall_start,
        lost_commands=lost,
        bag=options.output,
    )
