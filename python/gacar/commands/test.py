"""``gacar test NETWORK.json|RUN``: the test system, drive a network on fresh terrains.

A ``.json`` file is read as a network file (:mod:`gacar.network_file`); anything else
(a run folder or a run file) as a run, whose best network is tested: the one
``best_network.json`` holds (the best validated car, or in a run without validation the
fittest car, the earliest of ties). The README's hand-written driver drives the same
terrains as the baseline, reported beside the network (``--no-baseline`` skips it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from gacar import test_system
from gacar._core import Graphs
from gacar.commands import add_road_options, add_rule_options, rule_settings, threads_argument
from gacar.driving_score import PEDESTRIAN_PENALTY, RED_LIGHT_PENALTY, STOP_SIGN_PENALTY
from gacar.errors import GacarError
from gacar.evaluators import add_backend_options, evaluator_from_args
from gacar.network_file import load_network
from gacar.networks import Network, member
from gacar.road_file import load_road
from gacar.rules import rule_sensors
from gacar.runs.load import load_run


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
        default=None,
        metavar="SECONDS",
        help=f"time limit per terrain (default: {test_system.MAX_TIME:g}, with --rules "
        f"{test_system.RULES_MAX_TIME:g})",
    )
    add("--threads", type=threads_argument, help="terrains driven at once (default: all cores)")
    add_backend_options(parser)
    add(
        "--baseline",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also drive the README's hand-written driver on the same terrains (default: yes)",
    )
    add_rule_options(
        parser,
        "roads with rules (gacar.RuleSettings' defaults) for a network trained on them: "
        "report infractions and the driving score; the baseline obeys the rules",
    )
    add(
        "--road",
        type=Path,
        metavar="FILE",
        help="drive this road file (a user's road, gacar terrain --save) instead of fresh "
        "terrains, with its own rules (a network sensing rules for a road with rules)",
    )
    add("--json", action="store_true", help="print one JSON object instead of a table")
    parser.set_defaults(run=_run)


def network_to_test(source: Path) -> tuple[Network, tuple[int, ...], str]:
    """The network (a genome, or a graph network), layer sizes and a description of what
    ``source`` names."""
    if source.suffix.lower() == ".json":
        network = load_network(source)
        meta = network.meta
        origin = f", generation {meta['generation']}" if "generation" in meta else ""
        return network.genome, network.layers, f"{source}{origin}"
    run = load_run(source)
    best = run.generation("best")
    index = best.stats.best_car
    description = f"{run.path}, generation {best.stats.generation}, car {index}"
    return member(best.genomes, index), run.config.layers, description


def _run(args: argparse.Namespace) -> int:
    genome, layers, description = network_to_test(args.source)
    rules = rule_settings(args)
    road = None
    if args.road is not None:
        if rules is not None:
            raise GacarError("--road FILE has its own rules: drop --rules and the shares")
        road = load_road(args.road)
    ruled = rules is not None or (road is not None and road.has_rules)
    inputs = rule_sensors(ruled).inputs
    if not isinstance(genome, Graphs) and layers[0] != inputs:
        if road is not None:
            raise GacarError(
                f"{description}: a network of {layers[0]} inputs, not the {inputs} of cars on "
                f"{args.road}, a road {'with' if ruled else 'without'} rules"
            )
        wanted = "without --rules" if rules else "with --rules"
        raise GacarError(
            f"{description}: a network of {layers[0]} inputs, not the {inputs} of cars on "
            f"roads {'with' if rules else 'without'} rules; test it {wanted}"
        )
    settings = {
        "terrains": args.terrains,
        "seed": args.seed,
        "roads": args.roads,
        "straight_ratio": args.straight,
        "candidates": args.candidates,
        "max_time": args.max_time,
        "threads": args.threads,
        "rules": rules,
        "road": road,
    }
    evaluator = evaluator_from_args(args)
    try:
        report = test_system.test_network(genome, layers, **settings, evaluator=evaluator)
    finally:
        if evaluator is not None:
            evaluator.close()
    driver = test_system.rule_following_driver if ruled else test_system.hand_written_driver
    baseline = test_system.test_controller(driver, **settings) if args.baseline else None
    if args.json:
        document = {"network": description, **report.to_dict()}
        if baseline is not None:
            name = RULE_BASELINE if ruled else BASELINE
            document["baseline"] = {"driver": name, **baseline.to_dict()}
        print(json.dumps(document, allow_nan=False))
    else:
        print(_table(report, description, baseline))
    return 0


#: How the baseline is named in the report.
BASELINE = "hand-written driver (README)"
RULE_BASELINE = "rule-following hand-written driver (README)"


def _table(
    report: test_system.TestReport,
    description: str,
    baseline: test_system.TestReport | None = None,
) -> str:
    """The report as an aligned table: one column for the network, one for the baseline."""
    n = report.terrains
    columns = [report] if baseline is None else [report, baseline]

    def completed(r: test_system.TestReport) -> str:
        return f"{r.completion_rate:6.1%} ({sum(x.completed for x in r.results)} of {n})"

    def finish(r: test_system.TestReport) -> str:
        return "none completed" if r.mean_finish_time is None else f"{r.mean_finish_time:6.2f} s"

    cells = [
        ("completed", completed),
        ("progress", lambda r: f"{r.mean_progress:6.1%}"),
        ("crashed", lambda r: f"{r.crash_rate:6.1%}"),
        ("timed out", lambda r: f"{r.timeout_rate:6.1%}"),
        ("finish time", finish),
    ]
    if report.rules is not None:
        cells += [("driving score", lambda r: f"{r.mean_driving_score:6.3f}")]
        for name in (*test_system.Infractions.KINDS, "speeding_time"):
            unit = " s" if name == "speeding_time" else ""
            cells.append((name.replace("_", " "), _infraction(name, unit)))
    header = ["", "network"] + ([] if baseline is None else ["baseline"])
    rows = [header] + [[name, *(cell(r) for r in columns)] for name, cell in cells]
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = [
        f"network   {description}",
        *([f"baseline  {RULE_BASELINE if report.rules else BASELINE}"] if baseline else []),
        f"terrains  {n} (seed {report.seed}, {report.roads} tiles, {report.straight_ratio:.0%} "
        f"straight, best of {report.candidates}, at most {report.max_time:g} s each)",
        "",
    ]
    lines += [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows
    ]
    lines.append("(progress: mean share of checkpoints passed; finish time: mean over completed)")
    if report.rules is not None:
        lines.append(
            f"(driving score: CARLA's form, progress x {PEDESTRIAN_PENALTY} per pedestrian "
            f"hit x {RED_LIGHT_PENALTY} per red light x {STOP_SIGN_PENALTY} per stop sign x "
            "the share of time within the speed limit; infractions: total, per km driven)"
        )
    return "\n".join(lines)


def _infraction(name: str, unit: str) -> Any:
    """A table cell: an infraction's total over the terrains and its rate per km."""

    def cell(r: test_system.TestReport) -> str:
        counted = r.infraction_totals()[name]
        return f"{counted['total']:g}{unit} ({counted['per_km']:.2f}/km)"

    return cell
