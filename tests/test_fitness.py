"""Tests of fitness as a linear combination of measurements, its presets and its text form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gacar.fitness import (
    CRASH_PENALTY,
    PRESETS,
    RULE_PENALTIES,
    RULE_TERMS,
    SPEED_WEIGHT,
    TERMS,
    TIME_BONUS,
    Fitness,
)

NAN = float("nan")


def measurements() -> dict[str, np.ndarray]:
    """Three cars: one crashed early, one timed out, one reached the finish in 40 s."""
    return {
        "checkpoint_score": np.array([3.0, 12.0, 30.0]),
        "checkpoints_passed": np.array([3, 6, 14]),
        "crashed": np.array([True, False, False]),
        "alive_time": np.array([4.0, 15.0, 40.0]),
        "completed": np.array([False, False, True]),
        "finish_time": np.array([NAN, NAN, 40.0]),
        "distance": np.array([30.0, 110.0, 420.0]),
        "displacement": np.array([25.0, 80.0, 150.0]),
        "average_speed": np.array([7.5, 7.0, 10.5]),
    }


@pytest.mark.parametrize(
    ("preset", "expected"),
    [
        ("displacement", [25.0, 80.0, 150.0]),
        ("checkpoints", [3.0, 12.0, 30.0]),
        ("checkpoints+speed", [3.0 + 7.5 * SPEED_WEIGHT, 12.0 + 7.0 * SPEED_WEIGHT, 40.5]),
        ("checkpoints-crash", [3.0 - CRASH_PENALTY, 12.0, 30.0]),
        ("checkpoints-crash+time", [3.0 - CRASH_PENALTY, 12.0, 30.0 + TIME_BONUS / 40.0]),
    ],
)
def test_presets_score_the_cars(preset: str, expected: list[float]) -> None:
    fitness = Fitness.preset(preset)
    values = fitness(measurements())
    assert values.dtype == np.float64
    assert values.shape == (3,)
    assert values.tolist() == pytest.approx(expected)


def test_the_presets_are_the_papers_five_and_the_rules_two() -> None:
    assert list(PRESETS) == [
        "displacement",
        "checkpoints",
        "checkpoints+speed",
        "checkpoints-crash",
        "checkpoints-crash+time",
        "rules",
        "rules+time",
    ]
    rules = dict(PRESETS["rules"].coefficients)
    racing = dict(PRESETS["checkpoints-crash+time"].coefficients)
    assert rules == {**racing, **RULE_PENALTIES}
    timed = dict(PRESETS["rules+time"].coefficients)
    assert timed == {**rules, "inverse_finish_time": 35000.0}
    assert all(value < 0 for value in RULE_PENALTIES.values())
    assert TIME_BONUS == 5000.0
    assert CRASH_PENALTY > 0
    mode_2 = PRESETS["checkpoints-crash+time"].coefficients
    assert dict(mode_2) == {
        "checkpoint_score": 1.0,
        "crash": -CRASH_PENALTY,
        "inverse_finish_time": 5000.0,
    }


#: Every preset's coefficients as released: run headers name presets, and the loader
#: recomputes stored fitness with them, so these never change (a new weighting is a new
#: preset name).
RELEASED = {
    "displacement": {"displacement": 1.0},
    "checkpoints": {"checkpoint_score": 1.0},
    "checkpoints+speed": {"checkpoint_score": 1.0, "average_speed": 1.0},
    "checkpoints-crash": {"checkpoint_score": 1.0, "crash": -10.0},
    "checkpoints-crash+time": {"checkpoint_score": 1.0, "crash": -10.0,
                               "inverse_finish_time": 5000.0},
    "rules": {"checkpoint_score": 1.0, "crash": -10.0, "inverse_finish_time": 5000.0,
              "red_lights": -50.0, "stop_signs": -50.0, "pedestrians_hit": -100.0,
              "speeding_time": -5.0},
    "rules+time": {"checkpoint_score": 1.0, "crash": -10.0, "inverse_finish_time": 35000.0,
                   "red_lights": -50.0, "stop_signs": -50.0, "pedestrians_hit": -100.0,
                   "speeding_time": -5.0},
}  # fmt: skip


def test_released_presets_keep_their_coefficients() -> None:
    assert {name: dict(f.coefficients) for name, f in PRESETS.items()} == RELEASED


def test_unknown_preset_lists_the_presets() -> None:
    with pytest.raises(ValueError, match=r"'speed'.*checkpoints-crash\+time"):
        Fitness.preset("speed")


@pytest.mark.parametrize(
    ("term", "expected"),
    [
        ("crash", [1.0, 0.0, 0.0]),
        ("completed", [0.0, 0.0, 1.0]),
        ("inverse_finish_time", [0.0, 0.0, 1 / 40]),
        ("checkpoints_passed", [3.0, 6.0, 14.0]),
        ("alive_time", [4.0, 15.0, 40.0]),
        ("distance", [30.0, 110.0, 420.0]),
    ],
)
def test_each_term_reads_its_measurement(term: str, expected: list[float]) -> None:
    assert Fitness({term: 1.0})(measurements()).tolist() == expected


def test_coefficients_weigh_and_add_the_terms() -> None:
    fitness = Fitness({"distance": 0.5, "crash": -4.0, "alive_time": 2})
    assert fitness(measurements()).tolist() == [15.0 - 4.0 + 8.0, 55.0 + 30.0, 210.0 + 80.0]


def test_every_term_is_documented_and_accepted() -> None:
    ruled = {**measurements(), **{name: np.array([0.0, 1.0, 2.0]) for name in RULE_TERMS}}
    for term in TERMS:
        assert Fitness({term: 1.0})(ruled).shape == (3,)
    assert set(RULE_TERMS) <= set(TERMS)


def test_only_the_measurements_in_use_are_needed() -> None:
    assert Fitness({"crash": -1.0})({"crashed": np.array([False, True])}).tolist() == [0.0, -1.0]


def test_unknown_term_lists_the_accepted_ones() -> None:
    with pytest.raises(ValueError, match=r"'speed'.*checkpoint_score.*inverse_finish_time"):
        Fitness({"speed": 1.0})


@pytest.mark.parametrize("value", [NAN, float("inf"), -float("inf"), "1", None, True])
def test_coefficients_must_be_finite_numbers(value: object) -> None:
    with pytest.raises(ValueError, match="coefficient of 'crash'"):
        Fitness({"checkpoint_score": 1.0, "crash": value})  # type: ignore[dict-item]


def test_a_fitness_needs_a_term() -> None:
    with pytest.raises(ValueError, match="at least one term"):
        Fitness({})


def test_coefficients_are_a_frozen_copy() -> None:
    given = {"checkpoint_score": 1, "crash": -3}
    fitness = Fitness(given)
    given["crash"] = -100
    assert dict(fitness.coefficients) == {"checkpoint_score": 1.0, "crash": -3.0}
    with pytest.raises(TypeError):
        fitness.coefficients["crash"] = 0.0  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fitness.coefficients = {}  # type: ignore[misc]


def test_missing_measurement_is_named() -> None:
    data = measurements()
    del data["finish_time"]
    with pytest.raises(ValueError, match="'finish_time' is missing"):
        Fitness.preset("checkpoints-crash+time")(data)


def test_measurements_must_agree_in_length() -> None:
    data = measurements()
    data["crashed"] = np.array([True, False])
    with pytest.raises(ValueError, match="number of cars"):
        Fitness.preset("checkpoints-crash")(data)


def test_measurements_must_be_one_per_car() -> None:
    with pytest.raises(ValueError, match="1-D"):
        Fitness({"distance": 1.0})({"distance": np.zeros((2, 3))})


def test_non_finite_measurements_are_refused() -> None:
    with pytest.raises(ValueError, match="'distance' has non-finite"):
        Fitness({"distance": 1.0})({"distance": np.array([1.0, NAN])})


def test_finish_time_must_be_positive() -> None:
    with pytest.raises(ValueError, match="positive"):
        Fitness({"inverse_finish_time": 1.0})({"finish_time": np.array([0.0, NAN])})


def test_parse_reads_coefficients() -> None:
    fitness = Fitness.parse(" checkpoint_score = 1 , crash=-15,inverse_finish_time=5e3 ")
    assert dict(fitness.coefficients) == {
        "checkpoint_score": 1.0,
        "crash": -15.0,
        "inverse_finish_time": 5000.0,
    }


@pytest.mark.parametrize("name", list(PRESETS))
def test_parse_reads_preset_names(name: str) -> None:
    assert Fitness.parse(name) == PRESETS[name]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "unknown fitness ''"),
        ("fastest", "unknown fitness 'fastest'.*checkpoints-crash"),
        ("checkpoint_score=1,,crash=-1", "'' is not of the form name=coefficient"),
        ("checkpoint_score=1,crash", "'crash' is not of the form"),
        ("=3", "'=3' is not of the form"),
        ("speed=1", "unknown fitness term 'speed'.*accepted terms"),
        ("crash=lots", "coefficient of 'crash' is not a number: 'lots'"),
        ("crash=", "coefficient of 'crash' is not a number"),
        ("crash=nan", "coefficient of 'crash' must be finite"),
        ("crash=1,crash=2", "'crash' is given twice"),
    ],
)
def test_parse_rejects_bad_text(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Fitness.parse(text)


@pytest.mark.parametrize(
    "fitness", [*PRESETS.values(), Fitness({"distance": 0.1, "crash": -1 / 3})]
)
def test_text_form_reads_back_to_the_same_fitness(fitness: Fitness) -> None:
    again = Fitness.parse(str(fitness))
    assert again == fitness
    assert list(again.coefficients) == list(fitness.coefficients)
