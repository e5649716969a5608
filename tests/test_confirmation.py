"""Confirmation terrains (``TrainConfig.confirmation_terrains``, ``gacar train
--confirmation-terrains``): a validated car that completed every validation road and would
become the run's best drives more held-out roads first, and is exported only if it
completes them all; the scores say so, run files and summaries keep it, a resumed run
equals the whole one, and a run without confirmation exports what it always did."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest

import gacar
from gacar.cli import build_parser, main
from gacar.commands.train import config_from_args
from gacar.config import LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.roads import test_seeds, training_seed_range, validation_seeds
from gacar.runs.load import load_run
from gacar.trainer import Trainer
from gacar.validation import ValidationScore

#: A small run whose cars complete its 5-tile validation roads within a few generations
#: (seed 0: first in generation 6, confirmed there).
SMALL = TrainConfig(
    generations=12,
    ga=GAConfig(population=12),
    terrain=TerrainSettings(roads=5, candidates=100),
    validation_terrains=2,
    confirmation_terrains=6,
    lifetime=LifetimeSettings(initial=4.0, step=2.0),
)
SMALL_RUN = ["train", "--quiet", "--population", "12", "--roads", "5", "--candidates", "100",
             "--validation-terrains", "2", "--confirmation-terrains", "6", "--lifetime", "4",
             "--lifetime-step", "2", "--generations", "8"]  # fmt: skip


def score(completed: float, time: float, confirmed: float | None = None) -> ValidationScore:
    return ValidationScore(0, 1.0, completed, completed, time, None, confirmed)


def test_a_car_that_completed_every_confirmation_road_outranks_faster_ones_that_did_not():
    passed = score(1.0, 50.0, 1.0)
    assert passed.key() > score(1.0, 40.0, 0.99).key()  # faster, crashed on one road
    assert passed.key() > score(1.0, 40.0).key()  # faster, never confirmed
    assert score(1.0, 40.0, 0.99).key() > score(0.9, 40.0).key()
    assert score(1.0, 40.0, 1.0).key() > passed.key()
    assert score(1.0, 40.0).if_confirmed() == score(1.0, 40.0, 1.0)


def test_without_confirmation_the_order_is_the_validations_alone():
    scores = [score(1.0, 50.0), score(1.0, 40.0), score(0.5, 30.0), score(0.5, 20.0)]
    plain = [(s.completed, s.progress, -s.finish_time) for s in scores]
    by_key = sorted(range(4), key=lambda k: scores[k].key())
    assert by_key == sorted(range(4), key=lambda k: plain[k]) == [2, 3, 0, 1]


def test_a_score_holds_confirmed_only_when_driven():
    data = score(1.0, 40.0).to_dict()
    assert "confirmed" not in data  # a score of a run before confirmation existed
    assert ValidationScore.from_dict(data, 12) == score(1.0, 40.0)
    confirmed = score(1.0, 40.0, 0.5)
    assert ValidationScore.from_dict(confirmed.to_dict(), 12) == confirmed
    for bad in (1.5, -0.1, "1", math.nan):
        with pytest.raises(ValueError, match="confirmed must be a share"):
            ValidationScore.from_dict({**data, "confirmed": bad}, 12)
    with pytest.raises(ValueError, match="only for a car that completed every validation"):
        ValidationScore.from_dict({**score(0.5, 40.0).to_dict(), "confirmed": 1.0}, 12)


def confirmed_exactly_when_it_could_become_the_best(history) -> None:
    """Each score was confirmed exactly when its car completed every validation road and
    completing every confirmation road would have made it the best so far."""
    best = None
    for stats in history:
        v = stats.validation
        could = v.completed == 1.0 and (
            best is None or (*v.if_confirmed().key(), -stats.generation) > best
        )
        assert (v.confirmed is not None) == could, stats.generation
        best = stats.rank() if best is None else max(best, stats.rank())


#: A run of one validation road: many of its validated cars complete it and crash on
#: some confirmation road (seed 2: generations 2 to 12, at 12.9 to 14.7 s on it), before
#: one completes them all (generation 13, 14.3 s).
ONE_ROAD = replace(
    SMALL,
    seed=2,
    generations=15,
    validation_terrains=1,
    lifetime=LifetimeSettings(15.0, step=0.0),
)


@pytest.fixture(scope="module")
def one_road_run() -> Trainer:
    return gacar.train(ONE_ROAD)


def test_a_run_confirms_the_cars_that_could_become_its_best(one_road_run):
    history = one_road_run.history
    assert sum(s.validation.confirmed is not None for s in history) >= 3
    confirmed_exactly_when_it_could_become_the_best(history)
    assert history[one_road_run.best_generation].validation.passed


def test_a_car_that_fails_its_confirmation_is_not_exported(one_road_run):
    history = one_road_run.history
    exported = history[one_road_run.best_generation].validation
    failed = [s.validation for s in history if s.validation.confirmed not in (None, 1.0)]
    faster = [v for v in failed if v.finish_time < exported.finish_time]
    assert faster  # validated faster than the exported car, and crashed on confirmation
    assert all(v.key() < exported.key() for v in failed)
    plain = max(
        history, key=lambda s: (*replace(s.validation, confirmed=None).key(), -s.generation)
    )
    assert plain.generation != one_road_run.best_generation  # validation alone: another car


def test_the_confirmation_roads_are_neither_validation_training_nor_test_roads():
    trainer = Trainer(SMALL)
    confirming = {t.stats.seed for t in trainer._confirmer.terrains}
    validating = {t.stats.seed for t in trainer.validator.terrains}
    assert len(confirming) == 6 and len(validating) == 2
    assert not confirming & validating
    assert not confirming & set(test_seeds(0, 100))
    assert not confirming & set(training_seed_range(0)[:1000])
    assert validating | confirming == set(validation_seeds(0, 8, training_seed_range(0)))


def test_the_run_file_summary_and_a_resumed_run_keep_the_confirmation(tmp_path):
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main([*SMALL_RUN, "--out", str(whole)]) == 0
    assert main([*SMALL_RUN[:-1], "5", "--out", str(part)]) == 0
    assert main(["train", "--quiet", "--resume", str(part), "--generations", "8"]) == 0
    run, resumed = load_run(whole), load_run(part)
    assert run.config.confirmation_terrains == 6
    assert [g.stats for g in resumed.generations] == [g.stats for g in run.generations]
    assert any(g.stats.validation.confirmed is not None for g in run.generations)
    summary = json.loads((whole / "summary.json").read_text())
    assert summary["confirmation_terrains"] == 6
    assert summary["best_validation"]["confirmed"] == 1.0
    assert (
        json.loads((part / "summary.json").read_text())["best_generation"]
        == (summary["best_generation"])
    )


def test_a_header_without_confirmation_terrains_is_a_run_without_confirmation():
    header = TrainConfig().to_dict()
    assert header["confirmation_terrains"] == 100  # a new run's default
    del header["confirmation_terrains"]
    assert TrainConfig.from_dict(header).confirmation_terrains == 0
    for config in (TrainConfig.paper(), TrainConfig.with_rules()):
        assert config.confirmation_terrains == 0
        assert "confirmation_terrains" not in config.to_dict()  # the headers they had


def test_gacar_train_takes_confirmation_terrains():
    parse = build_parser().parse_args
    assert (
        config_from_args(parse(["train", "--confirmation-terrains", "7"])).confirmation_terrains
        == 7
    )
    assert (
        config_from_args(parse(["train", "--validation-terrains", "0"])).confirmation_terrains == 0
    )
    assert config_from_args(parse(["train", "--paper"])).confirmation_terrains == 0
    assert config_from_args(parse(["train", "--rules"])).confirmation_terrains == 0


@pytest.mark.parametrize("value", ["-1", "991", "x"])
def test_a_bad_confirmation_count_is_one_line(tmp_path, capsys, value):
    try:
        code = main(["train", "--confirmation-terrains", value, "--out", str(tmp_path / "r")])
    except SystemExit as exc:  # argparse's own exit, for "x"
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "confirmation" in err, err
    assert not (tmp_path / "r").exists()


def test_resume_refuses_confirmation_terrains(tmp_path, capsys):
    run = tmp_path / "run"
    assert main([*SMALL_RUN[:-1], "1", "--out", str(run)]) == 0
    assert main(["train", "--resume", str(run), "--confirmation-terrains", "3"]) == 2
    assert "drop --confirmation-terrains" in capsys.readouterr().err
