"""Search strategies behind one ask/tell seam, so that the trainer can drive any of them.

A strategy proposes a generation (:meth:`Strategy.ask`), hears its fitness
(:meth:`Strategy.tell`) and can be saved and restored between generations as plain data
(:meth:`Strategy.state`, ``from_state``): dicts, lists, strings, numbers and numpy
arrays, which a run file stores as MessagePack, never a pickle. A strategy restored from
its state asks exactly what the original would have asked.

The implementations wrap existing libraries, imported only when used:
:class:`gacar.strategies.cmaes.CMAES` (the ``cma`` package, over the fixed network's
weights) and :class:`gacar.strategies.neat.NEAT` (neat-python, growing graph networks).
"""

from __future__ import annotations

import importlib
import math
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np

from gacar.networks import Population

S = TypeVar("S", bound="Strategy")

#: NEAT's shipped config (:mod:`gacar.strategies.neat`): 75 genomes, 6 inputs, 2 outputs,
#: feed-forward, tanh; here so that a run can read it without neat-python.
NEAT_DEFAULT_CONFIG = Path(__file__).with_name("neat_default.ini")

#: The strategies that wrap an optional library: module, class, and the extra that
#: installs the library.
OPTIONAL = {
    "cmaes": ("gacar.strategies.cmaes", "CMAES", "cmaes"),
    "neat": ("gacar.strategies.neat", "NEAT", "neat"),
}


class MissingLibrary(ValueError):
    """A strategy whose library is not installed: one line naming the extra."""


def strategy_class(name: str) -> type:
    """The class of strategy ``name`` of :data:`OPTIONAL`, imported now; its library
    missing is a :class:`MissingLibrary` naming the ``pip install`` that brings it."""
    module, cls, extra = OPTIONAL[name]
    try:
        return getattr(importlib.import_module(module), cls)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] == "gacar":
            raise
        raise MissingLibrary(
            f"strategy {name!r} needs {exc.name}, which is not installed: "
            f'pip install "gacar[{extra}]"'
        ) from None


class Strategy(Protocol):
    """The ask/tell seam every search strategy offers."""

    def ask(self) -> Population:
        """This generation's population; the same one until :meth:`tell`."""
        ...

    def tell(self, fitness: np.ndarray) -> None:
        """The fitness of every member of the last :meth:`ask`, in its order (higher is
        better); moves on to the next generation."""
        ...

    def state(self) -> dict[str, Any]:
        """Everything needed to go on, as plain data, taken between generations."""
        ...

    def settings(self) -> dict[str, Any]:
        """What the strategy was made with (not what it learnt), as plain data: a resumed
        run checks that its saved state has its config's. What :meth:`state` holds under
        the same names (NEAT's config text) a run file's records leave out: the run
        header's config gives it back."""
        ...

    @classmethod
    def from_state(cls: type[S], state: dict[str, Any]) -> S:
        """The strategy ``state`` was taken from, as it was."""
        ...


def check_fitness(fitness: Any, size: int) -> np.ndarray:
    """``fitness`` as ``size`` finite float64 values, or a ``ValueError`` saying why not."""
    values = np.asarray(fitness, dtype=np.float64).reshape(-1)
    if values.shape != (size,):
        raise ValueError(f"fitness must have one value per member ({size}), got {values.size}")
    if not np.isfinite(values).all():
        raise ValueError("fitness must be finite")
    return values


#: The key of the one-key mapping that stands for a NaN or infinite float in a
#: :func:`portable` state (JSON holds no such number).
FLOAT_KEY = "__float__"


def portable(state: Any) -> Any:
    """``state`` with every NaN or infinite Python float as ``{FLOAT_KEY: "nan" | "inf" |
    "-inf"}``, so that the JSON form of a run file holds it too (arrays keep their own
    encoding); :func:`restored` undoes it. Taken every generation of a long run, so the
    common types are told apart first, by exact type."""
    kind = type(state)
    if kind in _SCALARS:
        return state
    if kind is dict or (kind not in _LISTS and isinstance(state, dict)):
        return {k: portable(v) for k, v in state.items()}
    if kind in _LISTS or isinstance(state, list | tuple):
        return [portable(v) for v in state]
    if isinstance(state, float) and not math.isfinite(state):
        return {FLOAT_KEY: repr(float(state))}
    return state


_SCALARS = frozenset({int, str, bool, type(None)})
_LISTS = frozenset({list, tuple})


def restored(state: Any) -> Any:
    """Inverse of :func:`portable`."""
    if isinstance(state, dict):
        if set(state) == {FLOAT_KEY} and state[FLOAT_KEY] in ("nan", "inf", "-inf"):
            return float(state[FLOAT_KEY])
        return {k: restored(v) for k, v in state.items()}
    if isinstance(state, list):
        return [restored(v) for v in state]
    return state
