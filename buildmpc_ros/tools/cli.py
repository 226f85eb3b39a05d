"""``buildmpc``: the command-line entry of the tools, with subcommands in the style of ``ros2``.

Each subcommand lives in its own module that provides ``add_parser(subparsers)``; the parser's
``handler`` default takes the parsed arguments and returns an exit code. A user mistake (bad
option value, missing file, invalid configuration) raises ``ValueError`` or ``OSError`` and is
reported in one line with exit code 2, never with a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from buildmpc_ros import __version__

#: Subcommand modules, in the order ``--help`` lists them.
SUBCOMMAND_MODULES = (
    "buildmpc_ros.tools.run",
    "buildmpc_ros.tools.config_cmd",
    "buildmpc_ros.tools.bag",
    "buildmpc_ros.tools.train",
    "buildmpc_ros.tools.study",
    "buildmpc_ros.tools.compare",
    "buildmpc_ros.tools.fault_report",
    "buildmpc_ros.tools.soak",
    "buildmpc_ros.tools.bench",
    "buildmpc_ros.tools.validate",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="buildmpc",
        description="Tools of buildmpc_ros: closed-loop runs, bags, model training, studies, "
        "benchmarks.",
    )
    parser.add_argument("--version", action="version", version=f"buildmpc {__version__}")
    subparsers = parser.add_subparsers(title="commands", metavar="COMMAND")
    for module_name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name == module_name:
                continue  # subcommand not part of this build
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return int(handler(args) or 0)
    except KeyboardInterrupt:
        print("buildmpc: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as error:
        print(f"buildmpc: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
