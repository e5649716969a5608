"""``gacar test NETWORK.json|RUN``: the test system, drive a network on fresh terrains.

A ``.json`` file is read as a network file (:mod:`gacar.network_file`); anything else
(a run folder or a run file) as a run, whose best network is tested: the one
``best_network.json`` holds (the best validated car, or in a run without validation the
fittest car, the earliest of ties). The README's hand-written driver drives the same
terrains as the baseline, reported beside the network (``--no-baseline`` skips it);
``--baseline planner`` (or ``both``) drives each road's reference drive with the
planner instead (or as well) and reports each road's limit: its lower bound, its
reference time, and every driver's time over the reference (:mod:`gacar.limit`).
``--html FILE`` writes a viewer page of the network driving one test road to its end,
its network drawn, the hand-written baseline beside it (:mod:`gacar.road_drives`).
The network senses the roads with its own rays (a network file's ``rays``, a run's
``TrainConfig.rays``); the baselines with the paper's five.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NamedTuple

from gacar import test_system
from gacar._core import Graphs
from gacar.commands import (
    add_backend_options,
    add_road_options,
    add_rule_options,
    evaluator_from_args,
    rule_settings,
    threads_argument,
)
from gacar.driving_score import PEDESTRIAN_PENALTY, RED_LIGHT_PENALTY, STOP_SIGN_PENALTY
from gacar.errors import GacarError
from gacar.limit.reference import check_casadi
from gacar.network_file import load_network
from gacar.networks import Genome, member
from gacar.outputs import HTML, check_output
from gacar.road_file import load_road
from gacar.rules import rule_sensors
from gacar.runs.load import load_run
from gacar.sensors import RaySettings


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
        choices=BASELINES,
        default="hand",
        help="also drive on the same terrains the README's hand-written driver (hand, the "
        "default), the planner of each road's reference drive with the road's lower bound "
        'and reference time (planner; pip install "gacar[optimal]"), or both',
    )
    add("--no-baseline", dest="baseline", action="store_const", const="none",
        help="drive the network alone")  # fmt: skip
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
    add(
        "--html",
        type=Path,
        metavar="FILE",
        help="also write a viewer page of the network driving one of the roads to its end, "
        "its network drawn, the hand-written baseline beside it (unless --no-baseline); an "
        "existing HTML page only with --force, never a run's or a network file",
    )
    add(
        "--html-road",
        type=int,
        default=0,
        metavar="K",
        help="the road the --html page shows, an index into the test's roads (default: 0)",
    )
    add("--force", action="store_true", help="write over an existing HTML page given as --html")
    parser.set_defaults(run=_run)


class NetworkToTest(NamedTuple):
    """What ``gacar test`` drives: the network (a genome, or a graph network), its layer
    sizes, a description of where it came from and the rays its cars sense."""

    genome: Genome
    layers: tuple[int, ...]
    description: str
    rays: RaySettings


def network_to_test(source: Path) -> NetworkToTest:
    """The network ``source`` names (a network file's, or a run's best) with its layers,
    description and rays (the file's, or the run's ``TrainConfig.rays``)."""
    if source.suffix.lower() == ".json":
        network = load_network(source)
        meta = network.meta
        origin = f", generation {meta['generation']}" if "generation" in meta else ""
        return NetworkToTest(network.genome, network.layers, f"{source}{origin}", network.rays)
    run = load_run(source)
    best = run.generation("best")
    index = best.stats.best_car
    description = f"{run.path}, generation {best.stats.generation}, car {index}"
    genome = member(best.genomes, index)
    return NetworkToTest(genome, run.config.layers, description, run.config.rays)


def _run(args: argparse.Namespace) -> int:
    if args.html is not None:  # before anything is driven
        check_output(args.html, HTML, option="--html", force=args.force)
        roads = 1 if args.road is not None else args.terrains
        if not 0 <= args.html_road < max(roads, 1):
            raise GacarError(f"--html-road must be 0 to {roads - 1} (the test's roads), "
                             f"got {args.html_road}")  # fmt: skip
    elif args.html_road != 0:
        raise GacarError("--html-road picks the road of the --html page: give --html FILE")
    genome, layers, description, rays = network_to_test(args.source)
    rules = rule_settings(args)
    road = None
    if args.road is not None:
        if rules is not None:
            raise GacarError("--road FILE has its own rules: drop --rules and the shares")
        road = load_road(args.road)
    ruled = rules is not None or (road is not None and road.has_rules)
    planning = args.baseline in ("planner", "both")
    if planning:
        if ruled:
            raise GacarError(f"--baseline {args.baseline}: the planner drives roads without rules")
        check_casadi()
    inputs = rule_sensors(ruled, rays).inputs
    reads = genome.inputs if isinstance(genome, Graphs) else layers[0]
    if reads != inputs:
        sensing = "" if rays.is_paper else f" sensing its {rays.count} rays"
        if road is not None:
            raise GacarError(
                f"{description}: a network of {reads} inputs, not the {inputs} of cars"
                f"{sensing} on {args.road}, a road {'with' if ruled else 'without'} rules"
            )
        wanted = "without --rules" if rules else "with --rules"
        raise GacarError(
            f"{description}: a network of {reads} inputs, not the {inputs} of cars{sensing} "
            f"on roads {'with' if rules else 'without'} rules; test it {wanted}"
        )
    settings = {
        "terrains": args.terrains,
        "seed": args.seed,
        "roads": args.roads,
        "straight_ratio": args.straight,
        "candidates": args.candidates,
        "max_time": args.max_time,
        "threads": args.threads,
        "road": road,
    }
    evaluator = evaluator_from_args(args)
    try:
        report = test_system.test_network(
            genome, layers, **settings, rules=rules, evaluator=evaluator, rays=rays
        )
    finally:
        if evaluator is not None:
            evaluator.close()
    driver = test_system.rule_following_driver if ruled else test_system.hand_written_driver
    columns = {"network": report}
    if args.baseline in ("hand", "both"):
        columns["baseline"] = test_system.test_controller(driver, **settings, rules=rules)
    limits = None
    if planning:
        columns["planner"] = test_system.test_planner(**settings)
        shape = {k: v for k, v in settings.items() if k != "max_time"}
        limits = test_system.road_limits(**shape)
    names = {"baseline": RULE_BASELINE if ruled else BASELINE, "planner": PLANNER}
    if args.json:
        document: dict[str, Any] = {"network": description}
        for key, column in columns.items():
            part = column.to_dict()
            if limits is not None:
                part["mean_over_reference"] = limits.mean_ratio(column)
                for row, ratio in zip(part["per_terrain"], limits.ratios(column), strict=True):
                    row["over_reference"] = ratio
            if key == "network":
                document.update(part)
            else:
                document[key] = {"driver": names[key], **part}
        if limits is not None:
            document["limit"] = limits.to_dict()
        print(json.dumps(document, allow_nan=False))
    else:
        print(_table(columns, description, names, limits))
    if args.html is not None:
        _write_page(args.html, report, args.html_road, "baseline" in columns, args.json)
    return 0


def _write_page(
    html: Path, report: test_system.TestReport, road: int, beside: bool, quiet: bool
) -> None:
    """Writes the viewer page of ``report``'s network on its road ``road`` to ``html``,
    the baseline beside it if ``beside``; says where (on stderr if ``quiet``: stdout is
    then one JSON object)."""
    from gacar.road_drives import report_data
    from gacar.viewer import write_viewer

    write_viewer(html, report_data(report, road, None if beside else {}))
    print(f"viewer: {html}", file=sys.stderr if quiet else sys.stdout)


#: The drivers ``--baseline`` adds beside the network (``none``: ``--no-baseline``).
BASELINES = ("hand", "planner", "both")
#: How the baselines are named in the report.
BASELINE = "hand-written driver (README)"
RULE_BASELINE = "rule-following hand-written driver (README)"
PLANNER = "planner of each road's reference drive (gacar.limit)"


def _table(
    columns: dict[str, test_system.TestReport],
    description: str,
    names: dict[str, str],
    limits: test_system.Limits | None = None,
) -> str:
    """The reports as an aligned table, one column each (the network first); with
    ``limits``, each column's time over the reference and rows for the roads' limits."""
    report = columns["network"]
    n = report.terrains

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
        cells += [("driving score", lambda r: f"{r.mean_driving_score:6.4f}")]
        for name in (*test_system.Infractions.KINDS, "speeding_time"):
            unit = " s" if name == "speeding_time" else ""
            cells.append((name.replace("_", " "), _infraction(name, unit)))
    if limits is not None:
        cells.append(("over reference", _over_reference(limits)))
    header = ["", *columns]
    rows = [header] + [[name, *(cell(r) for r in columns.values())] for name, cell in cells]
    if limits is not None:
        bounds, references = limits.lower_bounds, limits.references
        rows += [
            ["lower bound", f"{sum(bounds) / len(bounds):6.2f} s"],
            ["reference", f"{sum(references) / len(references):6.2f} s"],
        ]
    widths = [max(len(row[i]) for row in rows if i < len(row)) for i in range(len(header))]
    lines = [
        f"network   {description}",
        *(f"{key:<9} {names[key]}" for key in columns if key != "network"),
        f"terrains  {n} (seed {report.seed}, {report.roads} tiles, {report.straight_ratio:.0%} "
        f"straight, best of {report.candidates}, at most {report.max_time:g} s each)",
        "",
    ]
    lines += [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=False)).rstrip() for row in rows
    ]
    lines.append("(progress: mean share of checkpoints passed; finish time: mean over completed)")
    if limits is not None:
        lines.append(
            "(over reference: mean of each completed road's time over its reference; lower "
            "bound: no drive is faster;\n reference: minimum time under the car model, "
            "CasADi/IPOPT; both means over the terrains)"
        )
    if report.rules is not None:
        lines.append(
            f"(driving score: CARLA's form, progress x {PEDESTRIAN_PENALTY} per pedestrian "
            f"hit x {RED_LIGHT_PENALTY} per red light x {STOP_SIGN_PENALTY} per stop sign x "
            "the share of time within the speed limit; infractions: total, per km driven)"
        )
    return "\n".join(lines)


def _over_reference(limits: test_system.Limits) -> Any:
    """A table cell: the mean of a report's times over each road's reference."""

    def cell(r: test_system.TestReport) -> str:
        ratio = limits.mean_ratio(r)
        return "none completed" if ratio is None else f"{ratio:6.3f}"

    return cell


def _infraction(name: str, unit: str) -> Any:
    """A table cell: an infraction's total over the terrains and its rate per km."""

    def cell(r: test_system.TestReport) -> str:
        counted = r.infraction_totals()[name]
        return f"{counted['total']:g}{unit} ({counted['per_km']:.2f}/km)"

    return cell
