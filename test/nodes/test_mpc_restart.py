"""The mpc_node process killed (SIGKILL) mid-run and started again, every node in its own
process as deployed: the graph keeps running, the valve driver closes the valves while no
controller answers, the restarted MPC falls back until its history has refilled and then
plans again; nothing crashes, nothing is lost in the bag, no NaN or out-of-range duty."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from buildmpc_ros.bags import topics
from buildmpc_ros.bags.reader import BagReader
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.models.files import load_model
from buildmpc_ros.core.units import DAY_S, HOUR_S
from buildmpc_ros.testing import processes_domain
from buildmpc_ros.tools.soak import (
    NODES,
    ClockWatch,
    NodeProcesses,
    SoakOptions,
    expected_counts,
    write_params,
)

MODEL = Path(__file__).resolve().parents[2] / "bags" / "models" / "armax_apartment_year.npz"
START = "2025-01-10"
DAYS = 0.5
KILL_H = 4.0
RESTART_H = 5.0


def _wait_sim(watch: ClockWatch, graph: NodeProcesses, until_s: float, timeout_s: float):
    deadline = time.monotonic() + timeout_s
    while not watch.time_s >= until_s:
        assert not graph.dead(), f"{graph.dead()} exited"
        assert time.monotonic() < deadline, f"sim time stuck at {watch.time_s}"
        watch.spin(0.02)


@pytest.fixture(scope="module")
def restarted_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("restart")
    options = SoakOptions(
        start=START, days=DAYS, model=MODEL, output=folder, bag=folder / "bag", progress=False
    )
    params = folder / "params.yaml"
    write_params(options, params)
    document = yaml.safe_load(params.read_text())
    # the valve driver gives up on a silent controller after 5 s (wall) instead of 15
    document["valve_driver"]["ros__parameters"]["pwm"]["duty_timeout_s"] = 5.0
    params.write_text(yaml.safe_dump(document))
    logs = folder / "logs"
    logs.mkdir()
    with processes_domain():
        return _run(params, logs, folder)


def _run(params: Path, logs: Path, folder: Path) -> dict:
    graph = NodeProcesses(params, logs)
    watch = ClockWatch()
    start_s = parse_time(START)
    try:
        for name in NODES:
            graph.start(name)
        _wait_sim(watch, graph, start_s + KILL_H * HOUR_S, 120.0)
        killed_at_s = watch.time_s
        kill_code = graph.kill("mpc_node")
        _wait_sim(watch, graph, start_s + RESTART_H * HOUR_S, 120.0)
        restarted_at_s = watch.time_s
        graph.start("mpc_node", log_name="mpc_node_restarted")
        deadline = time.monotonic() + 180.0
        while graph.processes["plant_simulator"].poll() is None:
            assert time.monotonic() < deadline, "the run did not finish"
            watch.spin(0.1)
        time.sleep(2.0)
    finally:
        codes = graph.stop()
        watch.close()
    return {
        "bag": folder / "bag",
        "logs": logs,
        "codes": codes,
        "kill_code": kill_code,
        "killed_at_s": killed_at_s,
        "restarted_at_s": restarted_at_s,
    }


def test_every_process_but_the_killed_one_exits_cleanly(restarted_run):
    assert restarted_run["kill_code"] == -9
    assert restarted_run["codes"] == dict.fromkeys(restarted_run["codes"], 0)
    assert set(restarted_run["codes"]) == set(NODES)  # the restarted mpc_node included


def test_the_valves_close_while_no_controller_answers_and_control_resumes(restarted_run):
    config = LoopConfig()
    start_s = parse_time(START)
    with BagReader(restarted_run["bag"]) as reader:
        counts = {info.name: info.count for info in reader.topics()}
        duty = {
            m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec: m
            for _, _, m in reader.decoded([topics.DUTY_CYCLES])
        }
        commands = [
            (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, np.array(m.open, dtype=bool))
            for _, _, m in reader.decoded([topics.VALVE_COMMAND])
        ]
    expected = expected_counts(config, start_s, start_s + DAYS * DAY_S)
    for topic in (topics.CLOCK, topics.HEAT_METER, topics.VALVE_COMMAND, topics.ROOM_STATES):
        assert counts[topic] == expected[topic], topic  # the rest of the graph lost nothing
    instants = sorted(duty)
    killed, restarted = restarted_run["killed_at_s"], restarted_run["restarted_at_s"]
    # instants without duty cycles from the kill on (under load the very first instant can go
    # unanswered too, while the processes still discover each other)
    run = np.arange(start_s, start_s + DAYS * DAY_S, config.step_s)
    gaps = [t for t in run if t not in duty and t >= killed - config.step_s]
    assert gaps, "no control instant went unanswered while mpc_node was down"
    assert killed - config.step_s <= min(gaps) and max(gaps) <= restarted + 1800.0 * 4
    # while no duty cycles came, every valve was commanded closed
    for time_s, open_ in commands:
        period = time_s - (time_s - start_s) % config.step_s
        if period in gaps:
            assert not open_.any(), time_s
    # duty cycles always finite in [0, 1]
    values = np.array([m.duty for m in duty.values()])
    assert np.all(np.isfinite(values)) and np.all((values >= 0.0) & (values <= 1.0))
    # restarted: history empty → fallback until lags_required rows, then the MPC plans again
    # (its very first instant can come before any RoomEnergy: then it decides in mode off,
    # valves closed, unflagged, as any mpc_node at its first instant)
    after = [t for t in instants if t > min(gaps)]
    first = next(t for t in after[:3] if duty[t].fallback)
    lags = load_model(MODEL).lags_required
    assert not any(duty[t].fallback for t in instants[-4:])
    recovered = min(t for t in after if t > first and not duty[t].fallback)
    assert recovered - first >= (lags - 2) * config.step_s  # not before the history refilled
    log = (restarted_run["logs"] / "mpc_node_restarted.log").read_text()
    assert "fallback to hysteresis" in log and "MPC recovered from fallback" in log
    valve_log = (restarted_run["logs"] / "valve_driver.log").read_text()
    assert "valves closed" in valve_log
