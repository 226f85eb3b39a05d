"""A block of apartments: one apartment repeated over floors and units, rooms coupled.

:func:`block_building` turns an apartment (:class:`~buildmpc_ros.core.building.BuildingConfig`
whose floors, ceilings and party walls border ``adjacent_unit``) into a whole building of
``floors x units`` copies:

- units stand side by side in the direction a party wall faces: the party wall of a room
  (vertical, boundary ``adjacent_unit``, azimuth θ) becomes an internal wall to the room of
  the next unit whose exterior wall faces θ + 180° with the same area (in the apartment like
  UMAR: bedroom_2's party wall to the next unit's bedroom_1, whose side wall it replaces);
  the last unit's party wall is a gable, the exterior construction of the wall it pairs with;
- floors stack: a floor (tilt 180°) above the bottom floor becomes an internal wall to the
  same room of the floor below (the floor construction, its outer face below); the bottom
  floor's floors rest on ``ground``; the top floor's ceilings become a flat roof
  (:data:`ROOF`, boundary ``outside``);
- everything else (exterior walls, windows and their orientation, panels, design mass flows,
  gains) is the apartment's, room by room.

Rooms are named ``f{floor}_u{unit}_{room}`` (1-based, floor 1 at the bottom), in the order
floor, unit, apartment room; walls ``f{floor}_u{unit}_{wall}`` within a unit,
``f{floor}_u{unit}_{room}_to_u{unit+1}`` between units and ``f{floor}_u{unit}_{room}_below``
between floors.

Internal walls exchange heat with both rooms through wall-type (vertical) surface films, so
a floor between two storeys is a little more conductive at its faces than the same element
against the ground (a known simplification of the network's internal walls).
"""

from __future__ import annotations

import dataclasses
import re

from buildmpc_ros.core.building import BuildingConfig, Room, Surface, Wall
from buildmpc_ros.core.constructions import Construction, Layer

ROOF = Construction(
    name="roof",
    # Timber flat roof, outside -> inside: wood-fibre board 60 | mineral wool 200 between
    # rafters (λ 0.040 with 15 % timber) | OSB 22 | gypsum board 15; membrane and gravel not
    # modelled. ISO 10456 design values as the apartment's elements; U 0.15 W/(m² K) with the
    # ISO 6946 upward surface resistances (R_si 0.10, R_se 0.04), below the SIA 380/1 limit 0.17.
    layers=(
        Layer("wood_fibre_board", 0.06, 0.046, 230.0, 2100.0),
        Layer("mineral_wool_and_rafters", 0.2, 0.04, 60.0, 1200.0),
        Layer("osb", 0.022, 0.13, 650.0, 1700.0),
        Layer("gypsum_board", 0.015, 0.25, 900.0, 1000.0),
    ),
    # A dark membrane outside (solar absorptance 0.7), the painted board inside.
    outside_absorptance=0.7,
    inside_absorptance=0.3,
    outside_emissivity=0.9,
    inside_emissivity=0.9,
)
"""The block's roof construction (the apartment describes none)."""

MAX_FLOORS = 50
MAX_UNITS = 50

_SHAPE = re.compile(r"^\s*(\d+)\s*[xX]\s*(\d+)\s*$")

# Orientations and areas of paired walls are compared with these tolerances (deg, m²).
_ANGLE_TOL_DEG = 1.0
_AREA_TOL_M2 = 1e-6


def parse_block_shape(text: str) -> tuple[int, int]:
    """``"FLOORSxUNITS"`` (e.g. ``"4x8"``) -> ``(floors, units)``.

    Raises
    ------
    ValueError
        One line naming the expected form and the allowed ranges.
    """
    match = _SHAPE.match(str(text))
    if match is None:
        raise ValueError(f"block must be FLOORSxUNITS, e.g. 4x8, got {text!r}")
    floors, units = int(match.group(1)), int(match.group(2))
    _check_shape(floors, units)
    return floors, units


def _check_shape(floors: int, units: int) -> None:
    if not 1 <= floors <= MAX_FLOORS:
        raise ValueError(f"block floors must be in [1, {MAX_FLOORS}], got {floors}")
    if not 1 <= units <= MAX_UNITS:
        raise ValueError(f"block units must be in [1, {MAX_UNITS}], got {units}")


def room_name(floor: int, unit: int, room: str) -> str:
    """Name of an apartment room in the block (floor and unit 1-based)."""
    return f"f{floor}_u{unit}_{room}"


def _opposite(a_deg: float, b_deg: float) -> bool:
    difference = (a_deg - b_deg - 180.0) % 360.0
    return min(difference, 360.0 - difference) <= _ANGLE_TOL_DEG


def _party_wall_pairs(apartment: BuildingConfig) -> dict[tuple[str, str], tuple[str, str]]:
    """Each party wall (room, surface) -> the (room, surface) of the next unit it replaces."""
    pairs: dict[tuple[str, str], tuple[str, str]] = {}
    taken: set[tuple[str, str]] = set()
    for room in apartment.rooms:
        for surface in room.surfaces:
            if surface.boundary != "adjacent_unit" or _horizontal(surface) is not None:
                continue
            match = None
            for other in apartment.rooms:
                for candidate in other.surfaces:
                    key = (other.name, candidate.name)
                    if (
                        key not in taken
                        and candidate.boundary == "outside"
                        and _horizontal(candidate) is None
                        and _opposite(surface.orientation_deg, candidate.orientation_deg)
                        and abs(candidate.area_m2 - surface.area_m2) <= _AREA_TOL_M2
                    ):
                        match = key
                        break
                if match is not None:
                    break
            if match is None:
                raise ValueError(
                    f"rooms.{room.name}.surfaces.{surface.name}: no exterior wall of the same "
                    f"area ({surface.area_m2:g} m²) facing the opposite way "
                    f"({(surface.orientation_deg + 180.0) % 360.0:g}°) for the next unit"
                )
            taken.add(match)
            pairs[(room.name, surface.name)] = match
    return pairs


def _horizontal(surface: Surface) -> str | None:
    """``"floor"``, ``"ceiling"`` or None (a wall) by the tilt of the outward normal."""
    if surface.tilt_deg > 135.0:
        return "floor"
    if surface.tilt_deg < 45.0:
        return "ceiling"
    return None


def block_building(apartment: BuildingConfig, floors: int, units: int) -> BuildingConfig:
    """The apartment repeated over ``floors`` x ``units``, rooms coupled (module docstring).

    Parameters
    ----------
    apartment : BuildingConfig
        One unit; its surfaces with boundary ``adjacent_unit`` are the ones coupled.
    floors, units : int
        Storeys (bottom first) and units side by side per storey.

    Returns
    -------
    BuildingConfig
        ``floors * units * len(apartment.rooms)`` rooms, same site, supply and sensors.

    Raises
    ------
    ValueError
        A shape out of range, or a party wall with no matching exterior wall to replace.
    """
    _check_shape(floors, units)
    pairs = _party_wall_pairs(apartment)
    replaced = set(pairs.values())
    by_name = {room.name: room for room in apartment.rooms}
    rooms: list[Room] = []
    walls: list[Wall] = []
    roof_used = False
    for floor in range(1, floors + 1):
        for unit in range(1, units + 1):
            for room in apartment.rooms:
                name = room_name(floor, unit, room.name)
                surfaces = []
                for surface in room.surfaces:
                    kind = _horizontal(surface)
                    if (room.name, surface.name) in replaced and unit > 1:
                        continue  # the previous unit's party wall stands here
                    if surface.boundary != "adjacent_unit":
                        surfaces.append(surface)
                    elif kind == "floor":
                        if floor == 1:
                            surfaces.append(dataclasses.replace(surface, boundary="ground"))
                        else:
                            walls.append(
                                Wall(
                                    room_a=room_name(floor - 1, unit, room.name),
                                    room_b=name,
                                    construction=surface.construction,
                                    area_m2=surface.area_m2,
                                    name=f"{name}_below",
                                )
                            )
                    elif kind == "ceiling":
                        if floor == floors:
                            roof_used = True
                            surfaces.append(
                                dataclasses.replace(
                                    surface, construction=ROOF.name, boundary="outside"
                                )
                            )
                        # else: the floor of the room above is the wall between them
                    else:
                        other_room, other_surface = pairs[(room.name, surface.name)]
                        if unit < units:
                            walls.append(
                                Wall(
                                    room_a=name,
                                    room_b=room_name(floor, unit + 1, other_room),
                                    construction=surface.construction,
                                    area_m2=surface.area_m2,
                                    name=f"{name}_to_u{unit + 1}",
                                )
                            )
                        else:
                            gable = next(
                                s for s in by_name[other_room].surfaces if s.name == other_surface
                            )
                            surfaces.append(
                                dataclasses.replace(
                                    surface, construction=gable.construction, boundary="outside"
                                )
                            )
                rooms.append(dataclasses.replace(room, name=name, surfaces=tuple(surfaces)))
            for wall in apartment.walls:
                walls.append(
                    dataclasses.replace(
                        wall,
                        room_a=room_name(floor, unit, wall.room_a),
                        room_b=room_name(floor, unit, wall.room_b),
                        name=f"f{floor}_u{unit}_{wall.key}",
                    )
                )
    constructions = list(apartment.constructions)
    if roof_used and all(c.name != ROOF.name for c in constructions):
        constructions.append(ROOF)
    return dataclasses.replace(
        apartment,
        name=f"{apartment.name}_block_{floors}x{units}",
        rooms=tuple(rooms),
        walls=tuple(walls),
        constructions=tuple(constructions),
    )
