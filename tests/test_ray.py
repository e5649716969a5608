"""The Ray backend gives the local backend's bits: one batch, a training run (its run
file's records), the test system, and a batch whose worker dies once and is retried. A
cluster that cannot be reached is one line and exit 2, the run file left as it was."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from same_bits import assert_same  # noqa: E402

import gacar  # noqa: E402
from gacar.cli import main  # noqa: E402
from gacar.evaluators import RayEvaluator, drive_tile  # noqa: E402
from gacar.network_file import load_network  # noqa: E402
from gacar.runs.load import load_run  # noqa: E402
from gacar.simulator import Graphs, Record, Simulator, evaluate_panel  # noqa: E402
from gacar.test_system import test_network  # noqa: E402

#: Starts a local Ray and trains on it: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def local_ray():
    """One small local Ray for the whole session."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def _panel_and_genomes(cars: int = 30):
    sims = [Simulator(gacar.generate_terrain(seed=s, roads=5).track()) for s in (3, 4, 5)]
    genomes = np.random.default_rng(1).uniform(-1, 1, (cars, sims[0].genome_size))
    return sims, genomes.astype(np.float32)


def test_a_ray_batch_is_the_local_batch_bit_for_bit(local_ray):
    sims, genomes = _panel_and_genomes()
    record = Record(pose_every=5, outputs=True, rays=True)
    expected = evaluate_panel(sims, genomes, 6.0, record=record)
    for min_work in (1, 40, 10_000):  # many tiles (tracks and cars split), a few, one
        got = RayEvaluator(min_work=min_work).evaluate(sims, genomes, 6.0, record)
        assert len(got) == len(expected)
        for g, e in zip(got, expected, strict=True):
            assert_same(g, e)


def test_graph_populations_cross_to_ray_as_their_node_lists(local_ray):
    from gacar.strategies.neat_graph import mlp_as_graph

    sims, genomes = _panel_and_genomes(12)
    graphs = Graphs([mlp_as_graph(g) for g in genomes])
    expected = evaluate_panel(sims, graphs, 6.0, record=Record(outputs=True))
    got = RayEvaluator(min_work=1).evaluate(sims, graphs, 6.0, Record(outputs=True))
    for g, e in zip(got, expected, strict=True):
        assert_same(g, e)


def test_a_worker_that_dies_is_retried_and_gives_the_same_bits(local_ray, tmp_path):
    flag = str(tmp_path / "die-once")
    open(flag, "w").close()

    def dies_once(*args):  # pickled by value: a closure over the flag's path
        try:
            os.remove(flag)  # only one task (of tiles running at once) can remove it
        except FileNotFoundError:
            return drive_tile(*args)
        os._exit(1)  # the worker process dies mid-task

    sims, genomes = _panel_and_genomes()
    expected = evaluate_panel(sims, genomes, 6.0)
    got = RayEvaluator(min_work=1, work=dies_once).evaluate(sims, genomes, 6.0)
    assert not os.path.exists(flag)  # a task did die
    for g, e in zip(got, expected, strict=True):
        assert_same(g, e)


def _stored(run):
    return [replace(g, stats=replace(g.stats, seconds=0.0)) for g in run.generations]


def _assert_same_records(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.stats == y.stats
        np.testing.assert_array_equal(x.genomes, y.genomes, strict=True)
        np.testing.assert_array_equal(x.fitness, y.fitness, strict=True)
        assert x.terrain_seeds == y.terrain_seeds
        assert x.rng_state == y.rng_state and x.lifetime_state == y.lifetime_state
        for name in x.measurements:
            np.testing.assert_array_equal(x.measurements[name], y.measurements[name])
        for name in ("output_codes", "output_lengths"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name))


TRAIN = [
    "train", "--quiet", "--population", "12", "--roads", "5", "--candidates", "100",
    "--terrain-seed", "1", "--terrains", "2", "--validation-terrains", "2",
    "--validation-candidates", "3", "--record-outputs",
]  # fmt: skip


def test_training_on_ray_writes_the_local_run_file_records(local_ray, tmp_path, capsys):
    assert main([*TRAIN, "--generations", "3", "--out", str(tmp_path / "local")]) == 0
    ray_args = ["--backend", "ray", "--out", str(tmp_path / "ray")]
    assert main([*TRAIN, "--generations", "2", *ray_args]) == 0
    # resumed on Ray, as a local run can be: the same records as the uninterrupted run
    assert main(["train", "--quiet", "--resume", str(tmp_path / "ray"), "--generations", "3",
                 "--backend", "ray"]) == 0  # fmt: skip
    local, on_ray = load_run(tmp_path / "local"), load_run(tmp_path / "ray")
    _assert_same_records(_stored(local), _stored(on_ray))
    exported = [load_network(tmp_path / name / "best_network.json") for name in ("local", "ray")]
    np.testing.assert_array_equal(exported[0].genome, exported[1].genome, strict=True)
    assert {**exported[0].meta, "run": ""} == {**exported[1].meta, "run": ""}
    capsys.readouterr()


def test_the_test_system_on_ray_is_the_local_report(local_ray):
    genome = np.random.default_rng(2).uniform(-1, 1, 47).astype(np.float32)
    settings = {"terrains": 6, "roads": 5, "candidates": 50, "max_time": 20.0}
    expected = test_network(genome, (6, 5, 2), **settings).to_dict()
    got = test_network(genome, (6, 5, 2), **settings, evaluator=RayEvaluator(min_work=1))
    assert got.to_dict() == expected


def test_an_unreachable_cluster_is_one_line_and_exit_2(tmp_path):
    """In a fresh process (this one's Ray is already up): a new run writes nothing, a
    resumed one leaves its run file as it was."""
    run = tmp_path / "run"
    assert main([*TRAIN, "--generations", "1", "--out", str(run)]) == 0
    before = (run / "run.msgpack").read_bytes()
    dead = ["--backend", "ray", "--ray-address", "127.0.0.1:9"]
    for argv in (
        [*TRAIN, "--generations", "1", "--out", str(tmp_path / "new"), *dead],
        ["train", "--quiet", "--resume", str(run), "--generations", "2", *dead],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "gacar.cli", *argv],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "Ray cluster at 127.0.0.1:9" in lines[0], done.stderr
        assert "Traceback" not in done.stderr
    assert not (tmp_path / "new").exists()
    assert (run / "run.msgpack").read_bytes() == before


def test_a_cluster_that_fails_a_generation_stops_the_run_keeping_what_finished(
    local_ray, tmp_path, capsys, monkeypatch
):
    from gacar.commands import train as train_command

    run, whole = tmp_path / "run", tmp_path / "whole"
    assert main([*TRAIN, "--generations", "3", "--out", str(whole)]) == 0
    assert main([*TRAIN, "--generations", "2", "--out", str(run)]) == 0
    capsys.readouterr()

    def always_dies(*args):
        os._exit(1)

    monkeypatch.setattr(
        train_command,
        "evaluator_from_args",
        lambda args: RayEvaluator(max_retries=0, work=always_dies),
    )
    resume = ["train", "--quiet", "--resume", str(run), "--generations", "3"]
    assert main([*resume, "--backend", "ray"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "the Ray cluster failed a batch" in lines[0], lines
    assert "2 finished generations" in lines[0] and "--resume" in lines[0]
    assert len(load_run(run).generations) == 2
    monkeypatch.undo()
    assert main(resume) == 0  # resumed locally: the uninterrupted run's records
    _assert_same_records(_stored(load_run(whole)), _stored(load_run(run)))
    capsys.readouterr()
