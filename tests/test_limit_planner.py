"""The planner that drives each road's reference through the core
(gacar.limit.planner): it completes a fixed set of roads, in commands of 1/127, between
the lower bound and a little above the reference."""

from __future__ import annotations

import numpy as np
import pytest

import gacar
from gacar import test_system
from gacar.limit import Planner, reference_drive
from gacar.limit.planner import quantised

pytest.importorskip("casadi")

#: Solves reference drives: left out of the fast loop, pytest -m "not slow".
pytestmark = pytest.mark.slow

#: A fixed set of 20 short roads, quick to solve and drive.
ROADS = {"terrains": 20, "roads": 6, "candidates": 200, "seed": 7}


@pytest.fixture(scope="module")
def planned() -> tuple[test_system.TestReport, test_system.Limits]:
    return test_system.test_planner(**ROADS), test_system.road_limits(**ROADS)


def test_the_planner_completes_every_road_between_the_bound_and_the_reference(planned):
    report, limits = planned
    assert report.completion_rate == 1.0 and report.crash_rate == 0.0
    for result, bound, reference in zip(
        report.results, limits.lower_bounds, limits.references, strict=True
    ):
        assert bound <= reference <= result.finish_time <= 1.03 * reference


def test_the_planners_commands_are_steps_of_1_127():
    road = gacar.generate_terrain(seed=3, roads=4, candidates=100)
    planner = Planner(reference_drive(road))
    sim = gacar.BatchSim(road.track(), 1, max_time=60.0)
    observations = sim.reset()
    commands = []
    done = np.array([False])
    while not done[0]:
        action = planner(sim.poses()[0], float(observations[0, 5]) * gacar.CarConfig().top_speed)
        commands.append(action)
        observations, measurements, done = sim.step(action[None])
    assert measurements.completed[0]
    codes = np.array(commands) * gacar.COMMAND_LEVELS
    assert np.array_equal(codes, np.round(codes)) and np.abs(codes).max() <= 127


def test_quantised_commands_are_clamped():
    assert quantised(np.array([2.0, -0.5])).tolist() == [1.0, np.float32(-64 / 127)]


def test_a_planner_needs_a_reference():
    with pytest.raises(ValueError, match="reference must be"):
        Planner(np.zeros((3, 2)))
