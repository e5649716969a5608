"""``gacar plot RUN``: redraw a run's charts from its run file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from gacar.networks import size_row
from gacar.outputs import PNG, check_output_folder
from gacar.runs.folder import draw_run_charts, run_file
from gacar.runs.load import load_run

#: Every chart :func:`gacar.charts.draw_charts` may draw: ``gacar plot``'s own files in
#: the folder of the run it plots, redrawn there without --force (:mod:`gacar.outputs`).
CHARTS = ("fitness.png", "lifetime.png", "finish_time.png", "validation.png", "network_size.png")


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
    parser.add_argument(
        "--out",
        type=Path,
        help="where to draw (default: the run folder, where its charts are redrawn at will; "
        "elsewhere existing charts need --force, and another run's are never drawn over)",
    )
    parser.add_argument(
        "--force", action="store_true", help="draw over existing charts in the --out folder"
    )
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    home = run_file(args.run_folder).parent
    out = args.out or home
    option = "--out" if args.out else None
    check_output_folder(out, dict.fromkeys(CHARTS, PNG), option=option, force=args.force, home=home)
    run = load_run(args.run_folder)
    out.mkdir(parents=True, exist_ok=True)
    history = [g.stats for g in run.generations]
    sizes = [size_row(g.genomes, g.stats.best_car) for g in run.generations]
    for path in draw_run_charts(history, out, run.config.mode, sizes):
        print(path)
    return 0
