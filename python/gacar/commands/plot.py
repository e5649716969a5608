"""``gacar plot RUN``: redraw a run's charts from its run file, and complete its folder:
a summary or best network the run folder lacks (a run killed before it wrote them) is
written again from the run file (:func:`gacar.runs.folder.complete_run`)."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path
from typing import Any

from gacar.errors import GacarError, GacarWarning
from gacar.networks import size_row
from gacar.outputs import JSON, NETWORK, PNG, check_output_folder, locked
from gacar.runs.folder import (
    BEST_NETWORK,
    RUN_FILE,
    SUMMARY,
    complete_run,
    draw_run_charts,
    is_complete,
    run_file,
)
from gacar.runs.load import Run, load_run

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
        "for a NEAT run, network_size.png; a summary.json or best_network.json the run "
        "folder lacks is written again from its run file.",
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


#: What ``gacar plot`` writes into the run folder it completes, besides charts.
COMPLETED = {SUMMARY: JSON, BEST_NETWORK: NETWORK}


def _run(args: argparse.Namespace) -> int:
    path = run_file(args.run_folder)
    home = path.parent
    out = args.out or home
    option = "--out" if args.out else None
    check_output_folder(out, dict.fromkeys(CHARTS, PNG), option=option, force=args.force, home=home)
    run = load_run(args.run_folder)
    # A run folder's summary and network belong there; a run being trained writes its own.
    complete = (
        path.name == RUN_FILE
        and bool(run.generations)
        and not locked(path)
        and not is_complete(home, len(run.generations))
    )
    if complete:
        check_output_folder(home, COMPLETED, home=home)  # before anything is written
    out.mkdir(parents=True, exist_ok=True)
    history = [g.stats for g in run.generations]
    sizes = [size_row(g.genomes, g.stats.best_car) for g in run.generations]
    for chart in draw_run_charts(history, out, run.config.mode, sizes):
        print(chart)
    for written in _complete(run, home) if complete else []:
        print(f"{written} (re-created from the run file)")
    return 0


def _complete(run: Run, folder: Path) -> list[Path]:
    """The summary and best network of ``run``'s folder, re-created where missing or of
    other generations than the run file's (:func:`~gacar.runs.folder.complete_run`)."""
    from gacar.trainer import Trainer  # made only for a folder to complete

    try:
        return complete_run(Trainer.resume(run), folder)
    except (OSError, GacarError) as exc:  # a folder it may not write, a run it cannot resume
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        warnings.warn(
            f"{folder}: its summary and best network cannot be written again ({reason})",
            GacarWarning,
            stacklevel=2,
        )
        return []
