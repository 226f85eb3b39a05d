"""The study's figure: MSE versus training weeks per model."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from buildmpc_ros.tools.study.models import StudyModel
from buildmpc_ros.tools.study.results import SizeSummary, find_summary


def plot_study(
    summary: Sequence[SizeSummary],
    models: Sequence[StudyModel],
    sizes: Sequence[int],
    path: Path,
    title: str,
) -> Path:
    """MSE versus training weeks, log y: median line and 16-84 % band per model (the
    models without a finite median are left out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    styles = ["-", "--", "-.", ":"]
    markers = ["o", "s", "^", "D", "v", "P"]
    for index, model in enumerate(models):
        entries = [find_summary(summary, model.name, s) for s in sizes]
        x = np.array([s for s, e in zip(sizes, entries, strict=True) if e], dtype=float)
        med = np.array([e.median_mse_c2 for e in entries if e], dtype=float)
        low = np.array([e.p16_mse_c2 for e in entries if e], dtype=float)
        high = np.array([e.p84_mse_c2 for e in entries if e], dtype=float)
        ok = np.isfinite(med) & (med > 0)
        if not ok.any():
            continue
        # Line style and marker vary too, so that coinciding curves stay visible.
        (line,) = axes.plot(
            x[ok],
            med[ok],
            linestyle=styles[index % len(styles)],
            marker=markers[index % len(markers)],
            label=model.label,
        )
        axes.fill_between(x[ok], low[ok], high[ok], color=line.get_color(), alpha=0.2, lw=0)
    axes.set_xscale("log", base=2)
    axes.set_xticks(list(sizes), [str(s) for s in sizes])
    axes.set_yscale("log")
    axes.set_xlabel("training data, weeks")
    axes.set_ylabel("MSE of the 1-hour open-loop prediction, °C²")
    axes.set_title(title, fontsize=10)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
