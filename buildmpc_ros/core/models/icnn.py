"""Input convex neural networks (PICNN, FICNN; Amos et al. 2017), PyTorch on the CPU.

One network per room predicts the temperature change of one step; it is applied recursively
over the horizon. The one-step map of room i is

    y_{k+1} = y_k + c_a (a_k - y_k) + c_n (n̄ - y_k) + μ_Δ + σ_Δ h(x̃_k, ṽ_k),

a linear heat exchange with the ambient temperature ``a_k`` and the measured neighbour
temperature ``n̄`` (learnt couplings ``c_a, c_n > 0`` with ``c_a + c_n < 1``, parametrised by
a softmax; ``c_n = 0`` without neighbours) plus a network ``h`` that is **convex and
non-decreasing** in its convex inputs ``x``. The linear part carries the heat loss, which
falls with the room temperature: ``h`` cannot fall in ``y`` (it is non-decreasing), and the
loss must act on the *predicted* temperature for multi-step predictions to relax correctly.

- convex inputs ``x``: the room temperature ``y_k..y_{k-L+1}`` and the *signed* actuator
  input ``u_k..u_{k-L+1}`` (heating positive, cooling negative, as in the data, so the
  temperature is non-decreasing in it; see
  :class:`~buildmpc_ros.core.models.features.ActuatorEncoder`);
- other inputs ``v`` of step k: ambient minus room temperature ``a_k - ȳ``, vertical and global
  irradiance (kW/m²), neighbour minus room temperature ``n̄ - ȳ`` (rooms with neighbours) and
  the local solar time of day (sin/cos). ``ȳ`` and ``n̄`` are the room and neighbour
  temperatures *measured now* (at the start of the prediction, or of the training rollout),
  held over the horizon, so ``v`` never depends on the decisions (as the paper's ``T̄``).

PICNN: ``v`` enters non-convexly through unconstrained sub-networks that gate the convex path
(Amos et al.); the gates pass through softplus, so they are positive and keep ``h``
non-decreasing in ``x``. FICNN: ``v`` is appended to the convex inputs (all inputs convex and
non-decreasing).

Why the map is convex in the duty over the whole horizon: ``h`` has non-negative weights on
the z-path and on the convex inputs (projected after every optimiser step), convex
non-decreasing activations (softplus or ReLU) and positive input/output scalings (an
increasing affine map keeps convexity and monotonicity; a negative scaling would not). The
coefficient ``1 - c_a - c_n`` of ``y_k`` in the linear part is positive. So ``y_{k+1}`` is
convex and non-decreasing in ``(y_k.., u_k..)``, and by composition the recursive prediction
is convex in the planned inputs, and non-decreasing in them (heating) or non-increasing
(cooling, where the input is ``-duty`` times a positive gain). The rooms are predicted
independently (the neighbour temperature is held at its measured value).

**Note (the paper):** the MPC problem is convex only without *lower* bounds on the predicted
temperatures (``y >= y_min`` with ``y`` convex in the duty is not a convex constraint);
upper bounds ``y <= y_max`` are convex constraints.

Training: Adam on the mean squared error of a multi-step rollout (``rollout_steps``, default 2
= one hour at Δt = 30 min), early stopping on a validation fold (every fifth day), inputs and
target standardised, reproducible with ``seed`` (own random generator, one thread,
deterministic algorithms, float64).

The network itself is :class:`~buildmpc_ros.core.models.icnn_net.ConvexNet`.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import torch
from torch import nn

from buildmpc_ros.core.models.base import (
    DynamicsModel,
    FitReport,
    require_array,
    require_int,
)
from buildmpc_ros.core.models.features import (
    Timeline,
    data_timelines,
    time_of_day_features,
    window_starts,
)
from buildmpc_ros.core.models.icnn_net import ACTIVATIONS, DTYPE, KINDS, MAX_WIDTH, ConvexNet
from buildmpc_ros.core.models.icnn_plan import IcnnPlanModel
from buildmpc_ros.core.types import Dataset, Forecast

MAX_LAGS = 48


class IcnnModel(DynamicsModel):
    """PICNN or FICNN dynamics model, one network per room (see the module doc).

    Parameters
    ----------
    room_names : list of str
    step_s : float
    kind : {"picnn", "ficnn"}
    lags : int
        Temperature and input lags L of the convex inputs (>= 1).
    hidden : tuple of int
        Hidden layer widths; the default (12, 12) gives a PICNN of about 1200 parameters per
        room, close to the paper's "approximately 1000 degrees of freedom".
    activation : {"softplus", "relu"}
        Convex non-decreasing activation; softplus keeps the prediction smooth for
        gradient-based MPC solvers.
    rollout_steps : int
        Steps of the training rollout loss (1: one-step loss).
    epochs, patience : int
        Maximum epochs and early-stopping patience (epochs without validation improvement).
    learning_rate, batch_size, weight_decay
        Adam settings.
    seed : int
    actuator : {"energy", "valve", "valve_supply"}
    """

    is_affine = False

    def __init__(
        self,
        room_names: list[str],
        step_s: float,
        *,
        kind: str = "picnn",
        lags: int = 2,
        hidden: tuple[int, ...] | list[int] = (12, 12),
        activation: str = "softplus",
        rollout_steps: int = 2,
        epochs: int = 300,
        patience: int = 30,
        learning_rate: float = 3e-3,
        batch_size: int = 256,
        weight_decay: float = 0.0,
        seed: int = 0,
        actuator: str = "energy",
    ) -> None:
        super().__init__(room_names, step_s, actuator)
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
        for name, value, low, high in (
            ("lags", lags, 1, MAX_LAGS),
            ("rollout_steps", rollout_steps, 1, 1000),
            ("epochs", epochs, 1, 10**7),
            ("patience", patience, 1, 10**7),
            ("batch_size", batch_size, 1, 10**8),
        ):
            if isinstance(value, bool) or int(value) != value or not low <= value <= high:
                raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value}")
        hidden = tuple(int(w) for w in hidden)
        if not hidden or any(not 1 <= w <= MAX_WIDTH for w in hidden) or len(hidden) > 16:
            raise ValueError(f"hidden must be 1..16 widths in [1, {MAX_WIDTH}], got {hidden}")
        if not (math.isfinite(learning_rate) and learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
        if not (math.isfinite(weight_decay) and weight_decay >= 0):
            raise ValueError(f"weight_decay must be >= 0, got {weight_decay}")
        self.kind = kind
        self.family = kind
        self.lags = int(lags)
        self.hidden = hidden
        self.activation = activation
        self.rollout_steps = int(rollout_steps)
        self.epochs = int(epochs)
        self.patience = int(patience)
        self.learning_rate = float(learning_rate)
        self.batch_size = int(batch_size)
        self.weight_decay = float(weight_decay)
        self.seed = int(seed)
        self.nets: list[ConvexNet] = []
        # Softmax logits of (c_a, c_n, 1 - c_a - c_n) per room.
        self.coupling_logits: list[torch.Tensor] = []
        self.has_neighbour: list[bool] = []
        self.scales: list[dict[str, torch.Tensor]] = []

    @property
    def lags_required(self) -> int:
        return self.lags

    def convex_feature_names(self) -> list[str]:
        names = [f"temperature_c_lag{lag}" for lag in range(self.lags)]
        return names + [f"{self.encoder.unit}_lag{lag}" for lag in range(self.lags)]

    def other_feature_names(self, has_neighbour: bool) -> list[str]:
        names = ["ambient_minus_room_c", "ivert_kw_m2", "ghi_kw_m2"]
        if has_neighbour:
            names.append("neighbour_minus_room_c")
        return names + ["tod_sin", "tod_cos"]

    # ------------------------------------------------------------------ features
    def _other_inputs(self, timeline: Timeline, room: int) -> np.ndarray:
        """(B, N, n_other) inputs v of every horizon step (no dependence on decisions)."""
        p, n = timeline.past, timeline.horizon
        steps = slice(p, p + n)
        y_now = timeline.temperature_c[:, -1, room][:, None]
        columns = [
            timeline.ambient_c[:, steps] - y_now,
            timeline.i_vert_w_m2[:, steps] * 1e-3,
            timeline.ghi_w_m2[:, steps] * 1e-3,
        ]
        if timeline.has_neighbours[room]:
            nb_now = timeline.neighbour_temperature_c[:, -1, room][:, None]
            columns.append(np.broadcast_to(nb_now - y_now, (timeline.windows, n)))
        tod = time_of_day_features(timeline.mid_s[:, steps], timeline.site.longitude_deg)
        columns += [tod[..., 0], tod[..., 1]]
        return np.stack(columns, axis=-1)

    def _physics_inputs(self, timeline: Timeline, room: int) -> np.ndarray:
        """(B, N, 2): ambient temperature of each horizon step and the measured neighbour
        temperature now (0 without neighbours), °C."""
        p, n = timeline.past, timeline.horizon
        neighbour = timeline.neighbour_temperature_c[:, -1, room][:, None]
        neighbour = np.broadcast_to(neighbour, (timeline.windows, n))
        return np.stack([timeline.ambient_c[:, p : p + n], neighbour], axis=-1)

    def couplings(self, room: int) -> torch.Tensor:
        """(c_a, c_n) of room index ``room``."""
        logits = self.coupling_logits[room]
        if self.has_neighbour[room]:
            return torch.softmax(logits, dim=0)[:2]
        share = torch.softmax(logits[[0, 2]], dim=0)[0]
        return torch.stack([share, torch.zeros((), dtype=DTYPE)])

    def _rollout(
        self,
        room: int,
        temps: torch.Tensor,
        past_u: torch.Tensor,
        future_u: torch.Tensor,
        other: torch.Tensor,
        physics: torch.Tensor,
    ) -> torch.Tensor:
        """Recursive prediction of one room.

        temps (B, L) instants -(L-1)..0; past_u (B, L-1) steps -(L-1)..-1; future_u (B, N);
        other (B, N, n_other); physics (B, N, 2). Returns (B, N) temperatures at the end of
        each step.
        """
        lags = self.lags
        ys = [temps[:, j] for j in range(lags)]
        us = [past_u[:, j] for j in range(lags - 1)]
        out = []
        for step in range(future_u.shape[1]):
            us.append(future_u[:, step])
            x = torch.stack(ys[-1 : -lags - 1 : -1] + us[-1 : -lags - 1 : -1], dim=1)
            y_next = self.one_step_torch(room, x, other[:, step], physics[:, step])
            ys.append(y_next)
            out.append(y_next)
        return torch.stack(out, dim=1)

    def one_step_torch(
        self, room: int, x: torch.Tensor, v: torch.Tensor, physics: torch.Tensor
    ) -> torch.Tensor:
        """One step of room index ``room``.

        Parameters
        ----------
        x : (B, 2L) tensor
            Convex inputs in physical units: temperatures y_k..y_{k-L+1} (°C), then actuator
            inputs u_k..u_{k-L+1} (model units).
        v : (B, n_other) tensor
            Other inputs (see :meth:`other_feature_names`).
        physics : (B, 2) tensor
            Ambient temperature of the step and measured neighbour temperature, °C.

        Returns
        -------
        (B,) tensor: y_{k+1}, °C.
        """
        s = self.scales[room]
        xs = (x - s["x_mean"]) / s["x_scale"]
        vs = (v - s["v_mean"]) / s["v_scale"]
        net = self.nets[room]
        h = net(torch.cat([xs, vs], dim=1)) if self.kind == "ficnn" else net(xs, vs)
        c = self.couplings(room)
        y = x[:, 0]
        exchange = c[0] * (physics[:, 0] - y) + c[1] * (physics[:, 1] - y)
        return y + exchange + s["d_mean"] + s["d_scale"] * h

    def _room_tensors(self, timeline: Timeline, room: int) -> tuple[torch.Tensor, ...]:
        temps = torch.as_tensor(timeline.temperature_c[:, :, room], dtype=DTYPE)
        past_u = torch.as_tensor(timeline.past_input[:, :, room], dtype=DTYPE)
        other = torch.as_tensor(self._other_inputs(timeline, room), dtype=DTYPE)
        physics = torch.as_tensor(self._physics_inputs(timeline, room), dtype=DTYPE)
        return temps, past_u, other, physics

    def predict_timeline_torch(self, timeline: Timeline, duty: torch.Tensor) -> torch.Tensor:
        """Differentiable prediction for one window (``timeline`` from :meth:`timeline`).

        Build the timeline once per control step and call this many times (the solar features
        are then computed once).

        Parameters
        ----------
        timeline : Timeline with one window
        duty : (N, R) tensor of planned duty cycles

        Returns
        -------
        (N, R) tensor of temperatures at the end of each step, °C.
        """
        if timeline.windows != 1:
            raise ValueError("predict_timeline_torch takes a one-window timeline")
        n = timeline.horizon
        duty = torch.as_tensor(duty, dtype=DTYPE)
        if tuple(duty.shape) != (n, self.rooms):
            raise ValueError(f"duty must have shape ({n}, {self.rooms}), got {tuple(duty.shape)}")
        gain = torch.as_tensor(timeline.future_gain[0], dtype=DTYPE)
        columns = []
        for i in range(self.rooms):
            temps, past_u, other, physics = self._room_tensors(timeline, i)
            future_u = (gain[i] * duty[:, i])[None]
            columns.append(self._rollout(i, temps, past_u, future_u, other, physics)[0])
        return torch.stack(columns, dim=1)

    def plan_model(self, timeline: Timeline) -> IcnnPlanModel:
        """The prediction of one window as a function of the duty plan, for MPC solvers.

        The returned object is callable like :meth:`predict_timeline_torch` (torch tensors)
        and also evaluates the prediction and its exact Jacobian in NumPy, many times faster
        (see :mod:`buildmpc_ros.core.models.icnn_plan`).
        """
        self.check_fitted()
        return IcnnPlanModel(self, timeline)

    def predict_torch(
        self, history: Dataset, forecast: Forecast, duty: torch.Tensor
    ) -> torch.Tensor:
        """Differentiable open-loop prediction, (N, R) tensor, for duty (N, R) tensor."""
        return self.predict_timeline_torch(self.timeline(history, forecast), duty)

    def _predict_timeline(self, timeline: Timeline, inputs: np.ndarray) -> np.ndarray:
        out = np.zeros((timeline.windows, timeline.horizon, self.rooms))
        with torch.no_grad():
            for i in range(self.rooms):
                temps, past_u, other, physics = self._room_tensors(timeline, i)
                future_u = torch.as_tensor(inputs[:, :, i], dtype=DTYPE)
                out[:, :, i] = self._rollout(i, temps, past_u, future_u, other, physics).numpy()
        return out

    # ------------------------------------------------------------------ fit
    def fit(self, data: Dataset) -> FitReport:
        """Train one network per room (see the module doc).

        Raises ``ValueError`` when a room has fewer than 20 valid rollout windows.
        """
        start = time.perf_counter()
        self._adopt_data(data)
        p_open = self.encoder.fit(data)
        steps = self.rollout_steps
        starts = window_starts(data, self.past_steps, steps)
        timeline = data_timelines(
            data, starts, self.past_steps, steps, self.encoder, self.site, self.neighbours
        )
        previous_threads = torch.get_num_threads()
        previous_deterministic = torch.are_deterministic_algorithms_enabled()
        torch.set_num_threads(1)
        torch.use_deterministic_algorithms(True)
        self.nets, self.coupling_logits, self.scales = [], [], []
        self.has_neighbour = [bool(h) for h in timeline.has_neighbours]
        rows_used, rmse, epochs_run = {}, {}, {}
        try:
            for i, room in enumerate(self.room_names):
                result = self._fit_room(timeline, i, room)
                rows_used[room], rmse[room], epochs_run[room] = result
        finally:
            torch.set_num_threads(previous_threads)
            torch.use_deterministic_algorithms(previous_deterministic)
        elapsed = self._mark_fitted(data, start)
        dof = {r: self.nets[i].parameter_count() + 1 for i, r in enumerate(self.room_names)}
        details = {
            "dof_per_room": dof,
            "epochs": epochs_run,
            "couplings": {
                r: [float(c) for c in self.couplings(i)] for i, r in enumerate(self.room_names)
            },
            "p_open_w": p_open if self.encoder.kind == "energy" else {},
        }
        return self._fit_report(data, elapsed, rows_used, rmse, dof, details)

    def _fit_room(self, timeline: Timeline, room: int, name: str) -> tuple[int, float, int]:
        """Train the network and couplings of one room (appended to the model's lists).

        Returns
        -------
        rows_used : int
            Windows with finite data.
        rmse_c : float
            One-step training RMSE, K.
        epochs : int
            Epochs run before early stopping.
        """
        generator = torch.Generator().manual_seed(self.seed * 1009 + room)
        arrays, ok = self._room_windows(timeline, room, name)
        logits, residual = self._initial_couplings(arrays, room)
        self.coupling_logits.append(logits)
        self.scales.append(_standardisation(arrays, residual))
        net = self._new_net(arrays["other"].shape[2], generator)
        self.nets.append(net)

        validation = _validation_mask(timeline.t0_s[ok])
        tensors = [_t(arrays[key]) for key in _WINDOW_KEYS]
        epoch = self._train(room, net, logits, tensors, validation, generator)
        # Frozen after training: gradients of a prediction flow to the duty cycles only.
        net.requires_grad_(False)
        self.coupling_logits[room] = logits.detach()
        with torch.no_grad():
            temps_t, past_t, future_t, other_t, physics_t, target_t = tensors
            one_step = self._rollout(
                room, temps_t, past_t, future_t[:, :1], other_t[:, :1], physics_t[:, :1]
            )[:, 0]
            rmse = float(torch.sqrt(torch.mean((one_step - target_t[:, 0]) ** 2)))
        return int(ok.sum()), rmse, epoch

    def _new_net(self, n_other: int, generator: torch.Generator | None = None) -> ConvexNet:
        """A network of the model's kind for a room with ``n_other`` non-convex inputs.

        The convex inputs are the ``2 * lags`` temperatures and actuator inputs; a FICNN
        takes the other inputs on its convex path too.
        """
        n_convex = 2 * self.lags
        if self.kind == "ficnn":
            return ConvexNet(
                "ficnn", n_convex + n_other, 0, self.hidden, self.activation, generator
            )
        return ConvexNet("picnn", n_convex, n_other, self.hidden, self.activation, generator)

    def _room_windows(
        self, timeline: Timeline, room: int, name: str
    ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """The training windows of one room that are finite in everything the network reads.

        Returns
        -------
        arrays : dict of str to array
            ``temps`` (B, P+1) °C, ``past`` (B, P) and ``future`` (B, S) inputs, ``other``
            (B, S, V) and ``physics`` (B, S, 2) inputs, ``target`` (B, S) °C, of the kept
            windows (keys :data:`_WINDOW_KEYS`).
        ok : (windows,) bool array
            Which of the timeline's windows were kept.

        Raises
        ------
        ValueError
            When fewer than 20 windows are finite.
        """
        arrays = {
            "temps": timeline.temperature_c[:, :, room],
            "past": timeline.past_input[:, :, room],
            "future": timeline.future_input[:, :, room],
            "other": self._other_inputs(timeline, room),
            "physics": self._physics_inputs(timeline, room),
            "target": timeline.future_temperature_c[:, :, room],
        }
        ok = np.ones(timeline.windows, dtype=bool)
        for array in arrays.values():
            ok &= np.all(np.isfinite(array.reshape(timeline.windows, -1)), axis=1)
        if ok.sum() < 20:
            raise ValueError(
                f"need at least 20 rows of consecutive, finite data for room {name!r} "
                f"(lags={self.lags}, rollout_steps={self.rollout_steps}), got {int(ok.sum())}"
            )
        return {key: np.ascontiguousarray(value[ok]) for key, value in arrays.items()}, ok

    def _initial_couplings(
        self, arrays: dict[str, np.ndarray], room: int
    ) -> tuple[torch.Tensor, np.ndarray]:
        """Warm start of the couplings, and the one-step change they leave to the network.

        The couplings come from a linear one-step regression of the temperature change on the
        temperature differences to the ambient and the neighbours (the network cannot
        decrease in the room temperature, only this part can).

        Returns
        -------
        logits : (3,) tensor
            Log-weights of ambient, neighbour and the room itself (trainable).
        residual : (B,) array
            One-step temperature change minus the couplings' part, K.
        """
        temps, future, other, physics = (arrays[k] for k in ("temps", "future", "other", "physics"))
        y_now = temps[:, -1]
        delta = arrays["target"][:, 0] - y_now
        has = self.has_neighbour[room]
        exchange = [physics[:, 0, 0] - y_now] + ([physics[:, 0, 1] - y_now] if has else [])
        design = np.column_stack([*exchange, future[:, 0], other[:, 0], np.ones(delta.size)])
        slope = np.linalg.lstsq(design, delta, rcond=None)[0][: len(exchange)]
        c_a = min(max(float(slope[0]), 0.002), 0.45)
        c_n = min(max(float(slope[1]), 0.002), 0.45) if has else 0.002
        logits = torch.tensor(np.log([c_a, c_n, 1.0 - c_a - c_n]), dtype=DTYPE, requires_grad=True)
        residual = delta - c_a * exchange[0] - (c_n * exchange[1] if has else 0.0)
        return logits, residual

    def _train(
        self,
        room: int,
        net: ConvexNet,
        logits: torch.Tensor,
        tensors: list[torch.Tensor],
        validation: np.ndarray,
        generator: torch.Generator,
    ) -> int:
        """Adam on the rollout loss, with early stopping on the validation windows.

        The best state (lowest validation loss) is restored at the end. Returns the number
        of epochs run.
        """
        train_idx = torch.as_tensor(np.flatnonzero(~validation))
        val_idx = torch.as_tensor(np.flatnonzero(validation))
        optimiser = torch.optim.Adam(
            [*net.parameters(), logits], lr=self.learning_rate, weight_decay=self.weight_decay
        )
        scale2 = self.scales[room]["d_scale"] ** 2

        def loss_of(index: torch.Tensor) -> torch.Tensor:
            *inputs, target = (t[index] for t in tensors)
            predicted = self._rollout(room, *inputs)
            return torch.mean((predicted - target) ** 2) / scale2

        best = (math.inf, _snapshot(net, logits), 0)
        stale = 0
        epoch = 0
        for epoch in range(1, self.epochs + 1):
            order = train_idx[torch.randperm(train_idx.numel(), generator=generator)]
            for batch in torch.split(order, self.batch_size):
                optimiser.zero_grad()
                loss = loss_of(batch)
                loss.backward()
                optimiser.step()
                net.project()
            with torch.no_grad():
                score = float(loss_of(val_idx))
            if score < best[0] - 1e-12:
                best = (score, _snapshot(net, logits), epoch)
                stale = 0
            else:
                stale += 1
                if stale >= self.patience:
                    break
        _restore(net, logits, best[1])
        return epoch

    # ------------------------------------------------------------------ files
    def to_arrays(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        self.check_fitted()
        description = self._common_description()
        _, has = self._neighbour_matrix()
        description.update(
            kind=self.kind,
            lags=self.lags,
            hidden=list(self.hidden),
            activation=self.activation,
            rollout_steps=self.rollout_steps,
            epochs=self.epochs,
            patience=self.patience,
            learning_rate=self.learning_rate,
            batch_size=self.batch_size,
            weight_decay=self.weight_decay,
            seed=self.seed,
            convex_feature_names=self.convex_feature_names(),
            other_feature_names={
                r: self.other_feature_names(bool(h))
                for r, h in zip(self.room_names, has, strict=True)
            },
        )
        arrays = self._common_arrays()
        for i, net in enumerate(self.nets):
            for key, value in net.state_dict().items():
                arrays[f"icnn.{i}.{key}"] = value.detach().numpy().copy()
            arrays[f"icnn.{i}.coupling_logits"] = self.coupling_logits[i].detach().numpy().copy()
            for key, value in self.scales[i].items():
                arrays[f"icnn.{i}.scale.{key}"] = np.atleast_1d(value.detach().numpy()).copy()
        return description, arrays

    @classmethod
    def from_arrays(cls, description: dict[str, Any], arrays: dict[str, np.ndarray]) -> IcnnModel:
        hidden = description.get("hidden")
        if not isinstance(hidden, list) or not all(
            isinstance(w, int) and not isinstance(w, bool) for w in hidden
        ):
            raise ValueError(f"hidden must be a list of integers, got {hidden!r}")
        model = cls(
            description["room_names"],
            description["step_s"],
            kind=description.get("kind", description.get("family")),
            lags=require_int(description, "lags", 1, MAX_LAGS),
            hidden=tuple(hidden),
            activation=description.get("activation", "softplus"),
            rollout_steps=require_int(description, "rollout_steps", 1, 1000),
            epochs=int(description.get("epochs", 300)),
            patience=int(description.get("patience", 30)),
            learning_rate=float(description.get("learning_rate", 3e-3)),
            batch_size=int(description.get("batch_size", 256)),
            weight_decay=float(description.get("weight_decay", 0.0)),
            seed=int(description.get("seed", 0)),
            actuator=description["actuator"],
        )
        model._restore_common(description, arrays)
        _, has = model._neighbour_matrix()
        expected = {
            r: model.other_feature_names(bool(h))
            for r, h in zip(model.room_names, has, strict=True)
        }
        if (
            description.get("convex_feature_names") != model.convex_feature_names()
            or description.get("other_feature_names") != expected
        ):
            raise ValueError("ICNN feature definition does not match the file's")
        model.has_neighbour = [bool(h) for h in has]
        for i, room in enumerate(model.room_names):
            n_other = len(expected[room])
            n_convex = 2 * model.lags
            net = model._new_net(n_other)
            state = {}
            for key, value in net.state_dict().items():
                array = require_array(arrays, f"icnn.{i}.{key}", tuple(value.shape))
                state[key] = torch.as_tensor(array.copy(), dtype=DTYPE)
            net.load_state_dict(state)
            net.requires_grad_(False)
            if any(bool((w < 0).any()) for w in net.nonneg_weights()):
                raise ValueError(f"ICNN of room {room!r} has negative convex-path weights")
            if not all(bool(torch.isfinite(p).all()) for p in net.parameters()):
                raise ValueError(f"ICNN of room {room!r} has non-finite weights")
            model.nets.append(net)
            logits = require_array(arrays, f"icnn.{i}.coupling_logits", (3,))
            if not np.isfinite(logits).all():
                raise ValueError(f"ICNN couplings of room {room!r} are not finite")
            model.coupling_logits.append(torch.as_tensor(logits.copy(), dtype=DTYPE))
            shapes = {
                "x_mean": (n_convex,),
                "x_scale": (n_convex,),
                "v_mean": (n_other,),
                "v_scale": (n_other,),
                "d_mean": (1,),
                "d_scale": (1,),
            }
            scales = {}
            for key, shape in shapes.items():
                array = require_array(arrays, f"icnn.{i}.scale.{key}", shape)
                if not np.isfinite(array).all():
                    raise ValueError(f"ICNN scaling {key!r} of room {room!r} is not finite")
                if key.endswith("scale") and np.any(array <= 0):
                    raise ValueError(f"ICNN scaling {key!r} of room {room!r} must be positive")
                value = torch.as_tensor(array.copy(), dtype=DTYPE)
                scales[key] = value[0] if shape == (1,) else value
            model.scales.append(scales)
        model._fitted = True
        return model


#: The per-window arrays of a room's training data, in the order the rollout takes them.
_WINDOW_KEYS = ("temps", "past", "future", "other", "physics", "target")


def _standardisation(
    arrays: dict[str, np.ndarray], residual: np.ndarray
) -> dict[str, torch.Tensor]:
    """Means and positive scales of the network's inputs and target (keep convexity and
    monotonicity: a positive scale does not flip the sign of a weight).

    ``arrays`` are a room's training windows (see ``IcnnModel._room_windows``) and
    ``residual`` (B,) the one-step change left to the network, K.
    """
    temps, future, other = arrays["temps"], arrays["future"], arrays["other"]
    x_first = np.concatenate([temps[:, ::-1], future[:, :1], arrays["past"][:, ::-1]], 1)
    return {
        "x_mean": _t(x_first.mean(axis=0)),
        "x_scale": _t(_positive_scale(x_first.std(axis=0))),
        "v_mean": _t(other[:, 0].mean(axis=0)),
        "v_scale": _t(_positive_scale(other[:, 0].std(axis=0))),
        "d_mean": _t(residual.mean()),
        "d_scale": _t(_positive_scale(np.array([residual.std()]))[0]),
    }


def _t(array: np.ndarray | float) -> torch.Tensor:
    return torch.as_tensor(np.asarray(array, dtype=float).copy(), dtype=DTYPE)


def _positive_scale(std: np.ndarray) -> np.ndarray:
    """Standard deviations as scales, 1 for (near) constant inputs."""
    std = np.asarray(std, dtype=float)
    return np.where(std > 1e-9, std, 1.0)


def _validation_mask(t0_s: np.ndarray) -> np.ndarray:
    """Every fifth day (counted from the first window) is validation; with fewer than five
    days, the last fifth of the windows."""
    day = np.floor((t0_s - t0_s.min()) / 86400.0).astype(np.int64)
    mask = day % 5 == 4
    if mask.all() or not mask.any():
        mask = np.zeros(t0_s.shape[0], dtype=bool)
        mask[int(0.8 * t0_s.shape[0]) :] = True
    return mask


def _snapshot(net: nn.Module, logits: torch.Tensor) -> dict[str, torch.Tensor]:
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    state["__couplings__"] = logits.detach().clone()
    return state


def _restore(net: nn.Module, logits: torch.Tensor, state: dict[str, torch.Tensor]) -> None:
    state = dict(state)
    with torch.no_grad():
        logits.copy_(state.pop("__couplings__"))
    net.load_state_dict(state)
