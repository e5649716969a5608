"""Training under each search strategy (``TrainConfig.strategy``): the paper's GA as it
always was, CMA-ES and NEAT through the same loop, run files and ``--resume`` bit for
bit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from small_runs import CMAES, NEAT, SMALL, record, same_networks

from gacar.cli import main
from gacar.config import TrainConfig
from gacar.ga import GAConfig
from gacar.network_file import load_network
from gacar.runs import codec
from gacar.runs.folder import RunRecorder
from gacar.runs.load import load_run
from gacar.strategies.paper_ga import PaperGA
from gacar.trainer import Trainer, train

#: Trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"strategy": "pso"}, "strategy must be one of ga, cmaes, neat, got 'pso'"),
        ({"cmaes_sigma": 0.0}, "cmaes_sigma must be a positive number"),
        ({"cmaes_sigma": float("nan")}, "cmaes_sigma must be a positive number"),
        ({"strategy": "cmaes", "ga": GAConfig(population=1, elites=0)}, "at least 2"),
        ({"cmaes_sigma": 0.3}, "cmaes_sigma is for strategy 'cmaes', not 'ga'"),
    ],
)
def test_bad_strategy_settings_are_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        replace(SMALL, **changes)


def test_a_ga_config_dict_is_what_it_was_and_others_name_their_strategy():
    data = SMALL.to_dict()
    assert "strategy" not in data and "cmaes_sigma" not in data  # old headers unchanged
    assert TrainConfig.from_dict(data) == SMALL
    data = replace(CMAES, cmaes_sigma=0.3).to_dict()
    assert data["strategy"] == "cmaes" and data["cmaes_sigma"] == 0.3
    assert TrainConfig.from_dict(data) == replace(CMAES, cmaes_sigma=0.3)


def test_the_paper_ga_strategy_is_the_ga_bit_for_bit():
    config = SMALL.ga
    rng = np.random.default_rng(7)
    strategy = PaperGA(config, (6, 5, 2), np.random.default_rng(7))
    genomes = config.random_population(rng, 47)
    for round_ in range(3):
        saved = PaperGA.from_state(strategy.state())
        np.testing.assert_array_equal(strategy.ask(), genomes)
        np.testing.assert_array_equal(saved.ask(), genomes)
        fitness = np.arange(len(genomes), dtype=np.float64) * (round_ + 1) % 5
        genomes, _ = config.next_generation(genomes, fitness, rng)
        strategy.tell(fitness)
        saved.tell(fitness)
        np.testing.assert_array_equal(saved.genomes, strategy.genomes)


def test_cmaes_trains_through_the_same_loop_and_differs_from_the_ga():
    ga, cmaes = train(SMALL), train(CMAES)
    assert len(cmaes.history) == SMALL.generations
    assert cmaes.genomes.shape == ga.genomes.shape and cmaes.genomes.dtype == np.float32
    assert not np.array_equal(cmaes.genomes, ga.genomes)
    again = train(replace(CMAES, threads=1))
    assert again.history == cmaes.history  # seeded: the threads change nothing
    np.testing.assert_array_equal(again.best_genome, cmaes.best_genome)
    assert all(s.validation is not None for s in cmaes.history)


@pytest.mark.parametrize("config", [SMALL, CMAES, NEAT], ids=["ga", "cmaes", "neat"])
def test_resume_gives_the_uninterrupted_run_record_for_record(tmp_path, config):
    record(config, tmp_path / "whole.msgpack")
    record(replace(config, generations=2), tmp_path / "cut.msgpack")
    resumed = Trainer.resume(load_run(tmp_path / "cut.msgpack"), generations=config.generations)
    recorder = RunRecorder(resumed, tmp_path / "cut.msgpack", resume=True)
    resumed.run([recorder])
    recorder.close()
    whole, cut = load_run(tmp_path / "whole.msgpack"), load_run(tmp_path / "cut.msgpack")
    assert len(cut.generations) == config.generations
    for a, b in zip(whole.generations, cut.generations, strict=True):
        assert a.stats == b.stats
        assert same_networks(a.genomes, b.genomes)
        np.testing.assert_array_equal(a.fitness, b.fitness)
        assert (a.strategy_state is None) == (config.strategy == "ga")
        if a.strategy_state is not None:
            assert codec.pack(a.strategy_state) == codec.pack(b.strategy_state)


def test_gacar_train_strategy_cmaes_exports_its_best_network(tmp_path, capsys):
    args = ["train", "--quiet", "--generations", "3", "--population", "10", "--roads", "5",
            "--candidates", "100", "--terrain-seed", "1", "--strategy", "cmaes",
            "--cmaes-sigma", "0.4", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    run = load_run(tmp_path)
    assert run.config.strategy == "cmaes" and run.config.cmaes_sigma == 0.4
    best = run.generation("best")
    network = load_network(tmp_path / "best_network.json")
    np.testing.assert_array_equal(network.genome, best.genomes[best.stats.best_car])
    assert main(["train", "--quiet", "--resume", str(tmp_path), "--generations", "4"]) == 0
    assert len(load_run(tmp_path).generations) == 4
    before = (tmp_path / "run.msgpack").read_bytes()
    capsys.readouterr()
    assert main(["train", "--quiet", "--resume", str(tmp_path), "--generations", "3"]) == 0
    assert "already holds 4 generations (--generations 3): nothing to train" in (
        capsys.readouterr().out
    )
    assert (tmp_path / "run.msgpack").read_bytes() == before
    assert main([*args[:-1], str(tmp_path / "y"), "--strategy", "ga"]) == 2
    assert "--cmaes-sigma is the step size of --strategy cmaes" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main([*args[:-1], str(tmp_path / "x"), "--strategy", "pso"])
    assert exit_.value.code == 2
    assert "invalid choice: 'pso'" in capsys.readouterr().err


@pytest.mark.parametrize("config", [CMAES, NEAT], ids=["cmaes", "neat"])
def test_a_strategy_run_goes_through_json_and_back_and_still_resumes(tmp_path, config):
    from gacar.runs.json_form import json_to_msgpack, msgpack_to_json

    record(replace(config, generations=2), tmp_path / "run.msgpack")
    assert msgpack_to_json(tmp_path / "run.msgpack", tmp_path / "run.json") == 2
    assert json_to_msgpack(tmp_path / "run.json", tmp_path / "back.msgpack") == 2
    a = Trainer.resume(load_run(tmp_path / "run.msgpack"), generations=4)
    b = Trainer.resume(load_run(tmp_path / "back.msgpack"), generations=4)
    a.run()
    b.run()
    assert a.history[2:] == b.history[2:]
    assert same_networks(a.genomes, b.genomes)


def test_portable_states_hold_no_number_json_lacks_and_come_back_as_they_were():
    from gacar.strategies import portable, restored

    state = {
        "a": [1.0, float("inf"), (float("-inf"), 2)],
        "b": {"c": float("nan"), "n": np.float64("-inf")},
        "d": "x",
    }
    text = __import__("json").dumps(portable(state), allow_nan=False)
    back = restored(__import__("json").loads(text))
    assert back["a"][:2] == [1.0, float("inf")] and back["a"][2] == [float("-inf"), 2]
    assert np.isnan(back["b"]["c"]) and back["b"]["n"] == float("-inf") and back["d"] == "x"


def test_a_damaged_cmaes_state_is_one_error_on_resume(tmp_path):
    from gacar.errors import GacarError

    record(replace(CMAES, generations=2), tmp_path / "run.msgpack")
    run = load_run(tmp_path / "run.msgpack")
    del run.generations[-1].strategy_state["parts"]
    with pytest.raises(GacarError, match="generation 1's cmaes state is damaged"):
        Trainer.resume(run, generations=3)
