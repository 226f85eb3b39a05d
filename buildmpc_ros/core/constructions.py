"""Constructions layer by layer and their discretisation into a thermal network.

A :class:`Construction` lists its layers from the outside (or the ``room_a`` side of an
internal wall) to the inside: thickness, conductivity, density, specific heat. A layer with zero
density is a resistance without capacity (the "no-mass" layers of EnergyPlus, an air gap).

Discretisation (:func:`discretise`): the one-dimensional finite-volume conduction model of
ESP-r and EnergyPlus's CondFD, vertex-centred. Nodes sit on both faces of each layer and
between equal slices inside it; each node gets half the capacity of each slice it borders, and
neighbouring nodes are joined by the slice conductance k/Δx. A massive layer is cut into
``ceil(t / Δx_max)`` slices with ``Δx_max = sqrt(α τ)``, α = k/(ρ c) its diffusivity and
τ = :data:`SLICE_TIME_CONSTANT_S` (one hour): each slice's own time constant Δx²/α is at most
an hour, so the daily and hourly waves the building sees are resolved (the Fourier criterion
of the explicit schemes, used here only to place the nodes: the network is integrated exactly).
Nodes without capacity (between two no-mass layers, the faces of a no-mass layer next to the
air) are eliminated algebraically by the network (:mod:`buildmpc_ros.core.plant`).

Surface coefficients (:func:`inside_convection_w_m2k` and constants below) follow
ISO 6946:2017 (Annex C) and the defaults of ISO 52016-1:2017: convective inside 2.5 W/(m² K) for
walls (horizontal heat flow), 5.0 for ceilings and roofs (heat flow upwards), 0.7 for floors
(downwards); outside convection 20 W/(m² K) (wind 4 m/s); radiative coefficients
ε h_r0 with the black-body coefficient h_r0 = 5.13 W/(m² K) (4 σ T³ at 10 °C). The long-wave
exchange of outer surfaces with the sky is the ISO 52016-1 extra flow
``F_sky h_re (T_sky - T_amb)`` per m², F_sky = (1 + cos tilt)/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from buildmpc_ros.core.units import HOUR_S

SLICE_TIME_CONSTANT_S = HOUR_S
"""Largest time constant Δx²/α of one slice of a massive layer, s."""

H_R0_W_M2K = 5.13
"""Black-body radiative surface coefficient 4 σ T³ at 10 °C (ISO 6946 Table C.1), W/(m² K)."""

H_CE_W_M2K = 20.0
"""Outside convective surface coefficient at 4 m/s wind (ISO 6946), W/(m² K)."""

H_CI_WALL_W_M2K = 2.5
H_CI_UP_W_M2K = 5.0
H_CI_DOWN_W_M2K = 0.7


def inside_convection_w_m2k(tilt_deg: float) -> float:
    """ISO 6946 / ISO 52016-1 inside convective coefficient of a surface, W/(m² K).

    ``tilt_deg`` is the tilt of the element's outward normal from the zenith (0 a roof or
    ceiling, 90 a wall, 180 a floor): ceilings transfer heat upwards, floors downwards, the
    direction of the heating season's flow.
    """
    if tilt_deg < 45.0:
        return H_CI_UP_W_M2K
    if tilt_deg > 135.0:
        return H_CI_DOWN_W_M2K
    return H_CI_WALL_W_M2K


@dataclass(frozen=True)
class Layer:
    """One homogeneous layer: thickness m, conductivity W/(m K), density kg/m³, J/(kg K)."""

    name: str
    thickness_m: float
    conductivity_w_mk: float
    density_kg_m3: float
    specific_heat_j_kgk: float

    @property
    def resistance_m2k_w(self) -> float:
        return self.thickness_m / self.conductivity_w_mk

    @property
    def capacity_j_m2k(self) -> float:
        return self.thickness_m * self.density_kg_m3 * self.specific_heat_j_kgk

    def slices(self) -> int:
        """Number of slices by the Fourier criterion (1 for a no-mass layer)."""
        if self.capacity_j_m2k == 0.0:
            return 1
        diffusivity = self.conductivity_w_mk / (self.density_kg_m3 * self.specific_heat_j_kgk)
        return max(1, math.ceil(self.thickness_m / math.sqrt(diffusivity * SLICE_TIME_CONSTANT_S)))


@dataclass(frozen=True)
class Construction:
    """Layers from outside to inside and the optical properties of the two faces.

    Attributes
    ----------
    name : str
    layers : tuple of Layer
        Outside (or ``room_a`` side) first.
    outside_absorptance, inside_absorptance : float
        Solar absorptance of the outer and inner face, 0..1.
    outside_emissivity, inside_emissivity : float
        Long-wave emissivity of the faces, 0..1.
    """

    name: str
    layers: tuple[Layer, ...]
    outside_absorptance: float = 0.6
    inside_absorptance: float = 0.6
    outside_emissivity: float = 0.9
    inside_emissivity: float = 0.9

    @property
    def resistance_m2k_w(self) -> float:
        """Σ R of the layers (surface to surface), m² K/W."""
        return sum(layer.resistance_m2k_w for layer in self.layers)

    @property
    def capacity_j_m2k(self) -> float:
        """Σ ρ c t of the layers, J/(m² K)."""
        return sum(layer.capacity_j_m2k for layer in self.layers)

    def u_value_w_m2k(self, r_si: float = 0.13, r_se: float = 0.04) -> float:
        """U with the given surface resistances (ISO 6946 walls by default), W/(m² K)."""
        return 1.0 / (r_si + self.resistance_m2k_w + r_se)


def discretise(construction: Construction) -> tuple[np.ndarray, np.ndarray]:
    """Nodes of a construction per m² of its area.

    Returns
    -------
    capacity_j_m2k : (n,) array
        Capacity of each node, outside face first, inside face last, J/(m² K) (0 for a node
        between no-mass layers).
    conductance_w_m2k : (n - 1,) array
        Conductance between consecutive nodes, W/(m² K).
    """
    capacity = [0.0]
    conductance = []
    for layer in construction.layers:
        n = layer.slices()
        slice_c = layer.capacity_j_m2k / n
        slice_g = n / layer.resistance_m2k_w
        for _ in range(n):
            capacity[-1] += 0.5 * slice_c
            capacity.append(0.5 * slice_c)
            conductance.append(slice_g)
    return np.array(capacity), np.array(conductance)
