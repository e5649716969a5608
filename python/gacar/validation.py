"""Validation: which network of a run is most likely to drive roads it has never seen.

Training fitness says how well a car drove its training roads; once several cars drive
them all, it no longer says which one will drive the next road. So after every
generation the fittest few cars drive a fixed set of held-out validation terrains (see
:mod:`gacar.roads`: never trained on, never among ``gacar test``'s), to the end of the
road, as the test system does, and each gets a :class:`ValidationScore`. The run's best
network is the best validated car of the whole run, compared by
:meth:`ValidationScore.key`.

A few validation roads cannot tell a car that drives every road from one that was lucky on
them: the run picks the fastest of hundreds of validated cars, and the fastest is often
the one that takes a turn at the edge. So a run may hold **confirmation terrains** too,
more held-out roads (the next seeds of the validation stream): a validated car that
completed every validation road and would become the run's best drives them first, and
it becomes the best only if it completes them all (``confirmed``, the share it
completed, goes into its score). Few cars get that far, about ten in a default run, so
confirming costs a few generations' worth of driving, once each.

Validation never touches the GA: it draws no random numbers and changes no fitness, so a
run is the same bit for bit with or without it, apart from which network it exports.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from gacar.checks import is_real, is_whole
from gacar.driving_score import driving_score
from gacar.networks import Population, identity, member, members
from gacar.rules import RuleSettings, road_simulator
from gacar.sensors import RaySettings
from gacar.simulator import Evaluation, evaluate_panel
from gacar.terrain import Terrain

if TYPE_CHECKING:
    from gacar.evaluators import Evaluator

#: ``gacar train --rules``' driving score bar (``TrainConfig.driving_score_bar``): the
#: mean validation driving score from which a car is as good as any other on it and the
#: fastest wins. The driving-score-first order exported the most careful car, which is
#: the slowest (a car's speeding, and so its driving score, falls with its speed); 0.994
#: is a little above the rule-following driver's 0.992 to 0.993 (RESULTS.md, "A teacher
#: tuned for the driving score").
DRIVING_SCORE_BAR = 0.994


@dataclass(frozen=True)
class ValidationScore:
    """How one car drove the validation terrains: ``index`` is the car in its
    generation and ``fitness`` its training fitness, ``completed`` the share of terrains
    whose end it reached, ``progress`` the mean share of checkpoints passed and
    ``finish_time`` the mean time to the end over the completed terrains (NaN when none
    was); on roads with rules ``driving_score`` the mean driving score
    (:mod:`gacar.driving_score`), None on roads without; ``confirmed`` the share of the
    run's confirmation terrains the car completed, None when it did not drive them (only
    a car that completed every validation terrain and would have become the run's best
    does)."""

    index: int
    fitness: float
    completed: float
    progress: float
    finish_time: float
    driving_score: float | None = None
    confirmed: float | None = None

    @property
    def passed(self) -> bool:
        """Whether the car completed every confirmation terrain."""
        return self.confirmed == 1.0

    def key(self, bar: float = 1.0) -> tuple[float, ...]:
        """Larger is better: a car that completed every confirmation terrain first; then
        on roads with rules the highest mean driving score up to ``bar`` (the run's
        ``TrainConfig.driving_score_bar``: every car at the bar or above it ranks the
        same there; 1: the highest driving score always comes first); then most
        validation terrains completed, most confirmation terrains completed (none driven
        counts as none), most progress and the shortest mean finishing time. Without
        confirmation terrains the two confirmation places are the same for every car, so
        the order is the validation's alone."""
        time = self.finish_time if math.isfinite(self.finish_time) else math.inf
        plain = (self.completed, self.confirmed or 0.0, self.progress, -time)
        if self.driving_score is not None:
            plain = (min(self.driving_score, bar), *plain)
        return (float(self.passed), *plain)

    def if_confirmed(self) -> ValidationScore:
        """This score had the car completed every confirmation terrain: whether driving
        them could make it the run's best."""
        return replace(self, confirmed=1.0)

    def to_dict(self) -> dict[str, float | int | None]:
        """Plain JSON types; NaN becomes None; no ``driving_score`` without rules and no
        ``confirmed`` for a car that did not drive the confirmation terrains (the
        scores of runs before confirmation existed)."""
        data = {
            k: None if isinstance(v, float) and math.isnan(v) else v
            for k, v in asdict(self).items()
        }
        for name in ("driving_score", "confirmed"):
            if data[name] is None:
                del data[name]
        return data

    @classmethod
    def from_dict(cls, data: object, population: int) -> ValidationScore:
        """Inverse of :meth:`to_dict`; a car index outside the population, a share
        outside [0, 1] or a negative time is a ValueError."""
        keys = ("index", "fitness", "completed", "progress", "finish_time")
        if not isinstance(data, dict) or set(data) - {"driving_score", "confirmed"} != set(keys):
            raise ValueError(f"a validation score needs {', '.join(keys)}, got {data!r}")
        score = data.get("driving_score")
        if score is not None and not (is_real(score) and 0.0 <= score <= 1.0):
            raise ValueError(f"validation driving_score must be in [0, 1], got {score!r}")
        confirmed = data.get("confirmed")
        if confirmed is not None and not (is_real(confirmed) and 0.0 <= confirmed <= 1.0):
            raise ValueError(f"validation confirmed must be a share in [0, 1], got {confirmed!r}")
        index = data["index"]
        if not is_whole(index) or not 0 <= index < population:
            raise ValueError(f"validation index must be a car 0 to {population - 1}, got {index!r}")
        if not (is_real(data["fitness"]) and math.isfinite(data["fitness"])):
            raise ValueError(f"validation fitness must be a finite number, got {data['fitness']!r}")
        shares = [data["completed"], data["progress"]]
        if not all(is_real(v) and 0.0 <= v <= 1.0 for v in shares):
            raise ValueError(f"validation shares must be in [0, 1], got {shares!r}")
        if confirmed is not None and data["completed"] != 1:
            raise ValueError(
                "validation confirmed is there only for a car that completed every "
                f"validation terrain, not {data['completed']!r} of them"
            )
        time = data["finish_time"]
        if time is None:
            time = math.nan
        elif not (is_real(time) and math.isfinite(time) and time > 0):
            raise ValueError(f"validation finish_time must be a positive number, got {time!r}")
        return cls(
            int(index),
            float(data["fitness"]),
            float(shares[0]),
            float(shares[1]),
            time,
            None if score is None else float(score),
            None if confirmed is None else float(confirmed),
        )


class Validator:
    """Drives candidate networks on the validation terrains, all of them in one core call.

    A network scored in the previous call (an elite passed on unchanged) is not driven
    again: the core is deterministic, so its score could not change.
    """

    def __init__(
        self,
        terrains: Sequence[Terrain],
        layers: tuple[int, ...],
        max_time: float,
        threads: int | None = None,
        evaluator: Callable[[], Evaluator] | None = None,
        rules: RuleSettings | None = None,
        rays: RaySettings | None = None,
    ) -> None:
        """``evaluator`` gives the evaluator each call drives on (default: this machine
        with ``threads``); ``rules`` puts the rules they draw on the terrains; the cars
        sense the run's ``rays`` (default: the paper's five)."""
        self.terrains = tuple(terrains)
        self.evaluator = evaluator
        self.max_time = max_time
        self.threads = threads
        self._simulators = [road_simulator(t, rules, layers, rays=rays) for t in self.terrains]
        self._rules = rules is not None
        self._checkpoints = np.array([len(s.track.checkpoints) for s in self._simulators])
        self._seen: dict[bytes, tuple[float, float, float, float | None]] = {}

    def score(
        self, genomes: Population, fitness: np.ndarray, indices: Sequence[int]
    ) -> list[ValidationScore]:
        """The scores of network ``i`` of ``genomes`` (genome rows or graph networks;
        training fitness ``fitness[i]``) for each ``i`` in ``indices``, in that order."""
        keys = [identity(member(genomes, i)) for i in indices]
        new = [k for k, key in enumerate(keys) if key not in self._seen]
        scored: dict[bytes, tuple[float, float, float, float | None]] = {}
        if new:
            batch = members(genomes, [int(indices[k]) for k in new])
            evaluations = (
                self.evaluator().evaluate(self._simulators, batch, self.max_time)
                if self.evaluator is not None
                else evaluate_panel(self._simulators, batch, self.max_time, self.threads)
            )
            for j, k in enumerate(new):
                scored[keys[k]] = self._summary(evaluations, j)
        seen = {**self._seen, **scored}
        self._seen = {key: seen[key] for key in keys}
        return [
            ValidationScore(int(i), float(fitness[i]), *self._seen[key])
            for i, key in zip(indices, keys, strict=True)
        ]

    def _summary(
        self, evaluations: Sequence[Evaluation], car: int
    ) -> tuple[float, float, float, float | None]:
        completed = np.array([bool(e.completed[car]) for e in evaluations])
        passed = np.array([int(e.checkpoints_passed[car]) for e in evaluations])
        times = np.array([float(e.finish_time[car]) for e in evaluations])
        finish = float(times[completed].mean()) if completed.any() else math.nan
        progress = passed / self._checkpoints
        score = None
        if self._rules:
            names = ("pedestrians_hit", "red_lights", "stop_signs", "speeding_time", "alive_time")
            values = [[getattr(e, name)[car] for e in evaluations] for name in names]
            score = float(driving_score(progress, *values).mean())
        return float(completed.mean()), float(progress.mean()), finish, score


def best_of(scores: Sequence[ValidationScore], bar: float = 1.0) -> ValidationScore:
    """The best score by :meth:`ValidationScore.key` with the driving score ``bar`` (the
    first of ties)."""
    best = max(range(len(scores)), key=lambda k: (scores[k].key(bar), -k))
    return scores[best]
