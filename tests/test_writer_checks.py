"""The writer checks what the reader checks: a run file never holds a record its reader
refuses (issue 24).

A resume from a strategy state that would breed generations of the wrong size is refused
before anything is trained; a generation record the loader would refuse is not appended
(one error line naming the file and the generation, every earlier generation still
loads); a text setting longer than a run file holds is refused by the config; and NEAT's
config text is stored once, in the header, not in every record. The tampered files are
written with the codec's own ``scan``, ``pack`` and ``frame``, so their checksums are
valid.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from itertools import count
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_runs import CMAES, NEAT, SMALL, neat_text, record, same_networks

from gacar.cli import main
from gacar.runs import arrays, codec
from gacar.runs import recorder as run_recorder
from gacar.runs.codec import MAGIC, MAX_TEXT, RunFileError, frame, pack, scan
from gacar.runs.folder import RunRecorder
from gacar.runs.load import load_run
from gacar.strategies import neat as neat_strategy
from gacar.trainer import Trainer

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

SMALL_ARGS = ["--population", "12", "--roads", "5", "--candidates", "100",
              "--validation-terrains", "2", "--generations", "2"]  # fmt: skip


def rewritten(source: Path, target: Path, change: Any, every: bool = False) -> Path:
    """A copy of the run file ``source`` at ``target`` with ``change`` made to the strategy
    state of its last record (of every record with ``every``), checksums valid."""
    scanned = scan(source, inflate=False)
    records = [dict(r) for r in scanned.records]
    for record_ in records if every else records[-1:]:
        state = copy.deepcopy(record_["strategy_state"])
        change(state, scanned.header)
        record_["strategy_state"] = state
    target.parent.mkdir(parents=True, exist_ok=True)
    frames = [frame(pack(scanned.header)), *(frame(pack(r)) for r in records)]
    target.write_bytes(MAGIC + b"".join(frames))
    return target


def one_line(capsys: pytest.CaptureFixture[str]) -> str:
    """The one line a command wrote on stderr (and nothing on it beside)."""
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


def fewer_genomes(state: dict, header: dict) -> None:
    genome = state["genomes"].pop()
    key = genome["key"]
    for species in state["species"]:
        if key in species["members"]:
            species["members"].remove(key)
    state["genome_to_species"] = [pair for pair in state["genome_to_species"] if pair[0] != key]
    if state["best"] == {"member": key}:
        state["best"] = genome


def more_genomes(state: dict, header: dict) -> None:
    genome = copy.deepcopy(state["genomes"][0])
    genome["key"] = state["next_genome"]
    state["next_genome"] += 1
    state["genomes"].append(genome)
    state["species"][0]["members"].append(genome["key"])
    state["genome_to_species"].append([genome["key"], state["species"][0]["key"]])


def next_genome_taken(state: dict, header: dict) -> None:
    state["next_genome"] = sorted(g["key"] for g in state["genomes"])[1]


def next_species_taken(state: dict, header: dict) -> None:
    state["next_species"] = state["species"][0]["key"]


NEAT_DAMAGE = [
    (fewer_genomes, "it holds 11 genomes"),
    (more_genomes, "it holds 13 genomes"),
    (next_genome_taken, "its next_genome"),
    (next_species_taken, "its next_species"),
]


def resume(path: Path, generations: int = 5) -> int:
    return main(
        ["train", "--quiet", "--resume", str(path.parent), "--generations", str(generations)]
    )


@pytest.mark.parametrize(
    ("change", "message"), NEAT_DAMAGE, ids=lambda x: getattr(x, "__name__", "")
)
def test_a_neat_state_that_would_breed_a_wrong_generation_is_refused_on_resume(
    neat_run, tmp_path, capsys, change, message
):
    path = rewritten(neat_run, tmp_path / "run" / "run.msgpack", change)
    before = path.read_bytes()
    assert resume(path) == 2
    err = one_line(capsys)
    assert "generation 1's neat state is damaged" in err and message in err, err
    assert path.read_bytes() == before
    assert len(load_run(path).generations) == 2


@pytest.mark.parametrize(("change", "message"), NEAT_DAMAGE[:2], ids=["fewer", "more"])
def test_without_the_state_check_the_resume_still_refuses_a_wrong_population(
    neat_run, tmp_path, capsys, monkeypatch, change, message
):
    monkeypatch.setattr(neat_strategy, "_check_counts", lambda *_: None)
    path = rewritten(neat_run, tmp_path / "run" / "run.msgpack", change)
    before = path.read_bytes()
    assert resume(path) == 2
    assert "cars, not the run's 12" in one_line(capsys)
    assert path.read_bytes() == before


def test_a_record_its_reader_refuses_is_not_appended_and_the_genuine_ones_load(
    neat_run, tmp_path, capsys, monkeypatch
):
    # The state check off, a next_genome below a taken key resumes; neat-python then
    # breeds a generation short of genomes, which its record check refuses.
    monkeypatch.setattr(neat_strategy, "_check_counts", lambda *_: None)
    path = rewritten(neat_run, tmp_path / "run" / "run.msgpack", next_genome_taken)
    before = path.read_bytes()
    assert resume(path, 6) == 2
    err = one_line(capsys)
    assert f"{path}: generation " in err and "is not written, its reader would refuse it" in err
    assert "graph networks" in err and "generations before it are kept" in err, err
    run = load_run(path)
    assert 2 < len(run.generations) < 6 and path.read_bytes().startswith(before)
    for command in (["replay", str(path.parent)], ["plot", str(path.parent)]):
        assert main(command) == 0, capsys.readouterr().err


def test_cmaes_injections_past_the_population_are_refused_on_resume(cmaes_run, tmp_path, capsys):
    def inject(state: dict, header: dict) -> None:
        mean = np.asarray(state["settings"]["mean"])
        state["parts"][""]["pop_injection_solutions"] = [mean.copy() for _ in range(30)]

    path = rewritten(cmaes_run, tmp_path / "run" / "run.msgpack", inject)
    before = path.read_bytes()
    assert resume(path) == 2
    err = one_line(capsys)
    assert "generation 1's cmaes state is damaged" in err and "injects 30 solutions" in err
    assert path.read_bytes() == before


@pytest.mark.filterwarnings("ignore:30 injections")
def test_a_cmaes_generation_of_the_wrong_size_is_not_appended(tmp_path):
    # Through the Python API: 30 solutions injected before an ask make cma ask 30 genomes.
    path = tmp_path / "run.msgpack"
    trainer = Trainer(replace(CMAES, generations=4))
    recorder = RunRecorder(trainer, path)

    def inject(trainer: Trainer, generation: Any) -> None:
        if generation.stats.generation == 0:  # generation 1 is asked: inject into 2
            es = trainer.strategy._es  # type: ignore[attr-defined]
            ask = es.ask

            def injecting(*args: Any, **kwargs: Any) -> Any:
                es.pop_injection_solutions = [es.mean.copy() for _ in range(30)]
                es.ask = ask
                return ask(*args, **kwargs)

            es.ask = injecting

    with pytest.raises(RunFileError) as refused:
        trainer.run([recorder, inject])
    recorder.close()
    message = str(refused.value)
    assert "\n" not in message and message.startswith(f"{path}: generation 2 is not written")
    assert "genomes must be 12 rows" in message
    assert len(load_run(path).generations) == 2


def test_a_refused_first_generation_leaves_no_file(tmp_path, capsys, monkeypatch):
    def damaged(generation: Any) -> dict:
        record_ = real(generation)
        record_["fitness"] = record_["fitness"] + 1.0  # no longer its stats' fitness
        return record_

    real = run_recorder.generation_record
    monkeypatch.setattr(run_recorder, "generation_record", damaged)
    out = tmp_path / "run"
    assert main(["train", "--quiet", *SMALL_ARGS, "--out", str(out)]) == 2
    assert "generation 0 is not written" in one_line(capsys)
    assert not (out / "run.msgpack").exists()


def test_a_header_its_reader_refuses_is_not_written(tmp_path):
    trainer = Trainer(replace(SMALL, generations=1))
    object.__setattr__(trainer.config, "fitness", "checkpoints" + " " * MAX_TEXT)  # past checks
    path = tmp_path / "run.msgpack"
    with pytest.raises(RunFileError, match="the header is not written") as refused:
        RunRecorder(trainer, path)
    assert "\n" not in str(refused.value) and str(MAX_TEXT) in str(refused.value)
    assert not path.exists()


# --- text settings and the NEAT config stored once -------------------------------------


@pytest.mark.parametrize(
    ("base", "field", "text"),
    [
        (NEAT, "neat_config", neat_text() + "\n#" + "x" * MAX_TEXT + "\n"),
        (SMALL, "fitness", "checkpoints-crash" + " " * MAX_TEXT),
        (SMALL, "fitness", "checkpoints-crash" + "\u00e9" * (MAX_TEXT // 2)),  # bytes count
    ],
    ids=["neat config", "fitness", "fitness in UTF-8"],
)
def test_a_text_setting_past_the_run_file_limit_is_refused(base, field, text):
    with pytest.raises(ValueError, match=f"{field} must be at most 1,048,576 bytes") as refused:
        replace(base, **{field: text})
    assert "\n" not in str(refused.value)


def test_a_text_setting_at_the_limit_trains_into_a_file_that_loads(tmp_path):
    fitness = "checkpoints-crash"
    config = replace(SMALL, generations=1, fitness=fitness + " " * (MAX_TEXT - len(fitness)))
    record(config, tmp_path / "run.msgpack")
    assert load_run(tmp_path / "run.msgpack").config == config


def test_the_cli_refuses_text_past_the_limit_in_one_line_and_writes_nothing(tmp_path, capsys):
    config = tmp_path / "big.ini"
    config.write_text(neat_text() + "\n# " + "x" * MAX_TEXT + "\n")
    neat_args = [*SMALL_ARGS[2:], "--strategy", "neat", "--neat-config", str(config)]
    assert main(["train", "--quiet", *neat_args, "--out", str(tmp_path / "n")]) == 2
    err = one_line(capsys)
    assert str(config) in err and "1,048,576" in err, err
    fitness = ["--fitness", "checkpoints-crash" + " " * MAX_TEXT]
    assert main(["train", "--quiet", *SMALL_ARGS, *fitness, "--out", str(tmp_path / "f")]) == 2
    assert "fitness must be at most 1,048,576 bytes" in one_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.ini"]


def test_the_neat_config_text_is_stored_once(neat_run, tmp_path):
    padding = "# " + "x" * 100_000
    path = tmp_path / "run.msgpack"
    record(replace(NEAT, generations=2, neat_config=f"{NEAT.neat_config}\n{padding}\n"), path)
    raw = path.read_bytes()
    assert raw.count(padding.encode()) == 1
    assert 0 < len(raw) - neat_run.stat().st_size <= len(padding) + 8
    assert all("config" not in r["strategy_state"] for r in scan(path).records)


def test_an_older_neat_file_with_the_config_in_every_record_loads_and_resumes(neat_run, tmp_path):
    def with_config(state: dict, header: dict) -> None:
        state["config"] = header["config"]["neat_config"]

    older = rewritten(neat_run, tmp_path / "older.msgpack", with_config, every=True)
    a = Trainer.resume(load_run(neat_run), generations=4)
    b = Trainer.resume(load_run(older), generations=4)
    a.run()
    b.run()
    assert a.history == b.history and same_networks(a.genomes, b.genomes)
    # Its own config still has to be the header's.
    other = rewritten(
        neat_run,
        tmp_path / "other.msgpack",
        lambda state, _: state.__setitem__("config", neat_text(pop_size="20")),
    )
    with pytest.raises(Exception, match="generation 1's neat state is damaged"):
        Trainer.resume(load_run(other), generations=4)


def test_a_neat_run_checked_record_by_record_resumes_bit_for_bit(tmp_path):
    whole = record(replace(NEAT, generations=4), tmp_path / "whole.msgpack")
    record(replace(NEAT, generations=2), tmp_path / "part.msgpack")
    resumed = Trainer.resume(load_run(tmp_path / "part.msgpack"), generations=4)
    recorder = RunRecorder(resumed, tmp_path / "part.msgpack", resume=True)
    resumed.run([recorder])
    recorder.close()
    assert resumed.history == whole.history and same_networks(resumed.genomes, whole.genomes)
    a, b = (scan(tmp_path / f"{n}.msgpack", inflate=False).records for n in ("whole", "part"))
    drop = ("stats",)  # the stats hold the wall time of each evaluation
    assert [pack({k: v for k, v in r.items() if k not in drop}) for r in a] == [
        pack({k: v for k, v in r.items() if k not in drop}) for r in b
    ]


def test_the_genome_counter_check_runs_on_every_genuine_state():
    strategy = neat_strategy.NEAT(neat_text(), seed=3)
    draws = np.random.default_rng(0).random((6, 12))
    for values in draws:
        strategy.ask()
        strategy.tell(values)
        state = strategy.state()
        restored = neat_strategy.NEAT.from_state(copy.deepcopy(state))
        assert pack(restored.state()) == pack(state)
    reproduction = strategy._population.reproduction
    reproduction.genome_indexer = count(1)
    with pytest.raises(ValueError, match="next_genome 1 is not past"):
        neat_strategy.NEAT.from_state(strategy.state())


def test_a_checking_writer_keeps_to_the_readers_file_budget_and_order(tmp_path, monkeypatch):
    monkeypatch.setattr(arrays, "MAX_FILE_ARRAY_BYTES", 3000)  # the reader's limit too
    header = {"format": "gacar-run", "version": codec.VERSION, "gacar_version": "",
              "config": {}, "terrain": {}, "created": ""}  # fmt: skip
    seen: list[int] = []
    path = tmp_path / "run.msgpack"
    with codec.RunWriter(path, header, check=lambda index, _: seen.append(index)) as writer:
        for generation in range(2):
            writer.append({"generation": generation, "a": np.zeros(100)})  # 800 bytes each
    with codec.RunWriter(path, check=lambda index, _: seen.append(index)) as writer:
        writer.append({"generation": 2, "a": np.zeros(100)})  # 2400 bytes in the file
        before = path.read_bytes()
        with pytest.raises(RunFileError, match="generation 3 is not written") as refused:
            writer.append({"generation": 3, "a": np.zeros(100)})
        assert "the 3 generations before it are kept" in str(refused.value)
        with pytest.raises(RunFileError, match="record 5 is not generation 3"):
            writer.append({"generation": 4})
        assert path.read_bytes() == before
        writer.append({"generation": 3, "a": np.zeros(10)})  # what is left still fits
    assert seen == [0, 1, 2, 0, 3, 4]  # the header again on resume; no refused record
    assert [r["generation"] for r in scan(path).records] == [0, 1, 2, 3]
