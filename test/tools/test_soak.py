"""``buildmpc soak``: a short soak through real processes passes its checks and reports; the
checks themselves catch loss, memory growth and KPIs that do not add up."""

from __future__ import annotations

import json

import numpy as np
import pytest

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig, parse_time
from buildmpc_ros.core.metrics import RunKpis
from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.testing import processes_domain
from buildmpc_ros.tools.cli import main
from buildmpc_ros.tools.soak import (
    NODES,
    RssTrace,
    expected_counts,
    kpi_sum_checks,
    month_starts,
    rss_checks,
)


def test_month_starts_are_the_calendar_boundaries():
    edges = month_starts(parse_time("2025-01-20"), parse_time("2025-04-02"))
    assert edges == [
        parse_time(day) for day in ("2025-01-20", "2025-02-01", "2025-03-01", "2025-04-01")
    ] + [parse_time("2025-04-02")]
    assert month_starts(0.0, DAY_S) == [0.0, DAY_S]


def test_expected_counts_per_topic():
    config = LoopConfig()
    start = parse_time("2025-01-10")
    counts = expected_counts(config, start, start + DAY_S)
    assert counts[topics.CLOCK] == 1440
    assert counts[topics.room_temperature_topic("living")] == 1440
    assert counts[topics.DUTY_CYCLES] == 48
    assert counts[topics.ROOM_ENERGY] == 47


def _kpis(heating, violation, duration_s):
    rooms = len(heating)
    return RunKpis(
        ["a", "b"][:rooms],
        np.array(heating, float),
        np.zeros(rooms),
        np.array(violation, float),
        np.array(violation, float),
        np.ones(rooms),
        duration_s,
    )


def test_kpi_sum_checks_pass_on_sums_and_fail_otherwise():
    months = [
        ("2025-01", _kpis([1.0, 2.0], [0.5, 0.0], 100.0)),
        ("2025-02", _kpis([3.0, 1.0], [0.25, 1.0], 50.0)),
    ]
    year = _kpis([4.0, 3.0], [0.75, 1.0], 150.0)
    year.max_violation_k = np.array([0.5, 1.0])
    assert all(c.passed for c in kpi_sum_checks(year, months))
    wrong = _kpis([4.0, 3.1], [0.75, 1.0], 150.0)
    wrong.max_violation_k = np.array([0.5, 1.0])
    failed = [c.name for c in kpi_sum_checks(wrong, months) if not c.passed]
    assert failed == ["heating_energy_kwh: year = months"]


def test_rss_checks_flag_growth_after_warm_up():
    trace = RssTrace(
        sim_day=[0.0, 1.0, 8.0, 15.0],
        rss_mb={"flat": [100.0, 150.0, 151.0, 152.0], "leaky": [100.0, 150.0, 170.0, 190.0]},
    )
    checks, table = rss_checks(trace, tolerance_mb=25.0)
    assert [c.passed for c in checks] == [True, False]
    assert table["leaky"] == (100.0, 150.0, 190.0, 190.0)


def test_bad_options_give_one_line_and_exit_2(tmp_path, capsys):
    code = main(["soak", "--days", "0", "--output", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--days must be > 0" in err[0]


@pytest.fixture(scope="module")
def short_soak(tmp_path_factory):
    folder = tmp_path_factory.mktemp("soak")
    with processes_domain():
        code = main(
            [
                "soak",
                "--days",
                "0.5",
                "--sample-every-days",
                "0.125",
                "--output",
                str(folder / "report"),
                "--bag",
                str(folder / "bag"),
                "--no-progress",
            ]
        )
    return code, folder


def test_short_soak_through_real_processes_passes_and_reports(short_soak):
    code, folder = short_soak
    report = folder / "report"
    result = json.loads((report / "soak.json").read_text())
    failed = [c for c in result["checks"] if not c["passed"]]
    assert code == 0, failed
    assert result["message_counts"] == {
        **result["message_counts"],
        **result["expected_counts"],
    }
    assert result["plan"]["plans"] == 24
    assert set(result["rss_mb"]) == set(NODES)  # every node in its own process
    assert all(len(values) >= 3 for values in result["rss_mb"].values())
    text = (report / "report.md").read_text()
    assert "| no loss on /clock | pass | 720 of 720 |" in text
    assert (report / "rss.png").stat().st_size > 5_000
    assert (report / "logs" / "mpc_node.log").is_file()
