"""Road files: a road a user writes (or ``gacar terrain --save`` writes), its tiles in
driving order with the rules on each, as JSON.

::

    {
      "format": "gacar-road", "version": 1,
      "tile_size": 60.0, "road_width": 12.0, "tolerance": 2.0,
      "tiles": [
        {"label": "E", "cell": [0, 0]},
        {"label": "E", "cell": [1, 0], "limit": 50, "crossing": [
            {"speed": 1.4, "wait": 4.0, "offset": 0.0, "from_right": false}]},
        {"label": "EN", "cell": [2, 0], "stop": {"light": [8, 2, 6], "offset": 3.5}},
        {"label": "N", "cell": [2, 1], "stop": "stop", "limit": "inf"}
      ]
    }

A tile is a ``label`` (straight ``E N W S``, turn ``EN`` … travelling from, then to) on a
grid ``cell``; consecutive tiles must connect. On a tile's entry edge may stand a
speed-limit sign (``limit``: km/h, or ``"inf"`` for no limit) and a stop line (``stop``:
``"stop"`` for a stop sign, or a light ``{"light": [green, yellow, red], "offset": s}``);
across a straight tile's middle a zebra crossing (``crossing``: its pedestrians, walking
``speed`` m/s, waiting ``wait`` s at each side, ``offset`` s into their walk at time 0,
starting from the right side with ``from_right``). The first tile holds no rules: cars
start on it. ``tolerance`` is the km/h over a limit that is not yet speeding. What each
rule means: :mod:`gacar.rules`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gacar.checks import is_finite, is_whole
from gacar.documents import check_format
from gacar.errors import RoadFileError
from gacar.inputs import read_input
from gacar.rules import RoadRules, tile_rules_dict, tile_rules_from_dict
from gacar.simulator import shown
from gacar.terrain import (
    DEFAULT_ROAD_WIDTH,
    DEFAULT_TILE_SIZE,
    MAX_ROADS,
    SearchStats,
    Terrain,
    Tile,
)

FORMAT = "gacar-road"
VERSION = 1
#: Largest road file read (bytes).
MAX_ROAD_FILE = 16 * 1024 * 1024
_KEYS = {"format", "version", "tile_size", "road_width", "tolerance", "tiles"}
_TILE_KEYS = {"label", "cell", "limit", "stop", "crossing"}


@dataclass(frozen=True)
class Road:
    """A road: its terrain (the tiles) and the rules on them."""

    terrain: Terrain
    rules: RoadRules

    def __post_init__(self) -> None:
        self.rules.check_road(self.terrain)

    @property
    def has_rules(self) -> bool:
        """Whether any rule stands on the road."""
        return not all(t.empty for t in self.rules.tiles)

    def to_dict(self) -> dict[str, Any]:
        """The road file's document."""
        terrain = self.terrain
        return {
            "format": FORMAT,
            "version": VERSION,
            "tile_size": terrain.tile_size,
            "road_width": terrain.road_width,
            "tolerance": self.rules.tolerance,
            "tiles": [
                {"label": tile.label, "cell": list(tile.cell), **tile_rules_dict(rules)}
                for tile, rules in zip(terrain.tiles, self.rules.tiles, strict=True)
            ],
        }

    @classmethod
    def from_dict(cls, data: object, where: str = "road") -> Road:
        """The road of a road file's document; ValueError naming the key for anything
        malformed."""
        check_format(data, fmt=FORMAT, version=VERSION, error=ValueError, where=where,
                     what="road file")  # fmt: skip
        assert isinstance(data, dict)
        unknown = set(map(str, data)) - _KEYS
        if unknown:
            raise ValueError(f"{where}: unknown keys {', '.join(sorted(unknown))}")
        entries = data.get("tiles")
        if not isinstance(entries, list) or not 1 <= len(entries) <= MAX_ROADS:
            raise ValueError(f"{where}.tiles must list 1 to {MAX_ROADS} tiles")
        tiles, rules = [], []
        for k, entry in enumerate(entries):
            at = f"{where}.tiles[{k}]"
            if not isinstance(entry, dict):
                raise ValueError(f"{at} must be a mapping")
            unknown = set(map(str, entry)) - _TILE_KEYS
            if unknown:
                raise ValueError(
                    f"{at} holds {', '.join(sorted(unknown))}; a tile holds "
                    f"{', '.join(sorted(_TILE_KEYS))}"
                )
            cell = entry.get("cell")
            # A road's cells lie in its bounding box from (0, 0): below its tile count.
            if not (
                isinstance(cell, list)
                and len(cell) == 2
                and all(is_whole(c) and 0 <= c < MAX_ROADS for c in cell)
            ):
                raise ValueError(
                    f"{at}.cell must be [x, y], whole numbers from 0 to {MAX_ROADS - 1}, "
                    f"got {shown(cell)}"
                )
            try:
                tiles.append(Tile(entry.get("label"), tuple(cell)))  # type: ignore[arg-type]
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{at}: {exc}") from None
            rules.append(tile_rules_from_dict(entry, at))
        sizes = {name: data.get(name, default) for name, default in
                 (("tile_size", DEFAULT_TILE_SIZE), ("road_width", DEFAULT_ROAD_WIDTH),
                  ("tolerance", RoadRules.tolerance))}  # fmt: skip
        for name, value in sizes.items():
            if not is_finite(value):
                raise ValueError(f"{where}.{name} must be a finite number, got {shown(value)}")
        try:
            terrain = Terrain(
                tiles=tuple(tiles),
                tile_size=float(sizes["tile_size"]),
                road_width=float(sizes["road_width"]),
                stats=_hand_made(tiles, float(sizes["tile_size"])),
            )
            return cls(terrain, RoadRules(tuple(rules), float(sizes["tolerance"])))
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


def _hand_made(tiles: list[Tile], tile_size: float) -> SearchStats:
    """The search stats of a road nobody searched for: one candidate, kept."""
    first, last = tiles[0].cell, tiles[-1].cell
    return SearchStats(
        seed=0,
        straight_ratio=sum(t.kind == "straight" for t in tiles) / len(tiles),
        candidates=1,
        free_candidates=1,
        overlaps=0,
        distance=math.dist(first, last) * tile_size,
        seconds=0.0,
    )


def save_road(path: str | Path, road: Road) -> None:
    """Writes ``road`` as a road file; a ``path`` that is a run file, a network file or
    a file another gacar is writing is refused (:func:`gacar.outputs.refuse_gacar_data`)."""
    from gacar.outputs import ROAD, refuse_gacar_data  # outputs reads road files' format

    refuse_gacar_data(path, ROAD)
    Path(path).write_text(json.dumps(road.to_dict(), indent=1) + "\n", encoding="utf-8")


def load_road(path: str | Path) -> Road:
    """Reads a road file; anything that is not one raises :class:`RoadFileError` naming
    the file and what is wrong."""
    where = str(path)
    raw = read_input(path, "road file", RoadFileError, MAX_ROAD_FILE)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RoadFileError(f"{where}: not a road file ({exc})") from None
    try:
        return Road.from_dict(data, where)
    except ValueError as exc:
        raise RoadFileError(str(exc)) from None
