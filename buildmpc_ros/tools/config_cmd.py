"""``buildmpc config``: write the default params file (the building of config/apartment.yaml),
or with ``--block FLOORSxUNITS`` a block of that apartment (:mod:`buildmpc_ros.core.block`):
its building YAML and the params file the nodes and ``buildmpc run --config`` take."""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from buildmpc_ros.core.config import LoopConfig

HEADER = """\
# The default building: an apartment like the paper's test bed (UMAR, NEST, Empa): two
# bedrooms of identical plan (bedroom_1 with an exterior wall, bedroom_2 beside another unit),
# a living/kitchen area with large south-east windows, radiant ceiling panels on on/off
# valves, one heat meter for the unit. The site and weather are the packaged PVGIS typical
# year for 45 N 8 E. Units: SI, temperatures in degC, see the parameter names.
#
# The /** section is read by every node; the node sections hold node-specific parameters.
# Use: ros2 run buildmpc_ros <exe> --ros-args --params-file config/apartment.yaml
# Written by `buildmpc config`.
"""

#: Node-specific defaults, one section per executable.
NODE_DEFAULTS = {
    "plant_simulator": {
        "plant": {
            "start_time": "2025-01-10T00:00:00Z",
            "duration_days": 0.0,
            "seed": 0,
            "time_mode": "sim",
            "command_timeout_s": 20.0,
            "startup_wait_s": 10.0,
            "exit_when_finished": False,
            "wall_rate": 1.0,
        },
        "faults": {"scenario_file": ""},
    },
    "sensor_node": {
        "sensor": {
            "min_c": -10.0,
            "max_c": 50.0,
            "stale_after_s": 600.0,
            "freeze_after_s": 21600.0,
            "completion_timeout_s": 0.5,
        }
    },
    "forecast_node": {
        "forecast": {
            "weather_file": "",
            "error": {
                "model": "none",
                "ambient_sigma_k": 0.5,
                "ghi_sigma_fraction": 0.1,
                "seed": 0,
            },
        },
        "faults": {"scenario_file": "", "run_start": ""},
    },
    "valve_driver": {
        "pwm": {"min_on_s": 0.0, "min_off_s": 0.0, "tick_source": "plant", "duty_timeout_s": 15.0}
    },
    "hysteresis_controller": {
        "hysteresis": {"band_k": 1.0, "setpoint_source": "occupant", "mode": "auto"}
    },
    "mpc_node": {
        "mpc": {
            "model_file": "",
            "input_weight": 1.0,
            "slack_weight": 100.0,
            "time_limit_s": 10.0,
            "max_input_age_s": 600.0,
            "input_timeout_s": 2.0,
        },
        "faults": {"scenario_file": "", "run_start": ""},
    },
    "bag_recorder": {
        "recorder": {
            "output": "",
            "log_time": "header",
            "chunk_size_bytes": 1048576,
            "compression": "zstd",
            "overwrite": False,
            "flush_every_s": 5.0,
        }
    },
    "bag_player": {
        "player": {
            "bag": "",
            "rate": 1.0,
            "start_offset_s": 0.0,
            "duration_s": 0.0,
            "loop": False,
            "clock": True,
        }
    },
}


BLOCK_HEADER = """\
# A block of {rooms} rooms: the apartment like the paper's test bed repeated over {floors}
# floors x {units} units (buildmpc_ros/core/block.py). Party walls join the rooms of the units
# side by side, floors join the storeys; the bottom storey rests on the ground, the top storey
# has a flat roof. Rooms f<floor>_u<unit>_<room>, floor 1 at the bottom.
#
# Use: buildmpc run --config {params}
#   or ros2 run buildmpc_ros <exe> --ros-args --params-file {params}
# Written by `buildmpc config --block {floors}x{units}`.
"""


def default_params_document(config: LoopConfig | None = None) -> dict:
    config = config if config is not None else LoopConfig()
    document = {"/**": {"ros__parameters": config.to_dict()}}
    for node, params in NODE_DEFAULTS.items():
        document[node] = {"ros__parameters": params}
    return document


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "config",
        help="write the default params file (a starting point for a building)",
        description="Write the default ROS 2 params file: the building, comfort schedule, "
        "control step and every node's parameters.",
    )
    parser.add_argument(
        "--output",
        "-o",
        type=Path,
        help="file to write (default: stdout); with --block a folder (default: .)",
    )
    parser.add_argument(
        "--block",
        metavar="FLOORSxUNITS",
        help="write a block of the apartment instead, e.g. 4x8 (96 rooms): "
        "block_FxU.yaml (the building) and block_FxU_params.yaml in --output",
    )
    parser.set_defaults(handler=handle)


def write_block(shape: str, folder: Path) -> tuple[Path, Path]:
    """Write the block's building YAML and params file into ``folder``.

    Returns
    -------
    (building_path, params_path)

    Raises
    ------
    ValueError
        A malformed or out-of-range shape, or ``folder`` is an existing file.
    """
    from buildmpc_ros.core.block import block_building, parse_block_shape
    from buildmpc_ros.core.building import default_building

    floors, units = parse_block_shape(shape)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--output {folder} is a file; with --block it names a folder")
    building = block_building(default_building(), floors, units)
    config = LoopConfig(building=building)
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"block_{floors}x{units}"
    building_path = folder / f"{stem}.yaml"
    params_path = folder / f"{stem}_params.yaml"
    header = BLOCK_HEADER.format(
        rooms=len(building.rooms), floors=floors, units=units, params=params_path.name
    )
    building_path.write_text(
        header + yaml.safe_dump(building.to_dict(), sort_keys=False, width=100)
    )
    params_path.write_text(
        header + yaml.safe_dump(default_params_document(config), sort_keys=False, width=100)
    )
    return building_path, params_path


def handle(args: argparse.Namespace) -> int:
    if args.block is not None:
        paths = write_block(args.block, args.output if args.output is not None else Path("."))
        for path in paths:
            print(path)
        return 0
    text = HEADER + yaml.safe_dump(default_params_document(), sort_keys=False, width=100)
    if args.output is None:
        print(text, end="")
    else:
        args.output.write_text(text)
    return 0
