"""Replay a recorded closed-loop bag into a freshly started controller and compare outputs.

The controller's inputs (room states, heat meter, weather, forecast, per-room energy) are
published from the bag in recorded order on real topics to a controller node started in this
process; after the inputs of each control instant, the check waits for the controller's duty
cycles for that instant and compares them with the ones recorded in the bag.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.dataset import BUILDING_RECORD
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.msg import DutyCycles
from buildmpc_ros.nodes.bag_recorder import message_class
from buildmpc_ros.nodes.base import RELIABLE_QOS, stamp_to_s
from buildmpc_ros.nodes.graph import GraphProbe, InProcessGraph, free_domain_id
from buildmpc_ros.nodes.hysteresis_controller import HysteresisControllerNode
from buildmpc_ros.nodes.mpc_node import MpcNode

#: Controller inputs replayed from the bag.
INPUT_TOPICS = (
    topics.HEAT_METER,
    topics.WEATHER_OBSERVATION,
    topics.WEATHER_FORECAST,
    topics.ROOM_ENERGY,
    topics.ROOM_STATES,
)
#: Name of the node that publishes the bag's inputs and collects the controller's answers.
PROBE_NODE = "replay_check"
#: Wall time a new input publisher waits for the controller's subscription, s.
DISCOVERY_TIMEOUT_S = 5.0


@dataclass
class ReplayReport:
    controller: str
    compared: int = 0
    max_difference: float = 0.0
    mismatches: list[tuple[float, list[float], list[float]]] = field(default_factory=list)
    missing: int = 0
    tolerance: float = 0.0

    @property
    def ok(self) -> bool:
        return self.compared > 0 and not self.mismatches and self.missing == 0

    def __str__(self) -> str:
        lines = [
            f"controller       {self.controller}",
            f"control steps    {self.compared} compared, {self.missing} without an answer",
            f"max |duty diff|  {self.max_difference:.3g} (tolerance {self.tolerance:g})",
            f"result           {'identical within tolerance' if self.ok else 'DIFFERENT'}",
        ]
        for time_s, recorded, replayed in self.mismatches[:5]:
            lines.append(f"  at {time_s:.0f} s: recorded {recorded} replayed {replayed}")
        return "\n".join(lines)


def _recorded_config(bag: BagReader) -> dict:
    record = bag.metadata_record(BUILDING_RECORD)
    if not record or "config" not in record:
        raise ValueError(f"{bag.folder}: no loop configuration recorded; pass --config")
    return json.loads(record["config"])


def replay_check(
    folder: Path,
    controller: str = "auto",
    model: Path | None = None,
    config: Path | None = None,
    tolerance: float = 1e-4,
    timeout_s: float = 10.0,
) -> ReplayReport:
    """Replay ``folder`` into a fresh controller; see the module docstring."""
    with BagReader(folder) as bag:
        recorded_config = _recorded_config(bag)
        recorded_duty = {
            stamp_to_s(msg.header.stamp): (msg.controller, list(msg.duty))
            for _, _, msg in bag.decoded([topics.DUTY_CYCLES])
        }
        if not recorded_duty:
            raise ValueError(f"{folder}: no {topics.DUTY_CYCLES} messages to compare with")
        names = {name for name, _ in recorded_duty.values()}
        recorded_name = sorted(names)[0]
        if controller == "auto":
            controller = "mpc" if recorded_name.startswith("mpc") else "hysteresis"
        parameters = recorded_config
        if controller == "hysteresis":
            node_class = HysteresisControllerNode
            if recorded_name == "hysteresis_schedule":
                parameters = {**parameters, "hysteresis": {"setpoint_source": "schedule"}}
        else:
            if model is None:
                raise ValueError("replaying an MPC run needs its model file (--model)")
            node_class = MpcNode
            parameters = {**parameters, "mpc": {"model_file": str(model)}}
        types = {info.name: info.type for info in bag.topics()}
        available = [name for name in INPUT_TOPICS if name in types]
        report = ReplayReport(controller=controller, tolerance=tolerance)
        # A domain of its own: the replayed controller hears only this bag.
        with InProcessGraph(free_domain_id()) as ros:
            ros.add_node(node_class, params_file=config, parameters=parameters)
            probe = GraphProbe(ros, PROBE_NODE)
            answers = probe.collect(topics.DUTY_CYCLES, DutyCycles)
            publishers = {
                name: probe.publisher(
                    name, message_class(types[name]), RELIABLE_QOS, DISCOVERY_TIMEOUT_S
                )
                for name in available
            }
            messages = list(bag.messages(available))
            for index, (topic, _, log_ns, cdr) in enumerate(messages):
                publishers[topic].publish(cdr)
                ros.spin_once(0.0)
                instant = log_ns * 1e-9
                last_of_instant = index + 1 == len(messages) or messages[index + 1][2] > log_ns
                if not last_of_instant or instant not in recorded_duty:
                    continue  # answer once every input of the instant is out
                done = ros.spin_until(
                    lambda t=instant: any(
                        abs(stamp_to_s(m.header.stamp) - t) < 1e-6 for m in answers.messages
                    ),
                    timeout_s,
                )
                if not done:
                    report.missing += 1
                    continue
                answer = next(
                    m for m in answers.messages if abs(stamp_to_s(m.header.stamp) - instant) < 1e-6
                )
                answers.messages.clear()
                recorded = np.array(recorded_duty[instant][1])
                replayed = np.array(answer.duty)
                difference = float(np.max(np.abs(recorded - replayed)))
                report.compared += 1
                report.max_difference = max(report.max_difference, difference)
                if difference > tolerance:
                    report.mismatches.append((instant, recorded.tolist(), replayed.tolist()))
    return report
