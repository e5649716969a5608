"""Run files: writing as training goes, loading, resuming bit for bit, damaged files."""

from __future__ import annotations

import pickle
import struct
import zlib
from dataclasses import replace

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gacar
from gacar.cli import main
from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.runs.codec import (
    MAGIC,
    VERSION,
    RunFileError,
    RunFileWarning,
    RunWriter,
    decode_array,
    encode_array,
    frame,
    pack,
    scan,
)
from gacar.runs.folder import RunRecorder
from gacar.runs.load import check_generations, load_run, read_header
from gacar.trainer import Trainer, train

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

SMALL = TrainConfig(
    generations=8,
    terrain=TerrainSettings(seed=1, roads=5, candidates=100),
    ga=GAConfig(population=16),
    lifetime=LifetimeSettings(initial=4.0, step=2.0, patience=2),
)


def _record(config: TrainConfig, folder) -> Trainer:
    trainer = Trainer(config)
    recorder = RunRecorder(trainer, folder / "run.msgpack")
    trainer.run([recorder])
    recorder.close()
    return trainer


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    trainer = _record(replace(SMALL, record_outputs=True), folder)
    return folder, trainer


def test_the_run_file_holds_every_generation(saved):
    folder, trainer = saved
    run = load_run(folder / "run.msgpack")
    assert run.config == trainer.config
    assert run.terrain == trainer.terrain
    assert [g.stats for g in run.generations] == trainer.history
    last = run.generations[-1]
    assert last.genomes.dtype == np.float32 and last.genomes.shape == (16, 67)  # 10-5-2
    assert set(last.measurements) == set(gacar.MEASUREMENTS)
    best = run.generation("best")
    assert best.stats.generation == trainer.best_generation
    np.testing.assert_array_equal(best.genomes[best.stats.best_car], trainer.best_genome)
    if run.config.validation_terrains == 0:
        assert best.stats.max_fitness == max(s.max_fitness for s in trainer.history)


def _payloads(raw: bytes) -> list[bytes]:
    """The MessagePack payload of every frame of a run file, read as the README says."""
    assert raw[:8] == MAGIC
    payloads, offset = [], 8
    while offset < len(raw):
        length, crc, check = struct.unpack_from("<III", raw, offset)
        assert zlib.crc32(raw[offset : offset + 8]) == check
        payload = raw[offset + 12 : offset + 12 + length]
        assert zlib.crc32(payload) == crc
        payloads.append(payload)
        offset += 12 + length
    return payloads


def test_checking_the_records_leaves_the_schedule_it_was_given(saved):
    """The loader's check of generations compares each record's schedule state with the
    one its predecessor's gives and changes none: the last generation's ``schedule`` is
    the trainer's at the end."""
    folder, trainer = saved
    scanned = scan(folder / "run.msgpack")
    config, terrain = read_header(scanned.header, "run")
    schedule = config.lifetime.schedule()
    fresh = schedule.to_dict()
    generations = check_generations(scanned.records, config, terrain, "run", schedule)
    assert schedule.to_dict() == fresh
    assert generations[-1].schedule.to_dict() == trainer.schedule.to_dict()
    assert trainer.schedule.growths > 0  # the records' states really moved


def test_arrays_are_stored_as_binary_not_lists(saved):
    folder, _ = saved
    payloads = _payloads((folder / "run.msgpack").read_bytes())
    assert len(payloads) == 1 + 8
    assert msgpack.unpackb(payloads[0])["format"] == "gacar-run"
    record = msgpack.unpackb(payloads[1], strict_map_key=False)
    assert isinstance(record["genomes"], msgpack.ExtType)
    assert isinstance(record["measurements"]["distance"], msgpack.ExtType)


def test_resuming_gives_the_uninterrupted_run(tmp_path):
    whole = train(SMALL)
    _record(replace(SMALL, generations=3), tmp_path)
    resumed = Trainer.resume(load_run(tmp_path), generations=SMALL.generations)
    resumed.run()
    assert resumed.history == whole.history
    np.testing.assert_array_equal(resumed.genomes, whole.genomes)


def test_gacar_train_resume_continues_the_same_file(tmp_path, capsys):
    base = ["train", "--quiet", "--population", "16", "--roads", "5", "--candidates", "100",
            "--terrain-seed", "1"]  # fmt: skip
    assert main([*base, "--generations", "6", "--out", str(tmp_path / "whole")]) == 0
    assert main([*base, "--generations", "2", "--out", str(tmp_path / "cut")]) == 0
    assert main(["train", "--quiet", "--resume", str(tmp_path / "cut"), "--generations", "6"]) == 0
    whole, cut = load_run(tmp_path / "whole"), load_run(tmp_path / "cut")
    assert len(cut.generations) == 6
    for a, b in zip(whole.generations, cut.generations, strict=True):
        assert a.stats.max_fitness == b.stats.max_fitness
        np.testing.assert_array_equal(a.genomes, b.genomes)
    assert main(["train", "--resume", str(tmp_path / "cut"), "--seed", "3"]) == 2
    assert "drop --seed" in capsys.readouterr().err
    assert main([*base, "--out", str(tmp_path / "cut")]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_resume_continues_the_very_file_it_was_given(tmp_path):
    base = ["train", "--quiet", "--population", "16", "--roads", "5", "--candidates", "100",
            "--terrain-seed", "1", "--generations", "2"]  # fmt: skip
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--out", str(tmp_path / "b"), "--seed", "5"]) == 0
    mine = tmp_path / "b" / "mine.msgpack"
    (tmp_path / "a" / "run.msgpack").rename(mine)
    assert main(["train", "--quiet", "--resume", str(mine), "--generations", "4"]) == 0
    assert len(load_run(mine).generations) == 4
    assert len(load_run(tmp_path / "b").generations) == 2  # the neighbour is untouched


def test_a_killed_run_keeps_its_complete_generations(saved, tmp_path):
    folder, trainer = saved
    raw = (folder / "run.msgpack").read_bytes()
    (tmp_path / "run.msgpack").write_bytes(raw[: len(raw) - 100])
    with pytest.warns(RunFileWarning, match="recovered 7 complete generations"):
        run = load_run(tmp_path)
    assert len(run.generations) == 7
    # Resuming drops the torn tail and continues after generation 6.
    resumed = Trainer.resume(run, generations=8)
    recorder = RunRecorder(resumed, tmp_path / "run.msgpack", resume=True)
    resumed.run([recorder])
    recorder.close()
    assert [g.stats for g in load_run(tmp_path).generations] == trainer.history


def test_recorded_outputs_replay_the_stored_generation(saved):
    folder, _ = saved
    run = load_run(folder)
    stored = run.generation("best")
    for k, seed in enumerate(stored.terrain_seeds):
        track = run.training_terrain(seed).track()
        sim = gacar.Simulator(track, sensors=run.config.sensors, layers=run.config.layers)
        replay = sim.drive(*stored.padded_outputs(k))
        rerun = sim.evaluate(stored.genomes, stored.stats.lifetime)
        for name in gacar.MEASUREMENTS:
            np.testing.assert_array_equal(getattr(replay, name), stored.measurements[name][k])
            np.testing.assert_array_equal(getattr(rerun, name), stored.measurements[name][k])


def _framed(header: dict) -> bytes:
    return MAGIC + frame(pack(header))


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty or cut before its header"),
        (MAGIC[:5], "empty or cut before its header"),
        (MAGIC + frame(b"\x80")[:10], "empty or cut before its header"),
        (b"hello, world", "not a gacar run file"),
        (_framed({"format": "gacar-run", "version": 99, "config": {}, "terrain": {}}), "newer"),
        (pack({"format": "gacar-run", "version": 99, "config": {}, "terrain": {}}), "newer"),
        (_framed({"format": "other"}), "not a gacar run file"),
        (pack({"format": "other"}), "not a gacar run file"),
        (pickle.dumps({"format": "gacar-run"}), "not a gacar run file|damaged"),
        (
            _framed({"format": "gacar-run", "version": VERSION, "config": {}, "terrain": {}}),
            "bad header",
        ),
        (
            pack({"format": "gacar-run", "version": VERSION, "config": {}, "terrain": {}}),
            "without checksums",
        ),
        *(
            (
                pack({"format": "gacar-run", "version": v, "config": {}, "terrain": {}}),
                "0.2 or older",
            )
            for v in range(1, VERSION)
        ),
    ],
)
def test_foreign_and_newer_files_are_refused(tmp_path, content, message):
    (tmp_path / "run.msgpack").write_bytes(content)
    with pytest.raises(RunFileError, match=message):
        load_run(tmp_path)


def test_absurd_declared_sizes_are_refused_without_allocating(tmp_path, saved):
    folder, _ = saved
    head = MAGIC + frame(_payloads((folder / "run.msgpack").read_bytes())[0])
    # A list claiming 4 billion items is refused at once.
    (tmp_path / "run.msgpack").write_bytes(head + frame(b"\xdd\xff\xff\xff\xff"))
    with pytest.raises(RunFileError, match="exceeds max_array_len"):
        load_run(tmp_path)
    # So is a frame claiming 4 GiB, whether or not anything is behind it...
    big = struct.pack("<II", 2**32 - 1, 0)
    (tmp_path / "run.msgpack").write_bytes(head + big + struct.pack("<I", zlib.crc32(big)))
    with pytest.raises(RunFileError, match="declares 4294967295 bytes"):
        load_run(tmp_path)
    # ...while one within the limits with nothing behind it is a cut file, allocating nothing.
    cut = struct.pack("<II", 100_000_000, 0)
    (tmp_path / "run.msgpack").write_bytes(head + cut + struct.pack("<I", zlib.crc32(cut)))
    with pytest.warns(RunFileWarning, match="recovered 0 complete generations"):
        assert load_run(tmp_path).generations == []


def test_arrays_of_object_dtype_are_never_stored_or_loaded(tmp_path):
    with pytest.raises(ValueError, match="dtype object"):
        encode_array(np.array([{"x": 1}], dtype=object))
    bad = msgpack.ExtType(1, msgpack.packb(["|O", [1], b"\x00" * 8]))
    record = {"format": "gacar-run", "version": 1, "config": {"a": bad}, "terrain": {}}
    (tmp_path / "run.msgpack").write_bytes(MAGIC + frame(msgpack.packb(record)))
    with pytest.raises(RunFileError, match="unsupported dtype"):
        load_run(tmp_path)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_truncations_and_byte_flips_give_a_run_or_one_clear_error(saved, tmp_path, data):
    folder, _ = saved
    raw = bytearray((folder / "run.msgpack").read_bytes())
    raw = raw[: data.draw(st.integers(0, len(raw)))]
    for _ in range(data.draw(st.integers(0, 4))):
        if raw:
            raw[data.draw(st.integers(0, len(raw) - 1))] ^= data.draw(st.integers(1, 255))
    (tmp_path / "run.msgpack").write_bytes(bytes(raw))
    try:
        with _ignore_warnings():
            run = load_run(tmp_path)
    except RunFileError:
        return
    for g in run.generations:
        assert g.genomes.shape == (16, 67)


class _ignore_warnings:
    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RunFileWarning)

    def __exit__(self, *exc):
        self._ctx.__exit__(*exc)


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-128, 127), st.integers(-128, 127)), min_size=0, max_size=300)
)
def test_command_codes_round_trip_through_their_compressed_form(rows):
    codes = np.array(rows, dtype=np.int8).reshape(-1, 2)
    packed = encode_array(codes)
    assert packed.code == 2
    back = decode_array(packed.code, packed.data)
    assert back.dtype == np.int8
    np.testing.assert_array_equal(back, codes)


def test_compressed_arrays_never_expand_past_their_shape():
    codes = np.zeros((1000, 2), np.int8)
    dtype, _, data = msgpack.unpackb(encode_array(codes).data)
    lying = msgpack.packb([dtype, [10, 2], data])  # the data inflates to 2000 bytes, not 20
    with pytest.raises(RunFileError, match="does not expand to its 20 bytes"):
        decode_array(2, lying)
    huge = msgpack.packb([dtype, [2**40, 2], data])
    with pytest.raises(RunFileError, match=r"exceeds the \d+ bytes left to load"):
        decode_array(2, huge)
    overflowing = msgpack.packb([dtype, [2**64 - 1, 2**63], data])
    with pytest.raises(RunFileError, match="exceeds"):
        decode_array(2, overflowing)
    with pytest.raises(RunFileError, match="damaged compressed array"):
        decode_array(2, msgpack.packb([dtype, [1000, 2], b"not zlib"]))


def test_recorded_outputs_are_stored_as_one_byte_per_command(saved):
    folder, _ = saved
    run = load_run(folder)
    stored = run.generations[-1]
    assert stored.output_codes.dtype == np.int8
    np.testing.assert_array_equal(stored.outputs * gacar.COMMAND_LEVELS, stored.output_codes)


def _rewrite(source, target, edit) -> None:
    result = scan(source)
    with RunWriter(target, result.header) as writer:
        for record in result.records:
            writer.append(edit(record) if record["generation"] == 1 else record)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: {**r, "stats": [1, 2]}, "generation stats must be a mapping"),
        (lambda r: {**r, "stats": {**r["stats"], "lifetime": "long"}}, "lifetime must be a number"),
        (lambda r: {**r, "stats": {**r["stats"], "generation": 7}}, "its stats say generation 7"),
        (lambda r: {**r, "rng_state": {"bit_generator": "PCG64"}}, "bad random generator state"),
        (lambda r: {**r, "genomes": r["genomes"][:, :40]}, "67 per row"),
        (lambda r: {**r, "output_lengths": r["output_lengths"] * 0}, "do not match their lengths"),
    ],
)
def test_damaged_generation_records_are_refused(saved, tmp_path, edit, message):
    folder, _ = saved
    _rewrite(folder / "run.msgpack", tmp_path / "run.msgpack", edit)
    with pytest.raises(RunFileError, match=message):
        load_run(tmp_path)


def test_the_cli_reports_a_cut_file_in_one_warning_line(saved, tmp_path, capsys):
    folder, _ = saved
    raw = (folder / "run.msgpack").read_bytes()
    (tmp_path / "run.msgpack").write_bytes(raw[:-50])
    assert main(["plot", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gacar plot: warning: ")
