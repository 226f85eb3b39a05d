"""Tests of the building description: validation, dict round trip, default apartment."""

import copy
import json
import math

import numpy as np
import pytest

from buildmpc_ros.core.building import (
    BuildingConfig,
    Room,
    SupplyConfig,
    Wall,
    Window,
    air_heat_capacity_j_m3k,
    default_building,
    load_building,
)

WATER_CP = 4186.0


@pytest.fixture
def config() -> dict:
    return default_building().to_dict()


def leaves(tree, path=""):
    if isinstance(tree, dict):
        for key, value in tree.items():
            assert isinstance(key, str), f"non-string key at {path}"
            yield from leaves(value, f"{path}.{key}" if path else key)
    else:
        yield path, tree


def test_dict_round_trip_and_parameter_types(config):
    building = default_building()
    assert BuildingConfig.from_dict(config) == building
    # Leaves must be what ROS 2 parameters can hold.
    for path, value in leaves(config):
        if isinstance(value, list):
            assert value, f"{path}: empty lists have no parameter type"
            assert len({type(v) for v in value}) == 1, path
            assert all(type(v) in (str, float, int, bool) for v in value), path
        else:
            assert type(value) in (str, float, int, bool), f"{path}: {type(value)}"
    # The form survives a text serialisation (as in a parameter file).
    assert BuildingConfig.from_dict(json.loads(json.dumps(config))) == building


def test_default_apartment_layout():
    b = default_building()
    assert b.room_names == ["bedroom_1", "bedroom_2", "living"]
    bed_1, bed_2, living = b.rooms
    # Identical plans and windows; bedroom_2 borders the neighbouring unit instead of outdoors.
    assert bed_1.floor_area_m2 == bed_2.floor_area_m2 == pytest.approx(15.0, abs=3)
    assert bed_1.windows == bed_2.windows
    boundaries = [{s.name: s.boundary for s in room.surfaces} for room in (bed_1, bed_2)]
    assert (
        boundaries[0]["side_wall"] == "outside" and boundaries[1]["party_wall"] == "adjacent_unit"
    )
    assert living.floor_area_m2 == pytest.approx(40.0, abs=8)
    assert living.window_area_m2 > 3 * bed_1.window_area_m2
    assert all(90.0 < w.orientation_deg < 180.0 for w in living.windows)  # south-east
    for room in b.rooms:
        assert 0.05 <= room.design_mass_flow_kg_s <= 0.15
    assert b.neighbours() == {
        "bedroom_1": ["bedroom_2", "living"],
        "bedroom_2": ["bedroom_1", "living"],
        "living": ["bedroom_1", "bedroom_2"],
    }


def test_default_constructions_meet_their_documented_u_values():
    # The apartment file states the U-values (SIA 380/1 limits: 0.17 opaque, 1.0 windows).
    b = default_building()
    u = {c.name: c.u_value_w_m2k() for c in b.constructions}
    assert u["exterior_wall"] == pytest.approx(0.15, abs=0.005) and u["exterior_wall"] <= 0.17
    assert u["party_wall"] == pytest.approx(0.31, abs=0.005)
    assert u["partition"] == pytest.approx(0.48, abs=0.005)
    assert u["floor"] == pytest.approx(0.22, abs=0.005)
    assert all(w.u_w_m2k <= 1.0 for r in b.rooms for w in r.windows)
    # Light-weight: the heat capacity of the inner layers is that of a timber building.
    for c in b.constructions:
        assert c.capacity_j_m2k < 100e3, c.name


def design_heating_power_w(room: Room, supply_c: float, room_c: float) -> float:
    """Steady panel output, valve open: water -> panel (ε-NTU) in series with panel -> room."""
    flow_cap = room.design_mass_flow_kg_s * WATER_CP
    k_water = flow_cap * (1.0 - math.exp(-room.panel_water_ua_w_k / flow_cap))
    k_room = room.panel_room_conductance_w_k
    return (supply_c - room_c) * k_water * k_room / (k_water + k_room)


def test_default_heating_exceeds_design_heat_loss():
    b = default_building()
    ambient, inside = -2.0, 21.0
    supply = float(
        np.interp(ambient, b.supply.heating_curve_ambient_c, b.supply.heating_curve_supply_c)
    )
    for room in b.rooms:
        # Transmission by element U-values (ISO 6946) plus infiltration, to the outside only.
        ua = room.infiltration_conductance_w_k(b.altitude_m)
        ua += sum(w.u_w_m2k * w.area_m2 for w in room.windows)
        for s in room.surfaces:
            if s.boundary == "outside":
                ua += b.construction(s.construction).u_value_w_m2k() * s.area_m2
        loss = ua * (inside - ambient)
        power = design_heating_power_w(room, supply, inside)
        assert power > 1.3 * loss, room.name
        # ... but is not oversized by more than an order of magnitude either
        assert power < 10.0 * loss, room.name
    # Cooling: 16 °C water against a 25 °C room gives 15-60 W per m² of floor (chilled
    # ceilings deliver 40-80 W per m² of panel).
    for room in b.rooms:
        cooling = -design_heating_power_w(room, b.supply.cooling_supply_c, 25.0)
        assert 15.0 < cooling / room.floor_area_m2 < 60.0, room.name


def test_air_heat_capacity_follows_the_altitude():
    assert air_heat_capacity_j_m3k(0.0) == pytest.approx(1.204 * 1006.0, rel=2e-3)
    # Denver, 1650 m: 83.5 kPa, about 0.99 kg/m³ at 20 °C.
    assert air_heat_capacity_j_m3k(1650.0) / 1006.0 == pytest.approx(0.99, abs=0.01)


def test_error_names_parameter_path_and_range(config):
    config["rooms"]["bedroom_1"]["design_mass_flow_kg_s"] = -0.1
    with pytest.raises(ValueError) as info:
        BuildingConfig.from_dict(config)
    assert (
        str(info.value) == "rooms.bedroom_1.design_mass_flow_kg_s must be > 0 and <= 10, got -0.1"
    )


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda c: c["rooms"]["living"].update(floor_area_m2=0.0),
            r"rooms\.living\.floor_area_m2 must be > 0",
        ),
        (
            lambda c: c["rooms"]["living"].update(panel_air_fraction=1.5),
            r"panel_air_fraction must be >= 0 and <= 1",
        ),
        (
            lambda c: c["rooms"]["living"].update(occupants=2.5),
            r"rooms\.living\.occupants must be an integer",
        ),
        (
            lambda c: c["rooms"]["living"].update(infiltration_ach=True),
            r"infiltration_ach must be a number",
        ),
        (lambda c: c["rooms"]["living"].update(infiltration_ach=float("nan")), r"must be finite"),
        (
            lambda c: c["rooms"]["living"].update(colour="red"),
            r"unknown parameter rooms\.living\.colour",
        ),
        (
            lambda c: c["rooms"]["living"].pop("panel_capacity_j_k"),
            r"missing parameter rooms\.living\.panel_capacity_j_k",
        ),
        (
            lambda c: c["rooms"]["living"]["surfaces"]["floor"].update(construction="steel"),
            r"surfaces\.floor\.construction names unknown construction 'steel'",
        ),
        (
            lambda c: c["rooms"]["living"]["surfaces"]["floor"].update(boundary="space"),
            r"boundary must be one of",
        ),
        (
            lambda c: c["constructions"]["floor"].update(thickness_m=[0.1]),
            r"constructions\.floor: the layer lists must have equal lengths",
        ),
        (
            lambda c: c["constructions"]["floor"]["conductivity_w_mk"].__setitem__(0, 0.0),
            r"constructions\.floor\.conductivity_w_mk\[0\] must be > 0",
        ),
        (
            lambda c: c["rooms"]["living"]["windows"]["south_east"].update(transmittance=0.9),
            r"transmittance .* must be <= shgc",
        ),
        (
            lambda c: c["rooms"]["living"]["windows"]["south_east"].update(orientation_deg=360.0),
            r"windows\.south_east\.orientation_deg must be >= 0 and < 360",
        ),
        (lambda c: c["rooms"]["living"]["windows"]["south_east"].update(shgc=-0.1), r"shgc"),
        (
            lambda c: c["walls"]["bedroom_1_living"].update(room_b="kitchen"),
            r"walls\.bedroom_1_living names unknown room 'kitchen'",
        ),
        (lambda c: c["walls"]["bedroom_1_living"].update(room_b="bedroom_1"), r"to itself"),
        (
            lambda c: c["walls"].update(
                again={
                    "room_a": "living",
                    "room_b": "bedroom_1",
                    "construction": "partition",
                    "area_m2": 1.0,
                }
            ),
            r"second wall",
        ),
        (lambda c: c.update(rooms={}), r"rooms must be a non-empty mapping"),
        (lambda c: c.update(mode_policy="sometimes"), r"mode_policy must be one of"),
        (lambda c: c.update(mode_heating_below_c=20.0), r"mode_heating_below_c must be <="),
        (lambda c: c.update(latitude_deg=91.0), r"latitude_deg must be >= -90 and <= 90"),
        (lambda c: c.update(raw_step_s=0), r"raw_step_s must be > 0"),
        (lambda c: c["supply"].update(heating_curve_supply_c=[30.0]), r"equal length"),
        (lambda c: c["supply"].update(heating_curve_ambient_c=[5.0, 5.0]), r"strictly increasing"),
        (
            lambda c: c["supply"].update(heating_curve_supply_c=[30.0, "hot"]),
            r"supply\.heating_curve_supply_c\[1\] must be a number",
        ),
        (
            lambda c: c["supply"].update(cooling_supply_c=2.0),
            r"supply\.cooling_supply_c must be >= 5",
        ),
    ],
)
def test_validation_errors(config, mutate, message):
    mutate(config)
    with pytest.raises(ValueError, match=message):
        BuildingConfig.from_dict(config)


def test_direct_construction_is_validated_too():
    b = default_building()
    room = b.rooms[0]
    with pytest.raises(ValueError, match="duplicated"):
        BuildingConfig(
            name="x",
            latitude_deg=45.0,
            longitude_deg=8.0,
            altitude_m=0.0,
            rooms=(room, room),
            constructions=b.constructions,
        )
    with pytest.raises(ValueError, match="rooms must not be empty"):
        BuildingConfig(name="x", latitude_deg=45.0, longitude_deg=8.0, altitude_m=0.0, rooms=())
    with pytest.raises(ValueError, match="walls.a_b names unknown room 'b'"):
        BuildingConfig(
            name="x",
            latitude_deg=45.0,
            longitude_deg=8.0,
            altitude_m=0.0,
            rooms=(room,),
            walls=(Wall("bedroom_1", "b", "partition", 1.0, "a_b"),),
            constructions=b.constructions,
        )
    with pytest.raises(ValueError, match=r"windows\.w\.shgc must be >= 0 and <= 1"):
        Window(1.0, 180.0, 1.0, 2.0, 0.5, name="w")
    with pytest.raises(ValueError, match="heating_curve_window_h must be > 0"):
        SupplyConfig(heating_curve_window_h=0.0)


def test_defaults_fill_optional_parameters(config):
    minimal = copy.deepcopy(config)
    for key in ("sensor_noise_k", "walls", "supply", "mode_policy"):
        minimal.pop(key)
    for room in minimal["rooms"].values():
        room.pop("occupants")
        room.pop("solar_air_fraction")
    b = BuildingConfig.from_dict(minimal)
    assert b.walls == () and b.supply == SupplyConfig() and b.mode_policy == "auto"
    assert all(r.occupants == 0 and r.solar_air_fraction == 0.1 for r in b.rooms)


def test_heating_curve_interpolates_and_clamps():
    s = SupplyConfig(heating_curve_ambient_c=(-10.0, 15.0), heating_curve_supply_c=(38.0, 28.0))
    np.testing.assert_allclose(
        s.heating_supply_c([-20.0, -10.0, 2.5, 15.0, 30.0]), [38, 38, 33, 28, 28]
    )


def test_infiltration_conductance():
    room = default_building().rooms[0]
    expected = 1.2 * 1005.0 * room.volume_m3 * room.infiltration_ach / 3600
    assert room.infiltration_conductance_w_k() == pytest.approx(expected, rel=6e-3)


def test_load_building_reads_a_file_and_names_it_in_errors(tmp_path):
    import yaml

    path = tmp_path / "flat.yaml"
    path.write_text(yaml.safe_dump({"building": default_building().to_dict()}))
    assert load_building(path) == default_building()
    broken = default_building().to_dict()
    broken["rooms"]["living"]["floor_area_m2"] = -1.0
    path.write_text(yaml.safe_dump(broken))
    with pytest.raises(ValueError, match=r"flat\.yaml: rooms\.living\.floor_area_m2"):
        load_building(path)
