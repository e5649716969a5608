"""The lifetime schedule: how many seconds the cars of each generation may drive.

The paper starts with a short lifetime (15 s) so that early generations are quick, and
lengthens it only once the agents have made the most of it: after "generation improvement"
GI = 15 generations without a rise of the max fitness, the lifetime grows by 5 s (the
paper's mode 1 run grew from 15 s to 65 s). Once a car completes the track the lifetime
stops growing: gacar's choice, where the paper stopped its run instead.

The rules, applied by :meth:`LifetimeSchedule.update` after each generation:

- A **rise** is a generation max fitness strictly greater than the best so far (the first
  generation always rises). A rise sets the new best and resets the stale counter to 0.
- Any other generation (equal *or lower* max fitness, e.g. an elite that now crashes later
  in a longer life) is **stale** and adds 1 to the counter.
- When the counter reaches ``patience``, the lifetime grows by ``step`` (never past
  ``maximum``) and the counter restarts at 0; the best so far is kept. At the maximum
  (or with a step of 0) the lifetime cannot grow and the counter just goes on counting.
- A generation in which a car completed the track **freezes** the lifetime for good, even
  if that same generation would have made it grow. Best and counter are still kept up to
  date, so the record stays true to the run.
- No lifetime, initial, grown or maximum, is ever longer than :data:`MAX_LIFETIME` (an
  hour of driving), so that every generation ends.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gacar.checks import is_finite, is_whole

__all__ = ["MAX_LIFETIME", "LifetimeSchedule"]

#: Longest lifetime of any generation, in seconds.
MAX_LIFETIME = 3600.0

_STATE_KEYS = ("growths", "stale_generations", "best", "frozen")
_SETTING_KEYS = ("initial", "step", "patience", "maximum")


@dataclass
class LifetimeSchedule:
    """The lifetime of each generation, grown when the max fitness stops rising.

    Attributes:
        initial: lifetime of generation 0, in seconds (> 0).
        step: seconds added at each growth (>= 0).
        patience: stale generations that trigger a growth (the paper's GI, >= 1).
        maximum: the lifetime never grows past this (>= ``initial``); None for no limit.
        growths: how many times the lifetime has grown.
        stale_generations: generations since the last rise or growth.
        best: the best max fitness so far; None before the first generation.
        frozen: True once a car completed the track; the lifetime no longer changes.
    """

    initial: float = 15.0
    step: float = 5.0
    patience: int = 15
    maximum: float | None = None
    growths: int = field(default=0, init=False)
    stale_generations: int = field(default=0, init=False)
    best: float | None = field(default=None, init=False)
    frozen: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        if not 0 < _finite("initial", self.initial) <= MAX_LIFETIME:
            raise ValueError(
                f"initial must be greater than 0 and at most {MAX_LIFETIME:g} s, got "
                f"{self.initial!r}"
            )
        if not 0 <= _finite("step", self.step) <= MAX_LIFETIME:
            raise ValueError(
                f"step must be at least 0 and at most {MAX_LIFETIME:g} s, got {self.step!r}"
            )
        if not is_whole(self.patience):
            raise ValueError(f"patience must be an integer, got {self.patience!r}")
        if self.patience < 1:
            raise ValueError(f"patience must be at least 1, got {self.patience}")
        if self.maximum is not None and not (
            self.initial <= _finite("maximum", self.maximum) <= MAX_LIFETIME
        ):
            raise ValueError(
                f"maximum must be at least initial={self.initial} and at most "
                f"{MAX_LIFETIME:g} s, got {self.maximum}"
            )

    @property
    def lifetime(self) -> float:
        """Seconds the cars of the coming generation may drive."""
        grown = self.initial + self.growths * self.step
        return min(grown, self._cap)

    @property
    def _cap(self) -> float:
        return MAX_LIFETIME if self.maximum is None else self.maximum

    def update(self, max_fitness: float, completed: bool) -> float:
        """Takes a finished generation into account and returns the lifetime for the next one.

        Args:
            max_fitness: the highest fitness of the generation (finite).
            completed: whether any car of the generation completed the track.
        """
        _finite("max_fitness", max_fitness)
        if not isinstance(completed, bool):
            raise ValueError(f"completed must be True or False, got {completed!r}")
        if self.best is None or max_fitness > self.best:
            self.best = float(max_fitness)
            self.stale_generations = 0
        else:
            self.stale_generations += 1
        self.frozen = self.frozen or completed
        if not self.frozen and self.stale_generations >= self.patience and self._can_grow():
            self.growths += 1
            self.stale_generations = 0
        return self.lifetime

    def after(self, max_fitness: float, completed: bool) -> LifetimeSchedule:
        """This schedule as :meth:`update` would leave it, itself unchanged: what a
        stored generation's schedule state is checked against."""
        following = copy.copy(self)
        following.update(max_fitness, completed)
        return following

    def _can_grow(self) -> bool:
        return self.step > 0 and self.lifetime < self._cap

    def to_dict(self) -> dict[str, Any]:
        """Settings and state as plain values (JSON and MessagePack ready)."""
        return {key: getattr(self, key) for key in (*_SETTING_KEYS, *_STATE_KEYS)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LifetimeSchedule:
        """The schedule that :meth:`to_dict` wrote, ready to resume the run exactly."""
        expected = {*_SETTING_KEYS, *_STATE_KEYS}
        if set(data) != expected:
            missing = sorted(expected - set(data))
            unknown = sorted(set(data) - expected)
            raise ValueError(f"lifetime schedule keys: missing {missing}, unknown {unknown}")
        schedule = cls(**{key: data[key] for key in _SETTING_KEYS})
        schedule._restore(data)
        return schedule

    def _restore(self, data: Mapping[str, Any]) -> None:
        for key in ("growths", "stale_generations"):
            value = data[key]
            if not is_whole(value) or value < 0:
                raise ValueError(f"{key} must be an integer of at least 0, got {value!r}")
        if data["best"] is not None:
            _finite("best", data["best"])
        if not isinstance(data["frozen"], bool):
            raise ValueError(f"frozen must be True or False, got {data['frozen']!r}")
        self.growths = int(data["growths"])
        self.stale_generations = int(data["stale_generations"])
        self.best = None if data["best"] is None else float(data["best"])
        self.frozen = data["frozen"]


def _finite(name: str, value: object) -> float:
    """``value`` as a float, after checking it is a finite real number."""
    if not is_finite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)
