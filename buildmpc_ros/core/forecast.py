"""Weather forecasts over the control horizon, with optional forecast errors.

The forecaster reads a weather source (:class:`buildmpc_ros.core.weather.WeatherSeries` or any
object with the same ``mean_over`` method) and returns the step means of ambient temperature
and global horizontal irradiance (GHI) over the horizon. Error models:

- ``"none"``: the exact step means (a perfect forecast);
- ``"gaussian"``: the exact means plus errors that grow with lead time. The ambient error is a
  random walk in lead time, so its standard deviation at lead ``L`` hours is
  ``ambient_sigma_k * sqrt(L)`` and errors of neighbouring steps are correlated, as real
  forecast errors are. The GHI error is multiplicative, a random walk of relative standard
  deviation ``ghi_sigma_fraction * sqrt(L)``. The lead of step k is taken at its middle,
  ``(k + 1/2) * step_s``;
- ``"persistence"``: the means of the same periods one day earlier (or as many whole days
  earlier as needed for the period to lie in the past).

The random errors are drawn from a generator seeded by ``(seed, time_s)``, so asking twice for
the forecast issued at the same instant gives the same forecast. For every model the GHI is
clipped at zero and set to zero where the true mean GHI is zero (night).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from buildmpc_ros.core.types import Forecast
from buildmpc_ros.core.units import DAY_S, HOUR_S

ERROR_MODELS = ("none", "gaussian", "persistence")


class WeatherSource(Protocol):
    """What the forecaster needs from a weather series."""

    def mean_over(self, start_s: float, step_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact means of (ambient °C, GHI W/m²) over ``n`` steps from ``start_s``."""
        ...


@dataclass(frozen=True)
class ForecastErrorConfig:
    """Forecast error model.

    Attributes
    ----------
    model : str
        ``"none"``, ``"gaussian"`` or ``"persistence"``.
    ambient_sigma_k : float
        Ambient error standard deviation at one hour lead, K (``"gaussian"``).
    ghi_sigma_fraction : float
        Relative GHI error standard deviation at one hour lead (``"gaussian"``).
    seed : int
        Non-negative seed of the error draws.
    """

    model: str = "none"
    ambient_sigma_k: float = 0.5
    ghi_sigma_fraction: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.model not in ERROR_MODELS:
            raise ValueError(
                f"forecast error model must be one of {ERROR_MODELS}, got {self.model!r}"
            )
        for name in ("ambient_sigma_k", "ghi_sigma_fraction"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be non-negative and finite, got {value}")
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed}")


class WeatherForecaster:
    """Forecast ambient temperature and GHI over a horizon of ``horizon_steps`` steps.

    Parameters
    ----------
    weather : WeatherSource
        Source of the true weather (``mean_over(start_s, step_s, n)``).
    horizon_steps : int
        Number N of horizon steps (positive).
    step_s : float
        Horizon step, s (positive).
    error : ForecastErrorConfig
    """

    def __init__(
        self,
        weather: WeatherSource,
        horizon_steps: int,
        step_s: float,
        error: ForecastErrorConfig | None = None,
    ) -> None:
        if int(horizon_steps) != horizon_steps or horizon_steps < 1:
            raise ValueError(f"horizon_steps must be a positive integer, got {horizon_steps}")
        step_s = float(step_s)
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"step_s must be positive and finite, got {step_s}")
        self.weather = weather
        self.horizon_steps = int(horizon_steps)
        self.step_s = step_s
        self.error = error if error is not None else ForecastErrorConfig()

    @property
    def lead_h(self) -> np.ndarray:
        """(N,) lead time of the middle of each step, h."""
        return (np.arange(self.horizon_steps) + 0.5) * self.step_s / HOUR_S

    def truth(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The exact step means over the horizon from ``time_s``: (ambient °C, GHI W/m²)."""
        ambient, ghi = self.weather.mean_over(float(time_s), self.step_s, self.horizon_steps)
        return np.asarray(ambient, dtype=float), np.asarray(ghi, dtype=float)

    def forecast(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Forecast issued at ``time_s``.

        Returns
        -------
        ambient_c : (N,) array
            Mean ambient temperature of each step ``[time_s + k step_s, time_s + (k+1) step_s)``,
            °C.
        ghi_w_m2 : (N,) array
            Mean GHI of each step, W/m², >= 0.
        """
        time_s = float(time_s)
        if not math.isfinite(time_s):
            raise ValueError(f"time_s must be finite, got {time_s}")
        true_ambient, true_ghi = self.truth(time_s)
        model = self.error.model
        if model == "none":
            ambient, ghi = true_ambient, true_ghi.copy()
        elif model == "gaussian":
            ambient, ghi = self._gaussian(time_s, true_ambient, true_ghi)
        else:
            ambient, ghi = self._persistence(time_s)
        ghi = np.where(true_ghi > 0.0, np.maximum(ghi, 0.0), 0.0)
        return ambient, ghi

    def make_forecast(self, time_s: float, supply_c: float, mode: int) -> Forecast:
        """The forecast issued at ``time_s`` as a :class:`~buildmpc_ros.core.types.Forecast`."""
        ambient, ghi = self.forecast(time_s)
        return Forecast(
            time_s=float(time_s) + self.step_s * np.arange(self.horizon_steps),
            step_s=self.step_s,
            ambient_c=ambient,
            ghi_w_m2=ghi,
            supply_c=float(supply_c),
            mode=int(mode),
        )

    def _rng(self, time_s: float) -> np.random.Generator:
        # Millisecond key, wrapped to an unsigned 64-bit word so negative times work too.
        key = int(round(time_s * 1000.0)) % (1 << 64)
        return np.random.default_rng(np.random.SeedSequence([int(self.error.seed), key]))

    def _gaussian(
        self, time_s: float, ambient: np.ndarray, ghi: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        rng = self._rng(time_s)
        lead = self.lead_h
        # Increments of variance sigma² dL make the walk's variance sigma² L at lead L.
        d_lead = np.diff(lead, prepend=0.0)
        walk = np.cumsum(rng.standard_normal((2, self.horizon_steps)) * np.sqrt(d_lead), axis=1)
        ambient_error = self.error.ambient_sigma_k * walk[0]
        ghi_error = self.error.ghi_sigma_fraction * walk[1]
        return ambient + ambient_error, ghi * (1.0 + ghi_error)

    def _persistence(self, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        n = self.horizon_steps
        ends = (np.arange(n) + 1) * self.step_s
        # Whole days back so that the copied period has ended by the issue time.
        days_back = np.maximum(1, np.ceil(ends / DAY_S - 1e-9)).astype(int)
        ambient = np.empty(n)
        ghi = np.empty(n)
        for days in np.unique(days_back):
            steps = np.flatnonzero(days_back == days)
            first, count = int(steps[0]), len(steps)
            start = time_s + first * self.step_s - days * DAY_S
            amb, irr = self.weather.mean_over(start, self.step_s, count)
            ambient[steps] = amb
            ghi[steps] = irr
        return ambient, ghi
