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

import math
import re
import sys
from typing import Any

import cma
import numpy as np
from cma.utilities import utils as cma_utils

from gacar import _core
from gacar.checks import is_real
from gacar.config import MAX_GENES
from gacar.networks import DEFAULT_LAYERS
from gacar.strategies import (
    CMAES_SIGMA_RANGE,
    check_count,
    check_fitness,
    check_list,
    check_mapping,
    check_numpy_mt19937,
    check_real,
    field_error,
    library_errors,
)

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
#: Most genes CMA-ES searches over: its covariance holds their square (32 MB of float64
#: at the cap, 17 kB for the paper's 47) and each eigendecomposition costs their cube.
MAX_GENOME = 2_000
#: A saved step size must be positive with a square that is a normal float (from about
#: 1.5e-154 to 1.3e154): ``cma`` divides by it and by its square. The range a run starts
#: from is :data:`gacar.strategies.CMAES_SIGMA_RANGE`; a run's step size adapts past it.
SIGMA_STATE_RANGE = (math.sqrt(sys.float_info.min), math.sqrt(sys.float_info.max))
#: Attributes a fresh strategy lacks and a tell adds, by part, with what they hold:
#: ``vector`` a finite array of the genome's size, ``population`` one of the population's
#: size, ``ranks`` whole numbers below the population, ``vectors`` a list of vectors,
#: ``reals`` a list of finite numbers, ``real`` a finite number, ``positive`` a positive
#: one, ``count`` a whole number from 0. A saved state may lack them.
AFTER_TELL = {
    "": {
        "number_of_injections": "count",
        "evaluations_per_f_value": "count",
        "pop": "vectors",
        "mean_old": "vector",
        "_isotropic_mean_shift": "vector",
        "mean_old_old": "vector",
    },
    "adapt_sigma": {"_last_multiplier": "positive"},
    "fit": {"fvals": "reals"},
}
#: Attributes a fresh strategy holds as None and a tell fills, with what they hold then
#: (the kinds of :data:`AFTER_TELL`).
FILLED = {
    "best": {"x": "vector", "x_geno": "vector", "evals": "count", "evalsall": "count"},
    "fit": {
        "fit": "reals",
        "bndpen": "reals",
        "fit_plus_pen": "population",
        "idx": "ranks",
        "median": "real",
        "median0": "real",
    },
}
#: Attributes that count (iterations, evaluations, updates): whole numbers, from 0 (or
#: from the fresh value, -1 for "not yet"), whatever else a fresh strategy's whole
#: numbers become (some turn into floats as ``cma`` runs).
COUNTER = re.compile(r"count|iter|^number_of|^evals|^last_update$|^compared$")
#: Attributes fixed by the settings: the genome's size and the population's.
FIXED = {"": ("N", "N_pheno"), "sm": ("dimension", "_lam"), "adapt_sigma": ("_popsize",)}
#: Attributes that must be positive: step sizes and scales (the covariance is checked
#: positive definite on its own).
POSITIVE = {"": ("sigma", "sigma0", "D", "dC"), "sm": ("D",)}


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
        if size > MAX_GENOME:
            raise ValueError(
                f"CMA-ES searches genomes of at most {MAX_GENOME:,} genes (its covariance "
                f"holds their square), layers {tuple(layers)} have {size:,}"
            )
        start = np.zeros(size) if mean is None else np.asarray(mean, dtype=np.float64)
        if start.shape != (size,):
            raise ValueError(f"mean must have the genome size {size}, got shape {start.shape}")
        if not np.isfinite(start).all():
            raise ValueError("mean must be finite")
        if population < 2:
            raise ValueError(f"population must be at least 2, got {population}")
        low, high = CMAES_SIGMA_RANGE
        if not is_real(sigma) or not low <= sigma <= high:
            raise ValueError(
                f"cmaes_sigma (--cmaes-sigma), CMA-ES's initial step size, must be from "
                f"{low:g} to {high:g}, got {sigma!r}"
            )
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
        with library_errors("cma cannot start"):
            self._es = cma.CMAEvolutionStrategy(start, float(sigma), options)
        self._asked: list[np.ndarray] | None = None

    def ask(self) -> np.ndarray:
        """This generation's genomes, float32 ``(population, genome size)``; genomes past
        float32 (a step size grown too large) are a ``ValueError``."""
        if self._asked is None:
            what = f"cma cannot ask generation {self._es.countiter}"
            with library_errors(what):
                asked = self._es.ask()
                with np.errstate(over="ignore"):
                    genomes = np.asarray(asked, dtype=np.float32)
                if not np.isfinite(genomes).all():
                    raise ArithmeticError(
                        f"genomes past float32 (step size sigma {self._es.sigma:g}, largest "
                        f"scale {float(np.max(self._es.D)):g})"
                    )
            self._asked = asked
        return np.asarray(self._asked, dtype=np.float32)

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness of the asked genomes, in order (higher is better; ``cma`` minimises
        its negation)."""
        if self._asked is None:
            raise RuntimeError("tell comes after ask")
        values = check_fitness(fitness, len(self._asked))
        with library_errors(f"cma cannot take the fitness of generation {self._es.countiter}"):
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
        if not isinstance(state, dict) or state.get("strategy") != "cmaes":
            strategy = state.get("strategy") if isinstance(state, dict) else None
            raise ValueError(f"not a CMA-ES state: strategy {strategy!r}")
        settings = _check_settings(state)
        strategy = cls(
            tuple(settings["layers"]),
            settings["population"],
            settings["sigma"],
            settings["seed"],
            np.asarray(settings["mean"], dtype=np.float64),
        )
        parts = check_state(state, strategy._es)
        for name, attributes in parts.items():
            part = _part(strategy._es, name)
            for key, value in attributes.items():
                setattr(part, key, value)
        for key in SHARED:
            setattr(strategy._es, key, getattr(strategy._es.sm, key))
        # The wall-clock timer ``cma`` starts at its first ask (it steers nothing).
        strategy._es.timer = cma_utils.ElapsedWCTime()
        random_state = dict(state["random"])
        random_state["state"] = dict(random_state["state"])
        key = np.asarray(random_state["state"]["key"])
        random_state["state"]["key"] = key.astype(np.uint32)
        strategy._rng.bit_generator.state = random_state  # checked by check_state
        return strategy


def _check_settings(state: dict) -> dict:
    """The settings of a CMA-ES state, checked before a strategy is made of them."""
    names = ("layers", "population", "sigma", "seed", "mean")
    # The settings under their own names too: what a run's config gives back.
    check_mapping(state, "state", ("strategy", "settings", "random", "parts"), names)
    settings = check_mapping(state["settings"], "settings", names)
    layers = check_list(settings["layers"], "settings.layers")
    for i, width in enumerate(layers):
        check_count(width, f"settings.layers[{i}]", 1)
    size = _core.genome_size(layers)
    if size > MAX_GENOME:
        raise field_error("settings.layers", f"give {size:,} genes, past CMA-ES's {MAX_GENOME:,}")
    check_count(settings["population"], "settings.population", 2, MAX_GENES // size)
    low, high = CMAES_SIGMA_RANGE
    check_real(settings["sigma"], "settings.sigma", low, high)
    check_count(settings["seed"], "settings.seed", 0, 2**128 - 1)
    _check_array(settings["mean"], "settings.mean", (size,))
    return settings


def _check_array(value: Any, path: str, shape: tuple[int, ...], kinds: str = "biuf") -> np.ndarray:
    """``value`` as a numpy array of ``shape`` (a 0-d one may come back as one value) of
    finite numbers of the dtype kinds ``kinds``."""
    if type(value) in (list, tuple):
        try:
            value = np.asarray(value)
        except (ValueError, TypeError, OverflowError):
            raise field_error(path, "must be an array of numbers") from None
    if not isinstance(value, np.ndarray):
        raise field_error(path, f"must be an array, got {type(value).__name__}")
    if value.dtype.kind not in kinds:
        raise field_error(path, f"must be an array of numbers, got dtype {value.dtype}")
    if value.shape != shape and not (shape == () and value.shape == (1,)):
        raise field_error(path, f"must have shape {shape}, got {value.shape}")
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        raise field_error(path, "must be finite")
    return value


def _check_value(value: Any, fresh: Any, path: str, sizes: dict[str, int]) -> Any:
    """``value`` checked against ``fresh``, what a fresh strategy holds there: of its
    kind, with its shape, finite (non-finite only where ``fresh`` is the same), counters
    from 0; returned as ``from_state`` writes it back (arrays of ``fresh``'s dtype,
    tuples where ``fresh`` is one)."""
    if isinstance(fresh, np.ndarray):
        array = _check_array(value, path, fresh.shape, "biuf" if fresh.dtype.kind != "b" else "b")
        return array.astype(fresh.dtype).reshape(fresh.shape)
    if fresh is None:
        if value is not None:
            raise field_error(path, f"must be None, got {type(value).__name__}")
        return None
    if isinstance(fresh, bool | np.bool_):
        if type(value) is not bool:
            raise field_error(path, f"must be true or false, got {type(value).__name__}")
        return value
    if is_real(fresh):
        whole = isinstance(fresh, int | np.integer)
        if whole and COUNTER.search(path.rsplit(".", 1)[-1]):
            return check_count(value, path, min(0, int(fresh)), 2**63 - 1)
        if type(value) is int:
            return check_count(value, path, min(0, int(fresh)) if whole else -(2**63), 2**63 - 1)
        if type(value) is not float:
            raise field_error(path, f"must be a number, got {type(value).__name__}")
        if not math.isfinite(value):
            same = math.isnan(value) if math.isnan(fresh) else value == fresh
            if not same:
                raise field_error(path, f"must be finite, got {value!r}")
        return value
    if isinstance(fresh, str):
        if value != fresh:
            raise field_error(path, f"must be {fresh!r}")
        return value
    if isinstance(fresh, dict):
        check_mapping(value, path, tuple(fresh))
        return {k: _check_value(value[k], fresh[k], f"{path}.{k}", sizes) for k in fresh}
    if isinstance(fresh, list | tuple):
        items = [
            _check_item(v, f"{path}[{i}]", sizes) for i, v in enumerate(check_list(value, path))
        ]
        return tuple(items) if isinstance(fresh, tuple) else items
    raise field_error(path, f"holds a {type(fresh).__name__} this gacar does not restore")


def _check_item(value: Any, path: str, sizes: dict[str, int]) -> Any:
    """An item of a saved list: true or false, a whole number from 0, a finite number or
    a finite vector of the genome's size."""
    if type(value) is bool:
        return value
    if type(value) is int:
        return check_count(value, path)
    if type(value) is float:
        return check_real(value, path)
    return _check_array(value, path, (sizes["vector"],), "iuf").astype(np.float64)


def _check_kind(value: Any, kind: str, path: str, sizes: dict[str, int]) -> Any:
    """``value`` as the ``kind`` of :data:`AFTER_TELL`."""
    if kind in ("vector", "population"):
        return _check_array(value, path, (sizes[kind],), "iuf").astype(np.float64)
    if kind == "ranks":
        ranks = _check_array(value, path, (sizes["population"],), "iu")
        if ranks.size and (int(ranks.min()) < 0 or int(ranks.max()) >= sizes["population"]):
            raise field_error(path, f"must be ranks below {sizes['population']}")
        return ranks.astype(np.int64)
    if kind == "count":
        return check_count(value, path)
    if kind == "real":
        return check_real(value, path)
    if kind == "positive":
        return check_real(value, path, 0.0, above=True)
    items = check_list(value, path)
    if kind == "reals":
        return [check_real(v, f"{path}[{i}]") for i, v in enumerate(items)]
    return [_check_kind(v, "vector", f"{path}[{i}]", sizes) for i, v in enumerate(items)]


def check_state(state: dict, es: cma.CMAEvolutionStrategy) -> dict[str, dict[str, Any]]:
    """Every field of CMA-ES ``state`` checked, in one pass, against ``es``, a fresh
    strategy of its settings (a ``ValueError`` naming the first bad one's path): the
    random generator's state, then each part's attributes (:func:`_check_value`,
    :data:`AFTER_TELL`, :data:`FIXED`, :data:`POSITIVE`), the covariance symmetric and
    positive definite, and the solutions waiting to be injected no more than a
    population. Gives the parts' attributes as ``from_state`` writes them back."""
    check_numpy_mt19937(state["random"], "random")
    parts = check_mapping(state["parts"], "parts", PARTS)
    sizes = {"vector": es.N, "population": es.sp.popsize}
    checked: dict[str, dict[str, Any]] = {}
    for name in PARTS:
        path = f"parts.{name}" if name else "parts.es"
        fresh = {
            k: v
            for k, v in vars(_part(es, name)).items()
            if _is_plain(v) and not (name == "" and k in (*UNSAVED, *SHARED))
        }
        later, filled = AFTER_TELL.get(name, {}), FILLED.get(name, {})
        # An attribute left out (one that held more than plain data when it was saved)
        # keeps the fresh strategy's value.
        saved = check_mapping(parts[name], path, (), (*fresh, *later))
        values = {}
        for key, value in saved.items():
            where = f"{path}.{key}"
            if key in later or (key in filled and value is not None):
                values[key] = _check_kind(value, later.get(key) or filled[key], where, sizes)
            else:
                values[key] = _check_value(value, fresh[key], where, sizes)
        for key in FIXED.get(name, ()):
            if key in values and values[key] != fresh[key]:
                raise field_error(f"{path}.{key}", f"must be {fresh[key]!r}, got {values[key]!r}")
        for key in POSITIVE.get(name, ()):
            if key in values and not np.all(np.asarray(values[key]) > 0):
                raise field_error(f"{path}.{key}", "must be positive")
        checked[name] = values
    es_part = {**vars(es), **checked[""]}
    low, high = SIGMA_STATE_RANGE
    check_real(es_part["sigma"], "parts.es.sigma", low, high)
    _check_covariance(checked["sm"].get("C", es.sm.C), "parts.sm.C")
    waiting = len(es_part["pop_injection_solutions"]) + len(es_part["pop_injection_directions"])
    if waiting > sizes["population"]:  # cma would ask them all
        raise field_error(
            "parts.es.pop_injection_solutions",
            f"injects {waiting} solutions into a population of {sizes['population']}",
        )
    return checked


def _check_covariance(covariance: np.ndarray, path: str) -> None:
    """A covariance matrix ``cma`` can decompose: finite (checked already), symmetric and
    positive definite."""
    scale = float(np.abs(covariance).max(initial=0.0))
    if not np.allclose(covariance, covariance.T, rtol=0.0, atol=1e-12 * scale):
        raise field_error(path, "must be symmetric")
    try:
        np.linalg.cholesky(covariance)
    except np.linalg.LinAlgError:
        raise field_error(path, "must be positive definite") from None
