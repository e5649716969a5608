"""Sub-commands of the ``gacar`` CLI; each module has ``register(subparsers)``."""

from __future__ import annotations

import argparse

from gacar.config import TerrainSettings
from gacar.runs.load import MAX_THREADS  # most simulation threads a command takes


def threads_argument(text: str) -> int:
    """``--threads``: a whole number from 1 to :data:`MAX_THREADS`."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_THREADS:
        raise argparse.ArgumentTypeError(
            f"must be a whole number from 1 to {MAX_THREADS}, got {text[:40]!r}"
        )
    return value


def add_road_options(parser: argparse.ArgumentParser, with_defaults: bool = True) -> None:
    """``--roads``, ``--straight`` and ``--candidates``, the terrain generator's settings,
    with :class:`~gacar.config.TerrainSettings`' defaults (or ``None`` defaults, for a
    command that must tell whether they were given)."""
    road = TerrainSettings()
    parser.add_argument(
        "--roads",
        type=int,
        default=road.roads if with_defaults else None,
        help=f"road tiles (default: {road.roads})",
    )
    parser.add_argument(
        "--straight",
        type=float,
        default=road.straight_ratio if with_defaults else None,
        metavar="RATIO",
        help=f"share of straight tiles in [0, 1] (default: {road.straight_ratio})",
    )
    parser.add_argument(
        "--candidates",
        type=int,
        default=road.candidates if with_defaults else None,
        help=f"candidate layouts searched (default: {road.candidates})",
    )
