"""Track geometry of a terrain: the arrays that the simulation core drives on.

Coordinates are metres with cell ``(x, y)`` spanning ``[x T, (x + 1) T] x [y T, (y + 1) T]``
for tile size ``T``; headings are radians counter-clockwise from east.

* **Centre line**: a straight tile's runs from the middle of its entry edge to the middle of
  its exit edge; a turn's is a quarter circle of radius ``T / 2`` around the tile corner
  shared by its entry and exit edges.
* **Rails**: both road edges, ``road_width / 2`` either side of the centre line; straight
  rails are one segment, turn rails are arcs cut into ``arc_segments`` chords. A rail
  closes the road across the first tile's entry edge and another across the last tile's
  exit edge.
* **Checkpoints**: lines across the road from the left rail to the right rail, in driving
  order, never on a tile edge. A straight tile has :data:`STRAIGHT_CHECKPOINTS` lines
  (score 1) evenly spaced at ``(k + 1/2) / 3`` of its length, so every 20 m on 60 m tiles;
  a turn has the paper's parabola: nine lines at ``(k + 1) / 10`` of its arc with the
  scores :data:`TURN_SCORES`, ``1 + 9 (1 - u^2)`` rounded to integers, rising from 1 to 10
  at the apex and back to 1.
* **Start**: :data:`START_OFFSET` metres into the first tile, heading along its entry
  direction; every checkpoint is further in.
* **Finish**: the checkpoint nearest the middle of the centre line, the finish line of the
  "efficiency" training mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from gacar.terrain import Terrain, Tile

#: Checkpoint lines on a straight tile, each worth 1.
STRAIGHT_CHECKPOINTS = 3
#: Scores of a turn tile's checkpoint lines in driving order: a parabola from 1 to 10 to 1.
TURN_SCORES = tuple(int(s) for s in np.rint(1 + 9 * (1 - np.linspace(-1, 1, 9) ** 2)))
#: Distance of the start pose from the first tile's entry edge, metres.
START_OFFSET = 3.0

#: Unit vector of each direction, indexed by quarter turns counter-clockwise from east.
_UNIT = np.array([(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)])
_STRAIGHT_FRACTIONS = (np.arange(STRAIGHT_CHECKPOINTS) + 0.5) / STRAIGHT_CHECKPOINTS
_TURN_FRACTIONS = np.arange(1, len(TURN_SCORES) + 1) / (len(TURN_SCORES) + 1)


@dataclass(frozen=True, eq=False)
class TrackGeometry:
    """A terrain as arrays: rails, checkpoint lines with scores, start pose, finish line.

    ``rails`` is ``(S, 4)`` and ``checkpoints`` ``(C, 4)`` float64 segments
    ``(x1, y1, x2, y2)``; checkpoints run from the left rail to the right rail in driving
    order, ``scores`` is ``(C,)`` float64; ``start`` is ``(x, y, heading)``; ``finish`` is
    an index into ``checkpoints``.
    """

    rails: np.ndarray
    checkpoints: np.ndarray
    scores: np.ndarray
    start: tuple[float, float, float]
    finish: int


@dataclass(frozen=True)
class _TileFrame:
    """Where a tile's centre line runs: entry/exit edge middles, and the turn's arc."""

    entry: np.ndarray  # middle of the entry edge
    exit: np.ndarray  # middle of the exit edge
    forward: np.ndarray  # unit vector of the entry direction
    outward: np.ndarray  # unit vector of the exit direction
    turn: int  # 0 straight, +1 left (counter-clockwise), -1 right
    corner: np.ndarray  # centre of a turn's arc (the corner shared by entry and exit edges)
    first_angle: float  # polar angle of the entry middle seen from the corner


def _frame(tile: Tile, tile_size: float) -> _TileFrame:
    """The centre-line frame of ``tile``."""
    half = tile_size / 2
    centre = (np.array(tile.cell, dtype=float) + 0.5) * tile_size
    forward, outward = _UNIT[tile.entry_dir], _UNIT[tile.exit_dir]
    corner = centre + (outward - forward) * half
    return _TileFrame(
        entry=centre - forward * half,
        exit=centre + outward * half,
        forward=forward,
        outward=outward,
        turn=((tile.exit_dir - tile.entry_dir + 1) % 4) - 1,
        corner=corner,
        first_angle=math.atan2(-outward[1], -outward[0]),
    )


def _left(vector: np.ndarray) -> np.ndarray:
    """``vector`` rotated a quarter turn counter-clockwise."""
    return np.array([-vector[1], vector[0]])


def _centre_length(frame: _TileFrame, tile_size: float) -> float:
    """Length of a tile's centre line."""
    return tile_size if frame.turn == 0 else math.pi * tile_size / 4


def _arc_angles(frame: _TileFrame, fractions: np.ndarray) -> np.ndarray:
    """Polar angles (seen from the corner) at ``fractions`` of a turn's quarter circle."""
    return frame.first_angle + frame.turn * (math.pi / 2) * fractions


def _rail_radii(frame: _TileFrame, tile_size: float, road_width: float) -> tuple[float, float]:
    """Arc radii of a turn's left and right rails (the inner one is on the turn's side)."""
    return (
        tile_size / 2 - frame.turn * road_width / 2,
        tile_size / 2 + frame.turn * road_width / 2,
    )


def _polar(corner: np.ndarray, radii: np.ndarray | float, angles: np.ndarray) -> np.ndarray:
    """Points ``corner + radius (cos, sin)(angle)``, shape (K, 2)."""
    return corner + np.stack([np.cos(angles), np.sin(angles)], axis=1) * np.reshape(radii, (-1, 1))


def _tile_rails(
    frame: _TileFrame, tile_size: float, road_width: float, arc_segments: int
) -> tuple[np.ndarray, np.ndarray]:
    """A tile's left and right rail polylines in driving order, each (K, 2)."""
    if frame.turn == 0:
        side = _left(frame.forward) * road_width / 2
        ends = np.stack([frame.entry, frame.exit])
        return ends + side, ends - side
    angles = _arc_angles(frame, np.linspace(0.0, 1.0, arc_segments + 1))
    left, right = _rail_radii(frame, tile_size, road_width)
    rails = _polar(frame.corner, left, angles), _polar(frame.corner, right, angles)
    for rail, sign in zip(rails, (1, -1), strict=True):  # exact edge points, free of round-off
        rail[0] = frame.entry + sign * _left(frame.forward) * road_width / 2
        rail[-1] = frame.exit + sign * _left(frame.outward) * road_width / 2
    return rails


def _chord_radius(radius: float, arc_segments: int, fractions: np.ndarray) -> np.ndarray:
    """Distance from the corner to a rail cut into chords, along rays at ``fractions``.

    The chord between arc fractions ``j / n`` and ``(j + 1) / n`` lies at ``radius
    cos(h)`` from the corner (``h`` half its angle), so a ray at angle ``phi`` from the
    chord's middle meets it at ``radius cos(h) / cos(phi)``.
    """
    half = math.pi / 4 / arc_segments
    chord = np.minimum(np.floor(fractions * arc_segments), arc_segments - 1)
    phi = (fractions * arc_segments - chord - 0.5) * 2 * half
    return radius * math.cos(half) / np.cos(phi)


def _tile_checkpoints(
    frame: _TileFrame, tile_size: float, road_width: float, arc_segments: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tile's checkpoint lines (K, 4) left rail -> right rail, their scores and fractions."""
    if frame.turn == 0:
        side = _left(frame.forward) * road_width / 2
        middles = frame.entry + np.outer(_STRAIGHT_FRACTIONS, frame.forward * tile_size)
        lines = np.hstack([middles + side, middles - side])
        return lines, np.ones(STRAIGHT_CHECKPOINTS), _STRAIGHT_FRACTIONS
    angles = _arc_angles(frame, _TURN_FRACTIONS)
    left, right = _rail_radii(frame, tile_size, road_width)
    lines = np.hstack(
        [
            _polar(frame.corner, _chord_radius(left, arc_segments, _TURN_FRACTIONS), angles),
            _polar(frame.corner, _chord_radius(right, arc_segments, _TURN_FRACTIONS), angles),
        ]
    )
    return lines, np.array(TURN_SCORES, dtype=float), _TURN_FRACTIONS


def _closing_rail(point: np.ndarray, forward: np.ndarray, road_width: float) -> np.ndarray:
    """A rail across the road at ``point``, perpendicular to ``forward``, shape (1, 4)."""
    side = _left(forward) * road_width / 2
    return np.hstack([point + side, point - side])[None, :]


def _segments(polyline: np.ndarray) -> np.ndarray:
    """Consecutive point pairs of a polyline as (K - 1, 4) segments."""
    return np.hstack([polyline[:-1], polyline[1:]])


def min_arc_segments(tile_size: float, road_width: float) -> int:
    """Fewest chords per turn rail that keep the outer rail off the centre line."""
    limit = math.acos((tile_size / 2) / (tile_size / 2 + road_width / 2))
    return math.floor(math.pi / 4 / limit) + 1


def _check_arc_segments(arc_segments: object, tile_size: float, road_width: float) -> None:
    """ValueError unless ``arc_segments`` is an integer large enough for this road."""
    least = min_arc_segments(tile_size, road_width)
    if not (
        isinstance(arc_segments, Integral)
        and not isinstance(arc_segments, bool)
        and arc_segments >= least
    ):
        raise ValueError(
            f"arc_segments must be an integer >= {least} for road_width {road_width} on "
            f"{tile_size} m tiles (fewer chords cut the outer rail across the centre line), "
            f"got {arc_segments!r}"
        )


def road_outlines(terrain: Terrain, arc_segments: int = 8) -> list[np.ndarray]:
    """Each tile's road surface as a closed polygon (K, 2): left rail, then right rail back."""
    _check_arc_segments(arc_segments, terrain.tile_size, terrain.road_width)
    outlines = []
    for tile in terrain.tiles:
        frame = _frame(tile, terrain.tile_size)
        left, right = _tile_rails(frame, terrain.tile_size, terrain.road_width, arc_segments)
        outlines.append(np.vstack([left, right[::-1]]))
    return outlines


def track_geometry(terrain: Terrain, arc_segments: int = 8) -> TrackGeometry:
    """Rails, checkpoints, scores, start pose and finish line of ``terrain``."""
    size, width = terrain.tile_size, terrain.road_width
    _check_arc_segments(arc_segments, size, width)
    frames = [_frame(tile, size) for tile in terrain.tiles]
    rails, lines, scores, stations = [], [], [], []
    travelled = 0.0
    for frame in frames:
        left, right = _tile_rails(frame, size, width, arc_segments)
        rails += [_segments(left), _segments(right)]
        tile_lines, tile_scores, fractions = _tile_checkpoints(frame, size, width, arc_segments)
        length = _centre_length(frame, size)
        lines.append(tile_lines)
        scores.append(tile_scores)
        stations.append(travelled + fractions * length)
        travelled += length
    first, last = frames[0], frames[-1]
    rails.insert(0, _closing_rail(first.entry, first.forward, width))
    rails.append(_closing_rail(last.exit, last.outward, width))
    x, y = first.entry + first.forward * START_OFFSET
    heading = terrain.tiles[0].entry_dir * math.pi / 2
    return TrackGeometry(
        rails=np.vstack(rails),
        checkpoints=np.vstack(lines),
        scores=np.concatenate(scores),
        start=(float(x), float(y), heading),
        finish=int(np.argmin(np.abs(np.concatenate(stations) - travelled / 2))),
    )


def entry_line(tile: Tile, tile_size: float, road_width: float) -> np.ndarray:
    """The line across the road on ``tile``'s entry edge, left rail to right rail,
    ``(x1, y1, x2, y2)``: where a road rule's sign or stop line stands."""
    frame = _frame(tile, tile_size)
    return _closing_rail(frame.entry, frame.forward, road_width)[0]


def middle_line(tile: Tile, tile_size: float, width: float) -> np.ndarray:
    """A line ``width`` long across the middle of a straight ``tile``, left to right,
    ``(x1, y1, x2, y2)``: where a zebra crossing's pedestrians walk."""
    frame = _frame(tile, tile_size)
    if frame.turn != 0:
        raise ValueError(f"a crossing needs a straight tile, not the turn {tile.label}")
    return _closing_rail((frame.entry + frame.exit) / 2, frame.forward, width)[0]
