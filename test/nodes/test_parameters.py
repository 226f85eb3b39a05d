"""Parameters changed while the nodes run, through the ``set_parameters`` service that
``ros2 param set`` calls: unknown names, wrong types and start-up-only parameters are refused
with the reason; live ones take effect from the next control step."""

from __future__ import annotations

from pathlib import Path

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from buildmpc_ros.bags import topics
from buildmpc_ros.msg import DutyCycles, HeatMeter, RoomStates
from buildmpc_ros.nodes.convert import header
from buildmpc_ros.nodes.hysteresis_controller import HysteresisControllerNode
from buildmpc_ros.nodes.mpc_node import MpcNode

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / "config" / "apartment.yaml"
MODEL = ROOT / "bags" / "models" / "armax_apartment.npz"
ROOMS = ["bedroom_1", "bedroom_2", "living"]
T0 = 1_736_467_200.0  # 2025-01-10T00:00Z, a control instant


def _value(value: object) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    if isinstance(value, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    if isinstance(value, list):
        return ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in value]
        )
    raise TypeError(type(value))


def _call(ros, node_name: str, service: type, request: object) -> object:
    client = ros.helper.create_client(service, f"/{node_name}/{_service_name(service)}")
    assert ros.spin_until(client.service_is_ready, 10.0), "parameter service not found"
    future = client.call_async(request)
    assert ros.spin_until(future.done, 10.0), "no answer from the parameter service"
    ros.helper.destroy_client(client)
    return future.result()


def _service_name(service: type) -> str:
    return {SetParameters: "set_parameters", GetParameters: "get_parameters"}[service]


def set_parameter(ros, node_name: str, name: str, value: object) -> tuple[bool, str]:
    """What ``ros2 param set <node> <name> <value>`` does: one SetParameters call."""
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=_value(value))])
    result = _call(ros, node_name, SetParameters, request).results[0]
    return result.successful, result.reason


def get_parameter(ros, node_name: str, name: str) -> ParameterValue:
    request = GetParameters.Request(names=[name])
    return _call(ros, node_name, GetParameters, request).values[0]


def _states(time_s: float, temperature_c: list[float]) -> RoomStates:
    return RoomStates(
        header=header(time_s),
        room_names=ROOMS,
        temperature_c=temperature_c,
        last_temperature_c=temperature_c,
        quality=[0, 0, 0],
        sample_count=[30] * 3,
        period_s=1800.0,
    )


@pytest.fixture
def hysteresis(ros):
    ros.add_node(
        HysteresisControllerNode,
        params_file=PARAMS,
        parameters={"hysteresis": {"mode": "heating"}},
    )
    return ros, ros.collect(topics.DUTY_CYCLES, DutyCycles)


def test_band_change_takes_effect_from_the_next_control_step(hysteresis):
    ros, duty = hysteresis
    # Occupant set point 22 °C, band 1 K: the valves open below 21 °C; 21.3 °C keeps them shut.
    ros.publish(topics.ROOM_STATES, _states(T0, [21.3, 21.3, 21.3]))
    assert list(ros.wait_for(duty, count=1).duty) == [0.0, 0.0, 0.0]
    assert set_parameter(ros, "hysteresis_controller", "hysteresis.band_k", 0.5) == (True, "")
    assert get_parameter(ros, "hysteresis_controller", "hysteresis.band_k").double_value == 0.5
    ros.publish(topics.ROOM_STATES, _states(T0 + 1800.0, [21.3, 21.3, 21.3]))
    assert list(ros.wait_for(duty, count=2).duty) == [1.0, 1.0, 1.0]


def test_set_point_change_keeps_the_latched_valves(hysteresis):
    ros, duty = hysteresis
    ros.publish(topics.ROOM_STATES, _states(T0, [20.5, 21.5, 22.5]))
    assert list(ros.wait_for(duty, count=1).duty) == [1.0, 0.0, 0.0]
    assert set_parameter(ros, "hysteresis_controller", "setpoint.heating_c", 21.0)[0]
    # 20.5 °C is inside the new band [20, 21]: the open valve stays open (latched).
    ros.publish(topics.ROOM_STATES, _states(T0 + 1800.0, [20.5, 21.5, 22.5]))
    assert list(ros.wait_for(duty, count=2).duty) == [1.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("hysteresis.bnad_k", 0.5, "has no parameter 'hysteresis.bnad_k'"),
        ("hysteresis.band_k", "wide", "Wrong parameter type"),
        ("hysteresis.band_k", -1.0, "band_k must be positive"),
        ("hysteresis.mode", "cooling", "read at start-up only; restart hysteresis_controller"),
        ("building.raw_step_s", 30.0, "read at start-up only"),
    ],
)
def test_refused_changes_say_why_and_change_nothing(hysteresis, name, value, reason):
    ros, duty = hysteresis
    successful, text = set_parameter(ros, "hysteresis_controller", name, value)
    assert not successful
    assert reason in text
    assert get_parameter(ros, "hysteresis_controller", "hysteresis.band_k").double_value == 1.0
    ros.publish(topics.ROOM_STATES, _states(T0, [21.3, 21.3, 21.3]))
    assert list(ros.wait_for(duty, count=1).duty) == [0.0, 0.0, 0.0]


def test_band_default_is_a_parameter_when_the_file_leaves_it_out(ros):
    ros.add_node(HysteresisControllerNode, parameters={"hysteresis": {"mode": "heating"}})
    assert get_parameter(ros, "hysteresis_controller", "hysteresis.band_k").double_value == 1.0
    assert set_parameter(ros, "hysteresis_controller", "hysteresis.band_k", 2.0)[0]


@pytest.mark.skipif(not MODEL.exists(), reason="sample model not committed")
def test_mpc_weights_change_while_running_and_bad_ones_are_refused(ros):
    node = ros.add_node(MpcNode, params_file=PARAMS, parameters={"mpc": {"model_file": str(MODEL)}})
    assert set_parameter(ros, "mpc_node", "mpc.input_weight", 0.0) == (True, "")
    assert node.policy.settings.input_weight == 0.0
    assert set_parameter(ros, "mpc_node", "mpc.slack_weight", 250.0)[0]
    assert node.policy.settings.slack_weight == 250.0
    assert node.policy.model is not None
    successful, reason = set_parameter(ros, "mpc_node", "mpc.slack_weight", 0.0)
    assert not successful and "slack_weight must be finite and > 0" in reason
    assert node.policy.settings.slack_weight == 250.0
    successful, reason = set_parameter(ros, "mpc_node", "mpc.model_file", "other.npz")
    assert not successful and "restart mpc_node" in reason
    assert set_parameter(ros, "mpc_node", "comfort.heating.lower_c", [19.0, 20.0])[0]
    assert node.config.comfort.to_dict()["heating"]["lower_c"] == [19.0, 20.0]


def test_heat_meter_mode_is_unaffected_by_a_parameter_change(hysteresis):
    """The live update swaps the controller, not the node's other state."""
    ros, duty = hysteresis
    node = ros.nodes[-1]
    ros.publish(
        topics.HEAT_METER,
        HeatMeter(header=header(T0 - 60.0), thermal_power_w=0.0, period_s=60.0, valid=True, mode=1),
    )
    ros.spin_until(lambda: bool(node.meter_modes), 2.0)
    assert set_parameter(ros, "hysteresis_controller", "hysteresis.band_k", 0.5)[0]
    assert node.meter_modes and node.meter_modes[-1][1] == 1
