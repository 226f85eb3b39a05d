"""Typed, validated description of a building: constructions, rooms, surfaces, windows, supply.

The nested-dict form (:meth:`BuildingConfig.from_dict` / :meth:`BuildingConfig.to_dict`) is
what a ROS 2 parameter YAML file holds: its leaves are str, float, int, bool or lists of those;
constructions, rooms, surfaces, windows and walls are keyed by name (ROS 2 parameters cannot
hold lists of mappings), the layers of a construction are parallel lists from outside to
inside. Validation errors name the parameter path and the allowed range, e.g.
``rooms.bedroom_1.design_mass_flow_kg_s must be > 0, got -0.1``.

A building is described physically, nothing is a lumped capacity typed by hand:

- ``constructions``: layers (thickness, conductivity, density, specific heat) and the solar
  absorptance and emissivity of both faces (:mod:`buildmpc_ros.core.constructions`);
- each room's ``surfaces``: construction, area, orientation, tilt and boundary of the outer
  face (``outside`` air and sun, ``ground`` at ``ground_temperature_c``, ``adjacent_unit``
  at ``adjacent_unit_temperature_c``, ``adiabatic`` a symmetry plane);
- ``walls``: internal walls between two rooms (``room_a`` on the construction's outer face);
- ``windows``: U, SHGC and normal solar transmittance of the glazing, panes (for the angle
  dependence), frame fraction, blinds and their rule;
- infiltration, internal gains with their convective share, furniture, ceiling panels.

:mod:`buildmpc_ros.core.plant` turns it into the thermal network.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from buildmpc_ros.core.constructions import Construction, Layer
from buildmpc_ros.core.params import (
    _check,
    _fraction,
    _hour,
    _non_negative,
    _numbers,
    _positive,
    _read_fields,
    _Spec,
    _validate_fields,
)

MODE_POLICIES = ("auto", "heating", "cooling")
BOUNDARIES = ("outside", "ground", "adjacent_unit", "adiabatic")

AIR_CP_J_KGK = 1006.0
"""Specific heat of dry air, J/(kg K)."""


def air_heat_capacity_j_m3k(altitude_m: float, temperature_c: float = 20.0) -> float:
    """ρ c_p of air at the site's standard-atmosphere pressure, J/(m³ K).

    p = 101 325 (1 - 2.25577e-5 z)^5.25588 Pa (ISO 2533), ρ = p / (287.05 T).
    """
    pressure = 101325.0 * (1.0 - 2.25577e-5 * altitude_m) ** 5.25588
    return pressure / (287.05 * (temperature_c + 273.15)) * AIR_CP_J_KGK


RHO_CP_AIR_J_M3K = air_heat_capacity_j_m3k(0.0)
"""Volumetric heat capacity of room air at sea level and 20 °C, J/(m³ K)."""

_LAYER_LISTS = {
    "thickness_m": _Spec(float, 0.0, 5.0, low_open=True),
    "conductivity_w_mk": _Spec(float, 0.0, 500.0, low_open=True),
    "density_kg_m3": _Spec(float, 0.0, 20000.0),
    "specific_heat_j_kgk": _Spec(float, 0.0, 10000.0),
}
_CONSTRUCTION_SPECS = {
    "outside_absorptance": _fraction(0.6),
    "inside_absorptance": _fraction(0.6),
    "outside_emissivity": _fraction(0.9),
    "inside_emissivity": _fraction(0.9),
    "source": _Spec(str, default=""),
}


def construction_from_dict(name: str, d: Any) -> Construction:
    """A :class:`Construction` from its nested-dict form (parallel layer lists)."""
    path = f"constructions.{name}"
    nested = ("layer_names", *_LAYER_LISTS)
    values = _read_fields(path, d, _CONSTRUCTION_SPECS, nested=nested)
    values.pop("source")
    lists = {}
    for key, spec in _LAYER_LISTS.items():
        if key not in d:
            raise ValueError(f"missing parameter {path}.{key}")
        lists[key] = _numbers(f"{path}.{key}", d[key], spec)
    names = d.get("layer_names", [f"layer_{i}" for i in range(len(lists["thickness_m"]))])
    if isinstance(names, str) or not isinstance(names, list | tuple):
        raise ValueError(f"{path}.layer_names must be a list of strings, got {names!r}")
    sizes = {len(v) for v in lists.values()} | {len(names)}
    if len(sizes) != 1:
        raise ValueError(f"{path}: the layer lists must have equal lengths, got {sorted(sizes)}")
    layers = tuple(
        Layer(str(n), *(lists[key][i] for key in _LAYER_LISTS)) for i, n in enumerate(names)
    )
    return Construction(name=name, layers=layers, **values)


def construction_to_dict(c: Construction) -> dict:
    out: dict[str, Any] = {"layer_names": [layer.name for layer in c.layers]}
    for key in _LAYER_LISTS:
        out[key] = [getattr(layer, key) for layer in c.layers]
    for key in ("outside_absorptance", "inside_absorptance", "outside_emissivity"):
        out[key] = getattr(c, key)
    out["inside_emissivity"] = c.inside_emissivity
    return out


@dataclass(frozen=True)
class Surface:
    """An opaque element of a room: construction, area, orientation and outer boundary.

    Attributes
    ----------
    construction : str
        Key of the building's ``constructions``; its outer face faces ``boundary``.
    area_m2 : float
        Net area (without windows), m².
    orientation_deg : float
        Azimuth of the outward normal, degrees from north clockwise.
    tilt_deg : float
        Tilt of the outward normal from the zenith: 0 roof, 90 wall, 180 floor.
    boundary : str
        One of :data:`BOUNDARIES`.
    """

    construction: str
    area_m2: float
    orientation_deg: float = 0.0
    tilt_deg: float = 90.0
    boundary: str = "outside"
    name: str = "surface"

    SPECS = {
        "construction": _Spec(str),
        "area_m2": _positive(),
        "orientation_deg": _Spec(float, 0.0, 360.0, high_open=True, default=0.0),
        "tilt_deg": _Spec(float, 0.0, 180.0, default=90.0),
        "boundary": _Spec(str, default="outside", choices=BOUNDARIES),
    }

    def __post_init__(self) -> None:
        _validate_fields(self, f"surfaces.{self.name}", self.SPECS)

    def to_dict(self) -> dict:
        return {key: getattr(self, key) for key in self.SPECS}


@dataclass(frozen=True)
class Window:
    """A window in an outer wall or roof.

    Attributes
    ----------
    area_m2 : float
        Area including the frame, m².
    orientation_deg, tilt_deg : float
        Azimuth (from north clockwise) and tilt (from the zenith, 90 vertical) of its normal.
    u_w_m2k : float
        Thermal transmittance of the whole window with its surface resistances, W/(m² K).
    shgc : float
        Solar heat gain coefficient (g) of the glazing at normal incidence, 0..1.
    transmittance : float
        Direct solar transmittance of the glazing at normal incidence (≤ shgc): the part
        that enters as short-wave radiation; ``shgc - transmittance`` is absorbed in the panes
        and flows in from the inner pane.
    panes : int
        Number of panes, for the angle dependence
        (:func:`~buildmpc_ros.core.irradiance.glazing_iam`).
    frame_fraction : float
        Share of the area that is frame (opaque to the sun), 0..1.
    blind_factor : float
        Multiplier on the solar gains with the blind closed (1: no blind), e.g. the shading
        factor F_c of external venetian blinds, 0..1.
    blind_close_above_w_m2 : float
        The blind closes in the warm season (see ``BuildingConfig.blinds_season_above_c``)
        while the irradiance on the window exceeds this, W/m².
    """

    area_m2: float
    orientation_deg: float
    u_w_m2k: float
    shgc: float
    transmittance: float
    tilt_deg: float = 90.0
    panes: int = 2
    frame_fraction: float = 0.0
    blind_factor: float = 1.0
    blind_close_above_w_m2: float = 150.0
    name: str = "window"

    SPECS = {
        "area_m2": _non_negative(),
        "orientation_deg": _Spec(float, 0.0, 360.0, high_open=True),
        "tilt_deg": _Spec(float, 0.0, 180.0, default=90.0),
        "u_w_m2k": _Spec(float, 0.0, 10.0, low_open=True),
        "shgc": _fraction(),
        "transmittance": _fraction(),
        "panes": _Spec(int, 1, 4, default=2),
        "frame_fraction": _fraction(0.0),
        "blind_factor": _fraction(1.0),
        "blind_close_above_w_m2": _non_negative(150.0),
    }

    def __post_init__(self) -> None:
        path = f"windows.{self.name}"
        _validate_fields(self, path, self.SPECS)
        if self.transmittance > self.shgc:
            raise ValueError(
                f"{path}.transmittance ({self.transmittance}) must be <= shgc ({self.shgc})"
            )

    def to_dict(self) -> dict:
        return {key: getattr(self, key) for key in self.SPECS}


@dataclass(frozen=True)
class Room:
    """A thermal zone: air, surfaces, windows, ceiling panel, gains.

    Attributes
    ----------
    name : str
    floor_area_m2, ceiling_height_m : float
        Floor area (m²) and clear height (m); the air volume is their product.
    infiltration_ach : float
        Air changes per hour with outdoor air (infiltration and ventilation), 1/h.
    surfaces : tuple of Surface
        Opaque elements other than the internal walls of ``BuildingConfig.walls``.
    windows : tuple of Window
    furniture_capacity_j_m2k : float
        Heat capacity of furniture and contents lumped with the air, per m² of floor; the
        default 10 kJ/(m² K) is the ISO 52016-1:2017 default (Annex B).
    panel_capacity_j_k : float
        Heat capacity of the ceiling panel with its water, J/K.
    panel_room_conductance_w_k : float
        Heat transfer from the panel to the room, W/K; ``panel_air_fraction`` of it to the air
        (convection), the rest by radiation to the room surfaces.
    panel_air_fraction : float
    panel_water_ua_w_k : float
        Heat transfer between the flowing water and the panel, UA, W/K.
    design_mass_flow_kg_s : float
        Water mass flow through the panel when the valve is open, kg/s.
    occupants : int
    occupant_gain_w : float
        Sensible heat per occupant, W.
    occupied_from_h, occupied_to_h : float
        Daily occupied period in local time (building ``schedule_utc_offset_h``), hours;
        ``from > to`` wraps over midnight (a bedroom 22 to 7).
    appliance_gain_w : float
        Continuous internal gain of appliances and lighting, W.
    internal_air_fraction : float
        Convective share of the internal gains, the rest is radiated to the surfaces.
    solar_air_fraction : float
        Share of the transmitted solar gain that heats the air directly (furniture, light
        contents); the ISO 52016-1 default (Annex B) is 0.1.
    """

    name: str
    floor_area_m2: float
    infiltration_ach: float
    surfaces: tuple[Surface, ...]
    windows: tuple[Window, ...]
    panel_capacity_j_k: float
    panel_room_conductance_w_k: float
    panel_water_ua_w_k: float
    design_mass_flow_kg_s: float
    occupants: int = 0
    occupant_gain_w: float = 80.0
    occupied_from_h: float = 0.0
    occupied_to_h: float = 0.0
    appliance_gain_w: float = 0.0
    ceiling_height_m: float = 2.6
    panel_air_fraction: float = 0.3
    internal_air_fraction: float = 0.5
    solar_air_fraction: float = 0.1
    furniture_capacity_j_m2k: float = 10e3

    SPECS = {
        "floor_area_m2": _positive(),
        "ceiling_height_m": _positive(2.6),
        "infiltration_ach": _Spec(float, 0.0, 20.0),
        "furniture_capacity_j_m2k": _non_negative(10e3),
        "panel_capacity_j_k": _positive(),
        "panel_room_conductance_w_k": _non_negative(),
        "panel_air_fraction": _fraction(0.3),
        "panel_water_ua_w_k": _positive(),
        "design_mass_flow_kg_s": _Spec(float, 0.0, 10.0, low_open=True),
        "occupants": _Spec(int, 0, 100, default=0),
        "occupant_gain_w": _non_negative(80.0),
        "occupied_from_h": _hour(0.0),
        "occupied_to_h": _hour(0.0),
        "appliance_gain_w": _non_negative(0.0),
        "internal_air_fraction": _fraction(0.5),
        "solar_air_fraction": _fraction(0.1),
    }

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"room names must be non-empty strings, got {self.name!r}")
        path = f"rooms.{self.name}"
        _validate_fields(self, path, self.SPECS)
        for key, kind in (("surfaces", Surface), ("windows", Window)):
            items = tuple(getattr(self, key))
            for item in items:
                if not isinstance(item, kind):
                    raise ValueError(
                        f"{path}.{key} must hold {kind.__name__} objects, got {item!r}"
                    )
            names = [item.name for item in items]
            if len(set(names)) != len(names):
                raise ValueError(f"{path}.{key}: names must be unique, got {names}")
            # Keyed by name in the parameters, whose order a parameter server need not keep.
            object.__setattr__(self, key, tuple(sorted(items, key=lambda item: item.name)))

    @property
    def volume_m3(self) -> float:
        return self.floor_area_m2 * self.ceiling_height_m

    def infiltration_conductance_w_k(self, altitude_m: float = 0.0) -> float:
        """Heat carried by the outdoor air exchange, ρ c_p V n / 3600, W/K."""
        return air_heat_capacity_j_m3k(altitude_m) * self.volume_m3 * self.infiltration_ach / 3600.0

    @property
    def window_area_m2(self) -> float:
        return sum(w.area_m2 for w in self.windows)

    def to_dict(self) -> dict:
        out: dict[str, Any] = {key: getattr(self, key) for key in self.SPECS}
        out["surfaces"] = {s.name: s.to_dict() for s in self.surfaces}
        out["windows"] = {w.name: w.to_dict() for w in self.windows}
        return out


@dataclass(frozen=True)
class Wall:
    """An internal wall between two rooms; the construction's outer face is on ``room_a``."""

    room_a: str
    room_b: str
    construction: str
    area_m2: float
    name: str = ""

    SPECS = {
        "room_a": _Spec(str),
        "room_b": _Spec(str),
        "construction": _Spec(str),
        "area_m2": _positive(),
    }

    def __post_init__(self) -> None:
        _validate_fields(self, f"walls.{self.key}", self.SPECS)

    @property
    def key(self) -> str:
        return self.name or f"{self.room_a}_{self.room_b}"

    def to_dict(self) -> dict:
        return {key: getattr(self, key) for key in self.SPECS}


@dataclass(frozen=True)
class SupplyConfig:
    """Supply water temperature of the hydronic loop.

    Attributes
    ----------
    heating_curve_ambient_c, heating_curve_supply_c : tuple of float
        Heating curve: supply temperature (°C) at these ambient temperatures (°C, strictly
        increasing), interpolated linearly and held constant beyond the end points.
    heating_curve_window_h : float
        The curve reads the mean ambient temperature over this many past hours.
    cooling_supply_c : float
        Supply temperature in cooling mode, °C (kept above the dew point in practice).
    """

    heating_curve_ambient_c: tuple[float, ...] = (-10.0, 15.0)
    heating_curve_supply_c: tuple[float, ...] = (38.0, 28.0)
    heating_curve_window_h: float = 3.0
    cooling_supply_c: float = 16.0

    SPECS = {
        "heating_curve_window_h": _positive(3.0),
        "cooling_supply_c": _Spec(float, 5.0, 30.0, default=16.0),
    }

    def __post_init__(self) -> None:
        path = "supply"
        _validate_fields(self, path, self.SPECS)
        curves = {}
        for key in ("heating_curve_ambient_c", "heating_curve_supply_c"):
            value = getattr(self, key)
            if isinstance(value, str) or not isinstance(value, list | tuple):
                raise ValueError(f"{path}.{key} must be a list of numbers, got {value!r}")
            spec = _Spec(float, -50.0, 80.0)
            curves[key] = tuple(_check(f"{path}.{key}[{i}]", v, spec) for i, v in enumerate(value))
            object.__setattr__(self, key, curves[key])
        amb, sup = curves["heating_curve_ambient_c"], curves["heating_curve_supply_c"]
        if len(amb) < 1 or len(amb) != len(sup):
            raise ValueError(
                f"{path}.heating_curve_ambient_c and {path}.heating_curve_supply_c must be "
                f"non-empty and of equal length, got {len(amb)} and {len(sup)}"
            )
        if any(b <= a for a, b in zip(amb, amb[1:], strict=False)):
            raise ValueError(
                f"{path}.heating_curve_ambient_c must be strictly increasing, got {amb}"
            )

    def heating_supply_c(self, ambient_c):
        """Supply temperature of the heating curve at ``ambient_c`` (scalar or array), °C."""
        return np.interp(ambient_c, self.heating_curve_ambient_c, self.heating_curve_supply_c)

    def to_dict(self) -> dict:
        return {
            "heating_curve_ambient_c": list(self.heating_curve_ambient_c),
            "heating_curve_supply_c": list(self.heating_curve_supply_c),
            "heating_curve_window_h": self.heating_curve_window_h,
            "cooling_supply_c": self.cooling_supply_c,
        }

    @classmethod
    def from_dict(cls, d: Any, path: str = "supply") -> SupplyConfig:
        lists = ("heating_curve_ambient_c", "heating_curve_supply_c")
        scalars = _read_fields(path, d, cls.SPECS, nested=lists)
        curves = {key: d.get(key, getattr(cls, key)) for key in lists}
        return cls(**curves, **scalars)


@dataclass(frozen=True)
class BuildingConfig:
    """A building: site, rooms, internal walls, hydronic supply, control mode, sensors.

    Attributes
    ----------
    name : str
    latitude_deg, longitude_deg, altitude_m : float
        Site.
    rooms : tuple of Room
        In the order used by every per-room array.
    walls : tuple of Wall
    adjacent_unit_temperature_c : float
        Temperature of the neighbouring apartment, °C.
    supply : SupplyConfig
    mode_policy : str
        ``"heating"``, ``"cooling"`` or ``"auto"``: switch to cooling when the running mean of
        the ambient temperature over ``mode_running_mean_h`` exceeds ``mode_cooling_above_c``,
        back to heating when it falls below ``mode_heating_below_c`` (hysteresis in between).
    mode_heating_below_c, mode_cooling_above_c, mode_running_mean_h : float
    sensor_noise_k : float
        Standard deviation of the room temperature sensors' Gaussian noise, K.
    sensor_quantisation_k : float
        Resolution of the room temperature readings, K (0: none).
    meter_noise_fraction : float
        Relative standard deviation of the heat meter's power reading.
    raw_step_s : float
        Sampling step of the plant (sensors, valves), s.
    schedule_utc_offset_h : float
        Local time of the occupancy schedules minus UTC, hours.
    internal_gain_variation : float
        Relative standard deviation of an hourly random factor on the internal gains (0: the
        schedule exactly); drawn from ``internal_gain_seed``, independent of sensor noise.
    internal_gain_seed : int
    constructions : tuple of Construction
        Referenced by name from the surfaces and walls.
    ground_temperature_c : float
        Temperature beyond surfaces with boundary ``ground``, °C.
    ground_reflectance : float
        Albedo of the ground for the ground-reflected irradiance, 0..1.
    blinds_season_above_c : float
        Blinds (windows with ``blind_factor`` < 1) close while the running mean ambient
        temperature over ``mode_running_mean_h`` exceeds this and the irradiance on the
        window exceeds its ``blind_close_above_w_m2``, °C.
    weather_file : str
        Weather file (EPW, TMY3 or PVGIS) of the site; empty: the packaged PVGIS typical year.
    """

    name: str
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    rooms: tuple[Room, ...]
    walls: tuple[Wall, ...] = ()
    adjacent_unit_temperature_c: float = 21.0
    supply: SupplyConfig = SupplyConfig()
    mode_policy: str = "auto"
    mode_heating_below_c: float = 14.0
    mode_cooling_above_c: float = 18.0
    mode_running_mean_h: float = 48.0
    sensor_noise_k: float = 0.05
    sensor_quantisation_k: float = 0.1
    meter_noise_fraction: float = 0.02
    raw_step_s: float = 60.0
    schedule_utc_offset_h: float = 1.0
    internal_gain_variation: float = 0.0
    internal_gain_seed: int = 0
    constructions: tuple[Construction, ...] = ()
    ground_temperature_c: float = 10.0
    ground_reflectance: float = 0.2
    blinds_season_above_c: float = 18.0
    weather_file: str = ""

    SPECS = {
        "name": _Spec(str),
        "latitude_deg": _Spec(float, -90.0, 90.0),
        "longitude_deg": _Spec(float, -180.0, 180.0),
        "altitude_m": _Spec(float, -500.0, 9000.0, default=0.0),
        "adjacent_unit_temperature_c": _Spec(float, -30.0, 50.0, default=21.0),
        "mode_policy": _Spec(str, default="auto", choices=MODE_POLICIES),
        "mode_heating_below_c": _Spec(float, -30.0, 40.0, default=14.0),
        "mode_cooling_above_c": _Spec(float, -30.0, 40.0, default=18.0),
        "mode_running_mean_h": _Spec(float, 0.0, 24.0 * 30, low_open=True, default=48.0),
        "sensor_noise_k": _Spec(float, 0.0, 5.0, default=0.05),
        "sensor_quantisation_k": _Spec(float, 0.0, 5.0, default=0.1),
        "meter_noise_fraction": _Spec(float, 0.0, 1.0, default=0.02),
        "raw_step_s": _Spec(float, 0.0, 3600.0, low_open=True, default=60.0),
        "schedule_utc_offset_h": _Spec(float, -14.0, 14.0, default=1.0),
        "internal_gain_variation": _Spec(float, 0.0, 2.0, default=0.0),
        "internal_gain_seed": _Spec(int, 0, 2**63 - 1, default=0),
        "ground_temperature_c": _Spec(float, -30.0, 40.0, default=10.0),
        "ground_reflectance": _fraction(0.2),
        "blinds_season_above_c": _Spec(float, -30.0, 50.0, default=18.0),
        "weather_file": _Spec(str, default=""),
    }

    def __post_init__(self) -> None:
        _validate_fields(self, "", self.SPECS)
        object.__setattr__(self, "rooms", tuple(self.rooms))
        object.__setattr__(self, "walls", tuple(self.walls))
        constructions = tuple(self.constructions)
        if all(isinstance(c, Construction) for c in constructions):
            constructions = tuple(sorted(constructions, key=lambda c: c.name))
        object.__setattr__(self, "constructions", constructions)
        known = [c.name for c in self.constructions]
        for c in self.constructions:
            if not isinstance(c, Construction):
                raise ValueError(f"constructions must hold Construction objects, got {c!r}")
        for room in self.rooms if all(isinstance(r, Room) for r in self.rooms) else ():
            for surface in room.surfaces:
                if surface.construction not in known:
                    raise ValueError(
                        f"rooms.{room.name}.surfaces.{surface.name}.construction names unknown "
                        f"construction {surface.construction!r}; constructions are {known}"
                    )
        for wall in self.walls if all(isinstance(w, Wall) for w in self.walls) else ():
            if wall.construction not in known:
                raise ValueError(
                    f"walls.{wall.key}.construction names unknown construction "
                    f"{wall.construction!r}; constructions are {known}"
                )
        for room in self.rooms:
            if not isinstance(room, Room):
                raise ValueError(f"rooms must hold Room objects, got {room!r}")
        for wall in self.walls:
            if not isinstance(wall, Wall):
                raise ValueError(f"walls must hold Wall objects, got {wall!r}")
        if not isinstance(self.supply, SupplyConfig):
            raise ValueError(f"supply must be a SupplyConfig, got {self.supply!r}")
        names = [room.name for room in self.rooms]
        if not names:
            raise ValueError("rooms must not be empty")
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"room names must be unique, duplicated: {duplicates}")
        pairs = set()
        for wall in self.walls:
            for end in (wall.room_a, wall.room_b):
                if end not in names:
                    raise ValueError(
                        f"walls.{wall.key} names unknown room {end!r}; rooms are {names}"
                    )
            if wall.room_a == wall.room_b:
                raise ValueError(f"walls.{wall.key} joins room {wall.room_a!r} to itself")
            pair = frozenset((wall.room_a, wall.room_b))
            if pair in pairs:
                raise ValueError(f"walls.{wall.key}: a second wall between {sorted(pair)}")
            pairs.add(pair)
        if self.mode_heating_below_c > self.mode_cooling_above_c:
            raise ValueError(
                "mode_heating_below_c must be <= mode_cooling_above_c, got "
                f"{self.mode_heating_below_c} > {self.mode_cooling_above_c}"
            )

    @property
    def room_names(self) -> list[str]:
        return [room.name for room in self.rooms]

    def room(self, name: str) -> Room:
        for room in self.rooms:
            if room.name == name:
                return room
        raise ValueError(f"unknown room {name!r}; rooms are {self.room_names}")

    def neighbours(self) -> dict[str, list[str]]:
        """Rooms sharing an internal wall with each room, in room order."""
        order = self.room_names
        out: dict[str, list[str]] = {name: [] for name in order}
        for wall in self.walls:
            out[wall.room_a].append(wall.room_b)
            out[wall.room_b].append(wall.room_a)
        return {name: sorted(others, key=order.index) for name, others in out.items()}

    @property
    def design_mass_flows_kg_s(self) -> list[float]:
        return [room.design_mass_flow_kg_s for room in self.rooms]

    @classmethod
    def from_dict(cls, d: dict) -> BuildingConfig:
        """Build and validate a configuration from its nested-dict form.

        Raises
        ------
        ValueError
            Naming the parameter path and the allowed range of the first invalid value,
            an unknown or missing parameter, an empty room list, duplicate names or a wall
            naming an unknown room.
        """
        top = _read_fields("", d, cls.SPECS, nested=("rooms", "walls", "supply", "constructions"))
        constructions_d = d.get("constructions", {}) or {}
        if not isinstance(constructions_d, dict):
            raise ValueError("constructions must be a mapping of name to layers")
        constructions = tuple(
            construction_from_dict(str(name), spec) for name, spec in constructions_d.items()
        )
        rooms_d = d.get("rooms")
        if not isinstance(rooms_d, dict) or not rooms_d:
            raise ValueError("rooms must be a non-empty mapping of room name to room parameters")
        rooms = tuple(_room_from_dict(name, spec) for name, spec in rooms_d.items())
        walls_d = d.get("walls", {}) or {}
        if not isinstance(walls_d, dict):
            raise ValueError("walls must be a mapping of wall name to wall parameters")
        walls = []
        for key, spec in walls_d.items():
            values = _read_fields(f"walls.{key}", spec, Wall.SPECS)
            walls.append(Wall(name=str(key), **values))
        supply = SupplyConfig.from_dict(d.get("supply", {}) or {})
        return cls(
            rooms=rooms, walls=tuple(walls), supply=supply, constructions=constructions, **top
        )

    def construction(self, name: str) -> Construction:
        for c in self.constructions:
            if c.name == name:
                return c
        raise ValueError(f"unknown construction {name!r}")

    def to_dict(self) -> dict:
        """The nested-dict form (leaves are str, float, int, bool or lists of those)."""
        out: dict[str, Any] = {key: getattr(self, key) for key in self.SPECS}
        out["rooms"] = {room.name: room.to_dict() for room in self.rooms}
        out["walls"] = {wall.key: wall.to_dict() for wall in self.walls}
        out["supply"] = self.supply.to_dict()
        out["constructions"] = {c.name: construction_to_dict(c) for c in self.constructions}
        return out


def _room_from_dict(name: Any, d: Any) -> Room:
    if not isinstance(name, str) or not name:
        raise ValueError(f"room names must be non-empty strings, got {name!r}")
    path = f"rooms.{name}"
    values = _read_fields(path, d, Room.SPECS, nested=("surfaces", "windows"))
    parts = {}
    for key, kind in (("surfaces", Surface), ("windows", Window)):
        items = d.get(key, {}) or {}
        if not isinstance(items, dict):
            raise ValueError(f"{path}.{key} must be a mapping of name to parameters")
        parts[key] = tuple(
            kind(name=str(k), **_read_fields(f"{path}.{key}.{k}", spec, kind.SPECS))
            for k, spec in items.items()
        )
    return Room(name=name, **parts, **values)


DEFAULT_BUILDING_FILE = "umar_like_apartment.yaml"


def load_building(path) -> BuildingConfig:
    """Read a building YAML file (the ``building`` section of a params file, or the file's
    top level), with the one-line errors of :meth:`BuildingConfig.from_dict`."""
    from pathlib import Path

    import yaml

    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if isinstance(document, dict) and "building" in document:
        document = document["building"]
    try:
        return BuildingConfig.from_dict(document)
    except ValueError as exc:
        raise ValueError(f"{path.name}: {exc}") from None


def default_building() -> BuildingConfig:
    """The apartment like the paper's UMAR unit (package data ``data/buildings``).

    Two bedrooms of identical plan and a living/kitchen area with large south-east windows,
    light timber construction, radiant ceiling panels on on/off valves; the file documents
    every construction and its source.
    """
    resource = resources.files("buildmpc_ros").joinpath("data", "buildings", DEFAULT_BUILDING_FILE)
    with resources.as_file(resource) as path:
        return _cached_building(str(path))


_BUILDINGS: dict[str, BuildingConfig] = {}


def _cached_building(path: str) -> BuildingConfig:
    # The configuration is immutable: parse the packaged file once per process.
    if path not in _BUILDINGS:
        _BUILDINGS[path] = load_building(path)
    return _BUILDINGS[path]
