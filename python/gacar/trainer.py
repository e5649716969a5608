"""The learning loop: evaluate a generation in one core call, score it, breed the next.

Each generation drives every car on all the terrains of its training panel in one call
into the core (:func:`gacar.simulator.evaluate_panel`); a car's fitness is the mean (or
minimum) of its fitness on each terrain. Then the fittest few drive the held-out
validation terrains (:mod:`gacar.validation`), which decides the network the run exports.

One ``numpy.random.Generator`` seeded with ``config.seed`` (:func:`gacar.roads.seed64`
of it, which is the seed itself below 2⁶⁴) drives the whole run (the
first population, then every gene pool draw, crossover and mutation), the terrains come
from seeds fixed by the config (:mod:`gacar.roads`), and the core is deterministic
whatever the thread count, so a config fixes a run bit for bit.

The search itself is a :class:`gacar.strategies.Strategy` named by
``config.strategy``: the trainer asks it for a generation, evaluates it and tells it the
fitness. The paper's GA (:class:`gacar.strategies.paper_ga.PaperGA`, the default) draws
from the run's generator as above; CMA-ES (:class:`gacar.strategies.cmaes.CMAES`) and
NEAT (:class:`gacar.strategies.neat.NEAT`, whose generations are graph networks, see
:mod:`gacar.networks`) have generators of their own seeded with the run's seed, and each
generation's record keeps their state after it heard the fitness (``strategy_state``, less
the settings the run header's config gives back: NEAT's config text is stored once),
which ``--resume`` restarts from.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from gacar.config import TrainConfig
from gacar.errors import GacarError
from gacar.evaluators import Evaluator, LocalEvaluator
from gacar.fitness import panel_fitness
from gacar.generations import Generation, GenerationStats, evaluated_stats, record_measurements
from gacar.imitation import ROADS as IMITATION_ROADS
from gacar.imitation import clone_driver, first_population, teacher_of
from gacar.networks import Genome, Population, member, size_row
from gacar.random_state import numpy_state, portable_state
from gacar.roads import (
    seed64,
    time_limit,
    training_seed_range,
    training_seeds,
    validation_seeds,
)
from gacar.rules import road_simulator, road_track
from gacar.runs.codec import pack
from gacar.simulator import Record, Simulator
from gacar.strategies import Strategy, portable, restored, strategy_class
from gacar.strategies.paper_ga import PaperGA
from gacar.terrain import Terrain
from gacar.validation import ValidationScore, Validator, best_of

if TYPE_CHECKING:
    from gacar.runs.load import Run


#: Called after every generation with the trainer and the generation just evaluated.
Callback = Callable[["Trainer", Generation], None]


class Trainer:
    """Runs a :class:`TrainConfig` generation after generation.

    ``history`` keeps every generation's stats; ``best_genome``, ``best_fitness`` and
    ``best_generation`` the network the run exports (a genome row, or for NEAT a
    ``Graphs`` of one): the best validated car of the run (the fittest car when the run
    has no validation terrains), the earliest of ties; ``genomes`` is the generation to
    evaluate next.
    """

    def __init__(
        self,
        config: TrainConfig,
        terrain: Terrain | None = None,
        evaluator: Evaluator | None = None,
        *,
        fresh: bool = True,
    ) -> None:
        """A fresh run of ``config``; ``terrain`` replaces the first training terrain
        (only for a run on one fixed terrain: the road of your own); ``evaluator`` drives
        the generations (default: this machine, ``config.threads``; see
        :mod:`gacar.evaluators`), which changes the speed, never a result. ``fresh=False``
        (:meth:`resume`: a stored generation takes the first one's place) skips what
        only generation 0 needs, the fit to a teacher (``config.imitate``)."""
        self.config = config
        self._fresh = fresh
        self.evaluator = evaluator
        if terrain is not None and (config.terrains != 1 or config.new_terrains_every != 0):
            raise ValueError("a terrain of your own needs terrains=1 and new_terrains_every=0")
        self._given = terrain
        self._panel: dict[int, Simulator] = {}
        self.terrain = self._terrain(config.terrain.seed)
        self.fitness = config.fitness_function()
        self.schedule = config.lifetime.schedule()
        self.rng = np.random.default_rng(seed64(config.seed))
        self.strategy = self._strategy()
        self.genomes = self.strategy.ask()
        self._strategy_state: dict | None = None
        self.validator = self._validator()
        self.generation = 0
        self.history: list[GenerationStats] = []
        #: Per generation, the nodes and links of its exported car's graph network and
        #: their population means (NaN for genome rows): :func:`gacar.networks.size_row`.
        self.network_sizes: list[tuple[float, float, float, float]] = []
        self.best_genome: Genome | None = None
        self.best_fitness = -math.inf
        self.best_generation = -1
        self._best_rank: tuple | None = None

    def _strategy(self) -> Strategy:
        """The strategy the config names, seeded from the run's seed: the paper's GA
        draws from the trainer's generator (so a GA run is what it always was), CMA-ES
        and NEAT from generators of their own."""
        config = self.config
        start = self._imitation()
        if config.strategy == "cmaes":
            return strategy_class("cmaes")(
                tuple(config.layers),
                config.ga.population,
                config.cmaes_sigma,
                seed64(config.seed),
                mean=start,
            )
        if config.strategy == "neat":
            return strategy_class("neat")(config.neat_config, seed64(config.seed))
        first = None if start is None else first_population(start, config.ga, self.rng)
        return PaperGA(config.ga, tuple(config.layers), self.rng, first)

    def _imitation(self) -> np.ndarray | None:
        """The network fitted to the run's teacher on its first training roads (on a
        run's road of its own: that road; :mod:`gacar.imitation`), or None for a run
        without one."""
        c = self.config
        if c.imitate is None or not self._fresh:
            return None
        seeds = training_seed_range(c.terrain.seed)[: 1 if self._given else IMITATION_ROADS]
        tracks = [road_track(self._terrain(seed), c.terrain.rules) for seed in seeds]
        teacher = teacher_of(c.imitate, c.rays)
        limit = time_limit(c.terrain.rules)
        return clone_driver(teacher, tracks, c.layers, c.sensors, seed64(c.seed), limit)

    def _terrain(self, seed: int) -> Terrain:
        if self._given is not None:
            return self._given
        return self.config.terrain.terrain_of(seed)

    def _validator(self) -> Validator | None:
        """The validation terrains' validator (None when the run does not validate)."""
        if self.config.validation_terrains == 0:
            return None
        return self._held_out(0, self.config.validation_terrains)

    @cached_property
    def _confirmer(self) -> Validator:
        """The confirmation terrains' validator, built when the first car is confirmed
        (most runs of the tests never confirm one): the validation stream's next seeds."""
        config = self.config
        return self._held_out(config.validation_terrains, config.confirmation_terrains)

    def _held_out(self, first: int, count: int) -> Validator:
        """A validator of ``count`` validation-stream seeds from the ``first`` on."""
        config = self.config
        training = training_seed_range(config.terrain.seed)
        seeds = validation_seeds(config.terrain.seed, first + count, training)[first:]
        terrains = [self._terrain(seed) for seed in seeds]
        return Validator(
            terrains,
            config.layers,
            time_limit(config.terrain.rules),
            config.threads,
            lambda: self._evaluator,
            config.terrain.rules,
            config.rays,
        )

    @property
    def _evaluator(self) -> Evaluator:
        return self.evaluator or LocalEvaluator(self.config.threads)

    def panel_seeds(self, generation: int) -> list[int]:
        """The seeds of the terrains generation ``generation`` trains on."""
        c = self.config
        return training_seeds(c.terrain.seed, c.terrains, c.new_terrains_every, generation)

    def simulators(self, generation: int) -> list[Simulator]:
        """One simulator per training terrain of generation ``generation``; those of the
        previous panel are dropped when the panel is renewed."""
        seeds = self.panel_seeds(generation)
        if set(seeds) != set(self._panel):
            c = self.config
            self._panel = {
                seed: self._panel.get(seed)
                or road_simulator(
                    self._terrain(seed), c.terrain.rules, c.layers, c.mid_finish, rays=c.rays
                )
                for seed in seeds
            }
        return [self._panel[seed] for seed in seeds]

    @property
    def done(self) -> bool:
        """Whether the configured number of generations has run."""
        return self.generation >= self.config.generations

    def step(self) -> Generation:
        """Evaluates the current generation, adds it to the history and breeds the next one
        (the run file is written by whoever hears the :class:`Generation` it returns:
        :class:`gacar.runs.recorder.RunRecorder`)."""
        lifetime = self.schedule.lifetime
        seeds = self.panel_seeds(self.generation)
        started = time.perf_counter()
        record = Record(outputs=True) if self.config.record_outputs else None
        evaluations = self._evaluator.evaluate(
            self.simulators(self.generation), self.genomes, lifetime, record
        )
        per_terrain = np.stack([self.fitness(e.measurements()) for e in evaluations])
        fitness = panel_fitness(per_terrain, self.config.panel_fitness)
        validation = self._validate(fitness)
        seconds = time.perf_counter() - started
        stats = evaluated_stats(
            self.generation, lifetime, fitness, evaluations, validation, seconds
        )
        self.schedule.update(stats.max_fitness, stats.finished > 0)
        genomes, rng_state = self.genomes, portable_state(self.rng)
        self._remember(stats, genomes)
        self._breed(fitness)
        return Generation(
            stats,
            genomes,
            fitness,
            tuple(seeds),
            tuple(evaluations),
            rng_state=rng_state,
            lifetime_state=self.schedule.to_dict(),
            strategy_state=self._strategy_state,
            names=record_measurements(self.config),
        )

    def _validate(self, fitness: np.ndarray) -> ValidationScore | None:
        """The best of the generation's fittest cars on the validation terrains."""
        if self.validator is None:
            return None
        order = np.argsort(-fitness, kind="stable")[: self.config.validation_candidates]
        scores = self.validator.score(self.genomes, fitness, [int(i) for i in order])
        best = best_of(scores, self.config.driving_score_bar)
        if self._confirms(best):
            score = self._confirmer.score(self.genomes, fitness, [best.index])[0]
            best = replace(best, confirmed=score.completed)
        return best

    def _confirms(self, score: ValidationScore) -> bool:
        """Whether the car of ``score`` drives the confirmation terrains: it completed
        every validation terrain, and completing them all would make it the run's best."""
        if self.config.confirmation_terrains == 0 or score.completed < 1.0:
            return False
        rank = (*score.if_confirmed().key(self.config.driving_score_bar), -self.generation)
        return self._best_rank is None or rank > self._best_rank

    def _remember(self, stats: GenerationStats, genomes: Population) -> None:
        """Adds a generation to the history and the best-so-far."""
        rank = stats.rank(self.config.driving_score_bar)
        if self._best_rank is None or rank > self._best_rank:
            self._best_rank = rank
            self.best_genome = member(genomes, stats.best_car)
            self.best_generation = stats.generation
        self.best_fitness = max(self.best_fitness, stats.max_fitness)
        self.history.append(stats)
        self.network_sizes.append(size_row(genomes, stats.best_car))

    def _breed(self, fitness: np.ndarray) -> None:
        """Tells the strategy the fitness and asks it for the next generation; a strategy
        other than the paper's GA (whose state is the trainer's generator and the
        genomes, which every record holds) leaves its state in between for the record."""
        self.strategy.tell(fitness)
        if self.config.strategy != "ga":
            self._strategy_state = portable(_record_state(self.strategy))
        self.genomes = self.strategy.ask()
        self.generation += 1

    @classmethod
    def resume(
        cls, run: Run, generations: int | None = None, evaluator: Evaluator | None = None
    ) -> Trainer:
        """The trainer of a saved run, positioned after its last stored generation, so
        that going on gives what the uninterrupted run would have; ``generations``
        replaces the configured total (``evaluator`` as for a new run)."""
        config = run.config
        if generations is not None:
            config = replace(config, generations=generations)
        one_road = config.terrains == 1 and config.new_terrains_every == 0
        given = run.terrain if one_road else None
        trainer = cls(config, given, evaluator, fresh=not run.generations)
        if trainer.terrain != run.terrain:
            raise GacarError(
                f"{run.path}: this gacar generates another first training terrain than the "
                "one in the run file; resume it with the gacar version that wrote it"
            )
        if not run.generations:
            return trainer
        for stored in run.generations:
            trainer._remember(stored.stats, stored.genomes)
        last = run.generations[-1]
        trainer.schedule = last.schedule
        trainer.rng.bit_generator.state = numpy_state(last.rng_state)
        trainer.generation = last.stats.generation
        if config.strategy == "ga":
            assert isinstance(trainer.strategy, PaperGA)
            trainer.strategy.genomes = last.genomes
            trainer._breed(last.fitness)
            return trainer
        if last.strategy_state is None:
            raise GacarError(
                f"{run.path}: generation {last.stats.generation} holds no {config.strategy} "
                "state to resume from"
            )
        fresh = trainer.strategy
        try:
            # What the record leaves out (the settings) comes from the run's config; an
            # older record holding them has its own checked against the config's.
            state = {**fresh.settings(), **restored(last.strategy_state)}
            trainer.strategy = type(fresh).from_state(state)
            if pack(portable(trainer.strategy.settings())) != pack(portable(fresh.settings())):
                raise ValueError("it holds other settings than the run's config")
            trainer.genomes = trainer.strategy.ask()
            if len(trainer.genomes) != config.ga.population:
                raise ValueError(
                    f"it asks {len(trainer.genomes)} cars, not the run's {config.ga.population}"
                )
        except (KeyError, TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
            raise GacarError(
                f"{run.path}: generation {last.stats.generation}'s {config.strategy} state "
                f"is damaged ({exc!r})"
            ) from None
        trainer._strategy_state = last.strategy_state
        trainer.generation += 1
        return trainer

    def run(self, callbacks: Sequence[Callback] = ()) -> bool:
        """Runs the remaining generations; Ctrl-C stops after the current generation.
        Returns whether all generations ran."""
        with _deferred_interrupt() as interrupted:
            while not self.done and not interrupted():
                generation = self.step()
                for callback in callbacks:
                    callback(self, generation)
        return self.done


def _record_state(strategy: Strategy) -> dict:
    """The state a generation record keeps of ``strategy``: its :meth:`~Strategy.state`
    less what its settings hold under the same names (NEAT's config text), which the run
    header's config gives back, so that a run file stores it once."""
    settings = strategy.settings()
    return {k: v for k, v in strategy.state().items() if k not in settings}


def train(config: TrainConfig, callbacks: Sequence[Callback] = ()) -> Trainer:
    """Trains a whole run and returns the trainer with its history and best genome."""
    trainer = Trainer(config)
    trainer.run(callbacks)
    return trainer


@contextmanager
def _deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Turns the first Ctrl-C into a flag checked between generations (a second one
    interrupts at once); outside the main thread signals are left alone."""
    hit = False

    def handler(signum: int, frame: object) -> None:
        nonlocal hit
        if hit:
            raise KeyboardInterrupt
        hit = True

    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:
        yield lambda: False
        return
    try:
        yield lambda: hit
    finally:
        signal.signal(signal.SIGINT, previous)
