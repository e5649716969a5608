"""JSON run files (exact round trip, clear errors, fuzzing) and the format comparison."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from small_runs import RECORDED_GENERATIONS

from gacar.cli import main
from gacar.runs.codec import RunFileError, scan
from gacar.runs.formats import CHARTS, compare_formats, generation_counts
from gacar.runs.json_form import (
    VERSION,
    RunContent,
    json_to_msgpack,
    msgpack_to_json,
    read_run_json,
    write_run_json,
)
from gacar.runs.load import load_run

#: Reads and writes a trained run many times: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def small_json(small_run: Path, tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """Two generations without outputs as JSON: small enough to fuzz quickly."""
    run = scan(small_run / "run.msgpack")
    records = [{k: v for k, v in r.items() if not k.startswith("output")} for r in run.records]
    path = tmp_path_factory.mktemp("json") / "small.json"
    write_run_json(path, run.header, records[:2])
    return path.read_bytes()


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Where fuzzed files go (one at a time, overwritten by each example)."""
    return tmp_path_factory.mktemp("fuzz")


def _same(a: Any, b: Any) -> bool:
    """Deep equality with arrays compared by dtype, shape and bits (NaN equal to NaN)."""
    if isinstance(a, np.ndarray):
        return (
            isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    if isinstance(a, dict):
        return isinstance(b, dict) and list(a) == list(b) and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def test_json_reads_back_what_messagepack_holds(small_run, tmp_path):
    assert msgpack_to_json(small_run, tmp_path / "run.json") == RECORDED_GENERATIONS
    packed = scan(small_run / "run.msgpack")
    content = read_run_json(tmp_path / "run.json")
    assert _same(content.header, packed.header)
    assert _same(content.records, packed.records)
    assert content.records[0]["output_codes"].dtype == np.int8  # every output of every step
    assert np.isnan(content.records[0]["measurements"]["finish_time"]).any()


def test_arrays_are_nested_lists_of_numbers_in_strict_json(small_run, tmp_path):
    msgpack_to_json(small_run, tmp_path / "run.json", generations=1)

    def refuse(token: str) -> None:
        raise AssertionError(f"non-standard JSON token {token}")

    document = json.loads((tmp_path / "run.json").read_text(), parse_constant=refuse)
    genomes = document["generations"][0]["genomes"]["__array__"]
    # 12 cars of 10-5-2 networks (a new run's nine rays and the speed): 67 genes each.
    assert genomes["dtype"] == "<f4" and genomes["shape"] == [12, 67]
    assert len(genomes["data"]) == 12 and all(len(row) == 67 for row in genomes["data"])
    first = scan(small_run / "run.msgpack").records[0]["genomes"]
    # float32 written as the float64 of the same value.
    assert genomes["data"][0][0] == float(first[0, 0])


def test_converting_back_gives_the_same_messagepack_bytes(small_run, tmp_path):
    msgpack_to_json(small_run / "run.msgpack", tmp_path / "run.json")
    assert json_to_msgpack(tmp_path / "run.json", tmp_path / "run.msgpack") == RECORDED_GENERATIONS
    assert (tmp_path / "run.msgpack").read_bytes() == (small_run / "run.msgpack").read_bytes()
    assert len(load_run(tmp_path).generations) == RECORDED_GENERATIONS


def test_the_first_generations_only(small_run, tmp_path):
    assert msgpack_to_json(small_run, tmp_path / "run.json", generations=2) == 2
    assert [r["generation"] for r in read_run_json(tmp_path / "run.json").records] == [0, 1]
    with pytest.raises(ValueError, match="generations"):
        msgpack_to_json(small_run, tmp_path / "other.json", generations=-1)


def test_every_array_kind_round_trips_exactly(small_run, tmp_path):
    header = scan(small_run / "run.msgpack").header
    arrays = {
        "special": np.array([[np.nan, np.inf], [-np.inf, -0.0]], np.float32),
        "tiny": np.array([1e-45, 3.4028235e38, 0.1], np.float32),
        "wide": np.array([0.1, 1e-308, 2.0**-1074], np.float64),
        "ints": np.array([-(2**63), 2**63 - 1], np.int64),
        "small_ints": np.arange(6, dtype=np.int32).reshape(2, 3),
        "bytes": np.array([0, 255], np.uint8),
        "flags": np.array([True, False]),
        "empty": np.zeros((0, 2), np.float32),
        "scalar": np.array(2.5),
    }
    records = [{"generation": 0, "arrays": arrays, "big_endian": np.array([1.5], ">f8")}]
    write_run_json(tmp_path / "run.json", header, records)
    back = read_run_json(tmp_path / "run.json").records[0]
    assert _same(back["arrays"], arrays)
    assert back["big_endian"].dtype == np.dtype("<f8") and back["big_endian"][0] == 1.5


def test_unstorable_values_are_refused_on_writing(small_run, tmp_path):
    header = scan(small_run / "run.msgpack").header
    with pytest.raises(ValueError, match="dtype"):
        write_run_json(tmp_path / "a.json", header, [{"generation": 0, "x": np.array(["s"])}])
    with pytest.raises(TypeError, match="cannot store"):
        write_run_json(tmp_path / "b.json", header, [{"generation": 0, "x": object()}])


def _document(small_json: bytes) -> dict:
    return json.loads(small_json)


def _edit_array(small_json: bytes, **changes: Any) -> dict:
    document = _document(small_json)
    spec = document["generations"][0]["genomes"]["__array__"]
    spec.update(changes)
    return document


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda s: b"", "not a gacar JSON run file"),
        (lambda s: b"\xff\xfe garbage", "not a gacar JSON run file"),
        (lambda s: s[: len(s) // 2], "damaged"),
        (lambda s: b"[" * 100_000, "nested too deeply|damaged"),
        (lambda s: json.dumps({"format": "other"}).encode(), "not a gacar JSON run file"),
        (lambda s: json.dumps({**_document(s), "version": VERSION + 1}).encode(), "newer"),
        (lambda s: json.dumps({**_document(s), "version": VERSION - 1}).encode(), "0.2 or older"),
        (lambda s: json.dumps({**_document(s), "header": {"format": "x"}}).encode(), "not a gacar"),
        (lambda s: json.dumps({**_document(s), "generations": {}}).encode(), "must be a list"),
        (
            lambda s: json.dumps(
                {**_document(s), "generations": _document(s)["generations"][1:]}
            ).encode(),
            "is not generation 0",
        ),
        (lambda s: json.dumps(_edit_array(s, dtype="|O")).encode(), "unsupported dtype"),
        (lambda s: json.dumps(_edit_array(s, shape=[12, 48])).encode(), "declared as"),
        (lambda s: json.dumps(_edit_array(s, shape=[10**12, 10**12])).encode(), "declared as"),
        (lambda s: json.dumps(_edit_array(s, shape=[-1])).encode(), "bad shape"),
        (lambda s: json.dumps(_edit_array(s, data=[[1.0], [1.0, 2.0]])).encode(), "damaged"),
        (lambda s: json.dumps(_edit_array(s, data=["import os"])).encode(), "damaged"),
        (lambda s: json.dumps(_edit_array(s, extra=1)).encode(), "must be"),
        (lambda s: pickle.dumps({"format": "gacar-run-json"}), "not a gacar JSON run file"),
    ],
)
def test_bad_json_run_files_raise_run_file_error(small_json, tmp_path, damage, message):
    path = tmp_path / "bad.json"
    path.write_bytes(damage(small_json))
    with pytest.raises(RunFileError, match=message):
        read_run_json(path)


def test_a_missing_file_raises_run_file_error(tmp_path):
    with pytest.raises(RunFileError, match="no such"):
        read_run_json(tmp_path / "nothing.json")


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_truncated_or_flipped_files_give_run_file_error_or_a_run(small_json, fuzz_dir, data):
    raw = bytearray(small_json)
    if data.draw(st.booleans(), label="truncate"):
        raw = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    flips = data.draw(
        st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 255)), max_size=4)
        if raw
        else st.just([]),
        label="flips",
    )
    for position, value in flips:
        raw[position] = value
    path = fuzz_dir / "fuzzed.json"
    path.write_bytes(bytes(raw))
    try:
        content = read_run_json(path)
    except RunFileError:
        return
    assert isinstance(content, RunContent)
    assert [r["generation"] for r in content.records] == list(range(len(content.records)))


def test_generation_counts_step_up_to_the_whole_run():
    assert generation_counts(600, 100) == [100, 200, 300, 400, 500, 600]
    assert generation_counts(650, 100) == [100, 200, 300, 400, 500, 600, 650]
    assert generation_counts(30, 100) == [30]
    with pytest.raises(ValueError, match="step"):
        generation_counts(600, 0)
    with pytest.raises(RunFileError, match="no complete generation"):
        generation_counts(0, 100)


def test_compare_formats_measures_both_formats_at_each_count(small_run):
    assert RECORDED_GENERATIONS == 4
    measurements = compare_formats(small_run, step=3, repeats=2)
    assert [(m.generations, m.format) for m in measurements] == [
        (n, f) for n in (3, 4) for f in ("MessagePack", "JSON")
    ]
    assert all(
        m.write_seconds > 0 and m.read_seconds > 0 and 1 <= m.tries <= 2 for m in measurements
    )
    packed = [m.size_bytes for m in measurements if m.format == "MessagePack"]
    text = [m.size_bytes for m in measurements if m.format == "JSON"]
    assert packed == sorted(packed) and text == sorted(text)
    assert all(t > 2 * p for p, t in zip(packed, text, strict=True))
    # The whole run written again is the run file itself, byte for byte.
    assert packed[-1] == (small_run / "run.msgpack").stat().st_size


def test_gacar_formats_prints_the_table_and_draws_fig_8(small_run, tmp_path, capsys):
    assert main(["formats", str(small_run), "--steps", "2", "--repeats", "1",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "MessagePack" in out and "JSON" in out
    for name in CHARTS.values():
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert str(tmp_path / name) in out
    figures = json.loads((tmp_path / "formats.json").read_text())
    assert [(f["generations"], f["format"]) for f in figures] == [
        (2, "MessagePack"), (2, "JSON"), (4, "MessagePack"), (4, "JSON"),
    ]  # fmt: skip


@pytest.mark.parametrize("option", [["--steps", "0"], ["--repeats", "0"], ["--generations", "0"]])
def test_gacar_formats_bad_options_exit_2(option, small_run, capsys):
    assert main(["formats", str(small_run), *option]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gacar formats: error: ") and err.count("\n") == 1, err


def test_gacar_formats_bad_run_files_exit_2(tmp_path, capsys):
    (tmp_path / "run.msgpack").write_bytes(b"\x00garbage")
    for source in (tmp_path, tmp_path / "missing"):
        assert main(["formats", str(source)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("gacar formats: error: ") and err.count("\n") == 1, err
