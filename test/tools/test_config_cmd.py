"""Tests of ``buildmpc config``: the default file and ``--block``."""

import yaml

from buildmpc_ros.core.building import load_building
from buildmpc_ros.core.config import LoopConfig
from buildmpc_ros.tools.cli import main


def test_block_files_load(tmp_path, capsys):
    assert main(["config", "--block", "2x3", "-o", str(tmp_path / "out")]) == 0
    building_path = tmp_path / "out" / "block_2x3.yaml"
    params_path = tmp_path / "out" / "block_2x3_params.yaml"
    assert capsys.readouterr().out.split() == [str(building_path), str(params_path)]
    building = load_building(building_path)
    assert len(building.rooms) == 18 and building.room_names[-1] == "f2_u3_living"
    document = yaml.safe_load(params_path.read_text())
    config = LoopConfig.from_dict(document["/**"]["ros__parameters"])
    assert config.building == building
    # The node sections are the default file's.
    assert set(document) >= {"/**", "plant_simulator", "mpc_node", "valve_driver"}


def test_default_file_unchanged_by_the_block_option(tmp_path):
    assert main(["config", "-o", str(tmp_path / "apartment.yaml")]) == 0
    document = yaml.safe_load((tmp_path / "apartment.yaml").read_text())
    assert LoopConfig.from_dict(document["/**"]["ros__parameters"]) == LoopConfig()


def test_bad_block_input_is_one_line_and_exit_2(tmp_path, capsys):
    for shape in ("4y8", "0x2", "2x99"):
        assert main(["config", "--block", shape, "-o", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("buildmpc: error: block"), err
    afile = tmp_path / "file.yaml"
    afile.write_text("x: 1\n")
    assert main(["config", "--block", "2x2", "-o", str(afile)]) == 2
    assert "is a file" in capsys.readouterr().err
