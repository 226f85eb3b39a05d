"""``buildmpc bag``: info, export, dataset, repair, replay-check, and one-line errors."""

from __future__ import annotations

import shutil

import pytest

from buildmpc_ros.tools.cli import main


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp("cli") / "run"
    assert main(["run", "--days", "1", "--output", str(bag), "--no-progress"]) == 0
    return bag


def test_info_lists_topics_with_counts(run_bag, capsys):
    assert main(["bag", "info", str(run_bag)]) == 0
    out = capsys.readouterr().out
    assert "/rooms/state" in out and "buildmpc_ros/msg/RoomStates" in out
    assert "1440" in out  # raw steps in a day


def test_export_and_dataset(run_bag, tmp_path, capsys):
    assert (
        main(
            ["bag", "export", str(run_bag), "-o", str(tmp_path / "csv"), "--topics", "/rooms/state"]
        )
        == 0
    )
    lines = (tmp_path / "csv").glob("*.csv").__next__().read_text().splitlines()
    assert len(lines) == 1 + 48 and "temperature_c[bedroom_1]" in lines[0]
    assert main(["bag", "dataset", str(run_bag), "-o", str(tmp_path / "data.csv")]) == 0
    from buildmpc_ros.bags.dataset import load_dataset_csv

    data = load_dataset_csv(tmp_path / "data.csv")
    assert len(data) == 48 and data.room_names == ["bedroom_1", "bedroom_2", "living"]


def test_replay_check_reproduces_the_hysteresis_exactly(run_bag, capsys):
    assert main(["bag", "replay-check", str(run_bag)]) == 0
    out = capsys.readouterr().out
    assert "48 compared, 0 without an answer" in out
    assert "identical" in out


def test_replay_check_detects_a_different_controller(run_bag, tmp_path, capsys):
    # The same inputs into the schedule-following hysteresis give other duty cycles.
    import yaml

    from buildmpc_ros.tools.config_cmd import default_params_document

    document = default_params_document()
    document["hysteresis_controller"]["ros__parameters"]["hysteresis"]["setpoint_source"] = (
        "schedule"
    )
    config = tmp_path / "params.yaml"
    config.write_text(yaml.safe_dump(document))
    code = main(["bag", "replay-check", str(run_bag), "--config", str(config)])
    assert code == 1
    assert "DIFFERENT" in capsys.readouterr().out


def test_repair_of_an_intact_bag_changes_nothing(run_bag, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(run_bag, copy)
    before = {p.name: p.read_bytes() for p in copy.iterdir()}
    assert main(["bag", "repair", str(copy)]) == 0
    assert {p.name: p.read_bytes() for p in copy.iterdir()} == before


@pytest.mark.parametrize(
    "make, args, words",
    [
        (None, ["bag", "info", "{tmp}/missing"], "missing"),
        ("empty", ["bag", "info", "{tmp}/empty"], "metadata.yaml"),
        ("garbage", ["bag", "info", "{tmp}/garbage"], "mcap"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, make, args, words):
    if make == "empty":
        (tmp_path / "empty").mkdir()
    if make == "garbage":
        folder = tmp_path / "garbage"
        folder.mkdir()
        (folder / "garbage_0.mcap").write_bytes(b"not an mcap file at all" * 10)
    code = main([a.format(tmp=tmp_path) for a in args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("buildmpc: error:")
    assert words in err.lower()


def test_topic_filter_that_matches_nothing(run_bag, tmp_path, capsys):
    code = main(["bag", "export", str(run_bag), "-o", str(tmp_path), "--topics", "/nope"])
    assert code == 2
    assert "/nope" in capsys.readouterr().err
