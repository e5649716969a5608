"""The learning loop: evaluate a generation in one core call, score it, breed the next.

Each generation drives every car on all the terrains of its training panel in one call
into the core (:func:`gacar.simulator.evaluate_panel`); a car's fitness is the mean (or
minimum) of its fitness on each terrain. Then the fittest few drive the held-out
validation terrains (:mod:`gacar.validation`), which decides the network the run exports.

One ``numpy.random.Generator`` seeded with ``config.seed`` drives the whole run (the
first population, then every gene pool draw, crossover and mutation), the terrains come
from seeds fixed by the config (:mod:`gacar.roads`), and the core is deterministic
whatever the thread count, so a config fixes a run bit for bit.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from typing import TYPE_CHECKING

import numpy as np

from gacar import genome_size
from gacar.checks import is_real, is_whole
from gacar.config import TrainConfig
from gacar.errors import GacarError
from gacar.lifetime import LifetimeSchedule
from gacar.roads import seeded_terrain, training_seed_range, training_seeds, validation_seeds
from gacar.simulator import MEASUREMENTS, Evaluation, Record, Simulator, evaluate_panel
from gacar.terrain import Terrain
from gacar.test_system import MAX_TIME as VALIDATION_TIME
from gacar.validation import ValidationScore, Validator, best_of

if TYPE_CHECKING:
    from gacar.run import Run


@dataclass(frozen=True)
class GenerationStats:
    """What a generation achieved. Counts are over every (car, training terrain) drive:
    ``finished`` those that reached the mode's finish line (the end of the road, or the
    mid-track line in mode 2), ``completed`` those that passed the last checkpoint,
    ``crashed`` those that touched a rail; ``min_finish_time`` is the shortest of those
    finishes (NaN without finishers), ``max_checkpoints`` the most checkpoints one drive
    passed. ``validation`` is the best validated car of the generation (None when the
    run has no validation terrains)."""

    generation: int
    lifetime: float
    max_fitness: float
    mean_fitness: float
    median_fitness: float
    best_index: int
    completed: int
    finished: int
    crashed: int
    min_finish_time: float
    max_checkpoints: int
    agent_steps: int
    validation: ValidationScore | None
    #: Wall time of the evaluation; not part of equality (it is not a result).
    seconds: float = field(compare=False)

    @property
    def best_car(self) -> int:
        """The car this generation would export: its best validated car, or without
        validation its fittest."""
        return self.best_index if self.validation is None else self.validation.index

    def rank(self) -> tuple:
        """Larger is a better generation to export from: by the validation score when the
        run validates, else by the max fitness; the earlier generation wins ties."""
        if self.validation is not None:
            return (*self.validation.key(), -self.generation)
        return (self.max_fitness, -self.generation)

    def to_dict(self) -> dict:
        """Plain JSON types; NaN becomes None."""
        data = {
            k: None if isinstance(v, float) and math.isnan(v) else v
            for k, v in asdict(self).items()
        }
        data["validation"] = None if self.validation is None else self.validation.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict, population: int) -> GenerationStats:
        """Inverse of :meth:`to_dict`; a missing, unknown or mistyped field, or a car
        index outside ``population``, is a ValueError."""
        if not isinstance(data, dict):
            raise ValueError(f"generation stats must be a mapping, got {type(data).__name__}")
        values = {}
        for f in fields(cls):
            if f.name not in data:
                raise ValueError(f"generation stats lack {f.name!r}")
            value = data[f.name]
            if f.name == "validation":
                if value is not None:
                    value = ValidationScore.from_dict(value, population)
            elif f.type == "int":
                if not is_whole(value) or value < 0:
                    raise ValueError(f"generation stats: {f.name} must be a count, got {value!r}")
            elif value is None:
                value = math.nan
            elif not is_real(value):
                raise ValueError(f"generation stats: {f.name} must be a number, got {value!r}")
            values[f.name] = value
        if set(data) - set(values):
            raise ValueError(
                f"generation stats have unknown keys {sorted(set(data) - set(values))}"
            )
        if not (math.isfinite(values["lifetime"]) and values["lifetime"] > 0):
            raise ValueError(f"generation stats: bad lifetime {values['lifetime']!r}")
        if values["best_index"] >= population:
            raise ValueError(
                f"generation stats: best_index must be a car 0 to {population - 1}, "
                f"got {values['best_index']}"
            )
        return cls(**values)


@dataclass(frozen=True)
class Generation:
    """One evaluated generation: its genomes, their fitness, its training terrains'
    seeds with one :class:`Evaluation` per terrain, and the state a resumed run restarts
    from (the GA generator's state before it bred the next generation, and the lifetime
    schedule's state after this one)."""

    stats: GenerationStats
    genomes: np.ndarray
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    evaluations: tuple[Evaluation, ...]
    rng_state: dict
    lifetime_state: dict

    def measurements(self) -> dict[str, np.ndarray]:
        """Every measurement as a ``(terrains, P)`` array, terrains in panel order."""
        return {
            name: np.stack([getattr(e, name) for e in self.evaluations]) for name in MEASUREMENTS
        }


#: Called after every generation with the trainer and the generation just evaluated.
Callback = Callable[["Trainer", Generation], None]


class Trainer:
    """Runs a :class:`TrainConfig` generation after generation.

    ``history`` keeps every generation's stats; ``best_genome``, ``best_fitness`` and
    ``best_generation`` the network the run exports: the best validated car of the run
    (the fittest car when the run has no validation terrains), the earliest of ties.
    """

    def __init__(self, config: TrainConfig, terrain: Terrain | None = None) -> None:
        """A fresh run of ``config``; ``terrain`` replaces the first training terrain
        (only for a run on one fixed terrain: the road of your own)."""
        self.config = config
        if terrain is not None and (config.terrains != 1 or config.new_terrains_every != 0):
            raise ValueError("a terrain of your own needs terrains=1 and new_terrains_every=0")
        self._given = terrain
        self._panel: dict[int, Simulator] = {}
        self.terrain = self._terrain(config.terrain.seed)
        self.fitness = config.fitness_function()
        self.schedule = config.lifetime.schedule()
        self.rng = np.random.default_rng(config.seed)
        self.genomes = config.ga.random_population(self.rng, genome_size(config.layers))
        self.validator = self._validator()
        self.generation = 0
        self.history: list[GenerationStats] = []
        self.best_genome: np.ndarray | None = None
        self.best_fitness = -math.inf
        self.best_generation = -1
        self._best_rank: tuple | None = None

    def _terrain(self, seed: int) -> Terrain:
        if self._given is not None:
            return self._given
        t = self.config.terrain
        return seeded_terrain(seed, t.roads, t.straight_ratio, t.candidates)

    def _validator(self) -> Validator | None:
        config = self.config
        if config.validation_terrains == 0:
            return None
        training = training_seed_range(config.terrain.seed)
        seeds = validation_seeds(config.terrain.seed, config.validation_terrains, training)
        terrains = [self._terrain(seed) for seed in seeds]
        return Validator(terrains, config.layers, VALIDATION_TIME, config.threads)

    def panel_seeds(self, generation: int) -> list[int]:
        """The seeds of the terrains generation ``generation`` trains on."""
        c = self.config
        return training_seeds(c.terrain.seed, c.terrains, c.new_terrains_every, generation)

    def simulators(self, generation: int) -> list[Simulator]:
        """One simulator per training terrain of generation ``generation``; those of the
        previous panel are dropped when the panel is renewed."""
        seeds = self.panel_seeds(generation)
        if set(seeds) != set(self._panel):
            mid_finish = self.config.mid_finish
            self._panel = {
                seed: self._panel.get(seed)
                or Simulator(
                    self._terrain(seed).track(mid_finish=mid_finish), layers=self.config.layers
                )
                for seed in seeds
            }
        return [self._panel[seed] for seed in seeds]

    @property
    def done(self) -> bool:
        """Whether the configured number of generations has run."""
        return self.generation >= self.config.generations

    def step(self) -> Generation:
        """Evaluates the current generation, records it and breeds the next one."""
        lifetime = self.schedule.lifetime
        seeds = self.panel_seeds(self.generation)
        started = time.perf_counter()
        record = Record(outputs=True) if self.config.record_outputs else None
        evaluations = evaluate_panel(
            self.simulators(self.generation),
            self.genomes,
            lifetime,
            threads=self.config.threads,
            record=record,
        )
        per_terrain = np.stack([self.fitness(e.measurements()) for e in evaluations])
        fitness = (
            per_terrain.mean(axis=0)
            if self.config.panel_fitness == "mean"
            else per_terrain.min(axis=0)
        )
        validation = self._validate(fitness)
        seconds = time.perf_counter() - started
        stats = _stats(self.generation, lifetime, fitness, evaluations, validation, seconds)
        self.schedule.update(stats.max_fitness, stats.finished > 0)
        generation = Generation(
            stats,
            self.genomes,
            fitness,
            tuple(seeds),
            tuple(evaluations),
            rng_state=portable_state(self.rng),
            lifetime_state=self.schedule.to_dict(),
        )
        self._record(stats, self.genomes)
        self._breed(fitness)
        return generation

    def _validate(self, fitness: np.ndarray) -> ValidationScore | None:
        """The best of the generation's fittest cars on the validation terrains."""
        if self.validator is None:
            return None
        order = np.argsort(-fitness, kind="stable")[: self.config.validation_candidates]
        return best_of(self.validator.score(self.genomes, fitness, [int(i) for i in order]))

    def _record(self, stats: GenerationStats, genomes: np.ndarray) -> None:
        """Adds a generation to the history and the best-so-far."""
        rank = stats.rank()
        if self._best_rank is None or rank > self._best_rank:
            self._best_rank = rank
            self.best_genome = genomes[stats.best_car].copy()
            self.best_generation = stats.generation
        self.best_fitness = max(self.best_fitness, stats.max_fitness)
        self.history.append(stats)

    def _breed(self, fitness: np.ndarray) -> None:
        """Replaces the current genomes by the next generation's."""
        self.genomes, _ = self.config.ga.next_generation(self.genomes, fitness, self.rng)
        self.generation += 1

    @classmethod
    def resume(cls, run: Run, generations: int | None = None) -> Trainer:
        """The trainer of a saved run, positioned after its last stored generation, so
        that going on gives what the uninterrupted run would have; ``generations``
        replaces the configured total."""
        config = run.config
        if generations is not None:
            config = replace(config, generations=generations)
        one_road = config.terrains == 1 and config.new_terrains_every == 0
        trainer = cls(config, run.terrain if one_road else None)
        if trainer.terrain != run.terrain:
            raise GacarError(
                f"{run.path}: this gacar generates another first training terrain than the "
                "one in the run file; resume it with the gacar version that wrote it"
            )
        if not run.generations:
            return trainer
        for stored in run.generations:
            trainer._record(stored.stats, stored.genomes)
        last = run.generations[-1]
        trainer.schedule = LifetimeSchedule.from_dict(last.lifetime_state)
        trainer.rng.bit_generator.state = numpy_state(last.rng_state)
        trainer.genomes = last.genomes
        trainer.generation = last.stats.generation
        trainer._breed(last.fitness)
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


def _stats(
    generation: int,
    lifetime: float,
    fitness: np.ndarray,
    evaluations: Sequence[Evaluation],
    validation: ValidationScore | None,
    seconds: float,
) -> GenerationStats:
    """The stats of a generation from its fitness and its drives on every terrain."""
    finish_times = np.concatenate([e.finish_time for e in evaluations])
    finished = np.isfinite(finish_times)
    best = int(np.argmax(fitness))
    return GenerationStats(
        generation=generation,
        lifetime=lifetime,
        max_fitness=float(fitness[best]),
        mean_fitness=float(fitness.mean()),
        median_fitness=float(np.median(fitness)),
        best_index=best,
        completed=sum(int(e.completed.sum()) for e in evaluations),
        finished=int(finished.sum()),
        crashed=sum(int(e.crashed.sum()) for e in evaluations),
        min_finish_time=float(finish_times[finished].min()) if finished.any() else math.nan,
        max_checkpoints=max(int(e.checkpoints_passed.max()) for e in evaluations),
        agent_steps=sum(e.agent_steps for e in evaluations),
        validation=validation,
        seconds=seconds,
    )


def train(config: TrainConfig, callbacks: Sequence[Callback] = ()) -> Trainer:
    """Trains a whole run and returns the trainer with its history and best genome."""
    trainer = Trainer(config)
    trainer.run(callbacks)
    return trainer


def portable_state(rng: np.random.Generator) -> dict:
    """The generator's state with its 128-bit integers as decimal strings, so that
    MessagePack and JSON can hold it."""
    state = rng.bit_generator.state
    return {**state, "state": {k: str(v) for k, v in state["state"].items()}}


def numpy_state(state: dict) -> dict:
    """Inverse of :func:`portable_state`."""
    return {**state, "state": {k: int(v) for k, v in state["state"].items()}}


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
