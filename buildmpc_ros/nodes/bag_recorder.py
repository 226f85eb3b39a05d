"""bag_recorder: records the run's topics to a rosbag2-layout MCAP bag.

Subscribes to every topic of the node graph for the configured rooms (or ``recorder.topics``)
with serialized (raw) messages, and writes them unchanged to ``recorder.output`` (a bag folder:
``metadata.yaml`` + ``.mcap`` with the message definitions embedded). The log time of a message
is its header stamp (``recorder.log_time: header``, deterministic in simulation) or its
reception time on the node clock (``receive``). The bag also carries the building description
and the loop configuration as an MCAP metadata record named ``buildmpc``. On SIGINT/SIGTERM
the bag is finalised; the chunk in progress is written out every ``recorder.flush_every_s``
of wall time, so a hard kill loses at most that much, and ``buildmpc bag repair`` makes the
rest readable.
"""

from __future__ import annotations

import importlib
import json
import struct
from pathlib import Path

from rclpy.clock import Clock, ClockType

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.metadata import BagError
from buildmpc_ros.bags.writer import BagWriter
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.nodes.base import RELIABLE_QOS, BuildmpcNode, ConfigError, run_node

LOG_TIME_SOURCES = ("header", "receive")


def message_class(type_name: str) -> type:
    """``pkg/msg/Type`` → the generated Python class."""
    package, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def header_stamp_ns(cdr: bytes) -> int:
    """The stamp of a serialized message that starts with a Header or a Time (as Clock does).

    Both begin, after the 4-byte CDR encapsulation, with ``int32 sec`` and ``uint32 nanosec``.
    """
    little = cdr[1] == 1  # encapsulation kind: CDR_LE = 0x0001
    sec, nanosec = struct.unpack("<iI" if little else ">iI", cdr[4:12])
    return sec * 1_000_000_000 + nanosec


class BagRecorderNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("bag_recorder", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            recorder = params.get("recorder", {})
            output = recorder.get("output", "")
            if not output:
                raise ValueError("recorder.output must name the bag folder to write")
            self.log_time = recorder.get("log_time", "header")
            if self.log_time not in LOG_TIME_SOURCES:
                raise ValueError(f"recorder.log_time must be one of {LOG_TIME_SOURCES}")
            table = topics.graph_topics(self.config.room_names)
            selected = recorder.get("topics", []) or sorted(table)
            unknown = [topic for topic in selected if topic not in table]
            if unknown:
                raise ValueError(f"recorder.topics: unknown topics {unknown}")
            self.writer = BagWriter(
                Path(output),
                chunk_size_bytes=int(recorder.get("chunk_size_bytes", 1 << 20)),
                compression=recorder.get("compression", "zstd"),
                overwrite=bool(recorder.get("overwrite", False)),
            )
        except (ValueError, OSError) as error:
            raise ConfigError(str(error)) from None
        self.writer.add_metadata("buildmpc", run_description(self.config))
        for topic in selected:
            self.writer.add_topic(topic, table[topic])
            self.create_subscription(
                message_class(table[topic]),
                topic,
                lambda cdr, topic=topic: self.on_message(topic, cdr),
                RELIABLE_QOS,
                raw=True,
            )
        flush_every_s = float(recorder.get("flush_every_s", 5.0))
        if flush_every_s > 0:  # bounds what a hard kill can lose
            self.create_timer(
                flush_every_s, self.writer.flush, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
        self.get_logger().info(f"recording {len(selected)} topics to {output}")

    def on_message(self, topic: str, cdr: bytes) -> None:
        if self.log_time == "header":
            time_ns = header_stamp_ns(cdr)
        else:
            time_ns = self.get_clock().now().nanoseconds
        try:
            self.writer.write(topic, cdr, time_ns)
        except (BagError, struct.error) as error:
            self.get_logger().error(f"{topic}: not recorded: {error}", throttle_duration_sec=60.0)

    def destroy_node(self) -> None:
        if not self.writer.closed:
            self.writer.close()
        super().destroy_node()


def run_description(config: LoopConfig) -> dict[str, str]:
    """The ``buildmpc`` metadata record: what the dataset tools need to read the bag."""
    building = config.building
    return {
        "building": json.dumps(
            {
                "name": building.name,
                "room_names": building.room_names,
                "neighbours": building.neighbours(),
                "latitude_deg": building.latitude_deg,
                "longitude_deg": building.longitude_deg,
                "altitude_m": building.altitude_m,
                "design_mass_flow_kg_s": building.design_mass_flows_kg_s,
            }
        ),
        "config": json.dumps(config.to_dict()),
    }


def main(args=None) -> int:
    return run_node(BagRecorderNode, args)
