"""Several nodes in one process: one rclpy context, one executor, real topics between them.

The executor is rclpy's EventsExecutor by default: about three times fewer wall seconds per
callback than the SingleThreadedExecutor in this graph. In rclpy 9.1.2 it dispatches nothing
while it waits without a timeout (``spin()``, ``spin_once()``,
``spin_until_future_complete(future)``: timers and subscriptions stay silent, and ``spin()``
does not even let other Python threads run), so every wait here has a finite timeout
(:func:`spin_until_done`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter


def parameter_overrides(parameters: dict[str, Any] | None) -> list[Parameter]:
    """Nested dict → ``Parameter`` list with dotted names, as a params file would give."""
    overrides: list[Parameter] = []

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, child in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), child)
        else:
            overrides.append(Parameter(prefix, value=value))

    walk("", parameters or {})
    return overrides


#: Executors by name: ``events`` (the default) or rclpy's classic ``single`` threaded one.
EXECUTORS: dict[str, Callable[..., Executor]] = {
    "events": EventsExecutor,
    "single": SingleThreadedExecutor,
}

#: Longest single wait of an executor, s: EventsExecutor needs a finite one (module docstring).
WAIT_SLICE_S = 0.1


def make_executor(name: str, context: Context) -> Executor:
    """The executor called ``name`` (see :data:`EXECUTORS`) for ``context``."""
    if name not in EXECUTORS:
        raise ValueError(f"executor must be one of {sorted(EXECUTORS)}, got {name!r}")
    return EXECUTORS[name](context=context)


def spin_until_done(executor: Executor, done: Callable[[], bool]) -> None:
    """Spin ``executor`` until ``done()`` is true, in finite waits."""
    while not done() and executor.context.ok():
        executor.spin_once(timeout_sec=WAIT_SLICE_S)


class InProcessGraph:
    """An rclpy context of its own with one single-threaded executor for all its nodes.

    Parameters
    ----------
    domain_id : int, optional
        DDS domain; ``None`` takes ``ROS_DOMAIN_ID`` (default 0).
    executor : {"events", "single"}
        rclpy's EventsExecutor (faster) or SingleThreadedExecutor.
    """

    def __init__(self, domain_id: int | None = None, executor: str = "events") -> None:
        self.context = Context()
        init_kwargs: dict[str, Any] = {"context": self.context}
        if domain_id is not None:
            init_kwargs["domain_id"] = domain_id
        rclpy.init(**init_kwargs)
        self.executor = make_executor(executor, self.context)
        self.nodes: list[Node] = []

    def add_node(
        self,
        node_class: Callable[..., Node],
        *,
        parameters: dict[str, Any] | None = None,
        params_file: str | Path | None = None,
        name: str | None = None,
        use_sim_time: bool = True,
    ) -> Any:
        """Build ``node_class`` in this context with a params file and/or overrides."""
        cli_args = ["--ros-args"]
        if params_file is not None:
            cli_args += ["--params-file", str(params_file)]
        if name is not None:
            cli_args += ["-r", f"__node:={name}"]
        overrides = parameter_overrides(parameters)
        overrides.append(Parameter("use_sim_time", value=use_sim_time))
        node = node_class(context=self.context, cli_args=cli_args, parameter_overrides=overrides)
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_once(self, timeout_s: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, done: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
        """Spin until ``done()`` is true or ``timeout_s`` of wall time passed; return ``done()``."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                return done()
            self.executor.spin_once(timeout_sec=step_s)
        return True

    def close(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> InProcessGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
