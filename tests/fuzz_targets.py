"""The fuzzing harness of issue 24: every reader of a file a user may hand gacar, fed
hypothesis-drawn mutations of small valid files, each outcome judged.

Readers (:data:`READERS`): run files (``load_run``, then every generation's recorded
outputs, which load lazily), the JSON run form (``read_run_json`` and the checks
``json_to_msgpack`` makes, ``check_run``), network files (``load_network``: a layered
network with its digest, the same without one, a NEAT graph network, a network of 7
rays), NEAT configs (the text ``NEAT.read_config`` reads, given to
``TrainConfig(strategy="neat")``) and road files (``load_road``).

Mutations start from valid files made once (:func:`make_corpus`):

* **values**: a walk down the decoded document (MessagePack records, JSON, INI lines)
  to one value (a number, an array element, a string, a key), which is changed (a
  hypothesis number, a near value, a hostile one, a bit of an array element flipped) or
  deleted, retyped or joined by an unknown key; run files are framed again with valid
  CRCs (the codec's own ``pack`` and ``frame``), JSON run files with their digests kept
  or (as an attacker would) computed again;
* **bytes**: bit flips, overwritten, inserted and deleted spans, cuts, and for run
  files splices of whole frames (dropped, repeated, swapped, taken from another run).

Every input ends in one outcome: ``refused`` (the reader's own error: a
:class:`gacar.GacarError`, or ValueError for a NEAT config text), ``accepted`` (a
harmless acceptance, by category), ``traceback`` (any other exception), ``hang`` (over
:data:`TIME_LIMIT`), ``crash`` (the process died; counted by the benchmark's workers)
or ``silent`` (an acceptance of a changed value that must be refused, or a reader giving
back anything but what the file holds).

What must be refused, per field (everything else a reader may accept, and must then
give back exactly as the file holds it; the harmless categories are named
``accepted: ...``):

* run files and the JSON run form with its digests computed again: any change of a
  value the trainer derives from the others: the header's format and version, every
  config setting the records follow from (mode, fitness, layers, population, terrain
  settings, terrains, panel, lifetime settings, recorded outputs, strategy) and the
  header terrain (only its search's wall time is free); in a record its generation
  number, terrain seeds, fitness (from the measurements), lifetime state (from the
  stats), output lengths, every stat but ``seconds`` (from the arrays; the mean and
  median within the loader's stated 1e-9 relative tolerance), the validation fitness and
  index (the car's own fitness, one of the fittest), validation shares and times out of
  their bounds, a measurement that breaks any bound or relation the simulation core
  keeps (:func:`implausible`, written from ``runs.schema``'s documentation), a GA
  genome that is not finite, a generator state that is not a PCG64 state, an output code
  below -127, any change of structure (a key deleted or added, an array's dtype or shape
  changed). Free: the run's length, GA seed, threads, ``created`` and version text, an
  evaluation's wall time, the generator state; accepted as "needs replay" (only
  ``gacar replay`` tells them): the networks, plausible measurements, the recorded
  outputs, validation results within bounds, breeding and search settings and state;
* the JSON run form as written (digests kept) and the network files with a digest:
  every change of a value the digest covers (all of a JSON run; a network's numbers,
  structure and rays; a network's ``meta`` is free);
* road files and a network without a digest hold no digest: any value in range is
  accepted, and must come back as written (a number as the nearest float, a weight as
  the nearest float32);
* NEAT configs: every key the text sets must read back as its value, an unknown or
  misspelt key must be refused;
* byte mutations: whatever a reader accepts must be the original's values (a run file
  cut short: its complete generations; a network's meta, which no digest covers, as the
  bytes now say; a road or a digest-less network as the bytes now say).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import re
import signal
import traceback
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from configparser import ConfigParser
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

from gacar._core import COMMAND_LEVELS, STEPS_PER_SECOND, steps_in
from gacar.config import TrainConfig
from gacar.errors import GacarError
from gacar.ga import GAConfig
from gacar.geometry import STRAIGHT_CHECKPOINTS, TURN_SCORES
from gacar.network_file import load_network, save_network
from gacar.networks import graph_document
from gacar.road_file import Road, load_road, save_road
from gacar.roads import MAX_TIME as VALIDATION_TIME
from gacar.roads import seed64, seeded_terrain
from gacar.rules import RuleSettings
from gacar.runs.codec import FRAME_BYTES, MAGIC, PackedCodes, frame, pack, scan
from gacar.runs.json_form import digest, msgpack_to_json, read_run_json
from gacar.runs.load import check_run, load_run
from gacar.sensors import PAPER_RAYS, RaySettings
from gacar.terrain import MAX_ROADS

#: Longest a reader may take over one input (s) before it counts as a hang.
TIME_LIMIT = 10.0
OUTCOMES = ("refused", "accepted", "crash", "traceback", "hang", "silent")
FAILURES = ("crash", "traceback", "hang", "silent")
#: Where reproductions of failures are written.
FINDINGS = Path("/tmp/fuzz_findings")

# --- the corpus ------------------------------------------------------------------------


@dataclass
class Corpus:
    """The valid files every mutation starts from, in ``folder``."""

    folder: Path

    @property
    def runs(self) -> dict[str, Path]:
        return {name: self.folder / f"{name}.msgpack" for name in ("ga", "neat", "cmaes")}

    @property
    def run_json(self) -> Path:
        return self.folder / "ga.json"

    @property
    def networks(self) -> dict[str, Path]:
        names = ("mlp", "mlp_bare", "graph", "rays")
        return {name: self.folder / f"{name}.json" for name in names}

    @property
    def road(self) -> Path:
        return self.folder / "road.json"

    @property
    def neat(self) -> Path:
        return self.folder / "neat.ini"


#: The rays of the corpus's CMA-ES run: 7 of 60 m, its networks 8-5-2.
CORPUS_RAYS = RaySettings((-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0), 60.0)


def make_corpus(folder: Path) -> Corpus:
    """Small valid files of every reader: three 3-generation runs of 12 cars (the GA
    recording its outputs, with validation, its cars sensing the paper's five rays, so
    that its header names none, as every header before the setting; NEAT, of a new
    run's nine; CMA-ES, its cars sensing :data:`CORPUS_RAYS`), the GA run's JSON form,
    its best network with and without its digest, the NEAT run's best graph network, the
    CMA-ES run's best network (a version-2 file of its rays), a road with every kind of
    rule, and the NEAT config of 12 genomes."""
    from small_runs import CMAES, NEAT, SMALL, neat_text, record

    folder.mkdir(parents=True, exist_ok=True)
    corpus = Corpus(folder)
    cmaes = replace(CMAES, rays=CORPUS_RAYS, layers=(8, 5, 2))
    five = replace(SMALL, record_outputs=True, rays=PAPER_RAYS, layers=(6, 5, 2))
    configs = {"ga": five, "neat": NEAT, "cmaes": cmaes}
    for name, config in configs.items():
        path = corpus.runs[name]
        if not path.exists():
            record(replace(config, generations=3), path)
    if not corpus.run_json.exists():
        msgpack_to_json(corpus.runs["ga"], corpus.run_json)
    ga, neat = load_run(corpus.runs["ga"]), load_run(corpus.runs["neat"])
    best = ga.generation("best")
    meta = {"run": "ga", "generation": best.stats.generation, "fitness": 13.5, "note": None}
    nets = corpus.networks
    if not nets["mlp"].exists():
        save_network(nets["mlp"], best.genomes[best.stats.best_car], ga.config.layers, meta)
        document = json.loads(nets["mlp"].read_text())
        del document["sha256"]
        nets["mlp_bare"].write_text(json.dumps(document, indent=1))
        graphs = neat.generation("best")
        one = graphs.genomes.select([graphs.stats.best_car])
        save_network(nets["graph"], one, (), {"run": "neat"}, neat.config.rays)
    if not nets["rays"].exists():
        run = load_run(corpus.runs["cmaes"])
        best = run.generation("best")
        genome = best.genomes[best.stats.best_car]
        save_network(nets["rays"], genome, run.config.layers, {"run": "cmaes"}, run.config.rays)
    if not corpus.road.exists():
        terrain = seeded_terrain(5, 12, 0.5, 100)
        every = RuleSettings(limit_signs=0.5, lights=0.3, stop_signs=0.3, crossings=0.6)
        save_road(corpus.road, Road(terrain, every.draw(terrain)))
    if not corpus.neat.exists():
        corpus.neat.write_text(neat_text(node_add_prob="0.6"))
    return corpus


# --- values ------------------------------------------------------------------------------

HOSTILE: list[Any] = [0, -1, 1, 2, 2**31, 2**32, 2**53 + 1, 2**63 - 1, 2**63, 2**64 - 1]
HOSTILE += [-(2**63), 1e308, -1e308, 5e-324, -0.0, 0.5, math.inf, -math.inf, math.nan]
HOSTILE += [None, True, False, "1", "", "nan", [1], {}]
#: Integers a JSON document may hold but MessagePack not.
HUGE = [2**64, -(2**63) - 1, 10**400, -(10**30)]


def _near(old: Any) -> list[Any]:
    """Values next to ``old``, of its type and of the other number type."""
    if isinstance(old, bool):
        return [not old, int(old), str(old).lower()]
    if isinstance(old, int):
        return [old + 1, old - 1, -old, old * 2, float(old), old + 0.5, str(old)]
    if isinstance(old, float):
        if not math.isfinite(old):
            return [0.0, 1.0, -old]
        near = [math.nextafter(old, math.inf), math.nextafter(old, -math.inf), old * (1 + 1e-12)]
        near += [old + 1, -old, old * 2, float(np.float32(old)), math.trunc(old), str(old)]
        return [*near, old + 1e-6 * (abs(old) + 1)]
    if isinstance(old, str):
        if old.isdigit():
            n = int(old)
            return [str(n + 1), str(max(n - 1, 0)), old + "0", "0" + old, str(2**128), n]
        return [old + "x", old.upper(), old[:-1], "ga", "neat", "tanh", "stop", "light", "inf"]
    if old is None:
        return [0, 0.0, math.nan, 1, "", False]
    return [None]


@functools.lru_cache(maxsize=4096)
def _ints(low: int, high: int) -> st.SearchStrategy[int]:
    """``st.integers(low, high)``, made once (a new strategy each draw costs more than
    the draw)."""
    return st.integers(low, high)


def _int(draw: Any, low: int, high: int) -> int:
    return draw(_ints(low, high))


def pick(draw: Any, options: list | tuple) -> Any:
    """One of ``options``."""
    return options[draw(_ints(0, len(options) - 1))]


_FLOATS = st.floats()
_INTS_64 = st.integers(min_value=-(2**63), max_value=2**64 - 1)
_INTS = st.integers()
_TEXT = st.text(max_size=4)
_BYTES = st.binary(min_size=1, max_size=16)


def new_value(draw: Any, old: Any, huge: bool) -> Any:
    """What a changed value becomes: a value near it, a hostile one, any number (at most
    64 bits unless ``huge``) or a short text."""
    how = _int(draw, 0, 5)
    if how <= 1:
        return pick(draw, _near(old))
    if how == 2:
        return pick(draw, HOSTILE + (HUGE if huge else []))
    if how == 3:
        return draw(_FLOATS)
    if how == 4:
        return draw(_INTS if huge else _INTS_64)
    return draw(_TEXT)


#: Kinds of value edit, the commonest first.
EDITS = ("set",) * 8 + ("flip", "delete", "add", "retype")
_DELETE = object()


@dataclass(frozen=True)
class Edit:
    """A value edit at ``path`` (keys and indices; ``("@", i)`` the flat element ``i`` of
    an array), ``kind`` one of :data:`EDITS`, ``old`` and ``new`` the value before and
    after (``new`` None for a deletion)."""

    path: tuple
    kind: str
    old: Any
    new: Any

    def text(self) -> str:
        where = "".join(f"[{p[1]}]" if isinstance(p, tuple) else f"[{p!r}]" for p in self.path)
        return f"{self.kind} {where or 'the document'}: {_short(self.old)} -> {_short(self.new)}"


def _short(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array {value.dtype} {value.shape}"
    if isinstance(value, PackedCodes):
        return f"packed codes {value.shape}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _children(node: Any) -> list:
    if isinstance(node, dict):
        return sorted(node, key=str)
    if isinstance(node, list):
        return list(range(len(node)))
    return []


def edit_value(draw: Any, root: Any, huge: bool = False, fixed: tuple = ()) -> tuple[Any, Edit]:
    """A document edited at one place: (the new document, the edit). The walk goes
    down from ``root`` (below ``fixed``) one key or index at a time, now and then
    stopping at a container (to delete, add or retype there)."""
    path, node = list(fixed), _at(root, fixed)
    while True:
        if isinstance(node, PackedCodes):
            node = node.inflate()
        if isinstance(node, np.ndarray):
            if node.size and _int(draw, 0, 7):
                path.append(("@", _int(draw, 0, node.size - 1)))
            break
        keys = _children(node)
        if not keys or (path and not _int(draw, 0, 11)):
            break
        key = keys[_int(draw, 0, len(keys) - 1)]
        path.append(key)
        node = node[key]
    kind = pick(draw, EDITS)
    target = path[-1] if path else None
    old = _at(root, tuple(path))
    if kind == "delete" and path and not isinstance(target, tuple):
        return _replaced(root, tuple(path), _DELETE), Edit(tuple(path), "delete", old, None)
    if kind == "add" and isinstance(old, dict | list):
        key = pick(draw, ["fuzz", "", "0"])
        value = pick(draw, [0, None, "x", 1.5])
        grown = {**old, key: value} if isinstance(old, dict) else [*old, value]
        return _replaced(root, tuple(path), grown), Edit(tuple(path), "add", key, value)
    if kind == "retype" and isinstance(old, np.ndarray | PackedCodes):
        array = old.inflate() if isinstance(old, PackedCodes) else old
        how = pick(draw, ["list", "dtype", "shape"])
        if how == "list":
            new: Any = array.tolist()
        elif how == "dtype":
            kinds = ["<f4", "<f8", "<i8", "<i4", "|i1", "|u1", "|b1"]
            other = pick(draw, [k for k in kinds if k != array.dtype.str])
            with np.errstate(all="ignore"):
                new = array.astype(other)
        else:
            new = pick(draw, [array.reshape(-1), array[:-1], np.append(array, 0)])
            if new.dtype != array.dtype:
                new = new.astype(array.dtype)
        return _replaced(root, tuple(path), new), Edit(tuple(path), "retype", old, new)
    if isinstance(target, tuple):  # an array element
        array = _at(root, tuple(path[:-1]))
        array = array.inflate() if isinstance(array, PackedCodes) else array
        flat = array.reshape(-1).copy()
        index = target[1]
        before = flat[index].item()
        if kind != "flip":
            value = new_value(draw, before, False)
            try:
                with warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("error")
                    cast = np.array(value, dtype=array.dtype)
                if cast.shape != ():
                    raise ValueError
                flat[index] = cast
            except (ValueError, TypeError, OverflowError, DeprecationWarning, RuntimeWarning):
                kind = "flip"
        if kind == "flip":
            raw = flat.view(np.uint8).reshape(flat.size, flat.itemsize)
            byte = _int(draw, 0, flat.itemsize - 1)
            raw[index, byte] ^= 1 << _int(draw, 0, 7)
        after = flat[index].item()
        new_array = flat.reshape(array.shape)
        edit = Edit(tuple(path), "flip" if kind == "flip" else "set", before, after)
        return _replaced(root, tuple(path[:-1]), new_array), edit
    if isinstance(old, np.ndarray | PackedCodes) or (isinstance(old, dict | list) and old):
        # A container set whole: to a hostile value.
        value = pick(draw, HOSTILE)
        return _replaced(root, tuple(path), value), Edit(tuple(path), "retype", old, value)
    value = new_value(draw, old, huge)
    return _replaced(root, tuple(path), value), Edit(tuple(path), "set", old, value)


def _at(root: Any, path: tuple) -> Any:
    node = root
    for key in path:
        if isinstance(node, PackedCodes):
            node = node.inflate()
        node = node.reshape(-1)[key[1]].item() if isinstance(key, tuple) else node[key]
    return node


def _replaced(root: Any, path: tuple, value: Any) -> Any:
    """``root`` with the node at ``path`` replaced by ``value`` (``_DELETE``: removed),
    copying only the containers on the way."""
    if not path:
        return value
    key, rest = path[0], path[1:]
    if isinstance(root, dict):
        new = dict(root)
        if rest:
            new[key] = _replaced(root[key], rest, value)
        elif value is _DELETE:
            del new[key]
        else:
            new[key] = value
        return new
    new_list = list(root)
    if rest:
        new_list[key] = _replaced(root[key], rest, value)
    elif value is _DELETE:
        del new_list[key]
    else:
        new_list[key] = value
    return new_list


def same_value(a: Any, b: Any) -> bool:
    """Whether two decoded values are the same value: numbers by value (NaN the same as
    NaN and as None, the JSON and run file form of a missing float), booleans only as
    booleans, containers item by item, arrays bit for bit."""
    if isinstance(a, PackedCodes):
        a = a.inflate()
    if isinstance(b, PackedCodes):
        b = b.inflate()
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    nan_a = a is None or (isinstance(a, float) and math.isnan(a))
    nan_b = b is None or (isinstance(b, float) and math.isnan(b))
    if nan_a or nan_b:
        return nan_a and nan_b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a == b
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _exactly(a: Any, b: Any) -> bool:
    """Strict equality (types and all, NaN equal to NaN), for what a reader gives back."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_exactly(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_exactly(x, y) for x, y in zip(a, b, strict=True))
    return a == b


# --- byte mutations ------------------------------------------------------------------------


def edit_bytes(draw: Any, data: bytes, spans: list[tuple[int, int]] | None = None) -> tuple:
    """``data`` damaged at one place: (new bytes, what was done). ``spans`` (the frames of
    a run file) bias positions toward frame headers."""
    size = len(data)

    def position() -> int:
        if spans and bool(_int(draw, 0, 1)):
            start, end = spans[_int(draw, 0, len(spans) - 1)]
            return min(size - 1, start + _int(draw, 0, min(FRAME_BYTES + 3, end - start)))
        return _int(draw, 0, max(size - 1, 0))

    kind = pick(draw, ["flip", "flip", "bits", "overwrite", "insert", "delete", "cut"])
    at = position()
    out = bytearray(data)
    if kind == "flip":
        out[at] ^= 1 << _int(draw, 0, 7)
        what = f"bit flip at byte {at}"
    elif kind == "bits":
        flips = _int(draw, 2, 8)
        for _ in range(flips):
            out[_int(draw, 0, size - 1)] ^= 1 << _int(draw, 0, 7)
        what = f"{flips} bit flips"
    elif kind == "overwrite":
        chunk = draw(_BYTES)
        out[at : at + len(chunk)] = chunk
        what = f"{len(chunk)} bytes overwritten at {at}"
    elif kind == "insert":
        chunk = draw(_BYTES) if _int(draw, 0, 3) else pick(draw, [b"0", b" ", b"\n", b"\x00"])
        out[at:at] = chunk
        what = f"{len(chunk)} bytes inserted at {at}"
    elif kind == "delete":
        n = _int(draw, 1, 16)
        del out[at : at + n]
        what = f"{n} bytes deleted at {at}"
    else:
        del out[at:]
        what = f"cut at byte {at}"
    return bytes(out), what


# --- outcomes ----------------------------------------------------------------------------


@dataclass
class Case:
    """One input: the file's bytes, what was done to them, and the judge of an accepted
    reading (the reader's result in, ``accepted: <category>`` or ``silent: <why>``
    out)."""

    data: bytes
    what: str
    judge: Callable[[Any], str]


class Hang(BaseException):
    """A reader ran past :data:`TIME_LIMIT`."""


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    if not hasattr(signal, "setitimer"):  # pragma: no cover
        yield
        return

    def alarm(*_: object) -> None:
        raise Hang

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Result:
    """An input's outcome (one of :data:`OUTCOMES`), its category and a one-line detail."""

    outcome: str
    category: str
    detail: str


def execute(target: Target, case: Case, path: Path) -> Result:
    """Writes the case to ``path``, reads it with the target's reader, judges it."""
    path.write_bytes(case.data)
    try:
        with _time_limit(TIME_LIMIT), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            value = target.read(path)
    except Hang:
        return Result("hang", "hang", f"over {TIME_LIMIT:g} s")
    except target.errors as exc:
        text = str(exc)
        if "\n" in text.strip():
            return Result("traceback", "refusal of many lines", text.replace("\n", " | ")[:300])
        return Result("refused", type(exc).__name__, text[:300])
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # every other exception is a failure
        frames = traceback.extract_tb(exc.__traceback__)
        at = next(
            (
                f"{Path(f.filename).name}:{f.lineno}"
                for f in reversed(frames)
                if "gacar" in f.filename
            ),
            "?",
        )
        return Result("traceback", f"{type(exc).__name__} at {at}", f"{exc!r}"[:300])
    try:
        verdict = case.judge(value)
    except Exception as exc:  # a reading the judge cannot even compare: flagged
        verdict = f"silent: the judge failed on what was given back ({type(exc).__name__})"
        return Result("silent", verdict.partition(": ")[2], f"{verdict}: {exc!r}"[:300])
    outcome, _, category = verdict.partition(": ")
    return Result("silent" if outcome == "silent" else "accepted", category, verdict)


@dataclass
class Target:
    """A reader, the errors it promises, and the cases it is fed."""

    name: str
    suffix: str
    read: Callable[[Path], Any]
    errors: tuple[type[BaseException], ...]
    cases: st.SearchStrategy[Case]


@dataclass
class Tally:
    """Counts of one target's outcomes, and the failures seen (one reproduction per
    kind of failure is enough: the rest are counted)."""

    counts: Counter = field(default_factory=Counter)
    categories: Counter = field(default_factory=Counter)
    findings: dict[str, tuple[bytes, str]] = field(default_factory=dict)

    def add(self, result: Result, case: Case) -> None:
        self.counts[result.outcome] += 1
        self.categories[f"{result.outcome}: {result.category}"] += 1
        if result.outcome in FAILURES:
            key = f"{result.outcome}: {result.category}"
            if result.outcome == "silent":
                key = f"silent: {_signature(case.what)}"
            self.findings.setdefault(key, (case.data, f"{case.what} => {result.detail}"))

    def merge(self, other: Tally) -> None:
        self.counts.update(other.counts)
        self.categories.update(other.categories)
        for key, value in other.findings.items():
            self.findings.setdefault(key, value)


def _signature(what: str) -> str:
    """A silent acceptance's kind: the edit and its field, numbers and values dropped."""
    head = ":".join(what.split(":")[:2])  # where, then the edit and its path
    head = re.sub(r"\[\d+\]", "[n]", head)
    return re.sub(r"\d+", "n", head)[:120]


def input_name(target: Target) -> str:
    """The name of the file in a scratch folder that holds the input being read."""
    return f"input-{target.name.replace('/', '-')}{target.suffix}"


def fuzz(target: Target, inputs: int, seed: int, scratch: Path, tally: Tally) -> None:
    """Feeds ``target`` ``inputs`` hypothesis-drawn cases (seeded, so a run is the same
    every time), each written to a file in ``scratch``, into ``tally``."""
    path = scratch / input_name(target)

    @settings(
        max_examples=inputs,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        derandomize=False,
        report_multiple_bugs=False,
    )
    @hypothesis_seed(seed)
    @given(target.cases)
    def run(case: Case) -> None:
        tally.add(execute(target, case, path), case)

    run()


def write_findings(name: str, tally: Tally, folder: Path = FINDINGS) -> list[Path]:
    """Each failure's input as a file in ``folder`` beside a one-line ``.txt``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for key, (data, line) in sorted(tally.findings.items()):
        tag = hashlib.sha256(data + key.encode()).hexdigest()[:10]
        path = folder / f"{name}-{key.split(':')[0]}-{tag}.input"
        path.write_bytes(data)
        path.with_suffix(".txt").write_text(f"{name}: {key}: {line}\n")
        written.append(path)
    return written


# --- run files ---------------------------------------------------------------------------


@dataclass
class RunSeed:
    """A valid run file, decoded: its header and records (compressed arrays packed), the
    MessagePack payload of each frame, and what its records are checked against."""

    name: str
    raw: bytes
    header: dict
    records: list[dict]
    payloads: list[bytes]
    config: TrainConfig
    fitness: Any
    terrain_scores: np.ndarray

    @classmethod
    def read(cls, name: str, path: Path) -> RunSeed:
        scanned = scan(path, inflate=False)
        run = load_run(path)
        scores = [
            (1.0,) * STRAIGHT_CHECKPOINTS if t.kind == "straight" else TURN_SCORES
            for t in run.terrain.tiles
        ]
        return cls(
            name,
            path.read_bytes(),
            scanned.header,
            scanned.records,
            [pack(scanned.header), *(pack(r) for r in scanned.records)],
            run.config,
            run.config.fitness_function(),
            np.concatenate(scores).astype(float),
        )

    def spans(self) -> list[tuple[int, int]]:
        spans, offset = [(0, len(MAGIC))], len(MAGIC)
        for payload in self.payloads:
            spans.append((offset, offset + FRAME_BYTES + len(payload)))
            offset += FRAME_BYTES + len(payload)
        return spans


def _file(payloads: list[bytes]) -> bytes:
    return MAGIC + b"".join(frame(p) for p in payloads)


def read_run(path: Path) -> Any:
    """``load_run``, then every generation's recorded outputs (they load lazily)."""
    run = load_run(path)
    for generation in run.generations:
        generation.output_codes  # noqa: B018 - read for the checks it makes
    return run


#: Settings of a header's config the records do not follow from (only a resumed run or
#: a replay meets them).
FREE_SETTINGS = {"generations": "run length", "seed": "GA seed", "threads": "threads"}
REPLAY_SETTINGS = {
    "ga": "breeding setting",
    "validation_candidates": "validation setting",
    "validation_terrains": "validation setting",
    "cmaes_sigma": "search setting",
    "neat_config": "search setting",
    "rays": "sensor setting",
}


def run_verdict(seed: RunSeed, index: int, edit: Edit, record: Any) -> str:
    """``accepted: <category>`` for a change a run file may hold (the record at
    ``index``, 0 the header, edited by ``edit`` into ``record``), else ``silent: ...``."""
    path = edit.path
    top = path[0] if path else None
    if edit.kind in ("set", "retype", "flip") and same_value(edit.old, edit.new):
        return "accepted: the same value written another way"
    if index and top == "strategy_state" and path[1:] != ("strategy",):
        return "accepted: needs replay (the search state, checked on resume)"
    if edit.kind in ("delete", "add", "retype"):
        return f"silent: a change of structure ({edit.kind}) was accepted"
    if index == 0:
        if top in ("created", "gacar_version") and isinstance(edit.new, str):
            return "accepted: header text"
        if top == "config" and len(path) > 1:
            if path[1] in FREE_SETTINGS:
                return f"accepted: free setting ({FREE_SETTINGS[path[1]]})"
            if path[1] in REPLAY_SETTINGS and path[-1] != "population":
                return f"accepted: needs replay ({REPLAY_SETTINGS[path[1]]})"
        if path[:3] == ("terrain", "stats", "seconds"):
            return "accepted: free (the terrain search's wall time)"
        return "silent: a header value the records follow from was accepted"
    if top in ("stats", "fitness", "measurements", "output_lengths"):
        wrong = implausible(seed, record)
        if wrong:
            return f"silent: {wrong}"
        if top == "stats" and path[1] in ("mean_fitness", "median_fitness"):
            return "accepted: within the stated 1e-9 tolerance"
        if top == "stats" and path[1] == "seconds":
            return "accepted: free (an evaluation's wall time)"
        if top == "stats" and path[1] == "validation":
            return "accepted: needs replay (a validation result)"
        if top == "measurements":
            return "accepted: needs replay (a plausible measurement)"
        return f"silent: a derived value ({'.'.join(map(str, path[:2]))}) was accepted"
    if top == "rng_state":
        if _pcg64_state(record["rng_state"]):
            return "accepted: free (a generator state)"
        return "silent: a state that is not a PCG64 state was accepted"
    if top == "genomes":
        genomes = record["genomes"]
        if isinstance(genomes, np.ndarray) and not np.isfinite(genomes).all():
            return "silent: a genome that is not finite was accepted"
        return "accepted: needs replay (the networks)"
    if top == "strategy_state":
        return "silent: another strategy's state was accepted"
    if top == "output_codes":
        codes = record["output_codes"]
        codes = codes.inflate() if isinstance(codes, PackedCodes) else codes
        if codes.size and int(codes.min()) < -COMMAND_LEVELS:
            return "silent: an output code below -127 was accepted"
        return "accepted: needs replay (the recorded outputs)"
    return f"silent: {top} changed and was accepted"


def _with_defaults(config: dict) -> dict:
    """A header's config as ``TrainConfig.to_dict`` writes it: settings left at their
    defaults are not written."""
    later = {"strategy": "ga", "cmaes_sigma": 0.5, "neat_config": None, "imitate": None,
             "rays": PAPER_RAYS.to_dict()}  # fmt: skip
    return {k: v for k, v in config.items() if not (k in later and same_value(v, later[k]))}


def _pcg64_state(state: Any) -> bool:
    """Whether ``state`` is a PCG64 state as ``portable_state`` writes one."""

    def u128(text: Any) -> bool:
        return (
            isinstance(text, str)
            and text.isascii()
            and text.isdigit()
            and (text == "0" or text[0] != "0")
            and int(text) < 2**128
        )

    inner = state.get("state") if isinstance(state, dict) else None
    return (
        isinstance(state, dict)
        and set(state) == {"bit_generator", "state", "has_uint32", "uinteger"}
        and state["bit_generator"] == "PCG64"
        and isinstance(inner, dict)
        and set(inner) == {"state", "inc"}
        and all(u128(v) for v in inner.values())
        and int(inner["inc"]) % 2 == 1
        and type(state["has_uint32"]) is int
        and state["has_uint32"] in (0, 1)
        and type(state["uinteger"]) is int
        and 0 <= state["uinteger"] < 2**32
    )


#: Checkpoints of a straight tile and of a turn, and the least and most one scores.
_PER_TILE = sorted((STRAIGHT_CHECKPOINTS, len(TURN_SCORES)))
_SCORES = (min(1.0, *TURN_SCORES), max(1.0, *TURN_SCORES))


def implausible(seed: RunSeed, record: dict) -> str | None:
    """Why a generation record could not have been written by the trainer (its
    measurements, fitness and stats against each other, as ``runs.schema`` documents
    them), or None; anything of the wrong type is implausible too."""
    try:
        return _implausible(seed, record)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as exc:
        return f"a value of the wrong kind was accepted ({exc!r})"[:200]


def _implausible(seed: RunSeed, record: dict) -> str | None:
    config = seed.config
    m = {name: np.asarray(value) for name, value in record["measurements"].items()}
    stats = record["stats"]
    lifetime = stats["lifetime"]
    if not (type(lifetime) in (int, float) and 0 < lifetime < math.inf):
        return "a bad lifetime was accepted"
    limit = steps_in(float(lifetime))
    alive, finish = m["alive_time"], m["finish_time"]
    crashed, completed = m["crashed"], m["completed"]
    passed, score = m["checkpoints_passed"], m["checkpoint_score"]
    distance, displacement = m["distance"], m["displacement"]
    with np.errstate(all="ignore"):
        steps = np.rint(np.where(np.isfinite(alive), alive, -1) * STEPS_PER_SECOND)
        finished = ~np.isnan(finish)
        one_road = config.terrains == 1 and config.new_terrains_every == 0
        tiles = MAX_ROADS if one_road else config.terrain.roads
        most = np.full(passed.shape, _PER_TILE[1] * tiles)
        least = np.full(passed.shape, _PER_TILE[0] * (1 if one_road else tiles))
        exact = np.zeros(passed.shape, bool)
        base = seed64(config.terrain.seed)
        exact[:] = np.array([s == base for s in record["terrain_seeds"]])[:, None]
        n = len(seed.terrain_scores)
        most[exact] = least[exact] = n
        sums = np.concatenate([[0.0], np.cumsum(seed.terrain_scores)])
        expected = sums[np.clip(passed, 0, n)]
        rules = {
            "alive_time not a whole number of steps in the lifetime": ~np.isfinite(alive)
            | (steps / STEPS_PER_SECOND != alive)
            | (steps < 1)
            | (steps > limit),
            "a car that neither crashed nor finished stopped early": ~crashed
            & ~finished
            & (steps != limit),
            "finish_time not the alive_time": finished & (finish != alive),
            "a crashed car finished": finished & crashed,
            "a finish without completing the road": finished & ~completed & (not config.mid_finish),
            "completed without finishing": completed & ~finished,
            "checkpoints_passed out of range": (passed < 0) | (passed > most),
            "completed with too few checkpoints": completed & (passed < least),
            "completed is not passing every checkpoint": exact & (completed != (passed == most)),
            "checkpoint_score not whole scores of the checkpoints": ~np.isfinite(score)
            | (score != np.rint(score))
            | (score < _SCORES[0] * passed)
            | (score > _SCORES[1] * passed),
            "checkpoint_score not the road's scores": exact & (score != expected),
            "distance not a length": ~np.isfinite(distance) | ~(distance >= 0),
            "displacement beyond the distance": ~np.isfinite(displacement)
            | ~(displacement >= 0)
            | (displacement > distance * (1 + 1e-5)),
            "average_speed not distance / alive_time": m["average_speed"]
            != np.where(alive > 0, distance / np.where(alive > 0, alive, 1.0), 0.0),
        }
    for reason, wrong in rules.items():
        if wrong.any():
            return f"a measurement was accepted with {reason}"
    lengths = record.get("output_lengths")
    if stats["agent_steps"] != steps.sum() or (
        lengths is not None and not np.array_equal(lengths, steps)
    ):
        return "agent steps or output lengths not the alive times' steps were accepted"
    fitness = np.asarray(record["fitness"])
    computed = seed.fitness.on_panels({k: v[None] for k, v in m.items()}, config.panel_fitness)[0]
    if computed.tobytes() != fitness.tobytes():
        return "a fitness its measurements do not give was accepted"
    population = len(fitness)
    ranked = np.sort(fitness)
    median = (ranked[(population - 1) // 2] + ranked[population // 2]) / 2
    ends = float(max(abs(ranked[0]), abs(ranked[-1])))
    tolerance = 1e-9 * (1.0 + ends)
    min_finish = stats["min_finish_time"]
    times = finish[finished]
    derived = {
        "best_index": int(np.argmax(fitness)),
        "max_fitness": float(fitness.max()),
        "completed": int(completed.sum()),
        "crashed": int(crashed.sum()),
        "finished": int(finished.sum()),
        "max_checkpoints": int(passed.max()),
    }
    for name, value in derived.items():
        if isinstance(stats[name], bool) or stats[name] != value:
            return f"stats {name} not from the arrays was accepted"
    if (min_finish is None or math.isnan(min_finish)) != (times.size == 0) or (
        times.size and min_finish != times.min()
    ):
        return "stats min_finish_time not from the arrays was accepted"
    for name, value in (("mean_fitness", fitness.sum() / population), ("median_fitness", median)):
        if isinstance(stats[name], bool) or not abs(stats[name] - value) <= tolerance:
            return f"stats {name} beyond the tolerance was accepted"
    validation = stats["validation"]
    if validation is not None:
        index, told = validation["index"], validation["fitness"]
        ahead = np.count_nonzero(fitness > fitness[index]) + np.count_nonzero(
            fitness[:index] == fitness[index]
        )
        if ahead >= config.validation_candidates or told != fitness[index]:
            return "a validation car that is not one of the fittest was accepted"
        done = validation["completed"] * config.validation_terrains
        ok = (
            0 <= validation["completed"] <= 1
            and 0 <= validation["progress"] <= 1
            and abs(done - round(done)) <= 1e-9
            and (validation["finish_time"] is None) == (round(done) == 0)
            and (
                validation["finish_time"] is None
                or 0 < validation["finish_time"] <= VALIDATION_TIME
            )
        )
        if not ok:
            return "a validation score out of its bounds was accepted"
    return None


def _exact_run(run: Any, payloads: list[bytes]) -> bool:
    """Whether a loaded run gives back exactly the records of ``payloads``."""
    got = [pack(run.header), *(pack(r) for r in run.records)]
    return got == payloads[: len(got)]


@st.composite
def run_value_cases(draw: Any, seeds: list[RunSeed]) -> Case:
    seed = seeds[_int(draw, 0, len(seeds) - 1)]
    index = _int(draw, 0, len(seed.records))
    original = seed.header if index == 0 else seed.records[index - 1]
    top = _children(original)
    fixed = (top[_int(draw, 0, len(top) - 1)],)  # every field as likely
    record, edit = edit_value(draw, original, fixed=fixed)
    try:
        payload = pack(record)
    except (ValueError, TypeError, OverflowError):
        record = _replaced(original, edit.path, 2**64 - 1)
        edit = replace(edit, new=2**64 - 1)
        payload = pack(record)
    return run_case(seed, index, record, edit, payload)


def config_verdict(seed: RunSeed, index: int, edit: Edit, record: Any, config: Any) -> str:
    """:func:`run_verdict`, after the config read from an edited header (``index`` 0) is
    checked to be the one it holds: a setting left out takes its default, harmless where
    that was its value."""
    if index == 0 and not _float_same(config.to_dict(), _with_defaults(record["config"])):
        if (
            edit.kind == "delete"
            and edit.path[0] == "config"
            and _float_same(config.to_dict(), _with_defaults(seed.header["config"]))
        ):
            return "accepted: a setting left out, its default its value"
        return "silent: the run's config is not the one its header holds"
    return run_verdict(seed, index, edit, record)


def run_case(
    seed: RunSeed, index: int, record: Any, edit: Edit, payload: bytes | None = None
) -> Case:
    """The run file ``seed`` with record ``index`` (0 the header) replaced by ``record``
    (``edit`` made it), framed with valid CRCs, and its judge."""
    payload = pack(record) if payload is None else payload
    payloads = list(seed.payloads)
    payloads[index] = payload
    what = f"{seed.name} run file, {'the header' if index == 0 else f'generation {index - 1}'}: "

    def judge(run: Any) -> str:
        if not _exact_run(run, payloads) or len(run.records) != len(seed.records):
            return "silent: the loaded run is not the file's records"
        return config_verdict(seed, index, edit, record, run.config)

    return Case(_file(payloads), what + edit.text(), judge)


@st.composite
def run_byte_cases(draw: Any, seeds: list[RunSeed]) -> Case:
    seed = seeds[_int(draw, 0, len(seeds) - 1)]
    if _int(draw, 0, 3) == 0:  # whole frames
        frames = list(seed.payloads)
        kind = pick(draw, ["drop", "repeat", "swap", "foreign", "append"])
        j = _int(draw, 0, len(frames) - 1)
        k = _int(draw, 0, len(frames) - 1)
        other = seeds[_int(draw, 0, len(seeds) - 1)]
        if kind == "drop":
            del frames[j]
        elif kind == "repeat":
            frames.insert(j, frames[j])
        elif kind == "swap":
            frames[j], frames[k] = frames[k], frames[j]
        elif kind == "foreign":
            frames[j] = other.payloads[min(j, len(other.payloads) - 1)]
        else:
            frames.append(other.payloads[-1])
        data, what = _file(frames), f"frames: {kind} {j} {k} ({other.name})"
    else:
        data, what = edit_bytes(draw, seed.raw, seed.spans())

    def judge(run: Any) -> str:
        if not _exact_run(run, seed.payloads):
            return "silent: a damaged file loaded records that are not the original's"
        if len(run.records) < len(seed.records):
            return "accepted: cut short, its complete generations kept"
        return "accepted: the original's records"

    return Case(data, f"{seed.name} run file: {what}", judge)


# --- the JSON run form -------------------------------------------------------------------


@dataclass
class JsonRun:
    """What a JSON run file reads as: its header and records, and the config its header
    gives."""

    header: dict
    records: list
    config: TrainConfig


def read_json_run(path: Path) -> JsonRun:
    """``read_run_json``, then the checks ``json_to_msgpack`` makes (``check_run``)."""
    content = read_run_json(path)
    config, _, _ = check_run(content.header, content.records, str(path))
    return JsonRun(content.header, content.records, config)


@dataclass
class JsonForm:
    """A JSON run file as its writer lays it out (``write_run_json``), each record's text
    and digest kept, so that one record can be written again alone."""

    raw: bytes
    content: Any
    texts: list[str]
    digests: list[int]

    @classmethod
    def read(cls, path: Path) -> JsonForm:
        from gacar.runs.json_form import _dumps

        content = read_run_json(path)
        values = [content.header, *content.records]
        form = cls(path.read_bytes(), content, [_dumps(v) for v in values], [])
        form.digests = [digest(v) for v in values]
        assert form.text(0, content.header, True) == form.raw  # the writer's layout
        return form

    def text(self, index: int, record: Any, attacker: bool) -> bytes:
        """The file with record ``index`` (0 the header) replaced by ``record``, its
        digest computed again (``attacker``) or kept."""
        from gacar.runs.json_form import FORMAT, VERSION, _dumps

        texts, digests = list(self.texts), list(self.digests)
        texts[index] = _dumps(record)
        if attacker:
            digests[index] = digest(record)
        body = ",\n".join(texts[1:])
        return (
            f'{{"format":"{FORMAT}","version":{VERSION},"header":{texts[0]},"generations":['
            f'\n{body}\n],"crc32":{{"header":{digests[0]},"generations":{digests[1:]}}}}}\n'
        ).encode()


@st.composite
def json_value_cases(draw: Any, seed: RunSeed, form: JsonForm) -> Case:
    content, raw = form.content, form.raw
    index = _int(draw, 0, len(content.records))
    original = content.header if index == 0 else content.records[index - 1]
    top = _children(original)
    fixed = (top[_int(draw, 0, len(top) - 1)],)
    record, edit = edit_value(draw, original, fixed=fixed)
    header = record if index == 0 else content.header
    records = list(content.records)
    if index:
        records[index - 1] = record
    attacker = bool(_int(draw, 0, 1))  # digests computed again, or kept from the original
    try:
        text = form.text(index, record, attacker)
    except (ValueError, TypeError, OverflowError):
        # Not writable as JSON (such as an unsupported dtype): the value itself.
        attacker, text = False, raw
    where = "the header" if index == 0 else f"generation {index - 1}"
    what = f"JSON run, {where}, {'digests again' if attacker else 'digests kept'}: {edit.text()}"

    def judge(got: Any) -> str:
        values = _packed([got.header, *got.records])
        if values is not None and values == _packed([content.header, *content.records]):
            return "accepted: the original's values"
        if not attacker:
            return "silent: a value its digest covers changed and was accepted"
        if values is None or values != _packed([header, *records]):
            return "silent: the loaded run is not the file's records"
        return config_verdict(seed, index, edit, record, got.config)

    return Case(text, what, judge)


def _packed(values: list) -> list[bytes] | None:
    """Each value's MessagePack bytes, or None where one is not a run file's value."""
    try:
        return [pack(v) for v in values]
    except (ValueError, TypeError, OverflowError):
        return None


@st.composite
def json_byte_cases(draw: Any, content: Any, raw: bytes) -> Case:
    data, what = edit_bytes(draw, raw)
    want = _packed([content.header, *content.records])

    def judge(got: Any) -> str:
        if _packed([got.header, *got.records]) != want:
            return "silent: damaged bytes gave other values and were accepted"
        return "accepted: the original's values"

    return Case(data, f"JSON run: {what}", judge)


# --- network files -------------------------------------------------------------------------


def _expected_genome(document: dict) -> tuple[tuple[int, ...], np.ndarray] | None:
    """A layered network's layers and float32 genome as its document states them."""
    try:
        layers = tuple(document["layers"])
        parts = []
        for w, b in zip(document["weights"], document["biases"], strict=True):
            parts += [np.array(w, np.float64).reshape(-1), np.array(b, np.float64)]
        return layers, np.concatenate(parts).astype(np.float32)
    except (KeyError, TypeError, ValueError, OverflowError):
        return None


#: What a network file may hold (version 1 ignores other keys).
_NETWORK_KEYS = {"format", "version", "layers", "activation", "weights", "biases", "graph"}
_NETWORK_KEYS |= {"sha256", "meta", "rays"}


def _same_network(a: Any, b: Any) -> bool:
    if a.rays != b.rays:
        return False
    if a.activation == "graph" or b.activation == "graph":
        return a.activation == b.activation and graph_document(a.genome) == graph_document(b.genome)
    return (
        a.layers == b.layers
        and a.activation == b.activation
        and a.genome.dtype == b.genome.dtype
        and a.genome.tobytes() == b.genome.tobytes()
    )


def _network_judge(document: Any, original: dict, ours: Any) -> Callable[[Any], str]:
    """The judge of an accepted network file whose document is ``document``."""

    def judge(net: Any) -> str:
        if not isinstance(document, dict):
            return "silent: a file that is not a JSON object was accepted"
        if document.get("format") != original["format"] or not same_value(
            document.get("version"), original["version"]
        ):
            return "silent: another format or version was accepted"
        if not _exactly(net.meta, document.get("meta", {})):
            return "silent: meta not as the file holds it"
        try:
            rays = RaySettings.from_dict(document["rays"]) if "rays" in document else None
        except ValueError:
            return "silent: rays that are not rays were accepted"
        if net.rays != (rays or PAPER_RAYS):
            return "silent: rays not as the file holds them"
        if "sha256" in document:
            if document["sha256"] != original.get("sha256"):
                return "silent: a changed digest was accepted"
            if not _same_network(net, ours):
                return "silent: a network its digest does not cover was accepted"
            if not same_value(document.get("meta", {}), original.get("meta", {})):
                return "accepted: meta, which no digest covers"
            if set(document) - _NETWORK_KEYS:
                return "accepted: an unknown key (ignored, as version 1 allows)"
            return "accepted: the same network (numbers that round to the same float32)"
        if net.activation == "graph":
            if "graph" not in document:
                return "silent: a graph network from a file without a graph"
            if original.get("sha256") is not None and not _same_network(net, ours):
                return "accepted: a graph network without its digest"
            return "accepted: the graph network, digest removed"
        expected = _expected_genome(document)
        if expected is None or expected[0] != net.layers:
            return "silent: a network other than the file's layers was accepted"
        if expected[1].tobytes() != net.genome.tobytes():
            return "silent: weights not the nearest float32 of the file's"
        return "accepted: weights without a digest (any finite float32)"

    return judge


@st.composite
def network_value_cases(draw: Any, seeds: dict[str, tuple[dict, Any]]) -> Case:
    name = pick(draw, sorted(seeds))
    original, ours = seeds[name]
    top = _children(original)
    fixed = (top[_int(draw, 0, len(top) - 1)],)
    document, edit = edit_value(draw, original, huge=True, fixed=fixed)
    try:
        text = json.dumps(document, indent=pick(draw, [None, 1])).encode()
    except (ValueError, TypeError, OverflowError):
        text = json.dumps(original).encode()
        document = original
    return Case(text, f"{name} network: {edit.text()}", _network_judge(document, original, ours))


@st.composite
def network_byte_cases(draw: Any, seeds: dict[str, tuple[dict, Any]], raws: dict) -> Case:
    name = pick(draw, sorted(seeds))
    original, ours = seeds[name]
    data, what = edit_bytes(draw, raws[name])

    def judge(net: Any) -> str:
        try:
            document = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            return "silent: a file that is not JSON was accepted"
        return _network_judge(document, original, ours)(net)

    return Case(data, f"{name} network: {what}", judge)


# --- road files ----------------------------------------------------------------------------

_ROAD_DEFAULTS = {"tile_size": 60.0, "road_width": 12.0, "tolerance": 2.0}


def _road_expected(document: dict) -> dict:
    """A road document as ``Road.to_dict`` would give it back: defaults filled in, keys
    that stand for nothing dropped."""
    out = {**_ROAD_DEFAULTS, **document}
    tiles = []
    for tile in document["tiles"]:
        tile = dict(tile)
        for key in ("limit", "stop"):
            if tile.get(key, 0) is None:
                del tile[key]
        if tile.get("crossing", 1) == []:
            del tile["crossing"]
        if isinstance(tile.get("stop"), dict):
            tile["stop"] = {"offset": 0.0, **tile["stop"]}
        if "crossing" in tile:
            tile["crossing"] = [{"offset": 0.0, "from_right": False, **w} for w in tile["crossing"]]
        tiles.append(tile)
    out["tiles"] = tiles
    return out


def _float_same(a: Any, b: Any) -> bool:
    """``same_value``, a number given back as the nearest float64 being the same."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_float_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_float_same(x, y) for x, y in zip(a, b, strict=True))
    if (type(a) is int and type(b) is float and abs(a) < 2**1024 and float(a) == b) or (
        type(b) is int and type(a) is float and abs(b) < 2**1024 and float(b) == a
    ):
        return True
    return same_value(a, b)


def _road_judge(document: Any) -> Callable[[Any], str]:
    def judge(road: Any) -> str:
        try:
            expected = _road_expected(document)
        except (TypeError, KeyError, AttributeError):
            return "silent: a malformed road document was accepted"
        got = road.to_dict()
        if same_value(got, expected):
            return "accepted: a road in range, as written"
        if _float_same(got, expected):
            return "accepted: a road in range, an integer read as the nearest float"
        return "silent: the road read back is not the file's"

    return judge


@st.composite
def road_value_cases(draw: Any, original: dict) -> Case:
    top = _children(original)
    fixed = (top[_int(draw, 0, len(top) - 1)],)
    if fixed == ("tiles",) and _int(draw, 0, 3):
        tile = _int(draw, 0, len(original["tiles"]) - 1)
        keys = _children(original["tiles"][tile])
        fixed = ("tiles", tile, keys[_int(draw, 0, len(keys) - 1)])
    document, edit = edit_value(draw, original, huge=True, fixed=fixed)
    try:
        text = json.dumps(document).encode()
    except (ValueError, TypeError, OverflowError):
        document, text = original, json.dumps(original).encode()
    return Case(text, f"road: {edit.text()}", _road_judge(document))


@st.composite
def road_byte_cases(draw: Any, raw: bytes) -> Case:
    data, what = edit_bytes(draw, raw)

    def judge(road: Any) -> str:
        try:
            document = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            return "silent: a file that is not JSON was accepted"
        return _road_judge(document)(road)

    return Case(data, f"road: {what}", judge)


# --- NEAT configs --------------------------------------------------------------------------

_NEAT_PARTS = {
    "NEAT": lambda c: c,
    "DefaultGenome": lambda c: c.genome_config,
    "DefaultReproduction": lambda c: c.reproduction_config,
    "DefaultSpeciesSet": lambda c: c.species_set_config,
    "DefaultStagnation": lambda c: c.stagnation_config,
}


def read_neat(path: Path) -> Any:
    """A NEAT config file as a run takes it: its text read and checked
    (``NEAT.read_config``), then a NEAT run's config of 12 genomes made with it."""
    from gacar.strategies.neat import NEAT

    text = NEAT.read_config(path)
    TrainConfig(strategy="neat", neat_config=text, ga=GAConfig(population=12))
    return NEAT.config_of(text)


def _neat_value(kind: type, text: str) -> Any:
    """What neat-python makes of ``text`` for a parameter of type ``kind``."""
    if kind is bool:
        return ConfigParser.BOOLEAN_STATES.get(text.lower(), text)
    if kind is list:
        return text.split()
    return kind(text)


def _neat_judge(text: str) -> Callable[[Any], str]:
    def judge(config: Any) -> str:
        parser = ConfigParser()
        try:
            parser.read_string(text)
        except Exception:
            return "silent: a text ConfigParser refuses was accepted"
        for section in parser.sections():
            part = _NEAT_PARTS.get(section)
            if part is None:
                return f"silent: an unknown section [{section}] was accepted"
            holder = part(config)
            for key, value in parser.items(section):
                if not hasattr(holder, key):
                    return f"silent: an unknown key [{section}] {key} was accepted"
                stored = getattr(holder, key)
                try:
                    wanted = _neat_value(type(stored), value)
                except (TypeError, ValueError):
                    return f"silent: [{section}] {key} = {value!r} read as {stored!r}"
                if not same_value(wanted, stored):
                    return f"silent: [{section}] {key} = {value!r} read as {stored!r}"
        return "accepted: every key read as written"

    return judge


#: Words a NEAT value may become.
_WORDS = ["True", "False", "yes", "off", "1", "random", "sum", "max", "full_direct", "%(x)s"]


@st.composite
def neat_value_cases(draw: Any, text: str) -> Case:
    lines = text.splitlines()
    settable = [i for i, line in enumerate(lines) if "=" in line and not line.startswith("#")]
    i = settable[_int(draw, 0, len(settable) - 1)]
    key, _, old = lines[i].partition("=")
    key, old = key.strip(), old.strip()
    kind = pick(draw, ["set"] * 6 + ["delete", "repeat", "misspell", "section"])
    if kind == "set":
        parsed: Any = old
        with contextlib.suppress(ValueError):
            parsed = float(old) if "." in old or "e" in old.lower() else int(old)
        value = new_value(draw, parsed, True) if _int(draw, 0, 4) else pick(draw, _WORDS)
        new = value if isinstance(value, str) else repr(value)
        new = new.replace("\n", " ").replace("\r", " ")
        lines[i] = f"{key} = {new}"
    elif kind == "delete":
        del lines[i]
    elif kind == "repeat":
        lines.insert(i, lines[i])
    elif kind == "misspell":
        lines[i] = f"{key}{pick(draw, ['x', '_', 's'])} = {old}"
    else:
        sections = [j for j, line in enumerate(lines) if line.startswith("[")]
        j = sections[_int(draw, 0, len(sections) - 1)]
        lines[j] = pick(draw, ["[Fuzz]", lines[j].lower(), "", lines[j] + " x"])
    changed = "\n".join(lines) + "\n"
    return Case(
        changed.encode(),
        f"NEAT config: {kind} line {i + 1}: {lines[i] if i < len(lines) else ''}"[:200],
        _neat_judge(changed),
    )


@st.composite
def neat_byte_cases(draw: Any, raw: bytes) -> Case:
    data, what = edit_bytes(draw, raw)

    def judge(config: Any) -> str:
        text = data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
        return _neat_judge(text)(config)

    return Case(data, f"NEAT config: {what}", judge)


# --- the targets ---------------------------------------------------------------------------


def targets(corpus: Corpus) -> dict[str, Target]:
    """Every reader's target, value and byte mutations apart: ``<reader>/<how>``."""
    runs = [RunSeed.read(name, path) for name, path in corpus.runs.items()]
    ga = runs[0]
    form = JsonForm.read(corpus.run_json)
    raw_json, content = form.raw, form.content
    networks = {
        name: (json.loads(path.read_text()), load_network(path))
        for name, path in corpus.networks.items()
    }
    network_raws = {name: path.read_bytes() for name, path in corpus.networks.items()}
    road = json.loads(corpus.road.read_text())
    neat = corpus.neat.read_text()
    errors = (GacarError,)
    found = [
        ("run/values", ".msgpack", read_run, errors, run_value_cases(runs)),
        ("run/bytes", ".msgpack", read_run, errors, run_byte_cases(runs)),
        ("json/values", ".json", read_json_run, errors, json_value_cases(ga, form)),
        ("json/bytes", ".json", read_json_run, errors, json_byte_cases(content, raw_json)),
        ("network/values", ".json", load_network, errors, network_value_cases(networks)),
        ("network/bytes", ".json", load_network, errors,
         network_byte_cases(networks, network_raws)),
        ("road/values", ".json", load_road, errors, road_value_cases(road)),
        ("road/bytes", ".json", load_road, errors, road_byte_cases(corpus.road.read_bytes())),
        ("neat/values", ".ini", read_neat, (ValueError,), neat_value_cases(neat)),
        ("neat/bytes", ".ini", read_neat, (ValueError,), neat_byte_cases(neat.encode())),
    ]  # fmt: skip
    return {
        name: Target(name, suffix, read, errs, cases) for name, suffix, read, errs, cases in found
    }


#: The readers, each fuzzed with value and byte mutations.
READERS = ("run", "json", "network", "road", "neat")
