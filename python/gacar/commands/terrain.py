"""``gacar terrain``: generate a terrain, print what the search found, optionally draw it."""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

from gacar.commands import add_road_options
from gacar.outputs import PNG, check_output
from gacar.roads import SEED_LIMIT, check_seed, seed64
from gacar.terrain import Terrain, generate_terrain


def register(subparsers: Any) -> None:
    """Add the ``terrain`` sub-command to the ``gacar`` parser."""
    parser = subparsers.add_parser(
        "terrain",
        help="generate a procedural road terrain and print its stats",
        description=(
            "Lay out CANDIDATES random roads of ROADS tiles, keep the one without overlaps "
            "that ends furthest from its start, print its stats and optionally draw it."
        ),
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    add_road_options(parser)
    parser.add_argument(
        "--png",
        metavar="FILE",
        help="draw the terrain from above to FILE: a new file, or with --force an existing "
        "PNG image outside run folders",
    )
    parser.add_argument(
        "--force", action="store_true", help="write over an existing PNG image given as --png"
    )
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    """Generate the terrain, print its stats, write the PNG if asked."""
    seed = check_seed("--seed", args.seed)
    if args.png:
        check_output(args.png, PNG, option="--png", force=args.force)
    terrain = generate_terrain(
        seed=seed64(seed),
        roads=args.roads,
        straight_ratio=args.straight,
        candidates=args.candidates,
    )
    print(describe(terrain))
    if seed >= SEED_LIMIT:
        print(f"seed:       {seed} stands for the 64-bit seed {terrain.stats.seed}")
    if args.png:
        from gacar.terrain_plot import save_terrain_png

        save_terrain_png(terrain, args.png)
        print(f"drawing:    {args.png}")
    return 0


def describe(terrain: Terrain) -> str:
    """Human-readable summary of a terrain and of the search that found it."""
    stats = terrain.stats
    kinds = Counter(tile.kind for tile in terrain.tiles)
    width, height = terrain.grid_size
    geometry = terrain.geometry()
    return "\n".join(
        [
            f"terrain:    seed {stats.seed}, {len(terrain.tiles)} road tiles "
            f"({kinds['straight']} straight = {terrain.straight_share:.0%}, "
            f"{kinds['turn']} turns), {len(terrain.empty_cells)} grass tiles",
            f"grid:       {width} x {height} tiles of {terrain.tile_size:g} m, "
            f"road {terrain.road_width:g} m wide",
            f"search:     {stats.candidates} candidates in {stats.seconds:.3f} s, "
            f"{stats.free_candidates} free of overlaps",
            f"kept:       {stats.overlaps} overlaps, start to end {stats.distance:.1f} m",
            f"track:      {len(geometry.rails)} rail segments, "
            f"{len(geometry.checkpoints)} checkpoints (total score {geometry.scores.sum():g}), "
            f"finish at checkpoint {geometry.finish}",
            f"tiles:      {' '.join(tile.label for tile in terrain.tiles)}",
        ]
    )
