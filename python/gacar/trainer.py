"""The learning loop: evaluate a generation in one core call, score it, breed the next.

One ``numpy.random.Generator`` seeded with ``config.seed`` drives the whole run (the
first population, then every gene pool draw, crossover and mutation), and the core is
deterministic whatever the thread count, so a config fixes a run bit for bit.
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

from gacar.checks import is_real, is_whole
from gacar.config import TrainConfig
from gacar.lifetime import LifetimeSchedule
from gacar.simulator import Evaluation, Record, Simulator
from gacar.terrain import Terrain, generate_terrain

if TYPE_CHECKING:
    from gacar.run import Run


@dataclass(frozen=True)
class GenerationStats:
    """What a generation achieved. ``finished`` counts cars that reached the mode's finish
    line (the end of the road in mode 1, the mid-track line in mode 2); ``completed``
    those that passed the last checkpoint. ``min_finish_time`` is NaN without finishers."""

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
    #: Wall time of the evaluation; not part of equality (it is not a result).
    seconds: float = field(compare=False)

    def to_dict(self) -> dict[str, float | int | None]:
        """Plain JSON types; NaN becomes None."""
        return {
            k: None if isinstance(v, float) and math.isnan(v) else v
            for k, v in asdict(self).items()
        }

    @classmethod
    def from_dict(cls, data: dict) -> GenerationStats:
        """Inverse of :meth:`to_dict`; a missing, unknown or mistyped field is a
        ValueError."""
        if not isinstance(data, dict):
            raise ValueError(f"generation stats must be a mapping, got {type(data).__name__}")
        values = {}
        for f in fields(cls):
            if f.name not in data:
                raise ValueError(f"generation stats lack {f.name!r}")
            value = data[f.name]
            if f.type == "int":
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
        return cls(**values)


@dataclass(frozen=True)
class Generation:
    """One evaluated generation: its genomes, their fitness and measurements, and the
    state a resumed run restarts from (the GA generator's state before it bred the next
    generation, and the lifetime schedule's state after this one)."""

    stats: GenerationStats
    genomes: np.ndarray
    fitness: np.ndarray
    evaluation: Evaluation
    rng_state: dict
    lifetime_state: dict


#: Called after every generation with the trainer and the generation just evaluated.
Callback = Callable[["Trainer", Generation], None]


class Trainer:
    """Runs a :class:`TrainConfig` generation after generation.

    ``history`` keeps every generation's stats; ``best_genome``, ``best_fitness`` and
    ``best_generation`` the fittest genome seen so far.
    """

    def __init__(self, config: TrainConfig, terrain: Terrain | None = None) -> None:
        """A fresh run of ``config`` on ``terrain`` (default: generated from the config)."""
        self.config = config
        t = config.terrain
        self.terrain = terrain or generate_terrain(
            seed=t.seed, roads=t.roads, straight_ratio=t.straight_ratio, candidates=t.candidates
        )
        self.simulator = Simulator(
            self.terrain.track(mid_finish=config.mid_finish), layers=config.layers
        )
        self.fitness = config.fitness_function()
        self.schedule = config.lifetime.schedule()
        self.rng = np.random.default_rng(config.seed)
        self.genomes = config.ga.random_population(self.rng, self.simulator.genome_size)
        self.generation = 0
        self.history: list[GenerationStats] = []
        self.best_genome: np.ndarray | None = None
        self.best_fitness = -math.inf
        self.best_generation = -1

    @property
    def done(self) -> bool:
        """Whether the configured number of generations has run."""
        return self.generation >= self.config.generations

    def step(self) -> Generation:
        """Evaluates the current generation, records it and breeds the next one."""
        lifetime = self.schedule.lifetime
        started = time.perf_counter()
        record = Record(outputs=True) if self.config.record_outputs else None
        evaluation = self.simulator.evaluate(
            self.genomes, lifetime, threads=self.config.threads, record=record
        )
        seconds = time.perf_counter() - started
        fitness = self.fitness(evaluation.measurements())
        best = int(np.argmax(fitness))
        finished = np.isfinite(evaluation.finish_time)
        stats = GenerationStats(
            generation=self.generation,
            lifetime=lifetime,
            max_fitness=float(fitness[best]),
            mean_fitness=float(fitness.mean()),
            median_fitness=float(np.median(fitness)),
            best_index=best,
            completed=int(evaluation.completed.sum()),
            finished=int(finished.sum()),
            crashed=int(evaluation.crashed.sum()),
            min_finish_time=float(evaluation.finish_time[finished].min())
            if finished.any()
            else math.nan,
            max_checkpoints=int(evaluation.checkpoints_passed.max()),
            agent_steps=evaluation.agent_steps,
            seconds=seconds,
        )
        self.schedule.update(stats.max_fitness, bool(finished.any()))
        generation = Generation(
            stats,
            self.genomes,
            fitness,
            evaluation,
            rng_state=portable_state(self.rng),
            lifetime_state=self.schedule.to_dict(),
        )
        self._record(stats, self.genomes)
        self._breed(fitness)
        return generation

    def _record(self, stats: GenerationStats, genomes: np.ndarray) -> None:
        """Adds a generation to the history and the best-so-far."""
        if stats.max_fitness > self.best_fitness:
            self.best_fitness = stats.max_fitness
            self.best_genome = genomes[stats.best_index].copy()
            self.best_generation = stats.generation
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
        trainer = cls(config, run.terrain)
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
