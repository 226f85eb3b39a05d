"""Shared checks of the plant's tests: valves held for a while, a run that sums the energy
flows, and the first law over a run."""

from __future__ import annotations

import numpy as np

from buildmpc_ros.core.plant import FLOW_NAMES, ThermalPlant


def held_valves(
    rng: np.random.Generator, steps: int, rooms: int, hold: int = 7, open_share: float = 0.5
) -> np.ndarray:
    """Random valve states, (steps, rooms) bool, each held ``hold`` steps (as PWM does: few
    combinations, so that the dense path computes few step matrices)."""
    patterns = rng.random((-(-steps // hold), rooms)) < open_share
    return np.repeat(patterns, hold, axis=0)[:steps]


def run_plant(
    plant: ThermalPlant, valves: np.ndarray
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Step ``plant`` through ``valves``; return the rooms' stored energy at the start (J),
    each flow summed over the run per room (J) and the state after every step."""
    stored0 = plant.room_stored_energy_j()
    flows = {name: np.zeros(valves.shape[1]) for name in FLOW_NAMES}
    states = []
    for row in valves:
        step = plant.step(row)
        states.append(plant.state)
        for name in FLOW_NAMES:
            flows[name] += step.energy_flows_j[name]
    return stored0, flows, np.array(states)


def assert_first_law(
    plant: ThermalPlant, stored0: np.ndarray, flows: dict[str, np.ndarray]
) -> np.ndarray:
    """Each room's stored energy changed by what flowed in, to 1e-9 of the largest
    throughput, and the walls between rooms only moved heat; return the inflow per room, J."""
    change = plant.room_stored_energy_j() - stored0
    inflow = sum(flows.values())
    throughput = sum(np.abs(f) for f in flows.values())
    assert np.all(throughput > 1e6)  # the check is not vacuous
    np.testing.assert_allclose(change, inflow, rtol=0, atol=1e-9 * throughput.max())
    assert abs(flows["walls"].sum()) < 1e-9 * np.abs(flows["walls"]).max()
    return inflow
