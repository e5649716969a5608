"""Behaviour cloning (gacar.imitation, _core.fit_mlp / mlp_outputs): a network fitted to a
hand-written driver drives like it, the fit is deterministic, a run that imitates starts
from the fitted network, records what it imitated and resumes without fitting again."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from small_runs import SMALL, same_networks

import gacar.trainer
from gacar import _core
from gacar.cli import main
from gacar.config import RULES_RUN, TrainConfig
from gacar.ga import GAConfig
from gacar.imitation import RULE_TEACHERS, TEACHERS, clone_driver, first_population, teacher_of
from gacar.networks import DEFAULT_LAYERS
from gacar.roads import seeded_terrain
from gacar.rules import RULE_LAYERS, RuleSettings, road_track, rule_sensors
from gacar.runs.load import load_run
from gacar.test_system import hand_written_driver, test_controller, test_network
from gacar.trainer import Trainer

#: Fits networks and trains runs: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: Short roads for the fits here: 5 tiles, drawn from seeds 100, 101, ...
ROADS = 5
SENSORS = rule_sensors(None)


def tracks(count: int, rules: RuleSettings | None = None) -> list[_core.Track]:
    return [road_track(seeded_terrain(100 + k, ROADS, 0.5, 100), rules) for k in range(count)]


@pytest.fixture(scope="module")
def clone() -> np.ndarray:
    return clone_driver(hand_written_driver, tracks(4), DEFAULT_LAYERS, SENSORS, 7, 60.0)


def test_a_network_fitted_to_the_hand_written_driver_drives_as_it_does(clone):
    roads = {"terrains": 10, "seed": 3, "roads": ROADS}
    teacher = test_controller(hand_written_driver, **roads)
    student = test_network(clone, DEFAULT_LAYERS, **roads)
    assert teacher.completion_rate == 1.0
    assert student.completion_rate >= 0.9  # unseen roads, never driven while fitting
    random = np.random.default_rng(0).uniform(-1, 1, clone.shape).astype(np.float32)
    assert test_network(random, DEFAULT_LAYERS, **roads).completion_rate < 0.5


def test_the_fitted_network_gives_the_teachers_commands(clone):
    track = tracks(1)[0]
    seen = []
    from gacar.batch import BatchSim

    sim = BatchSim(track, 1, sensors=SENSORS, max_time=60.0)
    observation = sim.reset()
    for _ in range(500):
        seen.append(observation[0].copy())
        observation, _, done = sim.step(hand_written_driver(observation))
        if done[0]:
            break
    rows = np.array(seen, dtype=np.float32)
    error = _core.mlp_outputs(list(DEFAULT_LAYERS), clone, rows) - hand_written_driver(rows)
    assert float(np.mean(error**2)) < 0.02


def test_a_fit_is_deterministic_and_follows_the_seed(clone):
    again = clone_driver(hand_written_driver, tracks(4), DEFAULT_LAYERS, SENSORS, 7, 60.0)
    assert again.tobytes() == clone.tobytes()
    other = clone_driver(hand_written_driver, tracks(4), DEFAULT_LAYERS, SENSORS, 8, 60.0)
    assert other.tobytes() != clone.tobytes()


@pytest.mark.parametrize("teacher", sorted(RULE_TEACHERS))
def test_the_rule_teachers_are_cloned_with_the_rule_channels(teacher):
    rules = RuleSettings()
    genome = clone_driver(
        TEACHERS[teacher], tracks(2, rules), RULE_LAYERS, rule_sensors(rules), 1, 60.0
    )
    assert genome.shape == (_core.genome_size(list(RULE_LAYERS)),)
    assert np.isfinite(genome).all()


def test_the_first_population_is_the_start_and_its_mutants(clone):
    ga = GAConfig(population=9, mutation_rate=0.2, mutation_scale=0.5)
    population = first_population(clone, ga, np.random.default_rng(1))
    assert population.shape == (9, clone.size) and population.dtype == np.float32
    assert population[0].tobytes() == clone.tobytes()
    changed = population[1:] != clone
    assert changed.any(axis=1).all()  # every mutant differs somewhere
    assert np.abs(population[1:] - clone).max() <= 0.5 + 1e-6


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda g, x, y: _core.mlp_outputs([6, 5, 2], g.astype(np.float64), x), "float32"),
        (lambda g, x, y: _core.mlp_outputs([6, 5, 2], g[:-1], x), "genome must hold 47"),
        (lambda g, x, y: _core.mlp_outputs([6, 5, 2], g, x[:, :5].copy()), "shape (N, 6)"),
        (lambda g, x, y: _core.fit_mlp([6, 5, 2], g, x, y[:1], 1, 8, 0.01), "targets"),
        (lambda g, x, y: _core.fit_mlp([6, 5, 2], g, x, y, 0, 8, 0.01), "epochs"),
        (lambda g, x, y: _core.fit_mlp([6, 5, 2], g, x, y, 1, 0, 0.01), "batch"),
        (lambda g, x, y: _core.fit_mlp([6, 5, 2], g, x, y, 1, 8, 0.0), "learning_rate"),
        (lambda g, x, y: _core.fit_mlp([6, 5, 2], g, x, y * np.nan, 1, 8, 0.01), "finite"),
    ],
)
def test_bad_fits_are_refused_by_name(clone, call, message):
    rows = np.full((4, 6), 0.5, dtype=np.float32)
    targets = np.zeros((4, 2), dtype=np.float32)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call(clone, rows, targets)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"imitate": "the_stig"},
            "imitate .* must be one of 'hand_written', 'rule_following', 'tuned_rule_following'",
        ),
        ({"imitate": "rule_following"}, "'rule_following' reads the rule channels"),
        ({"imitate": "tuned_rule_following"}, "'tuned_rule_following' reads the rule channels"),
        ({"imitate": "hand_written", "strategy": "neat"}, "grows its own networks"),
    ],
)
def test_bad_imitation_settings_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig(**changes)


def test_only_a_run_that_imitates_names_its_teacher_in_the_header():
    assert "imitate" not in TrainConfig().to_dict()
    assert TrainConfig.with_rules().imitate == RULES_RUN["imitate"] == "tuned_rule_following"
    config = TrainConfig(imitate="hand_written")
    assert config.to_dict()["imitate"] == "hand_written"
    assert TrainConfig.from_dict(config.to_dict()) == config


@pytest.fixture
def few_roads(monkeypatch: pytest.MonkeyPatch) -> None:
    """Runs that imitate fit on 3 training roads instead of gacar.imitation.ROADS."""
    monkeypatch.setattr(gacar.trainer, "IMITATION_ROADS", 3)


def test_a_run_that_imitates_starts_from_the_fitted_network(few_roads):
    config = replace(SMALL, imitate="hand_written", generations=1)
    trainer = Trainer(config)
    seeds = range(config.terrain.seed, config.terrain.seed + 3)
    terrains = [seeded_terrain(s, 5, config.terrain.straight_ratio, 100) for s in seeds]
    # A new run's cars sense nine rays: the teacher reads the paper's five among them.
    teacher = teacher_of("hand_written", config.rays)
    fitted = clone_driver(
        teacher, [road_track(t, None) for t in terrains], (10, 5, 2), config.sensors,
        config.seed, 120.0,
    )  # fmt: skip
    assert trainer.genomes[0].tobytes() == fitted.tobytes()
    imitating = trainer.step().stats.validation
    plain = Trainer(replace(config, imitate=None)).step().stats.validation
    assert imitating.completed > plain.completed  # its cars already reach the end


def test_cmaes_starts_its_mean_at_the_fitted_network(few_roads):
    # A small step size keeps the samples near the mean: the fitted network's drivers.
    config = replace(SMALL, imitate="hand_written", strategy="cmaes", generations=1,
                     cmaes_sigma=0.02)  # fmt: skip
    imitating = Trainer(config).step().stats.validation
    plain = Trainer(replace(config, imitate=None)).step().stats.validation
    assert imitating.completed > plain.completed


def test_a_resumed_imitating_run_equals_the_whole_one_without_fitting_again(
    few_roads, tmp_path, monkeypatch
):
    small = ["--quiet", "--population", "12", "--roads", "5", "--candidates", "100",
             "--validation-terrains", "2", "--lifetime", "6",
             "--imitate", "hand_written"]  # fmt: skip
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main(["train", *small, "--generations", "3", "--out", str(whole)]) == 0
    assert main(["train", *small, "--generations", "2", "--out", str(part)]) == 0

    def refit(*args: object) -> None:
        raise AssertionError("a resumed run fitted its teacher again")

    monkeypatch.setattr(gacar.trainer, "clone_driver", refit)
    assert main(["train", "--quiet", "--resume", str(part), "--generations", "3"]) == 0
    a, b = load_run(whole), load_run(part)
    assert a.config.imitate == b.config.imitate == "hand_written"
    assert len(a.generations) == len(b.generations) == 3
    for x, y in zip(a.generations, b.generations, strict=True):
        assert same_networks(x.genomes, y.genomes)
        assert x.fitness.tobytes() == y.fitness.tobytes()


def test_the_cli_imitates_none_on_request(few_roads, tmp_path):
    out = tmp_path / "run"
    small = ["--population", "12", "--roads", "5", "--candidates", "100", "--lifetime", "6",
             "--validation-terrains", "1", "--generations", "1"]  # fmt: skip
    command = ["train", "--quiet", "--rules", "--imitate", "none", *small, "--out", str(out)]
    assert main(command) == 0
    assert load_run(out).config.imitate is None
