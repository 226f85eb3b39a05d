"""Tests of the block generator: counts, couplings, boundaries, and the plant's first law."""

import dataclasses

import numpy as np
import pytest
from plant_checks import assert_first_law, held_valves, run_plant

from buildmpc_ros.core import plant as plant_module
from buildmpc_ros.core.block import ROOF, block_building, parse_block_shape, room_name
from buildmpc_ros.core.building import BuildingConfig, default_building
from buildmpc_ros.core.network import ThermalNetwork
from buildmpc_ros.core.plant import FLOW_NAMES, SPARSE_STEPPING_ABOVE_ROOMS, ThermalPlant
from buildmpc_ros.core.weather import default_weather

START = float(np.datetime64("2025-01-10T00:00", "s").astype(np.int64))


@pytest.fixture(scope="module")
def apartment() -> BuildingConfig:
    return default_building()


@pytest.fixture(scope="module")
def block(apartment) -> BuildingConfig:
    return block_building(apartment, 2, 2)


@pytest.fixture(scope="module")
def network(block) -> ThermalNetwork:
    return ThermalNetwork(block)


@pytest.fixture(scope="module")
def weather():
    return default_weather()


def surfaces_of(building: BuildingConfig, name: str) -> dict:
    return {s.name: s for s in building.room(name).surfaces}


def test_counts_and_names(apartment, block):
    per_unit = len(apartment.rooms)
    assert len(block.rooms) == 2 * 2 * per_unit
    assert block.room_names[:3] == ["f1_u1_bedroom_1", "f1_u1_bedroom_2", "f1_u1_living"]
    assert block.room_names[-1] == room_name(2, 2, "living") == "f2_u2_living"
    # Per unit its internal walls; per storey one party wall; per room above floor 1 a floor.
    expected_walls = 4 * len(apartment.walls) + 2 * 1 + 2 * per_unit
    assert len(block.walls) == expected_walls
    big = block_building(apartment, 4, 8)
    assert len(big.rooms) == 96
    assert len(big.walls) == 32 * len(apartment.walls) + 4 * 7 + 3 * 8 * per_unit


def test_no_neighbouring_unit_boundary_is_left(block):
    for room in block.rooms:
        assert all(s.boundary != "adjacent_unit" for s in room.surfaces), room.name


def test_ground_roof_and_gables(block):
    for unit in (1, 2):
        for room in ("bedroom_1", "bedroom_2", "living"):
            bottom = surfaces_of(block, room_name(1, unit, room))
            top = surfaces_of(block, room_name(2, unit, room))
            assert bottom["floor"].boundary == "ground" and "ceiling" not in bottom
            assert top["ceiling"].construction == ROOF.name
            assert top["ceiling"].boundary == "outside" and "floor" not in top
    # The first unit keeps its exterior side wall, the next unit's stands against u1's party
    # wall; the last unit's party wall is an exterior gable.
    assert "side_wall" in surfaces_of(block, "f1_u1_bedroom_1")
    assert "side_wall" not in surfaces_of(block, "f1_u2_bedroom_1")
    assert "party_wall" not in surfaces_of(block, "f1_u1_bedroom_2")
    gable = surfaces_of(block, "f1_u2_bedroom_2")["party_wall"]
    assert gable.boundary == "outside" and gable.construction == "exterior_wall"
    # Windows and design flows as the apartment's.
    one = block.room("f2_u1_living")
    assert one.windows == default_building().room("living").windows
    assert block.design_mass_flows_kg_s == 4 * default_building().design_mass_flows_kg_s


def test_neighbours_beside_above_and_below(block):
    neighbours = block.neighbours()
    assert neighbours["f1_u1_bedroom_2"] == [
        "f1_u1_bedroom_1",
        "f1_u1_living",
        "f1_u2_bedroom_1",
        "f2_u1_bedroom_2",
    ]
    assert "f1_u2_living" in neighbours["f2_u2_living"]
    for name, others in neighbours.items():
        for other in others:
            assert name in neighbours[other]


def test_network_couplings_are_symmetric(block, network):
    net = network
    A, _, _, _ = net.continuous(np.zeros(len(block.rooms)))
    conductance = net.capacity_j_k[:, None] * A  # C A = G, symmetric for a passive network
    np.testing.assert_allclose(conductance, conductance.T, atol=1e-9 * np.abs(conductance).max())


def test_uniform_boundaries_give_a_uniform_block(block, network):
    # With every boundary at one temperature the whole block settles at it: no stray link
    # to a boundary the block does not have.
    net = network
    w = np.zeros(net.n_w)
    w[:4] = 20.0  # ambient, supply, neighbouring unit, ground
    x = net.steady_state(np.zeros(len(block.rooms)), w)
    np.testing.assert_allclose(x, 20.0, atol=1e-9)


@pytest.mark.parametrize("sparse", [False, True])
def test_first_law_of_a_small_block(block, weather, monkeypatch, sparse):
    monkeypatch.setattr(plant_module, "SPARSE_STEPPING_ABOVE_ROOMS", 0 if sparse else 1000)
    plant = ThermalPlant(block, weather, START, seed=1)
    assert (plant._sparse is not None) == sparse
    rng = np.random.default_rng(2)
    # Few combinations on the dense path: one matrix exponential each.
    valves = held_valves(rng, 720, len(block.rooms), hold=30 if sparse else 180, open_share=0.4)
    stored0, flows, _ = run_plant(plant, valves)
    # The floors and party walls only move heat between the block's rooms.
    assert_first_law(plant, stored0, flows)
    assert np.all(flows["adjacent_unit"] == 0.0)
    ground = [i for i, n in enumerate(block.room_names) if n.startswith("f1_")]
    assert np.all(flows["ground"][ground] != 0.0)
    assert np.all(np.delete(flows["ground"], ground) == 0.0)


def test_a_block_steps_sparse():
    assert len(block_building(default_building(), 2, 2).rooms) > SPARSE_STEPPING_ABOVE_ROOMS


def test_sparse_steps_equal_the_dense_steps(block, weather, monkeypatch):
    rng = np.random.default_rng(4)
    valves = held_valves(rng, 90, len(block.rooms), hold=30, open_share=0.4)
    monkeypatch.setattr(plant_module, "SPARSE_STEPPING_ABOVE_ROOMS", 1000)
    dense = run_plant(ThermalPlant(block, weather, START), valves)
    monkeypatch.setattr(plant_module, "SPARSE_STEPPING_ABOVE_ROOMS", 0)
    sparse = run_plant(ThermalPlant(block, weather, START), valves)
    np.testing.assert_allclose(sparse[2], dense[2], rtol=0, atol=1e-9)
    for name in FLOW_NAMES:
        scale = max(1.0, np.abs(dense[1][name]).max())
        np.testing.assert_allclose(sparse[1][name], dense[1][name], rtol=0, atol=1e-9 * scale)


def test_one_unit_is_the_apartment_on_the_ground_under_a_roof(apartment):
    one = block_building(apartment, 1, 1)
    assert [r.name for r in one.rooms] == [f"f1_u1_{r.name}" for r in apartment.rooms]
    assert {w.key for w in one.walls} == {f"f1_u1_{w.key}" for w in apartment.walls}
    assert ROOF.name in [c.name for c in one.constructions]
    assert 0.14 < ROOF.u_value_w_m2k(r_si=0.10, r_se=0.04) < 0.17


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("4y8", "FLOORSxUNITS"),
        ("4x", "FLOORSxUNITS"),
        ("0x8", "floors must be in"),
        ("4x0", "units must be in"),
        ("4x51", "units must be in"),
    ],
)
def test_bad_shapes(text, message):
    with pytest.raises(ValueError, match=message):
        parse_block_shape(text)
    assert parse_block_shape(" 4X8 ") == (4, 8)


def test_a_party_wall_without_a_partner_is_refused(apartment):
    bedroom_1 = apartment.room("bedroom_1")
    surfaces = tuple(s for s in bedroom_1.surfaces if s.name != "side_wall")
    rooms = tuple(
        dataclasses.replace(r, surfaces=surfaces) if r.name == "bedroom_1" else r
        for r in apartment.rooms
    )
    broken = dataclasses.replace(apartment, rooms=rooms)
    with pytest.raises(ValueError, match="party_wall: no exterior wall"):
        block_building(broken, 2, 2)
