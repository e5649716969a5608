"""``gacar plot RUN``: redraw a run's charts from its run file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gacar.networks import size_row
from gacar.runs.folder import draw_run_charts
from gacar.runs.load import load_run


def register(subparsers: Any) -> None:
    """Adds the ``plot`` sub-command."""
    parser = subparsers.add_parser(
        "plot",
        help="redraw the charts of a training run",
        description="Redraw the charts of a run folder: fitness.png, lifetime.png, "
        "finish_time.png (once a car has finished), validation.png (with validation) and, "
        "for a NEAT run, network_size.png.",
    )
    parser.add_argument(
        "run_folder", type=Path, metavar="RUN", help="a gacar train output folder or run file"
    )
    parser.add_argument("--out", type=Path, help="where to draw (default: the run folder)")
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    run = load_run(args.run_folder)
    out = args.out or run.path.parent
    out.mkdir(parents=True, exist_ok=True)
    history = [g.stats for g in run.generations]
    sizes = [size_row(g.genomes, g.stats.best_car) for g in run.generations]
    for path in draw_run_charts(history, out, run.config.mode, sizes):
        print(path)
    return 0
