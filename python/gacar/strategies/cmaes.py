"""CMA-ES (the ``cma`` package) over the weights of the fixed network.

``cma.CMAEvolutionStrategy`` does the search; this class gives it the ask/tell seam of
:class:`gacar.strategies.Strategy`, a seeded random source of its own (so that nothing
else using numpy's global generator disturbs it) and a state of plain data. ``cma`` keeps
its state in attributes of the strategy object and of its parts (sampler, step-size
adaptation, ...): :meth:`CMAES.state` saves every attribute holding plain data, and
:meth:`CMAES.from_state` builds the strategy afresh from the same settings and writes
them back, with the random generator's state, so that it asks bit for bit what the
original asks.
"""

from __future__ import annotations

from typing import Any

import cma
import numpy as np
from cma.utilities import utils as cma_utils

from gacar import _core
from gacar.networks import DEFAULT_LAYERS
from gacar.strategies import check_fitness

#: The parts of a ``cma.CMAEvolutionStrategy`` whose plain attributes change as it runs:
#: the strategy itself (mean, step size, paths, counters), its sampler (covariance and
#: eigendecomposition), step-size adaptation, coordinate scaling, best-so-far, fitness
#: history, and stopping bookkeeping.
PARTS = ("", "sm", "adapt_sigma", "sigma_vec", "best", "fit", "const", "_stoptolxstagnation")
#: Attributes of the strategy not saved: the last generation's samples and tell arguments
#: (``ary``, ``pop_sorted``, ``_tell2_args``), which the next ask and tell write before
#: anything reads them, and the covariance and eigenbasis (``C``, ``B``), which are the
#: sampler's own arrays and are restored as those.
UNSAVED = ("ary", "pop_sorted", "_tell2_args")
SHARED = ("C", "B")


def _is_plain(value: Any) -> bool:
    """Whether ``value`` is plain data (no objects, no functions)."""
    if value is None or isinstance(value, bool | int | float | str | np.ndarray | np.generic):
        return not (isinstance(value, np.ndarray) and value.dtype == object)
    if type(value) in (list, tuple):  # not subclasses: those are objects with behaviour
        return all(_is_plain(v) for v in value)
    if type(value) is dict:
        return all(isinstance(k, str | int) and _is_plain(v) for k, v in value.items())
    return False


def _copy(value: Any) -> Any:
    """A deep copy of plain ``value`` with numpy scalars as Python numbers."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_copy(v) for v in value]
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    return value


def _part(es: cma.CMAEvolutionStrategy, name: str) -> Any:
    return getattr(es, name) if name else es


class CMAES:
    """CMA-ES over the genomes of an MLP with ``layers`` (default the paper's 6-5-2),
    ``population`` candidates a generation, from ``mean`` (default zeros) with step size
    ``sigma``; ``seed`` fixes every draw."""

    def __init__(
        self,
        layers: tuple[int, ...] = DEFAULT_LAYERS,
        population: int = 75,
        sigma: float = 0.5,
        seed: int = 0,
        mean: np.ndarray | None = None,
    ) -> None:
        size = _core.genome_size(list(layers))
        start = np.zeros(size) if mean is None else np.asarray(mean, dtype=np.float64)
        if start.shape != (size,):
            raise ValueError(f"mean must have the genome size {size}, got shape {start.shape}")
        if population < 2:
            raise ValueError(f"population must be at least 2, got {population}")
        self._settings = {
            "layers": list(layers),
            "population": int(population),
            "sigma": float(sigma),
            "seed": int(seed),
            "mean": start.copy(),
        }
        self._rng = np.random.Generator(np.random.MT19937(seed))
        options = {
            "popsize": int(population),
            "randn": lambda *shape: self._rng.standard_normal(shape),
            "seed": float("nan"),
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,
        }
        self._es = cma.CMAEvolutionStrategy(start, float(sigma), options)
        self._asked: list[np.ndarray] | None = None

    def ask(self) -> np.ndarray:
        """This generation's genomes, float32 ``(population, genome size)``."""
        if self._asked is None:
            self._asked = self._es.ask()
        return np.asarray(self._asked, dtype=np.float32)

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness of the asked genomes, in order (higher is better; ``cma`` minimises
        its negation)."""
        if self._asked is None:
            raise RuntimeError("tell comes after ask")
        values = check_fitness(fitness, len(self._asked))
        self._es.tell(self._asked, (-values).tolist())
        self._asked = None

    def settings(self) -> dict[str, Any]:
        """What the strategy was made with: layers, population, step size, seed, mean."""
        return _copy(self._settings)

    @property
    def mean(self) -> np.ndarray:
        """The distribution's mean, the strategy's best guess of a genome."""
        return np.asarray(self._es.mean, dtype=np.float32)

    def state(self) -> dict[str, Any]:
        """Settings, random state and every plain attribute of the ``cma`` parts, taken
        between generations."""
        if self._asked is not None:
            raise RuntimeError("state is taken between generations: tell the asked genomes first")
        es = self._es
        if any(getattr(es, k) is not getattr(es.sm, k) for k in SHARED):
            raise RuntimeError("cma's covariance is no longer its sampler's: not saved")
        left_out = {*UNSAVED, *SHARED}
        parts = {}
        for name in PARTS:
            attributes = vars(_part(es, name))
            parts[name] = {
                k: _copy(v)
                for k, v in attributes.items()
                if _is_plain(v) and not (name == "" and k in left_out)
            }
        random_state = _copy(self._rng.bit_generator.state)
        # Run files store int64, not uint32: the key's words fit.
        random_state["state"]["key"] = random_state["state"]["key"].astype(np.int64)
        return {
            "strategy": "cmaes",
            "settings": _copy(self._settings),
            "random": random_state,
            "parts": parts,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> CMAES:
        """The strategy ``state`` came from, rebuilt from its settings and overwritten with
        its saved attributes and random state."""
        if state.get("strategy") != "cmaes":
            raise ValueError(f"not a CMA-ES state: strategy {state.get('strategy')!r}")
        settings = state["settings"]
        strategy = cls(
            tuple(settings["layers"]),
            settings["population"],
            settings["sigma"],
            settings["seed"],
            np.asarray(settings["mean"]),
        )
        for name, attributes in state["parts"].items():
            part = _part(strategy._es, name)
            for key, value in attributes.items():
                value = _copy(value)
                fresh = getattr(part, key, None)
                if isinstance(fresh, tuple):  # stored as a list
                    value = tuple(value)
                elif isinstance(fresh, np.ndarray) and not isinstance(value, np.ndarray):
                    value = np.asarray(value, dtype=fresh.dtype)
                setattr(part, key, value)
        for key in SHARED:
            setattr(strategy._es, key, getattr(strategy._es.sm, key))
        # The wall-clock timer ``cma`` starts at its first ask (it steers nothing).
        strategy._es.timer = cma_utils.ElapsedWCTime()
        random_state = dict(state["random"])
        random_state["state"] = dict(random_state["state"])
        random_state["state"]["key"] = np.asarray(random_state["state"]["key"], dtype=np.uint32)
        strategy._rng.bit_generator.state = random_state
        es = strategy._es
        waiting = len(es.pop_injection_solutions) + len(es.pop_injection_directions)
        if waiting > strategy._settings["population"]:  # cma would ask them all
            raise ValueError(
                f"it injects {waiting} solutions into a population of "
                f"{strategy._settings['population']}"
            )
        return strategy
