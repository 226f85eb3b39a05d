"""Tests of constructions and their layer-by-layer discretisation."""

import math

import numpy as np
import pytest

from buildmpc_ros.core.constructions import (
    SLICE_TIME_CONSTANT_S,
    Construction,
    Layer,
    discretise,
    inside_convection_w_m2k,
)

CONCRETE = Layer("concrete", 0.2, 1.13, 1400.0, 1000.0)
WOOL = Layer("wool", 0.1, 0.04, 12.0, 840.0)
NO_MASS = Layer("gap", 1.0, 0.04, 0.0, 0.0)


def test_discretisation_keeps_resistance_and_capacity():
    c = Construction("wall", (Layer("siding", 0.009, 0.14, 530.0, 900.0), WOOL, CONCRETE))
    capacity, conductance = discretise(c)
    assert capacity.sum() == pytest.approx(c.capacity_j_m2k, rel=1e-12)
    assert np.sum(1.0 / conductance) == pytest.approx(c.resistance_m2k_w, rel=1e-12)
    assert capacity.size == conductance.size + 1


def test_slices_follow_the_fourier_criterion():
    diffusivity = CONCRETE.conductivity_w_mk / (CONCRETE.density_kg_m3 * 1000.0)
    n = CONCRETE.slices()
    assert n == math.ceil(0.2 / math.sqrt(diffusivity * SLICE_TIME_CONSTANT_S))
    # Each slice's own time constant Δx²/α is at most the criterion's hour.
    assert (0.2 / n) ** 2 / diffusivity <= SLICE_TIME_CONSTANT_S
    assert NO_MASS.slices() == 1


def test_no_mass_layer_has_massless_nodes():
    capacity, conductance = discretise(Construction("floor", (NO_MASS, NO_MASS)))
    assert np.all(capacity == 0.0) and conductance.size == 2


def test_u_value_with_iso_6946_resistances():
    # BESTEST LTWALL: ΣR = 1.7893 m² K/W (CASES.md); with Rsi 0.13, Rse 0.04: U = 0.512.
    ltwall = Construction(
        "LTWALL",
        (
            Layer("siding", 0.009, 0.14, 530.0, 900.0),
            Layer("quilt", 0.066, 0.04, 12.0, 840.0),
            Layer("plasterboard", 0.012, 0.16, 950.0, 840.0),
        ),
    )
    assert ltwall.resistance_m2k_w == pytest.approx(1.7893, abs=1e-4)
    assert ltwall.u_value_w_m2k() == pytest.approx(1.0 / (1.7893 + 0.17), rel=1e-4)
    assert ltwall.capacity_j_m2k / 1e3 == pytest.approx(14.5, abs=0.1)


def test_inside_convection_by_direction():
    assert inside_convection_w_m2k(0.0) == 5.0  # ceiling, heat flow up
    assert inside_convection_w_m2k(90.0) == 2.5
    assert inside_convection_w_m2k(180.0) == 0.7  # floor, heat flow down
