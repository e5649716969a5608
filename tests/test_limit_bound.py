"""The lower bound of a road's finishing time (gacar.limit.bound): closed forms on
hand-made roads, the core's own full-throttle drive, and every driver above it."""

from __future__ import annotations

import math

import numpy as np
import pytest

import gacar
from gacar import test_system
from gacar.limit import limit_time, lower_bound
from gacar.limit.bound import full_throttle_time, funnel
from gacar.terrain import SearchStats, Terrain, Tile

SMALL_TERRAINS = {"terrains": 6, "roads": 6, "candidates": 200, "seed": 5}


def road(labels: str, cells: list[tuple[int, int]]) -> Terrain:
    """A hand-made terrain of 60 m tiles and 12 m roads."""
    stats = SearchStats(0, 0.0, 1, 1, 0, 0.0, 0.0)
    tiles = tuple(Tile(label, cell) for label, cell in zip(labels.split(), cells, strict=True))
    return Terrain(tiles=tiles, tile_size=60.0, road_width=12.0, stats=stats)


STRAIGHT = road("E E E", [(0, 0), (1, 0), (2, 0)])
ELBOW = road("E EN N", [(0, 0), (1, 0), (1, 1)])


def full_throttle_drive(terrain: Terrain) -> float:
    """The finishing time the core gives full throttle, straight ahead."""
    sim = gacar.BatchSim(terrain.track(), 1, max_time=60.0)
    sim.reset()
    while True:
        _, measurements, done = sim.step(np.array([[1.0, 0.0]], np.float32))
        if done[0]:
            assert measurements.completed[0]
            return float(measurements.finish_time[0])


def test_on_a_straight_road_the_bound_is_the_time_from_rest_the_core_drives():
    bound = lower_bound(STRAIGHT)
    assert bound.path.length == pytest.approx(167.0, abs=1e-6)  # x = 3 to the line at 170
    core = full_throttle_drive(STRAIGHT)
    assert bound.time <= core <= bound.time + 0.02 + 1e-9
    # The continuous law v' = a - rr - k v², from rest: x(t) = ln cosh(t sqrt(k (a - rr))) / k.
    car = gacar.CarConfig()
    k, a = car.engine_accel / car.top_speed**2, car.engine_accel - car.rolling_resistance
    analytic = math.acosh(math.exp(k * 167.0)) / math.sqrt(k * a)
    assert bound.time == pytest.approx(analytic, abs=0.03)


def test_a_right_angle_turn_has_the_tangent_and_arc_path_of_a_closed_form():
    # Start (3, 30); the inner rail, 24 m round the corner (60, 60), narrowed by the car's
    # half width to 25 m: a tangent from the start, the arc to (85, 60), then 50 m north to
    # the finish line at y = 110 (chords fine enough to be the circle).
    start, corner, radius = np.array([3.0, 30.0]), np.array([60.0, 60.0]), 25.0
    gap = start - corner
    distance = float(np.hypot(*gap))
    touch = math.atan2(gap[1], gap[0]) + math.acos(radius / distance)
    closed = math.sqrt(distance**2 - radius**2) + radius * (0.0 - touch) + 50.0
    length = lower_bound(ELBOW, arc_segments=64).path.length
    assert closed - 0.01 <= length <= closed


def test_the_funnel_pulls_the_string_round_the_portal_ends():
    # The second portal's right end forces a corner; the first lets the string through.
    left = np.array([[1.0, 3.0], [2.0, 3.0], [3.0, 3.0]])
    right = np.array([[1.0, 1.0], [2.0, 2.5], [3.0, 0.5]])
    path = funnel(np.array([0.0, 0.0]), left, right, np.array([4.0, 0.0]))
    assert path.tolist() == [[0.0, 0.0], [2.0, 2.5], [4.0, 0.0]]


def test_the_bound_lies_below_every_drivers_time_on_every_test_road():
    terrains = test_system._terrains(
        tuple(gacar.roads.test_seeds(SMALL_TERRAINS["seed"], SMALL_TERRAINS["terrains"])),
        SMALL_TERRAINS["roads"], 0.4, SMALL_TERRAINS["candidates"], None,
    )  # fmt: skip
    bounds = [limit_time(t) for t in terrains]
    hand = test_system.test_controller(test_system.hand_written_driver, **SMALL_TERRAINS)
    rng = np.random.default_rng(0)
    genomes = [rng.uniform(-1, 1, 47).astype(np.float32) for _ in range(4)]
    reports = [hand] + [test_system.test_network(g, **SMALL_TERRAINS) for g in genomes]
    finished = 0
    for report in reports:
        for bound, result in zip(bounds, report.results, strict=True):
            if result.finish_time is not None:
                finished += 1
                assert bound <= result.finish_time
    assert finished >= len(bounds)  # the hand-written driver finishes these short roads


def test_full_throttle_time_checks_its_inputs():
    car = gacar.CarConfig()
    assert full_throttle_time(0.0, car) == 0.0
    with pytest.raises(ValueError, match="length"):
        full_throttle_time(float("nan"), car)
    with pytest.raises(ValueError, match="rolling resistance"):
        full_throttle_time(10.0, gacar.CarConfig(rolling_resistance=100.0))


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="terrain must be a"):
        limit_time("E E E")
    with pytest.raises(ValueError, match="car must be a"):
        limit_time(STRAIGHT, car={"width": 2.0})
    with pytest.raises(ValueError, match="arc_segments"):
        limit_time(ELBOW, arc_segments=1)
    with pytest.raises(ValueError, match="narrower than the car"):
        limit_time(STRAIGHT, gacar.CarConfig(width=12.5))
