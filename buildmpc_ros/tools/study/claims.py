"""Statements, with the numbers, on the paper's claims that the models of a study can test."""

from __future__ import annotations

import math
from collections.abc import Sequence

from buildmpc_ros.tools.study.results import SizeSummary, band_text, find_summary

UNCONSTRAINED_ARMAX = ("armax_energy_lstsq", "armax_valve_lstsq", "armax_valve_supply_lstsq")


class _Medians:
    """Medians and band widths of a summary by model and size; NaN where there is none."""

    def __init__(self, summary: Sequence[SizeSummary], sizes: Sequence[int]) -> None:
        self.summary = summary
        self.sizes = list(sizes)

    def med(self, model: str, size: int) -> float:
        entry = find_summary(self.summary, model, size)
        return math.nan if entry is None else entry.median_mse_c2

    def band(self, model: str, size: int) -> float:
        entry = find_summary(self.summary, model, size)
        return math.nan if entry is None else entry.band_c2

    def have(self, model: str) -> bool:
        return any(math.isfinite(self.med(model, s)) for s in self.sizes)


def paper_comparison(summary: Sequence[SizeSummary], sizes: Sequence[int]) -> list[str]:
    """Statements, with the numbers, on the paper's claims that the models run can test."""
    m = _Medians(summary, sizes)
    return [
        *_armax_better(m),
        *_networks_need_data(m),
        *_rf_flat(m),
        *_most_data(m),
        *_positivity(m),
        *_actuator_inputs(m),
        *_beyond_paper(m),
    ]


def _armax_better(m: _Medians) -> list[str]:
    lines = []
    others = [o for o in ("rf", "picnn", "ficnn") if m.have(o)]
    if not (m.have("armax") and others):
        return lines
    for other in others:
        wins = [s for s in m.sizes if m.med("armax", s) < m.med(other, s)]
        losses = [s for s in m.sizes if m.med("armax", s) >= m.med(other, s)]
        verdict = (
            "holds at every size"
            if not losses
            else (
                "does not hold at every size: ARMAX's median is lower at "
                f"{_weeks(wins)} and not lower at {_weeks(losses)}"
            )
        )
        ratios = ", ".join(f"{s} wk {m.med(other, s) / m.med('armax', s):.2f}" for s in m.sizes)
        lines.append(
            f"- *ARMAX better than {other.upper()} at every size* (median MSE): {verdict}. "
            f"Ratio {other.upper()} / ARMAX of the medians: {ratios}."
        )
    return lines


def _networks_need_data(m: _Medians) -> list[str]:
    lines = []
    small = [s for s in m.sizes if s <= 2]
    for net in ("picnn", "ficnn"):
        if m.have(net) and small and any(s >= 4 for s in m.sizes):
            mid = min(s for s in m.sizes if s >= 4)
            parts = ", ".join(f"{s} wk {m.med(net, s):.4f}" for s in m.sizes)
            rivals = [r for r in ("armax", "rf") if m.have(r)]
            versus = "; ".join(
                f"at {s} wk its median is "
                + " and ".join(f"{m.med(net, s) / m.med(r, s):.2f}x {r.upper()}'s" for r in rivals)
                for s in small
            )
            lines.append(
                f"- *{net.upper()} poor at 1-2 weeks, much better after 4 weeks*: medians {parts}; "
                f"the {small[0]}-week median is {m.med(net, small[0]) / m.med(net, mid):.1f}x the "
                f"{mid}-week one; {versus}."
            )
    return lines


def _rf_flat(m: _Medians) -> list[str]:
    first, large = m.sizes[0], max(m.sizes)
    ranked = [r for r in ("armax", "rf", "picnn", "ficnn") if m.have(r)]
    if not (m.have("rf") and len(m.sizes) > 1 and len(ranked) > 1):
        return []
    order = sorted(ranked, key=lambda r: m.med(r, first))
    gains = ", ".join(f"{r.upper()} {m.med(r, first) / m.med(r, large):.1f}x" for r in ranked)
    return [
        f"- *RF relatively good with one week but improving little with more data*: at "
        f"{first} wk RF ranks {order.index('rf') + 1} of {len(order)} by median "
        f"(order: {', '.join(r.upper() for r in order)}); from {first} to {large} wk the "
        f"medians fall by {gains}."
    ]


def _most_data(m: _Medians) -> list[str]:
    large = max(m.sizes)
    if not (m.have("armax") and any(m.have(r) for r in ("rf", "picnn"))):
        return []
    parts = [f"ARMAX {m.med('armax', large):.4f} (band {m.band('armax', large):.4f})"]
    parts += [
        f"{r.upper()} {m.med(r, large):.4f} (band {m.band(r, large):.4f})"
        for r in ("rf", "picnn")
        if m.have(r)
    ]
    verdicts = []
    if m.have("rf") and m.have("picnn"):
        verdicts.append(f"RF / PICNN median ratio {m.med('rf', large) / m.med('picnn', large):.2f}")
    for r in ("rf", "picnn"):
        if m.have(r):
            lower = m.med("armax", large) < m.med(r, large)
            verdicts.append(
                f"ARMAX's median is {'lower' if lower else 'higher'} than {r.upper()}'s"
            )
    return [
        f"- *With the most data ({large} wk) ICNN and RF converge to a similar median, "
        f"ARMAX to a much lower one with less variance*: medians "
        + ", ".join(parts)
        + " (band = p84 - p16); "
        + "; ".join(verdicts)
        + "."
    ]


def _positivity(m: _Medians) -> list[str]:
    if not (m.have("armax") and m.have("armax_energy_lstsq")):
        return []
    better = [s for s in m.sizes if m.med("armax", s) < m.med("armax_energy_lstsq", s)]
    narrower = [s for s in m.sizes if m.band("armax", s) < m.band("armax_energy_lstsq", s)]
    ratios = ", ".join(
        f"{s} wk {m.med('armax_energy_lstsq', s) / m.med('armax', s):.2f}" for s in m.sizes
    )
    return [
        "- *Positivity improves sample efficiency (lower median and variance)*: the "
        f"positive fit has the lower median at {_weeks(better) or 'no size'} and the "
        f"narrower {band_text()} band at {_weeks(narrower) or 'no size'}; ratio unconstrained / "
        f"positive of the medians: {ratios}."
    ]


def _actuator_inputs(m: _Medians) -> list[str]:
    unconstrained = [u for u in UNCONSTRAINED_ARMAX if m.have(u)]
    if len(unconstrained) <= 1:
        return []
    parts = "; ".join(
        f"{s} wk " + ", ".join(f"{u.split('_', 1)[1]} {m.med(u, s):.4f}" for u in unconstrained)
        for s in m.sizes
    )
    return [
        f"- *The three actuator inputs (without positivity) perform similarly*: medians {parts}."
    ]


def _beyond_paper(m: _Medians) -> list[str]:
    lines = []
    for extra, text in (("armax_stable", "positive + stable"), ("armax_lasso", "positive Lasso")):
        if m.have(extra) and m.have("armax"):
            ratios = ", ".join(f"{s} wk {m.med(extra, s) / m.med('armax', s):.2f}" for s in m.sizes)
            lines.append(
                f"- Beyond the paper, ARMAX {text}: ratio of its median to the NNLS median: "
                f"{ratios}."
            )
    return lines


def _weeks(sizes: Sequence[int]) -> str:
    if not sizes:
        return ""
    return ", ".join(str(s) for s in sizes) + " wk"
