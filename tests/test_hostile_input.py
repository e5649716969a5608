"""Hostile input: run files and arguments built to fool gacar.

Every class of attack is generated here: random bit flips over every region of a real
run file (signature, each frame header, the header record, each generation record, the
tail), truncations, out-of-range and oversized values in every numeric field of the
header and of a record (written with valid checksums, as an attacker would), zlib bombs,
huge integers as arguments, and concurrent writers. Each must end in one error line and
exit code 2 (or do the right thing), within 10 s and 300 MB, and never give back data
that differs from what was written without an error. Most cases run in-process through
the loader; a handful go through the CLI in a fresh subprocess, whose peak memory is
measured with ``os.wait4``.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack
import numpy as np
import pytest

from gacar.cli import main
from gacar.config import TrainConfig
from gacar.errors import GacarError
from gacar.roads import seed64
from gacar.runs.codec import (
    CODES_EXT,
    FRAME_BYTES,
    MAGIC,
    PackedCodes,
    RunExistsError,
    RunFileError,
    RunFileWarning,
    RunLockedError,
    RunWriter,
    frame,
    pack,
    scan,
)
from gacar.runs.json_form import msgpack_to_json, read_run_json
from gacar.runs.load import load_run
from gacar.runs.replay import replay_generation
from gacar.trainer import Trainer

#: Trains a run and starts gacar in subprocesses: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: What every hostile input may cost a command, at most.
MAX_SECONDS = 10.0
MAX_BYTES = 300 * 1024 * 1024
SMALL = ["--population", "12", "--roads", "5", "--candidates", "100", "--validation-terrains", "2"]


@pytest.fixture(scope="module")
def raw(small_run: Path) -> bytes:
    return (small_run / "run.msgpack").read_bytes()


@pytest.fixture(scope="module")
def original(small_run: Path) -> Any:
    return scan(small_run / "run.msgpack", inflate=False)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("hostile")


def _frames(raw: bytes) -> list[tuple[int, int]]:
    """(start, end) of every frame of a run file: its 12-byte header, then its payload."""
    spans, offset = [], len(MAGIC)
    while offset < len(raw):
        length = int.from_bytes(raw[offset : offset + 4], "little")
        spans.append((offset, offset + FRAME_BYTES + length))
        offset += FRAME_BYTES + length
    return spans


def _write(path: Path, header: dict, records: list[dict]) -> Path:
    """A run file of these records, with valid checksums (as an attacker writes one)."""
    path.unlink(missing_ok=True)
    with RunWriter(path, header) as writer:
        for record in records:
            writer.append(record)
    return path


def _load_or_error(path: Path) -> Any:
    """``load_run``, which must load or raise :class:`RunFileError`, nothing else."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RunFileWarning)
        try:
            return load_run(path)
        except RunFileError as exc:
            assert "\n" not in str(exc)
            return exc


def _same_generations(run: Any, original: Any) -> None:
    """Every generation ``run`` gives back is the one that was written."""
    assert len(run.records) <= len(original.records)
    for got, written in zip(run.records, original.records, strict=False):
        assert pack(got) == pack(written)


# --- bit flips, damage and truncation, in-process -------------------------------------


def test_every_single_bit_flip_in_every_region_is_an_error(raw, scratch):
    """Each bit of the signature and of every frame header, and random bits of every
    record's payload: all refused, none loads altered data."""
    rng = random.Random(14)
    spans = _frames(raw)
    positions = list(range(len(MAGIC)))
    for start, end in spans:
        positions += range(start, start + FRAME_BYTES)  # length, crc, check
        positions += rng.sample(range(start + FRAME_BYTES, end), 60)  # the payload
    bits = [(p, b) for p in positions[: len(MAGIC)] for b in range(8)]
    bits += [(p, b) for p in positions[len(MAGIC) :] for b in rng.sample(range(8), 3)]
    path = scratch / "flipped.msgpack"
    for position, bit in bits:
        damaged = bytearray(raw)
        damaged[position] ^= 1 << bit
        path.write_bytes(damaged)
        result = _load_or_error(path)
        assert isinstance(result, RunFileError), (position, bit)
    assert len(bits) > 1000


def test_a_flip_names_the_generation_it_damaged(raw, scratch):
    spans = _frames(raw)
    path = scratch / "named.msgpack"
    for index, (start, end) in enumerate(spans):
        damaged = bytearray(raw)
        damaged[(start + FRAME_BYTES + end) // 2] ^= 0x10
        path.write_bytes(damaged)
        what = "the header" if index == 0 else f"generation {index - 1}"
        with pytest.raises(RunFileError, match=f"{what} fails its checksum"):
            load_run(path)


def test_random_damage_is_an_error(raw, scratch):
    rng = random.Random(3)
    path = scratch / "damaged.msgpack"
    for _ in range(300):
        damaged = bytearray(raw)
        start = rng.randrange(len(raw))
        for i in range(start, min(len(raw), start + rng.randint(1, 16))):
            damaged[i] = rng.randrange(256)
        if damaged == raw:
            continue
        path.write_bytes(damaged)
        assert isinstance(_load_or_error(path), RunFileError)


def test_a_cut_file_gives_back_only_complete_generations_as_written(raw, original, scratch):
    spans = _frames(raw)
    cuts = {0, 1, len(MAGIC), len(raw) - 1}
    for start, end in spans:
        cuts |= {start, start + 1, start + FRAME_BYTES - 1, start + FRAME_BYTES, end - 1}
    cuts |= set(random.Random(5).sample(range(len(raw)), 100))
    path = scratch / "cut.msgpack"
    for cut in sorted(cuts):
        path.write_bytes(raw[:cut])
        result = _load_or_error(path)
        complete = sum(end <= cut for _, end in spans)
        if complete == 0:
            assert isinstance(result, RunFileError), cut
        else:
            assert not isinstance(result, Exception), (cut, result)
            assert len(result.generations) == complete - 1
            _same_generations(result, original)


def test_json_run_files_carry_digests(small_run, scratch):
    path = scratch / "run.json"
    msgpack_to_json(small_run, path, generations=2)
    text = path.read_bytes()
    document = json.loads(text)
    assert set(document["crc32"]) == {"header", "generations"}
    written = read_run_json(path)
    rng = random.Random(7)
    flipped = scratch / "flipped.json"
    for _ in range(300):
        damaged = bytearray(text)
        damaged[rng.randrange(len(text))] ^= 1 << rng.randrange(8)
        flipped.write_bytes(damaged)
        try:
            content = read_run_json(flipped)
        except RunFileError:
            continue
        # A flip that leaves every value as it was (a letter's case in an exponent, say).
        assert pack(content.header) == pack(written.header)
        assert [pack(r) for r in content.records] == [pack(r) for r in written.records]
    # Indented again, the same values still read.
    flipped.write_text(json.dumps(document, indent=2))
    assert len(read_run_json(flipped).records) == 2
    document["generations"][1]["genomes"]["__array__"]["data"][0][0] += 1.0
    flipped.write_text(json.dumps(document))
    with pytest.raises(RunFileError, match="generation 1 fails its checksum"):
        read_run_json(flipped)


# --- out-of-range and oversized values in every numeric field --------------------------

HOSTILE_NUMBERS: list[Any] = [-1, 0, 10**6, 2**63 - 1, 2**64 - 1, -(2**63), 1e308, -1e308]
HOSTILE_NUMBERS += [math.inf, -math.inf, math.nan, 0.5, "1", True, None, [1]]


def _numeric_fields(value: Any, path: tuple = ()) -> list[tuple]:
    """Paths of every number (and every null that stands for one) in a record."""
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in _numeric_fields(v, (*path, k))]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in _numeric_fields(v, (*path, i))]
    if value is None or (isinstance(value, int | float) and not isinstance(value, bool)):
        return [path]
    if isinstance(value, str) and value.isdigit():  # numbers kept as text (generator state)
        return [path]
    return []


def _set(record: dict, path: tuple, value: Any) -> dict:
    record = copy.deepcopy(record)
    target = record
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return record


def _consumers_cope(run: Any) -> None:
    """What the commands do with a loaded run: test, replay and resume, each ending
    without an error or with one the CLI prints as one line."""
    best = run.generation("best")
    assert best.genomes[best.stats.best_car].shape == (67,)  # 10-5-2
    for action in (
        lambda: replay_generation(run, len(run.generations) - 1),
        lambda: Trainer.resume(run, len(run.generations) + 1).step(),
    ):
        with contextlib.suppress(GacarError, ValueError, OverflowError):
            action()


@pytest.mark.parametrize("part", ["header", "first record", "last record"])
def test_hostile_numbers_in_every_numeric_field_are_refused_or_harmless(original, scratch, part):
    header, records = original.header, original.records
    target = header if part == "header" else records[0 if part == "first record" else -1]
    fields = _numeric_fields(target)
    assert len(fields) > 25
    path = scratch / f"{part}.msgpack"
    accepted = []
    began = time.monotonic()
    for field in fields:
        for value in HOSTILE_NUMBERS:
            edited = _set(target, field, value)
            if pack(edited) == pack(target):
                continue
            if part == "header":
                _write(path, edited, records)
            elif part == "first record":
                _write(path, header, [edited, *records[1:]])
            else:
                _write(path, header, [*records[:-1], edited])
            result = _load_or_error(path)
            if not isinstance(result, Exception):
                accepted.append((field, value))
                got = (
                    result.header
                    if part == "header"
                    else result.records[0 if part == "first record" else -1]
                )
                assert pack(got) == pack(edited)  # what was written, nothing else
                _consumers_cope(result)
    assert time.monotonic() - began < 60
    # What is let through is what a run could have written and nothing hangs on: the
    # generator's state (any PCG64 state), an evaluation's wall time, validation shares of
    # its terrains, GA settings (``GAConfig`` bounds them), the generations to run, the GA
    # seed (a resumed run restarts from its stored state), a number written as another
    # of the same value, the terrain search's own report, and the rays of a new run's
    # header (other angles or another range a run could have sensed, their count
    # unchanged: the layers still read them).
    allowed = {"state", "inc", "uinteger", "seconds", "completed", "progress", "generations"}
    allowed |= {"crossover_rate", "elites", "init_scale", "mutation_rate", "mutation_scale"}
    allowed |= {"seed", "fitness", "min_finish_time", "max_fitness", "distance"}
    # The median fitness written as another number of its value, and the mean finish
    # time of a validation that completed some roads (the small run's last one does).
    allowed |= {"median_fitness", "finish_time"}
    # The confirmation terrains of a run none of whose cars were confirmed: any count a
    # run could have had gives the same records.
    allowed |= {"confirmation_terrains"}
    named = {str(field[-1]) for field, _ in accepted if field[:2] != ("config", "rays")}
    assert named <= allowed, accepted


#: What a header's ``rays`` may be made to hold (``TrainConfig.rays``).
HOSTILE_RAYS: list[Any] = [math.nan, math.inf, -math.inf, 1e308, True, "1", [], {}, None]


@pytest.mark.parametrize("where", ["rays", "angles", "an angle", "range"])
def test_hostile_rays_in_a_header_are_refused_in_one_line(original, scratch, where):
    # The run's networks read 8 inputs, so that the rays below (7 of 60 m) are theirs
    # but for the one hostile value.
    header = copy.deepcopy(original.header)
    rays = {"angles": [-90.0, -45.0, -20.0, 0.0, 20.0, 45.0, 90.0], "range": 60.0}
    header["config"] = {**header["config"], "rays": rays, "layers": [8, 5, 2]}
    path = scratch / f"rays-{where.replace(' ', '-')}.msgpack"
    good = _load_or_error(_write(path, header, []))  # the rays themselves are good ones
    assert not isinstance(good, Exception) and good.config.rays.count == 7
    for value in HOSTILE_RAYS:
        edited = copy.deepcopy(header)
        held = edited["config"]["rays"]
        if where == "rays":
            edited["config"]["rays"] = value
        elif where == "angles":
            held["angles"] = value
        elif where == "an angle":
            held["angles"][2] = value
        else:
            held["range"] = value
        result = _load_or_error(_write(path, edited, []))
        assert isinstance(result, RunFileError), (where, value)
        assert (
            "rays must be" in str(result)
            or "ray angle" in str(result)
            or "ray range" in str(result)
        ), str(result)


def test_hostile_values_in_arrays_are_refused_or_replay_says_so(original, scratch):
    header, records = original.header, original.records
    last = records[-1]
    path = scratch / "arrays.msgpack"
    cases = [("genomes", (0, 0)), ("fitness", (0,)), ("output_lengths", (0, 0))]
    cases += [(("measurements", name), (0, 0)) for name in last["measurements"]]
    for key, index in cases:
        array = last[key[0]][key[1]] if isinstance(key, tuple) else last[key]
        for value in (-1, 2**31, 1e38, math.nan, math.inf):
            edited = copy.deepcopy(last)
            changed = edited[key[0]][key[1]] if isinstance(key, tuple) else edited[key]
            try:
                changed[index] = value
            except (ValueError, OverflowError):
                continue  # not representable in this dtype
            if changed.tobytes() == array.tobytes():
                continue
            _write(path, header, [*records[:-1], edited])
            result = _load_or_error(path)
            if isinstance(result, Exception):
                continue
            # Accepted: values the trainer could have produced, and replaying the
            # generation tells that they are not what the simulation gives.
            with pytest.raises(GacarError):
                replay_generation(result, len(records) - 1)


# --- compression bombs -----------------------------------------------------------------


def _zeros_stream(nbytes: int) -> bytes:
    """zlib data of ``nbytes`` zero bytes, made a megabyte at a time."""
    packer = zlib.compressobj(9)
    chunk = bytes(1 << 20)
    parts = [packer.compress(chunk) for _ in range(nbytes >> 20)]
    return b"".join([*parts, packer.flush()])


@pytest.fixture(scope="module")
def bomb() -> msgpack.ExtType:
    """An int8 array of 400 MB in about 400 kB."""
    n = 400 << 20
    return msgpack.ExtType(CODES_EXT, msgpack.packb(["|i1", [n // 2, 2], _zeros_stream(n)]))


def test_bombs_are_refused_before_they_are_inflated(original, scratch, bomb):
    header, records = original.header, original.records
    cases = {
        "in a record": (header, [{**records[0], "output_codes": bomb}, *records[1:]]),
        "in the header": ({**header, "config": {**header["config"], "x": bomb}}, records),
        "twenty": (header, [{**records[0], **{f"b{i}": bomb for i in range(20)}}]),
    }
    for name, (head, recs) in cases.items():
        path = _write(scratch / "bomb.msgpack", head, recs)
        began = time.monotonic()
        with pytest.raises(RunFileError, match="exceeds the"):
            load_run(path)
        assert time.monotonic() - began < 1, name


def test_a_stream_that_expands_past_its_shape_stops_at_it(original, scratch):
    header, records = original.header, original.records
    last = records[-1]
    shape = list(last["output_codes"].shape)
    lying = msgpack.ExtType(
        CODES_EXT, msgpack.packb(["|i1", shape, _zeros_stream(64 << 20)])
    )  # declared as the real codes, expands to 64 MB
    path = _write(
        scratch / "lying.msgpack", header, [*records[:-1], {**last, "output_codes": lying}]
    )
    run = load_run(path)  # kept compressed: nothing inflated yet
    with pytest.raises(RunFileError, match="does not expand to its"):
        run.generations[-1].output_codes  # noqa: B018
    with pytest.raises(RunFileError, match="does not expand to its"):
        replay_generation(run, len(records) - 1)


# --- seeds and other huge integers ------------------------------------------------------


def test_seeds_below_2_64_are_the_seeds_of_before_and_larger_ones_go_through_seedsequence():
    huge = 99999999999999999999
    entropy = int(np.random.SeedSequence(huge).generate_state(1, np.uint64)[0])
    for seed, used in ((0, 0), (7, 7), (2**63, 2**63), (2**64 - 1, 2**64 - 1), (huge, entropy)):
        assert seed64(seed) == used
        config = TrainConfig(seed=seed, generations=1, **_small_config())
        first = config.ga.random_population(np.random.default_rng(used), 67)  # 10-5-2
        np.testing.assert_array_equal(Trainer(config).genomes, first)


def _small_config() -> dict:
    from gacar.config import TerrainSettings
    from gacar.ga import GAConfig

    return {
        "terrain": TerrainSettings(roads=5, candidates=100),
        "ga": GAConfig(population=12),
        "validation_terrains": 0,
    }


def test_a_huge_seed_is_stored_as_given_and_the_run_resumes(tmp_path):
    seed = "99999999999999999999"
    out = tmp_path / "run"
    argv = ["train", "--quiet", "--generations", "2", *SMALL, "--seed", seed,
            "--terrain-seed", seed, "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    header = scan(out / "run.msgpack").header
    assert header["config"]["seed"] == seed and header["config"]["terrain"]["seed"] == seed
    run = load_run(out)
    assert run.config.seed == int(seed) and run.generations[0].terrain_seeds == (seed64(int(seed)),)
    assert main(["train", "--quiet", "--resume", str(out), "--generations", "3"]) == 0
    assert len(load_run(out).generations) == 3
    assert json.loads((out / "summary.json").read_text())["seed"] == seed


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seed", str(2**4096)], "seed must be a whole number from 0 to 2\\*\\*4096 - 1"),
        (["--seed", "-1"], "seed must be a whole number from 0"),
        (["--terrain-seed", str(2**64 - 1)], "terrain seeds past 2\\*\\*64 - 1"),
        (["--new-terrains-every", str(10**30)], "new_terrains_every is not one"),
        (["--paper", "--generations", str(2**64)], "config.generations is not one"),
        (["--threads", str(10**30)], "--threads: must be a whole number from 1 to 256"),
    ],
)
def test_huge_integers_are_one_line_and_leave_no_file(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    argv = ["train", "--quiet", "--generations", "3", *SMALL, "--out", str(out), *args]
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert __import__("re").search(message, err), err
    assert not (out / "run.msgpack").exists()
    # The folder is free for a run.
    assert main(["train", "--quiet", "--generations", "1", *SMALL, "--out", str(out)]) == 0


def test_a_run_that_fails_before_its_first_generation_leaves_no_file(tmp_path, monkeypatch):
    def fail(self):
        raise ValueError("no memory for this generation")

    monkeypatch.setattr(Trainer, "step", fail)
    out = tmp_path / "run"
    assert main(["train", "--quiet", "--generations", "2", *SMALL, "--out", str(out)]) == 2
    assert not (out / "run.msgpack").exists()


def test_what_a_start_killed_before_its_header_left_does_not_block_the_folder(tmp_path, raw):
    out = tmp_path / "run"
    out.mkdir()
    for leftover in (b"", MAGIC[:3], raw[: len(MAGIC) + 5], raw[: _frames(raw)[0][1] - 1]):
        (out / "run.msgpack").write_bytes(leftover)
        assert main(["train", "--quiet", "--generations", "1", *SMALL, "--out", str(out)]) == 0
    assert main(["train", "--quiet", "--generations", "1", *SMALL, "--out", str(out)]) == 2


# --- one writer per run file ------------------------------------------------------------


def test_a_run_file_takes_one_writer_and_readers_never_wait(original, tmp_path):
    path = _write(tmp_path / "run.msgpack", original.header, original.records[:2])
    with RunWriter(path) as writer:
        with pytest.raises(RunLockedError, match="being written by another gacar"):
            RunWriter(path)
        with pytest.raises(RunLockedError):
            RunWriter.locking(path)
        with pytest.raises(RunLockedError):
            RunWriter(path, original.header)
        assert len(load_run(path).generations) == 2  # a reader does not wait
        writer.append(original.records[2])
    with RunWriter(path) as writer:  # the lock went with the first writer
        writer.append(original.records[3])
    assert len(load_run(path).generations) == 4
    with pytest.raises(RunExistsError, match="already holds a run"):
        RunWriter(path, original.header)


# --- the CLI, in fresh subprocesses -----------------------------------------------------


#: Measuring a child's peak memory needs ``os.wait4`` (not on Windows).
needs_wait4 = pytest.mark.skipif(not hasattr(os, "wait4"), reason="no os.wait4 here")


@dataclass
class Outcome:
    code: int
    out: str
    err: str
    seconds: float
    peak_bytes: int

    def one_error_line(self, command: str) -> str:
        lines = self.err.strip().splitlines()
        assert self.code == 2, self
        assert len(lines) == 1 and lines[0].startswith(f"gacar {command}: error: "), self
        assert "Traceback" not in self.err
        assert self.seconds < MAX_SECONDS, self
        assert 10 * 1024 * 1024 < self.peak_bytes < MAX_BYTES, self
        return lines[0]


#: Runs ``gacar.cli`` and at exit writes the process's own peak resident memory (VmHWM,
#: KiB) to the file ``GACAR_TEST_PEAK`` names: a forked child's ``ru_maxrss`` also counts
#: the pages of the test process it was forked from, hundreds of MB late in a session.
_PEAK_WRAPPER = """
import atexit, os, sys

def _peak():
    with open("/proc/self/status") as status:
        kib = next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))
    with open(os.environ["GACAR_TEST_PEAK"], "w") as out:
        out.write(str(kib))

if os.path.exists("/proc/self/status"):
    atexit.register(_peak)
from gacar.cli import main
sys.exit(main(sys.argv[1:]))
"""


def cli(*args: Any, cwd: Path | None = None) -> Outcome:
    """Runs ``gacar ARGS`` in a fresh interpreter; its own peak memory (VmHWM where Linux
    gives it, else ``wait4``'s)."""
    with (
        tempfile.TemporaryFile() as out,
        tempfile.TemporaryFile() as err,
        tempfile.TemporaryDirectory() as scratch,
    ):
        peak_file = Path(scratch) / "peak"
        env = {**os.environ, "GACAR_TEST_PEAK": str(peak_file)}
        began = time.monotonic()
        child = subprocess.Popen(
            [sys.executable, "-c", _PEAK_WRAPPER, *map(str, args)],
            stdout=out, stderr=err, cwd=cwd, env=env,
        )  # fmt: skip
        timer = threading.Timer(3 * MAX_SECONDS, child.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(child.pid, 0)
        finally:
            timer.cancel()
        child.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.monotonic() - began
        out.seek(0)
        err.seek(0)
        scale = 1 if sys.platform == "darwin" else 1024  # ru_maxrss: bytes there, KiB here
        peak = int(peak_file.read_text()) * 1024 if peak_file.exists() else usage.ru_maxrss * scale
        return Outcome(
            child.returncode, out.read().decode(), err.read().decode(), seconds, peak
        )  # fmt: skip


@needs_wait4
def test_the_cli_refuses_every_attack_in_one_line(original, raw, tmp_path, bomb):
    header, records = original.header, original.records
    cases: list[tuple[str, Path, list[str]]] = []

    def folder(name: str) -> Path:
        (tmp_path / name).mkdir()
        return tmp_path / name

    flipped = bytearray(raw)
    start, end = _frames(raw)[-1]
    flipped[(start + end) // 2] ^= 0x04  # a bit of the last generation
    (folder("flip") / "run.msgpack").write_bytes(flipped)
    tile = copy.deepcopy(header)
    tile["terrain"]["tile_size"] = 1e308
    _write(folder("tile") / "run.msgpack", tile, records)
    _write(folder("best") / "run.msgpack", header, [
        *records[:-1], _set(records[-1], ("stats", "best_index"), 10**6)])  # fmt: skip
    _write(folder("growths") / "run.msgpack", header, [
        *records[:-1], _set(records[-1], ("lifetime", "growths"), 10**6)])  # fmt: skip
    _write(folder("bomb") / "run.msgpack", header, [{**records[0], "output_codes": bomb}])
    _write(folder("bombs") / "run.msgpack", header, [{**r, "output_codes": bomb} for r in records])
    _write(folder("header bomb") / "run.msgpack", {**header, "terrain": bomb}, records)
    last = records[-1]
    lying = msgpack.ExtType(  # declared as the real codes, expands to 64 MB
        CODES_EXT, msgpack.packb(["|i1", list(last["output_codes"].shape), _zeros_stream(64 << 20)])
    )
    _write(
        folder("lying") / "run.msgpack", header, [*records[:-1], {**last, "output_codes": lying}]
    )
    resume = ["train", "--quiet", "--resume"]
    plot = ["plot", "--out", str(tmp_path / "charts")]
    test = ["test", "--terrains", "1", "--no-baseline"]
    cases += [(c[0], tmp_path / "flip", c) for c in (test, plot, ["formats"], resume, ["replay"])]
    cases += [(c[0], tmp_path / "tile", c) for c in (["replay"], resume, test, plot)]
    cases += [("train", tmp_path / "best", resume), ("train", tmp_path / "growths", resume)]
    cases += [(c[0], tmp_path / "bomb", c) for c in (["formats"], test, ["replay"])]
    cases += [
        ("formats", tmp_path / "bombs", ["formats"]),
        ("test", tmp_path / "header bomb", test),
    ]
    cases += [("replay", tmp_path / "lying", ["replay", "--generation", str(len(records) - 1)])]
    for command, source, args in cases:
        outcome = cli(*args[:1], source, *args[1:]) if args[0] != "train" else cli(*args, source)
        line = outcome.one_error_line(command)
        assert str(source) in line
    # Flipped: the generation named; the file was left as it was.
    assert "generation 3 fails its checksum" in cli("test", tmp_path / "flip").err
    assert (tmp_path / "flip" / "run.msgpack").read_bytes() == bytes(flipped)


@needs_wait4
def test_concurrent_writers_get_one_line_and_readers_do_not_wait(tmp_path):
    out = tmp_path / "run"
    argv = ["train", "--quiet", "--generations", "100000", *SMALL, "--out", str(out)]
    writer = subprocess.Popen([sys.executable, "-m", "gacar.cli", *argv], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            path = out / "run.msgpack"
            if path.exists() and len(_frames(path.read_bytes())) > 2:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the first writer wrote nothing")
        line = cli("train", "--quiet", "--resume", out).one_error_line("train")
        assert "being written by another gacar" in line
        line = cli(*argv).one_error_line("train")
        assert "already holds a run" in line
        reader = cli("test", out, "--terrains", "1", "--no-baseline")
        assert reader.code == 0 and reader.seconds < MAX_SECONDS, reader
    finally:
        writer.send_signal(signal.SIGINT)  # stops after the generation it drives
        assert writer.wait(timeout=30) == 130
    done = len(load_run(out).generations)
    again = cli("train", "--quiet", "--resume", out, "--generations", done + 1)
    assert again.code == 0, again
    assert len(load_run(out).generations) == done + 1


@needs_wait4
def test_a_huge_seed_trains_and_a_bad_one_is_one_line(tmp_path):
    ok = cli("train", "--quiet", "--generations", "1", *SMALL, "--seed", "99999999999999999999",
             "--out", tmp_path / "huge")  # fmt: skip
    assert ok.code == 0 and ok.err == "", ok
    line = cli("train", "--quiet", "--generations", "3", *SMALL, "--terrain-seed",
               2**64 - 1, "--out", tmp_path / "top").one_error_line("train")  # fmt: skip
    assert "past 2**64 - 1" in line
    assert not (tmp_path / "top" / "run.msgpack").exists()


def test_packed_codes_are_written_back_as_they_were_read(original, raw):
    last = original.records[-1]
    assert isinstance(last["output_codes"], PackedCodes)
    start, end = _frames(raw)[-1]
    assert frame(pack(last)) == raw[start:end]
