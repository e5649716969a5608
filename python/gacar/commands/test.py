"""``gacar test NETWORK.json|RUN``: the test system, drive a network on fresh terrains.

A ``.json`` file is read as a network file (:mod:`gacar.network_file`); anything else
(a run folder or a run file) as a run, whose best network is tested: the genome with the
highest fitness over the whole run (the earliest of ties), as ``best_network.json`` holds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from gacar import test_system
from gacar.commands import add_road_options
from gacar.network_file import load_network
from gacar.run import load_run


def register(subparsers: Any) -> None:
    """Adds the ``test`` sub-command."""
    parser = subparsers.add_parser(
        "test",
        help="drive a trained network on fresh random terrains",
        description=(
            "Drive a network (a network .json file, or the best network of a run folder or "
            "run file) on fresh random terrains and report the share completed, the mean "
            "progress, the crash share and the mean finishing time."
        ),
    )
    add = parser.add_argument
    add("source", type=Path, metavar="NETWORK.json|RUN", help="a network file or a training run")
    add("--terrains", type=int, default=test_system.TERRAINS, help="terrains (default: 100)")
    add("--seed", type=int, default=0, help="seed the terrain seeds come from (default: 0)")
    add_road_options(parser)
    add(
        "--max-time",
        type=float,
        default=test_system.MAX_TIME,
        metavar="SECONDS",
        help=f"time limit per terrain (default: {test_system.MAX_TIME:g})",
    )
    add("--threads", type=int, help="terrains driven at once (default: all cores)")
    add("--json", action="store_true", help="print one JSON object instead of a table")
    parser.set_defaults(run=_run)


def network_to_test(source: Path) -> tuple[np.ndarray, tuple[int, ...], str]:
    """The genome, layer sizes and a description of what ``source`` names."""
    if source.suffix.lower() == ".json":
        network = load_network(source)
        meta = network.meta
        origin = f", generation {meta['generation']}" if "generation" in meta else ""
        return network.genome, network.layers, f"{source}{origin}"
    run = load_run(source)
    best = run.generation("best")
    index = int(np.argmax(best.fitness))
    description = f"{run.path}, generation {best.stats.generation}, car {index}"
    return best.genomes[index], run.config.layers, description


def _run(args: argparse.Namespace) -> int:
    genome, layers, description = network_to_test(args.source)
    report = test_system.test_network(
        genome,
        layers,
        terrains=args.terrains,
        seed=args.seed,
        roads=args.roads,
        straight_ratio=args.straight,
        candidates=args.candidates,
        max_time=args.max_time,
        threads=args.threads,
    )
    if args.json:
        print(json.dumps({"network": description, **report.to_dict()}, allow_nan=False))
    else:
        print(_table(report, description))
    return 0


def _table(report: test_system.TestReport, description: str) -> str:
    """The report as an aligned two-column table."""
    n = report.terrains
    completed = sum(r.completed for r in report.results)
    finish = report.mean_finish_time
    rows = [
        ("network", description),
        (
            "terrains",
            f"{n} (seed {report.seed}, {report.roads} tiles, {report.straight_ratio:.0%} "
            f"straight, best of {report.candidates}, at most {report.max_time:g} s each)",
        ),
        ("completed", f"{report.completion_rate:6.1%}  ({completed} of {n})"),
        ("progress", f"{report.mean_progress:6.1%}  mean share of checkpoints passed"),
        ("crashed", f"{report.crash_rate:6.1%}"),
        ("timed out", f"{report.timeout_rate:6.1%}"),
        (
            "finish time",
            "none completed" if finish is None else f"{finish:6.2f} s mean over completed",
        ),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"{name:<{width}}  {value}" for name, value in rows)
