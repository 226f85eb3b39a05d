"""Key performance indicators of a run: energy, comfort violation, degree-(solar-)day fits.

Comfort integrals use the rectangle rule: sample k stands for the interval from ``time_s[k]``
to the next sample, at most one nominal step ``step_s`` long (so a gap in the data is not
counted as time in or out of bounds), and the last sample stands for ``step_s``. With samples
every ``step_s`` over ``[start, end)``, runs split into months therefore add up exactly to the
whole run. Samples whose temperature is NaN are skipped (weight zero).

Degree days follow the paper's energy analysis: ``HDD = max(0, T_base - T_mean)`` per day
(``CDD = max(0, T_mean - T_base)``), and the daily energy is regressed as
``Q = theta_dd * DD + theta_sol * I + c`` with the daily horizontal irradiation ``I``; the
degree solar days are ``DSD = DD + theta_sol / theta_dd * I`` so that ``Q = theta_dd DSD + c``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING
from buildmpc_ros.core.units import DAY_S, HOUR_S

J_PER_KWH = 3.6e6


def _time(time_s: np.ndarray) -> np.ndarray:
    time = np.asarray(time_s, dtype=float)
    if time.ndim != 1 or time.size == 0:
        raise ValueError(f"time_s must be a non-empty 1-D array, got shape {time.shape}")
    if not np.isfinite(time).all() or np.any(np.diff(time) <= 0.0):
        raise ValueError("time_s must be finite and strictly increasing")
    return time


def _per_room(name: str, array: np.ndarray, samples: int, rooms: int) -> np.ndarray:
    """Return ``array`` as (K, R); a (K,) array applies to every room."""
    array = np.asarray(array, dtype=float)
    if array.shape == (samples,):
        array = np.repeat(array[:, None], rooms, axis=1)
    if array.shape != (samples, rooms):
        raise ValueError(
            f"{name} must have shape ({samples}, {rooms}) or ({samples},), got {array.shape}"
        )
    return array


def _inputs(
    time_s: np.ndarray, temperature_c: np.ndarray, lower_c: np.ndarray, upper_c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    time = _time(time_s)
    temperature = np.asarray(temperature_c, dtype=float)
    if temperature.ndim != 2 or temperature.shape[0] != time.shape[0]:
        raise ValueError(
            f"temperature_c must have shape ({time.shape[0]}, R), got {temperature.shape}"
        )
    samples, rooms = temperature.shape
    lower = _per_room("lower_c", lower_c, samples, rooms)
    upper = _per_room("upper_c", upper_c, samples, rooms)
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()):
        raise ValueError("comfort bounds must be finite")
    if np.any(lower > upper):
        raise ValueError("lower_c must not exceed upper_c")
    return time, temperature, lower, upper


def sample_weights_s(time_s: np.ndarray, step_s: float | None = None) -> np.ndarray:
    """Rectangle-rule weight of each sample, s.

    Parameters
    ----------
    time_s : (K,) array
        Strictly increasing sample instants, s.
    step_s : float, optional
        Nominal sample spacing, s; the median spacing when omitted (needs K >= 2).

    Returns
    -------
    (K,) array
        ``min(time_s[k+1] - time_s[k], step_s)``, and ``step_s`` for the last sample.
    """
    time = _time(time_s)
    if step_s is None:
        if time.shape[0] < 2:
            raise ValueError("step_s is needed to weight a single sample")
        step_s = float(np.median(np.diff(time)))
    step_s = float(step_s)
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s must be positive and finite, got {step_s}")
    return np.minimum(np.append(np.diff(time), step_s), step_s)


def violation_k(temperature_c: np.ndarray, lower_c: np.ndarray, upper_c: np.ndarray) -> np.ndarray:
    """Pointwise comfort violation ``max(0, lower - T, T - upper)``, K (NaN where T is NaN)."""
    temperature = np.asarray(temperature_c, dtype=float)
    return np.maximum(np.maximum(lower_c - temperature, temperature - upper_c), 0.0)


def comfort_violation_kh(
    time_s: np.ndarray,
    temperature_c: np.ndarray,
    lower_c: np.ndarray,
    upper_c: np.ndarray,
    step_s: float | None = None,
) -> np.ndarray:
    """Integrated comfort violation per room, K·h.

    Parameters
    ----------
    time_s : (K,) array
        Sample instants, s.
    temperature_c : (K, R) array
        Room temperatures, °C (NaN samples are skipped).
    lower_c, upper_c : (K, R) or (K,) arrays
        Comfort bounds, °C.
    step_s : float, optional
        Nominal sample spacing, s (see :func:`sample_weights_s`).

    Returns
    -------
    (R,) array
        ``sum_k w_k max(0, lower - T, T - upper) / 3600``.
    """
    time, temperature, lower, upper = _inputs(time_s, temperature_c, lower_c, upper_c)
    weights = sample_weights_s(time, step_s)
    violation = np.nan_to_num(violation_k(temperature, lower, upper), nan=0.0)
    return weights @ violation / HOUR_S


def max_violation_k(
    time_s: np.ndarray, temperature_c: np.ndarray, lower_c: np.ndarray, upper_c: np.ndarray
) -> np.ndarray:
    """Largest comfort violation per room, K (0 when always in bounds; NaN samples skipped).

    Same arguments as :func:`comfort_violation_kh`; ``time_s`` only checks the shapes.
    """
    _, temperature, lower, upper = _inputs(time_s, temperature_c, lower_c, upper_c)
    violation = np.nan_to_num(violation_k(temperature, lower, upper), nan=0.0)
    return violation.max(axis=0)


def share_in_bounds(
    time_s: np.ndarray,
    temperature_c: np.ndarray,
    lower_c: np.ndarray,
    upper_c: np.ndarray,
    step_s: float | None = None,
) -> np.ndarray:
    """Time-weighted share of the samples within the bounds (edges included), per room, 0..1.

    Same arguments as :func:`comfort_violation_kh`; NaN samples are left out of both the
    numerator and the denominator (a room without any valid sample gets NaN).
    """
    time, temperature, lower, upper = _inputs(time_s, temperature_c, lower_c, upper_c)
    weights = sample_weights_s(time, step_s)[:, None]
    valid = np.isfinite(temperature)
    inside = valid & (temperature >= lower) & (temperature <= upper)
    total = (weights * valid).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0.0, (weights * inside).sum(axis=0) / total, math.nan)


@dataclass
class RunKpis:
    """KPIs of one closed-loop run, per room.

    Attributes
    ----------
    room_names : list of str, length R
    heating_energy_kwh, cooling_energy_kwh : (R,) arrays
        Heating energy and cooling energy (both positive), kWh.
    comfort_violation_kh : (R,) array, K·h
    max_violation_k : (R,) array, K
    share_in_bounds : (R,) array, 0..1
    duration_s : float
        Duration of the run, s.
    """

    room_names: list[str]
    heating_energy_kwh: np.ndarray
    cooling_energy_kwh: np.ndarray
    comfort_violation_kh: np.ndarray
    max_violation_k: np.ndarray
    share_in_bounds: np.ndarray
    duration_s: float

    _ARRAYS = (
        "heating_energy_kwh",
        "cooling_energy_kwh",
        "comfort_violation_kh",
        "max_violation_k",
        "share_in_bounds",
    )

    def __post_init__(self) -> None:
        rooms = len(self.room_names)
        if rooms == 0:
            raise ValueError("room_names must not be empty")
        for name in self._ARRAYS:
            array = np.asarray(getattr(self, name), dtype=float)
            if array.shape != (rooms,):
                raise ValueError(f"{name} must have shape ({rooms},), got {array.shape}")
            setattr(self, name, array)
        self.duration_s = float(self.duration_s)
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0.0):
            raise ValueError(f"duration_s must be non-negative, got {self.duration_s}")

    @classmethod
    def from_run(
        cls,
        room_names: list[str],
        time_s: np.ndarray,
        temperature_c: np.ndarray,
        lower_c: np.ndarray,
        upper_c: np.ndarray,
        energy_j: np.ndarray,
        step_s: float | None = None,
    ) -> RunKpis:
        """Compute the KPIs of a run sampled at ``time_s``.

        Parameters
        ----------
        room_names : list of str, length R
        time_s : (K,) array, s
        temperature_c : (K, R) array, °C
        lower_c, upper_c : (K, R) or (K,) arrays, °C
        energy_j : (K, R) array
            Energy delivered to each room per sample interval, J (positive heats, negative
            cools); NaN entries count as zero.
        step_s : float, optional
            Nominal sample spacing, s (see :func:`sample_weights_s`).
        """
        time = _time(time_s)
        energy = np.asarray(energy_j, dtype=float)
        if energy.shape != (time.shape[0], len(room_names)):
            raise ValueError(
                f"energy_j must have shape ({time.shape[0]}, {len(room_names)}), got {energy.shape}"
            )
        energy = np.nan_to_num(energy, nan=0.0)
        args = (time, temperature_c, lower_c, upper_c)
        return cls(
            room_names=list(room_names),
            heating_energy_kwh=np.maximum(energy, 0.0).sum(axis=0) / J_PER_KWH,
            cooling_energy_kwh=np.maximum(-energy, 0.0).sum(axis=0) / J_PER_KWH,
            comfort_violation_kh=comfort_violation_kh(*args, step_s=step_s),
            max_violation_k=max_violation_k(*args),
            share_in_bounds=share_in_bounds(*args, step_s=step_s),
            duration_s=float(sample_weights_s(time, step_s).sum()),
        )

    @property
    def total_heating_energy_kwh(self) -> float:
        return float(self.heating_energy_kwh.sum())

    @property
    def total_cooling_energy_kwh(self) -> float:
        return float(self.cooling_energy_kwh.sum())

    @property
    def total_comfort_violation_kh(self) -> float:
        return float(self.comfort_violation_kh.sum())

    @property
    def total_max_violation_k(self) -> float:
        return float(self.max_violation_k.max())

    @property
    def total_share_in_bounds(self) -> float:
        """Mean over the rooms (NaN rooms left out)."""
        finite = self.share_in_bounds[np.isfinite(self.share_in_bounds)]
        return float(finite.mean()) if finite.size else math.nan

    def table(self) -> str:
        """Plain-text table, one row per room and a total row."""
        header = (
            f"{'room':<16}{'heating kWh':>13}{'cooling kWh':>13}{'viol. K·h':>11}"
            f"{'max viol. K':>13}{'in bounds %':>13}"
        )
        lines = [header, "-" * len(header)]

        def row(name: str, heat: float, cool: float, viol: float, vmax: float, share: float):
            return (
                f"{name:<16}{heat:>13.2f}{cool:>13.2f}{viol:>11.2f}{vmax:>13.2f}"
                f"{100.0 * share:>13.1f}"
            )

        for i, name in enumerate(self.room_names):
            lines.append(
                row(
                    name,
                    self.heating_energy_kwh[i],
                    self.cooling_energy_kwh[i],
                    self.comfort_violation_kh[i],
                    self.max_violation_k[i],
                    self.share_in_bounds[i],
                )
            )
        lines.append("-" * len(header))
        lines.append(
            row(
                "total",
                self.total_heating_energy_kwh,
                self.total_cooling_energy_kwh,
                self.total_comfort_violation_kh,
                self.total_max_violation_k,
                self.total_share_in_bounds,
            )
        )
        lines.append(f"duration: {self.duration_s / DAY_S:.2f} d")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-friendly dict (lists of floats), per room and totals."""
        out: dict = {"room_names": list(self.room_names), "duration_s": self.duration_s}
        for name in self._ARRAYS:
            out[name] = [float(v) for v in getattr(self, name)]
        out["total"] = {
            "heating_energy_kwh": self.total_heating_energy_kwh,
            "cooling_energy_kwh": self.total_cooling_energy_kwh,
            "comfort_violation_kh": self.total_comfort_violation_kh,
            "max_violation_k": self.total_max_violation_k,
            "share_in_bounds": self.total_share_in_bounds,
        }
        return out

    @staticmethod
    def sum(parts: Sequence[RunKpis]) -> RunKpis:
        """Combine consecutive runs: energies, violations and durations add, the maximum
        violation is the maximum, the share in bounds is weighted by duration."""
        if not parts:
            raise ValueError("need at least one RunKpis to sum")
        names = parts[0].room_names
        for part in parts[1:]:
            if part.room_names != names:
                raise ValueError(f"room names differ: {names} vs {part.room_names}")
        duration = sum(p.duration_s for p in parts)
        if duration > 0.0:
            share = sum(p.share_in_bounds * p.duration_s for p in parts) / duration
        else:
            share = np.full(len(names), math.nan)
        return RunKpis(
            room_names=list(names),
            heating_energy_kwh=sum(p.heating_energy_kwh for p in parts),
            cooling_energy_kwh=sum(p.cooling_energy_kwh for p in parts),
            comfort_violation_kh=sum(p.comfort_violation_kh for p in parts),
            max_violation_k=np.max([p.max_violation_k for p in parts], axis=0),
            share_in_bounds=share,
            duration_s=duration,
        )


def degree_days(
    daily_mean_ambient_c: np.ndarray, base_c: float, mode: int = MODE_HEATING
) -> np.ndarray:
    """Heating (``MODE_HEATING``) or cooling (``MODE_COOLING``) degree days, K·d per day.

    ``HDD = max(0, base_c - T_mean)``, ``CDD = max(0, T_mean - base_c)``.
    """
    ambient = np.asarray(daily_mean_ambient_c, dtype=float)
    if not math.isfinite(float(base_c)):
        raise ValueError(f"base_c must be finite, got {base_c}")
    if mode == MODE_HEATING:
        return np.maximum(base_c - ambient, 0.0)
    if mode == MODE_COOLING:
        return np.maximum(ambient - base_c, 0.0)
    raise ValueError(f"mode must be MODE_HEATING or MODE_COOLING, got {mode}")


@dataclass(frozen=True)
class DegreeSolarDayFit:
    """Least-squares fit ``Q = theta_dd * DD + theta_sol * I + c`` of daily energies.

    Attributes
    ----------
    theta_dd : float
        kWh per K·d.
    theta_sol : float
        kWh per kWh/m² of daily horizontal irradiation.
    c : float
        kWh.
    r2 : float
        Coefficient of determination of the fit.
    n : int
        Number of days.
    mode : int
    base_c : float
    """

    theta_dd: float
    theta_sol: float
    c: float
    r2: float
    n: int
    mode: int
    base_c: float

    @property
    def solar_ratio(self) -> float:
        """``theta_sol / theta_dd``, K·d per kWh/m²."""
        return self.theta_sol / self.theta_dd

    def degree_solar_days(
        self, daily_mean_ambient_c: np.ndarray, daily_ghi_kwh_m2: np.ndarray
    ) -> np.ndarray:
        """HDSD (or CDSD) of the days: ``DD + theta_sol / theta_dd * I``."""
        dd = degree_days(daily_mean_ambient_c, self.base_c, self.mode)
        return dd + self.solar_ratio * np.asarray(daily_ghi_kwh_m2, dtype=float)

    def predict(self, dsd: np.ndarray) -> np.ndarray:
        """Daily energy at the degree solar days ``dsd``: ``theta_dd * dsd + c``, kWh."""
        return self.theta_dd * np.asarray(dsd, dtype=float) + self.c

    def predict_energy(
        self, daily_mean_ambient_c: np.ndarray, daily_ghi_kwh_m2: np.ndarray
    ) -> np.ndarray:
        """Daily energy predicted from the days' weather, kWh."""
        return self.predict(self.degree_solar_days(daily_mean_ambient_c, daily_ghi_kwh_m2))


def fit_degree_solar_days(
    daily_energy_kwh: np.ndarray,
    daily_mean_ambient_c: np.ndarray,
    daily_ghi_kwh_m2: np.ndarray,
    mode: int,
    base_c: float,
) -> DegreeSolarDayFit:
    """Fit the paper's HDSD (heating) or CDSD (cooling) regression by least squares.

    Parameters
    ----------
    daily_energy_kwh : (D,) array
        Heating (or cooling, positive) energy per day, kWh.
    daily_mean_ambient_c : (D,) array
        Daily mean ambient temperature, °C.
    daily_ghi_kwh_m2 : (D,) array
        Daily global horizontal irradiation, kWh/m².
    mode : int
        ``MODE_HEATING`` (HDD) or ``MODE_COOLING`` (CDD).
    base_c : float
        Base temperature of the degree days, °C.

    Raises
    ------
    ValueError
        On mismatched or non-finite inputs, fewer than 3 days, a rank-deficient design (for
        example no day with positive degree days) or ``theta_dd == 0``.
    """
    energy = np.asarray(daily_energy_kwh, dtype=float)
    ambient = np.asarray(daily_mean_ambient_c, dtype=float)
    irradiation = np.asarray(daily_ghi_kwh_m2, dtype=float)
    if energy.ndim != 1 or ambient.shape != energy.shape or irradiation.shape != energy.shape:
        raise ValueError(
            "daily_energy_kwh, daily_mean_ambient_c and daily_ghi_kwh_m2 must be 1-D of the "
            f"same length, got {energy.shape}, {ambient.shape}, {irradiation.shape}"
        )
    if not all(np.isfinite(a).all() for a in (energy, ambient, irradiation)):
        raise ValueError("daily inputs must be finite")
    if energy.shape[0] < 3:
        raise ValueError(f"need at least 3 days for 3 coefficients, got {energy.shape[0]}")
    dd = degree_days(ambient, base_c, mode)
    design = np.column_stack([dd, irradiation, np.ones_like(dd)])
    coef, _, rank, _ = np.linalg.lstsq(design, energy, rcond=None)
    if rank < 3:
        raise ValueError(
            "the degree-day regression is rank deficient (constant degree days or irradiation)"
        )
    theta_dd, theta_sol, c = (float(v) for v in coef)
    if theta_dd == 0.0:
        raise ValueError("theta_dd is zero: degree solar days are undefined")
    residual = energy - design @ coef
    ss_tot = float(np.sum((energy - energy.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / ss_tot if ss_tot > 0.0 else math.nan
    return DegreeSolarDayFit(
        theta_dd, theta_sol, c, r2, int(energy.shape[0]), int(mode), float(base_c)
    )


def savings(energy: np.ndarray | float, reference_energy: np.ndarray | float) -> float:
    """Relative saving ``1 - sum(energy) / sum(reference_energy)`` (0.3 means 30 % less)."""
    total = float(np.sum(energy))
    reference = float(np.sum(reference_energy))
    if not (math.isfinite(total) and math.isfinite(reference)):
        raise ValueError("energies must be finite")
    if reference <= 0.0:
        raise ValueError(f"reference energy must be positive, got {reference}")
    return 1.0 - total / reference


def daily_aggregate(
    time_s: np.ndarray,
    values: np.ndarray,
    how: str = "mean",
    timezone: str = "Europe/Rome",
) -> tuple[np.ndarray, np.ndarray]:
    """Aggregate samples by local calendar day.

    Parameters
    ----------
    time_s : (K,) array
        Sample instants, UNIX s.
    values : (K,) or (K, R) array
    how : str
        ``"mean"`` or ``"sum"`` (NaN samples are skipped by both).
    timezone : str
        IANA time zone that defines the days.

    Returns
    -------
    day_start_s : (D,) array
        UNIX time of local midnight starting each day with samples.
    aggregated : (D,) or (D, R) array
    """
    time = _time(time_s)
    samples = np.asarray(values, dtype=float)
    if samples.shape[0] != time.shape[0] or samples.ndim not in (1, 2):
        raise ValueError(f"values must have shape ({time.shape[0]},) or ({time.shape[0]}, R)")
    if how not in ("mean", "sum"):
        raise ValueError(f"how must be 'mean' or 'sum', got {how!r}")
    # Imported here: the nodes import this module (through the fault checks), and a running
    # controller should not carry pandas for a report-side function.
    import pandas as pd

    local = pd.to_datetime(time, unit="s", utc=True).tz_convert(timezone)
    # Local midnights as UTC nanoseconds: an integer key that groups exactly.
    days_ns = local.normalize().as_unit("ns").asi8
    frame = pd.DataFrame(samples.reshape(time.shape[0], -1))
    grouped = frame.groupby(days_ns, sort=True)
    result = grouped.mean() if how == "mean" else grouped.sum()
    day_start_s = result.index.to_numpy(dtype=np.int64) / 1e9
    out = result.to_numpy()
    return day_start_s, out[:, 0] if samples.ndim == 1 else out
