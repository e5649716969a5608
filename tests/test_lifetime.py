"""Tests of the lifetime schedule: growth after stale generations, freezing, resuming."""

from __future__ import annotations

import json

import pytest

from gacar.lifetime import LifetimeSchedule


def run(schedule: LifetimeSchedule, fitness: list[float], completed_at: int | None = None):
    """The lifetimes that ``update`` returns for a sequence of generation max fitnesses."""
    return [schedule.update(value, index == completed_at) for index, value in enumerate(fitness)]


def test_defaults_are_the_papers() -> None:
    schedule = LifetimeSchedule()
    assert (schedule.initial, schedule.step, schedule.patience, schedule.maximum) == (
        15.0,
        5.0,
        15,
        None,
    )
    assert schedule.lifetime == 15.0
    assert (schedule.stale_generations, schedule.best, schedule.frozen) == (0, None, False)


def test_the_first_generation_sets_the_best() -> None:
    schedule = LifetimeSchedule()
    assert schedule.update(-3.0, False) == 15.0
    assert (schedule.best, schedule.stale_generations) == (-3.0, 0)


def test_grows_after_patience_stale_generations() -> None:
    schedule = LifetimeSchedule()
    lifetimes = run(schedule, [4.0] * 16)  # one setting the best, then 15 stale ones
    assert lifetimes == [15.0] * 15 + [20.0]
    assert schedule.stale_generations == 0  # the counter restarts after a growth
    assert schedule.best == 4.0  # ...but the best is kept


def test_does_not_grow_one_generation_early() -> None:
    schedule = LifetimeSchedule()
    run(schedule, [4.0] * 15)
    assert (schedule.lifetime, schedule.stale_generations) == (15.0, 14)


def test_a_rise_resets_the_stale_counter() -> None:
    schedule = LifetimeSchedule(patience=3)
    assert run(schedule, [1.0, 1.0, 1.0, 1.5, 1.5, 1.5, 1.5]) == [15.0] * 6 + [20.0]


def test_equal_and_lower_fitness_are_stale() -> None:
    schedule = LifetimeSchedule(patience=3)
    assert run(schedule, [5.0, 5.0, 2.0, 4.999]) == [15.0, 15.0, 15.0, 20.0]
    assert schedule.best == 5.0


def test_only_a_strict_rise_counts() -> None:
    schedule = LifetimeSchedule(patience=2)
    run(schedule, [5.0, 5.0])
    assert schedule.lifetime == 15.0
    assert schedule.stale_generations == 1
    schedule.update(5.0 + 1e-9, False)
    assert (schedule.stale_generations, schedule.best) == (0, 5.0 + 1e-9)


def test_the_papers_run_grows_from_15_to_65_seconds() -> None:
    schedule = LifetimeSchedule()
    lifetimes = run(schedule, [10.0] * (1 + 15 * 10))
    assert lifetimes[-1] == 65.0
    assert sorted(set(lifetimes)) == [15.0 + 5.0 * k for k in range(11)]
    assert schedule.growths == 10


def test_completing_the_track_freezes_the_lifetime() -> None:
    schedule = LifetimeSchedule(patience=2)
    lifetimes = run(schedule, [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0], completed_at=3)
    assert lifetimes == [15.0, 15.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    assert schedule.frozen
    assert schedule.best == 2.0  # still tracked for the record
    assert schedule.stale_generations == 3


def test_completion_wins_over_a_growth_in_the_same_generation() -> None:
    schedule = LifetimeSchedule(patience=2)
    assert run(schedule, [1.0, 1.0, 1.0], completed_at=2) == [15.0, 15.0, 15.0]


def test_maximum_caps_the_lifetime() -> None:
    schedule = LifetimeSchedule(step=4.0, patience=1, maximum=22.0)
    assert run(schedule, [0.0] * 5) == [15.0, 19.0, 22.0, 22.0, 22.0]
    assert schedule.growths == 2


def test_zero_step_never_grows() -> None:
    schedule = LifetimeSchedule(step=0.0, patience=1)
    assert run(schedule, [0.0] * 4) == [15.0] * 4
    assert schedule.stale_generations == 3


def test_lifetime_does_not_drift_over_many_growths() -> None:
    schedule = LifetimeSchedule(initial=1.0, step=0.1, patience=1)
    run(schedule, [0.0] * 1001)
    assert schedule.lifetime == 1.0 + 1000 * 0.1


def test_resumes_exactly_from_its_dict() -> None:
    fitness = [1.0, 1.0, 2.0, 2.0, 2.0, 2.0, 1.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0]
    whole = LifetimeSchedule(patience=3, maximum=30.0)
    expected = run(whole, fitness)
    first = LifetimeSchedule(patience=3, maximum=30.0)
    lifetimes = run(first, fitness[:5])
    saved = json.loads(json.dumps(first.to_dict()))
    resumed = LifetimeSchedule.from_dict(saved)
    assert resumed == first
    lifetimes += [resumed.update(value, False) for value in fitness[5:]]
    assert lifetimes == expected
    assert resumed == whole


def test_dict_holds_settings_and_state() -> None:
    schedule = LifetimeSchedule(patience=2)
    run(schedule, [1.0, 1.0, 1.0], completed_at=2)
    assert schedule.to_dict() == {
        "initial": 15.0,
        "step": 5.0,
        "patience": 2,
        "maximum": None,
        "growths": 0,
        "stale_generations": 2,
        "best": 1.0,
        "frozen": True,
    }


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"initial": 0.0}, "initial must be greater than 0"),
        ({"initial": float("inf")}, "initial must be a finite number"),
        ({"step": -1.0}, "step must be at least 0"),
        ({"step": "5"}, "step must be a finite number"),
        ({"patience": 0}, "patience must be at least 1"),
        ({"patience": 2.5}, "patience must be an integer"),
        ({"patience": True}, "patience must be an integer"),
        ({"maximum": 10.0}, "maximum must be at least initial=15.0"),
        ({"maximum": float("nan")}, "maximum must be a finite number"),
    ],
)
def test_rejects_bad_settings(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LifetimeSchedule(**change)


@pytest.mark.parametrize(
    ("max_fitness", "completed", "message"),
    [
        (float("nan"), False, "max_fitness must be a finite number"),
        (None, False, "max_fitness"),
        (1.0, 1, "completed must be True or False"),
    ],
)
def test_update_rejects_bad_arguments(max_fitness: object, completed: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LifetimeSchedule().update(max_fitness, completed)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"growths": -1}, "growths must be an integer of at least 0"),
        ({"stale_generations": 1.5}, "stale_generations must be an integer"),
        ({"best": float("inf")}, "best must be a finite number"),
        ({"frozen": "yes"}, "frozen must be True or False"),
        ({"patience": 0}, "patience must be at least 1"),
        ({"lifetime": 20.0}, r"unknown \['lifetime'\]"),
    ],
)
def test_from_dict_rejects_bad_state(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LifetimeSchedule.from_dict({**LifetimeSchedule().to_dict(), **change})


def test_from_dict_names_missing_keys() -> None:
    data = LifetimeSchedule().to_dict()
    del data["best"]
    with pytest.raises(ValueError, match=r"missing \['best'\]"):
        LifetimeSchedule.from_dict(data)


def test_after_is_update_on_a_copy_leaving_the_schedule_as_it_was() -> None:
    schedule = LifetimeSchedule(initial=10.0, step=2.0, patience=1)
    run(schedule, [3.0, 3.0])  # one growth
    before = schedule.to_dict()
    following = schedule.after(3.0, False)  # stale again: another growth
    assert schedule.to_dict() == before
    schedule.update(3.0, False)
    assert following.to_dict() == schedule.to_dict() and following.lifetime == 14.0
