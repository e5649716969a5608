"""A generation of a run as the trainer evaluates it: its stats (:class:`GenerationStats`,
computed from its arrays by :func:`generation_stats`) and the whole evaluated generation
(:class:`Generation`) that the trainer gives its callbacks and a run file records.

:func:`generation_stats` is the one place the stats come from: the trainer calls it for
each generation it evaluates, and the loader (:mod:`gacar.runs.record_checks`) for every
stored generation at once to check the stats a run file holds, so that the two cannot
drift apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

from gacar.checks import is_real, is_whole
from gacar.networks import Population
from gacar.simulator import MEASUREMENTS, RULE_MEASUREMENTS, Evaluation
from gacar.validation import ValidationScore

if TYPE_CHECKING:
    from gacar.config import TrainConfig


def record_measurements(config: TrainConfig) -> tuple[str, ...]:
    """The measurements a run's records hold: the infractions too on roads with rules
    (a run without them keeps the records it always had)."""
    return MEASUREMENTS + (RULE_MEASUREMENTS if config.terrain.rules is not None else ())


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

    def rank(self, bar: float = 1.0) -> tuple:
        """Larger is a better generation to export from: by the validation score when the
        run validates (:meth:`~gacar.validation.ValidationScore.key` with the run's
        driving score ``bar``), else by the max fitness; the earlier generation wins ties."""
        if self.validation is not None:
            return (*self.validation.key(bar), -self.generation)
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
        for name, kind in _STATS_FIELDS:
            if name not in data:
                raise ValueError(f"generation stats lack {name!r}")
            value = data[name]
            if name == "validation":
                if value is not None:
                    value = ValidationScore.from_dict(value, population)
            elif kind == "int":
                if not (type(value) is int or is_whole(value)) or value < 0:
                    raise ValueError(f"generation stats: {name} must be a count, got {value!r}")
            elif value is None:
                value = math.nan
            elif not (type(value) is float or is_real(value)):
                raise ValueError(f"generation stats: {name} must be a number, got {value!r}")
            values[name] = value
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


#: (name, type) of every field of the stats, in order.
_STATS_FIELDS = tuple((f.name, f.type) for f in fields(GenerationStats))


@dataclass(frozen=True)
class Generation:
    """One evaluated generation: its genomes, their fitness, its training terrains'
    seeds with one :class:`Evaluation` per terrain, and the state a resumed run restarts
    from (the GA generator's state before it bred the next generation, and the lifetime
    schedule's state after this one)."""

    stats: GenerationStats
    #: Genome rows, or a NEAT run's graph networks.
    genomes: Population
    fitness: np.ndarray
    terrain_seeds: tuple[int, ...]
    evaluations: tuple[Evaluation, ...]
    rng_state: dict
    lifetime_state: dict
    #: The search strategy's state after it heard this generation's fitness (None for
    #: the paper's GA, whose state is the generator's and the genomes).
    strategy_state: dict | None = None
    #: The measurements its record holds (:func:`record_measurements`).
    names: tuple[str, ...] = MEASUREMENTS

    def measurements(self) -> dict[str, np.ndarray]:
        """Every measurement of :attr:`names` as a ``(terrains, P)`` array, terrains in
        panel order."""
        return {name: np.stack([getattr(e, name) for e in self.evaluations]) for name in self.names}


#: The measurements the stats are computed from (:func:`generation_stats`).
STATS_MEASUREMENTS = ("completed", "crashed", "finish_time", "checkpoints_passed")


def generation_stats(
    fitness: np.ndarray, panels: Mapping[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """The stats the arrays of ``N`` generations give, each an ``(N,)`` array keyed by
    its :class:`GenerationStats` field: ``fitness`` is ``(N, P)`` and ``panels`` holds
    each of :data:`STATS_MEASUREMENTS` as ``(N, terrains, P)``. ``best_index`` is the
    first fittest car, ``min_finish_time`` NaN where no car finished; the counts are over
    every (car, terrain) drive."""
    finish = panels["finish_time"]
    done = np.isfinite(finish)
    finished = np.count_nonzero(done, axis=(1, 2))
    best = fitness.argmax(axis=1)
    fastest = np.where(done, finish, np.inf).min(axis=(1, 2))
    return {
        "max_fitness": fitness[np.arange(len(fitness)), best],
        "mean_fitness": fitness.mean(axis=1),
        "median_fitness": np.median(fitness, axis=1),
        "best_index": best,
        "completed": np.count_nonzero(panels["completed"], axis=(1, 2)),
        "finished": finished,
        "crashed": np.count_nonzero(panels["crashed"], axis=(1, 2)),
        "min_finish_time": np.where(finished > 0, fastest, np.nan),
        "max_checkpoints": panels["checkpoints_passed"].max(axis=(1, 2)),
    }


def evaluated_stats(
    generation: int,
    lifetime: float,
    fitness: np.ndarray,
    evaluations: Sequence[Evaluation],
    validation: ValidationScore | None,
    seconds: float,
) -> GenerationStats:
    """The stats of a generation just evaluated: :func:`generation_stats` of its fitness
    and its drives on every terrain (``evaluations``, in panel order)."""
    panels = {
        name: np.stack([getattr(e, name) for e in evaluations])[None] for name in STATS_MEASUREMENTS
    }
    computed = generation_stats(np.asarray(fitness)[None], panels)
    return GenerationStats(
        generation=generation,
        lifetime=lifetime,
        **{name: _plain(values[0]) for name, values in computed.items()},
        agent_steps=sum(e.agent_steps for e in evaluations),
        validation=validation,
        seconds=seconds,
    )


def _plain(value: np.generic) -> int | float:
    """A stat as a Python number; NaN as :data:`math.nan` itself, as a stored
    generation's stats hold it, so that equal stats compare equal."""
    number = value.item()
    return math.nan if isinstance(number, float) and math.isnan(number) else number
