"""Bird's-eye drawing of a terrain, as the paper's Fig. 3: grass, road, rails, checkpoints,
and on a road with rules its signs, stop lines, crossings and pedestrians."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from gacar.figures import png
from gacar.geometry import road_outlines
from gacar.rules import CROSSING_KIND, LIGHT_KIND

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from gacar._core import Rules
    from gacar.geometry import TrackGeometry
    from gacar.rules import RoadRules
    from gacar.terrain import Terrain

GRASS = "#6a9f4a"
GRASS_EDGE = "#5c8d3f"
ROAD = "#55575b"
RAIL = "#f2f2f2"
#: A light's colours by ``Rules.signals`` code (red, yellow, green).
LIGHT_COLOURS = {0: "#e03131", 1: "#f5c400", 2: "#2fb344"}
PEDESTRIAN = "#ff8c1a"


def save_terrain_png(
    terrain: Terrain,
    path: str | Path,
    *,
    arc_segments: int = 8,
    dpi: int = 150,
    rules: RoadRules | None = None,
) -> None:
    """Draw ``terrain`` from above (with ``rules``, the rules on it, lights and
    pedestrians as they stand at time 0) and write it to ``path`` as a PNG image."""
    from matplotlib.collections import LineCollection, PolyCollection
    from matplotlib.patches import Rectangle

    geometry = terrain.geometry(arc_segments)
    xmin, ymin, xmax, ymax = terrain.bounds
    size = terrain.tile_size
    width, height = terrain.grid_size
    scale = 7 / max(width, height)
    figsize = (max(6.5, 2 + scale * width), 1.5 + scale * height)
    with png(path, layout="constrained", figsize=figsize, dpi=dpi) as figure:
        ax = figure.add_subplot()
        for x, y in itertools.product(range(width), range(height)):  # grass under every tile
            ax.add_patch(
                Rectangle((x * size, y * size), size, size, fc=GRASS, ec=GRASS_EDGE, lw=0.5)
            )
        ax.add_collection(PolyCollection(road_outlines(terrain, arc_segments), fc=ROAD, ec="none"))
        ax.add_collection(LineCollection(geometry.rails.reshape(-1, 2, 2), colors=RAIL, lw=1.2))
        lines = LineCollection(geometry.checkpoints.reshape(-1, 2, 2), cmap="plasma", lw=1.0)
        lines.set_array(geometry.scores)
        ax.add_collection(lines)
        figure.colorbar(lines, ax=ax, label="checkpoint score", shrink=0.8)
        _mark_start_and_finish(ax, geometry)
        if rules is not None:
            _draw_rules(ax, rules, terrain)
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m, east)")
        ax.set_ylabel("y (m, north)")
        stats = terrain.stats
        ax.set_title(
            f"seed {stats.seed}: {len(terrain.tiles)} road tiles, "
            f"{terrain.straight_share:.0%} straight, {stats.distance:.0f} m start to end",
            fontsize=10,
        )
        figure.legend(loc="outside lower center", ncols=2)


def _mark_start_and_finish(ax: Axes, geometry: TrackGeometry) -> None:
    """A triangle at the start pose pointing along its heading, the road's end in red (the
    finish of every mode but efficiency) and the mid-track finish line of efficiency mode
    (the paper's mode 2) dashed."""
    x, y, heading = geometry.start
    pointing = math.degrees(heading) - 90  # the triangle marker points north unrotated
    ax.plot(
        x,
        y,
        marker=(3, 0, pointing),
        ms=11,
        mfc="white",
        mec="black",
        ls="none",
        clip_on=False,
        label="start",
    )
    x1, y1, x2, y2 = geometry.checkpoints[geometry.finish]
    middle = f"mid-track finish of --mode efficiency (checkpoint {geometry.finish})"
    ax.plot([x1, x2], [y1, y2], color="red", lw=2, ls=(0, (2, 1)), label=middle)
    x1, y1, x2, y2 = geometry.checkpoints[-1]
    ax.plot(
        [x1, x2],
        [y1, y2],
        color="red",
        lw=3,
        solid_capstyle="butt",
        label=f"end of the road, the finish (checkpoint {len(geometry.checkpoints) - 1})",
    )


def draw_rule_marks(ax: Axes, core: Rules, fontsize: float = 6) -> dict[str, bool]:
    """What of a road's rules stands still: speed-limit signs (their km/h at the road's
    right edge), stop lines (white, with a stop sign's red octagon) and zebra crossings.
    Returns which kinds the road has. Lights and pedestrians change with time: their
    positions are :func:`light_spots` and ``core.pedestrian_positions(t)``. The signs'
    text is ``fontsize`` points."""
    kinds = {"limit": False, "light": False, "stop": False, "crossing": False}
    sign = {"boxstyle": "circle", "fc": "white", "ec": "#c92a2a", "lw": 1.2}
    for *_, x2, y2, limit in core.limit_signs:
        text = "no limit" if math.isinf(limit) else f"{limit * 3.6:.0f}"
        ax.annotate(text, (x2, y2), fontsize=fontsize, ha="center", va="center", zorder=5,
                    bbox=sign)  # fmt: skip
        kinds["limit"] = True
    for x1, y1, x2, y2, kind, *_ in core.stop_lines:
        if kind == CROSSING_KIND:  # zebra stripes
            ax.plot([x1, x2], [y1, y2], color="white", lw=4, ls=(0, (1, 1)), zorder=3)
            kinds["crossing"] = True
            continue
        ax.plot([x1, x2], [y1, y2], color="white", lw=2, solid_capstyle="butt", zorder=3)
        if kind == LIGHT_KIND:
            kinds["light"] = True
        else:
            ax.plot(x2, y2, marker="8", ms=7, mfc="#c92a2a", mec="white", zorder=5)
            kinds["stop"] = True
    return kinds


def light_spots(core: Rules) -> tuple[np.ndarray, np.ndarray]:
    """Where a road's traffic lights stand (``(L, 2)``, at their stop lines' right
    ends) and the indices of their stop lines, to colour by ``core.signals(t)``."""
    lines = np.flatnonzero(core.stop_lines[:, 4] == LIGHT_KIND)
    return core.stop_lines[lines][:, 2:4].reshape(-1, 2), lines


def _draw_rules(ax: Axes, rules: RoadRules, terrain: Terrain) -> None:
    """The rules of ``terrain`` (:func:`draw_rule_marks`), its lights in their colour at
    time 0 and its pedestrians where they are at time 0."""
    core = rules.core(terrain)
    kinds = draw_rule_marks(ax, core)
    spots, lines = light_spots(core)
    signals = core.signals(0.0)
    for (x, y), line in zip(spots, lines, strict=True):
        ax.plot(x, y, marker="s", ms=6, mfc=LIGHT_COLOURS[signals[line]], mec="black", zorder=5)
    walkers = core.pedestrian_positions(0.0)
    if len(walkers):
        ax.plot(walkers[:, 0], walkers[:, 1], "o", ms=3, mfc=PEDESTRIAN, mec="black", mew=0.4,
                zorder=6, ls="none", label="pedestrians (t = 0)")  # fmt: skip
    legend = {
        "limit": ("o", "white", "#c92a2a", "speed limit (km/h)"),
        "light": ("s", LIGHT_COLOURS[2], "black", "traffic light (colour at t = 0)"),
        "stop": ("8", "#c92a2a", "white", "stop sign"),
    }
    for kind, (marker, face, edge, label) in legend.items():
        if kinds[kind]:
            ax.plot([], [], marker=marker, mfc=face, mec=edge, ls="none", label=label)
    if kinds["crossing"]:
        ax.plot([], [], color="#888888", lw=4, ls=(0, (1, 1)), label="zebra crossing")
