"""What ``gacar train --rules`` exports: a network fitted to the tuned rule driver
(``gacar.test_system.tuned_rule_driver``), picked on its validation roads by the driving
score up to ``gacar.validation.DRIVING_SCORE_BAR`` and then by time."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from gacar._core import CarConfig, SensorConfig
from gacar.cli import build_parser, main
from gacar.commands.train import config_from_args
from gacar.config import RULES_RUN, LifetimeSettings, TerrainSettings, TrainConfig
from gacar.ga import GAConfig
from gacar.rules import RuleSettings
from gacar.test_system import (
    PLANNED_BRAKING,
    RULE_INPUTS,
    SENSOR_INPUTS,
    STOP_MARGIN,
    TUNED_GAIN,
    TUNED_OVER_LOW_LIMIT,
    TUNED_TOP,
    TUNED_UNDER_LIMIT,
    rule_following_driver,
    test_controller,
    tuned_rule_driver,
)
from gacar.trainer import Trainer
from gacar.validation import DRIVING_SCORE_BAR, ValidationScore, best_of

TOP_SPEED = CarConfig().top_speed  # m/s, what the speed inputs are a share of
RANGE = SensorConfig().range  # m, what the stop line's distance is a share of


def cruising(speed: float, limit_kmh: float | None) -> np.ndarray:
    """One observation: a straight road clear ahead (every ray at its range), ``speed``
    m/s, the zone's limit (None: no limit) and no stop line within range."""
    row = np.zeros((1, SENSOR_INPUTS + RULE_INPUTS), dtype=np.float32)
    row[0, :5] = 1.0
    row[0, 5] = speed / TOP_SPEED
    row[0, 6] = 1.0 if limit_kmh is None else limit_kmh / 3.6 / TOP_SPEED
    row[0, 7] = 1.0  # no line within range: every one-hot value zero
    return row


def throttle(driver, speed: float, limit_kmh: float | None) -> float:
    return float(driver(cruising(speed, limit_kmh))[0, 0])


@pytest.mark.parametrize(
    ("limit_kmh", "speed", "expected"),
    [
        # 30 km/h (8.33 m/s): the target is 0.45 m/s over the limit, inside the tolerance.
        (30.0, 30 / 3.6 + 0.25, TUNED_GAIN * (TUNED_OVER_LOW_LIMIT - 0.25)),
        # 50 km/h: 0.5 m/s under the limit.
        (50.0, 50 / 3.6 - 0.6, TUNED_GAIN * (0.6 - TUNED_UNDER_LIMIT)),
        (50.0, 50 / 3.6 - 0.4, TUNED_GAIN * (0.4 - TUNED_UNDER_LIMIT)),
        # No limit: at most TUNED_TOP m/s.
        (None, TUNED_TOP - 0.1, TUNED_GAIN * 0.1),
        (None, TUNED_TOP + 0.1, -TUNED_GAIN * 0.1),
    ],
)
def test_the_tuned_driver_holds_its_cruise_targets(limit_kmh, speed, expected):
    # The free road asks for full throttle, so the speed law alone sets it.
    assert throttle(tuned_rule_driver, speed, limit_kmh) == pytest.approx(expected, abs=1e-4)


def test_only_the_lowest_zone_is_driven_over_its_limit():
    over = 30 / 3.6 + 0.3
    assert throttle(tuned_rule_driver, over, 30.0) > 0  # still short of its target
    assert throttle(rule_following_driver, over, 30.0) < 0  # the README rule brakes
    assert throttle(tuned_rule_driver, 50 / 3.6 + 0.3, 50.0) < 0


def test_the_tuned_driver_stops_where_the_rule_following_one_does():
    # A red light 22 m ahead: both brake towards sqrt(2 * 5 m/s² * 20 m) = 14.14 m/s, short
    # of their cruise in a 70 km/h zone; each with its own gain.
    red = cruising(14.0, 70.0)
    red[0, 7] = 22.0 / RANGE
    red[0, 8] = 1.0
    target = math.sqrt(2 * PLANNED_BRAKING * (22.0 - STOP_MARGIN))
    assert tuned_rule_driver(red)[0, 0] == pytest.approx(TUNED_GAIN * (target - 14.0), abs=1e-4)
    assert rule_following_driver(red)[0, 0] == pytest.approx(0.5 * (target - 14.0), abs=1e-4)


def test_the_tuned_driver_reads_the_rule_inputs_only():
    with pytest.raises(ValueError, match="read the 13 inputs"):
        tuned_rule_driver(np.zeros((2, 6), dtype=np.float32))
    with pytest.raises(ValueError, match="read the 13 inputs"):
        rule_following_driver(np.zeros((2, 6), dtype=np.float32))


def test_the_tuned_driver_obeys_on_unseen_roads():
    report = test_controller(tuned_rule_driver, terrains=6, rules=RuleSettings())
    assert report.completion_rate == 1.0
    totals = report.infraction_totals()
    kinds = ("pedestrians_hit", "red_lights", "stop_signs")
    assert sum(totals[kind]["total"] for kind in kinds) == 0
    assert report.mean_driving_score > 0.98


def ruled(driving_score: float, time: float, completed: float = 1.0) -> ValidationScore:
    return ValidationScore(0, 1.0, completed, completed, time, driving_score)


BAR = DRIVING_SCORE_BAR


def test_below_the_bar_the_driving_score_decides():
    assert ruled(0.990, 120.0).key(BAR) > ruled(0.985, 90.0).key(BAR)
    assert ruled(BAR, 120.0).key(BAR) > ruled(BAR - 1e-4, 90.0).key(BAR)


def test_at_the_bar_or_above_it_the_faster_car_wins():
    assert ruled(BAR, 95.0).key(BAR) > ruled(0.999, 96.0).key(BAR)
    assert ruled(0.999, 95.0).key(BAR) > ruled(BAR + 1e-4, 96.0).key(BAR)


def test_above_the_bar_completing_every_road_comes_before_time():
    assert ruled(0.999, 100.0).key(BAR) > ruled(0.999, 90.0, completed=0.99).key(BAR)


def test_roads_without_rules_keep_their_order():
    plain = [ValidationScore(0, 1.0, 1.0, 1.0, t) for t in (50.0, 40.0)]
    assert plain[1].key() > plain[0].key()
    assert all(p.key(BAR) == p.key() for p in plain)  # no driving score: no bar


def test_the_bar_is_one_unless_a_run_sets_it():
    assert ruled(0.999, 96.0).key() > ruled(0.995, 95.0).key()  # bar 1: driving score first
    assert best_of([ruled(0.999, 96.0), ruled(0.995, 95.0)]).driving_score == 0.999
    assert best_of([ruled(0.999, 96.0), ruled(0.995, 95.0)], 0.99).driving_score == 0.995


def test_the_rule_run_sets_the_bar_and_its_header_keeps_it():
    config = TrainConfig.with_rules()
    assert config.driving_score_bar == DRIVING_SCORE_BAR == RULES_RUN["driving_score_bar"]
    header = config.to_dict()
    assert header["driving_score_bar"] == DRIVING_SCORE_BAR
    assert TrainConfig.from_dict(header) == config
    assert "driving_score_bar" not in TrainConfig().to_dict()
    # A header from before the bar existed ranked by the driving score alone.
    del header["driving_score_bar"]
    assert TrainConfig.from_dict(header).driving_score_bar == 1.0


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"driving_score_bar": 1.5},
            r"driving_score_bar \(--driving-score-bar\) must be .* \[0, 1\]",
        ),
        ({"driving_score_bar": float("nan")}, "must be a number in"),
        ({"driving_score_bar": "high"}, "must be a number in"),
    ],
)
def test_bad_bars_are_refused_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig.with_rules(**changes)


def test_a_bar_needs_rules():
    with pytest.raises(ValueError, match="is for runs on roads with rules"):
        TrainConfig(driving_score_bar=0.99)


def test_the_cli_sets_the_bar_and_refuses_it_without_rules(capsys):
    args = build_parser().parse_args(["train", "--rules", "--driving-score-bar", "0.99"])
    assert config_from_args(args).driving_score_bar == 0.99
    assert main(["train", "--driving-score-bar", "0.99", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--driving-score-bar" in err and "rules" in err


class ScriptedValidator:
    """Stands in for a run's validator: generation g's candidates score ``scores[g]``."""

    def __init__(self, scores: list[ValidationScore]):
        self.scores, self.calls = scores, 0

    def score(self, genomes, fitness, cars):
        score = replace(self.scores[self.calls], index=cars[0])
        self.calls += 1
        return [score]


@pytest.mark.parametrize(("bar", "exported"), [(DRIVING_SCORE_BAR, 1), (1.0, 0)])
def test_the_trainer_exports_by_its_runs_bar(bar, exported):
    config = TrainConfig.with_rules(
        generations=2, ga=GAConfig(population=6), imitate=None, validation_terrains=2,
        validation_candidates=1, terrain=TerrainSettings(roads=5, candidates=100),
        lifetime=LifetimeSettings(initial=2.0, step=0.0), driving_score_bar=bar,
    )  # fmt: skip
    trainer = Trainer(config)
    # Generation 0: the higher driving score; generation 1: above the bar and faster.
    trainer.validator = ScriptedValidator([ruled(0.999, 100.0), ruled(0.995, 90.0)])
    trainer.step()
    trainer.step()
    assert trainer.best_generation == exported
