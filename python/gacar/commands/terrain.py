"""``gacar terrain``: generate a terrain, print what the search found, optionally draw it."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path
from typing import Any

from gacar.commands import add_road_options, add_rule_options, rule_settings
from gacar.errors import GacarError
from gacar.outputs import PNG, ROAD, check_output
from gacar.road_file import Road, load_road, save_road
from gacar.roads import SEED_LIMIT, check_seed, seed64
from gacar.rules import RoadRules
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
    add_rule_options(
        parser,
        "put road rules on it (speed limits, lights, stop signs, crossings: "
        "gacar.RuleSettings' defaults, drawn from the seed)",
    )
    parser.add_argument(
        "--road",
        type=Path,
        metavar="FILE",
        help="read this road file (tiles and rules) instead of generating a terrain",
    )
    parser.add_argument(
        "--save",
        type=Path,
        metavar="FILE",
        help="write the road (with its rules) as a road file: a new file, or with --force "
        "an existing road file",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="write over an existing PNG image given as --png or road file given as --save",
    )
    parser.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    """Generate (or read) the road, print its stats, write the PNG and road file if asked."""
    seed = check_seed("--seed", args.seed)
    if args.png:
        check_output(args.png, PNG, option="--png", force=args.force)
    if args.save:
        check_output(args.save, ROAD, option="--save", force=args.force)
    settings = rule_settings(args)
    if args.road is not None:
        if settings is not None:
            raise GacarError("--rules draws rules for a generated road; --road has its own")
        road = load_road(args.road)
        terrain, rules = road.terrain, road.rules
    else:
        terrain = generate_terrain(
            seed=seed64(seed),
            roads=args.roads,
            straight_ratio=args.straight,
            candidates=args.candidates,
        )
        rules = RoadRules.none(terrain) if settings is None else settings.draw(terrain)
    print(describe(terrain))
    if args.road is None and seed >= SEED_LIMIT:
        print(f"seed:       {seed} stands for the 64-bit seed {terrain.stats.seed}")
    counts = rules.counts()
    if any(counts.values()):
        print("rules:      " + ", ".join(f"{n} {name.replace('_', ' ')}" for name, n in
                                           counts.items()))  # fmt: skip
    if args.png:
        from gacar.terrain_plot import save_terrain_png

        save_terrain_png(terrain, args.png, rules=rules)
        print(f"drawing:    {args.png}")
    if args.save:
        save_road(args.save, Road(terrain, rules))
        print(f"road file:  {args.save}")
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
            f"finish at the road's end, checkpoint {len(geometry.checkpoints) - 1} "
            f"(--mode efficiency: mid-track, checkpoint {geometry.finish})",
            f"tiles:      {' '.join(tile.label for tile in terrain.tiles)}",
        ]
    )
