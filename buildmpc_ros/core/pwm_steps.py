"""Exact steps of the thermal network under pulse-width-modulated valves, with the
sensitivities of the air temperatures to the duty cycles (what
:meth:`buildmpc_ros.core.plant.ThermalPlant.linear_prediction` linearises, for the oracle)."""

from __future__ import annotations

import numpy as np

from buildmpc_ros.core.network import W_SUP, ThermalNetwork, zoh


class PwmSteps:
    """Exact steps of the network under pulse-width-modulated valves, with duty sensitivities.

    Within a step of length ``step_s`` room m's valve is open on ``[0, d_m step_s)``: the step
    is a sequence of up to R + 1 linear segments, each discretised exactly (ZOH inputs).
    """

    def __init__(self, network: ThermalNetwork, step_s: float) -> None:
        self.net = network
        self.step_s = step_s
        self._cache: dict[bytes, tuple] = {}
        # Opening room m adds K_m (T_sup - T_p,m) / C_p,m to the derivative of its panel.
        self._panel = network.panel_index
        self._panel_rate = network.hydronic_w_k / network.capacity_j_k[self._panel]

    def _segments(self, duty: np.ndarray) -> tuple:
        """Segment matrices of one step with the valve schedule ``duty`` (R,), cached."""
        key = duty.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if len(self._cache) > 512:
            self._cache.clear()  # bounded: plans around arbitrary duties rarely repeat
        R = self.net.rooms
        order = np.argsort(duty, kind="stable")
        bounds = np.concatenate(([0.0], duty[order], [1.0])) * self.step_s
        phis, gams = [], []
        for k in range(R + 1):
            open_rooms = np.zeros(R)
            open_rooms[order[k:]] = 1.0
            A, B, _, _ = self.net.continuous(open_rooms)
            phi, gam = zoh(A, B, bounds[k + 1] - bounds[k])
            phis.append(phi)
            gams.append(gam)
        # after[k]: transition from the end of segment k to the end of the step.
        after = [np.eye(self.net.n_x)]
        for k in range(R, 0, -1):
            after.append(after[-1] @ phis[k])
        after = after[::-1]
        step_phi = after[0] @ phis[0]
        hit = (order, phis, gams, after, step_phi)
        self._cache[key] = hit
        return hit

    def trajectory(
        self, x0: np.ndarray, w: np.ndarray, duty: np.ndarray, sensitivities: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Air temperatures at the ends of the steps and their duty sensitivities.

        Parameters
        ----------
        x0 : (n_x,) array
            State at the start.
        w : (N, n_w) array
            Inputs of each step.
        duty : (N, R) array
            Valve schedule.

        Returns
        -------
        temperatures : (N, R) array, °C
        gain : (N, R, N, R) array or None
            ``d T[k, i] / d duty[j, m]``.
        """
        net = self.net
        N, R, nx = duty.shape[0], net.rooms, net.n_x
        temps = np.empty((N, R))
        gain = np.zeros((N, R, N, R)) if sensitivities else None
        carried = np.zeros((N, R, nx))  # sensitivities of the current state to duty[j, m]
        x = np.asarray(x0, dtype=float)
        for k in range(N):
            order, phis, gams, after, step_phi = self._segments(np.ascontiguousarray(duty[k]))
            if sensitivities and k > 0:
                carried[:k] = carried[:k] @ step_phi.T
            for seg in range(R + 1):
                x = phis[seg] @ x + gams[seg] @ w[k]
                if sensitivities and seg < R:
                    # Room order[seg] closes at the end of this segment.
                    m = order[seg]
                    p = self._panel[m]
                    rate = self._panel_rate[m] * (w[k, W_SUP] - x[p]) * self.step_s
                    carried[k, m] = after[seg][:, p] * rate
            temps[k] = x[:R]
            if sensitivities:
                gain[k, :, : k + 1, :] = np.transpose(carried[: k + 1, :, :R], (2, 0, 1))
        return temps, gain
