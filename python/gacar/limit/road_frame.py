"""A terrain's road in its own frame: stations along the centre line, the rails across.

The limit of a road (:mod:`gacar.limit.bound`, :mod:`gacar.limit.reference`) is worked
out in curvilinear coordinates: a station ``s`` (metres along the centre line from the
first tile's entry edge), a lateral offset ``n`` (metres, + to the left of the driving
direction) and a heading error ``xi`` (radians, the car's heading less the centre line's).
This module gives, at any stations, where the centre line runs (point, heading,
curvature) and how far its normal runs to each rail: the rails the core drives on, turn
rails cut into chords, read from the terrain's own geometry (:mod:`gacar.geometry`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gacar.geometry import _centre_length, _frame, _left, _TileFrame
from gacar.limit.inputs import checked_terrain
from gacar.terrain import Terrain


@dataclass(frozen=True)
class Section:
    """The road at stations ``s (N,)``: centre points ``(N, 2)``, centre-line headings
    and curvatures (1/m, + turning left), and the distances ``left``/``right`` (m) along
    the normal from the centre point to the rail on each side."""

    s: np.ndarray
    points: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray
    left: np.ndarray
    right: np.ndarray

    @property
    def normals(self) -> np.ndarray:
        """Unit normals ``(N, 2)``, to the left of the driving direction."""
        return np.stack([-np.sin(self.heading), np.cos(self.heading)], axis=1)

    def cross_sections(self) -> tuple[np.ndarray, np.ndarray]:
        """Each station's line across the road, from its left rail to its right rail:
        the points on the left and on the right rail, each ``(N, 2)``."""
        normals = self.normals
        return (
            self.points + normals * self.left[:, None],
            self.points - normals * self.right[:, None],
        )


class RoadFrame:
    """The centre line of ``terrain`` and its rails (``arc_segments`` chords per turn,
    as :meth:`gacar.Terrain.track` cuts them)."""

    def __init__(self, terrain: Terrain, arc_segments: int = 8) -> None:
        self.terrain = checked_terrain(terrain)
        self.arc_segments = arc_segments
        size = terrain.tile_size
        self._frames: list[_TileFrame] = [_frame(tile, size) for tile in terrain.tiles]
        lengths = [_centre_length(f, size) for f in self._frames]
        #: Station of each tile's entry edge, and of the last tile's exit edge.
        self.tile_starts = np.concatenate([[0.0], np.cumsum(lengths)])
        self.geometry = terrain.geometry(arc_segments)
        self._rails = self.geometry.rails

    @property
    def length(self) -> float:
        """Length of the centre line, entry edge to exit edge (m)."""
        return float(self.tile_starts[-1])

    @property
    def radius(self) -> float:
        """Radius of the turns' centre line (m)."""
        return self.terrain.tile_size / 2

    def vertex_stations(self) -> np.ndarray:
        """Stations of every rail vertex: each tile's edges and, on a turn, the ends of
        its chords (both rails of a turn are cut at the same angles)."""
        stations = []
        for frame, start, end in zip(
            self._frames, self.tile_starts[:-1], self.tile_starts[1:], strict=True
        ):
            count = 1 if frame.turn == 0 else self.arc_segments
            stations.append(np.linspace(start, end, count + 1)[:-1])
        stations.append(np.array([self.length]))
        return np.concatenate(stations)

    def locate(self, point: np.ndarray, tile: int) -> tuple[float, float]:
        """Station and lateral offset of ``point`` (x, y) seen from the centre line of
        tile ``tile`` (its nearest point there, the tile's line extended past its ends)."""
        frame = self._frames[tile]
        start = float(self.tile_starts[tile])
        if frame.turn == 0:
            offset = np.asarray(point, dtype=float) - frame.entry
            return start + float(offset @ frame.forward), float(offset @ _left(frame.forward))
        d = np.asarray(point, dtype=float) - frame.corner
        angle = math.atan2(d[1], d[0]) - frame.first_angle
        angle = (angle + math.pi) % (2 * math.pi) - math.pi
        along = frame.turn * angle * self.radius
        return start + along, frame.turn * (self.radius - math.hypot(*d))

    def section(self, s: np.ndarray) -> Section:
        """The road at stations ``s`` (within the centre line's length)."""
        s = np.asarray(s, dtype=float)
        if s.size and (s.min() < 0 or s.max() > self.length + 1e-9):
            raise ValueError(
                f"stations must lie within the road, 0 to {self.length:.3f} m, got "
                f"{s.min():.3f} to {s.max():.3f}"
            )
        tiles = np.clip(np.searchsorted(self.tile_starts, s, side="right") - 1, 0,
                        len(self._frames) - 1)  # fmt: skip
        points = np.empty((s.size, 2))
        heading = np.empty(s.size)
        curvature = np.empty(s.size)
        for index, frame in enumerate(self._frames):
            mask = tiles == index
            if not mask.any():
                continue
            u = s[mask] - self.tile_starts[index]
            forward_angle = math.atan2(frame.forward[1], frame.forward[0])
            if frame.turn == 0:
                points[mask] = frame.entry + np.outer(u, frame.forward)
                heading[mask] = forward_angle
                curvature[mask] = 0.0
            else:
                angle = frame.first_angle + frame.turn * u / self.radius
                points[mask] = frame.corner + self.radius * np.stack(
                    [np.cos(angle), np.sin(angle)], axis=1
                )
                heading[mask] = forward_angle + frame.turn * u / self.radius
                curvature[mask] = frame.turn / self.radius
        left, right = self._rail_distances(points, heading)
        return Section(s, points, np.unwrap(heading), curvature, left, right)

    def _rail_distances(
        self, points: np.ndarray, heading: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distance along each point's normal to the nearest rail on the left and on the
        right (within half a tile: a road's own rails; no other tile's lie closer)."""
        normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
        a, b = self._rails[:, :2], self._rails[:, 2:]
        edge = b - a
        # Solve point + t normal = a + u edge for every point and rail.
        denominator = normal[:, None, 0] * edge[None, :, 1] - normal[:, None, 1] * edge[None, :, 0]
        gap = a[None, :, :] - points[:, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (gap[..., 0] * edge[None, :, 1] - gap[..., 1] * edge[None, :, 0]) / denominator
            u = (gap[..., 0] * normal[:, None, 1] - gap[..., 1] * normal[:, None, 0]) / denominator
        reach = self.terrain.tile_size / 2
        hit = (np.abs(denominator) > 1e-12) & (u >= -1e-9) & (u <= 1 + 1e-9) & (np.abs(t) < reach)
        left = np.where(hit & (t > 0), t, np.inf).min(axis=1)
        right = np.where(hit & (t < 0), -t, np.inf).min(axis=1)
        if not (np.isfinite(left).all() and np.isfinite(right).all()):
            raise ValueError("a station's normal meets no rail on one side: not a road of tiles")
        return left, right
