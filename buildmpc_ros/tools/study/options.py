"""The options of ``buildmpc study``: its parser and the effective options of a run."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

from buildmpc_ros.tools.cluster import Engine, add_engine_arguments
from buildmpc_ros.tools.study.models import (
    DEFAULT_FAMILIES,
    DEFAULT_SIZES,
    KNOWN_FAMILIES,
    StudyModel,
    armax_variants,
    paper_models,
)
from buildmpc_ros.tools.study.results import PERCENTILES
from buildmpc_ros.tools.weather_option import add_weather_argument

DEFAULT_DAYS = 365.0
#: Repetitions of the paper's study (the default).
PAPER_REPETITIONS = 100
QUICK_DAYS = 21
QUICK_SIZES = (1, 2)
QUICK_REPETITIONS = 2


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    # Long: one declaration per option, in the order --help lists them.
    parser = subparsers.add_parser(
        "study",
        help="sample efficiency: 1-hour prediction error versus weeks of training data",
        description="The paper's numerical case study: weekly folds of a year of baseline "
        "operation, models trained on random subsets of weeks and validated on the rest "
        f"(MSE of the 1-hour open-loop prediction); median and {PERCENTILES[0]:g}/"
        f"{PERCENTILES[-1]:g} %% percentiles over repetitions, figures, tables and a report.",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--data", type=Path, help="dataset CSV to use instead of simulating")
    source.add_argument(
        "--year-start",
        default=None,
        help="start of the simulated year, ISO date UTC (default 2025-01-01)",
    )
    parser.add_argument(
        "--days",
        type=float,
        help=f"simulated days (default {DEFAULT_DAYS:g}; --quick {QUICK_DAYS})",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the simulation and of the draws"
    )
    add_weather_argument(parser)
    parser.add_argument(
        "--repetitions",
        type=int,
        help=f"repetitions (default {PAPER_REPETITIONS}; --quick {QUICK_REPETITIONS})",
    )
    parser.add_argument(
        "--repetitions-cap",
        type=_caps,
        metavar="MODEL=N[,MODEL=N]",
        help="run these models for their first N repetitions only (e.g. picnn=5)",
    )
    parser.add_argument(
        "--sizes",
        type=_sizes,
        help=f"training sizes in weeks (default {','.join(map(str, DEFAULT_SIZES))})",
    )
    parser.add_argument(
        "--families",
        type=_families,
        help=f"model families of the first figure (default {','.join(DEFAULT_FAMILIES)})",
    )
    parser.add_argument(
        "--armax-variants",
        action="store_true",
        help="also the ARMAX input / positivity variants (the paper's second figure)",
    )
    parser.add_argument(
        "--jobs", type=int, default=2, help="local worker processes (default 2; 1: no workers)"
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=Path("results/sample_efficiency"),
        help="folder for figures, tables and the report",
    )
    parser.add_argument(
        "--cache-dir",
        type=Path,
        help="folder of the generated data set (default OUTPUT/cache)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"tiny study for tests: {QUICK_DAYS} days, {QUICK_REPETITIONS} repetitions, sizes "
        f"{','.join(map(str, QUICK_SIZES))}, small RF and ICNN",
    )
    parser.add_argument(
        "--notes",
        type=Path,
        help="Markdown file whose text report.md includes as its section Notes",
    )
    add_engine_arguments(
        parser, "reuse the fits stored in CACHE_DIR/fits by earlier runs (also interrupted ones)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    from buildmpc_ros.tools.study.command import handle

    parser.set_defaults(handler=handle)


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not sizes or any(s < 1 for s in sizes) or len(set(sizes)) != len(sizes):
        raise argparse.ArgumentTypeError(f"sizes must be distinct positive integers, got {text!r}")
    return tuple(sorted(sizes))


def _caps(text: str) -> dict[str, int]:
    caps: dict[str, int] = {}
    for part in text.split(","):
        name, _, value = part.partition("=")
        try:
            count = int(value)
        except ValueError:
            count = 0
        if not name.strip() or count < 1 or name.strip() in caps:
            raise argparse.ArgumentTypeError(
                f"expected MODEL=N pairs with N >= 1, each model once, got {text!r}"
            )
        caps[name.strip()] = count
    return caps


def _families(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    known = KNOWN_FAMILIES
    unknown = [n for n in names if n not in known]
    if not names or unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(
            f"families must be distinct names from {','.join(known)}, got {text!r}"
        )
    return names


@dataclass
class StudyOptions:
    """Effective options of a study run (after ``--quick`` defaults)."""

    data: Path | None
    year_start: str
    days: float
    seed: int
    repetitions: int
    caps: dict[str, int]
    sizes: tuple[int, ...]
    families: tuple[str, ...]
    armax_variants: bool
    jobs: int
    output: Path
    cache_dir: Path
    quick: bool
    progress: bool
    resume: bool = True
    notes: Path | None = None
    weather: Path | None = None
    scheduler: str | None = None
    worker_threads: int = 1

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> StudyOptions:
        quick = bool(args.quick)
        options = cls(
            data=args.data,
            year_start=args.year_start or "2025-01-01",
            days=args.days if args.days is not None else (QUICK_DAYS if quick else DEFAULT_DAYS),
            seed=args.seed,
            repetitions=args.repetitions or (QUICK_REPETITIONS if quick else PAPER_REPETITIONS),
            caps=dict(args.repetitions_cap or {}),
            sizes=args.sizes or (QUICK_SIZES if quick else DEFAULT_SIZES),
            families=args.families or DEFAULT_FAMILIES,
            armax_variants=bool(args.armax_variants),
            jobs=args.jobs,
            output=args.output,
            cache_dir=args.cache_dir or args.output / "cache",
            quick=quick,
            progress=not args.no_progress,
            resume=bool(args.resume),
            notes=args.notes,
            weather=args.weather,
            scheduler=args.scheduler,
            worker_threads=args.worker_threads,
        )
        if options.notes is not None and not options.notes.is_file():
            raise ValueError(f"--notes file not found: {options.notes}")
        if args.repetitions is not None and args.repetitions < 1:
            raise ValueError(f"--repetitions must be >= 1, got {args.repetitions}")
        if not 1 <= options.jobs <= 64:
            raise ValueError(f"--jobs must be in [1, 64], got {options.jobs}")
        if not (math.isfinite(options.days) and options.days >= 7):
            raise ValueError(f"--days must be at least 7 (one week), got {options.days}")
        if args.data is not None and args.days is not None:
            raise ValueError("--days applies to the simulated data, not to --data")
        if args.data is not None and args.weather is not None:
            raise ValueError("--weather applies to the simulated data, not to --data")
        if options.worker_threads < 1:
            raise ValueError(f"--worker-threads must be >= 1, got {options.worker_threads}")
        return options

    @property
    def engine(self) -> Engine:
        """Where the fits run and whether stored ones are reused."""
        return Engine(
            jobs=self.jobs,
            scheduler=self.scheduler,
            resume=self.resume,
            progress=self.progress,
            worker_threads=self.worker_threads,
        )

    def command(self) -> str:
        """The command line that reproduces this run, every option spelled out."""
        parts = ["buildmpc", "study"]
        if self.data is not None:
            parts += ["--data", str(self.data)]
        else:
            parts += ["--year-start", self.year_start, "--days", f"{self.days:g}"]
            if self.weather is not None:
                parts += ["--weather", str(self.weather)]
        parts += [
            "--seed",
            str(self.seed),
            "--repetitions",
            str(self.repetitions),
        ]
        if self.caps:
            parts += ["--repetitions-cap", ",".join(f"{k}={v}" for k, v in self.caps.items())]
        parts += [
            "--sizes",
            ",".join(str(s) for s in self.sizes),
            "--families",
            ",".join(self.families),
        ]
        if self.armax_variants:
            parts.append("--armax-variants")
        parts += ["--jobs", str(self.jobs)]
        if self.scheduler is not None:
            parts += ["--scheduler", self.scheduler]
        if self.worker_threads != 1:
            parts += ["--worker-threads", str(self.worker_threads)]
        parts += ["--output", str(self.output)]
        if self.notes is not None:
            parts += ["--notes", str(self.notes)]
        if self.quick:
            parts.append("--quick")
        return " ".join(parts)


def study_models(options: StudyOptions) -> tuple[list[StudyModel], list[StudyModel]]:
    """The models of the first figure and of the variants figure (possibly empty)."""
    catalogue = paper_models(options.quick)
    families = [catalogue[f] for f in options.families]
    variants = armax_variants() if options.armax_variants else []
    return families, variants


def unique_models(families: list[StudyModel], variants: list[StudyModel]) -> list[StudyModel]:
    """The models of both figures, each once ("armax" is in both)."""
    models: list[StudyModel] = []
    for model in [*families, *variants]:
        if model.name not in {m.name for m in models}:
            models.append(model)
    return models
