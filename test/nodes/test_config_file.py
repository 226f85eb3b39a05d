"""The shipped params file describes the default building and parses for every node."""

from pathlib import Path

import pytest
import yaml

from buildmpc_ros.core.config import LoopConfig

CONFIG = Path(__file__).resolve().parents[2] / "config" / "apartment.yaml"
NODES = (Path(__file__).resolve().parents[2] / "buildmpc_ros/nodes/executables.txt").read_text()


def shared_section() -> dict:
    return yaml.safe_load(CONFIG.read_text())["/**"]["ros__parameters"]


def test_shared_section_is_the_default_building():
    assert LoopConfig.from_dict(shared_section()) == LoopConfig()


def test_node_sections_name_real_executables():
    document = yaml.safe_load(CONFIG.read_text())
    for section in document:
        if section != "/**":
            assert section in NODES.split(), section


@pytest.mark.parametrize(
    "change, parameter",
    [
        ({"control": {"step_s": 1000.0}}, "control.step_s"),
        ({"control": {"horizon_steps": 0}}, "control.horizon_steps"),
        ({"control": {"horizon": 3}}, "control.horizon"),
    ],
)
def test_invalid_values_name_the_parameter(change, parameter):
    params = shared_section()
    params.update(change)
    with pytest.raises(ValueError, match=parameter.replace(".", r"\.")):
        LoopConfig.from_dict(params)


def test_committed_file_is_what_buildmpc_config_writes(tmp_path):
    from buildmpc_ros.tools.cli import main

    out = tmp_path / "params.yaml"
    assert main(["config", "--output", str(out)]) == 0
    assert out.read_text() == CONFIG.read_text()
