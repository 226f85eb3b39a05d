"""ANSI/ASHRAE Standard 140 (BESTEST) cases run on the plant's thermal network.

A case is a YAML file (package data ``data/bestest/<case>.yaml``): a ``building`` section in
the building format of :mod:`buildmpc_ros.core.building` and a ``case`` section with its
thermostat (``ideal``: heat below ``heating_below_c``, cool above ``cooling_above_c``, or
``none``: free-floating) and its weather file. New cases are new files, not code.

The ideal thermostat (:func:`run_case`) is the standard's: unlimited, purely convective heat
to the zone air, the set point held at the end of each time step. With the network linear,
the power that brings the air to the set point at the end of a step is solved exactly
from the step's zero-order-hold response. Steps of 10 minutes (the 6 per hour of the
reference EnergyPlus runs); 31 days of warm-up on the typical year's December before
1 January; results follow the standard's conventions: annual heating and sensible cooling in
MWh, peak loads and free-float temperatures as extremes of hourly means.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from buildmpc_ros.core.building import BuildingConfig
from buildmpc_ros.core.network import W_ADJ, W_AMB, W_GND, SolarInputs, ThermalNetwork, zoh
from buildmpc_ros.core.units import DAY_S, HOUR_S
from buildmpc_ros.core.weather import CANONICAL_START_S, WeatherSeries, load_weather

DEFAULT_CASES = ("600", "600FF", "900", "900FF")
PROGRAMS = ("BSIMAC", "CSE", "DeST", "EnergyPlus", "ESP-r", "TRNSYS")
STEP_S = 600.0
WARMUP_DAYS = 31

METRICS = {
    "annual_heating": ("MWh", "annual heating"),
    "annual_sensible_cooling": ("MWh", "annual sensible cooling"),
    "peak_heating_hourly_integrated": ("kW", "peak heating (hourly mean)"),
    "peak_sensible_cooling_hourly_integrated": ("kW", "peak sensible cooling (hourly mean)"),
    "max_zone_temp_hourly_integrated": ("degC", "maximum zone temperature (hourly mean)"),
    "min_zone_temp_hourly_integrated": ("degC", "minimum zone temperature (hourly mean)"),
    "mean_zone_temp_hourly_integrated": ("degC", "mean zone temperature (hourly mean)"),
}


def data_dir() -> Path:
    """The package's BESTEST data directory (cases, reference results)."""
    return Path(str(resources.files("buildmpc_ros").joinpath("data", "bestest")))


@dataclass(frozen=True)
class Case:
    """A BESTEST case: its building, thermostat and weather file."""

    name: str
    building: BuildingConfig
    thermostat: str
    heating_below_c: float
    cooling_above_c: float
    weather_file: Path


def load_case(name_or_path: str) -> Case:
    """Read a case by name (package data) or from a YAML file.

    Raises
    ------
    ValueError
        One line naming the file and the problem.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = data_dir() / f"{name_or_path}.yaml"
    if not path.is_file():
        raise ValueError(f"no BESTEST case {name_or_path!r} ({path.name} not found)")
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ValueError(f"{path.name}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(document, dict) or "case" not in document or "building" not in document:
        raise ValueError(f"{path.name}: needs a 'case' and a 'building' section")
    spec = document["case"]
    try:
        building = BuildingConfig.from_dict(document["building"])
    except ValueError as exc:
        raise ValueError(f"{path.name}: building: {exc}") from None
    thermostat = spec.get("thermostat", "none")
    if thermostat not in ("ideal", "none"):
        raise ValueError(f"{path.name}: case.thermostat must be 'ideal' or 'none'")
    weather = Path(str(spec.get("weather_file", "")))
    if not weather.is_absolute():
        candidates = [path.parent / weather, data_dir().parent / "weather" / weather]
        weather = next((c for c in candidates if c.is_file()), candidates[-1])
    return Case(
        name=str(spec.get("name", path.stem)),
        building=building,
        thermostat=thermostat,
        heating_below_c=float(spec.get("heating_below_c", 20.0)),
        cooling_above_c=float(spec.get("cooling_above_c", 27.0)),
        weather_file=weather,
    )


@dataclass
class CaseResult:
    """Hourly results of one case over the year (8760 hours from 1 January, local time)."""

    name: str
    heating_w: np.ndarray  # (8760,) hourly mean heating power, W
    cooling_w: np.ndarray  # (8760,) hourly mean sensible cooling power (positive), W
    zone_c: np.ndarray  # (8760,) hourly mean zone air temperature, °C
    metrics: dict[str, float] = field(default_factory=dict)


def run_case(case: Case, weather: WeatherSeries | None = None) -> CaseResult:
    """Simulate one case for the typical year with its thermostat (or free-floating)."""
    weather = weather if weather is not None else load_weather(case.weather_file)
    # 00:00 local standard time on 1 January, after the warm-up on December.
    year_start = CANONICAL_START_S - weather.utc_offset_h * HOUR_S
    ideal = case.thermostat == "ideal"
    bands = (case.heating_below_c, case.cooling_above_c) if ideal else None
    power_w, air_c = ideal_loads(case.building, weather, year_start, 365, bands)
    result = CaseResult(
        name=case.name,
        heating_w=np.maximum(power_w[:, 0], 0.0),
        cooling_w=np.maximum(-power_w[:, 0], 0.0),
        zone_c=air_c[:, 0],
    )
    result.metrics = _metrics(result, ideal)
    return result


def ideal_loads(
    building: BuildingConfig,
    weather: WeatherSeries,
    start_s: float,
    days: int,
    band_c: tuple[float, float] | None,
    warmup_days: int = WARMUP_DAYS,
) -> tuple[np.ndarray, np.ndarray]:
    """Hourly ideal convective loads and air temperatures of every room, valves closed.

    Parameters
    ----------
    building, weather
    start_s : float
        Start of the reported period, UNIX s (the warm-up runs before it).
    days : int
        Length of the reported period.
    band_c : (heating_below_c, cooling_above_c) or None
        Thermostat band of every room; None: free-floating.

    Returns
    -------
    power_w : (24 days, R) array
        Hourly mean heat delivered to each room's air (negative: cooling), W.
    air_c : (24 days, R) array
        Hourly mean air temperatures, °C.
    """
    net = ThermalNetwork(building)
    R = net.rooms
    A, B, _, _ = net.continuous(np.zeros(R))
    # One more input per room: convective heat to its air node, W.
    hvac = np.zeros((net.n_x, R))
    hvac[np.arange(R), np.arange(R)] = 1.0 / net.capacity_j_k[:R]
    phi, gamma = zoh(A, np.hstack([B, hvac]), STEP_S)
    gamma_w, gamma_q = gamma[:, :-R], gamma[:, -R:]
    start = start_s - warmup_days * DAY_S
    steps = int(round((warmup_days + days) * DAY_S / STEP_S))
    forced = _inputs(building, net, weather, start, steps) @ gamma_w.T  # (steps, n_x)
    x = np.full(net.n_x, 20.0)
    q = np.zeros((steps, R))
    air = np.zeros((steps, R))
    for k in range(steps):
        x = phi @ x + forced[k]
        if band_c is not None:
            x, q[k] = _hold_band(x, gamma_q, band_c, R)
        air[k] = x[:R]
    per_hour = int(HOUR_S / STEP_S)
    first = int(round(warmup_days * DAY_S / STEP_S))
    hourly_q = q[first:].reshape(-1, per_hour, R).mean(axis=1)
    # The mean air temperature of an hour: trapezoid over its step ends.
    ends = air[first - 1 :]
    hourly_t = (0.5 * (ends[:-1] + ends[1:])).reshape(-1, per_hour, R).mean(axis=1)
    return hourly_q, hourly_t


def _hold_band(x, gamma_q, band_c, rooms):
    """Powers that bring the rooms outside the band to its nearest edge at the step's end.

    The rooms are coupled (a heated room warms its neighbours): the set of rooms held is
    grown until no other room leaves the band, solving the coupled powers exactly.
    """
    low, high = band_c
    held = np.zeros(rooms, dtype=bool)
    power = np.zeros(rooms)
    free = x.copy()
    for _ in range(rooms):
        outside = (free[:rooms] < low - 1e-9) | (free[:rooms] > high + 1e-9)
        if not np.any(outside & ~held):
            break
        held |= outside
        target = np.clip(free[:rooms], low, high)
        block = gamma_q[np.ix_(held, held)]
        power = np.zeros(rooms)
        power[held] = np.linalg.solve(block, target[held] - x[:rooms][held])
        free = x + gamma_q @ power
    return free, power


def _inputs(b: BuildingConfig, net: ThermalNetwork, weather, start: float, steps: int):
    """Step means of the network inputs, (steps, n_w)."""
    from buildmpc_ros.core.plant import internal_gains_w

    layout = net.layout
    ambient, _ = weather.mean_over(start, STEP_S, steps)
    mids = start + (np.arange(steps) + 0.5) * STEP_S
    w = np.zeros((steps, net.n_w))
    w[:, W_AMB] = ambient
    w[:, W_ADJ] = b.adjacent_unit_temperature_c
    w[:, W_GND] = b.ground_temperature_c
    w[:, layout.internal : layout.internal + net.rooms] = internal_gains_w(b, mids)
    w[:, layout.beam :] = SolarInputs(b, layout, weather).mean_over(start, STEP_S, steps)
    return w


def _metrics(result: CaseResult, ideal: bool) -> dict[str, float]:
    if ideal:
        return {
            "annual_heating": float(result.heating_w.sum() * HOUR_S / 3.6e9),
            "annual_sensible_cooling": float(result.cooling_w.sum() * HOUR_S / 3.6e9),
            "peak_heating_hourly_integrated": float(result.heating_w.max() / 1e3),
            "peak_sensible_cooling_hourly_integrated": float(result.cooling_w.max() / 1e3),
        }
    return {
        "max_zone_temp_hourly_integrated": float(result.zone_c.max()),
        "min_zone_temp_hourly_integrated": float(result.zone_c.min()),
        "mean_zone_temp_hourly_integrated": float(result.zone_c.mean()),
    }


@dataclass(frozen=True)
class Reference:
    """The six example programs' value of one metric of one case and their statistics."""

    case: str
    metric: str
    unit: str
    programs: dict[str, float]

    @property
    def low(self) -> float:
        return min(self.programs.values())

    @property
    def high(self) -> float:
        return max(self.programs.values())

    @property
    def mean(self) -> float:
        return float(np.mean(list(self.programs.values())))


def load_references(path: Path | None = None) -> dict[tuple[str, str], Reference]:
    """The example results of ASHRAE 140-2020 Annex B8 (``results-600-900.csv``)."""
    path = path or data_dir() / "results-600-900.csv"
    out = {}
    with path.open(encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            values = {p: float(row[p]) for p in PROGRAMS}
            out[(row["case"], row["metric"])] = Reference(
                row["case"], row["metric"], row["unit"], values
            )
    return out


def outside_range(value: float, reference: Reference) -> float:
    """How far ``value`` lies outside the programs' range (0 inside), in its unit."""
    if value < reference.low:
        return value - reference.low
    if value > reference.high:
        return value - reference.high
    return 0.0
