"""The simulated building: a multi-zone thermal network with hydronic ceiling panels.

The network (:mod:`buildmpc_ros.core.network`) is built from the building's constructions
layer by layer, its surfaces, windows, internal walls and ceiling panels; the solar inputs
come from pvlib plane-of-array irradiance on every window and outer surface
(:mod:`buildmpc_ros.core.irradiance`), precomputed per weather sample. With the valve states
fixed over a raw step the network is linear, ``x' = A(b) x + B(b) w``; it is discretised
exactly with the matrix exponential and augmented with the integrals of each heat flow
category per room, so the energies over a step are exact too: the change of stored energy
Σ C T equals the sum of the integrated flows to rounding error.

The water: with room i's valve open, the supply water flows through the panel at its design
mass flow and delivers, by the effectiveness-NTU relation of a panel at uniform temperature,
``Q_i = ṁ_i c_w (1 - exp(-UA_i / (ṁ_i c_w))) (T_sup - T_p,i)`` (``hydronic``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.building import BuildingConfig
from buildmpc_ros.core.network import (
    FLOW_NAMES,
    HYDRONIC,
    W_ADJ,
    W_AMB,
    W_GND,
    W_SUP,
    WATER_CP_J_KGK,
    SolarInputs,
    SparseStepper,
    ThermalNetwork,
    hydronic_conductance_w_k,
    panel_effectiveness,
)
from buildmpc_ros.core.pwm_steps import PwmSteps
from buildmpc_ros.core.types import MODE_COOLING, MODE_HEATING, AffinePrediction, Forecast
from buildmpc_ros.core.units import DAY_S, HOUR_S
from buildmpc_ros.core.weather import WeatherSeries

__all__ = [
    "FLOW_NAMES",
    "WATER_CP_J_KGK",
    "PlantStep",
    "ThermalNetwork",
    "ThermalPlant",
    "hydronic_conductance_w_k",
    "internal_gains_w",
    "panel_effectiveness",
]

_HYDRONIC = HYDRONIC
_SOLAR = FLOW_NAMES.index("solar")

# Above this many rooms (2^R valve combinations, each a dense matrix exponential of the whole
# network, hundreds of states per 3-room unit) the sparse exponential action per step is
# cheaper than caching a step matrix per combination: a block of apartments.
SPARSE_STEPPING_ABOVE_ROOMS = 6

# Nodes of the Gauss-Legendre rule on [0, 1] used to average the duty sensitivities.
_GL_POINTS = 8


def internal_gains_w(building: BuildingConfig, time_s: np.ndarray) -> np.ndarray:
    """Scheduled (nominal) internal gains of each room.

    Parameters
    ----------
    building : BuildingConfig
    time_s : (n,) array
        UNIX times, s (UTC).

    Returns
    -------
    (n, R) array, W
        Appliance gain plus occupants x gain per occupant while the room is occupied (local
        time = UTC + ``schedule_utc_offset_h``).
    """
    time_s = np.asarray(time_s, dtype=float).reshape(-1)
    hour = np.mod(time_s / HOUR_S + building.schedule_utc_offset_h, 24.0)
    out = np.empty((time_s.size, len(building.rooms)))
    for i, room in enumerate(building.rooms):
        start, end = room.occupied_from_h, room.occupied_to_h
        if start <= end:
            occupied = (hour >= start) & (hour < end)
        else:  # the occupied period wraps over midnight
            occupied = (hour >= start) | (hour < end)
        out[:, i] = room.appliance_gain_w + room.occupants * room.occupant_gain_w * occupied
    return out


@dataclass(slots=True)
class PlantStep:
    """What happened during one raw step of the plant.

    Attributes
    ----------
    time_s : float
        End of the step, UNIX s.
    valve_open : (R,) bool array
        Valve states applied during the step.
    air_temperature_c : (R,) array
        True room air temperatures at the end of the step, °C.
    measured_temperature_c : (R,) array
        Sensor readings at the end of the step (noise, quantisation), °C.
    hydronic_power_w : (R,) array
        True mean hydronic power into each room's panel over the step (negative cools), W.
    meter_power_w : float
        Heat meter reading of the unit's total power over the step (noisy), W.
    heating_energy_j, cooling_energy_j : float
        Cumulative registers of the heat meter (heating >= 0, cooling >= 0), J.
    supply_c, return_c : float
        Supply temperature and mixed return temperature, °C (with no flow the return sensor
        reads the mean panel temperature).
    mass_flow_kg_s : float
        Total water mass flow through the open valves.
    mode : int
        ``MODE_HEATING`` or ``MODE_COOLING``.
    ambient_c, ghi_w_m2 : float
        Mean ambient temperature (°C) and global horizontal irradiance (W/m²) over the step.
    solar_gain_w : (R,) array
        Mean solar heat through the windows absorbed in the room over the step (what the
        room keeps of the transmitted and pane-absorbed sun), W.
    internal_gain_w : (R,) array
        Mean internal gains over the step, W.
    energy_flows_j : dict of str to (R,) array
        Heat into each room over the step per category (:data:`FLOW_NAMES`), J.

    The arrays other than ``valve_open``, ``measured_temperature_c`` and ``hydronic_power_w``
    are read-only views into the plant's buffers (copy them to modify).
    """

    time_s: float
    valve_open: np.ndarray
    air_temperature_c: np.ndarray
    measured_temperature_c: np.ndarray
    hydronic_power_w: np.ndarray
    meter_power_w: float
    heating_energy_j: float
    cooling_energy_j: float
    supply_c: float
    return_c: float
    mass_flow_kg_s: float
    mode: int
    ambient_c: float
    ghi_w_m2: float
    solar_gain_w: np.ndarray
    internal_gain_w: np.ndarray
    energy_flows_j: dict[str, np.ndarray]


@dataclass
class _Chunk:
    """Inputs of a block of consecutive raw steps, precomputed in vectorised form."""

    first: int  # index of the first step since the start
    w: np.ndarray  # (n, n_w)
    mode: np.ndarray  # (n,)
    ghi: np.ndarray  # (n,) mean GHI over each step, W/m²
    sensor_noise: np.ndarray  # (n, R) standard normal
    meter_noise: np.ndarray  # (n,) standard normal
    size: int


class ThermalPlant:
    """The building simulator: weather, mode and supply control, the thermal network, sensors.

    Parameters
    ----------
    building : BuildingConfig
    weather : WeatherSeries
    start_time_s : float
        UNIX time of the start, s.
    seed : int
        Seed of the measurement noise (sensors, heat meter); the true states do not depend
        on it.
    initial_temperature_c : float, optional
        Initial temperature of all nodes; by default 21 °C when starting in heating mode and
        24 °C in cooling mode.
    """

    def __init__(
        self,
        building: BuildingConfig,
        weather: WeatherSeries,
        start_time_s: float,
        seed: int = 0,
        initial_temperature_c: float | None = None,
    ) -> None:
        if not np.isfinite(start_time_s):
            raise ValueError(f"start_time_s must be finite, got {start_time_s}")
        self.building = building
        self.weather = weather
        self.network = _network(building)
        self._solar = SolarInputs(building, self.network.layout, weather)
        layout = self.network.layout
        columns = [layout.solar_columns(i) for i in range(self.network.rooms)]
        self._solar_columns = np.concatenate(columns)
        self._solar_repeat = np.array([c.size for c in columns])
        self._pwm: dict[float, PwmSteps] = {}
        self.step_s = float(building.raw_step_s)
        self.start_time_s = float(start_time_s)
        # Separate streams: readings taken between steps do not shift the per-step noise.
        step_seed, reading_seed = np.random.SeedSequence(seed).spawn(2)
        self._rng = np.random.default_rng(step_seed)
        self._reading_rng = np.random.default_rng(reading_seed)
        self._steps = 0
        self._chunk_len = max(1, int(np.ceil(DAY_S / self.step_s)))
        self._matrices: dict[bytes, tuple[np.ndarray, float]] = {}
        self._sparse = (
            SparseStepper(self.network, self.step_s)
            if self.network.rooms > SPARSE_STEPPING_ABOVE_ROOMS
            else None
        )
        self._buffer = np.empty(self.network.n_x + self.network.n_w)
        self._heating_j = 0.0
        self._cooling_j = 0.0
        self._mode = self._initial_mode()
        if initial_temperature_c is None:
            initial_temperature_c = 21.0 if self._mode == MODE_HEATING else 24.0
        if not np.isfinite(initial_temperature_c):
            raise ValueError(f"initial_temperature_c must be finite, got {initial_temperature_c}")
        self._x = np.full(self.network.n_x, float(initial_temperature_c))
        self._chunk = self._build_chunk(0)
        self._solar_gain_factor: float | np.ndarray = 1.0

    # ----------------------------------------------------------------- properties
    @property
    def room_names(self) -> list[str]:
        return self.building.room_names

    @property
    def time_s(self) -> float:
        """Current simulation time (start of the next step), UNIX s."""
        return self.start_time_s + self._steps * self.step_s

    @property
    def state(self) -> np.ndarray:
        """Copy of the true state: air (R), panels (R), then the construction nodes, °C."""
        return self._x.copy()

    @property
    def air_temperature_c(self) -> np.ndarray:
        return self._x[: self.network.rooms].copy()

    @property
    def mode(self) -> int:
        """Mode of the next step."""
        return int(self._chunk.mode[self._steps - self._chunk.first])

    @property
    def supply_c(self) -> float:
        """Supply temperature of the next step, °C."""
        return float(self._chunk.w[self._steps - self._chunk.first, W_SUP])

    @property
    def solar_gain_factor(self) -> float | np.ndarray:
        """Multiplier on the solar gains of the next steps: a float, or (R,) per room; 1.0 normally.

        Stands for blinds opened (or closed) against the schedule the gains assume; the
        oracle prediction does not know about it.
        """
        return self._solar_gain_factor

    @solar_gain_factor.setter
    def solar_gain_factor(self, factor: float | np.ndarray) -> None:
        value = np.asarray(factor, dtype=float)
        R = self.network.rooms
        if value.shape not in ((), (R,)):
            raise ValueError(
                f"solar_gain_factor must be a float or shape ({R},), got {value.shape}"
            )
        if not (np.isfinite(value).all() and np.all(value >= 0.0)):
            raise ValueError(f"solar_gain_factor must be finite and >= 0, got {factor}")
        self._solar_gain_factor = float(value) if value.shape == () else value.copy()

    def measure(self) -> np.ndarray:
        """Read the room temperature sensors now (noise, quantisation), (R,) °C.

        For a reading before the first step; each :class:`PlantStep` carries the reading at
        its end. Draws from its own noise stream, so the steps' noise is unchanged.
        """
        b = self.building
        air = self._x[: self.network.rooms]
        measured = air + b.sensor_noise_k * self._reading_rng.standard_normal(air.shape)
        if b.sensor_quantisation_k > 0.0:
            measured = np.rint(measured / b.sensor_quantisation_k) * b.sensor_quantisation_k
        return measured

    def weather_now(self) -> tuple[float, float]:
        """The weather station: ambient temperature (°C) and GHI (W/m²) now.

        Means over the last raw step (a station's averaging interval), the values the plant
        applied over that step.
        """
        ambient, ghi = self.weather.mean_over(self.time_s - self.step_s, self.step_s, 1)
        return float(ambient[0]), float(ghi[0])

    def stored_energy_j(self) -> float:
        """Σ C T over all nodes (relative to 0 °C), J."""
        return float(self.network.capacity_j_k @ self._x)

    def room_stored_energy_j(self) -> np.ndarray:
        """Σ C T over the nodes of each room, (R,) J."""
        R = self.network.rooms
        net = self.network
        return np.bincount(net.owner, weights=net.capacity_j_k * self._x, minlength=R)

    # ----------------------------------------------------------------- stepping
    def step(self, valve_open: np.ndarray) -> PlantStep:
        """Advance one raw step with the valves ``valve_open`` held over it.

        Parameters
        ----------
        valve_open : (R,) bool array (or integers 0/1)

        Returns
        -------
        PlantStep
        """
        valves = self._check_valves(valve_open)
        chunk = self._chunk
        k = self._steps - chunk.first
        R, nx, nf = self.network.rooms, self.network.n_x, self.network.n_f
        w = chunk.w[k]
        factor = self._solar_gain_factor
        if not (isinstance(factor, float) and factor == 1.0):
            w = w.copy()
            w[self._solar_columns] *= (
                np.repeat(factor, self._solar_repeat) if np.ndim(factor) else factor
            )
        if self._sparse is None:
            key = valves.tobytes()
            entry = self._matrices.get(key)
            if entry is None:
                entry = self._step_matrix(valves)
                self._matrices[key] = entry
            matrix, flow = entry
            buf = self._buffer
            buf[:nx] = self._x
            buf[nx:] = w
            out = matrix @ buf
        else:
            core = self._sparse.step(valves, self._x, w)
            hydronic = core[nx + _HYDRONIC * R : nx + (_HYDRONIC + 1) * R].sum()
            panels = core[self.network.panel_index].mean()
            out = np.concatenate([core, [hydronic, panels]])
            flow = float(self.network.mass_flow_kg_s @ valves)
        # The state and the flows are handed out as views: read-only keeps them intact.
        out.setflags(write=False)
        self._x = out[:nx]
        self._steps += 1
        if self._steps - chunk.first >= chunk.size:
            # The next step's inputs (and the mode/supply properties) need the next block.
            self._chunk = self._build_chunk(self._steps)
        energy = out[nx : nx + nf].reshape(len(FLOW_NAMES), R)
        layout = self.network.layout
        total_w = float(out[nx + nf]) / self.step_s
        meter_w = total_w * (1.0 + self.building.meter_noise_fraction * float(chunk.meter_noise[k]))
        meter_j = meter_w * self.step_s
        if meter_j >= 0.0:
            self._heating_j += meter_j
        else:
            self._cooling_j -= meter_j
        supply = float(w[W_SUP])
        # With the water at rest the return sensor reads the mean panel temperature.
        ret = supply - total_w / (flow * WATER_CP_J_KGK) if flow > 0.0 else float(out[nx + nf + 1])
        air = out[:R]
        measured = air + self.building.sensor_noise_k * chunk.sensor_noise[k]
        q = self.building.sensor_quantisation_k
        if q > 0.0:
            measured = np.rint(measured / q) * q
        return PlantStep(
            time_s=self.time_s,
            valve_open=valves,
            air_temperature_c=air,
            measured_temperature_c=measured,
            hydronic_power_w=energy[_HYDRONIC] / self.step_s,
            meter_power_w=meter_w,
            heating_energy_j=self._heating_j,
            cooling_energy_j=self._cooling_j,
            supply_c=supply,
            return_c=ret,
            mass_flow_kg_s=flow,
            mode=int(chunk.mode[k]),
            ambient_c=float(w[W_AMB]),
            ghi_w_m2=float(chunk.ghi[k]),
            solar_gain_w=energy[_SOLAR] / self.step_s,
            internal_gain_w=w[layout.internal : layout.internal + R],
            energy_flows_j=dict(zip(FLOW_NAMES, energy, strict=True)),
        )

    def _step_matrix(self, valves: np.ndarray) -> tuple[np.ndarray, float]:
        """Step matrix of one valve combination and its total mass flow.

        Rows: next state, flow energies, then two rows that save per-step reductions: the
        total hydronic energy (J) and the mean panel temperature at the end of the step.
        """
        net = self.network
        R, nx = net.rooms, net.n_x
        core = net.discrete(valves.astype(float), self.step_s)
        hydronic = core[nx + _HYDRONIC * R : nx + (_HYDRONIC + 1) * R].sum(axis=0)
        panels = core[net.panel_index].mean(axis=0)
        return np.vstack([core, hydronic, panels]), float(net.mass_flow_kg_s @ valves)

    def _check_valves(self, valve_open: np.ndarray) -> np.ndarray:
        valves = np.asarray(valve_open)
        R = self.network.rooms
        if valves.shape != (R,):
            raise ValueError(f"valve_open must have shape ({R},), got {valves.shape}")
        if valves.dtype == np.bool_:
            return valves.copy()
        if valves.dtype.kind in "iu":
            if np.any((valves != 0) & (valves != 1)):
                raise ValueError(f"valve_open must hold 0/1 (closed/open), got {valves.tolist()}")
            return valves.astype(bool)
        raise ValueError(
            f"valve_open must be a bool (or 0/1 integer) array, got dtype {valves.dtype}"
        )

    # ----------------------------------------------------------------- inputs
    def _running_mean(self, times: np.ndarray, window_s: float) -> np.ndarray:
        """Mean ambient temperature over ``[t - window_s, t)`` for each t."""
        ends, _ = self.weather.cumulative(times, self.start_time_s)
        starts, _ = self.weather.cumulative(times - window_s, self.start_time_s)
        return (ends - starts) / window_s

    def _initial_mode(self) -> int:
        b = self.building
        if b.mode_policy == "heating":
            return MODE_HEATING
        if b.mode_policy == "cooling":
            return MODE_COOLING
        mean = float(
            self._running_mean(np.array([self.start_time_s]), b.mode_running_mean_h * HOUR_S)[0]
        )
        if mean > b.mode_cooling_above_c:
            return MODE_COOLING
        if mean < b.mode_heating_below_c:
            return MODE_HEATING
        middle = 0.5 * (b.mode_heating_below_c + b.mode_cooling_above_c)
        return MODE_COOLING if mean > middle else MODE_HEATING

    def _modes(self, starts: np.ndarray) -> np.ndarray:
        """Mode of each step (hysteresis on the running mean), continuing from self._mode."""
        b = self.building
        if b.mode_policy != "auto":
            return np.full(starts.shape, self._mode, dtype=np.int64)
        mean = self._running_mean(starts, b.mode_running_mean_h * HOUR_S)
        decision = np.where(
            mean > b.mode_cooling_above_c,
            MODE_COOLING,
            np.where(mean < b.mode_heating_below_c, MODE_HEATING, 0),
        )
        # Between the thresholds the last decision holds: forward-fill it.
        decided = np.flatnonzero(decision)
        last = np.full(starts.shape, -1)
        last[decided] = decided
        last = np.maximum.accumulate(last)
        modes = np.where(last >= 0, decision[np.maximum(last, 0)], self._mode)
        return modes.astype(np.int64)

    def _build_chunk(self, first: int) -> _Chunk:
        b, net = self.building, self.network
        n = self._chunk_len
        R = net.rooms
        starts = self.start_time_s + (first + np.arange(n)) * self.step_s
        mids = starts + 0.5 * self.step_s
        ambient, ghi = self.weather.mean_over(starts[0], self.step_s, n)
        internal = internal_gains_w(b, mids) * self._gain_factors(mids)
        modes = self._modes(starts)
        self._mode = int(modes[-1])
        heating_supply = b.supply.heating_supply_c(
            self._running_mean(starts, b.supply.heating_curve_window_h * HOUR_S)
        )
        supply = np.where(modes == MODE_COOLING, b.supply.cooling_supply_c, heating_supply)
        layout = net.layout
        w = np.empty((n, net.n_w))
        w[:, W_AMB] = ambient
        w[:, W_SUP] = supply
        w[:, W_ADJ] = b.adjacent_unit_temperature_c
        w[:, W_GND] = b.ground_temperature_c
        w[:, layout.internal : layout.internal + R] = internal
        w[:, layout.beam :] = self._solar.mean_over(starts[0], self.step_s, n)
        for array in (w, modes, ghi):
            array.setflags(write=False)
        chunk = _Chunk(
            first=first,
            w=w,
            mode=modes,
            ghi=ghi,
            sensor_noise=self._rng.standard_normal((n, R)),
            meter_noise=self._rng.standard_normal(n),
            size=n,
        )
        return chunk

    def _gain_factors(self, mids: np.ndarray) -> np.ndarray:
        """Hourly random factors on the internal gains, (n, R); ones without variation."""
        b = self.building
        R = len(b.rooms)
        if b.internal_gain_variation == 0.0:
            return np.ones((mids.size, R))
        hours = np.floor(mids / HOUR_S).astype(np.int64)
        days = np.floor_divide(hours, 24)
        out = np.empty((mids.size, R))
        for day in np.unique(days):
            # One stream per UTC day: the factors do not depend on where a run starts.
            rng = np.random.default_rng([b.internal_gain_seed, int(day) + 2**40])
            factors = np.maximum(
                0.0, 1.0 + b.internal_gain_variation * rng.standard_normal((24, R))
            )
            sel = days == day
            out[sel] = factors[hours[sel] - 24 * day]
        return out

    # ----------------------------------------------------------------- oracle model
    def linear_prediction(
        self,
        forecast: Forecast,
        supply_c: float | None = None,
        reference_duty: np.ndarray | None = None,
    ) -> AffinePrediction:
        """Predict the room air temperatures over a forecast horizon, affine in the duty cycles.

        The oracle model of MPC: it starts from the TRUE current state and uses the plant's
        own equations, discretised exactly, with the forecast ambient temperature, the solar
        inputs of the plant's own irradiance model scaled by the forecast's GHI over the
        true GHI of each step (exact for a perfect forecast) and the nominal occupancy
        schedule. A duty ``d[j, m]`` is realised as pulse-width modulation: room m's
        valve open for the first ``d[j, m] forecast.step_s`` of step j, then closed. The
        hydronic power ``b ṁ c ε (T_sup - T_p)`` makes the temperatures a nonlinear (concave)
        function of the duties; the affine model is one of two linearisations:

        - default: the offset is the exact trajectory with the valves closed (exact for zero
          duty) and the gains are the exact sensitivities integrated along the straight path
          from zero to full duty in all rooms and steps (Gauss-Legendre quadrature), so the
          prediction for duty 1 everywhere is exact too (up to the quadrature error). Between
          the two ends a uniform duty is interpolated linearly;
        - ``reference_duty`` given: the first-order expansion around that duty plan (exact
          there), for successive linearisation around the previous plan.

        The sensitivities are exact derivatives of the switched system with respect to the
        switching instants: the difference of the vector fields with and without the flow
        at the instant the valve closes, carried to the end of the horizon.

        Parameters
        ----------
        forecast : Forecast
            Horizon; ``time_s[0]`` must be the plant's current time.
        supply_c : float, optional
            Supply temperature over the horizon. By default the plant's own supply control in
            ``forecast.mode``: the cooling supply temperature, or the heating curve of the mean
            ambient temperature over its window (the past from the weather, the future from
            the forecast), at the middle of each step.
        reference_duty : (N, R) array, optional
            Duty plan to linearise around, 0..1.

        Returns
        -------
        AffinePrediction
            ``offset_c`` (N, R) and ``gain_c`` (N, R, N, R): air temperature at the end of each
            horizon step.
        """
        if abs(forecast.time_s[0] - self.time_s) > 0.5 * self.step_s:
            raise ValueError(
                f"forecast.time_s[0] ({forecast.time_s[0]}) must be the plant time ({self.time_s})"
            )
        N, R = forecast.horizon, self.network.rooms
        if supply_c is None:
            supply = self._forecast_supply(forecast)
        else:
            if not np.isfinite(supply_c):
                raise ValueError(f"supply_c must be finite, got {supply_c}")
            supply = np.full(N, float(supply_c))
        w = self._forecast_inputs(forecast, supply)
        pwm = self._pwm.get(float(forecast.step_s))
        if pwm is None:
            # Kept across calls: the segment matrices of repeated duty patterns are cached.
            pwm = self._pwm[float(forecast.step_s)] = PwmSteps(self.network, forecast.step_s)
        if reference_duty is not None:
            ref = np.asarray(reference_duty, dtype=float)
            if ref.shape != (N, R):
                raise ValueError(f"reference_duty must have shape ({N}, {R}), got {ref.shape}")
            if not np.all((ref >= 0.0) & (ref <= 1.0)):
                raise ValueError("reference_duty must lie in [0, 1]")
            temps, gain = pwm.trajectory(self._x, w, ref)
            offset = temps - np.einsum("kijm,jm->ki", gain, ref)
            return AffinePrediction(offset_c=offset, gain_c=gain)
        offset, _ = pwm.trajectory(self._x, w, np.zeros((N, R)), sensitivities=False)
        gain = np.zeros((N, R, N, R))
        nodes, weights = np.polynomial.legendre.leggauss(_GL_POINTS)
        for node, weight in zip(0.5 * (nodes + 1.0), 0.5 * weights, strict=True):
            _, g = pwm.trajectory(self._x, w, np.full((N, R), node))
            gain += weight * g
        return AffinePrediction(offset_c=offset, gain_c=gain)

    def _forecast_supply(self, forecast: Forecast) -> np.ndarray:
        """Supply temperature of each forecast step by the plant's supply control, (N,) °C."""
        b = self.building
        N, dt = forecast.horizon, float(forecast.step_s)
        if forecast.mode == MODE_COOLING:
            return np.full(N, b.supply.cooling_supply_c)
        window = b.supply.heating_curve_window_h * HOUR_S
        now = float(forecast.time_s[0])
        mids = forecast.time_s + 0.5 * dt
        lows = mids - window
        # The forecast ambient is piecewise constant over the steps: its integral is linear.
        knots = now + dt * np.arange(N + 1)
        integral = np.concatenate(([0.0], np.cumsum(forecast.ambient_c * dt)))
        future = np.interp(mids, knots, integral) - np.interp(
            np.maximum(lows, now), knots, integral
        )
        past_ambient, _ = self.weather.cumulative(np.minimum(lows, now), now)
        return b.supply.heating_supply_c((future - past_ambient) / window)

    def _forecast_inputs(self, forecast: Forecast, supply_c: np.ndarray) -> np.ndarray:
        """Disturbance inputs (N, n_w) over the forecast steps; ``supply_c`` is (N,)."""
        b, net = self.building, self.network
        N, R = forecast.horizon, net.rooms
        n_sub = max(1, int(round(forecast.step_s / self.step_s)))
        offsets = (np.arange(n_sub) + 0.5) * (forecast.step_s / n_sub)
        mids = forecast.time_s[:, None] + offsets[None, :]
        internal = internal_gains_w(b, mids.reshape(-1)).reshape(N, n_sub, R).mean(axis=1)
        layout = net.layout
        start, dt = float(forecast.time_s[0]), float(forecast.step_s)
        solar, sky = self._solar.parts_over(start, dt, N)
        # The forecast knows GHI only: the true gains scaled by forecast / true GHI, which
        # is exact for a perfect forecast and follows the forecast's errors otherwise.
        _, true_ghi = self.weather.mean_over(start, dt, N)
        ratio = np.where(true_ghi > 1.0, forecast.ghi_w_m2 / np.maximum(true_ghi, 1.0), 1.0)
        w = np.empty((N, net.n_w))
        w[:, W_AMB] = forecast.ambient_c
        w[:, W_SUP] = supply_c
        w[:, W_ADJ] = b.adjacent_unit_temperature_c
        w[:, W_GND] = b.ground_temperature_c
        w[:, layout.internal : layout.internal + R] = internal
        w[:, layout.beam :] = solar * ratio[:, None] + sky
        return w


_NETWORKS: dict[int, tuple[BuildingConfig, ThermalNetwork]] = {}


def _network(building: BuildingConfig) -> ThermalNetwork:
    """The network of a building, built once per configuration object (they are immutable)."""
    hit = _NETWORKS.get(id(building))
    if hit is None or hit[0] is not building:
        if len(_NETWORKS) > 16:
            _NETWORKS.clear()
        hit = (building, ThermalNetwork(building))
        _NETWORKS[id(building)] = hit
    return hit[1]
