"""Top-down RGB frames of a car on its track, for the environments' ``rgb_array`` mode.

A frame is square, ``size`` pixels a side, so that every frame of a run has the same
shape whatever the terrain (video writers need that). Its camera is one of
:data:`CAMERAS`: ``"track"`` fits the whole track in (on a whole terrain the car is only
a few pixels long, so a ring marks it), ``"follow"`` looks at a square of ``view`` metres
centred on the car, north up, where the car is drawn to scale (its length over ``view``
of the side). Drawn: grass, the road surface when the track comes from a terrain, the
rails, the checkpoint lines, on a road with rules its signs, stop lines and crossings;
then its lights (in their colour at the car's time) and pedestrians (where they walk
then), the car body and its sensor rays, each ending in a dot where it hits (with the
track camera over the car and its ring, so that they show at that scale). With the
track camera the still picture is drawn once and each frame restores it and draws only
what moves on top; the follow camera draws the picture again around the car. A side is
32 to :data:`MAX_RENDER_SIZE` pixels, a view :data:`MIN_VIEW` to :data:`MAX_VIEW` metres.
"""

from __future__ import annotations

import numpy as np

from gacar import _core
from gacar.checks import is_finite
from gacar.figures import new_figure
from gacar.geometry import road_outlines
from gacar.simulator import check_count
from gacar.terrain import Terrain
from gacar.terrain_plot import (
    GRASS,
    LIGHT_COLOURS,
    PEDESTRIAN,
    RAIL,
    ROAD,
    draw_rule_marks,
    light_spots,
)

CHECKPOINT = "#d9c94a"
CAR = "#e8412c"
CAR_EDGE = "#1b1b1b"
RAY = "#4ad9f2"
#: Share of the track's larger extent left as grass around it.
MARGIN = 0.03
_DPI = 100
#: Sides of a frame, pixels: the largest frame, with the canvas and the still picture
#: behind it, takes about 200 MB (a side of 20,000: 1.2 GB a frame, over 4 GB in all).
MIN_RENDER_SIZE = 32
MAX_RENDER_SIZE = 4096
#: The cameras of a frame: the whole track, or a square around the car.
CAMERAS = ("track", "follow")
#: Side of the follow camera's view by default, metres: rays of 40 m (the paper's, a new
#: run's) whole, with the car 22 pixels long in a 512-pixel frame; wider for longer rays
#: (:func:`follow_view`).
DEFAULT_VIEW = 100.0
#: The follow camera's view by default over the rays' range: rays to either side whole.
VIEW_PER_RANGE = 2.5
#: Sides of the follow camera's view, metres: a car's length to a large terrain.
MIN_VIEW = 5.0
MAX_VIEW = 10_000.0


def check_render_size(size: object, name: str = "size") -> int:
    """``size`` when it is a whole number of pixels from :data:`MIN_RENDER_SIZE` to
    :data:`MAX_RENDER_SIZE`, else a ``ValueError`` naming it and the caps."""
    return check_count(name, size, MIN_RENDER_SIZE, MAX_RENDER_SIZE)


def check_camera(camera: object, name: str = "camera") -> str:
    """``camera`` when it is one of :data:`CAMERAS`, else a ``ValueError`` naming it."""
    if not (isinstance(camera, str) and camera in CAMERAS):
        raise ValueError(f"{name} must be one of {', '.join(map(repr, CAMERAS))}, got {camera!r}")
    return camera


def check_view(view: object, name: str = "view") -> float:
    """``view`` (m) as a float when it is a number from :data:`MIN_VIEW` to
    :data:`MAX_VIEW`, else a ``ValueError`` naming it and the range."""
    if not (is_finite(view) and MIN_VIEW <= view <= MAX_VIEW):  # type: ignore[operator]
        raise ValueError(
            f"{name} must be a number of metres from {MIN_VIEW:g} to {MAX_VIEW:,g}, got {view!r}"
        )
    return float(view)  # type: ignore[arg-type]


def follow_view(ray_range: float) -> float:
    """The follow camera's side by default (m) for rays of ``ray_range`` m: at least
    :data:`DEFAULT_VIEW`, and :data:`VIEW_PER_RANGE` times the range, so that a ray
    across the car's side or ahead shows whole (at most :data:`MAX_VIEW`)."""
    return min(max(DEFAULT_VIEW, VIEW_PER_RANGE * ray_range), MAX_VIEW)


class TopDownRenderer:
    """Draws cars on one track from above (x east, y north), with the car's true size and
    its rays as cast by the core, through the ``camera`` (:data:`CAMERAS`; the follow
    camera shows ``view`` metres a side)."""

    def __init__(
        self,
        track: _core.Track,
        terrain: Terrain | None = None,
        *,
        size: int = 512,
        car: _core.CarConfig | None = None,
        sensors: _core.SensorConfig | None = None,
        camera: str = "track",
        view: float = DEFAULT_VIEW,
    ) -> None:
        from matplotlib.collections import LineCollection, PolyCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Polygon

        size = check_render_size(size)
        self._follow = check_camera(camera) == "follow"
        self._half_view = check_view(view) / 2
        car = car or _core.CarConfig()
        self._half_length, self._half_width = car.length / 2, car.width / 2
        self._ray_angles = np.asarray((sensors or _core.SensorConfig()).angles)
        # Marks of a fixed size in points: larger at the follow camera's scale.
        mark = 2.0 if self._follow else 1.0

        figure = new_figure(figsize=(size / _DPI, size / _DPI), dpi=_DPI, facecolor=GRASS)
        self._canvas = figure.canvas
        self._axes = axes = figure.add_axes((0.0, 0.0, 1.0, 1.0))
        axes.set_axis_off()
        xmin, ymin, xmax, ymax = _view(track, terrain)
        axes.set_xlim(xmin, xmax)
        axes.set_ylim(ymin, ymax)
        if terrain is not None:
            axes.add_collection(PolyCollection(road_outlines(terrain), fc=ROAD, ec="none"))
        axes.add_collection(
            LineCollection(track.checkpoints.reshape(-1, 2, 2), colors=CHECKPOINT, lw=0.4 * mark)
        )
        axes.add_collection(
            LineCollection(track.rails.reshape(-1, 2, 2), colors=RAIL, lw=1.0 * mark)
        )
        self._rules = track.rules
        self._lights = self._walkers = None
        if self._rules is not None:
            draw_rule_marks(axes, self._rules, fontsize=3.5 * mark)
            self._light_spots, self._light_lines = light_spots(self._rules)
            self._lights = axes.scatter(*self._light_spots.T, s=18 * mark**2, marker="s",
                                        ec="black", lw=0.5, zorder=5, animated=True)  # fmt: skip
            self._walkers = Line2D([], [], ls="none", marker="o", ms=3 * mark, mfc=PEDESTRIAN,
                                   mec="black", mew=0.4, zorder=6, animated=True)  # fmt: skip
            axes.add_line(self._walkers)
        self._body = Polygon(np.zeros((4, 2)), fc=CAR, ec=CAR_EDGE, lw=0.6, animated=True)
        axes.add_patch(self._body)
        # On the whole track the car is a few pixels long: a ring shows where it is.
        self._ring = Line2D([], [], marker="o", ms=12, mfc="none", mec=CAR, mew=1.5, animated=True)
        axes.add_line(self._ring)
        self._rays = LineCollection([], colors=RAY, lw=1.5, animated=True)
        axes.add_collection(self._rays)
        self._hits = Line2D([], [], ls="none", marker="o", ms=2.5 * mark, mfc=RAY, mec=CAR_EDGE,
                            mew=0.4, animated=True)  # fmt: skip
        axes.add_line(self._hits)
        # Drawn in this order: the car to scale over its rays, the ring under them.
        rays = [self._rays, self._hits]
        self._moving = [*rays, self._body] if self._follow else [self._body, self._ring, *rays]
        self._background = None
        if not self._follow:  # the still picture, drawn once
            self._canvas.draw()
            self._background = self._canvas.copy_from_bbox(figure.bbox)

    def frame(self, pose: np.ndarray, ray_lengths: np.ndarray, time: float = 0.0) -> np.ndarray:
        """The track with a car at ``pose`` (x, y, heading) and rays of ``ray_lengths`` (m),
        as a new ``(size, size, 3)`` uint8 array; on a road with rules its lights and
        pedestrians as they are at the car's ``time`` (s since its start)."""
        x, y, heading = (float(v) for v in pose)
        forward = np.array([np.cos(heading), np.sin(heading)])
        left = np.array([-forward[1], forward[0]])
        corners = [(1, 1), (1, -1), (-1, -1), (-1, 1)]
        self._body.set_xy(
            [
                (x, y) + a * self._half_length * forward + b * self._half_width * left
                for a, b in corners
            ]
        )
        self._ring.set_data([x], [y])
        angles = heading + self._ray_angles
        ends = np.stack([x + ray_lengths * np.cos(angles), y + ray_lengths * np.sin(angles)], 1)
        self._rays.set_segments([np.array([(x, y), end]) for end in ends])
        self._hits.set_data(ends[:, 0], ends[:, 1])
        if self._background is None:  # the follow camera: the picture around the car
            half = self._half_view
            self._axes.set_xlim(x - half, x + half)
            self._axes.set_ylim(y - half, y + half)
            self._canvas.draw()
        else:
            self._canvas.restore_region(self._background)
        if self._rules is not None and self._lights is not None and self._walkers is not None:
            signals = self._rules.signals(time)
            self._lights.set_facecolor([LIGHT_COLOURS[signals[k]] for k in self._light_lines])
            walkers = self._rules.pedestrian_positions(time)
            self._walkers.set_data(walkers[:, 0], walkers[:, 1])
            self._axes.draw_artist(self._lights)
            self._axes.draw_artist(self._walkers)
        for artist in self._moving:
            self._axes.draw_artist(artist)
        return np.ascontiguousarray(np.asarray(self._canvas.buffer_rgba())[..., :3])


def _view(track: _core.Track, terrain: Terrain | None) -> tuple[float, float, float, float]:
    """A square ``(xmin, ymin, xmax, ymax)`` around the terrain's grid (or the rails)."""
    if terrain is not None:
        xmin, ymin, xmax, ymax = terrain.bounds
    else:
        points = track.rails.reshape(-1, 2)
        (xmin, ymin), (xmax, ymax) = points.min(axis=0), points.max(axis=0)
    half = max(xmax - xmin, ymax - ymin) * (0.5 + MARGIN)
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    return (cx - half, cy - half, cx + half, cy + half)
