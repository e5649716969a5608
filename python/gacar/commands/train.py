"""``gacar train``: a training run from the command line.

Without options it trains gacar's default driver for unseen roads (``TrainConfig()``);
``--paper`` (with ``--mode consistency|efficiency``) is the paper's single-road run.
"""

from __future__ import annotations

import argparse
import re
import time
from contextlib import ExitStack
from dataclasses import fields, replace
from datetime import datetime
from pathlib import Path
from typing import Any

from gacar.commands import (
    RULE_SHARES,
    add_backend_options,
    add_road_options,
    add_rule_options,
    evaluator_from_args,
    rule_settings,
    threads_argument,
)
from gacar.commands.plot import CHARTS
from gacar.commands.watch import (
    add_server_options,
    live_server,
    open_page,
    server_options_given,
)
from gacar.config import (
    MODES,
    PANEL_FITNESS,
    RULES_RUN,
    STRATEGIES,
    LifetimeSettings,
    TerrainSettings,
    TrainConfig,
    layers_sensing,
)
from gacar.errors import GacarError
from gacar.evaluators import Evaluator, EvaluatorError
from gacar.imitation import TEACHERS, paper_ray_columns
from gacar.live.feed import RunFeed
from gacar.outputs import JSON, NETWORK, PNG, check_output_folder
from gacar.road_file import Road, load_road
from gacar.rules import RULE_LAYERS, RoadRules, RuleSettings
from gacar.runs.codec import RunExistsError, RunWriter, holds_run
from gacar.runs.folder import (
    RUN_FILE,
    RunRecorder,
    complete_run,
    describe_run,
    run_file,
    write_run,
)
from gacar.runs.load import load_run
from gacar.runs.schema import Generation
from gacar.sensors import DEFAULT_RANGE, MAX_RAY_RANGE, MAX_RAYS, PAPER_RAYS, RaySettings
from gacar.strategies import LibraryError, strategy_class
from gacar.trainer import Trainer

#: Options that set up a new run; ``--resume`` takes them from the run file instead.
_NEW_RUN = (
    "paper",
    "rules",
    *RULE_SHARES,
    "mode",
    "population",
    "strategy",
    "cmaes_sigma",
    "neat_config",
    "imitate",
    "rays",
    "ray_range",
    "road",
    "seed",
    "terrain_seed",
    "roads",
    "straight",
    "candidates",
    "fitness",
    "terrains",
    "new_terrains_every",
    "panel_fitness",
    "validation_terrains",
    "validation_candidates",
    "confirmation_terrains",
    "driving_score_bar",
    "lifetime",
    "lifetime_step",
    "record_outputs",
    "out",
)
#: What a run writes into its folder besides its run file (:func:`gacar.runs.folder.write_run`):
#: ``gacar train``'s own files there, re-made as the run goes on (:mod:`gacar.outputs`).
RUN_FILES = {
    "summary.json": JSON,
    "best_network.json": NETWORK,
    **dict.fromkeys(CHARTS, PNG),
}


def register(subparsers: Any) -> None:
    """Adds the ``train`` sub-command."""
    default = TrainConfig()
    paper = TrainConfig.paper()
    parser = subparsers.add_parser(
        "train",
        help=f"evolve drivers (default: {default.generations} generations x "
        f"{default.ga.population} cars, a new terrain every generation)",
        description=(
            "Evolve neural-network drivers with the genetic algorithm on procedural roads "
            "and write the run file, the summary, the best network and the charts into "
            "--out. The default trains a driver for roads it has never seen; --paper "
            "runs the paper's single-road experiment."
        ),
    )
    add = parser.add_argument
    add(
        "--paper",
        action="store_true",
        default=None,
        help=f"the paper's experiment: {paper.generations} generations of cars of the "
        "paper's five rays on the one default terrain, the fittest car exported, no "
        "validation (with --mode consistency, the default, or efficiency)",
    )
    add_rule_options(
        parser,
        "roads with rules (speed limits, traffic lights, stop signs, pedestrian crossings; "
        "gacar.RuleSettings' defaults) for training and validation, cars that sense them "
        f"({RULE_LAYERS} networks) and the 'rules' fitness preset",
    )
    add(
        "--mode",
        choices=list(MODES),
        help="racing (default: checkpoints - 10 crash + 5000/time to the end of the road), "
        "consistency (the paper's mode 1: checkpoints - 10 crash) or efficiency "
        "(mode 2: + 5000/time to the mid-track finish line)",
    )
    add(
        "--generations",
        type=int,
        help=f"generations in all (default: {default.generations}; --paper: {paper.generations})",
    )
    add("--population", type=int, help="cars per generation (default: 75)")
    add(
        "--strategy",
        choices=STRATEGIES,
        help="search strategy: the paper's GA, CMA-ES over the same network's weights, or "
        "NEAT growing graph networks (default: ga)",
    )
    add("--cmaes-sigma", type=float, help="CMA-ES initial step size (default: 0.5)")
    add(
        "--neat-config",
        type=Path,
        metavar="FILE",
        help="neat-python INI config of a --strategy neat run (default: gacar's, "
        "gacar/strategies/neat_default.ini: 75 cars, the inputs of the run's sensors, "
        "2 outputs); its pop_size is the population",
    )
    add(
        "--imitate",
        choices=[*TEACHERS, "none"],
        help="start from a network fitted to this hand-written driver on the training "
        "roads (behaviour cloning, gacar.imitation) instead of random genomes (default: "
        f"none; --rules: {RULES_RUN['imitate']}); not with --strategy neat",
    )
    add(
        "--rays",
        metavar="ANGLES",
        help="the rays the cars sense the road with: comma-separated degrees from the "
        "heading, right negative (a list starting with a minus sign may take the = form, "
        "--rays=-90,-45,-20,0,20,45,90), or a count N of rays spread from -90 to 90; "
        f"1 to {MAX_RAYS} (default: {default.rays.angles_text}; --paper and --rules: the "
        f"paper's {PAPER_RAYS.angles_text}); the network's first layer takes their inputs",
    )
    add(
        "--ray-range",
        type=float,
        metavar="M",
        help=f"the rays' range in metres, at most {MAX_RAY_RANGE:g} (default: {DEFAULT_RANGE:g})",
    )
    # "--rays -90,-45,0": argparse takes a word starting with "-" for an option unless it
    # reads as a negative number; a list of numbers reads as one too.
    parser._negative_number_matcher = _NUMBERS
    add(
        "--road",
        type=Path,
        metavar="FILE",
        help="train on this road file alone (a user's road, gacar terrain --save), with its "
        "own rules (13-input networks and the --rules defaults for a road with rules); the "
        "fittest car is exported (no validation roads), as in --paper",
    )
    add("--seed", type=int, help="seed of the search strategy's random numbers (default: 0)")
    add("--terrain-seed", type=int, help="seed of the first training terrain (default: 0)")
    add_road_options(parser, with_defaults=False)
    add(
        "--terrains",
        type=int,
        metavar="K",
        help=f"training terrains every car drives each generation (default: {default.terrains}"
        "; --paper: 1)",
    )
    add(
        "--new-terrains-every",
        type=int,
        metavar="N",
        help="renew the training terrains every N generations (default: "
        f"{default.new_terrains_every}; 0: never, as --paper)",
    )
    add(
        "--panel-fitness",
        choices=list(PANEL_FITNESS),
        help="a car's fitness over its training terrains: mean (default) or min",
    )
    add(
        "--validation-terrains",
        type=int,
        metavar="V",
        help="held-out terrains that pick the exported network (default: "
        f"{default.validation_terrains}; 0: the fittest car, as --paper)",
    )
    add(
        "--validation-candidates",
        type=int,
        metavar="C",
        help="fittest cars of each generation driven on the validation terrains "
        f"(default: {default.validation_candidates})",
    )
    add(
        "--confirmation-terrains",
        type=int,
        metavar="N",
        help="more held-out terrains that a validated car must complete before it becomes "
        f"the exported network (default: {default.confirmation_terrains}; --paper, --rules "
        "and --validation-terrains 0: none)",
    )
    add(
        "--driving-score-bar",
        type=float,
        metavar="S",
        help="on roads with rules, the mean validation driving score from which the faster "
        "car is exported (default: 1, the highest driving score; --rules: "
        f"{RULES_RUN['driving_score_bar']:g})",
    )
    add(
        "--lifetime",
        type=float,
        metavar="SECONDS",
        help=f"lifetime of the first generation (default: {default.lifetime.initial:g})",
    )
    add(
        "--lifetime-step",
        type=float,
        metavar="SECONDS",
        help=f"seconds the lifetime grows after {default.lifetime.patience} generations "
        f"without a rise, until a car finishes (default: {default.lifetime.step:g}; 0: fixed)",
    )
    add(
        "--fitness",
        metavar="SPEC",
        help="a preset or coefficients like 'checkpoint_score=1,crash=-10' "
        "(default: the mode's preset)",
    )
    add(
        "--record-outputs",
        action="store_true",
        default=None,
        help="store every output of every car at every step (replay from outputs)",
    )
    add("--threads", type=threads_argument, help="simulation threads (default: all cores)")
    add_backend_options(parser)
    add("--out", type=Path, help="output folder (default: runs/<time>)")
    add(
        "--resume",
        type=Path,
        metavar="RUN",
        help="continue the run in this folder (or run.msgpack) to --generations",
    )
    add("--quiet", action="store_true", help="no progress bar")
    add(
        "--watch",
        action="store_true",
        help="serve a live page of the run while it trains (gacar watch RUN serves it after)",
    )
    add_server_options(parser)
    parser.set_defaults(run=_run)  # fmt: skip


#: A negative number or a comma-separated list of numbers (``--rays``' values).
_NUMBERS = re.compile(r"^-\d*\.?\d+(?:e-?\d+)?(?:\s*,\s*-?\d*\.?\d+(?:e-?\d+)?)*$")


def ray_settings(args: argparse.Namespace, base: RaySettings) -> RaySettings:
    """The rays ``--rays`` and ``--ray-range`` give, either left out the ``base`` run's
    (its angles, or its range); bad values a :class:`GacarError` naming the option."""
    metres = base.range if args.ray_range is None else args.ray_range
    try:
        RaySettings(range=metres)
    except ValueError as exc:
        raise GacarError(f"--ray-range: {exc}") from None
    if args.rays is None:
        return RaySettings(base.angles, metres)
    try:
        return RaySettings.parse(args.rays, metres)
    except ValueError as exc:
        raise GacarError(f"--rays: {exc}") from None


#: What ``--road FILE`` sets itself: the road is the run's one training terrain.
_ROAD_SETS = ("terrain_seed", "roads", "straight", "candidates", "terrains",
              "new_terrains_every", "validation_terrains", "validation_candidates",
              "confirmation_terrains", "driving_score_bar")  # fmt: skip


def config_from_args(args: argparse.Namespace, given_road: Road | None = None) -> TrainConfig:
    """A new run's config: :class:`TrainConfig`'s defaults (``--paper``:
    :meth:`TrainConfig.paper`'s) with the options given; with ``--road``, a run on that
    road alone (``given_road``, read from the file when not given), with its own rules."""
    base = TrainConfig.paper(args.mode or "consistency") if args.paper else TrainConfig()
    rules: RuleSettings | RoadRules | None = rule_settings(args)
    one_road: dict[str, Any] = {}
    if args.road is not None:
        user_road = given_road or load_road(args.road)
        if rules is not None:
            raise GacarError("--road FILE has its own rules: drop --rules and the shares")
        clashes = [k for k in _ROAD_SETS if getattr(args, k) is not None]
        if clashes:
            names = ", ".join("--" + k.replace("_", "-") for k in clashes)
            raise GacarError(f"--road FILE is the run's one training road; drop {names}")
        stats = user_road.terrain.stats
        one_road = {
            "terrains": 1,
            "new_terrains_every": 0,
            "validation_terrains": 0,
            "confirmation_terrains": 0,
        }
        base = replace(base, **one_road, terrain=TerrainSettings(
            seed=stats.seed, roads=len(user_road.terrain.tiles),
            straight_ratio=stats.straight_ratio, candidates=stats.candidates))  # fmt: skip
        rules = user_road.rules if user_road.has_rules else None
    if rules is not None:
        kept = {f.name for f in fields(base)} - {*RULES_RUN, "terrain"}
        terrain = replace(base.terrain, rules=rules)
        changes = {**{n: getattr(base, n) for n in kept}, **one_road}  # a road's before RULES_RUN's
        base = TrainConfig.with_rules(terrain=terrain, **changes)
    road = base.terrain

    def given(value: Any, default: Any) -> Any:
        return default if value is None else value

    strategy = given(args.strategy, base.strategy)
    validation = given(args.validation_terrains, base.validation_terrains)
    neat_config = None
    if args.cmaes_sigma is not None and strategy != "cmaes":
        raise GacarError("--cmaes-sigma is the step size of --strategy cmaes")
    if args.neat_config is not None:
        if strategy != "neat":
            raise GacarError("--neat-config is the config of --strategy neat")
        neat_config = strategy_class("neat").read_config(args.neat_config)
    default_population = base.ga.population
    if strategy == "neat":
        default_population = strategy_class("neat").config_of(neat_config).pop_size
    population = given(args.population, default_population)
    rays = ray_settings(args, base.rays)
    layers = base.layers
    imitate = base.imitate
    if rays != base.rays:  # the first layer reads the rays, the teacher the paper's five
        layers = layers_sensing(base.layers, rays, road.rules)
        imitate = None if paper_ray_columns(rays) is None else imitate
    return replace(
        base,
        rays=rays,
        layers=layers,
        mode=given(args.mode, base.mode),
        generations=given(args.generations, base.generations),
        seed=given(args.seed, base.seed),
        strategy=strategy,
        cmaes_sigma=given(args.cmaes_sigma, base.cmaes_sigma),
        neat_config=neat_config,
        imitate=_teacher(args.imitate) if args.imitate else None if strategy == "neat" else imitate,
        fitness=given(args.fitness, base.fitness),
        threads=args.threads,
        record_outputs=bool(args.record_outputs),
        terrain=TerrainSettings(
            seed=given(args.terrain_seed, road.seed),
            roads=given(args.roads, road.roads),
            straight_ratio=given(args.straight, road.straight_ratio),
            candidates=given(args.candidates, road.candidates),
            rules=road.rules,
        ),
        terrains=given(args.terrains, base.terrains),
        new_terrains_every=given(args.new_terrains_every, base.new_terrains_every),
        panel_fitness=given(args.panel_fitness, base.panel_fitness),
        validation_terrains=validation,
        confirmation_terrains=given(
            args.confirmation_terrains, base.confirmation_terrains if validation else 0
        ),
        validation_candidates=given(
            args.validation_candidates, min(base.validation_candidates, population)
        ),
        driving_score_bar=given(args.driving_score_bar, base.driving_score_bar),
        ga=replace(base.ga, population=population),
        lifetime=LifetimeSettings(
            initial=given(args.lifetime, base.lifetime.initial),
            step=given(args.lifetime_step, base.lifetime.step),
            patience=base.lifetime.patience,
            maximum=base.lifetime.maximum,
        ),
    )


def _teacher(option: str) -> str | None:
    """``--imitate``'s value as ``TrainConfig.imitate`` takes it (``none``: None)."""
    return None if option == "none" else option


def run_folder(args: argparse.Namespace) -> Path:
    """The folder the run writes into, checked before anything else is: a folder or
    nothing yet (never a file, through a symlink neither), whose summary, network and
    charts, if there, are still of their kinds (:func:`gacar.outputs.check_output_folder`),
    and, for a new run, holding no run (that takes ``--resume``)."""
    if args.resume is not None:
        out = run_file(args.resume).parent
    else:
        out = args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    option = "--out" if args.resume is None and args.out is not None else None
    check_output_folder(out, RUN_FILES, option=option, home=out)
    if args.resume is None and holds_run(out / RUN_FILE):
        raise _taken(out)
    return out


def _taken(out: Path) -> GacarError:
    return GacarError(f"{out} already holds a run; use --resume {out} to continue it")


def _trainer(
    args: argparse.Namespace, evaluator: Evaluator | None, out: Path
) -> tuple[Trainer, RunRecorder, Path]:
    """The trainer and the recorder of the run into ``out`` (:func:`run_folder`), which
    holds the run file's lock: nothing is written before every setting has been checked
    and the first generation can start."""
    if args.resume is None:
        road = None if args.road is None else load_road(args.road)
        config = config_from_args(args, road)
        trainer = Trainer(config, None if road is None else road.terrain, evaluator)
        try:
            return trainer, RunRecorder(trainer, out / RUN_FILE), out
        except RunExistsError:  # a run made since run_folder() looked
            raise _taken(out) from None
    clashes = [k for k in _NEW_RUN if getattr(args, k) is not None]
    if clashes:
        names = ", ".join("--" + k.replace("_", "-") for k in clashes)
        raise GacarError(f"--resume continues a run with its saved settings; drop {names}")
    # The lock first: the run read is the run continued, and a second writer stops here.
    writer = RunWriter.locking(run_file(args.resume))
    try:
        run = load_run(writer.path)
        trainer = Trainer.resume(run, args.generations, evaluator)
        # Threads belong to this machine, not to the run: never taken from the file.
        trainer.config = replace(trainer.config, threads=args.threads)
        writer.continue_at(run.end)
    except BaseException:
        writer.close()
        raise
    return trainer, RunRecorder(trainer, run.path, writer=writer), run.path.parent


def _run(args: argparse.Namespace) -> int:
    """Trains; with ``--watch`` the live page is served while it does, by a thread of this
    process: a port in use is refused before any file is written, the server stops when
    the run has written its last file (the page says "finished"), and nothing of the
    trainer is shared with it. It only reads the run file, as ``gacar watch`` does, and
    re-simulates a generation only when a page asks for it, outside the GIL as the
    trainer's own simulations are, so a second process would add its start-up and a
    second copy of the run in memory without sparing the trainer anything."""
    with ExitStack() as watching:
        return _train(args, watching)


def _train(args: argparse.Namespace, watching: ExitStack) -> int:
    started = time.perf_counter()
    out = run_folder(args)
    if not args.watch and server_options_given(args):
        raise GacarError(f"{', '.join(server_options_given(args))}: options of --watch")
    path = out / RUN_FILE if args.resume is None else run_file(args.resume)
    server = watching.enter_context(live_server(args, RunFeed(path))) if args.watch else None
    evaluator = evaluator_from_args(args)  # before the run file: a dead cluster leaves it be
    try:
        trainer, recorder, out = _trainer(args, evaluator, out)
        if trainer.done:  # only a resumed run can be: its file is left as it is
            recorder.close()
            for path in complete_run(trainer, out, charts=True):  # a run killed before them
                print(f"{path} (re-created from the run file)")
            print(
                f"{out} already holds {len(trainer.history)} generations (--generations "
                f"{trainer.config.generations}): nothing to train; --resume {out} "
                "--generations N trains it on to N"
            )
            return 0
        if server is not None:
            open_page(server, args, out, f" (while it trains; then: gacar watch {out})")
        bar = None if args.quiet else _ProgressBar(trainer)
        try:
            complete = trainer.run([recorder] + ([bar] if bar else []))
        except EvaluatorError as exc:  # a cluster lost: what finished is in the run file
            recorder.discard()
            raise GacarError(
                f"{exc}; {len(trainer.history)} finished generations are in {recorder.path}, "
                f"--resume {out} continues"
            ) from None
        except LibraryError as exc:  # cma or neat-python failed on the run's own state
            recorder.discard()
            raise GacarError(
                f"{recorder.path}: {exc}; the generations before it are kept in the file"
            ) from None
        except BaseException:
            recorder.discard()  # a new run that failed before its first generation: no file
            raise
        finally:
            recorder.close()
            if bar:
                bar.close()
    finally:
        if evaluator is not None:
            evaluator.close()
    summary = write_run(trainer, out, time.perf_counter() - started)
    count = summary["generations"]
    print(
        f"{count} generation{'' if count == 1 else 's'} in {summary['wall_seconds']:.1f} s"
        f"{'' if complete else ' (stopped early)'}; results in {out}"
    )
    for line in describe_run(summary):
        print(line)
    return 0 if complete else 130


class _ProgressBar:
    """A tqdm bar showing generation, max and mean fitness, lifetime and finishers."""

    def __init__(self, trainer: Trainer) -> None:
        from tqdm import tqdm

        self._bar = tqdm(
            total=trainer.config.generations,
            initial=trainer.generation,
            unit="gen",
            dynamic_ncols=True,
        )

    def __call__(self, trainer: Trainer, generation: Generation) -> None:
        s = generation.stats
        self._bar.set_postfix(
            max=f"{s.max_fitness:.0f}",
            mean=f"{s.mean_fitness:.0f}",
            life=f"{s.lifetime:.0f}s",
            done=s.finished,
            refresh=False,
        )
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
