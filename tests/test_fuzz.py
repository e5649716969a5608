"""A short, seeded run of the fuzzing harness of issue 24 (``benches/fuzz.py``, targets in
``tests/fuzz_targets.py``) over every reader: no crash, no traceback, no hang and no
silent acceptance of a changed value. A reader that fails today is marked xfail with
its finding (strict: the mark must go when the reader is fixed)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import fuzz_targets as ft
import pytest

#: Trains runs to fuzz, starts gacar in subprocesses: left out of pytest -m "not slow".
pytestmark = pytest.mark.slow

#: Inputs in all, split over the readers' value and byte mutations (in worker
#: processes, so that a crash or a memory bomb is counted, not fatal).
INPUTS = 1500
SEED = 24

#: The findings the harness makes today, by reader (inputs in /tmp/fuzz_findings).
KNOWN: dict[str, str] = {}


def _bench() -> object:
    path = Path(__file__).resolve().parent.parent / "benches" / "fuzz.py"
    spec = importlib.util.spec_from_file_location("gacar_bench_fuzz", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tallies() -> dict[str, ft.Tally]:
    bench = _bench()
    found, _, _ = bench.fuzz_all(INPUTS, SEED, 2, 150, list(ft.READERS))  # type: ignore[attr-defined]
    return found


@pytest.mark.parametrize(
    "reader",
    [
        pytest.param(r, marks=pytest.mark.xfail(strict=True, reason=KNOWN[r])) if r in KNOWN else r
        for r in ft.READERS
    ],
)
def test_fuzzed_reader_refuses_or_gives_back_exactly(tallies, reader):
    mine = {name: t for name, t in tallies.items() if name.split("/")[0] == reader}
    executed = sum(sum(t.counts.values()) for t in mine.values())
    assert executed >= INPUTS // len(ft.READERS) - 2, executed
    failures = {
        key: line
        for t in mine.values()
        for key, (_, line) in t.findings.items()
        if key.split(":")[0] in ft.FAILURES
    }
    assert not failures, "\n".join(f"{k}: {v}" for k, v in failures.items())
    for name, t in mine.items():
        # Both kinds of mutation reach the reader's checks and its acceptances.
        assert t.counts["refused"] > 0 and t.counts["accepted"] > 0, (name, t.counts)


def test_the_judges_tell_a_change_from_the_same_value():
    assert ft.same_value(3, 3.0) and ft.same_value(None, float("nan"))
    assert not ft.same_value(1, True) and not ft.same_value(0.1, 0.1 + 1e-17 + 1e-16)
    assert ft._pcg64_state(
        {"bit_generator": "PCG64", "state": {"state": "5", "inc": "7"}, "has_uint32": 0,
         "uinteger": 0}
    )  # fmt: skip
    assert not ft._pcg64_state(
        {"bit_generator": "PCG64", "state": {"state": "5", "inc": "8"}, "has_uint32": 0,
         "uinteger": 0}
    )  # fmt: skip


# --- the findings, one minimal reproduction each ------------------------------------------


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> ft.Corpus:
    return ft.make_corpus(tmp_path_factory.mktemp("corpus"))


def _outcome(corpus: ft.Corpus, target: str, case: ft.Case, tmp_path: Path) -> ft.Result:
    chosen = ft.targets(corpus)[target]
    return ft.execute(chosen, case, tmp_path / f"input{chosen.suffix}")


@pytest.mark.parametrize(("key", "value"), [("tile_size", 200.0), ("road_width", 11.0)])
def test_a_header_terrain_its_config_does_not_generate_is_refused(corpus, tmp_path, key, value):
    seed = ft.RunSeed.read("ga", corpus.runs["ga"])
    header = {**seed.header, "terrain": {**seed.header["terrain"], key: value}}
    edit = ft.Edit(("terrain", key), "set", seed.header["terrain"][key], value)
    result = _outcome(corpus, "run/values", ft.run_case(seed, 0, header, edit), tmp_path)
    assert result.outcome == "refused", result


@pytest.mark.parametrize("key", ["tile_size", "road_width", "tolerance"])
def test_a_huge_integer_in_a_road_file_is_refused(corpus, tmp_path, key):
    text = corpus.road.read_text()
    document = __import__("json").loads(text)
    document[key] = 10**400
    data = __import__("json").dumps(document).encode()
    result = _outcome(corpus, "road/bytes", ft.Case(data, key, str), tmp_path)
    assert result.outcome == "refused", result


@pytest.mark.parametrize("key", ["feed_forward", "bias_min_value", "initial_connection"])
def test_an_interpolation_in_a_neat_config_is_refused(corpus, tmp_path, key):
    text = re.sub(rf"(?m)^{key}\s*=.*$", f"{key} = %(x)s", corpus.neat.read_text())
    result = _outcome(corpus, "neat/bytes", ft.Case(text.encode(), key, str), tmp_path)
    assert result.outcome == "refused", result


_BOMB = """
import resource, sys, time
resource.setrlimit(resource.RLIMIT_DATA, (1 << 30, 1 << 30))
sys.path.insert(0, sys.argv[2])
import fuzz_targets as ft
from pathlib import Path
began = time.monotonic()
try:
    ft.read_neat(Path(sys.argv[1]))
except ValueError as exc:
    print(time.monotonic() - began, "MemoryError" in str(exc))
"""


def test_a_huge_input_count_in_a_neat_config_is_refused_at_once(corpus, tmp_path):
    text = re.sub(r"(?m)^num_inputs\s*=.*$", "num_inputs = 4294967296", corpus.neat.read_text())
    path = tmp_path / "neat.ini"
    path.write_text(text)
    tests = str(Path(__file__).resolve().parent)
    try:
        done = subprocess.run(
            [sys.executable, "-c", _BOMB, str(path), tests],
            capture_output=True, text=True, timeout=20,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        pytest.fail("over 20 s")
    seconds, memory = done.stdout.split()
    assert float(seconds) < 2 and memory == "False", done.stdout


@pytest.mark.parametrize("where", [(), ("stats",), ("tiles", 0)])
def test_an_unknown_key_in_a_header_terrain_is_refused(corpus, tmp_path, where):
    seed = ft.RunSeed.read("ga", corpus.runs["ga"])
    path = ("terrain", *where)
    node = ft._at(seed.header, path)
    header = ft._replaced(seed.header, path, {**node, "fuzz": 0})
    case = ft.run_case(seed, 0, header, ft.Edit(path, "add", "fuzz", 0))
    result = _outcome(corpus, "run/values", case, tmp_path)
    assert result.outcome == "refused", result


def test_a_header_terrain_search_distance_not_generated_is_refused(corpus, tmp_path):
    seed = ft.RunSeed.read("ga", corpus.runs["ga"])
    path = ("terrain", "stats", "distance")
    old = ft._at(seed.header, path)
    header = ft._replaced(seed.header, path, old + 1.0)
    case = ft.run_case(seed, 0, header, ft.Edit(path, "set", old, old + 1.0))
    result = _outcome(corpus, "run/values", case, tmp_path)
    assert result.outcome == "refused", result


@pytest.mark.parametrize("path", [("generation",), ("terrain_seeds", 0)])
def test_a_boolean_for_a_record_number_is_refused(corpus, tmp_path, path):
    seed = ft.RunSeed.read("ga", corpus.runs["ga"])
    old = ft._at(seed.records[0], path)
    assert old in (0, 1)
    record = ft._replaced(seed.records[0], path, bool(old))
    case = ft.run_case(seed, 1, record, ft.Edit(path, "set", old, bool(old)))
    result = _outcome(corpus, "run/values", case, tmp_path)
    assert result.outcome == "refused", result
