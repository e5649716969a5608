"""Fitness: a linear combination of what the simulator measured for each car.

The paper scores an agent as ``f = a·x + b·y + …`` over measurements of its run and tried
five combinations, kept here as presets:

=========================  ===========================================================
preset                     fitness
=========================  ===========================================================
``displacement``           displacement
``checkpoints``            checkpoint_score
``checkpoints+speed``      checkpoint_score + SPEED_WEIGHT · average_speed
``checkpoints-crash``      checkpoint_score - CRASH_PENALTY · crash (mode 1, consistency)
``checkpoints-crash+time`` mode 1 + TIME_BONUS · inverse_finish_time (mode 2, efficiency;
                           cars are removed when they reach the mid-track finish line)
``rules``                  mode 2 + RULE_PENALTIES · infractions (roads with rules)
``rules+time``             ``rules`` with RULES_TIME_BONUS · inverse_finish_time instead
                           (the default of ``gacar train --rules``)
=========================  ===========================================================

A user can also give their own coefficients as text, ``"checkpoint_score=1,crash=-15"``.

A car trained on a panel of K terrains scores the :func:`panel_fitness` of its fitness on
each (their mean or minimum). :meth:`Fitness.on_panels` computes both steps for the
measurements of many generations at once, bit for bit as the trainer computes them one
generation at a time: loading a run recomputes every stored fitness with it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from gacar.checks import is_real
from gacar.simulator import RULE_MEASUREMENTS

__all__ = [
    "CRASH_PENALTY",
    "PANEL_FITNESS",
    "PRESETS",
    "RULES_TIME_BONUS",
    "RULE_PENALTIES",
    "RULE_TERMS",
    "SPEED_WEIGHT",
    "TERMS",
    "TIME_BONUS",
    "Fitness",
    "panel_fitness",
    "term_values",
]

#: The terms a fitness can weigh, with what each one is per car.
TERMS: Mapping[str, str] = MappingProxyType(
    {
        "checkpoint_score": "sum of the scores of the checkpoints passed",
        "checkpoints_passed": "number of checkpoints passed",
        "crash": "1 if the car hit a rail, else 0",
        "completed": "1 if the car passed the last checkpoint, else 0",
        "inverse_finish_time": "1 / seconds to reach the finish line, 0 if never reached",
        "alive_time": "seconds the car was alive",
        "distance": "metres travelled",
        "displacement": "metres from the start, in a straight line",
        "average_speed": "mean speed in metres per second",
        "red_lights": "red lights run (roads with rules)",
        "stop_signs": "stop signs run (roads with rules)",
        "pedestrians_hit": "1 if the car hit a pedestrian, else 0 (roads with rules)",
        "speeding_time": "seconds over the speed limit plus its tolerance (roads with rules)",
        "speeding_distance": "metres over the speed limit plus its tolerance (roads with rules)",
        "speeding_excess": "the worst m/s over the speed limit (roads with rules)",
    }
)
#: The terms only roads with rules measure: the core's infractions.
RULE_TERMS = RULE_MEASUREMENTS

#: What a crash costs in modes 1 and 2. The paper only says "a high penalty". Ten is the
#: apex score of a turn's checkpoint parabola (1 … 10 … 1): a crash wipes out about one
#: turn's worth of progress, so a car that stops safely short of a rail beats one that
#: drives into it, while a car that clears a turn before crashing still earns a positive
#: fitness. The gene pool counts fitness below zero as zero, so a much larger penalty would
#: give every early crasher the same zero weight and leave selection blind in the first
#: generations, when nearly every car crashes.
CRASH_PENALTY = 10.0

#: Weight of the average speed (m/s) in ``checkpoints+speed``: one point per m/s, so a car
#: cruising at 10 m/s earns about what one turn's apex checkpoint is worth.
SPEED_WEIGHT = 1.0

#: The paper's mode 2 bonus, "5000 / time" to the mid-track finish line.
TIME_BONUS = 5000.0

#: What each infraction costs in the ``rules`` preset (roads with rules): a red light or
#: a stop sign run five turns' apex checkpoints, a pedestrian hit ten (it also ends the run
#: as a crash), each second of speeding five points — measured in RESULTS.md ("Roads with
#: rules"): 2.5 times these of a first guess (-20, -20, -50, -1) trained better drivers
#: once the lifetime let cars drive whole roads.
RULE_PENALTIES: Mapping[str, float] = MappingProxyType(
    {"red_lights": -50.0, "stop_signs": -50.0, "pedestrians_hit": -100.0, "speeding_time": -5.0}
)

#: The finishing-time bonus of the ``rules+time`` preset, ``35000 / time``: at a road's
#: 100 s a second saved is worth 3.5 points, against 5 for a second of speeding, so that
#: evolution keeps the rule-following driver's pace instead of trading it for margin —
#: measured in RESULTS.md ("Roads with rules", "Time pressure"): with the ``rules``
#: preset's 5000 the network finished 5-9 % slower than the rule-following driver, with
#: 35000 2-3 % slower at a driving score as good (both fitted to the rule-following
#: driver; with the tuned rule driver's fit and the driving score bar of today's run,
#: 0.8-1.6 % faster: "A teacher tuned for the driving score").
RULES_TIME_BONUS = 35000.0

#: How a car's fitness on the K terrains of a panel becomes its fitness.
PANEL_FITNESS = ("mean", "min")


@dataclass(frozen=True)
class Fitness:
    """A fitness function, ``Σ coefficient * term`` over the :data:`TERMS` of each car.

    Attributes:
        coefficients: term name → finite coefficient, at least one term (read-only).
    """

    coefficients: Mapping[str, float]

    def __post_init__(self) -> None:
        coefficients = dict(self.coefficients)
        if not coefficients:
            raise ValueError("a fitness needs at least one term; " + _accepted_terms())
        for name, value in coefficients.items():
            _check_term(name)
            _check_coefficient(name, value)
        frozen = MappingProxyType({name: float(value) for name, value in coefficients.items()})
        object.__setattr__(self, "coefficients", frozen)

    @classmethod
    def preset(cls, name: str) -> Fitness:
        """The paper's fitness called ``name``, one of :data:`PRESETS`."""
        try:
            return PRESETS[name]
        except KeyError:
            raise ValueError(
                f"unknown fitness preset {name!r}; presets: {', '.join(PRESETS)}"
            ) from None

    @classmethod
    def parse(cls, text: str) -> Fitness:
        """A fitness from text: a preset name, or ``name=coefficient`` pairs joined by commas.

        Example: ``"checkpoint_score=1, crash=-15"``. Raises ValueError for a malformed
        pair, an unknown or repeated term, or a coefficient that is not a finite number.
        """
        text = text.strip()
        if "=" not in text:
            if text in PRESETS:
                return PRESETS[text]
            raise ValueError(
                f"unknown fitness {text!r}: give a preset ({', '.join(PRESETS)}) "
                "or coefficients such as 'checkpoint_score=1,crash=-10'"
            )
        coefficients: dict[str, float] = {}
        for item in text.split(","):
            name, value = _parse_pair(item)
            if name in coefficients:
                raise ValueError(f"fitness term {name!r} is given twice")
            coefficients[name] = value
        return cls(coefficients)

    def __str__(self) -> str:
        """The coefficients as text that :meth:`parse` reads back to an equal fitness."""
        return ",".join(f"{name}={value!r}" for name, value in self.coefficients.items())

    def __call__(self, measurements: Mapping[str, np.ndarray]) -> np.ndarray:
        """The fitness of every car, float64 ``(P,)``, from the simulator's measurements.

        Raises:
            ValueError: if a measurement a term needs is missing, is not 1-D, differs in
                length from the others, or gives a non-finite term.
        """
        terms = {
            name: coefficient * term_values(measurements, name)
            for name, coefficient in self.coefficients.items()
        }
        if len({term.size for term in terms.values()}) > 1:
            sizes = ", ".join(f"{name}: {term.size}" for name, term in terms.items())
            raise ValueError(f"measurements differ in number of cars ({sizes})")
        return np.sum(list(terms.values()), axis=0)

    def on_panels(self, measurements: Mapping[str, np.ndarray], how: str) -> np.ndarray:
        """The :func:`panel_fitness` of every car from measurements of shape
        ``(..., K, P)`` (any leading axes, such as a run's generations; then its K
        training terrains and its P cars): float64 ``(..., P)``, bit for bit what scoring
        each panel alone, one ``(P,)`` call per terrain, gives.

        The terms of every drive are computed in one call: numpy adds a term to a term in
        the same order for arrays of any length but one (a lone element's sum is
        reduced another way), so a population of one car is scored a drive at a time.

        Raises:
            ValueError: as :meth:`__call__`, or if the measurements differ in shape.
        """
        used = {"crash": "crashed", "inverse_finish_time": "finish_time"}
        names = {used.get(term, term) for term in self.coefficients}
        arrays = {name: np.asarray(_field(measurements, name)) for name in sorted(names)}
        shapes = {array.shape for array in arrays.values()}
        if len(shapes) != 1 or len(next(iter(shapes))) < 2:
            raise ValueError(f"measurements must share one (..., K, P) shape, got {shapes}")
        (shape,) = shapes
        if shape[-1] == 1:
            per_terrain = np.empty(shape)
            for index in np.ndindex(*shape[:-1]):
                per_terrain[index] = self({name: a[index] for name, a in arrays.items()})
        else:
            flat = {name: array.reshape(-1) for name, array in arrays.items()}
            per_terrain = self(flat).reshape(shape)
        return panel_fitness(per_terrain, how)


def panel_fitness(per_terrain: np.ndarray, how: str) -> np.ndarray:
    """Each car's fitness over its panel of training terrains from its fitness on each:
    ``per_terrain`` is ``(..., K, P)`` (terrains, then cars), the result ``(..., P)``,
    the mean over the K terrains (``how="mean"``) or their minimum (``"min"``), one of
    :data:`PANEL_FITNESS`. Numpy reduces the terrain axis the same way whatever the
    leading axes, so many generations at once give what each alone gives."""
    if how == "mean":
        return per_terrain.mean(axis=-2)
    if how == "min":
        return per_terrain.min(axis=-2)
    raise ValueError(f"panel fitness must be one of {', '.join(PANEL_FITNESS)}, got {how!r}")


def _field(measurements: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    if name not in measurements:
        raise ValueError(f"measurement {name!r} is missing; got {', '.join(measurements)}")
    return measurements[name]


def term_values(measurements: Mapping[str, np.ndarray], term: str) -> np.ndarray:
    """The values of one of the :data:`TERMS` for every car, as float64 ``(P,)``."""
    _check_term(term)
    if term == "crash":
        values = _measurement(measurements, "crashed")
    elif term == "inverse_finish_time":
        values = _inverse_finish_time(_measurement(measurements, "finish_time"))
    else:
        values = _measurement(measurements, term)
    if not np.isfinite(values).all():
        raise ValueError(f"fitness term {term!r} has non-finite values")
    return values


def _inverse_finish_time(finish_time: np.ndarray) -> np.ndarray:
    """``1 / finish_time``, 0 for cars that never reached the finish (NaN)."""
    reached = ~np.isnan(finish_time)
    if (finish_time[reached] <= 0.0).any():
        raise ValueError("measurement 'finish_time' must be positive (or NaN when not reached)")
    inverse = np.zeros_like(finish_time)
    np.divide(1.0, finish_time, out=inverse, where=reached)
    return inverse


def _measurement(measurements: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    if name not in measurements:
        raise ValueError(f"measurement {name!r} is missing; got {', '.join(measurements)}")
    values = np.asarray(measurements[name], dtype=np.float64)
    if values.ndim != 1:
        raise ValueError(f"measurement {name!r} must be 1-D (one per car), got {values.shape}")
    return values


def _parse_pair(item: str) -> tuple[str, float]:
    name, sep, value = (part.strip() for part in item.partition("="))
    if not sep or not name:
        raise ValueError(f"fitness term {item.strip()!r} is not of the form name=coefficient")
    _check_term(name)
    try:
        coefficient = float(value)
    except ValueError:
        raise ValueError(f"coefficient of {name!r} is not a number: {value!r}") from None
    _check_coefficient(name, coefficient)
    return name, coefficient


def _check_term(name: object) -> None:
    if name not in TERMS:
        raise ValueError(f"unknown fitness term {name!r}; " + _accepted_terms())


def _check_coefficient(name: str, value: object) -> None:
    if not is_real(value):
        raise ValueError(f"coefficient of {name!r} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"coefficient of {name!r} must be finite, got {value!r}")


def _accepted_terms() -> str:
    return "accepted terms: " + ", ".join(TERMS)


#: The paper's fitness functions by name, see the module docstring. A run header names
#: its preset and the loader recomputes every stored generation's fitness with the
#: preset's coefficients, so a preset's coefficients never change (tests hold them): a
#: new weighting is a new name, and older run files keep loading.
PRESETS: Mapping[str, Fitness] = MappingProxyType(
    {
        "displacement": Fitness({"displacement": 1.0}),
        "checkpoints": Fitness({"checkpoint_score": 1.0}),
        "checkpoints+speed": Fitness({"checkpoint_score": 1.0, "average_speed": SPEED_WEIGHT}),
        "checkpoints-crash": Fitness({"checkpoint_score": 1.0, "crash": -CRASH_PENALTY}),
        "checkpoints-crash+time": Fitness(
            {
                "checkpoint_score": 1.0,
                "crash": -CRASH_PENALTY,
                "inverse_finish_time": TIME_BONUS,
            }
        ),
        "rules": Fitness(
            {
                "checkpoint_score": 1.0,
                "crash": -CRASH_PENALTY,
                "inverse_finish_time": TIME_BONUS,
                **RULE_PENALTIES,
            }
        ),
        "rules+time": Fitness(
            {
                "checkpoint_score": 1.0,
                "crash": -CRASH_PENALTY,
                "inverse_finish_time": RULES_TIME_BONUS,
                **RULE_PENALTIES,
            }
        ),
    }
)
