"""The input convex network of an ICNN model (PICNN, FICNN; Amos et al. 2017).

:class:`ConvexNet` is convex and non-decreasing in its convex inputs ``x``: its weights on
the z-path and on ``x`` are kept non-negative (:meth:`ConvexNet.project` after every
optimiser step) and its activations are convex and non-decreasing. A PICNN gates the convex
path with positive functions of the other inputs ``v``; a FICNN takes ``v`` as convex inputs
too. :class:`buildmpc_ros.core.models.icnn.IcnnModel` uses one network per room (see that
module for the model and the training).
"""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["ACTIVATIONS", "DTYPE", "KINDS", "MAX_WIDTH", "ConvexNet"]

KINDS = ("picnn", "ficnn")
ACTIVATIONS = ("softplus", "relu")
DTYPE = torch.float64
MAX_WIDTH = 4096


class ConvexNet(nn.Module):
    """Partially or fully input convex network ``h(x, v)``, convex non-decreasing in ``x``.

    Parameters
    ----------
    kind : {"picnn", "ficnn"}
    n_convex : int
        Convex inputs ``x``.
    n_other : int
        Other inputs ``v`` (PICNN: non-convex; FICNN: 0, everything is in ``x``).
    hidden : tuple of int
        Widths of the hidden layers.
    activation : {"softplus", "relu"}
    generator : torch.Generator or None
        Random initialisation (None: zeros, for loading).
    """

    def __init__(
        self,
        kind: str,
        n_convex: int,
        n_other: int,
        hidden: tuple[int, ...],
        activation: str = "softplus",
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {activation!r}")
        if n_convex < 1 or n_other < 0 or (kind == "ficnn" and n_other):
            raise ValueError("need n_convex >= 1 and, for a FICNN, n_other == 0")
        if not hidden or any(not 1 <= w <= MAX_WIDTH for w in hidden):
            raise ValueError(f"hidden widths must be in [1, {MAX_WIDTH}], got {hidden}")
        self.kind = kind
        self.n_convex = int(n_convex)
        self.n_other = int(n_other)
        self.hidden = tuple(int(w) for w in hidden)
        self.activation = activation
        widths = [*self.hidden, 1]
        self.nonneg: list[str] = []
        params: dict[str, nn.Parameter] = {}

        def add(name: str, shape: tuple[int, ...], fan_in: int, nonneg: bool) -> None:
            if generator is None:
                value = torch.zeros(shape, dtype=DTYPE)
            elif nonneg:
                value = torch.rand(shape, generator=generator, dtype=DTYPE) / max(fan_in, 1)
            else:
                bound = 1.0 / math.sqrt(max(fan_in, 1))
                value = (2 * torch.rand(shape, generator=generator, dtype=DTYPE) - 1) * bound
            params[name] = nn.Parameter(value)
            if nonneg:
                self.nonneg.append(name)

        v_width = self.n_other
        z_width = 0
        for i, out in enumerate(widths):
            add(f"wx{i}", (out, self.n_convex), self.n_convex + z_width, True)
            add(f"b{i}", (out,), 1, False)
            if z_width:
                add(f"wz{i}", (out, z_width), self.n_convex + z_width, True)
            if kind == "picnn" and v_width:
                add(f"gx{i}", (self.n_convex, v_width), v_width, False)
                add(f"gxb{i}", (self.n_convex,), 1, False)
                add(f"wv{i}", (out, v_width), v_width, False)
                if z_width:
                    add(f"gz{i}", (z_width, v_width), v_width, False)
                    add(f"gzb{i}", (z_width,), 1, False)
                if i < len(widths) - 1:  # the non-convex path feeding the next layer
                    add(f"a{i}", (out, v_width), v_width, False)
                    add(f"ab{i}", (out,), 1, False)
            z_width = out
            if kind == "picnn" and v_width and i < len(widths) - 1:
                v_width = out
        self.params = nn.ParameterDict(params)

    def _act(self, value: torch.Tensor) -> torch.Tensor:
        if self.activation == "relu":
            return torch.relu(value)
        return nn.functional.softplus(value)

    def forward(self, x: torch.Tensor, v: torch.Tensor | None = None) -> torch.Tensor:
        """``h`` for ``x`` (B, n_convex) and ``v`` (B, n_other); returns (B,)."""
        p = self.params
        layers = len(self.hidden) + 1
        z = None
        for i in range(layers):
            if self.kind == "picnn" and self.n_other:
                gate_x = nn.functional.softplus(v @ p[f"gx{i}"].T + p[f"gxb{i}"])
                value = (x * gate_x) @ p[f"wx{i}"].T + v @ p[f"wv{i}"].T + p[f"b{i}"]
                if z is not None:
                    gate_z = nn.functional.softplus(v @ p[f"gz{i}"].T + p[f"gzb{i}"])
                    value = value + (z * gate_z) @ p[f"wz{i}"].T
            else:
                value = x @ p[f"wx{i}"].T + p[f"b{i}"]
                if z is not None:
                    value = value + z @ p[f"wz{i}"].T
            if i == layers - 1:
                return value[:, 0]
            z = self._act(value)
            if self.kind == "picnn" and self.n_other:
                v = torch.relu(v @ p[f"a{i}"].T + p[f"ab{i}"])
        raise AssertionError("unreachable")

    @torch.no_grad()
    def project(self) -> None:
        """Clamp the weights that must be non-negative (after every optimiser step)."""
        for name in self.nonneg:
            self.params[name].clamp_(min=0.0)

    def nonneg_weights(self) -> list[torch.Tensor]:
        return [self.params[name] for name in self.nonneg]

    def parameter_count(self) -> int:
        return int(sum(p.numel() for p in self.parameters()))
