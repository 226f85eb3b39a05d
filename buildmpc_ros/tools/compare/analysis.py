"""The paper's HDSD/CDSD analysis in ``buildmpc compare``: daily samples and regressions.

:class:`DegreeDayAnalysis` holds the degree-solar-day regressions of the runs' days;
``to_json()`` writes its entry of ``results.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from buildmpc_ros.core.config import format_time
from buildmpc_ros.core.metrics import J_PER_KWH, DegreeSolarDayFit
from buildmpc_ros.core.types import MODE_HEATING, Dataset
from buildmpc_ros.tools.compare.options import (
    BASELINE_YEAR,
    BASELINES,
    DEGREE_DAY_BASE_C,
    PERIOD_MODES,
    SAVINGS_AT_DSD,
)


# ------------------------------------------------------------------------------ daily days
@dataclass
class DailySamples:
    """Complete local days of a run: the samples of the HDSD/CDSD regressions.

    Attributes
    ----------
    day_start_s : (D,) array
        Local midnight of each day, UNIX s.
    energy_kwh : dict scope -> (D,) array
        Heating (or cooling, positive) energy per day of the unit ("total") and each room.
    ambient_c : (D,) array
        Daily mean ambient temperature, °C.
    ghi_kwh_m2 : (D,) array
        Daily global horizontal irradiation, kWh/m².
    """

    day_start_s: np.ndarray
    energy_kwh: dict[str, np.ndarray]
    ambient_c: np.ndarray
    ghi_kwh_m2: np.ndarray

    def to_dict(self) -> dict:
        return {
            "day_start": [format_time(t) for t in self.day_start_s],
            "energy_kwh": {k: v.tolist() for k, v in self.energy_kwh.items()},
            "ambient_c": self.ambient_c.tolist(),
            "ghi_kwh_m2": self.ghi_kwh_m2.tolist(),
        }


def daily_samples(data: Dataset, mode: int, timezone: str) -> DailySamples:
    """Daily energy, mean ambient temperature and irradiation of the complete local days.

    Row k's energy is that of the step starting at ``time_s[k]``, while its weather is the
    mean over the step ending there; the weather of row k + 1 is therefore paired with the
    energy of row k. Days with fewer than a full day of steps (the first and last, partial in
    local time) and days not entirely in ``mode`` (the seasonal switch) are left out.
    """
    from buildmpc_ros.core.metrics import daily_aggregate

    if len(data) < 2:
        empty = np.zeros(0)
        return DailySamples(empty, {"total": empty}, empty, empty)
    sign = 1.0 if mode == MODE_HEATING else -1.0
    energy = np.maximum(sign * np.nan_to_num(data.energy_j[:-1], nan=0.0), 0.0) / J_PER_KWH
    time_s = data.time_s[:-1]
    in_mode = (data.mode[:-1] == mode).astype(float)
    ambient, ghi = data.ambient_c[1:], data.ghi_w_m2[1:]
    days, per_room = daily_aggregate(time_s, energy, "sum", timezone)
    _, total = daily_aggregate(time_s, energy.sum(axis=1), "sum", timezone)
    _, mean_ambient = daily_aggregate(time_s, ambient, "mean", timezone)
    _, irradiation = daily_aggregate(time_s, ghi * data.step_s / J_PER_KWH, "sum", timezone)
    _, count = daily_aggregate(time_s, np.ones_like(time_s), "sum", timezone)
    _, share_in_mode = daily_aggregate(time_s, in_mode, "mean", timezone)
    complete = count * data.step_s >= _day_lengths_s(days, timezone) - 1e-6
    complete &= share_in_mode == 1.0
    energies = {"total": total[complete]}
    for index, room in enumerate(data.room_names):
        energies[room] = per_room[complete, index]
    return DailySamples(days[complete], energies, mean_ambient[complete], irradiation[complete])


def _day_lengths_s(day_start_s: np.ndarray, timezone: str) -> np.ndarray:
    """Length of each local day (23 or 25 h at a daylight saving switch), s."""
    import pandas as pd

    starts = pd.to_datetime(day_start_s, unit="s", utc=True).tz_convert(timezone)
    # 36 h after local midnight is always in the next local day; its midnight ends this one.
    ends = (starts + pd.Timedelta(hours=36)).normalize()
    return (ends.as_unit("ns").asi8 - starts.as_unit("ns").asi8) / 1e9


# ----------------------------------------------------------------------- HDSD/CDSD analysis
@dataclass(frozen=True)
class RegressionLine:
    """An entry's days regressed on the common degree-solar-day axis: ``Q = a·DSD + b``.

    Attributes
    ----------
    slope_kwh_per_dsd : float
        a, kWh per K·d.
    intercept_kwh : float
        b, kWh.
    r2 : float
        Coefficient of determination (NaN if the energies do not vary).
    dsd_min, dsd_max : float
        Range of the days' degree solar days, K·d.
    days : int
    """

    slope_kwh_per_dsd: float
    intercept_kwh: float
    r2: float
    dsd_min: float
    dsd_max: float
    days: int

    @classmethod
    def fit(cls, dsd: np.ndarray, energy_kwh: np.ndarray) -> RegressionLine:
        slope, intercept = np.polyfit(dsd, energy_kwh, 1)
        residual = energy_kwh - (slope * dsd + intercept)
        ss_tot = float(np.sum((energy_kwh - energy_kwh.mean()) ** 2))
        r2 = 1.0 - float(np.sum(residual**2)) / ss_tot if ss_tot > 0 else math.nan
        return cls(
            float(slope), float(intercept), r2, float(dsd.min()), float(dsd.max()), int(dsd.size)
        )

    def energy_kwh(self, dsd: np.ndarray | float) -> np.ndarray | float:
        """Daily energy of the line at ``dsd``, kWh."""
        return self.slope_kwh_per_dsd * dsd + self.intercept_kwh

    def covers(self, dsd: float) -> bool:
        """Whether ``dsd`` lies in the range the line was fitted on (no extrapolation)."""
        return self.dsd_min <= dsd <= self.dsd_max

    def to_json(self) -> dict:
        return {
            "slope_kwh_per_dsd": self.slope_kwh_per_dsd,
            "intercept_kwh": self.intercept_kwh,
            "r2": self.r2,
            "dsd_min": self.dsd_min,
            "dsd_max": self.dsd_max,
            "days": self.days,
        }


def fit_to_json(fit: DegreeSolarDayFit | str) -> dict:
    """A full fit's entry of ``results.json`` (or ``{"error": why}`` where none could be made)."""
    if isinstance(fit, str):
        return {"error": fit}
    return {
        "theta_dd_kwh_per_kd": fit.theta_dd,
        "theta_sol_kwh_per_kwh_m2": fit.theta_sol,
        "c_kwh": fit.c,
        "r2": fit.r2,
        "days": fit.n,
        "solar_ratio": fit.solar_ratio,
    }


@dataclass
class DegreeDayAnalysis:
    """The HDSD (heating) or CDSD (cooling) regressions of one scope's days.

    Attributes
    ----------
    scope : str
        "total" or a room.
    base_c : float
        Base temperature of the degree days, °C.
    reference : str or None
        The entry whose solar ratio makes the common axis (``None``: no entry could be fitted).
    fits : dict entry -> DegreeSolarDayFit or str
        Full fit ``Q = θ_DD·DD + θ_sol·I + c`` of each entry, or why there is none.
    lines : dict entry -> RegressionLine or str
        Each entry's line on the common axis, or why there is none.
    dsd : dict entry -> (D,) array
        Per-day degree solar days on the common axis, K·d.
    savings_at : dict entry -> reference entry -> {DSD text: saving or None}
        Saving of the entry's line against the other's at :data:`SAVINGS_AT_DSD`.
    own_days_saving : dict entry -> saving or None
        Against the reference's full fit over the entry's own days.
    year_saving : dict entry -> saving or None
        Of the entry's line against the baseline year's over the baseline year's days.
    """

    scope: str
    base_c: float
    reference: str | None
    fits: dict[str, DegreeSolarDayFit | str]
    lines: dict[str, RegressionLine | str] = field(default_factory=dict)
    dsd: dict[str, np.ndarray] = field(default_factory=dict)
    savings_at: dict[str, dict[str, dict[str, float | None]]] = field(default_factory=dict)
    own_days_saving: dict[str, float | None] = field(default_factory=dict)
    year_saving: dict[str, float | None] = field(default_factory=dict)

    def fit_of(self, entry: str) -> DegreeSolarDayFit | None:
        fit = self.fits.get(entry)
        return fit if isinstance(fit, DegreeSolarDayFit) else None

    def line_of(self, entry: str) -> RegressionLine | None:
        line = self.lines.get(entry)
        return line if isinstance(line, RegressionLine) else None

    def to_json(self) -> dict:
        return {
            "scope": self.scope,
            "base_c": self.base_c,
            "reference": self.reference,
            "fits": {name: fit_to_json(fit) for name, fit in self.fits.items()},
            "lines": {
                name: line.to_json() if isinstance(line, RegressionLine) else {"error": line}
                for name, line in self.lines.items()
            },
            "dsd": {name: values.tolist() for name, values in self.dsd.items()},
            "savings_at": self.savings_at,
            "own_days_saving": self.own_days_saving,
            "year_saving": self.year_saving,
        }


def _relative_saving(energy: float, reference_energy: float) -> float | None:
    return 1.0 - energy / reference_energy if reference_energy > 0 else None


def degree_day_analysis(
    samples: dict[str, DailySamples], period: str, scope: str = "total"
) -> DegreeDayAnalysis:
    """The paper's HDSD (heating) or CDSD (cooling) regressions of the controllers' days.

    Each entry of ``samples`` (a controller's days, and optionally :data:`BASELINE_YEAR`: the
    days of the training year in this mode, the baseline's normal operation) gets the full fit
    ``Q = θ_DD·DD + θ_sol·I + c``. To compare them on one axis (the paper's figures), the
    degree solar days are those of the reference fit (the baseline year, else the hysteresis
    run, else the first entry that can be fitted): ``DSD = DD + θ_sol,ref/θ_DD,ref·I``, and
    every entry's days are regressed on it, ``Q = a·DSD + b``. The savings compare those
    lines at :data:`SAVINGS_AT_DSD` and, like the paper's estimate over its whole measurement
    period, summed over the baseline year's days.
    """
    from buildmpc_ros.core.metrics import degree_days, fit_degree_solar_days

    mode = PERIOD_MODES[period]
    base = DEGREE_DAY_BASE_C[period]
    fits: dict[str, DegreeSolarDayFit | str] = {}
    for name, days in samples.items():
        try:
            fits[name] = fit_degree_solar_days(
                days.energy_kwh[scope], days.ambient_c, days.ghi_kwh_m2, mode, base
            )
        except ValueError as error:
            fits[name] = str(error)
    usable = [c for c, f in fits.items() if isinstance(f, DegreeSolarDayFit)]
    preferred = [c for c in (BASELINE_YEAR, "hysteresis") if c in usable]
    reference = preferred[0] if preferred else (usable[0] if usable else None)
    analysis = DegreeDayAnalysis(scope=scope, base_c=base, reference=reference, fits=fits)
    if reference is None:
        return analysis
    ratio = fits[reference].solar_ratio
    for name, days in samples.items():
        dsd = degree_days(days.ambient_c, base, mode) + ratio * days.ghi_kwh_m2
        analysis.dsd[name] = dsd
        if dsd.size < 2 or np.ptp(dsd) <= 0:
            analysis.lines[name] = "fewer than two distinct days"
            continue
        analysis.lines[name] = RegressionLine.fit(dsd, days.energy_kwh[scope])
    _own_days_savings(analysis, samples)
    _line_savings(analysis)
    return analysis


def _own_days_savings(analysis: DegreeDayAnalysis, samples: dict[str, DailySamples]) -> None:
    """Against the reference's regression on the entry's own days: no extrapolation of the
    entry's line, only of the reference's (fitted on many days)."""
    reference = analysis.fits[analysis.reference]
    for name, days in samples.items():
        dsd = analysis.dsd[name]
        if name == analysis.reference or dsd.size == 0:
            continue
        expected = float(np.sum(reference.predict(dsd)))
        measured = float(np.sum(days.energy_kwh[analysis.scope]))
        analysis.own_days_saving[name] = _relative_saving(measured, expected)


def _line_savings(analysis: DegreeDayAnalysis) -> None:
    """The lines against each other at :data:`SAVINGS_AT_DSD`, and against the baseline
    year's line summed over the baseline year's days."""
    lines = {n: line for n, line in analysis.lines.items() if isinstance(line, RegressionLine)}
    year_dsd = analysis.dsd.get(BASELINE_YEAR, np.zeros(0))
    for name, line in lines.items():
        analysis.savings_at[name] = {}
        for other in (BASELINE_YEAR, *BASELINES):
            if other == name or other not in lines:
                continue
            analysis.savings_at[name][other] = {
                f"{point:g}": _relative_saving(
                    line.energy_kwh(point), lines[other].energy_kwh(point)
                )
                for point in SAVINGS_AT_DSD
            }
        if BASELINE_YEAR in lines and name != BASELINE_YEAR and year_dsd.size:
            reference_total = float(np.sum(lines[BASELINE_YEAR].energy_kwh(year_dsd)))
            total = float(np.sum(line.energy_kwh(year_dsd)))
            analysis.year_saving[name] = _relative_saving(total, reference_total)
