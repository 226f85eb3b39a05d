"""forecast_node: the weather forecast over the control horizon at every control instant.

Follows the node clock through ``/clock`` (sim time) or a timer (wall time) and, each time a
control instant is reached, publishes ``/weather/forecast`` (``WeatherForecast``): the mean
ambient temperature and global horizontal irradiance of each of the next ``horizon_steps``
control steps, from the weather file (``forecast.weather_file``, default the packaged PVGIS
typical year), with an optional seeded error model (``forecast.error.model``: none, gaussian,
persistence).

Faults (``faults.scenario_file``, starts in hours from ``faults.run_start``): it issues no
forecast while ``forecast_stopped`` lasts and adds ``offset_k`` to the ambient forecast while
``forecast_jump`` does; logged at onset and end.
"""

from __future__ import annotations

import math

from buildmpc_ros.bags import topics
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.core.forecast import ForecastErrorConfig, WeatherForecaster
from buildmpc_ros.msg import WeatherForecast
from buildmpc_ros.nodes.base import (
    RELIABLE_QOS,
    BuildmpcNode,
    ConfigError,
    fault_schedule,
    run_node,
    s_to_stamp,
)
from buildmpc_ros.nodes.convert import header


class ForecastNode(BuildmpcNode):
    def __init__(self, **kwargs) -> None:
        super().__init__("forecast_node", **kwargs)
        try:
            params = self.parameters_dict()
            self.config = LoopConfig.from_dict(params)
            forecast = params.get("forecast", {})
            self.weather = self.config.weather(forecast.get("weather_file", ""))
            error = ForecastErrorConfig(**forecast.get("error", {}))
            self.forecaster = WeatherForecaster(
                self.weather, self.config.horizon_steps, self.config.step_s, error
            )
        except (ValueError, TypeError, OSError) as error:
            raise ConfigError(f"forecast: {error}") from None
        self.error_model = error.model
        self.faults = fault_schedule(self, params, self.config.room_names)
        self.publisher = self.create_publisher(
            WeatherForecast, topics.WEATHER_FORECAST, RELIABLE_QOS
        )
        self._last_issued = -math.inf
        if not self.get_parameter("use_sim_time").value:  # on sim time: on_tick
            self.create_timer(1.0, lambda: self.at(self.now_s()))

    def on_tick(self, now_s: float) -> None:
        if not now_s >= 0.0:  # a wrapped stamp: no instant to forecast for
            self.get_logger().warning(
                f"dropped: /clock at {now_s:.0f} s", throttle_duration_sec=60.0
            )
            return
        self.at(now_s)

    def at(self, now_s: float) -> None:
        instant = math.floor(now_s / self.config.step_s + 1e-9) * self.config.step_s
        # Once per instant; a clock that jumps back (a bag replayed in a loop, or after a
        # stray stamp far ahead) starts over instead of going silent until it catches up.
        if instant == self._last_issued:
            return
        self._last_issued = instant
        ambient, ghi = self.forecaster.forecast(instant)
        if self.faults is not None:
            stopped = self.faults.forecast_stopped(instant)
            offset_k = self.faults.forecast_offset_k(instant)
            self.episode(
                "stopped", stopped, "fault: forecasts stopped", "fault over: forecasts again"
            )
            self.episode(
                "jump",
                offset_k != 0.0,
                f"fault: ambient forecast off by {offset_k:+g} K",
                "fault over: ambient forecast right again",
            )
            if stopped:
                return
            ambient = ambient + offset_k
        self.publisher.publish(
            WeatherForecast(
                header=header(instant),
                start=s_to_stamp(instant),
                step_s=self.config.step_s,
                ambient_temperature_c=[float(v) for v in ambient],
                global_horizontal_irradiance_w_m2=[float(v) for v in ghi],
                source=self.weather.source,
                error_model=self.error_model,
            )
        )


def main(args=None) -> int:
    return run_node(ForecastNode, args)
