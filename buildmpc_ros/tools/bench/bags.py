"""Bag section: record and replay throughput on the graph's topics."""

from __future__ import annotations

import inspect
import shutil
import struct
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile

from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.bags.writer import BagWriter
from buildmpc_ros.core.building import default_building
from buildmpc_ros.core.config import parse_time
from buildmpc_ros.core.units import MINUTE_S
from buildmpc_ros.nodes.bag_player import BagPlayerNode
from buildmpc_ros.nodes.bag_recorder import message_class
from buildmpc_ros.nodes.base import RELIABLE_QOS
from buildmpc_ros.nodes.graph import InProcessGraph, free_domain_id
from buildmpc_ros.tools.bench.bag_templates import Template, templates
from buildmpc_ros.tools.bench.log import Log
from buildmpc_ros.tools.bench.memory import current_rss_mb
from buildmpc_ros.tools.bench.records import BagRead, BagReplay, BagSection, BagWrite
from buildmpc_ros.tools.bench.settings import (
    MESSAGES_PER_MINUTE,
    MINUTES_PER_DAY,
    BenchSettings,
)
from buildmpc_ros.tools.bench.timing import time_calls

#: Subscriber history of the nodes' own QoS, as the tables name it.
NODES_HISTORY = f"keep-last-{RELIABLE_QOS.depth}"
#: Replay variants: (subscriber history, subscriber in an executor thread of its own). The
#: first gives the player's lossless pace; the others use the nodes' own QoS (reliable, keep
#: last RELIABLE_QOS.depth), beside the player in its own thread and in the player's executor
#: (as InProcessGraph runs a whole graph).
REPLAY_VARIANTS = (("keep-all", True), (NODES_HISTORY, True), (NODES_HISTORY, False))
#: Resident-memory samples taken while writing (the first at 1 / RSS_SAMPLES of the way).
RSS_SAMPLES = 20
#: Messages made apart from the writer to measure their cost alone.
MAKE_SAMPLE_MINUTES = 20_000
#: Wall time a replay's subscriber gets to take what is still queued once nothing arrives, s.
QUIET_S = 0.5
#: Uncompressed MCAP chunk size of the writer (its default), bytes.
CHUNK_BYTES = inspect.signature(BagWriter).parameters["chunk_size_bytes"].default
_NS = 1_000_000_000
_MINUTE_NS = int(MINUTE_S) * _NS


def _messages(
    minute: Sequence[Template],
    half_hour: Sequence[Template],
    minutes: int,
    start_ns: int,
    rng: np.random.Generator,
) -> Iterator[tuple[str, bytearray, int]]:
    """(topic, cdr, stamp_ns) in time order, values a daily sine plus noise from ``rng``."""
    pack_stamp = struct.Struct("<iI")
    for block in range(0, minutes, MINUTES_PER_DAY):
        span = min(MINUTES_PER_DAY, minutes - block)
        phase = np.sin(2 * np.pi * (block + np.arange(span)) / MINUTES_PER_DAY)
        noise = rng.normal(0.0, 0.05, (span, 64))
        for i in range(span):
            stamp_ns = start_ns + (block + i) * _MINUTE_NS
            sec, nanosec = divmod(stamp_ns, _NS)
            group = list(minute) + (list(half_hour) if (block + i) % 30 == 0 else [])
            for template in group:
                data = bytearray(template.data)
                pack_stamp.pack_into(data, 4, sec, nanosec)
                for j, offset in enumerate(template.value_offsets):
                    struct.pack_into("<d", data, offset, 20.0 + 2.0 * phase[i] + noise[i, j % 64])
                yield template.topic, data, stamp_ns


def _folder_size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.iterdir() if p.is_file())


def write_bag(
    folder: Path, all_templates: Sequence[Template], stream: Iterator, minutes: int
) -> tuple[BagWrite, int]:
    """Write ``stream`` with BagWriter: the figures (make cost still 0) and the payload bytes."""
    if folder.exists():
        shutil.rmtree(folder)
    rss_samples: list[tuple[int, float | None]] = []
    payload = count = 0
    rss_before = current_rss_mb()
    began = time.perf_counter()
    with BagWriter(folder) as writer:
        for template in all_templates:
            writer.add_topic(template.topic, template.type_name)
        sample_every = max(1, minutes * MESSAGES_PER_MINUTE // RSS_SAMPLES)
        for topic, data, stamp_ns in stream:
            writer.write(topic, data, stamp_ns)
            payload += len(data)
            count += 1
            if count % sample_every == 0:
                rss_samples.append((count, current_rss_mb()))
    write_s = time.perf_counter() - began
    size = _folder_size(folder)
    rss_values = [v for _, v in rss_samples if v is not None]
    write = BagWrite(
        messages=count,
        topics=len(all_templates),
        sim_days=minutes / MINUTES_PER_DAY,
        wall_s=write_s,
        messages_per_s=count / write_s,
        payload_mb=payload / 1e6,
        payload_mb_per_s=payload / 1e6 / write_s,
        file_mb=size / 1e6,
        file_mb_per_s=size / 1e6 / write_s,
        make_message_us=0.0,
        rss_before_mb=rss_before,
        rss_first_sample_mb=rss_values[0] if rss_values else None,
        rss_max_mb=max(rss_values) if rss_values else None,
        rss_after_mb=current_rss_mb(),
        rss_samples=rss_samples,
    )
    return write, payload


def read_bag(folder: Path, count: int, payload: int, repeat: int, log: Log) -> BagRead:
    """Read the bag back ``repeat`` times with BagReader.messages; check it is all there."""

    def read_once(_: int) -> None:
        log.info("bags: reading it back with BagReader.messages ...")
        read_count = read_bytes = 0
        with BagReader(folder) as reader:
            for _, _, _, data in reader.messages():
                read_count += 1
                read_bytes += len(data)
        if read_count != count or read_bytes != payload:
            raise RuntimeError(
                f"read back {read_count} messages / {read_bytes} bytes, wrote {count} / {payload}"
            )

    timing = time_calls(read_once, repeat)
    for wall in timing.samples_s:
        log.info(f"  {wall:.1f} s")
    read_s = timing.median_s
    return BagRead(count, read_s, count / read_s, payload / 1e6 / read_s)


def run_bags(settings: BenchSettings, work: Path, keep: bool, log: Log) -> BagSection:
    rooms = default_building().room_names
    minute, half_hour = templates(rooms)
    minutes = max(30, int(round(settings.bag_days * MINUTES_PER_DAY)))
    start_ns = int(parse_time("2025-01-01") * 1e9)
    folder = work / ("bag_quick" if settings.quick else "bag_year")
    rng = np.random.default_rng(0)

    # Cost of making the messages alone, to tell it apart from the writer's.
    sample_minutes = min(minutes, MAKE_SAMPLE_MINUTES)
    began = time.perf_counter()
    made = sum(1 for _ in _messages(minute, half_hour, sample_minutes, start_ns, rng))
    make_per_message_s = (time.perf_counter() - began) / made

    log.info(
        f"bags: writing {minutes / MINUTES_PER_DAY:g} days of the graph's topics to {folder} ..."
    )
    stream = _messages(minute, half_hour, minutes, start_ns, rng)
    write, payload = write_bag(folder, minute + half_hour, stream, minutes)
    write.make_message_us = 1e6 * make_per_message_s
    log.info(f"  {write.messages:,} messages in {write.wall_s:.1f} s, {write.file_mb:.1f} MB")
    read = read_bag(folder, write.messages, payload, settings.repeat, log)

    replays = []
    for history, own_executor in REPLAY_VARIANTS:
        where = "its own executor thread" if own_executor else "the player's executor"
        log.info(
            f"bags: replaying with bag_player at rate 0 into a {history} subscriber in {where} "
            f"(up to {settings.replay_messages:,} messages or {settings.replay_timeout_s:g} s) ..."
        )
        replays.append(replay(folder, settings, minute + half_hour, history, own_executor))
        log.info(
            f"  {replays[-1].received:,} of {replays[-1].published:,} messages received "
            f"in {replays[-1].wall_s:.1f} s"
        )
    if not keep:
        shutil.rmtree(folder)
    return BagSection(str(folder), keep, write, read, replays)


def _subscriber_qos(history: str) -> QoSProfile:
    if history != "keep-all":
        return RELIABLE_QOS
    return QoSProfile(
        depth=RELIABLE_QOS.depth,
        history=QoSHistoryPolicy.KEEP_ALL,
        reliability=RELIABLE_QOS.reliability,
        durability=RELIABLE_QOS.durability,
    )


class _Counter:
    """Counts messages and keeps the monotonic time of the last."""

    def __init__(self) -> None:
        self.received = 0
        self.last = 0.0

    def __call__(self, _: Any) -> None:
        self.received += 1
        self.last = time.monotonic()


class _OwnSpinner:
    """Spins one node in an executor of its own, in a thread."""

    def __init__(self, graph: InProcessGraph, node: Node) -> None:
        self.node = node
        self.executor = SingleThreadedExecutor(context=graph.context)
        self.executor.add_node(node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.executor.remove_node(self.node)
        self.executor.shutdown()


def _drain(graph: InProcessGraph, counter: _Counter, began: float, limit_s: float) -> None:
    """Let the subscriber take what is still queued: until ``QUIET_S`` without a message."""
    quiet_since, before = time.monotonic(), counter.received
    while time.monotonic() - quiet_since < QUIET_S and time.monotonic() - began < limit_s:
        graph.spin_once(0.02)
        if counter.received != before:
            quiet_since, before = time.monotonic(), counter.received


def replay(
    folder: Path,
    settings: BenchSettings,
    all_templates: Sequence[Template],
    history: str,
    own_executor: bool,
) -> BagReplay:
    """Play the first ``replay_messages`` (in bag time) at rate 0 into a subscriber node."""
    counter = _Counter()
    # Every 1-min topic once a minute, the others (30-min topics) once in 30 minutes.
    per_minute = MESSAGES_PER_MINUTE + (len(all_templates) - MESSAGES_PER_MINUTE) / 30.0
    duration_s = MINUTE_S * settings.replay_messages / per_minute
    # A domain of its own: the replay never talks to another run's nodes on this machine.
    with InProcessGraph(free_domain_id()) as graph:
        subscriber = Node("bench_subscriber", context=graph.context)
        qos = _subscriber_qos(history)
        for template in all_templates:
            subscriber.create_subscription(
                message_class(template.type_name), template.topic, counter, qos
            )
        spinner = _OwnSpinner(graph, subscriber) if own_executor else None
        if spinner is None:
            graph.executor.add_node(subscriber)
        player = graph.add_node(
            BagPlayerNode,
            use_sim_time=False,
            parameters={"player": {"bag": str(folder), "rate": 0.0, "duration_s": duration_s}},
        )
        began = time.monotonic()
        finished = graph.spin_until(lambda: player.done, settings.replay_timeout_s)
        played_s = time.monotonic() - began
        player.done = True  # past the time limit: publish no more
        _drain(graph, counter, began, settings.replay_timeout_s + 10.0)
        published = player.published
        if spinner is not None:
            spinner.close()
        else:
            graph.executor.remove_node(subscriber)
        subscriber.destroy_node()
    delivered_s = (counter.last - began) if counter.received else float("nan")
    return BagReplay(
        subscriber_history=history,
        own_executor=own_executor,
        finished=finished,
        bag_seconds=duration_s,
        published=published,
        received=counter.received,
        lost=published - counter.received,
        played_s=played_s,
        wall_s=delivered_s,
        published_per_s=published / played_s if played_s > 0 else None,
        messages_per_s=counter.received / delivered_s if counter.received else None,
        limit_messages=settings.replay_messages,
        limit_s=settings.replay_timeout_s,
    )


__all__ = ["CHUNK_BYTES", "REPLAY_VARIANTS", "read_bag", "replay", "run_bags", "write_bag"]
