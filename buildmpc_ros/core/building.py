"""Typed, validated description of a building: rooms, walls, hydronic supply, sensors.

The nested-dict form (:meth:`BuildingConfig.from_dict` / :meth:`BuildingConfig.to_dict`) is
what a ROS 2 parameter YAML file holds: its leaves are str, float, int, bool or lists of those,
rooms, windows and walls are keyed by name (ROS 2 parameters cannot hold lists of mappings).
Validation errors name the parameter path and the allowed range, e.g.
``rooms.bedroom_1.design_mass_flow_kg_s must be > 0, got -0.1``.

Thermal model of a room (see :mod:`buildmpc_ros.core.plant`): an air node (air and furniture),
a thermal-mass node (walls, floor, ceiling surfaces) and the ceiling panel. The envelope
(``exterior_conductance_w_k``, infiltration, the wall to the neighbouring unit) and the
internal walls couple to the air node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

RHO_CP_AIR_J_M3K = 1.2 * 1005.0
"""Volumetric heat capacity of room air, J/(m³ K)."""

MODE_POLICIES = ("auto", "heating", "cooling")

_REQUIRED = object()


@dataclass(frozen=True)
class _Spec:
    """How one scalar parameter is read and checked."""

    kind: type  # float, int, str or bool
    low: float | None = None
    high: float | None = None
    low_open: bool = False  # True: value must be > low (else >= low)
    high_open: bool = False
    default: Any = _REQUIRED
    choices: tuple[str, ...] | None = None


def _describe(spec: _Spec) -> str:
    parts = []
    if spec.low is not None:
        parts.append(f"{'>' if spec.low_open else '>='} {spec.low:g}")
    if spec.high is not None:
        parts.append(f"{'<' if spec.high_open else '<='} {spec.high:g}")
    return " and ".join(parts)


def _check(path: str, value: Any, spec: _Spec) -> Any:
    """Convert and range-check ``value``; raise ValueError naming ``path``."""
    if spec.kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{path} must be a bool, got {value!r}")
        return value
    if spec.kind is str:
        if not isinstance(value, str):
            raise ValueError(f"{path} must be a string, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise ValueError(f"{path} must be one of {list(spec.choices)}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{path} must be a number, got {value!r}")
    if spec.kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{path} must be an integer, got {value!r}")
        value = int(value)
    else:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{path} must be finite, got {value!r}")
    too_low = spec.low is not None and (value <= spec.low if spec.low_open else value < spec.low)
    too_high = spec.high is not None and (
        value >= spec.high if spec.high_open else value > spec.high
    )
    if too_low or too_high:
        raise ValueError(f"{path} must be {_describe(spec)}, got {value!r}")
    return value


def _read_fields(path: str, data: Any, specs: dict[str, _Spec], nested: tuple[str, ...] = ()):
    """Read the scalar fields ``specs`` of mapping ``data``; ``nested`` keys are left alone."""
    if not isinstance(data, dict):
        raise ValueError(f"{path or 'building'} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - set(specs) - set(nested))
    if unknown:
        where = f"{path}." if path else ""
        raise ValueError(f"unknown parameter {where}{unknown[0]} (allowed: {sorted(specs)})")
    out = {}
    for key, spec in specs.items():
        full = f"{path}.{key}" if path else key
        if key not in data:
            if spec.default is _REQUIRED:
                raise ValueError(f"missing parameter {full}")
            out[key] = spec.default
            continue
        out[key] = _check(full, data[key], spec)
    return out


def _validate_fields(obj: Any, path: str, specs: dict[str, _Spec]) -> None:
    """Check the spec'd fields of a constructed object (direct construction, not from a dict)."""
    for key, spec in specs.items():
        value = _check(f"{path}.{key}" if path else key, getattr(obj, key), spec)
        object.__setattr__(obj, key, value)


def _positive(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, low_open=True, default=default)


def _non_negative(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, default=default)


def _fraction(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, 1.0, default=default)


def _hour(default: Any = _REQUIRED) -> _Spec:
    return _Spec(float, 0.0, 24.0, default=default)


@dataclass(frozen=True)
class Window:
    """A vertical window.

    Attributes
    ----------
    area_m2 : float
        Window area including the frame, m².
    orientation_deg : float
        Azimuth the window faces, degrees from north clockwise (0 = N, 90 = E, 180 = S).
    g_value : float
        Total solar energy transmittance of the whole window (glazing times glass fraction,
        with any fixed shading), 0..1.
    name : str
        Key of the window in its room's ``windows`` mapping.
    """

    area_m2: float
    orientation_deg: float
    g_value: float
    name: str = "window"

    SPECS = {
        "area_m2": _non_negative(),
        "orientation_deg": _Spec(float, 0.0, 360.0, high_open=True),
        "g_value": _fraction(),
    }

    def __post_init__(self) -> None:
        _validate_fields(self, f"windows.{self.name}", self.SPECS)

    def to_dict(self) -> dict:
        return {
            "area_m2": self.area_m2,
            "orientation_deg": self.orientation_deg,
            "g_value": self.g_value,
        }


@dataclass(frozen=True)
class Room:
    """A thermal zone: air node, thermal mass, ceiling panel, envelope, gains.

    Attributes
    ----------
    name : str
    floor_area_m2 : float
        Floor area, m².
    ceiling_height_m : float
        Clear height, m (room volume = floor area x height, for infiltration).
    air_capacity_j_k : float
        Heat capacity of the air node (air, furniture, light contents), J/K.
    mass_capacity_j_k : float
        Heat capacity of the thermal mass node (inner layers of walls, floor), J/K.
    air_mass_conductance_w_k : float
        Surface heat transfer between the air and the mass node, W/K.
    exterior_conductance_w_k : float
        Transmission through exterior walls and windows to ambient air, W/K.
    adjacent_unit_conductance_w_k : float
        Transmission to the neighbouring apartment, W/K.
    infiltration_ach : float
        Air changes per hour with outdoor air (infiltration and ventilation), 1/h.
    windows : tuple of Window
    panel_capacity_j_k : float
        Heat capacity of the ceiling panel with its water, J/K.
    panel_room_conductance_w_k : float
        Heat transfer from the panel to the room, W/K; ``panel_air_fraction`` of it to the air
        node (convection), the rest to the mass node (radiation onto the room surfaces).
    panel_air_fraction : float
        Convective share of the panel's heat transfer, 0..1.
    panel_water_ua_w_k : float
        Heat transfer between the flowing water and the panel, UA, W/K.
    design_mass_flow_kg_s : float
        Water mass flow through the panel when the valve is open, kg/s.
    occupants : int
        People in the room while occupied.
    occupant_gain_w : float
        Sensible heat per occupant, W.
    occupied_from_h, occupied_to_h : float
        Daily occupied period in local time (building ``schedule_utc_offset_h``), hours;
        ``from > to`` wraps over midnight (a bedroom 22 to 7).
    appliance_gain_w : float
        Continuous internal gain of appliances and lighting, W.
    internal_air_fraction : float
        Convective share of internal gains (to the air node), 0..1.
    solar_air_fraction : float
        Share of the solar gain absorbed by the air node (furniture), the rest by the mass.
    """

    name: str
    floor_area_m2: float
    air_capacity_j_k: float
    mass_capacity_j_k: float
    air_mass_conductance_w_k: float
    exterior_conductance_w_k: float
    adjacent_unit_conductance_w_k: float
    infiltration_ach: float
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
    solar_air_fraction: float = 0.3

    SPECS = {
        "floor_area_m2": _positive(),
        "ceiling_height_m": _positive(2.6),
        "air_capacity_j_k": _positive(),
        "mass_capacity_j_k": _positive(),
        "air_mass_conductance_w_k": _positive(),
        "exterior_conductance_w_k": _non_negative(),
        "adjacent_unit_conductance_w_k": _non_negative(0.0),
        "infiltration_ach": _Spec(float, 0.0, 20.0),
        "panel_capacity_j_k": _positive(),
        "panel_room_conductance_w_k": _positive(),
        "panel_air_fraction": _fraction(0.3),
        "panel_water_ua_w_k": _positive(),
        "design_mass_flow_kg_s": _Spec(float, 0.0, 10.0, low_open=True),
        "occupants": _Spec(int, 0, 100, default=0),
        "occupant_gain_w": _non_negative(80.0),
        "occupied_from_h": _hour(0.0),
        "occupied_to_h": _hour(0.0),
        "appliance_gain_w": _non_negative(0.0),
        "internal_air_fraction": _fraction(0.5),
        "solar_air_fraction": _fraction(0.3),
    }

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"room names must be non-empty strings, got {self.name!r}")
        path = f"rooms.{self.name}"
        _validate_fields(self, path, self.SPECS)
        windows = tuple(self.windows)
        for window in windows:
            if not isinstance(window, Window):
                raise ValueError(f"{path}.windows must hold Window objects, got {window!r}")
        keys = [w.name for w in windows]
        if len(set(keys)) != len(keys):
            raise ValueError(f"{path}.windows: window names must be unique, got {keys}")
        object.__setattr__(self, "windows", windows)

    @property
    def volume_m3(self) -> float:
        return self.floor_area_m2 * self.ceiling_height_m

    @property
    def infiltration_conductance_w_k(self) -> float:
        """Heat carried by the outdoor air exchange, ρ c_p V n / 3600, W/K."""
        return RHO_CP_AIR_J_M3K * self.volume_m3 * self.infiltration_ach / 3600.0

    @property
    def ambient_conductance_w_k(self) -> float:
        """Exterior transmission plus infiltration, W/K."""
        return self.exterior_conductance_w_k + self.infiltration_conductance_w_k

    @property
    def window_area_m2(self) -> float:
        return sum(w.area_m2 for w in self.windows)

    def to_dict(self) -> dict:
        out: dict[str, Any] = {key: getattr(self, key) for key in self.SPECS}
        out["windows"] = {w.name: w.to_dict() for w in self.windows}
        return out


@dataclass(frozen=True)
class Wall:
    """An internal wall between two rooms, conductance in W/K (air node to air node)."""

    room_a: str
    room_b: str
    conductance_w_k: float
    name: str = ""

    SPECS = {
        "room_a": _Spec(str),
        "room_b": _Spec(str),
        "conductance_w_k": _non_negative(),
    }

    def __post_init__(self) -> None:
        _validate_fields(self, f"walls.{self.key}", self.SPECS)

    @property
    def key(self) -> str:
        return self.name or f"{self.room_a}_{self.room_b}"

    def to_dict(self) -> dict:
        return {
            "room_a": self.room_a,
            "room_b": self.room_b,
            "conductance_w_k": self.conductance_w_k,
        }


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
    }

    def __post_init__(self) -> None:
        _validate_fields(self, "", self.SPECS)
        object.__setattr__(self, "rooms", tuple(self.rooms))
        object.__setattr__(self, "walls", tuple(self.walls))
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
        top = _read_fields("", d, cls.SPECS, nested=("rooms", "walls", "supply"))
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
        return cls(rooms=rooms, walls=tuple(walls), supply=supply, **top)

    def to_dict(self) -> dict:
        """The nested-dict form (leaves are str, float, int, bool or lists of those)."""
        out: dict[str, Any] = {key: getattr(self, key) for key in self.SPECS}
        out["rooms"] = {room.name: room.to_dict() for room in self.rooms}
        out["walls"] = {wall.key: wall.to_dict() for wall in self.walls}
        out["supply"] = self.supply.to_dict()
        return out


def _room_from_dict(name: Any, d: Any) -> Room:
    if not isinstance(name, str) or not name:
        raise ValueError(f"room names must be non-empty strings, got {name!r}")
    path = f"rooms.{name}"
    values = _read_fields(path, d, Room.SPECS, nested=("windows",))
    windows_d = d.get("windows", {}) or {}
    if not isinstance(windows_d, dict):
        raise ValueError(f"{path}.windows must be a mapping of window name to window parameters")
    windows = tuple(
        Window(name=str(key), **_read_fields(f"{path}.windows.{key}", spec, Window.SPECS))
        for key, spec in windows_d.items()
    )
    return Room(name=name, windows=windows, **values)


def default_building() -> BuildingConfig:
    """An apartment like the paper's UMAR unit: two bedrooms of identical plan and a living area.

    ``bedroom_1`` has an exterior wall and a window; ``bedroom_2`` has the same window but its
    side wall borders another apartment; ``living`` (living room and kitchen) has large
    south-east windows. Lightweight timber construction, radiant ceiling panels on on/off
    valves, a heating curve for the supply and cooling at 16 °C. The values are engineering
    estimates:

    - envelope: windows U ≈ 1.1 W/(m² K) (triple glazing, frames included), opaque walls
      U ≈ 0.2 W/(m² K) plus thermal bridges, infiltration 0.4 air changes per hour;
    - air node: air plus furniture, about four times the air's own capacity; thermal mass:
      light timber construction, 60 kJ/(m² K) of floor area (below the 80 of the "very
      light" class of ISO 13790: the suspended ceiling panels screen the slab); air-to-mass
      surface coupling ≈ 9 W/(m² K) on about 2.2 times the floor area;
    - ceiling panels on 40 % of the ceiling: 12 kJ/(m² K) (metal plus water), panel-to-room
      heat transfer 8 W/(m² K), water-to-panel 25 W/(m² K), design flows 0.05 kg/s
      (bedrooms, 6 m² of panel) and 0.13 kg/s (living, 16 m²);
    - windows: 3 m² per bedroom, 12 m² in the living area, all facing south-east (135°);
      g = 0.2 for the whole window: glazing g ≈ 0.5 on ~75 % glass, times ~0.55 for the
      curtains and blinds in their typical use over the year;
    - gains: 80 W per person, bedrooms occupied 22:00-07:00, living 18:00-22:00 (local time
      UTC+1), small continuous appliance loads (fridge and stand-by in the kitchen).
    """
    height = 2.6

    def bedroom(name: str, exterior_w_k: float, adjacent_w_k: float) -> Room:
        floor = 15.0
        panel = 0.4 * floor
        return Room(
            name=name,
            floor_area_m2=floor,
            ceiling_height_m=height,
            air_capacity_j_k=190e3,  # 4 x the air's 47 kJ/K
            mass_capacity_j_k=60e3 * floor,
            air_mass_conductance_w_k=300.0,
            exterior_conductance_w_k=exterior_w_k,
            adjacent_unit_conductance_w_k=adjacent_w_k,
            infiltration_ach=0.4,
            windows=(Window(3.0, 135.0, 0.2, "south_east"),),
            panel_capacity_j_k=12e3 * panel,
            panel_room_conductance_w_k=8.0 * panel,
            panel_air_fraction=0.3,
            panel_water_ua_w_k=25.0 * panel,
            design_mass_flow_kg_s=0.05,
            occupants=1,
            occupant_gain_w=80.0,
            occupied_from_h=22.0,
            occupied_to_h=7.0,
            appliance_gain_w=10.0,
        )

    living_floor = 40.0
    living_panel = 0.4 * living_floor
    living = Room(
        name="living",
        floor_area_m2=living_floor,
        ceiling_height_m=height,
        air_capacity_j_k=500e3,  # 4 x the air's 125 kJ/K
        mass_capacity_j_k=60e3 * living_floor,
        air_mass_conductance_w_k=800.0,
        # 12 m² of windows at 1.1, 15 m² of wall at 0.2, 2 W/K of thermal bridges
        exterior_conductance_w_k=18.2,
        adjacent_unit_conductance_w_k=0.0,
        infiltration_ach=0.4,
        windows=(Window(12.0, 135.0, 0.2, "south_east"),),
        panel_capacity_j_k=12e3 * living_panel,
        panel_room_conductance_w_k=8.0 * living_panel,
        panel_air_fraction=0.3,
        panel_water_ua_w_k=25.0 * living_panel,
        design_mass_flow_kg_s=0.13,
        occupants=2,
        occupant_gain_w=80.0,
        occupied_from_h=18.0,
        occupied_to_h=22.0,
        appliance_gain_w=60.0,
    )
    rooms = (
        # 3 m² window at 1.1, 10 m² of exterior wall at 0.2, 1 W/K of thermal bridges
        bedroom("bedroom_1", exterior_w_k=6.3, adjacent_w_k=0.0),
        # the side wall (10 m² at 0.3) borders the neighbouring unit: only the window and a
        # little wall face outdoors
        bedroom("bedroom_2", exterior_w_k=3.8, adjacent_w_k=3.0),
        living,
    )
    walls = (
        # insulated timber partitions, U ≈ 0.6 W/(m² K): 10 m² between the bedrooms,
        # 12 m² (with the door) between each bedroom and the living area
        Wall("bedroom_1", "bedroom_2", 6.0, "bedroom_1_bedroom_2"),
        Wall("bedroom_1", "living", 7.2, "bedroom_1_living"),
        Wall("bedroom_2", "living", 7.2, "bedroom_2_living"),
    )
    return BuildingConfig(
        name="umar_like_apartment",
        latitude_deg=45.0,
        longitude_deg=8.0,
        altitude_m=250.0,
        rooms=rooms,
        walls=walls,
        adjacent_unit_temperature_c=21.0,
        supply=SupplyConfig(),
        mode_policy="auto",
    )
