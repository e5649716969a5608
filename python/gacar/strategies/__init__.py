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

import contextlib
import importlib
import math
import re
import traceback
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numpy as np

from gacar.errors import LibraryError, MissingLibrary, install_hint
from gacar.networks import Population

S = TypeVar("S", bound="Strategy")

#: NEAT's shipped config (:mod:`gacar.strategies.neat`): 75 genomes, 6 inputs (the
#: paper's five rays and the speed; a run puts its own sensors' count in their place:
#: :func:`neat_default_text`), 2 outputs, feed-forward, tanh; here so that a run can read
#: it without neat-python. Its text is left as it was, so that the headers of runs of
#: the paper's five rays that hold it stay the same.
NEAT_DEFAULT_CONFIG = Path(__file__).with_name("neat_default.ini")


def neat_default_text(inputs: int) -> str:
    """The shipped NEAT config's text for genomes of ``inputs`` inputs (10 for a new
    run's nine rays, 6 for the paper's five, 13 on roads with rules:
    :data:`gacar.rules.RULE_LAYERS`)."""
    text = NEAT_DEFAULT_CONFIG.read_text()
    return re.sub(r"(?m)^num_inputs(\s*)= *\d+", rf"num_inputs\g<1>= {inputs}", text)


#: The strategies that wrap an optional library: module, class, and the extra that
#: installs the library.
OPTIONAL = {
    "cmaes": ("gacar.strategies.cmaes", "CMAES", "cmaes"),
    "neat": ("gacar.strategies.neat", "NEAT", "neat"),
}
#: The search strategies a run can train with: the paper's GA (:mod:`.paper_ga`), CMA-ES
#: over the same network's weights, NEAT growing graph networks.
STRATEGIES = ("ga", *OPTIONAL)


#: The step sizes CMA-ES starts from (``cmaes_sigma``, ``--cmaes-sigma``): far past any
#: useful step for genes of order one on either side, and inside what its float32
#: genomes and ``cma``'s float64 arithmetic hold (1e308 overflows the genomes, 1e-320
#: is a subnormal float whose inverse is infinite).
CMAES_SIGMA_RANGE = (1e-6, 1e6)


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
            f"strategy {name!r} needs {exc.name}, which is not installed: {install_hint(extra)}"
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


# --- checking saved states before any library sees them -----------------------------------
#
# A strategy's ``from_state`` checks every field of a state in one pass before it hands
# anything to numpy, ``cma`` or neat-python: a ``ValueError`` naming the field's path
# (``random.state.pos``, ``genomes[3].nodes[0][1]``), which a resumed run reports as one
# line naming the run file and generation.


def field_error(path: str, message: str) -> ValueError:
    """The error of a state's field at ``path``."""
    return ValueError(f"{path} {message}")


def check_mapping(value: Any, path: str, keys: Any, optional: Any = ()) -> dict:
    """``value`` as a mapping holding ``keys`` (and perhaps ``optional``), no other key."""
    if type(value) is not dict:
        raise field_error(path, f"must be a mapping, got {type(value).__name__}")
    missing = [k for k in keys if k not in value]
    if missing:
        raise field_error(path, f"lacks {missing[0]!r}")
    extra = [k for k in value if k not in keys and k not in optional]
    if extra:
        raise field_error(path, f"holds an unknown key {extra[0]!r}")
    return value


def check_list(value: Any, path: str, length: int | None = None) -> list:
    """``value`` as a list (of ``length`` items, when given)."""
    if type(value) not in (list, tuple):
        raise field_error(path, f"must be a list, got {type(value).__name__}")
    if length is not None and len(value) != length:
        raise field_error(path, f"must hold {length} items, got {len(value)}")
    return list(value)


def check_count(value: Any, path: str, low: int = 0, high: int | None = None) -> int:
    """``value`` as a whole number from ``low`` (to ``high``, when given)."""
    if type(value) is not int:
        raise field_error(path, f"must be a whole number, got {_shown(value)}")
    if value < low or (high is not None and value > high):
        upper = "" if high is None else f" to {'2**63 - 1' if high == 2**63 - 1 else high}"
        raise field_error(path, f"must be from {low}{upper}, got {value}")
    return value


def check_real(
    value: Any, path: str, low: float = -math.inf, high: float = math.inf, above: bool = False
) -> float:
    """``value`` as a finite number from ``low`` to ``high`` (``above``: past ``low``)."""
    if type(value) not in (int, float) or not math.isfinite(value):
        raise field_error(path, f"must be a finite number, got {_shown(value)}")
    if value < low or value > high or (above and value == low):
        where = f"above {low:g}" if above else f"at least {low:g}"
        if high < math.inf:
            where = f"{where} and at most {high:g}"
        raise field_error(path, f"must be {where}, got {value!r}")
    return float(value)


def _shown(value: Any) -> str:
    """``value`` in an error message: short, one line."""
    text = repr(value) if type(value) in (int, float, str, bool, type(None)) else None
    if text is None or len(text) > 40:
        return f"a {type(value).__name__}"
    return text


#: Words of a Mersenne Twister's (MT19937) state: Python's ``random`` and numpy's.
MT_WORDS = 624


def _check_words(words: Any, path: str) -> None:
    if isinstance(words, np.ndarray):
        if words.shape != (MT_WORDS,) or words.dtype.kind not in "iu":
            raise field_error(path, f"must be {MT_WORDS} whole numbers")
        if words.size and (int(words.min()) < 0 or int(words.max()) >= 2**32):
            raise field_error(path, "must be words from 0 to 2**32 - 1")
        return
    check_list(words, path, MT_WORDS)
    if not all(type(w) is int and 0 <= w < 2**32 for w in words):
        raise field_error(path, "must be words from 0 to 2**32 - 1")


def check_numpy_mt19937(state: Any, path: str) -> None:
    """A state of numpy's ``MT19937`` bit generator: its name, 624 words below 2**32 and
    a position from 0 to 624 (numpy reads ``key[pos]`` unchecked: a larger one crashes
    the process)."""
    check_mapping(state, path, ("bit_generator", "state"))
    if state["bit_generator"] != "MT19937":
        raise field_error(f"{path}.bit_generator", "must be 'MT19937'")
    inner = check_mapping(state["state"], f"{path}.state", ("key", "pos"))
    _check_words(inner["key"], f"{path}.state.key")
    check_count(inner["pos"], f"{path}.state.pos", 0, MT_WORDS)


def check_python_random(state: Any, path: str) -> None:
    """A state of Python's ``random`` as a strategy saves it: version 3, its 624 words
    below 2**32 and the position (0 to 624), and the Gaussian kept for the next draw (none
    or a finite number)."""
    check_mapping(state, path, ("version", "words", "gauss"))
    if state["version"] != 3 or type(state["version"]) is not int:
        raise field_error(f"{path}.version", f"must be 3, got {_shown(state['version'])}")
    words = check_list(state["words"], f"{path}.words", MT_WORDS + 1)
    _check_words(words[:MT_WORDS], f"{path}.words")
    check_count(words[MT_WORDS], f"{path}.words[{MT_WORDS}]", 0, MT_WORDS)
    if state["gauss"] is not None:
        check_real(state["gauss"], f"{path}.gauss")


@contextlib.contextmanager
def library_errors(what: str) -> Iterator[None]:
    """Runs a call into a strategy's library: any exception it raises becomes one
    :class:`LibraryError` line, ``what`` (say, ``"cma cannot ask generation 3"``) and the
    exception (its type, message and the line it came from when it has no message), with
    the warnings the call raised (numpy's overflows, say) folded into it; those of a call
    that succeeds are warned again as they were. A ``ValueError`` of gacar's own (a
    :class:`LibraryError`, a NEAT config error) passes as it is; running out of memory
    too."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        except MemoryError:
            raise
        except Exception as exc:
            if type(exc).__module__.startswith("gacar"):
                raise
            raise LibraryError(f"{what}: {_described(exc)}{_folded(caught)}") from None
    for warning in caught:
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)


def _described(exc: BaseException) -> str:
    message = " ".join(str(exc).split())
    if len(message) > 200:
        message = message[:200] + "..."
    if message:
        return f"{type(exc).__name__}: {message}"
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return type(exc).__name__
    last = frames[-1]
    return f"{type(exc).__name__} in {Path(last.filename).name} line {last.lineno} ({last.line})"


def _folded(caught: list[warnings.WarningMessage]) -> str:
    """The messages of ``caught`` as the end of one line: the first two distinct ones."""
    messages = list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
    if not messages:
        return ""
    more = f" and {len(messages) - 2} more" if len(messages) > 2 else ""
    return f" (after the warnings: {'; '.join(messages[:2])}{more})"
