"""The thermal network of a building: nodes, conductances, inputs, exact discretisation.

Nodes of room r (:class:`ThermalNetwork`):

- the air node: room air (ρ c_p V at the site's pressure) and furniture;
- the ceiling panel;
- the nodes of each opaque surface and of each internal wall, placed layer by layer by
  :func:`buildmpc_ros.core.constructions.discretise`;
- massless nodes: the inner pane of each window, and a radiant "star" node. Each inner face
  exchanges long-wave radiation with the star node through ``h_ri A``; this is exactly the
  ISO 52016-1 exchange ``h_ri A_i A_j / ΣA (T_i - T_j)`` between every pair of
  surfaces. The radiative shares of the internal gains and of the panel enter the star node,
  so they spread over the surfaces by area as in ISO 52016-1.

Inner faces exchange heat by convection with the air (ISO 6946 coefficients, see
:mod:`buildmpc_ros.core.constructions`). Outer faces: ``outside`` faces convect and radiate to
the ambient air (h_ce + h_re) and receive the absorbed solar and the long-wave exchange with
the sky; ``adjacent_unit`` and ``ground`` faces are coupled to those temperatures through the
ISO 6946 surface resistance. Windows: their U (with surface resistances) joins the ambient to
the inner pane node through ``1/U - R_si``. Transmitted solar: ``solar_air_fraction`` heats
the air, the beam falls on the floor surfaces (absorbed by their inside absorptance), the
diffuse and the reflected beam spread over all inner faces in proportion to area times
absorptance (the "interior solar absorptance" weighting of EnergyPlus's full interior
distribution), a window counting with its diffuse transmittance plus absorptance: the
transmitted part leaves the room, the absorbed part and what the panes absorb of the incoming
sun enter the inner pane node.

Massless nodes are eliminated (Schur complement), leaving ``x' = A(u) x + B(u) w`` on the
nodes with capacity; the valves u only change the panel rows. It is discretised exactly with
the matrix exponential, augmented with the integrals of each heat-flow category per room, so
the stored energy Σ C T changes by exactly the integrated flows (to rounding error).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from buildmpc_ros.core.building import BuildingConfig, Room, air_heat_capacity_j_m3k
from buildmpc_ros.core.constructions import (
    H_CE_W_M2K,
    H_R0_W_M2K,
    discretise,
    inside_convection_w_m2k,
)
from buildmpc_ros.core.irradiance import diffuse_iam

WATER_CP_J_KGK = 4186.0
"""Specific heat capacity of the loop water, J/(kg K)."""

FLOW_NAMES = (
    "ambient",
    "adjacent_unit",
    "ground",
    "walls",
    "solar",
    "outer_surfaces",
    "internal",
    "hydronic",
)
"""Heat-flow categories integrated per room (``PlantStep.energy_flows_j`` keys): ambient air
through outer faces, windows and infiltration; the neighbouring unit; the ground; the other
rooms through internal walls; solar through the windows; absorbed solar minus long-wave loss
to the sky on outer faces; internal gains; the panel water."""
HYDRONIC = FLOW_NAMES.index("hydronic")

# Input vector w: boundary temperatures, then per-room and per-element heat inputs (W).
W_AMB, W_SUP, W_ADJ, W_GND = 0, 1, 2, 3
_N_FIXED = 4
GLASS_EMISSIVITY = 0.84


def panel_effectiveness(building: BuildingConfig) -> np.ndarray:
    """Effectiveness ε = 1 - exp(-UA / (ṁ c_w)) of each room's panel, shape (R,)."""
    flow_cap = np.array([r.design_mass_flow_kg_s * WATER_CP_J_KGK for r in building.rooms])
    ua = np.array([r.panel_water_ua_w_k for r in building.rooms])
    return 1.0 - np.exp(-ua / flow_cap)


def hydronic_conductance_w_k(building: BuildingConfig) -> np.ndarray:
    """ṁ c_w ε of each room with its valve open, W/K, shape (R,): Q = this x (T_sup - T_p)."""
    flow_cap = np.array([r.design_mass_flow_kg_s * WATER_CP_J_KGK for r in building.rooms])
    return flow_cap * panel_effectiveness(building)


class InputLayout:
    """Columns of the input vector w (all W except the four temperatures, °C).

    ``[T_amb, T_sup, T_adj, T_ground, Q_int (R), Q_beam (R), Q_diffuse (R), Q_glass (n_win),
    Q_outer (n_out)]``: internal gains, transmitted beam and diffuse solar per room, solar
    absorbed in each window's panes, absorbed solar plus sky exchange on each outer face.
    """

    def __init__(self, building: BuildingConfig) -> None:
        R = len(building.rooms)
        self.windows = [(i, w) for i, room in enumerate(building.rooms) for w in room.windows]
        self.outer = [
            (i, s)
            for i, room in enumerate(building.rooms)
            for s in room.surfaces
            if s.boundary == "outside"
        ]
        self.internal = _N_FIXED
        self.beam = self.internal + R
        self.diffuse = self.beam + R
        self.glass = self.diffuse + R
        self.outer_start = self.glass + len(self.windows)
        self.size = self.outer_start + len(self.outer)
        self.rooms = R

    def solar_columns(self, room: int) -> np.ndarray:
        """Columns of room ``room``'s window gains (scaled by a blinds fault)."""
        glass = [self.glass + k for k, (i, _) in enumerate(self.windows) if i == room]
        return np.array([self.beam + room, self.diffuse + room, *glass], dtype=int)


class _Builder:
    """Accumulates nodes, conductances, inputs and flow rows of the full network."""

    def __init__(self, rooms: int, inputs: int) -> None:
        self.capacity: list[float] = []
        self.owner: list[int] = []
        self.links: list[tuple[int, int, float]] = []
        self.bounds: list[tuple[int, int, float]] = []  # node, temperature column, conductance
        self.feeds: list[tuple[int, int, float]] = []  # node, input column, share
        self.flows: list[tuple[str, int, int, int, float]] = []
        self.rooms, self.inputs = rooms, inputs

    def node(self, capacity: float, room: int) -> int:
        self.capacity.append(float(capacity))
        self.owner.append(room)
        return len(self.capacity) - 1

    def link(self, i: int, j: int, g: float) -> None:
        self.links.append((i, j, float(g)))

    def bound(self, node: int, column: int, g: float, category: str) -> None:
        self.bounds.append((node, column, float(g)))
        self.flows.append((category, self.owner[node], node, column, float(g)))

    def feed(self, node: int, column: int, share: float, category: str) -> None:
        self.feeds.append((node, column, float(share)))
        self.flows.append((category, self.owner[node], -1, column, float(share)))

    def matrices(self):
        n, R = len(self.capacity), self.rooms
        G = np.zeros((n, n))
        H = np.zeros((n, self.inputs))
        for i, j, g in self.links:
            G[i, i] -= g
            G[j, j] -= g
            G[i, j] += g
            G[j, i] += g
        for node, column, g in self.bounds:
            G[node, node] -= g
            H[node, column] += g
        for node, column, share in self.feeds:
            H[node, column] += share
        Fx = np.zeros((len(FLOW_NAMES) * R, n))
        Fw = np.zeros((len(FLOW_NAMES) * R, self.inputs))
        for category, room, node, column, g in self.flows:
            row = FLOW_NAMES.index(category) * R + room
            if node >= 0:  # conductance to a boundary temperature
                Fx[row, node] -= g
            Fw[row, column] += g
        for i, j, g in self.links:
            a, b = self.owner[i], self.owner[j]
            if a != b:  # the cut through an internal wall
                row = FLOW_NAMES.index("walls") * R
                Fx[row + a, [i, j]] += [-g, g]
                Fx[row + b, [i, j]] += [g, -g]
        return np.array(self.capacity), np.array(self.owner), G, H, Fx, Fw


def _inside_films(tilt_deg: float, emissivity: float, area: float) -> tuple[float, float]:
    """Convective and radiative inside conductances of a face, W/K."""
    return inside_convection_w_m2k(tilt_deg) * area, emissivity * H_R0_W_M2K * area


class _RoomNodes:
    """Air, panel and star node of a room and the inner faces that see its solar."""

    def __init__(self, air: int, panel: int, star: int) -> None:
        self.air, self.panel, self.star = air, panel, star
        self.faces: list[tuple[int, float, float, bool]] = []  # node, area, α, is floor
        self.window_area = 0.0
        # Window panes seen from inside: node, area, diffuse transmittance and absorptance.
        self.panes: list[tuple[int, float, float, float]] = []


def _face_to_room(b: _Builder, nodes: _RoomNodes, face: int, tilt, construction, area, inner):
    emissivity = construction.inside_emissivity if inner else construction.outside_emissivity
    absorptance = construction.inside_absorptance if inner else construction.outside_absorptance
    conv, rad = _inside_films(tilt, emissivity, area)
    b.link(face, nodes.air, conv)
    b.link(face, nodes.star, rad)
    nodes.faces.append((face, area, absorptance, tilt > 135.0))


def _construction_nodes(b: _Builder, construction, area: float, owners) -> list[int]:
    capacity, conductance = discretise(construction)
    n = len(capacity)
    ids = [b.node(c * area, owners(k, n)) for k, c in enumerate(capacity)]
    for k, g in enumerate(conductance):
        b.link(ids[k], ids[k + 1], g * area)
    return ids


def _outer_face(b, layout, building, room_index, surface, face, column):
    c = building.construction(surface.construction)
    area = surface.area_m2
    if surface.boundary == "outside":
        h_re = c.outside_emissivity * H_R0_W_M2K
        b.bound(face, W_AMB, (H_CE_W_M2K + h_re) * area, "ambient")
        b.feed(face, column, 1.0, "outer_surfaces")
    elif surface.boundary in ("adjacent_unit", "ground"):
        # The neighbour's face sees the element from the other side: tilt mirrored.
        conv, rad = _inside_films(180.0 - surface.tilt_deg, c.outside_emissivity, area)
        target = W_ADJ if surface.boundary == "adjacent_unit" else W_GND
        category = "adjacent_unit" if surface.boundary == "adjacent_unit" else "ground"
        b.bound(face, target, conv + rad, category)


def _add_room(b, layout, building, index, room: Room, nodes: _RoomNodes) -> None:
    """Surfaces and windows of one room."""
    outer_cols = {id(s): layout.outer_start + k for k, (_, s) in enumerate(layout.outer)}
    for surface in room.surfaces:
        c = building.construction(surface.construction)
        ids = _construction_nodes(b, c, surface.area_m2, lambda k, n: index)
        _outer_face(b, layout, building, index, surface, ids[0], outer_cols.get(id(surface)))
        _face_to_room(b, nodes, ids[-1], surface.tilt_deg, c, surface.area_m2, inner=True)
    for k, (i, window) in enumerate(layout.windows):
        if i != index:
            continue
        pane = b.node(0.0, index)
        conv, rad = _inside_films(window.tilt_deg, GLASS_EMISSIVITY, window.area_m2)
        b.link(pane, nodes.air, conv)
        b.link(pane, nodes.star, rad)
        r_si = 1.0 / (conv / window.area_m2 + rad / window.area_m2)
        r_rest = max(1.0 / window.u_w_m2k - r_si, 1e-3)
        b.bound(pane, W_AMB, window.area_m2 / r_rest, "ambient")
        b.feed(pane, layout.glass + k, 1.0, "solar")
        nodes.window_area += window.area_m2
        # Diffuse light from the room: transmitted out, or absorbed in the panes.
        iam = diffuse_iam(window.tilt_deg, window.panes)[0] * (1.0 - window.frame_fraction)
        tau, absorbed = window.transmittance * iam, (window.shgc - window.transmittance) * iam
        nodes.panes.append((pane, window.area_m2, tau, absorbed))


def _distribute_solar(b: _Builder, layout: InputLayout, index: int, room: Room, nodes) -> None:
    """Shares of the transmitted beam and diffuse solar of a room over its nodes."""
    f_air = room.solar_air_fraction
    beam, diffuse = layout.beam + index, layout.diffuse + index
    b.feed(nodes.air, beam, f_air, "solar")
    b.feed(nodes.air, diffuse, f_air, "solar")
    floors = [(node, area, alpha) for node, area, alpha, is_floor in nodes.faces if is_floor]
    floor_area = sum(area for _, area, _ in floors)
    # The beam falls on the floor; what the floor does not absorb is reflected diffusely.
    absorbed = 0.0
    for node, area, alpha in floors:
        share = (1.0 - f_air) * alpha * area / floor_area
        b.feed(node, beam, share, "solar")
        absorbed += share
    reflected = (1.0 - f_air) - absorbed
    # Diffuse light is absorbed in proportion to area x absorptance; a window's share is its
    # area x (diffuse transmittance + absorptance): the transmitted part leaves the room.
    targets = [(node, area * alpha) for node, area, alpha, _ in nodes.faces]
    targets += [(pane, area * absorbed) for pane, area, _, absorbed in nodes.panes]
    pool = sum(w for _, w in targets) + sum(area * tau for _, area, tau, _ in nodes.panes)
    if pool > 0.0:
        for node, weight in targets:
            b.feed(node, diffuse, (1.0 - f_air) * weight / pool, "solar")
            b.feed(node, beam, reflected * weight / pool, "solar")


class ThermalNetwork:
    """The continuous-time linear model of a building and its exact discretisation.

    States ``x``: the temperatures of the nodes with capacity, °C; ``x[:R]`` are the room air
    nodes, ``x[R:2R]`` the ceiling panels. Inputs ``w`` by :class:`InputLayout`; valve
    openings ``u`` per room (0 closed, 1 open at the design flow; a fraction scales the flow
    term ``u ṁ c ε (T_sup - T_p)`` linearly).
    """

    def __init__(self, building: BuildingConfig) -> None:
        self.building = building
        R = len(building.rooms)
        self.rooms = R
        self.layout = InputLayout(building)
        self.n_w = self.layout.size
        self.n_f = len(FLOW_NAMES) * R
        b = _Builder(R, self.n_w)
        rho_cp = air_heat_capacity_j_m3k(building.altitude_m)
        room_nodes = []
        for i, room in enumerate(building.rooms):
            b.node(rho_cp * room.volume_m3 + room.furniture_capacity_j_m2k * room.floor_area_m2, i)
        for i, room in enumerate(building.rooms):
            b.node(room.panel_capacity_j_k, i)
        for i, room in enumerate(building.rooms):
            nodes = _RoomNodes(i, R + i, b.node(0.0, i))
            g_pa = room.panel_air_fraction * room.panel_room_conductance_w_k
            b.link(nodes.panel, nodes.air, g_pa)
            b.link(nodes.panel, nodes.star, room.panel_room_conductance_w_k - g_pa)
            infiltration = room.infiltration_conductance_w_k(building.altitude_m)
            b.bound(nodes.air, W_AMB, infiltration, "ambient")
            b.feed(nodes.air, self.layout.internal + i, room.internal_air_fraction, "internal")
            b.feed(
                nodes.star, self.layout.internal + i, 1.0 - room.internal_air_fraction, "internal"
            )
            room_nodes.append(nodes)
            _add_room(b, self.layout, building, i, room, nodes)
        index = {name: i for i, name in enumerate(building.room_names)}
        for wall in building.walls:
            a, c = index[wall.room_a], index[wall.room_b]
            con = building.construction(wall.construction)
            ids = _construction_nodes(
                b, con, wall.area_m2, lambda k, n, a=a, c=c: a if k < n / 2 else c
            )
            _face_to_room(b, room_nodes[a], ids[0], 90.0, con, wall.area_m2, inner=False)
            _face_to_room(b, room_nodes[c], ids[-1], 90.0, con, wall.area_m2, inner=True)
        for i, room in enumerate(building.rooms):
            _distribute_solar(b, self.layout, i, room, room_nodes[i])
            if not room_nodes[i].faces and not room_nodes[i].window_area:
                # No surface to radiate to (a bare test zone): radiant heat reaches the air.
                b.link(room_nodes[i].star, room_nodes[i].air, 1e3)
        self._reduce(*b.matrices())
        self.hydronic_w_k = hydronic_conductance_w_k(building)
        self.mass_flow_kg_s = np.array(building.design_mass_flows_kg_s)
        self.panel_index = np.arange(R, 2 * R)
        # Integrator rows are scaled to the magnitude of the state rows before the matrix
        # exponential (its scaling and squaring follows the norm), and scaled back after.
        self._flow_scale = float(np.max(self.capacity_j_k))

    def _reduce(self, capacity, owner, G, H, Fx, Fw) -> None:
        """Eliminate the massless nodes: 0 = G_aa x_a + G_ad x_d + H_a w."""
        dyn = np.flatnonzero(capacity > 0.0)
        alg = np.flatnonzero(capacity == 0.0)
        if alg.size:
            solve_x = -np.linalg.solve(G[np.ix_(alg, alg)], G[np.ix_(alg, dyn)])
            solve_w = -np.linalg.solve(G[np.ix_(alg, alg)], H[alg])
        else:
            solve_x = np.zeros((0, dyn.size))
            solve_w = np.zeros((0, H.shape[1]))
        self._G = G[np.ix_(dyn, dyn)] + G[np.ix_(dyn, alg)] @ solve_x
        self._H = H[dyn] + G[np.ix_(dyn, alg)] @ solve_w
        self._Fx = Fx[:, dyn] + Fx[:, alg] @ solve_x
        self._Fw = Fw + Fx[:, alg] @ solve_w
        self.capacity_j_k = capacity[dyn]
        self.owner = owner[dyn]
        self.n_x = dyn.size
        self._hyd_row = HYDRONIC * self.rooms

    def continuous(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(A, B, Fx, Fw)``: ``x' = A x + B w``, flows ``= Fx x + Fw w``.

        Parameters
        ----------
        u : (R,) array
            Valve openings, 0..1.
        """
        u = np.asarray(u, dtype=float)
        R = self.rooms
        k = self.hydronic_w_k * u
        G, H = self._G.copy(), self._H.copy()
        Fx, Fw = self._Fx.copy(), self._Fw.copy()
        panels = self.panel_index
        G[panels, panels] -= k
        H[panels, W_SUP] += k
        Fx[self._hyd_row + np.arange(R), panels] = -k
        Fw[self._hyd_row + np.arange(R), W_SUP] = k
        inv_c = 1.0 / self.capacity_j_k
        return inv_c[:, None] * G, inv_c[:, None] * H, Fx, Fw

    def discrete(self, u: np.ndarray, step_s: float) -> np.ndarray:
        """Exact zero-order-hold step matrix with flow integrals.

        Returns
        -------
        (n_x + n_f, n_x + n_w) array
            ``[x_next; energy_j] = M @ [x; w]``: next state (°C) and the heat (J) of each
            flow category and room over the step, rows ``n_x + c * R + i``.
        """
        A, B, Fx, Fw = self.continuous(u)
        nx, nf, nw = self.n_x, self.n_f, self.n_w
        s = self._flow_scale
        M = np.zeros((nx + nf + nw, nx + nf + nw))
        M[:nx, :nx] = A
        M[:nx, nx + nf :] = B
        M[nx : nx + nf, :nx] = Fx / s
        M[nx : nx + nf, nx + nf :] = Fw / s
        E = expm(M * step_s)
        out = np.empty((nx + nf, nx + nw))
        out[:nx, :nx] = E[:nx, :nx]
        out[:nx, nx:] = E[:nx, nx + nf :]
        out[nx:, :nx] = E[nx : nx + nf, :nx] * s
        out[nx:, nx:] = E[nx : nx + nf, nx + nf :] * s
        return out

    def state_step(self, u: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact ZOH step without the integrators: ``x_next = Phi x + Gamma w``."""
        A, B, _, _ = self.continuous(u)
        return zoh(A, B, step_s)

    def steady_state(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Node temperatures with ``u`` and ``w`` held for ever, °C."""
        A, B, _, _ = self.continuous(u)
        return np.linalg.solve(A, -B @ np.asarray(w, dtype=float))


def zoh(A: np.ndarray, B: np.ndarray, step_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(Phi, Gamma)`` by one matrix exponential."""
    nx, nw = B.shape
    M = np.zeros((nx + nw, nx + nw))
    M[:nx, :nx] = A
    M[:nx, nx:] = B
    E = expm(M * step_s)
    return E[:nx, :nx], E[:nx, nx:]


class SolarInputs:
    """The solar and sky columns of w, precomputed at each weather sample, exact step means.

    Columns ``layout.beam`` to the end of w: transmitted beam and diffuse per room, absorbed in
    the panes per window, and on each outer face the absorbed solar ``α A I`` plus the
    long-wave exchange with the sky ``A F_sky h_re (T_sky - T_amb)`` (ISO 52016-1), with
    ``T_sky`` from the weather file or 11 K below the ambient temperature (ISO 52016-1
    default) where it has none.
    """

    def __init__(self, building: BuildingConfig, layout: InputLayout, weather) -> None:
        from buildmpc_ros.core import irradiance
        from buildmpc_ros.core.weather import PeriodicSignals, typical_year_phase

        sky = _sky_cache(weather)
        albedo = building.ground_reflectance
        season = irradiance.warm_season(
            weather, building.mode_running_mean_h, building.blinds_season_above_c
        )
        # The season is known on the temperature grid; irradiance samples are near it.
        R, H = layout.rooms, weather.time_s.size
        solar = np.zeros((H, layout.size - layout.beam))
        self.window_solar = []
        for k, (room, window) in enumerate(layout.windows):
            gains = irradiance.window_solar(window, sky, albedo, season)
            self.window_solar.append(gains)
            solar[:, room] += gains.beam_w
            solar[:, R + room] += gains.diffuse_w
            solar[:, 2 * R + k] = gains.absorbed_w
        sky_part = np.zeros((H, layout.size - layout.beam))
        if weather.sky_temperature_c is None:
            sky_minus_air = np.full(H, -11.0)
        else:
            sky_minus_air = np.asarray(weather.sky_temperature_c) - np.asarray(weather.ambient_c)
        first_outer = layout.outer_start - layout.beam
        for k, (_, surface) in enumerate(layout.outer):
            c = building.construction(surface.construction)
            incident = irradiance.surface_irradiance(surface, sky, albedo)
            solar[:, first_outer + k] = c.outside_absorptance * surface.area_m2 * incident
            f_sky = 0.5 * (1.0 + np.cos(np.radians(surface.tilt_deg)))
            h_re = c.outside_emissivity * H_R0_W_M2K
            sky_part[:, first_outer + k] = surface.area_m2 * f_sky * h_re * sky_minus_air
        phase = typical_year_phase(weather.irradiance_time_s)
        order = np.argsort(phase, kind="stable")
        self._solar = PeriodicSignals(phase[order], solar[order])
        self._sky = PeriodicSignals(typical_year_phase(weather.time_s), sky_part)
        self.first_column = layout.beam

    def mean_over(self, start_s: float, step_s: float, n: int) -> np.ndarray:
        """Means of the columns over ``n`` steps from ``start_s``, (n, n_w - layout.beam)."""
        solar, sky = self.parts_over(start_s, step_s, n)
        return solar + sky

    def parts_over(self, start_s: float, step_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The solar and the sky parts of :meth:`mean_over` separately."""
        return self._solar.mean_over(start_s, step_s, n), self._sky.mean_over(start_s, step_s, n)


_SKY: dict[int, tuple] = {}


def _sky_cache(weather):
    """Sun and sky of a weather series, computed once per series (immutable)."""
    from buildmpc_ros.core import irradiance

    key = id(weather)
    hit = _SKY.get(key)
    if hit is None or hit[0] is not weather:
        if len(_SKY) > 8:
            _SKY.clear()
        hit = (weather, irradiance.sky_state(weather))
        _SKY[key] = hit
    return hit[1]


# Taylor degrees m and the largest ‖A‖₁ for which m terms meet double precision, from
# Al-Mohy and Higham (2011), Table 3.1 (the values scipy's expm_multiply uses).
_TAYLOR_THETA = {20: 1.44, 25: 2.43, 30: 3.54, 35: 4.7, 40: 6.0, 45: 7.2, 50: 8.5, 55: 9.9}


class SparseStepper:
    """Exact ZOH steps of a large network by the action of the matrix exponential.

    For buildings whose dense step matrices are too large to compute per valve combination
    (a block of apartments: thousands of nodes, 2^R combinations), the step
    ``[x_next; energy_j] = expm(M(u) Δt) [x; 0; w]`` is evaluated as a truncated Taylor series
    with scaling (Al-Mohy and Higham 2011, the algorithm of ``scipy.sparse.linalg.
    expm_multiply``) on the sparse generator, with the degree and the number of sub-steps
    fixed once from a bound on ‖M(u) Δt‖₁ over all valve states; the series stops early
    once its terms fall below double precision. The generator is sparse (a few links per
    node); the valves add four entries per open room.

    Parameters
    ----------
    network : ThermalNetwork
    step_s : float
        Step length Δt, s.
    """

    def __init__(self, network: ThermalNetwork, step_s: float) -> None:
        import scipy.sparse as sp

        self.net = network
        self.step_s = float(step_s)
        R, nx, nf, nw = network.rooms, network.n_x, network.n_f, network.n_w
        s = network._flow_scale
        # The inputs are carried as constant states scaled by input_scale: a similarity
        # transform (exact), which keeps the input columns from inflating the norm bound
        # (the supply column alone collects every open panel).
        self._input_scale = 1e-6
        A, B, Fx, Fw = network.continuous(np.zeros(R))
        n = nx + nf + nw
        top = sp.hstack([sp.csr_matrix(A), sp.csr_matrix((nx, nf)), sp.csr_matrix(B)])
        mid = sp.hstack([sp.csr_matrix(Fx / s), sp.csr_matrix((nf, nf)), sp.csr_matrix(Fw / s)])
        base = sp.vstack([top, mid, sp.csr_matrix((nw, n))]).tocsr()
        base[:, nx + nf :] *= self._input_scale
        self._base = (base * self.step_s).tocsr()
        panels = network.panel_index
        rate = network.hydronic_w_k / network.capacity_j_k[panels] * self.step_s
        rows_h = nx + HYDRONIC * R + np.arange(R)
        # Valve terms per room (continuous(u)): panel diagonal, supply input, hydronic flow.
        self._valve_rows = np.stack([panels, panels, rows_h, rows_h], axis=1)
        self._valve_cols = np.stack(
            [panels, np.full(R, nx + nf + W_SUP), panels, np.full(R, nx + nf + W_SUP)], axis=1
        )
        k = network.hydronic_w_k * self.step_s
        self._valve_values = np.stack(
            [-rate, rate * self._input_scale, -k / s, k / s * self._input_scale], axis=1
        )
        self._shape = (n, n)
        everything = self._generator(np.ones(R, dtype=bool))
        norm = float(abs(everything).sum(axis=0).max())
        self.degree, self.substeps = min(
            ((m, max(1, int(np.ceil(norm / theta)))) for m, theta in _TAYLOR_THETA.items()),
            key=lambda pair: pair[0] * pair[1],
        )

    def _generator(self, valves: np.ndarray):
        import scipy.sparse as sp

        open_rooms = np.flatnonzero(valves)
        if open_rooms.size == 0:
            return self._base
        delta = sp.csr_matrix(
            (
                self._valve_values[open_rooms].ravel(),
                (self._valve_rows[open_rooms].ravel(), self._valve_cols[open_rooms].ravel()),
            ),
            shape=self._shape,
        )
        return (self._base + delta).tocsr()

    def step(self, valves: np.ndarray, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Next state and the step's flow energies, ``(n_x + n_f,)``: °C then J (rows as
        :meth:`ThermalNetwork.discrete`)."""
        net = self.net
        nx, nf = net.n_x, net.n_f
        generator = self._generator(valves)
        z = np.concatenate([x, np.zeros(nf), np.asarray(w, dtype=float) / self._input_scale])
        scale = 1.0 / self.substeps
        tolerance = 2.0**-53
        rows = nx + nf  # the input rows stay constant: they do not enter the error test
        for _ in range(self.substeps):
            term = z
            total = z.copy()
            previous_norm = np.inf
            for j in range(1, self.degree + 1):
                term = generator @ term * (scale / j)
                total += term
                norm = np.abs(term[:rows]).max()
                # Two consecutive negligible terms: the rest of the series is below rounding.
                if norm + previous_norm <= tolerance * np.abs(total[:rows]).max():
                    break
                previous_norm = norm
            z = total
        out = z[: nx + nf]
        out[nx:] *= net._flow_scale
        return out
