"""The evaluator seam without Ray: chunked evaluations merge to one call's bits, the
tiles cover every drive once, and ``--backend ray`` without Ray is one line, exit 2."""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest
from same_bits import assert_same

import gacar
from gacar.cli import main
from gacar.evaluators import LocalEvaluator, concatenate, make_evaluator, tiles
from gacar.simulator import Record, Simulator, evaluate_panel


def test_chunks_concatenate_to_one_calls_bits_recordings_included():
    sims = [Simulator(gacar.generate_terrain(seed=s, roads=5).track()) for s in (1, 2)]
    genomes = np.random.default_rng(0).uniform(-1, 1, (23, sims[0].genome_size))
    genomes = genomes.astype(np.float32)
    record = Record(pose_every=7, outputs=True, rays=True)
    whole = evaluate_panel(sims, genomes, 6.0, record=record)
    for bounds in ([0, 23], [0, 1, 23], [0, 5, 6, 17, 23]):
        parts = [
            evaluate_panel(sims, genomes[a:b], 6.0, record=record)
            for a, b in itertools.pairwise(bounds)
        ]
        for t, expected in enumerate(whole):
            assert_same(concatenate([p[t] for p in parts]), expected)
    assert_same(LocalEvaluator(1).evaluate(sims, genomes, 6.0, record)[1], whole[1])


@pytest.mark.parametrize(
    ("cars", "tracks", "target", "min_work"),
    [(1, 1, 8, 32), (75, 1, 8, 32), (75, 3, 8, 1), (1, 1000, 8, 32), (5000, 4, 16, 64)],
)
def test_tiles_cover_every_drive_once(cars, tracks, target, min_work):
    car_ranges, track_ranges = tiles(cars, tracks, target, min_work)
    assert len(car_ranges) * len(track_ranges) <= max(target, 1)
    for ranges, n in ((car_ranges, cars), (track_ranges, tracks)):
        assert ranges[0][0] == 0 and ranges[-1][1] == n
        assert all(a < b for a, b in ranges)
        assert all(b == c for (_, b), (c, _) in itertools.pairwise(ranges))


def test_backend_ray_without_ray_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    args = ["train", "--quiet", "--generations", "1", "--population", "4", "--roads", "5"]
    assert main([*args, "--candidates", "10", "--out", str(tmp_path / "local")]) == 0
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    capsys.readouterr()
    for argv in (
        [*args, "--out", str(tmp_path / "run"), "--backend", "ray"],
        ["test", str(tmp_path / "local"), "--terrains", "2", "--backend", "ray"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and 'pip install "gacar[ray]"' in err[0], err
    assert not (tmp_path / "run").exists()


def test_bad_backend_options_are_refused():
    with pytest.raises(gacar.GacarError, match="--ray-address needs --backend ray"):
        make_evaluator("local", "127.0.0.1:1")
    with pytest.raises(gacar.GacarError, match="backend must be one of"):
        make_evaluator("spark")


def test_a_cluster_without_live_workers_is_an_error_not_a_wait_for_ever():
    from gacar.evaluators import EvaluatorError, RayEvaluator

    class NoWorkers:  # what Ray answers once every worker node is gone
        def wait(self, pending, num_returns, timeout):
            return [], pending

        def nodes(self):
            return [{"Alive": False, "Resources": {"CPU": 2.0}}, {"Alive": True, "Resources": {}}]

    evaluator = object.__new__(RayEvaluator)
    evaluator._ray = NoWorkers()
    with pytest.raises(EvaluatorError, match="no live worker node left"):
        evaluator._wait(["a task"], poll=0.0)
