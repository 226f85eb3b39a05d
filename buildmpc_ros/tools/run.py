"""``buildmpc run``: the closed loop for some sim days, then KPIs, a bag and a figure."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from buildmpc_ros.core.units import DAY_S
from buildmpc_ros.nodes.base import EXECUTORS
from buildmpc_ros.tools.loop import CONTROLLERS, SEASONS, LoopOptions, read_loop_config, run_loop
from buildmpc_ros.tools.weather_option import add_weather_argument


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run the closed loop (plant, sensors, forecast, estimator, controller, valves)",
        description="Run the whole closed loop as ROS 2 nodes in one process, in lock step on "
        "sim time, record a bag, print the KPI table and write a PNG figure.",
    )
    parser.add_argument("--start", default="2025-01-10", help="start date/time, ISO 8601 UTC")
    parser.add_argument("--days", type=float, default=14.0, help="sim-time duration in days")
    parser.add_argument(
        "--season",
        choices=SEASONS,
        default="auto",
        help="heating or cooling, or the building's seasonal switch (auto)",
    )
    parser.add_argument("--controller", choices=CONTROLLERS, default="hysteresis")
    parser.add_argument("--model", type=Path, help="model file for --controller mpc")
    parser.add_argument("--config", type=Path, help="ROS 2 params file of the building")
    parser.add_argument(
        "--output",
        type=Path,
        help="bag folder to write (default bags/<controller>_<start>_<days>d)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    parser.add_argument("--seed", type=int, default=0, help="seed of sensor and meter noise")
    parser.add_argument(
        "--faults",
        type=Path,
        help="fault scenario YAML the nodes play (starts in hours count from --start)",
    )
    add_weather_argument(parser)
    parser.add_argument(
        "--executor",
        choices=sorted(EXECUTORS),
        default="events",
        help="rclpy executor of the graph (default events: rclpy's EventsExecutor)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--json", type=Path, help="also write the KPIs as JSON to this file")
    parser.set_defaults(handler=handle)


def default_output(args: argparse.Namespace) -> Path:
    days = f"{args.days:g}".replace(".", "p")
    return Path("bags") / f"{args.controller}_{args.start[:10]}_{days}d"


def handle(args: argparse.Namespace) -> int:
    from buildmpc_ros.bags.dataset import dataset_from_bag
    from buildmpc_ros.tools.progress import SimProgress
    from buildmpc_ros.tools.report import plot_run, run_kpis

    output = args.output or default_output(args)
    if output.exists() and any(output.iterdir()) and not args.overwrite:
        raise ValueError(f"{output} exists; choose another --output or pass --overwrite")
    options = LoopOptions(
        start=args.start,
        days=args.days,
        season=args.season,
        controller=args.controller,
        output=output,
        seed=args.seed,
        model=args.model,
        faults=args.faults,
        executor=args.executor,
        weather=args.weather,
        **({"config": args.config} if args.config else {}),
    )
    config = read_loop_config(options)
    if args.overwrite and output.exists():
        _remove_bag(output)
    with SimProgress(enabled=not args.no_progress, desc=f"{args.controller}") as progress:
        result = run_loop(options, progress=progress.update)
    dataset = dataset_from_bag(output)
    kpis = run_kpis(dataset, config.comfort)
    figure = plot_run(
        dataset,
        config.comfort,
        output.with_suffix(".png"),
        title=f"{args.controller}, {args.season}, from {args.start}, {args.days:g} days",
    )
    print(kpis.table())
    print(f"sim time   {result.sim_s / DAY_S:.2f} days")
    print(f"wall time  {result.wall_s:.1f} s (sim-time speed-up {result.speedup:,.0f}x)")
    print(f"lost valve commands  {result.lost_commands}")
    print(f"bag        {output}")
    print(f"figure     {figure}")
    if args.json:
        summary = {
            "kpis": kpis.to_dict(),
            "wall_s": result.wall_s,
            "sim_s": result.sim_s,
            "speedup": result.speedup,
            "lost_commands": result.lost_commands,
            "bag": str(output),
            "figure": str(figure),
        }
        args.json.write_text(json.dumps(summary, indent=2))
    return 0


def _remove_bag(folder: Path) -> None:
    """Remove a previous bag (only bag files: metadata.yaml and .mcap)."""
    for path in folder.iterdir():
        if path.name == "metadata.yaml" or path.suffix == ".mcap":
            path.unlink()
        else:
            raise ValueError(f"{folder} holds {path.name}, which is not a bag file; not removed")
