"""The ICNN prediction of one control step as a NumPy function of the duty plan.

An MPC solver evaluates the model of one step hundreds of times at a fixed history and
forecast. In torch, each evaluation is a few thousand small tensor operations (one per layer,
room and horizon step) whose per-call overhead dominates at this size, and each Jacobian
several times that. This module extracts the networks' weights once per control step and
evaluates the prediction and its exact Jacobian in NumPy, with the rooms batched:

- everything that does not depend on the duty is computed once per control step: the
  standardised non-convex inputs ``v``, and for a PICNN the gates (softplus of affine maps of
  ``v``) and the ``v`` terms of every layer. A PICNN layer then is
  ``z_i = act(A_i[k] x + Z_i[k] z_{i-1} + c_i[k])`` with step-dependent matrices, like a FICNN
  layer (whose ``v`` columns become the constant ``c_i``);
- the Jacobian is propagated forward through the recursion (forward-mode differentiation):
  each room's temperatures depend only on that room's duties (the neighbour temperature is
  held at its measured value), so the tangents are (R, ·, N) arrays and the full (N, R, N, R)
  Jacobian is block-diagonal in the rooms (and lower-triangular in the steps).

The numbers are those of :meth:`IcnnModel.predict_timeline_torch` up to floating-point
rounding (the same operations, in float64, some in a different order).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from buildmpc_ros.core.models.features import Timeline
    from buildmpc_ros.core.models.icnn import IcnnModel

__all__ = ["IcnnPlanModel"]

#: torch's softplus returns its input above this threshold (beta = 1).
_SOFTPLUS_THRESHOLD = 20.0


def _softplus(value: np.ndarray) -> np.ndarray:
    """torch.nn.functional.softplus (beta 1, threshold 20) in NumPy."""
    above = value > _SOFTPLUS_THRESHOLD
    return np.where(above, value, np.log1p(np.exp(np.minimum(value, _SOFTPLUS_THRESHOLD))))


def _softplus_and_slope(value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_softplus` and its derivative (1 above the threshold, as torch's gradient)."""
    above = value > _SOFTPLUS_THRESHOLD
    e = np.exp(np.minimum(value, _SOFTPLUS_THRESHOLD))
    return np.where(above, value, np.log1p(e)), np.where(above, 1.0, e / (1.0 + e))


def _numpy(tensor: torch.Tensor) -> np.ndarray:
    return tensor.detach().cpu().numpy().astype(float)


class IcnnPlanModel:
    """``duty (N, R) -> temperature (N, R)`` of one control step, in NumPy and in torch.

    Calling the object with a torch tensor is :meth:`IcnnModel.predict_timeline_torch` (so it
    can stand wherever a torch prediction function is expected); :meth:`value` and
    :meth:`value_and_jacobian` are the NumPy evaluations a solver uses.

    Parameters
    ----------
    model : IcnnModel
        A fitted model.
    timeline : Timeline
        One window (``model.timeline(history, forecast)``).
    """

    def __init__(self, model: IcnnModel, timeline: Timeline) -> None:
        if timeline.windows != 1:
            raise ValueError("an ICNN plan model takes a one-window timeline")
        self.model = model
        self.timeline = timeline
        self.horizon = int(timeline.horizon)
        self.rooms = int(model.rooms)
        self.lags = int(model.lags)
        self.gain = np.asarray(timeline.future_gain[0], dtype=float)  # (R,)
        self._extract()

    # ------------------------------------------------------------------ set-up
    def _extract(self) -> None:
        """Stack the rooms' constants of this step: layer matrices per room and step."""
        model, timeline = self.model, self.timeline
        rooms = range(self.rooms)
        layers = len(model.hidden) + 1
        self.activation = model.activation
        per_room = [self._room_layers(i) for i in rooms]
        # a[i]: (R, N, out, n_convex); z[i]: (R, N, out, in) for i >= 1; c[i]: (R, N, out).
        self.a = [np.stack([room[0][i] for room in per_room]) for i in range(layers)]
        self.c = [np.stack([room[1][i] for room in per_room]) for i in range(layers)]
        self.z = [None] + [np.stack([room[2][i] for room in per_room]) for i in range(1, layers)]
        scales = [{k: _numpy(v) for k, v in model.scales[i].items()} for i in rooms]
        self.x_mean = np.stack([s["x_mean"] for s in scales])  # (R, 2L)
        self.x_scale = np.stack([s["x_scale"] for s in scales])
        self.d_mean = np.array([float(np.ravel(s["d_mean"])[0]) for s in scales])  # (R,)
        self.d_scale = np.array([float(np.ravel(s["d_scale"])[0]) for s in scales])
        coupling = np.stack([_numpy(model.couplings(i)) for i in rooms])  # (R, 2)
        self.c_ambient, self.c_neighbour = coupling[:, 0], coupling[:, 1]
        physics = np.stack([model._physics_inputs(timeline, i)[0] for i in rooms])  # (R, N, 2)
        self.ambient_c, self.neighbour_c = physics[:, :, 0], physics[:, :, 1]
        lags = self.lags
        self.temps_c = np.asarray(timeline.temperature_c[0], dtype=float).T  # (R, L)
        self.past_u = np.asarray(timeline.past_input[0], dtype=float).T  # (R, L - 1)
        if self.temps_c.shape != (self.rooms, lags):
            raise ValueError("the timeline's history does not match the model's lags")
        self._fold()

    def _fold(self) -> None:
        """Fold the input standardisation into the layers and split them into the
        temperature part (recursive) and the actuator part (known before the recursion)."""
        n, lags = self.horizon, self.lags
        k, lag = np.meshgrid(np.arange(n), np.arange(lags), indexing="ij")
        self.window = k + lags - 1 - lag  # (N, L): index of y_{k-l} in ys, of u_{k-l} in us
        self.keep = 1.0 - self.c_ambient - self.c_neighbour
        self.constant = (
            self.c_ambient[:, None] * self.ambient_c
            + self.c_neighbour[:, None] * self.neighbour_c
            + self.d_mean[:, None]
        )  # (R, N)
        self.ay, self.au, self.c0, self.input_tangent = [], [], [], []
        self.zw = [None] + [np.ascontiguousarray(z) for z in self.z[1:]]
        for a, c in zip(self.a, self.c, strict=True):
            scaled = a / self.x_scale[:, None, None, :]  # (R, N, out, 2L)
            self.ay.append(np.ascontiguousarray(scaled[..., :lags]))
            au = np.ascontiguousarray(scaled[..., lags:])
            self.au.append(au)
            self.c0.append(c - (scaled @ self.x_mean[:, None, :, None])[..., 0])
            tangent = np.zeros(au.shape[:3] + (n,))  # d(actuator term of step k)/d duty_j
            for step in range(n):
                for back in range(min(lags, step + 1)):
                    tangent[:, step, :, step - back] += au[:, step, :, back] * self.gain[:, None]
            self.input_tangent.append(tangent)

    def _room_layers(self, room: int) -> tuple[list, list, list]:
        """Per layer: A (N, out, n_convex), c (N, out), Z (N, out, in) of room ``room``."""
        model, net = self.model, self.model.nets[room]
        n = self.horizon
        p = {k: _numpy(v) for k, v in net.params.items()}
        s = model.scales[room]
        other = model._other_inputs(self.timeline, room)[0]  # (N, n_other)
        v = (other - _numpy(s["v_mean"])) / _numpy(s["v_scale"])
        n_convex = 2 * self.lags
        layers = len(net.hidden) + 1
        a_list, c_list, z_list = [], [], [None]
        gated = net.kind == "picnn" and net.n_other
        for i in range(layers):
            wx = p[f"wx{i}"]
            if gated:
                gate_x = _softplus(v @ p[f"gx{i}"].T + p[f"gxb{i}"])  # (N, n_convex)
                a_list.append(wx[None] * gate_x[:, None, :])
                c_list.append(v @ p[f"wv{i}"].T + p[f"b{i}"])
                if i:
                    gate_z = _softplus(v @ p[f"gz{i}"].T + p[f"gzb{i}"])
                    z_list.append(p[f"wz{i}"][None] * gate_z[:, None, :])
                if i < layers - 1:
                    v = np.maximum(v @ p[f"a{i}"].T + p[f"ab{i}"], 0.0)
            else:
                # FICNN: the v columns of the input weights are a constant of the step.
                a_list.append(np.broadcast_to(wx[:, :n_convex], (n, *wx[:, :n_convex].shape)))
                extra = v @ wx[:, n_convex:].T if wx.shape[1] > n_convex else 0.0
                c_list.append(np.broadcast_to(extra + p[f"b{i}"], (n, wx.shape[0])))
                if i:
                    wz = p[f"wz{i}"]
                    z_list.append(np.broadcast_to(wz, (n, *wz.shape)))
        return a_list, c_list, z_list

    # ------------------------------------------------------------------ evaluation
    def __call__(self, duty: torch.Tensor) -> torch.Tensor:
        """The torch prediction (differentiable), (N, R) tensor, °C."""
        return self.model.predict_timeline_torch(self.timeline, duty)

    def _activate(self, value: np.ndarray, tangents: bool) -> np.ndarray:
        """The activation of a layer's values (column 0) and tangents (columns 1..)."""
        v = value[..., 0]
        if self.activation == "relu":
            if not tangents:
                return np.maximum(value, 0.0)
            return value * (v > 0.0)[..., None]
        if not tangents:
            return _softplus(value)
        softplus, slope = _softplus_and_slope(v)
        out = value * slope[..., None]
        out[..., 0] = softplus
        return out

    def _check(self, duty: np.ndarray) -> np.ndarray:
        duty = np.asarray(duty, dtype=float)
        if duty.shape != (self.horizon, self.rooms):
            raise ValueError(
                f"duty must have shape ({self.horizon}, {self.rooms}), got {duty.shape}"
            )
        return duty

    def value(self, duty: np.ndarray) -> np.ndarray:
        """Predicted temperatures (N, R), °C, for the duty plan (N, R)."""
        return self._rollout(self._check(duty), tangents=False)[0]

    def value_and_jacobian(self, duty: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted temperatures (N, R) °C and their exact Jacobian (N, R, N, R), K per duty.

        ``jacobian[k, i, j, m] = d temperature[k, i] / d duty[j, m]`` (zero for ``m != i``
        and for ``j > k``).
        """
        y, room_jac = self._rollout(self._check(duty), tangents=True)
        n, r = self.horizon, self.rooms
        jac = np.zeros((n, r, n, r))
        for i in range(r):
            jac[:, i, :, i] = room_jac[i]
        return y, jac

    def _rollout(self, duty: np.ndarray, tangents: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """The recursion of :meth:`IcnnModel._rollout` for all rooms at once.

        Values and tangents travel together: column 0 of the last axis is the value, columns
        1..N its derivatives with respect to the room's duties of steps 0..N-1.

        Returns temperatures (N, R) and, with ``tangents``, the per-room Jacobians
        (R, N, N): ``[i, k, j] = d temperature[k, i] / d duty[j, i]``.
        """
        n, r, lags = self.horizon, self.rooms, self.lags
        columns = 1 + n if tangents else 1
        us = np.empty((r, lags - 1 + n))  # steps -(L-1)..N-1
        us[:, : lags - 1] = self.past_u
        us[:, lags - 1 :] = self.gain[:, None] * duty.T
        windows = us[:, self.window][..., None]  # (R, N, L, 1): u_k..u_{k-L+1} of step k
        # The actuator inputs are known before the recursion: their terms of every layer
        # and step are one product per layer; their derivatives are constants of the step.
        inputs = []
        for i in range(len(self.ay)):
            term = np.empty(self.input_tangent[i].shape[:3] + (columns,))
            term[..., 0] = (self.au[i] @ windows)[..., 0] + self.c0[i]
            if tangents:
                term[..., 1:] = self.input_tangent[i]
            inputs.append(term)
        ys = np.zeros((r, lags + n, columns))  # instants -(L-1)..N
        ys[:, :lags, 0] = self.temps_c
        last = len(self.ay) - 1
        for k in range(n):
            w = ys[:, self.window[k]]  # (R, L, C): y_k..y_{k-L+1}
            value = self.ay[0][:, k] @ w + inputs[0][:, k]
            for i in range(1, last + 1):
                z = self._activate(value, tangents)
                value = self.ay[i][:, k] @ w + self.zw[i][:, k] @ z + inputs[i][:, k]
            ys[:, k + lags] = self.keep[:, None] * ys[:, k + lags - 1] + (
                self.d_scale[:, None] * value[:, 0]
            )
            ys[:, k + lags, 0] += self.constant[:, k]
        out = ys[:, lags:, 0].T.copy()
        return out, (ys[:, lags:, 1:] if tangents else None)
