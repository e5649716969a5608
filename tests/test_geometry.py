"""Rails, checkpoints, start and finish of :mod:`gacar.geometry`, checked against a centre
line derived here independently from the tile labels."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from gacar.geometry import min_arc_segments
from gacar.terrain import Terrain, generate_terrain

STEP = {"N": (0, 1), "E": (1, 0), "S": (0, -1), "W": (-1, 0)}
TILE = 60.0


def centre_line(terrain: Terrain, per_tile: int = 80) -> np.ndarray:
    """Dense points along the road's centre line, from the start edge to the end edge."""
    points = []
    for tile in terrain.tiles:
        into, out = np.array(STEP[tile.label[0]]), np.array(STEP[tile.label[-1]])
        centre = (np.array(tile.cell) + 0.5) * TILE
        entry, exit_ = centre - into * TILE / 2, centre + out * TILE / 2
        t = np.linspace(0.0, 1.0, per_tile, endpoint=False)[:, None]
        if tile.kind == "straight":
            points.append(entry + t * (exit_ - entry))
            continue
        corner = centre + (out - into) * TILE / 2
        a0 = math.atan2(*(entry - corner)[::-1])
        a1 = math.atan2(*(exit_ - corner)[::-1])
        sweep = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi
        angles = a0 + sweep * t[:, 0]
        points.append(corner + TILE / 2 * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    points.append(exit_[None, :])
    return np.vstack(points)


def arc_lengths(polyline: np.ndarray) -> np.ndarray:
    """Distance along ``polyline`` of each of its points."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(polyline, axis=0).T))])


def segments(polyline: np.ndarray) -> np.ndarray:
    return np.hstack([polyline[:-1], polyline[1:]])


def intersections(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) booleans: segments that cross or touch."""
    p, r = a[:, None, :2], a[:, None, 2:] - a[:, None, :2]
    q, s = b[None, :, :2], b[None, :, 2:] - b[None, :, :2]

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    d1, d2 = cross(r, q - p), cross(r, q + s - p)
    d3, d4 = cross(s, p - q), cross(s, p + r - q)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0)


def distances_to_segments(points: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance of each point to its nearest segment."""
    a, d = segs[None, :, :2], segs[None, :, 2:] - segs[None, :, :2]
    rel = points[:, None, :] - a
    t = np.clip((rel * d).sum(-1) / (d * d).sum(-1), 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * d).transpose(2, 0, 1)).min(axis=1)


def side_rails(rails: np.ndarray, line: np.ndarray) -> np.ndarray:
    """The rails along the road: all but the two that close it at the centre line's ends."""
    middles = (rails[:, :2] + rails[:, 2:]) / 2
    closing = np.zeros(len(rails), dtype=bool)
    for end in (line[0], line[-1]):
        closing |= np.hypot(*(middles - end).T) < 1e-9
    assert closing.sum() == 2
    return rails[~closing]


@st.composite
def roads_and_geometry(draw: st.DrawFn) -> tuple[Terrain, int]:
    """A terrain with a random road width, and an arc resolution that the road allows."""
    width = draw(st.floats(2.0, 40.0))
    try:
        terrain = generate_terrain(
            seed=draw(st.integers(0, 2**32 - 1)),
            roads=draw(st.integers(1, 30)),
            straight_ratio=draw(st.floats(0.0, 1.0)),
            candidates=100,
            road_width=width,
        )
    except ValueError:
        reject()
    return terrain, draw(st.integers(min_arc_segments(TILE, width), 16))


@settings(max_examples=40, deadline=None)
@given(roads_and_geometry())
def test_rails_never_cross_the_centre_line(case: tuple[Terrain, int]) -> None:
    terrain, arcs = case
    line = centre_line(terrain)
    rails = side_rails(terrain.geometry(arcs).rails, line)
    assert not intersections(rails, segments(line)).any()


@settings(max_examples=40, deadline=None)
@given(roads_and_geometry())
def test_rails_keep_the_road_width(case: tuple[Terrain, int]) -> None:
    """Every centre-line point has its nearest rail at half the road width, less chord sag."""
    terrain, arcs = case
    half = terrain.road_width / 2
    sag = (TILE / 2 + half) * (1 - math.cos(math.pi / 4 / arcs))
    line = centre_line(terrain)
    nearest = distances_to_segments(line, side_rails(terrain.geometry(arcs).rails, line))
    assert nearest.min() >= half - sag - 1e-9
    assert nearest.max() <= half + 1e-9


@settings(max_examples=40, deadline=None)
@given(roads_and_geometry())
def test_checkpoints_span_the_road_in_driving_order(case: tuple[Terrain, int]) -> None:
    terrain, arcs = case
    half = terrain.road_width / 2
    g = terrain.geometry(arcs)
    ends = g.checkpoints.reshape(-1, 2)
    assert distances_to_segments(ends, g.rails).max() < 1e-6
    lengths = np.hypot(*(g.checkpoints[:, 2:] - g.checkpoints[:, :2]).T)
    outer, inner, cos_h = TILE / 2 + half, TILE / 2 - half, math.cos(math.pi / 4 / arcs)
    assert np.all(lengths >= outer * cos_h - inner - 1e-9)  # chords pull both rails in
    assert np.all(lengths <= outer - inner * cos_h + 1e-9)
    line = centre_line(terrain, per_tile=400)
    middles = (g.checkpoints[:, :2] + g.checkpoints[:, 2:]) / 2
    nearest = np.argmin(np.hypot(*(middles[:, None, :] - line[None, :, :]).transpose(2, 0, 1)), 1)
    assert np.all(np.diff(arc_lengths(line)[nearest]) > 0)
    assert intersections(g.checkpoints, segments(line)).any(axis=1).all()


@settings(max_examples=40, deadline=None)
@given(roads_and_geometry())
def test_scores_follow_tiles(case: tuple[Terrain, int]) -> None:
    """Score 1 on straight tiles; a 1 ... 10 ... 1 parabola across each turn."""
    terrain, arcs = case
    scores = terrain.geometry(arcs).scores
    expected = []
    for tile in terrain.tiles:
        expected += [1, 1, 1] if tile.kind == "straight" else [1, 5, 8, 9, 10, 9, 8, 5, 1]
    assert scores.dtype == np.float64
    assert scores.tolist() == expected


@settings(max_examples=40, deadline=None)
@given(roads_and_geometry())
def test_start_and_finish(case: tuple[Terrain, int]) -> None:
    terrain, arcs = case
    g = terrain.geometry(arcs)
    first = terrain.tiles[0]
    x, y, heading = g.start
    dx, dy = STEP[first.label[0]]
    assert (math.cos(heading), math.sin(heading)) == pytest.approx((dx, dy), abs=1e-12)
    line = centre_line(terrain, per_tile=400)
    s = arc_lengths(line)
    start_at = np.argmin(np.hypot(line[:, 0] - x, line[:, 1] - y))
    assert np.hypot(*(line[start_at] - (x, y))) < terrain.road_width / 2
    assert 1.0 < s[start_at] < 10.0  # a few metres in
    first_line = g.checkpoints[0]
    middle = (first_line[:2] + first_line[2:]) / 2
    assert s[np.argmin(np.hypot(*(line - middle).T))] > s[start_at]
    finish = g.checkpoints[g.finish]
    middle = (finish[:2] + finish[2:]) / 2
    assert abs(s[np.argmin(np.hypot(*(line - middle).T))] - s[-1] / 2) < TILE / 2


@settings(max_examples=30, deadline=None)
@given(roads_and_geometry())
def test_shapes_bounds_and_closing_rails(case: tuple[Terrain, int]) -> None:
    terrain, arcs = case
    g = terrain.geometry(arcs)
    turns = sum(t.kind == "turn" for t in terrain.tiles)
    straights = len(terrain.tiles) - turns
    assert g.rails.shape == (2 * straights + 2 * arcs * turns + 2, 4)
    assert g.checkpoints.shape == (3 * straights + 9 * turns, 4)
    assert g.rails.dtype == g.checkpoints.dtype == np.float64
    xmin, ymin, xmax, ymax = terrain.bounds
    for points in (g.rails.reshape(-1, 2), g.checkpoints.reshape(-1, 2)):
        assert np.all((points >= (xmin, ymin)) & (points <= (xmax, ymax)))
    assert xmin == ymin == 0.0
    side_rails(g.rails, centre_line(terrain))  # a rail closes the road at each end


def test_geometry_is_deterministic_and_frozen() -> None:
    a, b = generate_terrain(seed=4).geometry(), generate_terrain(seed=4).geometry()
    assert np.array_equal(a.rails, b.rails) and np.array_equal(a.checkpoints, b.checkpoints)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.finish = 0  # type: ignore[misc]


@pytest.mark.parametrize("arcs", [0, -1, 2.5, True])
def test_bad_arc_segments_raise(arcs: object) -> None:
    with pytest.raises(ValueError, match="arc_segments must be an integer"):
        generate_terrain(candidates=10).geometry(arcs)  # type: ignore[arg-type]


def test_too_few_arc_segments_for_a_narrow_road_raise() -> None:
    terrain = generate_terrain(candidates=10, road_width=2.0)
    least = min_arc_segments(TILE, 2.0)
    assert least > 1
    terrain.geometry(least)
    with pytest.raises(ValueError, match=f">= {least}"):
        terrain.geometry(least - 1)
