"""The test system: a network on fresh random terrains, from Python and from ``gacar test``."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from gacar import test_system
from gacar.cli import main
from gacar.commands.test import network_to_test
from gacar.network_file import load_network
from gacar.roads import test_seeds as terrain_seeds
from gacar.runs.codec import MAGIC, frame, pack, scan
from gacar.test_system import TerrainResult, TestReport

#: Trains a run: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

LAYERS = (6, 5, 2)
#: Terrains like the small training run's, quick to generate and drive.
SMALL_TERRAINS = {"roads": 5, "candidates": 100}


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("run")
    argv = ["train", "--quiet", "--generations", "5", "--population", "12", "--roads", "5",
            "--candidates", "100", "--out", str(folder)]  # fmt: skip
    assert main(argv) == 0
    return folder


def _straight_driver() -> np.ndarray:
    """All weights zero, throttle bias 1, steer bias 0: tanh(1) = 0.76 throttle, no steer."""
    genome = np.zeros(47, np.float32)
    genome[-2] = 1.0
    return genome


def test_a_straight_driver_crashes_on_every_terrain_with_a_turn():
    # Five tiles at 40 % straight are two straights and three turns: every road turns.
    report = test_system.test_network(_straight_driver(), LAYERS, terrains=12, **SMALL_TERRAINS)
    assert report.terrains == 12
    assert report.crash_rate == 1.0 and report.completion_rate == 0.0
    assert report.mean_finish_time is None
    assert all(0 < r.checkpoints_passed < r.checkpoints for r in report.results)
    assert 0 < report.mean_progress < 1


def test_a_trained_network_does_better_than_random_ones(run_folder):
    genome, layers, _, rays = network_to_test(run_folder)
    assert layers == (10, 5, 2)  # a new run's nine rays and the speed: 67 genes
    options = {"terrains": 20, "seed": 3, "rays": rays, **SMALL_TERRAINS}
    trained = test_system.test_network(genome, layers, **options)
    rng = np.random.default_rng(0)
    random = [
        test_system.test_network(rng.uniform(-1, 1, 67).astype(np.float32), layers, **options)
        for _ in range(5)
    ]
    assert trained.mean_progress > max(r.mean_progress for r in random)


def test_the_terrain_seeds_are_fresh_and_a_larger_test_extends_a_smaller_one():
    seeds = terrain_seeds(0, 100)
    assert len(set(seeds)) == 100
    assert min(seeds) > 1_000_000  # never the small seeds training terrains use
    assert terrain_seeds(0, 10) == seeds[:10]
    assert terrain_seeds(1, 10) != seeds[:10]
    report = test_system.test_network(_straight_driver(), LAYERS, terrains=3, **SMALL_TERRAINS)
    assert [r.seed for r in report.results] == seeds[:3]


def test_the_thread_count_does_not_change_the_report():
    genome = np.random.default_rng(4).uniform(-1, 1, 47).astype(np.float32)
    one = test_system.test_network(genome, LAYERS, terrains=6, threads=1, **SMALL_TERRAINS)
    two = test_system.test_network(genome, LAYERS, terrains=6, threads=2, **SMALL_TERRAINS)
    assert one == two


def test_the_summary_follows_the_per_terrain_results():
    def result(completed: bool, crashed: bool, passed: int, finish: float | None):
        return TerrainResult(1, 10, passed, completed, crashed, finish or 5.0, finish)

    report = TestReport(
        seed=0,
        roads=5,
        straight_ratio=0.4,
        candidates=100,
        max_time=120.0,
        results=(
            result(True, False, 10, 30.0),
            result(True, False, 10, 50.0),
            result(False, True, 4, None),
            result(False, False, 6, None),  # timed out
        ),
    )
    assert report.completion_rate == 0.5
    assert report.crash_rate == 0.25
    assert report.timeout_rate == 0.25
    assert report.mean_progress == pytest.approx((1 + 1 + 0.4 + 0.6) / 4)
    assert report.mean_finish_time == 40.0  # over the completed terrains only


def test_bad_arguments_raise_value_error():
    genome = _straight_driver()
    with pytest.raises(ValueError, match="terrains"):
        test_system.test_network(genome, LAYERS, terrains=0)
    with pytest.raises(ValueError, match="max_time"):
        test_system.test_network(genome, LAYERS, max_time=float("nan"))
    with pytest.raises(ValueError, match="float32"):
        test_system.test_network(genome.astype(np.float64), LAYERS)
    with pytest.raises(ValueError, match="seed"):
        test_system.test_network(genome, LAYERS, seed=-1)
    with pytest.raises(ValueError, match=r"^straight_ratio must be a number in \[0, 1\]"):
        test_system.test_network(genome, LAYERS, straight_ratio=1.5)  # no seed blamed


def test_gacar_test_json_has_the_keys_and_uses_the_runs_best_network(run_folder, capsys):
    common = ["--terrains", "6", "--roads", "5", "--candidates", "100", "--json"]
    assert main(["test", str(run_folder), *common]) == 0
    from_run = json.loads(capsys.readouterr().out)
    for key in ("completion_rate", "mean_progress", "crash_rate", "mean_finish_time"):
        assert key in from_run
    assert from_run["terrains"] == 6 and from_run["seed"] == 0
    assert len(from_run["per_terrain"]) == 6
    # The run's best genome is the one train saved as best_network.json.
    assert main(["test", str(run_folder / "best_network.json"), *common]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert {k: v for k, v in from_run.items() if k != "network"} == {
        k: v for k, v in from_file.items() if k != "network"
    }
    genome, _, _, _ = network_to_test(run_folder / "run.msgpack")
    np.testing.assert_array_equal(genome, load_network(run_folder / "best_network.json").genome)


def test_gacar_test_prints_a_table(run_folder, capsys):
    assert main(["test", str(run_folder), "--terrains", "4", "--roads", "5",
                 "--candidates", "100"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    for label in ("network", "terrains", "completed", "progress", "crashed", "finish time"):
        assert label in out


class _Payload:
    """Unpickling this would create the marker file: nothing may ever unpickle it."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _bad_sources(folder: Path, run_folder: Path) -> dict[str, Path]:
    run = (run_folder / "run.msgpack").read_bytes()
    network = json.loads((run_folder / "best_network.json").read_text())
    header_only = folder / "empty" / "run.msgpack"
    header_only.parent.mkdir()
    header_only.write_bytes(MAGIC + frame(pack(scan(run_folder / "run.msgpack").header)))
    files = {
        "garbage.json": b"not json at all",
        "other.json": json.dumps({"format": "something else"}).encode(),
        "newer.json": json.dumps({**network, "version": 99}).encode(),
        "cut.json": json.dumps(network).encode()[:200],
        "cut_header.msgpack": run[:50],
        "foreign.msgpack": b"\x93\x01\x02\x03",
        "pickle.msgpack": pickle.dumps(_Payload(folder / "executed")),
        "empty.msgpack": b"",
    }
    paths = {name: folder / name for name in files}
    for name, data in files.items():
        paths[name].write_bytes(data)
    paths["missing folder"] = folder / "nothing here"
    paths["header only"] = header_only.parent
    return paths


@pytest.mark.parametrize(
    "name",
    ["garbage.json", "other.json", "newer.json", "cut.json", "cut_header.msgpack",
     "foreign.msgpack", "pickle.msgpack", "empty.msgpack", "missing folder", "header only"],
)  # fmt: skip
def test_bad_sources_exit_2_with_one_line(name, run_folder, tmp_path, capsys):
    source = _bad_sources(tmp_path, run_folder)[name]
    assert main(["test", str(source), "--terrains", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gacar test: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert not (tmp_path / "executed").exists()


@pytest.mark.parametrize(
    "option", [["--terrains", "0"], ["--max-time", "0"], ["--seed", "-3"], ["--roads", "0"]]
)
def test_bad_options_exit_2_with_one_line(option, run_folder, capsys):
    assert main(["test", str(run_folder), *option]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gacar test: error: ") and err.count("\n") == 1, err


def test_a_cut_run_warns_in_one_line_and_tests_its_complete_generations(
    run_folder, tmp_path, capsys
):
    raw = (run_folder / "run.msgpack").read_bytes()
    (tmp_path / "run.msgpack").write_bytes(raw[: len(raw) - 100])
    assert main(["test", str(tmp_path), "--terrains", "2", "--roads", "5", "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith("gacar test: warning: ") and captured.err.count("\n") == 1
    assert "recovered 4 complete generations" in captured.err
    assert json.loads(captured.out)["terrains"] == 2
