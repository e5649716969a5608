"""The reference minimum-time drive (gacar.limit.reference): between the lower bound
and what a car drives, converged in its step, cached per road and car, and one line
naming the extra without CasADi."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import gacar
from gacar.errors import GacarError
from gacar.limit import limit_time
from gacar.limit.reference import INSTALL_HINT, convergence, reference_drive, solve
from gacar.limit.road_frame import RoadFrame

pytest.importorskip("casadi")

#: A short generated road, quick to solve.
ROAD = gacar.generate_terrain(seed=11, roads=6, candidates=200)


@pytest.fixture(scope="module")
def reference() -> gacar.limit.Reference:
    return reference_drive(ROAD)


def test_the_reference_lies_above_the_lower_bound_and_keeps_the_cars_limits(reference):
    car = gacar.CarConfig()
    assert limit_time(ROAD) <= reference.total_time
    assert np.all(np.diff(reference.time) > 0) and reference.speed[0] == 0
    assert reference.speed.max() <= car.top_speed
    assert np.all(reference.accel >= -car.brake_accel - 1e-6)
    assert np.all(reference.accel <= car.engine_accel + 1e-6)
    turning = (
        np.abs(reference.curvature) * np.maximum(reference.speed[:-1], reference.speed[1:]) ** 2
    )
    assert turning.max() <= car.lateral_grip * (1 + 1e-6)
    start = ROAD.geometry().start
    assert np.allclose(reference.points[0], start[:2])
    assert np.cos(reference.heading[0] - start[2]) == pytest.approx(1.0)


def test_halving_the_step_changes_the_time_by_less_than_0_2_percent():
    assert convergence(ROAD) < 0.002


def test_a_cache_hit_gives_back_the_same_arrays_and_another_car_misses(reference):
    again = reference_drive(ROAD, gacar.CarConfig())
    assert again is reference and again.speed is reference.speed
    grippy = reference_drive(ROAD, gacar.CarConfig(lateral_grip=16.0))
    assert grippy is not reference and grippy.total_time < reference.total_time


def test_bad_steps_are_named():
    with pytest.raises(ValueError, match="step"):
        reference_drive(ROAD, step=0.0)
    with pytest.raises(ValueError, match="step"):
        reference_drive(ROAD, step=True)
    with pytest.raises(ValueError, match="terrain must be"):
        reference_drive(ROAD.track())


def test_without_casadi_one_line_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)
    with pytest.raises(GacarError) as error:
        solve(RoadFrame(ROAD), gacar.CarConfig(), 2.0)
    assert str(error.value) == INSTALL_HINT and "\n" not in INSTALL_HINT
    assert 'pip install "gacar[optimal]"' in INSTALL_HINT
