"""``--weather FILE``: the weather file of a simulating command, its site and its cache key.

Every command that simulates takes ``--weather FILE`` (EPW, TMY3 or PVGIS, read by
:func:`buildmpc_ros.core.weather.load_weather`). The file also moves the building: its
latitude, longitude and altitude become the building's site, so the sun position of the
models' features (the building's site) and of the plant's irradiance (the file's site) are
the same place. The occupancy and comfort schedules keep the building's local time
(``schedule_utc_offset_h``, the comfort time zone): they describe the occupants, not the sun.

A cached artefact made with a weather file is keyed by the SHA-256 of the file's bytes, so a
different file (or an edited one) never reuses it.
"""

from __future__ import annotations

import argparse
import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.models.features import SITE_TOLERANCE_DEG, Site

#: The help text of ``--weather`` (the same on every command).
WEATHER_HELP = (
    "weather file (EPW, TMY3 or PVGIS TMY CSV) instead of the packaged PVGIS year; the "
    "building's latitude, longitude and altitude are taken from the file (schedules keep "
    "the building's local time)"
)


def add_weather_argument(parser: argparse.ArgumentParser, flag: str = "--weather") -> None:
    """Add ``--weather FILE`` (or ``flag``) to ``parser``."""
    parser.add_argument(flag, type=Path, metavar="FILE", help=WEATHER_HELP)


@dataclass(frozen=True)
class WeatherChoice:
    """A weather file chosen on the command line, checked by reading it.

    Attributes
    ----------
    path : str
        The file, resolved; empty: the packaged year.
    source : str
        The series' ``source`` (the file's name).
    sha256 : str
        SHA-256 of the file's bytes (empty for the packaged year): the cache key.
    latitude_deg, longitude_deg, altitude_m : float
        Site of the file.
    """

    path: str
    source: str
    sha256: str
    latitude_deg: float
    longitude_deg: float
    altitude_m: float

    def building_overrides(self) -> dict[str, Any]:
        """The ``building`` parameters that make a run use this file and its site ({} for
        the packaged year: the building keeps its own)."""
        if not self.path:
            return {}
        return {
            "weather_file": self.path,
            "latitude_deg": self.latitude_deg,
            "longitude_deg": self.longitude_deg,
            "altitude_m": self.altitude_m,
        }

    def apply(self, config: LoopConfig) -> LoopConfig:
        """``config`` with this weather file and its site."""
        overrides = self.building_overrides()
        if not overrides:
            return config
        return replace(config, building=replace(config.building, **overrides))

    def key(self) -> dict[str, str]:
        """What a cache key must hold of the weather: the file's digest and name."""
        return {"weather_sha256": self.sha256, "weather_source": self.source}


def read_weather(path: Path | str | None, flag: str = "--weather") -> WeatherChoice:
    """Read and check the weather file ``path`` (None or empty: the packaged year).

    Raises
    ------
    ValueError
        One line naming ``flag``, the file and the problem (missing, unreadable, bad format).
    """
    from buildmpc_ros.core.weather import default_weather, load_weather

    if path is None or str(path) == "":
        series = default_weather()
        return WeatherChoice(
            "", series.source, "", series.latitude_deg, series.longitude_deg, series.altitude_m
        )
    resolved = Path(path).expanduser().resolve()
    try:
        series = load_weather(resolved)
        content = resolved.read_bytes()
    except (ValueError, OSError, KeyError, IndexError) as error:
        text = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ValueError(f"{flag} {path}: {text}") from None
    return WeatherChoice(
        str(resolved),
        series.source,
        hashlib.sha256(content).hexdigest(),
        float(series.latitude_deg),
        float(series.longitude_deg),
        float(series.altitude_m),
    )


def check_same_site(first: WeatherChoice, second: WeatherChoice, flag: str) -> None:
    """``ValueError`` (one line) when ``second`` is not at ``first``'s site within
    :data:`SITE_TOLERANCE_DEG` (longitudes compared across the date line)."""
    if not Site(first.latitude_deg, first.longitude_deg).same_site(
        Site(second.latitude_deg, second.longitude_deg)
    ):
        raise ValueError(
            f"{flag} {second.source} is for {second.latitude_deg:.2f}°, "
            f"{second.longitude_deg:.2f}°, not the site of the evaluation weather "
            f"({first.latitude_deg:.2f}°, {first.longitude_deg:.2f}°; tolerance "
            f"{SITE_TOLERANCE_DEG:g}°)"
        )
