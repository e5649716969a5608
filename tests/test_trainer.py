"""The training loop, its config, its output folder and ``gacar train`` / ``gacar plot``."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from itertools import pairwise

import numpy as np
import pytest

from gacar import STEPS_PER_SECOND
from gacar.cli import main
from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig, elite_indices
from gacar.network_file import load_network
from gacar.runs.load import load_run
from gacar.simulator import Record, Simulator
from gacar.trainer import Trainer, train

#: Trains runs and starts gacar in subprocesses: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

SMALL = TrainConfig(
    generations=6,
    terrain=TerrainSettings(seed=1, roads=5, candidates=100),
    ga=GAConfig(population=20),
    lifetime=LifetimeSettings(initial=4.0, step=2.0, patience=2),
)


def test_a_run_is_fixed_by_its_seed_whatever_the_threads():
    a = train(SMALL)
    b = train(replace(SMALL, threads=1))
    assert [s.max_fitness for s in a.history] == [s.max_fitness for s in b.history]
    np.testing.assert_array_equal(a.genomes, b.genomes)
    c = train(replace(SMALL, seed=1))
    assert not np.array_equal(a.genomes, c.genomes)


def test_elites_keep_their_fitness_while_the_lifetime_stays_and_stats_are_consistent():
    """What is promised (ga.py, lifetime.py): the elites pass into the next generation
    unchanged, so on the same terrains for the same lifetime they score the same and the
    best fitness cannot fall. Once the lifetime grows an elite may crash later in its
    longer life, so across a growth nothing is promised (and this run has growths)."""
    trainer = Trainer(replace(SMALL, generations=12, new_terrains_every=0))
    generations = []
    trainer.run([lambda t, g: generations.append(g)])
    elites = trainer.config.ga.elites
    steady = 0
    for before, after in pairwise(generations):
        kept = elite_indices(before.fitness, elites)
        np.testing.assert_array_equal(
            after.genomes[:elites].view(np.uint32), before.genomes[kept].view(np.uint32)
        )
        if (before.stats.lifetime, before.terrain_seeds) == (
            after.stats.lifetime,
            after.terrain_seeds,
        ):
            steady += 1
            np.testing.assert_array_equal(after.fitness[:elites], before.fitness[kept])
            assert after.stats.max_fitness >= before.stats.max_fitness
    lifetimes = [g.stats.lifetime for g in generations]
    assert len(set(lifetimes)) > 1 and steady >= 5, lifetimes
    maxima = [s.max_fitness for s in trainer.history]
    for g in generations:
        assert g.stats.max_fitness == g.fitness.max()
        assert g.stats.mean_fitness == pytest.approx(g.fitness.mean())
        assert g.stats.agent_steps == sum(e.agent_steps for e in g.evaluations)
        assert all(np.all(e.alive_time <= g.stats.lifetime) for e in g.evaluations)
        per_terrain = np.stack([trainer.fitness(e.measurements()) for e in g.evaluations])
        np.testing.assert_array_equal(g.fitness, per_terrain.mean(axis=0))
        assert g.stats.crashed == sum(int(e.crashed.sum()) for e in g.evaluations)
    assert trainer.best_fitness == max(maxima)


def test_the_lifetime_grows_when_the_max_fitness_stalls():
    # A fitness that is zero for every car never rises after generation 0.
    config = replace(SMALL, generations=7, fitness="displacement=0")
    trainer = train(config)
    assert [s.lifetime for s in trainer.history] == [4.0, 4.0, 4.0, 6.0, 6.0, 8.0, 8.0]


def test_efficiency_mode_uses_the_mid_track_finish():
    trainer = Trainer(replace(SMALL, mode="efficiency"))
    assert all(s.track.finish is not None for s in trainer.simulators(0))
    assert all(s.track.finish is None for s in Trainer(SMALL).simulators(0))


def _crossing_step(poses: np.ndarray, line: np.ndarray) -> int:
    """The first step (counted from 1) whose move, from one recorded centre to the next,
    crosses the segment ``line``; -1 if none does."""
    (ax, ay), (bx, by) = line[:2], line[2:]

    def side(px, py, qx, qy, rx, ry):
        return np.sign((qx - px) * (ry - py) - (qy - py) * (rx - px))

    for k, ((x0, y0), (x1, y1)) in enumerate(pairwise(poses.astype(np.float64))):
        if side(x0, y0, x1, y1, ax, ay) != side(x0, y0, x1, y1, bx, by) and side(
            ax, ay, bx, by, x0, y0
        ) != side(ax, ay, bx, by, x1, y1):
            return k + 1
    return -1


def test_efficiency_mode_scores_a_car_removed_at_the_mid_line_5000_over_its_time():
    """Mode 2 end to end, through the trainer's own evaluation: a car that reaches the
    mid-track line is removed there and scores its checkpoints + 5000 / seconds; the time
    is found here from the same drive on the whole road, where the line does not stop it."""
    config = TrainConfig.paper(
        "efficiency",
        generations=1,
        terrain=TerrainSettings(seed=0, roads=6, straight_ratio=1.0, candidates=20),
        ga=GAConfig(population=3),
        lifetime=LifetimeSettings(initial=30.0, step=0.0),
    )
    trainer = Trainer(config)
    straight = np.zeros(trainer.genomes.shape[1], np.float32)
    straight[-2] = np.arctanh(0.99)  # full throttle, no steer: down the straight road
    standing = np.zeros_like(straight)
    crasher = straight.copy()
    crasher[-2:] = np.arctanh([0.5, 0.9])
    trainer.genomes = np.stack([straight, standing, crasher])
    generation = trainer.step()
    evaluation = generation.evaluations[0]

    whole_road = trainer.terrain.track()
    mid = trainer.simulators(0)[0].track.finish
    assert mid is not None and 0 < mid < len(whole_road.scores) - 1
    free = Simulator(whole_road).evaluate(straight[None], 30.0, record=Record(pose_every=1))
    assert free.checkpoints_passed[0] > mid + 1  # unstopped, it drives past the line
    step = _crossing_step(free.poses[0, : free.pose_lengths[0], :2], whole_road.checkpoints[mid])
    assert step > 0
    seconds = step / STEPS_PER_SECOND
    assert evaluation.alive_time[0] == pytest.approx(seconds)  # removed at the line
    assert evaluation.checkpoints_passed[0] == mid + 1 and not evaluation.crashed[0]
    expected = whole_road.scores[: mid + 1].sum() + 5000.0 / seconds
    assert generation.fitness[0] == pytest.approx(expected, rel=1e-12)
    # No finish, no bonus: the standing car scores nothing, the crasher its checkpoints - 10.
    assert not evaluation.crashed[1] and evaluation.checkpoints_passed[1] == 0
    assert generation.fitness[1] == 0.0
    assert evaluation.crashed[2] and evaluation.checkpoints_passed[2] <= mid
    passed = whole_road.scores[: evaluation.checkpoints_passed[2]].sum()
    assert generation.fitness[2] == pytest.approx(passed - 10.0, rel=1e-12)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"mode": "fast"}, "mode must be one of racing, consistency, efficiency"),
        ({"generations": 0}, "generations must be a whole number >= 1"),
        ({"seed": -1}, "seed must be"),
        ({"threads": 0}, "threads must be"),
        ({"layers": (6,)}, "layers must list 2 to"),
        ({"layers": (6, 2**40, 2)}, "layers must list 2 to"),
        ({"ga": GAConfig(population=10**6), "layers": (10, 500, 2)}, "at most 100,000,000 genes"),
        ({"fitness": "speed=1"}, "speed"),
    ],
)
def test_bad_configs_are_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        replace(SMALL, **changes)


def test_bad_lifetime_settings_are_refused():
    with pytest.raises(ValueError, match="initial"):
        LifetimeSettings(initial=0.0)


def test_config_round_trips_through_a_dict():
    config = replace(SMALL, fitness="checkpoint_score=1,crash=-3", threads=2)
    data = json.loads(json.dumps(config.to_dict()))
    assert TrainConfig.from_dict(data) == config
    with pytest.raises(ValueError, match="unknown keys: colour"):
        TrainConfig.from_dict({**data, "colour": "red"})
    with pytest.raises(ValueError, match="lacks 'ga'"):
        TrainConfig.from_dict({k: v for k, v in data.items() if k != "ga"})


def _train_args(tmp_path, *extra):
    return [
        "train", "--quiet", "--generations", "4", "--population", "12", "--roads", "5",
        "--candidates", "100", "--terrain-seed", "1", "--out", str(tmp_path), *extra,
    ]  # fmt: skip


def test_gacar_train_writes_the_run_folder(tmp_path, capsys):
    assert main(_train_args(tmp_path)) == 0
    assert "4 generations in" in capsys.readouterr().out
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("generations", "first_completed_generation", "final_lifetime",
                "min_finish_time", "wall_seconds"):  # fmt: skip
        assert key in summary
    assert summary["generations"] == 4
    run = load_run(tmp_path)
    assert len(run.generations) == 4
    assert run.generations[-1].stats.max_fitness == summary["best_fitness"]
    network = load_network(tmp_path / "best_network.json")
    assert network.layers == (10, 5, 2) and network.rays.count == 9  # a new run's nine rays
    best = run.generation("best")
    assert network.meta["fitness"] == best.fitness[best.stats.best_car]
    assert summary["best_fitness"] == max(g.stats.max_fitness for g in run.generations)
    for chart in ("fitness.png", "lifetime.png"):
        assert (tmp_path / chart).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_saved_best_network_is_the_best_genome(tmp_path):
    assert main(_train_args(tmp_path)) == 0
    trainer = train(load_run(tmp_path).config)
    network = load_network(tmp_path / "best_network.json")
    np.testing.assert_array_equal(network.genome, trainer.best_genome)


def test_gacar_plot_redraws_the_charts(tmp_path, capsys):
    assert main(_train_args(tmp_path / "run")) == 0
    assert main(["plot", str(tmp_path / "run"), "--out", str(tmp_path / "charts")]) == 0
    assert (tmp_path / "charts" / "fitness.png").exists()
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    assert "no such run file" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mode", "fast"], "invalid choice: 'fast'"),
        (["--generations", "many"], "invalid int value"),
        (["--population", "0"], "population must be"),
        (["--straight", "2"], "straight_ratio"),
        (["--wings"], "unrecognized arguments: --wings"),
    ],
)
def test_gacar_train_errors_are_one_line(tmp_path, capsys, args, message):
    try:
        code = main(_train_args(tmp_path, *args))
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_summary_marks_runs_without_finishers(tmp_path, capsys):
    # One second of life: at most 4 m from rest at 8 m/s², far short of 5 tiles of road.
    args = ("--generations", "2", "--lifetime", "1", "--lifetime-step", "0")
    assert main(_train_args(tmp_path, *args)) == 0
    run = load_run(tmp_path)
    assert [g.stats.finished for g in run.generations] == [0, 0]
    assert all(math.isnan(g.stats.min_finish_time) for g in run.generations)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["generations"] == 2
    assert summary["first_completed_generation"] is None
    assert summary["min_finish_time"] is None
    assert "no car finished a training road" in capsys.readouterr().out


def test_ctrl_c_stops_after_the_current_generation_and_keeps_the_run(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    command = [sys.executable, "-m", "gacar.cli", *_train_args(out, "--generations", "100000")]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if (out / "run.msgpack").exists() and (out / "run.msgpack").stat().st_size > 20_000:
            break
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "stopped early" in stdout and "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["generations"] == len(load_run(out).generations) >= 2
    assert (out / "best_network.json").exists()
