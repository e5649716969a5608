"""Training on several terrains, validation-picked networks, and the test system's baseline."""

from __future__ import annotations

import json
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import gacar
from gacar.cli import main
from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.network_file import load_network
from gacar.roads import (
    TEST_TERRAINS,
    test_seeds,
    training_seed_range,
    training_seeds,
    validation_seeds,
)
from gacar.runs.codec import RunFileError, RunWriter, pack
from gacar.runs.folder import RunRecorder
from gacar.runs.load import load_run
from gacar.sensors import PAPER_RAYS
from gacar.simulator import Simulator, evaluate_panel
from gacar.terrain import generate_terrain
from gacar.test_system import hand_written_driver, test_controller, test_network
from gacar.trainer import Trainer, train

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

ROADS = TerrainSettings(seed=3, roads=5, candidates=100)
PANEL = TrainConfig(
    generations=5,
    terrain=ROADS,
    terrains=3,
    new_terrains_every=2,
    validation_terrains=4,
    validation_candidates=2,
    ga=GAConfig(population=16),
    lifetime=LifetimeSettings(initial=6.0, step=2.0, patience=2),
)


def _tracks(seeds, roads=5):
    return [generate_terrain(s, roads=roads, candidates=100).track() for s in seeds]


def test_a_panel_call_equals_one_call_per_track_whatever_the_threads():
    simulators = [Simulator(t) for t in _tracks([0, 1, 2])]
    genomes = np.random.default_rng(1).uniform(-1, 1, (40, 47)).astype(np.float32)
    for threads in (1, 2, None):
        panel = evaluate_panel(simulators, genomes, 20.0, threads=threads)
        for simulator, evaluation in zip(simulators, panel, strict=True):
            alone = simulator.evaluate(genomes, 20.0, threads=1)
            for name in gacar.MEASUREMENTS:
                np.testing.assert_array_equal(getattr(evaluation, name), getattr(alone, name))
    assert not np.array_equal(panel[0].distance, panel[1].distance)


def test_a_panel_refuses_bad_input():
    simulator = Simulator(_tracks([0])[0])
    with pytest.raises(ValueError, match="at least one"):
        evaluate_panel([], np.zeros((2, 47), np.float32))
    with pytest.raises(ValueError, match="finite"):
        evaluate_panel([simulator], np.full((2, 47), np.nan, np.float32))
    other = Simulator(_tracks([0])[0], layers=(6, 3, 2))
    with pytest.raises(ValueError, match="same layers"):
        evaluate_panel([simulator, other], np.zeros((2, 47), np.float32))


def test_training_validation_and_test_seeds_never_meet():
    config = TrainConfig()
    training = {
        s
        for g in range(config.generations)
        for s in training_seeds(config.terrain.seed, config.terrains, config.new_terrains_every, g)
    }
    rotating = {s for g in range(500) for s in training_seeds(0, 4, 1, g)}
    validation = set(validation_seeds(0, 1000, training_seed_range(0)))
    tests = set(test_seeds(0, TEST_TERRAINS))
    assert len(validation) == 1000 and len(tests) == TEST_TERRAINS
    assert training == set(range(config.generations))
    assert not (validation & training or validation & rotating or validation & tests)
    assert not (tests & training or tests & rotating)


def test_validation_seeds_skip_a_seed_they_would_share():
    first = validation_seeds(0, 3, range(0))
    shifted = validation_seeds(0, 3, range(first[0], first[0] + 1))
    assert shifted[:2] == first[1:] and first[0] not in shifted


def test_training_panels_are_renewed_every_n_generations():
    assert training_seeds(5, 3, 0, 99) == [5, 6, 7]
    assert training_seeds(5, 3, 2, 0) == training_seeds(5, 3, 2, 1) == [5, 6, 7]
    assert training_seeds(5, 3, 2, 2) == [8, 9, 10]


def test_a_panel_run_is_fixed_by_its_seed_whatever_the_threads():
    runs = [train(replace(PANEL, threads=t)) for t in (1, 2, None)]
    for other in runs[1:]:
        assert other.history == runs[0].history
        np.testing.assert_array_equal(other.genomes, runs[0].genomes)
        np.testing.assert_array_equal(other.best_genome, runs[0].best_genome)
    assert runs[0].history[0].validation is not None


def test_resuming_a_panel_run_writes_the_uninterrupted_file(tmp_path):
    def record(config, folder, resume=False):
        if resume:
            trainer = Trainer.resume(load_run(folder), config.generations)
        else:
            trainer = Trainer(config)
        recorder = RunRecorder(trainer, folder / "run.msgpack", resume=resume)
        trainer.run([recorder])
        recorder.close()
        return trainer

    whole = record(PANEL, tmp_path / "whole")
    (tmp_path / "cut").mkdir()
    record(replace(PANEL, generations=3), tmp_path / "cut")
    resumed = record(PANEL, tmp_path / "cut", resume=True)
    a, b = load_run(tmp_path / "whole"), load_run(tmp_path / "cut")
    assert [g.stats for g in a.generations] == [g.stats for g in b.generations]
    for x, y in zip(a.generations, b.generations, strict=True):
        np.testing.assert_array_equal(x.genomes, y.genomes)
        assert x.terrain_seeds == y.terrain_seeds
        for name in gacar.MEASUREMENTS:
            np.testing.assert_array_equal(x.measurements[name], y.measurements[name])
    np.testing.assert_array_equal(whole.best_genome, resumed.best_genome)
    assert a.generations[2].terrain_seeds == (6, 7, 8)
    assert a.generations[0].measurements["alive_time"].shape == (3, 16)


def test_the_exported_network_is_the_best_validated_car(tmp_path):
    trainer = train(PANEL)
    scores = [s.validation for s in trainer.history]
    best = max(range(len(scores)), key=lambda g: (scores[g].key(), -g))
    assert trainer.best_generation == best
    # Drive the exported network on the validation terrains: its score is the recorded one.
    validator = trainer.validator
    again = validator.score(trainer.best_genome[None, :], np.zeros(1), [0])[0]
    assert again.key() == scores[best].key()


def test_a_run_on_several_terrains_drives_fresh_roads_better_than_one_on_one():
    settings = {"terrains": 30, "seed": 5, "roads": 8, "candidates": 200, "max_time": 60.0}
    base = TrainConfig(
        generations=14,
        terrain=TerrainSettings(seed=11, roads=8, candidates=200),
        validation_terrains=0,
        ga=GAConfig(population=40),
        lifetime=LifetimeSettings(initial=30.0, step=0.0),
        rays=PAPER_RAYS,  # measured with the paper's five rays
        layers=(6, 5, 2),
    )
    progress = {}
    for k in (1, 6):
        trainer = train(replace(base, terrains=k))
        progress[k] = test_network(trainer.best_genome, (6, 5, 2), **settings).mean_progress
    assert progress[6] > progress[1] + 0.15, progress


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"terrains": 0}, "terrains"),
        ({"terrains": 1001}, "terrains"),
        ({"new_terrains_every": -1}, "new_terrains_every"),
        ({"validation_terrains": 1001}, "validation_terrains"),
        ({"validation_terrains": -1}, "validation_terrains"),
        ({"validation_candidates": 0}, "validation_candidates"),
        ({"validation_candidates": 76}, "validation_candidates"),
        ({"panel_fitness": "median"}, "panel_fitness"),
        ({"terrains": 2.5}, "terrains"),
        ({"seed": -1}, "seed"),
        ({"seed": 2**4096}, "seed"),
    ],
)
def test_bad_panel_settings_are_value_errors_naming_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        TrainConfig(**change)


def test_the_paper_flag_is_the_single_road_experiment(tmp_path):
    from gacar.cli import build_parser
    from gacar.commands.train import config_from_args

    parser = build_parser
    args = parser().parse_args(["train", "--paper", "--mode", "efficiency"])
    config = config_from_args(args)
    assert config == TrainConfig.paper("efficiency")
    assert (config.terrains, config.generations, config.validation_terrains) == (1, 330, 0)
    assert config.lifetime == LifetimeSettings() != TrainConfig().lifetime
    assert TrainConfig().lifetime == LifetimeSettings(initial=30.0, step=0.0)
    assert config_from_args(parser().parse_args(["train"])) == TrainConfig()


def test_the_baseline_driver_matches_the_gym_env_driving_the_same_rule():
    report = test_controller(hand_written_driver, terrains=3, seed=2)
    for result in report.results:
        env = gym.make("gacar/Track-v0", terrain=generate_terrain(result.seed), max_time=120.0)
        observation, _ = env.reset(seed=0)
        done = False
        while not done:
            action = hand_written_driver(observation[None, :])[0]
            observation, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert result.completed and result.finish_time == pytest.approx(info["finish_time"])
    with pytest.raises(ValueError, match="shape"):
        test_controller(lambda obs: np.zeros((1, 3)), terrains=2)


def test_gacar_test_reports_the_network_beside_the_baseline(tmp_path, capsys):
    assert main(["train", "--quiet", "--generations", "2", "--population", "12", "--roads", "5",
                 "--candidates", "100", "--out", str(tmp_path)]) == 0  # fmt: skip
    capsys.readouterr()
    common = ["--terrains", "3", "--roads", "5", "--candidates", "100"]
    assert main(["test", str(tmp_path), *common]) == 0
    table = capsys.readouterr().out
    assert "baseline" in table and "hand-written driver" in table
    assert main(["test", str(tmp_path), *common, "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    alone = test_controller(hand_written_driver, terrains=3, roads=5, candidates=100)
    assert document["baseline"]["completion_rate"] == alone.completion_rate
    assert document["baseline"]["per_terrain"][0]["seed"] == document["per_terrain"][0]["seed"]
    assert main(["test", str(tmp_path), *common, "--json", "--no-baseline"]) == 0
    assert "baseline" not in json.loads(capsys.readouterr().out)


def test_the_run_folder_has_the_validation_chart_and_score(tmp_path):
    assert main(["train", "--quiet", "--generations", "2", "--population", "12", "--roads", "5",
                 "--candidates", "100", "--out", str(tmp_path)]) == 0  # fmt: skip
    assert (tmp_path / "validation.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((tmp_path / "summary.json").read_text())
    network = load_network(tmp_path / "best_network.json")
    assert network.meta["validation"] == summary["best_validation"]
    run = load_run(tmp_path)
    best = run.generation("best")
    np.testing.assert_array_equal(network.genome, best.genomes[best.stats.best_car])


def test_a_version_1_run_file_is_refused_with_one_clear_line(tmp_path):
    path = tmp_path / "run.msgpack"
    path.write_bytes(pack({"format": "gacar-run", "version": 1, "config": {}, "terrain": {}}))
    with pytest.raises(RunFileError, match=r"version 1 was written by gacar 0\.2 or older"):
        load_run(path)


def test_a_record_whose_seeds_are_not_its_configs_is_refused(tmp_path):
    trainer = train(replace(PANEL, generations=1))
    path = tmp_path / "run.msgpack"
    recorder = RunRecorder(Trainer(PANEL), path)
    recorder.close()
    from gacar.runs.schema import generation_record

    generation = Trainer(PANEL).step()
    record = generation_record(generation)
    record["terrain_seeds"] = [7, 8, 9]
    with RunWriter(path) as writer:
        writer.append(record)
    with pytest.raises(RunFileError, match="terrain_seeds"):
        load_run(path)
    assert trainer.history
