"""A provable lower bound on any car's finishing time on a road: :func:`limit_time`.

**The path.** The core stops a car at its first contact of a rail, so at every step the
car's box (``length x width``) is off the rails, and the centre's straight move of the
step runs along the box's own axis, inside it: every point of the centre's path lies at
least ``width / 2`` from every rail. Every line across the road from rail to rail (a
*cross-section*) separates the start from the finish line, so that path crosses each in
turn, at a point at least ``width / 2`` from both of its ends. The shortest polyline
from the start through such points of a row of cross-sections to the finish line is
thus no longer than any car's path (:func:`shortest_path`): the funnel algorithm gives
it exactly (the string pulled taut through the "portals", bending only at their ends),
the cross-sections standing at every rail vertex, so that between two of them both rails
are straight and the bound is the shortest path of the road narrowed by half the car.

**The time.** No car's speed can exceed that of full throttle from rest under the
core's own speed law (:mod:`gacar._core`'s car: the engine's push less drag and rolling
resistance, in its steps of 1/50 s, speed first, then the move), a law that rises with
the speed: :func:`full_throttle_time` is the first step at which that drive has covered
the path, less a margin for the float32 rounding of the core's positions. That step's
time is the bound, on the grid of times the core reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gacar._core import STEPS_PER_SECOND, CarConfig
from gacar.limit.inputs import checked_car
from gacar.limit.road_frame import RoadFrame
from gacar.terrain import Terrain

#: Substeps of the core's integration of a step (rapier's solver iterations), each
#: rounding the position to float32 once.
CORE_SUBSTEPS = 4
#: Relative error allowed the core's float32 speed against this float64 recursion.
SPEED_ROUNDING = 1e-5
#: Golden-section steps over the finish line: the bracket shrinks to 0.618**60 of it.
_GOLDEN_STEPS = 60


@dataclass(frozen=True)
class ShortestPath:
    """The shortest path from the start to the finish line through the road narrowed by
    half the car: its corners ``points (K, 2)`` and ``length`` (m), a lower bound on the
    length of any car's path (the found length less the golden search's bracket)."""

    points: np.ndarray
    length: float


@dataclass(frozen=True)
class LowerBound:
    """A road's lower bound: the path and the time (s) full throttle needs on it."""

    path: ShortestPath
    time: float


def limit_time(terrain: Terrain, car: CarConfig | None = None, arc_segments: int = 8) -> float:
    """The lower bound (s) of every finishing time on ``terrain`` driven as
    ``terrain.track(arc_segments)`` by a car of ``car`` (default: ``CarConfig()``): no
    driver, planner or network completes the road sooner (see the module docstring)."""
    return lower_bound(terrain, car, arc_segments).time


def lower_bound(
    terrain: Terrain, car: CarConfig | None = None, arc_segments: int = 8
) -> LowerBound:
    """The shortest path and :func:`limit_time`'s time of ``terrain``."""
    car = checked_car(car)
    path = shortest_path(RoadFrame(terrain, arc_segments), car.width / 2)
    extent = float(np.abs(terrain.bounds).max())
    return LowerBound(path, full_throttle_time(path.length, car, extent))


def shortest_path(frame: RoadFrame, half_width: float) -> ShortestPath:
    """The shortest path of ``frame``'s road from the start to the finish line (the last
    checkpoint), everywhere ``half_width`` m from the rails (see the module docstring)."""
    geometry = frame.geometry
    start = np.array(geometry.start[:2], dtype=float)
    finish = geometry.checkpoints[-1]
    s_start, _ = frame.locate(start, 0)
    s_finish, _ = frame.locate((finish[:2] + finish[2:]) / 2, len(frame.terrain.tiles) - 1)
    stations = frame.vertex_stations()
    stations = stations[(stations > s_start) & (stations < s_finish)]
    left, right = frame.section(stations).cross_sections()
    left, right = _narrowed(left, right, half_width)
    goal_left, goal_right = _narrowed(finish[None, :2], finish[None, 2:], half_width)

    def through(t: float) -> np.ndarray:
        goal = goal_left[0] + t * (goal_right[0] - goal_left[0])
        return funnel(start, left, right, goal)

    # The length to a point of the finish line is convex along it (a partial minimum of
    # a sum of norms), so a golden-section search finds its least value.
    low, high = 0.0, 1.0
    ratio = (math.sqrt(5) - 1) / 2
    best_t, best = 0.0, math.inf
    a, b = high - ratio * (high - low), low + ratio * (high - low)
    fa, fb = _length(through(a)), _length(through(b))
    for _ in range(_GOLDEN_STEPS):
        if fa <= fb:
            high, b, fb = b, a, fa
            a = high - ratio * (high - low)
            fa = _length(through(a))
        else:
            low, a, fa = a, b, fb
            b = low + ratio * (high - low)
            fb = _length(through(b))
    for t in (low, a, b, high):
        length = _length(through(t))
        if length < best:
            best_t, best = t, length
    bracket = (high - low) * float(np.linalg.norm(goal_right[0] - goal_left[0]))
    return ShortestPath(points=through(best_t), length=best - bracket)


def _narrowed(
    left: np.ndarray, right: np.ndarray, half_width: float
) -> tuple[np.ndarray, np.ndarray]:
    """Cross-sections ``left -> right`` with ``half_width`` cut off each end."""
    span = right - left
    length = np.linalg.norm(span, axis=1)
    if np.any(length <= 2 * half_width):
        raise ValueError(
            f"the road is narrower than the car: a cross-section of {length.min():.3f} m "
            f"against a car width of {2 * half_width:g} m"
        )
    cut = span * (half_width / length)[:, None]
    return left + cut, right - cut


def _length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def _cross(apex: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """z of ``(a - apex) x (b - apex)``: > 0 when ``b`` lies left of the ray apex -> a."""
    return float((a[0] - apex[0]) * (b[1] - apex[1]) - (a[1] - apex[1]) * (b[0] - apex[0]))


def funnel(start: np.ndarray, left: np.ndarray, right: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The shortest polyline from ``start`` to ``goal`` through the portals
    ``left[i] -> right[i]`` (in driving order, left and right as the driver sees them):
    the simple stupid funnel algorithm (Mononen), its corners ``(K, 2)``."""
    lefts = [start, *left, goal]
    rights = [start, *right, goal]
    path = [start]
    apex = left_point = right_point = start
    apex_index = left_index = right_index = 0
    i = 1
    while i < len(lefts):
        new_left, new_right = lefts[i], rights[i]
        if _cross(apex, right_point, new_right) >= 0:  # the right leg tightens
            if right_point is apex or _cross(apex, left_point, new_right) < 0:
                right_point, right_index = new_right, i
            else:  # it crossed the left leg: the left point is a corner of the path
                path.append(left_point)
                apex = right_point = left_point
                apex_index = right_index = left_index
                i = apex_index + 1
                continue
        if _cross(apex, left_point, new_left) <= 0:  # the left leg tightens
            if left_point is apex or _cross(apex, right_point, new_left) > 0:
                left_point, left_index = new_left, i
            else:
                path.append(right_point)
                apex = left_point = right_point
                apex_index = left_index = right_index
                i = apex_index + 1
                continue
        i += 1
    if path[-1] is not goal:
        path.append(goal)
    return np.array(path)


def full_throttle_time(length: float, car: CarConfig, extent: float = 1000.0) -> float:
    """The first step's time (s) at which full throttle from rest, by the core's speed
    law, has covered ``length`` m, less the float32 rounding of positions within
    ``extent`` m of the origin (:data:`CORE_SUBSTEPS` half-ulps a step).

    The law's next speed rises with the speed (its slope ``1 - 2 engine_accel v dt /
    top_speed²`` is positive below the car's top speed), so full throttle's speed bounds
    every car's, step by step; braking through zero (the core brakes until the speed
    changes sign) reaches at most ``brake_accel dt`` the other way, which the bound takes
    from the second step on (the first starts at rest, under the engine)."""
    if not (math.isfinite(length) and length >= 0):
        raise ValueError(f"length must be a finite number of metres >= 0, got {length!r}")
    dt = 1.0 / STEPS_PER_SECOND
    per_step = CORE_SUBSTEPS * float(np.spacing(np.float32(max(extent, 1.0)))) / 2
    engine, top, rolling = car.engine_accel, car.top_speed, car.rolling_resistance
    speed = covered = 0.0
    steps = 0
    while covered * (1 + SPEED_ROUNDING) + per_step * steps < length:
        steps += 1
        speed += (engine - engine * speed * abs(speed) / (top * top)) * dt
        speed -= min(rolling * dt, speed)
        if steps > 1:
            speed = max(speed, car.brake_accel * dt)
        if speed <= 0:
            raise ValueError(
                f"a car whose rolling resistance {rolling} m/s² holds it at rest at full "
                f"throttle (engine_accel {engine} m/s²) never finishes"
            )
        covered += speed * dt
    return steps / STEPS_PER_SECOND
