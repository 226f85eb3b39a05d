"""``buildmpc bag``: info, export, dataset, repair and replay-check of rosbag2 MCAP bags."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bag",
        help="inspect, export, repair bags; build training sets; replay checks",
        description="Tools for rosbag2-layout MCAP bags (metadata.yaml + .mcap).",
    )
    verbs = parser.add_subparsers(title="verbs", metavar="VERB")
    parser.set_defaults(handler=lambda args: parser.print_help() or 0)

    info = verbs.add_parser("info", help="topics, types, counts, time range (like ros2 bag info)")
    info.add_argument("bag", type=Path, help="bag folder")
    info.set_defaults(handler=_info)

    export = verbs.add_parser("export", help="topics to one tidy CSV per topic")
    export.add_argument("bag", type=Path, help="bag folder")
    export.add_argument("--output", "-o", type=Path, required=True, help="folder for the CSVs")
    export.add_argument("--topics", nargs="+", help="topics to export (default: all)")
    export.set_defaults(handler=_export)

    dataset = verbs.add_parser(
        "dataset", help="the model-identification training set, aligned on the control step"
    )
    dataset.add_argument("bags", type=Path, nargs="+", help="one or more bag folders")
    dataset.add_argument("--output", "-o", type=Path, required=True, help="dataset CSV to write")
    dataset.set_defaults(handler=_dataset)

    repair = verbs.add_parser(
        "repair", help="make a bag cut off by a hard kill readable (keeps a backup)"
    )
    repair.add_argument("bag", type=Path, help="bag folder")
    repair.set_defaults(handler=_repair)

    replay = verbs.add_parser(
        "replay-check",
        help="replay a closed-loop bag into a fresh controller and compare its outputs",
    )
    replay.add_argument("bag", type=Path, help="bag folder of a closed-loop run")
    replay.add_argument(
        "--controller",
        choices=("auto", "hysteresis", "mpc"),
        default="auto",
        help="controller to start (default: the one the bag recorded)",
    )
    replay.add_argument("--model", type=Path, help="model file for the mpc controller")
    replay.add_argument("--config", type=Path, help="params file (default: from the bag)")
    replay.add_argument(
        "--tolerance",
        type=float,
        default=1e-4,
        help="largest accepted duty difference for optimisers",
    )
    replay.set_defaults(handler=_replay_check)


def _info(args: argparse.Namespace) -> int:
    from buildmpc_ros.bags.tools import info

    print(info(args.bag))
    return 0


def _export(args: argparse.Namespace) -> int:
    from buildmpc_ros.bags.tools import export_csv

    for path in export_csv(args.bag, args.output, args.topics):
        print(path)
    return 0


def _dataset(args: argparse.Namespace) -> int:
    from buildmpc_ros.bags.dataset import dataset_from_bag, save_dataset_csv

    data = dataset_from_bag(args.bags if len(args.bags) > 1 else args.bags[0])
    path = save_dataset_csv(data, args.output)
    print(f"{len(data)} control steps x {len(data.room_names)} rooms -> {path}")
    return 0


def _repair(args: argparse.Namespace) -> int:
    from buildmpc_ros.bags.repair import repair

    print(repair(args.bag))
    return 0


def _replay_check(args: argparse.Namespace) -> int:
    from buildmpc_ros.tools.replay import replay_check

    report = replay_check(
        args.bag,
        controller=args.controller,
        model=args.model,
        config=args.config,
        tolerance=args.tolerance,
    )
    print(report)
    return 0 if report.ok else 1
