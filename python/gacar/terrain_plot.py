"""Bird's-eye drawing of a terrain, as the paper's Fig. 3: grass, road, rails, checkpoints."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import TYPE_CHECKING

from gacar.figures import png
from gacar.geometry import road_outlines

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from gacar.geometry import TrackGeometry
    from gacar.terrain import Terrain

GRASS = "#6a9f4a"
GRASS_EDGE = "#5c8d3f"
ROAD = "#55575b"
RAIL = "#f2f2f2"


def save_terrain_png(
    terrain: Terrain, path: str | Path, *, arc_segments: int = 8, dpi: int = 150
) -> None:
    """Draw ``terrain`` from above and write it to ``path`` as a PNG image."""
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
    """A triangle at the start pose pointing along its heading, and the finish line in red."""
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
    ax.plot(
        [x1, x2],
        [y1, y2],
        color="red",
        lw=3,
        solid_capstyle="butt",
        label=f"finish (checkpoint {geometry.finish})",
    )
