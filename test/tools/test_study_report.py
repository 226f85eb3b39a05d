"""The study's report pieces from typed summaries: the result table and the paper's claims."""

from __future__ import annotations

import math

from buildmpc_ros.tools.study.claims import paper_comparison
from buildmpc_ros.tools.study.models import paper_models
from buildmpc_ros.tools.study.report import summary_table
from buildmpc_ros.tools.study.results import SizeSummary


def _entry(model, size, median, failed=0):
    return SizeSummary(model, size, 4, failed, median, 0.8 * median, 1.2 * median, median)


def test_summary_table_cells_failures_and_missing_entries():
    models = [paper_models()["armax"], paper_models()["rf"]]
    summary = [_entry("armax", 1, 0.01, failed=1), _entry("rf", 1, math.nan)]
    table = summary_table(summary, models, [1, 2]).splitlines()
    assert table[:2] == ["| model | 1 wk | 2 wk |", "|---|---:|---:|"]
    assert (
        table[2]
        == "| ARMAX (positive, energy) (`armax`) | 0.0100 [0.0080, 0.0120] (1 failed) | n/a |"
    )
    assert table[3].endswith("| n/a | n/a |")


def test_claims_follow_the_numbers():
    sizes = [1, 2, 4]
    lower = [_entry("armax", s, 0.01 / s) for s in sizes] + [_entry("rf", s, 0.03) for s in sizes]
    lines = paper_comparison(lower, sizes)
    assert any(
        "ARMAX better than RF at every size* (median MSE): holds at every size" in line
        for line in lines
    )
    assert any("RF ranks 2 of 2" in line for line in lines)
    higher = [_entry("armax", s, 0.05) for s in sizes] + [_entry("rf", s, 0.03) for s in sizes]
    lines = paper_comparison(higher, sizes)
    assert any("does not hold at every size" in line for line in lines)
    assert any("ARMAX's median is higher than RF's" in line for line in lines)
    # RF alone: nothing to compare with
    assert paper_comparison([_entry("rf", s, 0.03) for s in sizes], sizes) == []
